//! Pinhole camera model with optional Brown-Conrady distortion, and the camera-to-base
//! extrinsic transform.
//!
//! Frames and units: the camera frame is the optical frame of OpenCV and RealSense (x right,
//! y down, z forward along the optical axis, metres). Pixel `(u, v)` is column `u`, row `v`,
//! with pixel centres at integer coordinates, and `fx, fy, cx, cy` in pixels. Depth is the
//! z coordinate (not the ray length), as RealSense reports it. The extrinsic maps camera
//! points into the robot base frame: `p_base = R p_cam + t`.
//!
//! Distortion uses OpenCV's order `(k1, k2, p1, p2, k3)`, applied to normalised image
//! coordinates. Back-projection inverts it per pixel by fixed-point iteration once, when the
//! model is built ([`CameraModel::new`] tabulates the ray of every pixel).

use serde::{Deserialize, Serialize};

use super::Point3;

/// Why a camera description or an image is unusable.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    /// A calibration value is out of range.
    #[error("invalid camera calibration: {0}")]
    InvalidCalibration(String),
    /// An image does not have the size the calibration announces.
    #[error("view {view}: {what} is {got_w}x{got_h}, calibration says {want_w}x{want_h}")]
    WrongSize {
        /// View (camera name).
        view: String,
        /// Which image.
        what: &'static str,
        /// Size received.
        got_w: u32,
        /// Size received.
        got_h: u32,
        /// Size expected.
        want_w: u32,
        /// Size expected.
        want_h: u32,
    },
    /// An image buffer's length does not match its declared width and height.
    #[error("view {view}: {what} has {got} values, {width}x{height} needs {want}")]
    BadBuffer {
        /// View (camera name).
        view: String,
        /// Which image.
        what: &'static str,
        /// Declared width.
        width: u32,
        /// Declared height.
        height: u32,
        /// Values present.
        got: usize,
        /// Values needed.
        want: usize,
    },
    /// A view carries no calibration and none is configured for its camera.
    #[error("view {view}: no calibration in the frame and no camera of that name in the config")]
    MissingCalibration {
        /// View (camera name).
        view: String,
    },
    /// A mask has no pixel set.
    #[error("view {view}: mask of object {label:?} is empty")]
    EmptyMask {
        /// View (camera name).
        view: String,
        /// Object label.
        label: String,
    },
    /// No view gave a single valid depth pixel for an object.
    #[error("object {label:?}: no valid depth inside its masks in any view")]
    NoValidDepth {
        /// Object label.
        label: String,
    },
}

/// Intrinsic calibration of one depth camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    /// Image width (pixels).
    pub width_px: u32,
    /// Image height (pixels).
    pub height_px: u32,
    /// Focal length along u (pixels).
    pub fx_px: f64,
    /// Focal length along v (pixels).
    pub fy_px: f64,
    /// Principal point u (pixels).
    pub cx_px: f64,
    /// Principal point v (pixels).
    pub cy_px: f64,
    /// Metres per unit of a 16-bit depth image (RealSense D4xx: 0.001, L515: 0.00025).
    pub depth_scale_m_per_unit: f64,
    /// Brown-Conrady `(k1, k2, p1, p2, k3)`; `None` for an undistorted image.
    #[serde(default)]
    pub distortion: Option<[f64; 5]>,
}

impl Intrinsics {
    /// Checks sizes, focal lengths and scale.
    pub fn validate(&self) -> Result<(), CameraError> {
        let bad = |m: String| Err(CameraError::InvalidCalibration(m));
        if self.width_px == 0
            || self.height_px == 0
            || self.width_px > 16384
            || self.height_px > 16384
        {
            return bad(format!("image size {}x{}", self.width_px, self.height_px));
        }
        for (n, v) in [
            ("fx_px", self.fx_px),
            ("fy_px", self.fy_px),
            ("depth_scale_m_per_unit", self.depth_scale_m_per_unit),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{n} = {v}"));
            }
        }
        if !(self.cx_px.is_finite() && self.cy_px.is_finite()) {
            return bad("principal point not finite".into());
        }
        if self
            .distortion
            .is_some_and(|d| d.iter().any(|v| !v.is_finite()))
        {
            return bad("distortion not finite".into());
        }
        Ok(())
    }

    /// Distorted normalised coordinates of undistorted ones (OpenCV model).
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let Some([k1, k2, p1, p2, k3]) = self.distortion else {
            return (x, y);
        };
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Undistorted normalised coordinates of distorted ones (fixed-point iteration; exact
    /// for no distortion).
    pub fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        if self.distortion.is_none() {
            return (xd, yd);
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..30 {
            let (dx, dy) = self.distort(x, y);
            let (nx, ny) = (x + (xd - dx), y + (yd - dy));
            let done = (nx - x).abs() < 1e-14 && (ny - y).abs() < 1e-14;
            (x, y) = (nx, ny);
            if done {
                break;
            }
        }
        (x, y)
    }

    /// Pixel of a camera-frame point (None behind the camera).
    pub fn project(&self, p: Point3) -> Option<(f64, f64)> {
        if p[2] <= 0.0 {
            return None;
        }
        let (xd, yd) = self.distort(p[0] / p[2], p[1] / p[2]);
        Some((self.fx_px * xd + self.cx_px, self.fy_px * yd + self.cy_px))
    }
}

/// A rigid transform from the camera frame to the robot base frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Extrinsics {
    /// Rotation `R` (row-major), camera axes expressed in the base frame.
    pub rotation: [[f64; 3]; 3],
    /// Translation `t` (m): the camera origin in the base frame.
    pub translation_m: [f64; 3],
}

impl Extrinsics {
    /// The identity (camera frame = base frame).
    pub fn identity() -> Self {
        Self {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation_m: [0.0; 3],
        }
    }

    /// A camera at `eye` looking at `target`, with image "up" (−y) as close to `up` as
    /// possible (all in the base frame, metres).
    pub fn look_at(eye: Point3, target: Point3, up: Point3) -> Result<Self, CameraError> {
        let sub = |a: Point3, b: Point3| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let cross = |a: Point3, b: Point3| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let unit = |a: Point3| {
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if n > 1e-12 && n.is_finite() {
                Ok([a[0] / n, a[1] / n, a[2] / n])
            } else {
                Err(CameraError::InvalidCalibration("degenerate look-at".into()))
            }
        };
        let z = unit(sub(target, eye))?;
        // x = y × z with y ≈ −up (image down), so x = (−up) × z.
        let x = unit(cross([-up[0], -up[1], -up[2]], z))?;
        let y = cross(z, x);
        Ok(Self {
            rotation: [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]],
            translation_m: eye,
        })
    }

    /// Checks that the rotation is orthonormal with determinant +1 (to 1e-6).
    pub fn validate(&self) -> Result<(), CameraError> {
        let r = &self.rotation;
        if r.iter()
            .flatten()
            .chain(&self.translation_m)
            .any(|v| !v.is_finite())
        {
            return Err(CameraError::InvalidCalibration(
                "extrinsics not finite".into(),
            ));
        }
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (dot - want).abs() > 1e-6 {
                    return Err(CameraError::InvalidCalibration(format!(
                        "rotation is not orthonormal (column {i}·{j} = {dot})"
                    )));
                }
            }
        }
        let det = crate::kinematics::transform::det3(r);
        if (det - 1.0).abs() > 1e-6 {
            return Err(CameraError::InvalidCalibration(format!(
                "rotation determinant {det}"
            )));
        }
        Ok(())
    }

    /// Camera-frame point to base frame.
    #[inline]
    pub fn to_base(&self, p: Point3) -> Point3 {
        let r = &self.rotation;
        let t = &self.translation_m;
        [
            r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2] + t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2] + t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2] + t[2],
        ]
    }

    /// Camera-frame direction to base frame.
    #[inline]
    pub fn rotate(&self, v: Point3) -> Point3 {
        let r = &self.rotation;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }

    /// Base-frame point to camera frame.
    #[inline]
    pub fn to_camera(&self, p: Point3) -> Point3 {
        let r = &self.rotation;
        let d = [
            p[0] - self.translation_m[0],
            p[1] - self.translation_m[1],
            p[2] - self.translation_m[2],
        ];
        [
            r[0][0] * d[0] + r[1][0] * d[1] + r[2][0] * d[2],
            r[0][1] * d[0] + r[1][1] * d[1] + r[2][1] * d[2],
            r[0][2] * d[0] + r[1][2] * d[1] + r[2][2] * d[2],
        ]
    }
}

/// A named, calibrated camera as configured in the cell file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Camera name (e.g. the RealSense serial number); frames refer to it.
    pub name: String,
    /// Intrinsic calibration.
    pub intrinsics: Intrinsics,
    /// Camera-to-base transform.
    pub extrinsics: Extrinsics,
}

impl CameraConfig {
    /// Validates both calibrations.
    pub fn validate(&self) -> Result<(), CameraError> {
        self.intrinsics.validate()?;
        self.extrinsics.validate()
    }
}

/// A camera ready for back-projection and rendering: the normalised ray `(x/z, y/z)` of
/// every pixel, tabulated once.
#[derive(Debug, Clone)]
pub struct CameraModel {
    /// Calibration.
    pub config: CameraConfig,
    rays: Vec<[f64; 2]>,
}

impl CameraModel {
    /// Validates the calibration and tabulates the pixel rays.
    pub fn new(config: CameraConfig) -> Result<Self, CameraError> {
        config.validate()?;
        let k = &config.intrinsics;
        let mut rays = Vec::with_capacity(k.width_px as usize * k.height_px as usize);
        for v in 0..k.height_px {
            for u in 0..k.width_px {
                let xd = (f64::from(u) - k.cx_px) / k.fx_px;
                let yd = (f64::from(v) - k.cy_px) / k.fy_px;
                let (x, y) = k.undistort(xd, yd);
                rays.push([x, y]);
            }
        }
        Ok(Self { config, rays })
    }

    /// Normalised ray `(x/z, y/z)` of pixel index `i = v * width + u`.
    #[inline]
    pub fn ray(&self, i: usize) -> [f64; 2] {
        self.rays[i]
    }

    /// Camera-frame point of pixel index `i` at depth `z` metres.
    #[inline]
    pub fn unproject(&self, i: usize, z: f64) -> Point3 {
        let [x, y] = self.rays[i];
        [x * z, y * z, z]
    }

    /// Image size (pixels).
    pub fn size(&self) -> (u32, u32) {
        (
            self.config.intrinsics.width_px,
            self.config.intrinsics.height_px,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn d435(distortion: Option<[f64; 5]>) -> Intrinsics {
        Intrinsics {
            width_px: 64,
            height_px: 48,
            fx_px: 60.0,
            fy_px: 61.0,
            cx_px: 31.5,
            cy_px: 23.7,
            depth_scale_m_per_unit: 0.001,
            distortion,
        }
    }

    #[test]
    fn project_inverts_unproject_with_and_without_distortion() {
        for dist in [None, Some([0.1, -0.05, 0.001, -0.002, 0.01])] {
            let cfg = CameraConfig {
                name: "c".into(),
                intrinsics: d435(dist),
                extrinsics: Extrinsics::identity(),
            };
            let m = CameraModel::new(cfg).unwrap();
            for (u, v) in [(0u32, 0u32), (10, 40), (63, 47), (31, 23)] {
                let i = (v * 64 + u) as usize;
                let p = m.unproject(i, 0.8);
                let (pu, pv) = m.config.intrinsics.project(p).unwrap();
                assert!((pu - f64::from(u)).abs() < 1e-9 && (pv - f64::from(v)).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn extrinsics_round_trip_and_look_at() {
        let e = Extrinsics::look_at([1.0, 0.5, 0.8], [0.5, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
        e.validate().unwrap();
        let p = [0.3, -0.2, 0.1];
        let q = e.to_base(e.to_camera(p));
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() < 1e-12);
        }
        // The target lies on the optical axis.
        let c = e.to_camera([0.5, 0.0, 0.0]);
        assert!(c[0].abs() < 1e-12 && c[1].abs() < 1e-12 && c[2] > 0.0);
        // Image up (-y) points to +z of the base.
        let up = e.to_base([0.0, -1.0, 0.0]);
        assert!(up[2] - e.translation_m[2] > 0.0);
        assert!(Extrinsics::look_at([0.0; 3], [0.0; 3], [0.0, 0.0, 1.0]).is_err());
    }

    #[test]
    fn invalid_calibration_is_rejected() {
        let mut k = d435(None);
        k.fx_px = 0.0;
        assert!(k.validate().is_err());
        let mut k = d435(None);
        k.width_px = 0;
        assert!(k.validate().is_err());
        let mut e = Extrinsics::identity();
        e.rotation[0][0] = 2.0;
        assert!(e.validate().is_err());
        let mut e = Extrinsics::identity();
        e.rotation[2][2] = -1.0;
        assert!(e.validate().is_err(), "reflection");
    }
}
