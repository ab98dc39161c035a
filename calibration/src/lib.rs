//! dexmulti cell calibration.
//!
//! - [`register`]: a camera's pose in the robot base from point pairs (the same physical
//!   points seen in the camera and touched or known in the base frame), by the SVD
//!   solution of the orthogonal Procrustes problem (Kabsch), with residuals.
//! - [`hand_eye`]: hand-eye calibration, `A·X = X·B`, for a fixed camera watching a marker
//!   on the flange (eye-to-hand) or a camera on the flange watching a fixed marker
//!   (eye-in-hand); rotation by Park and Martin's axis alignment, translation by linear
//!   least squares; the marker's pose and per-sample residuals come with it.
//! - [`samples`]: the TOML files the solvers read (flange poses or xArm 7 joint angles,
//!   marker detections, point pairs).
//! - [`extrinsics`]: the camera sidecar's extrinsics file (`cams.json`: serial → 4 × 4
//!   camera-to-base matrix, metres, row-major), updated one camera at a time.
//!
//! Units: metres and radians; rotations are unit quaternions `(w, x, y, z)` in files and
//! `nalgebra` isometries in code. A transform named `a_in_b` maps coordinates in frame `a`
//! to frame `b` (so `camera_in_base` is the camera-to-base matrix the sidecar wants).

pub mod error;
pub mod extrinsics;
pub mod hand_eye;
pub mod pose;
pub mod register;
pub mod samples;

pub use error::CalibrationError;
pub use pose::Transform;
