#!/usr/bin/env python3
"""OpenCV's hand-eye calibration (cv2.calibrateHandEye) on samples given as JSON.

  python3 opencv_hand_eye_peer.py SAMPLES.json

SAMPLES.json: {"setup": "eye-to-hand" | "eye-in-hand",
               "samples": [{"flange_in_base": 4x4, "marker_in_camera": 4x4}, ...]}
(metres, row-major). Prints one JSON line: {method: 4x4 camera matrix} for every method
OpenCV has (PARK, TSAI, HORAUD, ANDREFF, DANIILIDIS). The camera matrix is the camera
in the flange (eye-in-hand) or in the base (eye-to-hand: OpenCV is given the base in the
flange instead of the flange in the base, as its documentation says).
"""
import json
import sys

import cv2
import numpy as np


def main():
    with open(sys.argv[1]) as f:
        data = json.load(f)
    flanges = [np.array(s["flange_in_base"], dtype=np.float64) for s in data["samples"]]
    markers = [np.array(s["marker_in_camera"], dtype=np.float64) for s in data["samples"]]
    if data["setup"] == "eye-to-hand":
        flanges = [np.linalg.inv(e) for e in flanges]
    elif data["setup"] != "eye-in-hand":
        sys.exit(f"unknown setup {data['setup']!r}")
    methods = {
        "PARK": cv2.CALIB_HAND_EYE_PARK,
        "TSAI": cv2.CALIB_HAND_EYE_TSAI,
        "HORAUD": cv2.CALIB_HAND_EYE_HORAUD,
        "ANDREFF": cv2.CALIB_HAND_EYE_ANDREFF,
        "DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS,
    }
    out = {"opencv": cv2.__version__}
    for name, method in methods.items():
        r, t = cv2.calibrateHandEye(
            [e[:3, :3] for e in flanges], [e[:3, 3] for e in flanges],
            [c[:3, :3] for c in markers], [c[:3, 3] for c in markers],
            method=method,
        )
        m = np.eye(4)
        m[:3, :3] = r
        m[:3, 3] = t.reshape(3)
        out[name] = m.tolist()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
