//! A camera's pose from point pairs: the rigid transform that best maps points measured
//! in one frame onto the same points measured in another (least squares, no scale).
//!
//! For pairs `(a_i, b_i)` it finds `R, t` minimising `Σ |R·a_i + t − b_i|²`:
//!
//! ```text
//!   ā, b̄ = the centroids          H = Σ (a_i − ā)(b_i − b̄)ᵀ = U·S·Vᵀ
//!   R = V·diag(1, 1, d)·Uᵀ,  d = sign det(V·Uᵀ)   (a rotation, never a reflection)
//!   t = b̄ − R·ā
//! ```
//!
//! The points must span a plane: their root mean square distance from their best line
//! must be at least [`MIN_SPREAD_M`], or the rotation about that line is not fixed and
//! the pairs are refused. The residuals cannot show that rotation's error (it moves the
//! points along no direction they constrain), so the bound is generous: spread the
//! points over tens of centimetres where you can. Residuals
//! `|R·a_i + t − b_i|` come back with the worst pair, so that a wrong correspondence
//! stands out.

use nalgebra::{Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::CalibrationError;
use crate::pose::{Transform, nearest_rotation};

/// The least spread (m, RMS distance of the points from their best-fitting line) for
/// which the rotation about that line counts as fixed: with 1 mm touch noise its error
/// is then at most about 0.05 rad, and it falls as the spread grows.
pub const MIN_SPREAD_M: f64 = 0.02;

/// A fitted transform and how well it fits.
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    /// Maps the first points onto the second (`a in b`).
    pub transform: Transform,
    /// Root mean square residual (m).
    pub rms_m: f64,
    /// Largest residual (m) and the pair it belongs to (from 0).
    pub max_m: f64,
    /// The pair with the largest residual.
    pub worst: usize,
}

/// The transform taking `a[i]` onto `b[i]` (see the module docs).
pub fn register_points(a: &[[f64; 3]], b: &[[f64; 3]]) -> Result<Registration, CalibrationError> {
    if a.len() != b.len() {
        return Err(CalibrationError::Inconsistent(format!(
            "{} points in one frame, {} in the other",
            a.len(),
            b.len()
        )));
    }
    if a.len() < 3 {
        return Err(CalibrationError::TooFew {
            what: "point pairs",
            needed: 3,
            got: a.len(),
        });
    }
    for (i, p) in a.iter().chain(b).enumerate() {
        if p.iter().any(|v| !v.is_finite()) {
            let (side, i) = if i < a.len() {
                ("first", i)
            } else {
                ("second", i - a.len())
            };
            return Err(CalibrationError::BadPose {
                what: format!("pair {i}"),
                reason: format!("its {side} point {p:?} is not finite"),
            });
        }
    }
    let pa: Vec<Vector3<f64>> = a.iter().map(|p| Vector3::from(*p)).collect();
    let pb: Vec<Vector3<f64>> = b.iter().map(|p| Vector3::from(*p)).collect();
    let n = pa.len() as f64;
    let ca = pa.iter().sum::<Vector3<f64>>() / n;
    let cb = pb.iter().sum::<Vector3<f64>>() / n;
    let spread = line_spread_m(&pa, &ca);
    if spread.is_nan() || spread < MIN_SPREAD_M {
        return Err(CalibrationError::Degenerate(format!(
            "the points lie within {spread:.2e} m of a line (at least {MIN_SPREAD_M} m off it \
             is needed to fix the rotation about it)"
        )));
    }
    let h: Matrix3<f64> = pa
        .iter()
        .zip(&pb)
        .map(|(p, q)| (p - ca) * (q - cb).transpose())
        .sum();
    // R = V·diag(1, 1, d)·Uᵀ is the nearest rotation to Hᵀ = V·S·Uᵀ.
    let r = nearest_rotation(&h.transpose())
        .ok_or_else(|| CalibrationError::Degenerate("the cross-covariance has no SVD".into()))?;
    let t = cb - r * ca;
    let transform = Transform::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&r),
    );
    let (mut sq, mut max_m, mut worst) = (0.0, 0.0, 0);
    for (i, (p, q)) in pa.iter().zip(&pb).enumerate() {
        let e = (transform * Point3::from(*p) - Point3::from(*q)).norm();
        sq += e * e;
        if e > max_m {
            (max_m, worst) = (e, i);
        }
    }
    if !(sq.is_finite() && t.iter().all(|v| v.is_finite())) {
        return Err(CalibrationError::Degenerate(
            "the solution is not finite (inputs too large)".into(),
        ));
    }
    Ok(Registration {
        transform,
        rms_m: (sq / n).sqrt(),
        max_m,
        worst,
    })
}

/// The points' RMS distance from their best line through their centroid `c`: the
/// square root of the sum of the two smaller eigenvalues of their covariance.
fn line_spread_m(p: &[Vector3<f64>], c: &Vector3<f64>) -> f64 {
    let cov: Matrix3<f64> = p
        .iter()
        .map(|v| (v - c) * (v - c).transpose())
        .sum::<Matrix3<f64>>()
        / p.len() as f64;
    let mut e: Vec<f64> = cov.symmetric_eigenvalues().iter().copied().collect();
    e.sort_by(|a, b| b.total_cmp(a));
    e.iter().skip(1).sum::<f64>().max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn apply(t: &Transform, p: &[f64; 3]) -> [f64; 3] {
        (t * Point3::from(*p)).coords.into()
    }

    fn camera_in_base() -> Transform {
        Transform::from_parts(
            Translation3::new(0.55, -0.32, 0.71),
            UnitQuaternion::from_euler_angles(2.4, 0.15, -1.2),
        )
    }

    #[test]
    fn exact_pairs_give_the_transform() {
        let a = [
            [0.0, 0.0, 0.6],
            [0.1, 0.0, 0.6],
            [0.0, 0.1, 0.65],
            [0.05, 0.05, 0.7],
        ];
        let x = camera_in_base();
        let b: Vec<_> = a.iter().map(|p| apply(&x, p)).collect();
        let r = register_points(&a, &b).unwrap();
        assert!(
            (r.transform.to_homogeneous() - x.to_homogeneous())
                .abs()
                .max()
                < 1e-12
        );
        assert!(r.rms_m < 1e-12 && r.max_m < 1e-12);
    }

    #[test]
    fn a_wrong_pair_is_named() {
        let a = [
            [0.0, 0.0, 0.6],
            [0.2, 0.0, 0.6],
            [0.0, 0.2, 0.6],
            [0.2, 0.2, 0.7],
            [0.1, 0.1, 0.8],
        ];
        let x = camera_in_base();
        let mut b: Vec<_> = a.iter().map(|p| apply(&x, p)).collect();
        b[3][0] += 0.05;
        let r = register_points(&a, &b).unwrap();
        assert_eq!(r.worst, 3);
        assert!(r.max_m > 0.02, "{r:?}");
    }

    #[test]
    fn refusals() {
        // 1 cm off a 40 cm line: the rotation about it is not fixed well enough.
        let line = [[0.0, 0.0, 0.0], [0.2, 0.0, 0.01], [0.4, 0.0, 0.0]];
        let e = register_points(&line, &line).unwrap_err();
        assert!(matches!(e, CalibrationError::Degenerate(_)), "{e}");
        assert!(e.to_string().contains("of a line"), "{e}");
        let e = register_points(&line[..2], &line[..2]).unwrap_err();
        assert_eq!(e.to_string(), "point pairs: 3 needed, got 2");
        let e = register_points(&line, &line[..2]).unwrap_err();
        assert!(e.to_string().contains("3 points in one frame, 2"), "{e}");
        assert!(matches!(e, CalibrationError::Inconsistent(_)), "{e}");
        let mut bad = line;
        bad[1][2] = f64::NAN;
        let e = register_points(&line, &bad).unwrap_err();
        assert!(e.to_string().starts_with("pair 1: its second point"), "{e}");
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]
        /// Any rotation and offset, points in a 0.4 m box, millimetre noise: the fit is
        /// within a few millimetres and never a reflection.
        #[test]
        fn recovers_any_pose(
            rpy in prop::array::uniform3(-3.1f64..3.1),
            t in prop::array::uniform3(-1.0f64..1.0),
            pts in prop::collection::vec(prop::array::uniform3(-0.2f64..0.2), 6..20),
            noise in prop::collection::vec(prop::array::uniform3(-1e-3f64..1e-3), 20),
        ) {
            let x = Transform::from_parts(
                Translation3::from(t),
                UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
            );
            let b: Vec<[f64; 3]> = pts
                .iter()
                .zip(&noise)
                .map(|(p, n)| {
                    let q = apply(&x, p);
                    [q[0] + n[0], q[1] + n[1], q[2] + n[2]]
                })
                .collect();
            match register_points(&pts, &b) {
                Ok(r) => {
                    let det = r.transform.rotation.to_rotation_matrix().matrix().determinant();
                    prop_assert!((det - 1.0).abs() < 1e-9);
                    for p in &pts {
                        let (u, v) = (apply(&r.transform, p), apply(&x, p));
                        let d = ((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2) + (u[2] - v[2]).powi(2)).sqrt();
                        prop_assert!(d < 5e-3, "off by {d} m");
                    }
                    prop_assert!(r.rms_m < 2e-3);
                }
                Err(CalibrationError::Degenerate(_)) => {
                    prop_assert!(line_spread_m(
                        &pts.iter().map(|p| Vector3::from(*p)).collect::<Vec<_>>(),
                        &(pts.iter().map(|p| Vector3::from(*p)).sum::<Vector3<f64>>() / pts.len() as f64),
                    ) < MIN_SPREAD_M);
                }
                Err(e) => prop_assert!(false, "{e}"),
            }
        }
    }
}
