//! The calibration input files (TOML).
//!
//! Hand-eye samples, one `[[sample]]` per robot posture:
//!
//! ```toml
//! setup = "eye-to-hand"          # or "eye-in-hand"
//!
//! [[sample]]
//! # the flange (link 7) in the robot base: either a pose ...
//! flange_in_base = { translation_m = [0.40, 0.00, 0.40], rotation_wxyz = [0.0, 1.0, 0.0, 0.0] }
//! # ... or the xArm 7's joint angles, from which the flange pose is computed
//! # xarm_joints_rad = [0.0, -0.247, 0.0, 0.909, 0.0, 1.156, 0.0]
//! # the marker in the camera (any detector: an ArUco or ChArUco board pose, ...)
//! marker_in_camera = { translation_m = [0.02, -0.05, 0.61], rotation_wxyz = [0.1, 0.9, 0.3, 0.3] }
//! ```
//!
//! Point pairs, one `[[pair]]` per physical point (at least three, not on one line):
//!
//! ```toml
//! [[pair]]
//! camera_m = [0.012, -0.104, 0.655]   # the point in the camera frame
//! base_m = [0.500, 0.100, 0.020]      # the same point in the robot base
//! ```
//!
//! Unknown fields are refused (a misspelt field would otherwise be silently ignored).

use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};
use rt_controller::xarm::kinematics::{JOINTS, XARM7, forward};
use serde::Deserialize;

use crate::CalibrationError;
use crate::hand_eye::{Sample, Setup};
use crate::pose::{Transform, from_parts, nearest_rotation};

/// A pose as files write it.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Position (m).
    pub translation_m: [f64; 3],
    /// Orientation, a unit quaternion `(w, x, y, z)`.
    pub rotation_wxyz: [f64; 4],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HandEyeFile {
    setup: Setup,
    #[serde(rename = "sample", default)]
    samples: Vec<SampleSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SampleSpec {
    flange_in_base: Option<PoseSpec>,
    xarm_joints_rad: Option<Vec<f64>>,
    marker_in_camera: PoseSpec,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PairsFile {
    #[serde(rename = "pair", default)]
    pairs: Vec<PairSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PairSpec {
    camera_m: [f64; 3],
    base_m: [f64; 3],
}

fn read(path: &Path) -> Result<String, CalibrationError> {
    std::fs::read_to_string(path).map_err(|source| CalibrationError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn file_error(path: &Path, reason: impl std::fmt::Display) -> CalibrationError {
    CalibrationError::File {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// The xArm 7's flange (link 7) in its base for joint angles `q` (rad), refused outside
/// the joint limits.
pub fn flange_from_joints(q: &[f64; JOINTS]) -> Result<Transform, CalibrationError> {
    for (i, (v, s)) in q.iter().zip(XARM7.iter()).enumerate() {
        if !(v.is_finite() && *v >= s.lower_rad && *v <= s.upper_rad) {
            return Err(CalibrationError::BadPose {
                what: format!("joint {}", i + 1),
                reason: format!(
                    "{v} rad is outside the xArm 7's limits [{}, {}]",
                    s.lower_rad, s.upper_rad
                ),
            });
        }
    }
    let f = forward(q);
    let r = Matrix3::from_fn(|i, j| f.rotation[i][j]);
    // The table's rotations are products of exact rotations: orthonormal to rounding.
    let r = nearest_rotation(&r).unwrap_or_else(|| Rotation3::from_matrix_unchecked(r));
    Ok(Transform::from_parts(
        Translation3::from(f.position_m),
        UnitQuaternion::from_rotation_matrix(&r),
    ))
}

/// Parses a hand-eye samples file's text (`path` names it in errors).
pub fn parse_hand_eye(text: &str, path: &Path) -> Result<(Setup, Vec<Sample>), CalibrationError> {
    let file: HandEyeFile = toml::from_str(text).map_err(|e| file_error(path, e))?;
    let mut out = Vec::with_capacity(file.samples.len());
    for (i, s) in file.samples.iter().enumerate() {
        let in_sample = |e: CalibrationError| match e {
            CalibrationError::BadPose { what, reason } => {
                file_error(path, format!("sample {i} (from 0): {what}: {reason}"))
            }
            other => other,
        };
        let flange = match (&s.flange_in_base, &s.xarm_joints_rad) {
            (Some(p), None) => {
                from_parts("flange_in_base", p.translation_m, p.rotation_wxyz).map_err(in_sample)?
            }
            (None, Some(q)) => {
                let q: [f64; JOINTS] = q.as_slice().try_into().map_err(|_| {
                    file_error(
                        path,
                        format!(
                            "sample {i} (from 0): xarm_joints_rad has {} values, not {JOINTS}",
                            q.len()
                        ),
                    )
                })?;
                flange_from_joints(&q).map_err(in_sample)?
            }
            _ => {
                return Err(file_error(
                    path,
                    format!(
                        "sample {i} (from 0): give exactly one of flange_in_base and xarm_joints_rad"
                    ),
                ));
            }
        };
        let m = &s.marker_in_camera;
        let marker =
            from_parts("marker_in_camera", m.translation_m, m.rotation_wxyz).map_err(in_sample)?;
        out.push(Sample {
            flange_in_base: flange,
            marker_in_camera: marker,
        });
    }
    Ok((file.setup, out))
}

/// Reads a hand-eye samples file.
pub fn read_hand_eye(path: &Path) -> Result<(Setup, Vec<Sample>), CalibrationError> {
    parse_hand_eye(&read(path)?, path)
}

/// Parses a point-pairs file's text: the camera points and the base points, pair by pair.
#[allow(clippy::type_complexity, reason = "two parallel point lists")]
pub fn parse_point_pairs(
    text: &str,
    path: &Path,
) -> Result<(Vec<[f64; 3]>, Vec<[f64; 3]>), CalibrationError> {
    let file: PairsFile = toml::from_str(text).map_err(|e| file_error(path, e))?;
    for (i, p) in file.pairs.iter().enumerate() {
        for (name, v) in [("camera_m", &p.camera_m), ("base_m", &p.base_m)] {
            if let Some(x) = v.iter().find(|x| !x.is_finite() || x.abs() > 100.0) {
                return Err(file_error(
                    path,
                    format!("pair {i} (from 0): {name} holds {x} (finite, within ±100 m)"),
                ));
            }
        }
    }
    Ok(file.pairs.iter().map(|p| (p.camera_m, p.base_m)).unzip())
}

/// Reads a point-pairs file.
#[allow(clippy::type_complexity, reason = "two parallel point lists")]
pub fn read_point_pairs(path: &Path) -> Result<(Vec<[f64; 3]>, Vec<[f64; 3]>), CalibrationError> {
    parse_point_pairs(&read(path)?, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("s.toml")
    }

    #[test]
    fn flange_golden_values() {
        // shared/reference §3.5: at q = 0 the flange is at (0.206, 0, 0.1205) m pointing
        // down; at the menagerie home at ≈ (0.3999, 0, 0.3998) m.
        let t = flange_from_joints(&[0.0; 7]).unwrap();
        let v = t.translation.vector;
        assert!(
            (v - nalgebra::Vector3::new(0.206, 0.0, 0.1205)).norm() < 1e-12,
            "{v}"
        );
        let z = t.rotation * nalgebra::Vector3::z();
        assert!((z + nalgebra::Vector3::z()).norm() < 1e-12, "{z}");
        let home = flange_from_joints(&[0.0, -0.247, 0.0, 0.909, 0.0, 1.15644, 0.0]).unwrap();
        let v = home.translation.vector;
        assert!(
            (v - nalgebra::Vector3::new(0.3999, 0.0, 0.3998)).norm() < 5e-4,
            "{v}"
        );
        let e = flange_from_joints(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 7.0]).unwrap_err();
        assert!(
            e.to_string().starts_with("joint 7: 7 rad is outside"),
            "{e}"
        );
    }

    #[test]
    fn a_samples_file() {
        let text = r#"
setup = "eye-in-hand"
[[sample]]
flange_in_base = { translation_m = [0.4, 0.0, 0.4], rotation_wxyz = [0.0, 1.0, 0.0, 0.0] }
marker_in_camera = { translation_m = [0.0, 0.0, 0.5], rotation_wxyz = [1.0, 0.0, 0.0, 0.0] }
[[sample]]
xarm_joints_rad = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
marker_in_camera = { translation_m = [0.1, 0.0, 0.5], rotation_wxyz = [1.0, 0.0, 0.0, 0.0] }
"#;
        let (setup, s) = parse_hand_eye(text, p()).unwrap();
        assert_eq!(setup, Setup::EyeInHand);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].flange_in_base.translation.vector.z, 0.4);
        assert!((s[1].flange_in_base.translation.vector.x - 0.206).abs() < 1e-12);
    }

    #[test]
    fn bad_samples_files() {
        let marker = "marker_in_camera = { translation_m = [0.0, 0.0, 0.5], rotation_wxyz = [1.0, 0.0, 0.0, 0.0] }";
        let cases = [
            (format!("setup = \"eye-to-hand\"\n[[sample]]\n{marker}\n"), "give exactly one of"),
            (
                format!("setup = \"eye-to-hand\"\n[[sample]]\nxarm_joints_rad = [0.0, 0.0]\n{marker}\n"),
                "xarm_joints_rad has 2 values, not 7",
            ),
            (
                format!("setup = \"eye-to-hand\"\n[[sample]]\nxarm_joints_rad = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 9.0]\n{marker}\n"),
                "sample 0 (from 0): joint 7: 9 rad is outside",
            ),
            (
                "setup = \"eye-to-hand\"\n[[sample]]\nxarm_joints_rad = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\nmarker_in_camera = { translation_m = [0.0, 0.0, 0.5], rotation_wxyz = [2.0, 0.0, 0.0, 0.0] }\n".into(),
                "sample 0 (from 0): marker_in_camera: rotation_wxyz has norm 2",
            ),
            (format!("setup = \"sideways\"\n[[sample]]\n{marker}\n"), "unknown variant `sideways`"),
            (
                format!("setup = \"eye-to-hand\"\n[[sample]]\nflange = 1\n{marker}\n"),
                "unknown field `flange`",
            ),
            ("setup = \"eye-to-hand\"\n[[sample]\n".into(), "s.toml"),
        ];
        for (text, want) in cases {
            let e = parse_hand_eye(&text, p()).unwrap_err();
            assert!(e.to_string().contains(want), "{e} (wanted {want:?})");
            assert!(e.to_string().starts_with("s.toml: "), "{e}");
        }
    }

    #[test]
    fn point_pairs() {
        let text = "[[pair]]\ncamera_m = [0.0, 0.0, 0.6]\nbase_m = [0.5, 0.1, 0.0]\n\
                    [[pair]]\ncamera_m = [0.1, 0.0, 0.6]\nbase_m = [0.6, 0.1, 0.0]\n";
        let (a, b) = parse_point_pairs(text, p()).unwrap();
        assert_eq!(a, vec![[0.0, 0.0, 0.6], [0.1, 0.0, 0.6]]);
        assert_eq!(b, vec![[0.5, 0.1, 0.0], [0.6, 0.1, 0.0]]);
        let e = parse_point_pairs(
            "[[pair]]\ncamera_m = [0.0, 0.0, nan]\nbase_m = [0.0, 0.0, 0.0]\n",
            p(),
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("pair 0 (from 0): camera_m holds NaN"),
            "{e}"
        );
        let e = parse_point_pairs(
            "[[pair]]\ncamera_m = [0.0, 0.0]\nbase_m = [0.0, 0.0, 0.0]\n",
            p(),
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("s.toml: "), "{e}");
        let e = read_point_pairs(Path::new("/nonexistent/pairs.toml")).unwrap_err();
        assert!(matches!(e, CalibrationError::Io { .. }), "{e}");
    }
}
