#!/usr/bin/env python3
"""Hand-eye samples for `dexmulti calibrate hand-eye`: the xArm 7's joint angles (from
xarm-python-sdk) paired with the pose of a ChArUco board seen by a RealSense camera
(OpenCV's ArUco module).

  python3 dexmulti_calib_capture.py --xarm 192.168.1.208 --serial 233722070001 \\
      --board 7x5 --square-m 0.03 --marker-m 0.022 --dictionary DICT_5X5_100 \\
      --setup eye-to-hand --out samples.toml

Mount the board rigidly on the flange (eye-to-hand) or on the table (eye-in-hand).
Move the arm to a posture (manual mode, or the pendant), keep it still, press Enter:
the script reads the joints, grabs a colour frame, finds the board and appends one
[[sample]] to --out. `q` then Enter (or Ctrl-D, Ctrl-C) stops. A view with fewer than
--min-corners board corners, corners on one line, or a reprojection error above
--max-reprojection-px is not captured, and the reason is printed. An existing --out is
appended to only if its `setup` is the same. Turn the flange about different
axes, by 20-60 degrees between postures; 10-20 samples are enough.

Units: metres and radians. The board frame is OpenCV's: origin at the board's outer
corner (that of its first square), x along the columns, y along the rows, z out of the
back of the board. The colour stream's distortion model must be none or Brown-Conrady
(the D400 colour streams'); the fisheye models are refused. The file is the calibration crate's samples format (docs/calibration.md).

The functions below the command line are used on their own by the tests
(tests/python/calib_capture_peer.py): board_pose on synthetic views of a board, and
read_xarm_joints against the dexmulti xArm emulator.
"""
import argparse
import math
import os
import sys


def make_board(cols, rows, square_m, marker_m, dictionary):
    """An OpenCV ChArUco board of cols x rows squares."""
    import cv2
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    return cv2.aruco.CharucoBoard((cols, rows), square_m, marker_m, d)


def rotation_to_wxyz(r):
    """The unit quaternion (w, x, y, z), w >= 0, of a 3x3 rotation matrix (nested lists
    or an array), by the largest-diagonal branch (stable for every rotation)."""
    m = [[float(r[i][j]) for j in range(3)] for i in range(3)]
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = [0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s]
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2]) * 2.0
        q = [(m[2][1] - m[1][2]) / s, 0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s]
    elif m[1][1] > m[2][2]:
        s = math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2]) * 2.0
        q = [(m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s]
    else:
        s = math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1]) * 2.0
        q = [(m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s]
    n = math.sqrt(sum(v * v for v in q))
    q = [v / n for v in q]
    return q if q[0] >= 0.0 else [-v for v in q]


def board_pose(gray, board, camera_matrix, distortion, min_corners=6, max_reprojection_px=1.0):
    """The board in the camera: (translation_m, rotation_wxyz, corners found, RMS
    reprojection error in pixels). Raises ValueError with the reason when the board is
    not found well enough to trust the pose."""
    import cv2
    import numpy as np
    if min_corners < 4:
        raise ValueError(f"min_corners {min_corners}: a pose needs at least 4 corners")
    detector = cv2.aruco.CharucoDetector(board)
    corners, ids, _, _ = detector.detectBoard(gray)
    found = 0 if ids is None else len(ids)
    if found < min_corners:
        raise ValueError(f"{found} board corners found, at least {min_corners} needed")
    obj, img = board.matchImagePoints(corners, ids)
    obj = obj.reshape(-1, 3).astype(np.float64)
    img = img.reshape(-1, 2).astype(np.float64)
    # Corners along one line leave the board's tilt about that line free.
    centred = obj[:, :2] - obj[:, :2].mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[1] < 1e-3 * sv[0]:
        raise ValueError(f"the {found} corners found lie on one line")
    k = np.asarray(camera_matrix, dtype=np.float64)
    dist = None if distortion is None else np.asarray(distortion, dtype=np.float64)
    try:
        ok, rvec, tvec = cv2.solvePnP(obj, img, k, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    except cv2.error as e:
        raise ValueError(f"solvePnP failed: {e}") from e
    if not ok:
        raise ValueError("solvePnP found no pose")
    projected, _ = cv2.projectPoints(obj, rvec, tvec, k, dist)
    rms_px = float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - img) ** 2, axis=1))))
    if not rms_px <= max_reprojection_px:
        raise ValueError(f"reprojection error {rms_px:.2f} px, at most {max_reprojection_px} px")
    r, _ = cv2.Rodrigues(rvec)
    t = [float(v) for v in tvec.reshape(3)]
    if not all(math.isfinite(v) for v in t) or t[2] <= 0.0:
        raise ValueError(f"the pose puts the board at {t} m, not in front of the camera")
    return t, rotation_to_wxyz(r), found, rms_px


def read_xarm_joints(arm):
    """The xArm 7's seven joint angles (rad) through an XArmAPI connection."""
    axis = getattr(arm, "axis", 7)
    if axis != 7:
        raise RuntimeError(f"the arm reports {axis} axes; this is for the xArm 7")
    code, angles = arm.get_servo_angle(is_radian=True)
    if code != 0:
        raise RuntimeError(f"get_servo_angle returned code {code}")
    q = [float(v) for v in angles[:7]]
    if len(q) != 7 or not all(math.isfinite(v) for v in q):
        raise RuntimeError(f"get_servo_angle returned {angles}")
    return q


def format_sample(joints_rad, translation_m, rotation_wxyz, comment=""):
    """One [[sample]] of the samples file (repr keeps every float's digits)."""
    def arr(v):
        return "[" + ", ".join(repr(float(x)) for x in v) + "]"
    head = f"\n[[sample]]{'  # ' + comment if comment else ''}\n"
    return (head + f"xarm_joints_rad = {arr(joints_rad)}\n"
            f"marker_in_camera = {{ translation_m = {arr(translation_m)}, "
            f"rotation_wxyz = {arr(rotation_wxyz)} }}\n")


def existing_setup(path):
    """The `setup` of an existing samples file; None when there is no file or it is
    empty. Raises ValueError when the file has samples but no setup line."""
    import re
    if not os.path.exists(path) or os.path.getsize(path) == 0:
        return None
    with open(path, encoding="utf-8") as f:
        text = f.read()
    m = re.search(r'^setup\s*=\s*"([^"]*)"', text, re.MULTILINE)
    if not m:
        raise ValueError(f"{path} exists but has no setup line")
    return m.group(1)


def check_out(path, setup):
    """Refuses to mix sessions: an existing samples file must have the same setup.
    Returns how many samples it already holds."""
    found = existing_setup(path)
    if found is None:
        return 0
    if found != setup:
        raise ValueError(f"{path} holds {found} samples; this session is {setup}: "
                         "use another --out")
    with open(path, encoding="utf-8") as f:
        return sum(1 for line in f if line.startswith("[[sample]]"))


def append_sample(path, setup, text):
    """Appends a sample to the samples file (its `setup` line first when the file is new
    or empty), synced so that a capture session killed later keeps every sample taken."""
    new = existing_setup(path) is None
    with open(path, "a", encoding="utf-8") as f:
        if new:
            f.write(f'setup = "{setup}"\n')
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def realsense_colour(serial):
    """A started RealSense colour stream: (pipeline, 3x3 camera matrix, distortion).
    Refuses distortion models OpenCV's pinhole model does not share."""
    import pyrealsense2 as rs
    cfg = rs.config()
    cfg.enable_device(serial)
    cfg.enable_stream(rs.stream.color, 1280, 720, rs.format.bgr8, 30)
    pipe = rs.pipeline()
    prof = pipe.start(cfg)
    i = prof.get_stream(rs.stream.color).as_video_stream_profile().intrinsics
    model = str(i.model).split(".")[-1]
    coeffs = list(i.coeffs)
    print(f"colour intrinsics: fx {i.fx:.2f} fy {i.fy:.2f} cx {i.ppx:.2f} cy {i.ppy:.2f}, "
          f"{model} {coeffs}")
    if model in ("kannala_brandt4", "ftheta"):
        pipe.stop()
        raise RuntimeError(f"the colour stream's {model} distortion is not OpenCV's pinhole model")
    if model == "inverse_brown_conrady" and any(coeffs):
        print("warning: inverse Brown-Conrady coefficients used as OpenCV's (forward) ones")
    k = [[i.fx, 0.0, i.ppx], [0.0, i.fy, i.ppy], [0.0, 0.0, 1.0]]
    return pipe, k, coeffs


def capture_one(arm, pipe, board, k, dist, a):
    """One capture: the sample's TOML and a line saying what was captured."""
    import cv2
    import numpy as np
    q = read_xarm_joints(arm)
    for _ in range(5):  # drop frames queued while the arm was moving
        frame = pipe.wait_for_frames().get_color_frame()
    gray = cv2.cvtColor(np.asanyarray(frame.get_data()), cv2.COLOR_BGR2GRAY)
    t, w, n, px = board_pose(gray, board, k, dist, a.min_corners, a.max_reprojection_px)
    note = f"{n} corners, reprojection {px:.2f} px"
    return format_sample(q, t, w, note), f"board at {[round(v, 4) for v in t]} m, {note}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--xarm", required=True, help="the xArm controller's address")
    ap.add_argument("--serial", required=True, help="the RealSense camera's serial")
    ap.add_argument("--board", default="7x5", help="squares, COLSxROWS (default 7x5)")
    ap.add_argument("--square-m", type=float, required=True, help="square side (m)")
    ap.add_argument("--marker-m", type=float, required=True, help="marker side (m)")
    ap.add_argument("--dictionary", default="DICT_5X5_100", help="ArUco dictionary name")
    ap.add_argument("--setup", choices=["eye-to-hand", "eye-in-hand"], default="eye-to-hand")
    ap.add_argument("--min-corners", type=int, default=10, help="at least 4 (default 10)")
    ap.add_argument("--max-reprojection-px", type=float, default=1.0)
    ap.add_argument("--out", required=True, help="the samples file (appended to)")
    a = ap.parse_args()
    try:
        cols, rows = (int(v) for v in a.board.lower().split("x"))
    except ValueError:
        sys.exit(f"--board {a.board!r}: expected COLSxROWS, e.g. 7x5")
    if cols < 2 or rows < 2:
        sys.exit(f"--board {a.board!r}: at least 2x2 squares")
    if not (0.0 < a.marker_m < a.square_m < 1.0):
        sys.exit("--marker-m must be positive and smaller than --square-m (< 1 m)")
    if a.min_corners < 4:
        sys.exit("--min-corners must be at least 4")
    import cv2
    if not hasattr(cv2.aruco, a.dictionary):
        sys.exit(f"--dictionary {a.dictionary!r} is not an OpenCV ArUco dictionary")
    try:
        taken = check_out(a.out, a.setup)
    except ValueError as e:
        sys.exit(str(e))
    from xarm.wrapper import XArmAPI
    board = make_board(cols, rows, a.square_m, a.marker_m, a.dictionary)
    pipe, k, dist = realsense_colour(a.serial)
    try:
        arm = XArmAPI(a.xarm)
        try:
            while True:
                try:
                    line = input(f"[{taken} in {a.out}] Enter to capture, q to stop: ")
                except (EOFError, KeyboardInterrupt):
                    print()
                    break
                if line.strip().lower() == "q":
                    break
                try:
                    text, said = capture_one(arm, pipe, board, k, dist, a)
                except (ValueError, RuntimeError) as e:
                    print(f"not captured: {e}")
                    continue
                append_sample(a.out, a.setup, text)
                taken += 1
                print(f"captured: {said}")
        finally:
            arm.disconnect()
    finally:
        pipe.stop()
    print(f"{taken} samples in {a.out}; next: dexmulti calibrate hand-eye --samples {a.out}")


if __name__ == "__main__":
    main()
