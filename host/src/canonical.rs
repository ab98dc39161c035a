//! The canonical object frame of the method (DESIGN.md step 2): centroid `c`, yaw `ψ`
//! from PCA of the cloud's horizontal (xy) projection, and the maps between the robot
//! base frame and the canonical frame,
//!
//! ```text
//! p_canon = R_z(-ψ) (p - c)          p = c + R_z(ψ) p_canon
//! ```
//!
//! applied to points, to TCP poses (position and orientation) and, unchanged, to hand
//! joint targets (they are already object-independent). Skills (segmentation), the
//! estimator's yaw measurement and alignment all use this one module.
//!
//! # Yaw and its sign rule
//!
//! PCA gives the principal axis of the 2 x 2 population covariance of the xy
//! coordinates only up to sign. The sign is fixed so that the third central moment of
//! the points' projections onto the axis is positive (the long tail points along +axis);
//! when that moment is too small to trust (`|m3| <= SKEW_TOLERANCE * σ^3`, symmetric
//! footprints), the axis with a non-negative x component is chosen (yaw in (-π/2, π/2]).
//! Either way the result is a deterministic function of the point set, independent of
//! point order. A symmetric footprint is still ambiguous by π: the estimator resolves
//! that against its prediction and retrieval tries both hypotheses.
//!
//! # Observability
//!
//! `anisotropy = (λ1 - λ2) / (λ1 + λ2)` of the xy covariance (0 for a round footprint, 1
//! for a line). It is the cloud half of the yaw observability score; the estimator adds
//! its filter variance and hysteresis (reference §2.5: on at 0.30, off at 0.15).
//!
//! Units: metres and radians; yaw is about the base z axis, wrapped to (-π, π].

use std::f64::consts::PI;

/// A point or vector in metres.
pub type Point3 = [f64; 3];
/// A unit quaternion (w, x, y, z), the same convention as `rt_controller::math`.
pub type Quat = [f64; 4];

/// Relative size of the third central moment below which the skewness sign rule is not
/// trusted and the fallback rule decides.
pub const SKEW_TOLERANCE: f64 = 0.05;

/// What PCA of the horizontal projection says about a cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HorizontalPca {
    /// Mean of the points (m), all three coordinates.
    pub centroid: Point3,
    /// Yaw of the signed principal axis (rad, (-π, π]).
    pub yaw_rad: f64,
    /// Larger eigenvalue of the xy covariance (m²).
    pub lambda_major_m2: f64,
    /// Smaller eigenvalue of the xy covariance (m²).
    pub lambda_minor_m2: f64,
    /// (λ1 - λ2) / (λ1 + λ2), in [0, 1]; 0 for a degenerate cloud.
    pub anisotropy: f64,
    /// Whether the skewness rule fixed the axis sign (false: the x >= 0 fallback did).
    pub sign_from_skew: bool,
}

/// Why a canonical frame could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CanonicalError {
    /// The cloud has no points.
    #[error("the cloud is empty")]
    Empty,
    /// A coordinate is NaN or infinite.
    #[error("point {index} is not finite")]
    NonFinite {
        /// Index of the first bad point.
        index: usize,
    },
    /// A coordinate is so large that squared distances would overflow (as the
    /// perception filters refuse, `perception::FilterError::CoordinateOutOfRange`).
    #[error(
        "point {index} has coordinate {value:e} m, beyond ±{limit_m:e} m where squared distances overflow"
    )]
    OutOfRange {
        /// Index of the first such point.
        index: usize,
        /// The coordinate (metres).
        value: f64,
        /// The largest magnitude accepted (metres).
        limit_m: f64,
    },
}

/// Wrap an angle to (-π, π].
pub fn wrap_angle(angle_rad: f64) -> f64 {
    let wrapped = (angle_rad + PI).rem_euclid(2.0 * PI) - PI;
    // rem_euclid maps the upper end to -π; the convention here keeps +π.
    if wrapped <= -PI {
        wrapped + 2.0 * PI
    } else {
        wrapped
    }
}

/// PCA of the horizontal projection, with the sign rule of the module docs.
pub fn horizontal_pca(points: &[Point3]) -> Result<HorizontalPca, CanonicalError> {
    if points.is_empty() {
        return Err(CanonicalError::Empty);
    }
    if let Some(index) = points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(CanonicalError::NonFinite { index });
    }
    if let Some((index, value)) = crate::perception::first_out_of_range(points) {
        return Err(CanonicalError::OutOfRange {
            index,
            value,
            limit_m: crate::perception::MAX_ABS_COORDINATE_M,
        });
    }
    let n = points.len() as f64;
    let mut centroid = [0.0; 3];
    for p in points {
        for a in 0..3 {
            centroid[a] += p[a];
        }
    }
    centroid = centroid.map(|v| v / n);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - centroid[0], p[1] - centroid[1]);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    let (sxx, syy, sxy) = (sxx / n, syy / n, sxy / n);
    // Closed-form eigen-decomposition of the symmetric 2 x 2 covariance.
    let half_trace = 0.5 * (sxx + syy);
    let radius = (0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy).sqrt();
    let lambda_major = half_trace + radius;
    let lambda_minor = (half_trace - radius).max(0.0);
    let axis_angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let anisotropy = if lambda_major + lambda_minor > 0.0 {
        ((lambda_major - lambda_minor) / (lambda_major + lambda_minor)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (c, s) = (axis_angle.cos(), axis_angle.sin());
    let mut m3 = 0.0;
    for p in points {
        let t = (p[0] - centroid[0]) * c + (p[1] - centroid[1]) * s;
        m3 += t * t * t;
    }
    let m3 = m3 / n;
    let sigma3 = lambda_major.max(0.0).powf(1.5);
    let sign_from_skew = sigma3 > 0.0 && m3.abs() > SKEW_TOLERANCE * sigma3;
    let yaw = if sign_from_skew {
        if m3 > 0.0 {
            axis_angle
        } else {
            axis_angle + PI
        }
    } else {
        // atan2/2 lies in [-π/2, π/2]; keep the x >= 0 half-plane, +π/2 at the boundary.
        if axis_angle <= -PI / 2.0 {
            axis_angle + PI
        } else {
            axis_angle
        }
    };
    Ok(HorizontalPca {
        centroid,
        yaw_rad: wrap_angle(yaw),
        lambda_major_m2: lambda_major,
        lambda_minor_m2: lambda_minor,
        anisotropy,
        sign_from_skew,
    })
}

/// A canonical object frame: centroid and yaw in the robot base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectFrame {
    /// Origin (m).
    pub centroid: Point3,
    /// Rotation about the base z axis (rad).
    pub yaw_rad: f64,
}

/// R_z(θ) v.
pub fn rotate_z(v: &Point3, angle_rad: f64) -> Point3 {
    let (s, c) = angle_rad.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

/// The quaternion of R_z(θ).
pub fn quat_z(angle_rad: f64) -> Quat {
    let (s, c) = (0.5 * angle_rad).sin_cos();
    [c, 0.0, 0.0, s]
}

/// Hamilton product a·b of (w, x, y, z) quaternions.
pub fn quat_mul(a: &Quat, b: &Quat) -> Quat {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

impl ObjectFrame {
    /// The frame PCA gives a cloud.
    pub fn of_cloud(points: &[Point3]) -> Result<Self, CanonicalError> {
        let pca = horizontal_pca(points)?;
        Ok(Self {
            centroid: pca.centroid,
            yaw_rad: pca.yaw_rad,
        })
    }

    /// Base frame -> canonical: R_z(-ψ)(p - c).
    pub fn to_canonical(&self, p: &Point3) -> Point3 {
        let d = [
            p[0] - self.centroid[0],
            p[1] - self.centroid[1],
            p[2] - self.centroid[2],
        ];
        rotate_z(&d, -self.yaw_rad)
    }

    /// Canonical -> base frame: c + R_z(ψ) p.
    pub fn to_world(&self, p: &Point3) -> Point3 {
        let r = rotate_z(p, self.yaw_rad);
        [
            r[0] + self.centroid[0],
            r[1] + self.centroid[1],
            r[2] + self.centroid[2],
        ]
    }

    /// A whole cloud into the canonical frame.
    pub fn canonicalize(&self, points: &[Point3]) -> Vec<Point3> {
        points.iter().map(|p| self.to_canonical(p)).collect()
    }

    /// An orientation in the base frame -> canonical: R_z(-ψ)·q.
    pub fn orientation_to_canonical(&self, q: &Quat) -> Quat {
        quat_mul(&quat_z(-self.yaw_rad), q)
    }

    /// A canonical orientation -> base frame: R_z(ψ)·q.
    pub fn orientation_to_world(&self, q: &Quat) -> Quat {
        quat_mul(&quat_z(self.yaw_rad), q)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    /// A box footprint 0.2 x 0.05 with a lump at +x so the skew rule has a sign.
    fn lumpy_box() -> Vec<Point3> {
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..10 {
                pts.push([-0.1 + 0.005 * i as f64, -0.025 + 0.005 * j as f64, 0.02]);
            }
        }
        for i in 0..60 {
            pts.push([0.08 + 0.0003 * i as f64, 0.0, 0.03]);
        }
        pts
    }

    fn place(points: &[Point3], c: Point3, yaw: f64) -> Vec<Point3> {
        let frame = ObjectFrame {
            centroid: c,
            yaw_rad: yaw,
        };
        points.iter().map(|p| frame.to_world(p)).collect()
    }

    #[test]
    fn wrap_angle_range() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
        for k in -20..20 {
            let w = wrap_angle(0.37 * k as f64);
            assert!(w > -PI && w <= PI);
        }
    }

    #[test]
    fn yaw_follows_a_rotated_asymmetric_box_exactly_once_around() {
        let base = lumpy_box();
        let own = horizontal_pca(&base).unwrap();
        assert!(own.sign_from_skew);
        assert!(own.anisotropy > 0.8, "{}", own.anisotropy);
        for k in 0..36 {
            let yaw = wrap_angle(-PI + 0.1745 * k as f64 + 0.01);
            let moved = place(&base, [0.4, -0.1, 0.0], yaw);
            let pca = horizontal_pca(&moved).unwrap();
            let expected = wrap_angle(own.yaw_rad + yaw);
            assert!(
                wrap_angle(pca.yaw_rad - expected).abs() < 1e-9,
                "yaw {yaw}: got {} want {expected}",
                pca.yaw_rad
            );
        }
    }

    #[test]
    fn canonical_round_trip_of_points_and_orientations() {
        let frame = ObjectFrame {
            centroid: [0.5, 0.2, 0.1],
            yaw_rad: 2.3,
        };
        let p = [0.61, -0.07, 0.33];
        let back = frame.to_world(&frame.to_canonical(&p));
        for a in 0..3 {
            assert!((back[a] - p[a]).abs() < 1e-12);
        }
        let q = quat_z(0.4);
        let c = frame.orientation_to_canonical(&q);
        assert!((c[0] - (0.5f64 * (0.4 - 2.3)).cos()).abs() < 1e-12);
        let w = frame.orientation_to_world(&c);
        for a in 0..4 {
            assert!((w[a] - q[a]).abs() < 1e-12);
        }
    }

    #[test]
    fn a_round_footprint_has_low_anisotropy_and_the_fallback_sign() {
        let pts: Vec<Point3> = (0..360)
            .map(|i| {
                let a = (i as f64).to_radians();
                [0.05 * a.cos(), 0.05 * a.sin(), 0.0]
            })
            .collect();
        let pca = horizontal_pca(&pts).unwrap();
        assert!(pca.anisotropy < 1e-9, "{}", pca.anisotropy);
        assert!(!pca.sign_from_skew);
        assert!(pca.yaw_rad > -PI / 2.0 && pca.yaw_rad <= PI / 2.0);
    }

    #[test]
    fn bad_clouds_are_errors() {
        assert_eq!(horizontal_pca(&[]), Err(CanonicalError::Empty));
        assert_eq!(
            horizontal_pca(&[[0.0; 3], [f64::NAN, 0.0, 0.0]]),
            Err(CanonicalError::NonFinite { index: 1 })
        );
        assert_eq!(
            horizontal_pca(&[[0.0; 3], [0.0, 1e150, 0.0], [0.0, 0.0, -2e200]]),
            Err(CanonicalError::OutOfRange {
                index: 2,
                value: -2e200,
                limit_m: 1e150
            })
        );
        let single = horizontal_pca(&[[1.0, 2.0, 3.0]]).unwrap();
        assert_eq!(single.centroid, [1.0, 2.0, 3.0]);
        assert_eq!(single.anisotropy, 0.0);
    }
}
