#!/usr/bin/env python3
"""Test peer for host/sidecar/dexmulti_calib_capture.py, with its own functions.

  calib_capture_peer.py render SPEC.json OUT.toml
      Renders each view of SPEC (a ChArUco board at a known pose in a pinhole camera, with
      pixel noise), finds the board with board_pose and appends the samples to OUT.toml
      as a capture session would. Prints one JSON line: captured and refused counts,
      and the largest pose error against the rendered truth.
  calib_capture_peer.py xarm HOST
      Reads the joints through xarm-python-sdk with read_xarm_joints; prints them as JSON.
  calib_capture_peer.py quaternions
      rotation_to_wxyz on rotations that take each of its four branches, and random ones,
      checked by turning the quaternion back into a matrix; prints the worst error.
  calib_capture_peer.py outfile DIR
      check_out and append_sample on new, empty, matching and mismatching files.

SPEC.json: {"setup": ..., "board": {"cols", "rows", "square_m", "marker_m",
"dictionary"}, "camera_matrix": 3x3, "size": [w, h], "seed": int,
"views": [{"joints_rad": [7], "board_in_camera": 4x4}, ...]}.
"""
import json
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "host", "sidecar"))
import dexmulti_calib_capture as capture  # noqa: E402

PX_PER_M = 4000.0


def render(board, cols, rows, square_m, k, pose, size, rng):
    """A grey view of the board at `pose` (4x4 board in camera), with sensor noise."""
    import cv2
    import numpy as np
    w, h = int(round(cols * square_m * PX_PER_M)), int(round(rows * square_m * PX_PER_M))
    img = board.generateImage((w, h), marginSize=0)
    p = np.asarray(pose, dtype=np.float64)
    # Board pixel (u, v) has its centre at ((u + 0.5) / s, (v + 0.5) / s, 0) m.
    to_board = np.array([[1 / PX_PER_M, 0, 0.5 / PX_PER_M], [0, 1 / PX_PER_M, 0.5 / PX_PER_M], [0, 0, 1]])
    hom = np.asarray(k) @ np.column_stack([p[:3, 0], p[:3, 1], p[:3, 3]]) @ to_board
    view = cv2.warpPerspective(img, hom, tuple(size), flags=cv2.INTER_LINEAR, borderValue=170)
    noisy = view.astype(np.float64) + rng.normal(0.0, 2.0, view.shape)
    return np.clip(noisy, 0, 255).astype(np.uint8)


def quat_angle(a, b):
    d = abs(sum(x * y for x, y in zip(a, b)))
    return 2.0 * math.acos(min(1.0, d))


def render_mode(spec_path, out_path):
    import numpy as np
    with open(spec_path) as f:
        spec = json.load(f)
    b = spec["board"]
    board = capture.make_board(b["cols"], b["rows"], b["square_m"], b["marker_m"], b["dictionary"])
    rng = np.random.default_rng(spec["seed"])
    captured, refused, err_m, err_rad = 0, [], 0.0, 0.0
    for i, v in enumerate(spec["views"]):
        gray = render(board, b["cols"], b["rows"], b["square_m"], spec["camera_matrix"],
                      v["board_in_camera"], spec["size"], rng)
        try:
            t, q, n, px = capture.board_pose(gray, board, spec["camera_matrix"], None)
        except ValueError as e:
            refused.append(f"view {i}: {e}")
            continue
        truth = np.asarray(v["board_in_camera"])
        err_m = max(err_m, float(np.linalg.norm(np.asarray(t) - truth[:3, 3])))
        err_rad = max(err_rad, quat_angle(q, capture.rotation_to_wxyz(truth[:3, :3])))
        capture.append_sample(out_path, spec["setup"],
                              capture.format_sample(v["joints_rad"], t, q,
                                                    f"view {i}, {n} corners, {px:.2f} px"))
        captured += 1
    print(json.dumps({"captured": captured, "refused": refused,
                      "max_error_m": err_m, "max_error_rad": err_rad}))


def xarm_mode(host):
    from xarm.wrapper import XArmAPI
    arm = XArmAPI(host)
    try:
        print(json.dumps({"joints_rad": capture.read_xarm_joints(arm)}))
    finally:
        arm.disconnect()


def matrix_of(q):
    w, x, y, z = q
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


def quaternions_mode():
    import random
    rng = random.Random(5)
    cases = [
        [1.0, 0.0, 0.0, 0.0],            # trace > 0
        [0.0, 1.0, 0.0, 0.0],            # 180 degrees about x: the x branch
        [0.0, 0.0, 1.0, 0.0],            # about y: the y branch
        [0.0, 0.0, 0.0, 1.0],            # about z: the z branch
        [0.1, 0.7, 0.7, 0.1],
        [0.05, 0.1, 0.2, 0.97],
    ]
    for _ in range(1000):
        q = [rng.gauss(0, 1) for _ in range(4)]
        cases.append(q)
    worst = 0.0
    for q in cases:
        n = math.sqrt(sum(v * v for v in q))
        q = [v / n for v in q]
        got = capture.rotation_to_wxyz(matrix_of(q))
        if got[0] < 0:
            raise SystemExit(f"w < 0 for {q}: {got}")
        back = matrix_of(got)
        want = matrix_of(q)
        worst = max(worst, max(abs(back[i][j] - want[i][j]) for i in range(3) for j in range(3)))
    print(json.dumps({"cases": len(cases), "max_error": worst}))


def outfile_mode(d):
    path = os.path.join(d, "samples.toml")
    sample = capture.format_sample([0.0] * 7, [0.0, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0])
    results = {"new": capture.check_out(path, "eye-to-hand")}
    open(path, "w").close()
    results["empty"] = capture.check_out(path, "eye-to-hand")
    capture.append_sample(path, "eye-to-hand", sample)
    capture.append_sample(path, "eye-to-hand", sample)
    results["after_two"] = capture.check_out(path, "eye-to-hand")
    try:
        capture.check_out(path, "eye-in-hand")
        results["mismatch"] = "accepted"
    except ValueError as e:
        results["mismatch"] = str(e)
    bad = os.path.join(d, "no-setup.toml")
    with open(bad, "w") as f:
        f.write(sample)
    try:
        capture.check_out(bad, "eye-to-hand")
        results["no_setup"] = "accepted"
    except ValueError as e:
        results["no_setup"] = str(e)
    results["path"] = path
    print(json.dumps(results))


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "render":
        render_mode(sys.argv[2], sys.argv[3])
    elif len(sys.argv) == 3 and sys.argv[1] == "xarm":
        xarm_mode(sys.argv[2])
    elif len(sys.argv) == 2 and sys.argv[1] == "quaternions":
        quaternions_mode()
    elif len(sys.argv) == 3 and sys.argv[1] == "outfile":
        outfile_mode(sys.argv[2])
    else:
        sys.exit(__doc__)
