//! Rigid transforms as files write them, checked on the way in.
//!
//! A transform is a `nalgebra` isometry (rotation, then translation in metres). Files
//! give it as `translation_m = [x, y, z]` and `rotation_wxyz = [w, x, y, z]` (a unit
//! quaternion: the norm may be off by up to [`QUATERNION_NORM_TOLERANCE`], as when a
//! pose is printed with six digits, and is then normalised), or as a 4 × 4 row-major
//! matrix whose last row is `0 0 0 1` and whose rotation block is orthonormal within
//! [`ROTATION_TOLERANCE`] (then projected onto the nearest rotation).

use nalgebra::{Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::CalibrationError;

/// A rigid transform: `p_b = rotation · p_a + translation_m` for a transform "a in b".
pub type Transform = nalgebra::Isometry3<f64>;

/// How far a quaternion's norm may be from 1 before it is refused rather than normalised.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;
/// How far `RᵀR` may be from the identity (largest entry) in a matrix read from a file.
pub const ROTATION_TOLERANCE: f64 = 1e-6;
/// The largest translation component accepted (m): a robot cell, with room to spare.
pub const MAX_TRANSLATION_M: f64 = 100.0;

fn bad(what: &str, reason: String) -> CalibrationError {
    CalibrationError::BadPose {
        what: what.to_owned(),
        reason,
    }
}

fn check_translation(what: &str, t: &[f64; 3]) -> Result<(), CalibrationError> {
    if let Some(v) = t.iter().find(|v| !v.is_finite()) {
        return Err(bad(what, format!("translation_m holds {v}")));
    }
    if let Some(v) = t.iter().find(|v| v.abs() > MAX_TRANSLATION_M) {
        return Err(bad(
            what,
            format!("translation_m holds {v} m, beyond ±{MAX_TRANSLATION_M} m"),
        ));
    }
    Ok(())
}

/// The transform of `translation_m` and the unit quaternion `rotation_wxyz`.
pub fn from_parts(
    what: &str,
    translation_m: [f64; 3],
    rotation_wxyz: [f64; 4],
) -> Result<Transform, CalibrationError> {
    check_translation(what, &translation_m)?;
    if let Some(v) = rotation_wxyz.iter().find(|v| !v.is_finite()) {
        return Err(bad(what, format!("rotation_wxyz holds {v}")));
    }
    let [w, x, y, z] = rotation_wxyz;
    let q = Quaternion::new(w, x, y, z);
    let norm = q.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(bad(
            what,
            format!("rotation_wxyz has norm {norm}, not a unit quaternion"),
        ));
    }
    Ok(Transform::from_parts(
        Translation3::from(translation_m),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// `(translation_m, rotation_wxyz)` of a transform, with `w ≥ 0`.
pub fn to_parts(t: &Transform) -> ([f64; 3], [f64; 4]) {
    let q = t.rotation.quaternion();
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    (
        t.translation.vector.into(),
        [s * q.w, s * q.i, s * q.j, s * q.k],
    )
}

/// The 4 × 4 row-major matrix of a transform.
pub fn to_rows(t: &Transform) -> [[f64; 4]; 4] {
    let m = t.to_homogeneous();
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

/// The transform of a 4 × 4 row-major matrix (see the module docs for what is accepted).
pub fn from_rows(what: &str, rows: &[[f64; 4]; 4]) -> Result<Transform, CalibrationError> {
    if let Some(v) = rows.iter().flatten().find(|v| !v.is_finite()) {
        return Err(bad(what, format!("the matrix holds {v}")));
    }
    let last = rows[3];
    if last
        .iter()
        .zip([0.0, 0.0, 0.0, 1.0])
        .any(|(a, b)| (a - b).abs() > 1e-9)
    {
        return Err(bad(
            what,
            format!("the last row is {last:?}, not [0, 0, 0, 1]"),
        ));
    }
    let t = [rows[0][3], rows[1][3], rows[2][3]];
    check_translation(what, &t)?;
    let r = Matrix3::from_fn(|i, j| rows[i][j]);
    let off = (r.transpose() * r - Matrix3::identity()).abs().max();
    if !(off <= ROTATION_TOLERANCE && r.determinant() > 0.0) {
        return Err(bad(
            what,
            format!(
                "the 3 × 3 block is not a rotation (RᵀR off the identity by {off:.3e}, det {:.6})",
                r.determinant()
            ),
        ));
    }
    let r = nearest_rotation(&r)
        .ok_or_else(|| bad(what, "the 3 × 3 block has no nearest rotation".into()))?;
    Ok(Transform::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&r),
    ))
}

/// Checks that every number of a transform made in code is finite.
pub fn check_finite(what: &str, t: &Transform) -> Result<(), CalibrationError> {
    let q = t.rotation.quaternion();
    let finite = t.translation.vector.iter().all(|v| v.is_finite())
        && [q.w, q.i, q.j, q.k].iter().all(|v| v.is_finite());
    if finite {
        Ok(())
    } else {
        Err(bad(what, "the transform holds a NaN or an infinity".into()))
    }
}

/// The rotation nearest to `m` in the Frobenius norm (`U·diag(1, 1, ±1)·Vᵀ` of its SVD),
/// `None` when the SVD fails or holds NaN.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Option<Rotation3<f64>> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let d = (u * v_t).determinant().signum();
    let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
    r.iter()
        .all(|v| v.is_finite())
        .then(|| Rotation3::from_matrix_unchecked(r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_round_trip_and_normalise() {
        let t = from_parts("p", [0.1, -0.2, 0.3], [0.5, 0.5, 0.5, 0.5]).unwrap();
        let (tr, q) = to_parts(&t);
        assert_eq!(tr, [0.1, -0.2, 0.3]);
        for (a, b) in q.iter().zip([0.5; 4]) {
            assert!((a - b).abs() < 1e-15);
        }
        // Printed with a few digits (norm 1.0002): normalised, not refused.
        let t = from_parts("p", [0.0; 3], [0.6, 0.8, 0.02, 0.0]).unwrap();
        let q = t.rotation.quaternion();
        assert!((q.norm() - 1.0).abs() < 1e-15);
        assert!((q.w - 0.6 / 1.0002f64.sqrt()).abs() < 1e-4);
        // w < 0 comes back with w ≥ 0 (the same rotation).
        let t = from_parts("p", [0.0; 3], [-0.5, 0.5, 0.5, 0.5]).unwrap();
        assert_eq!(to_parts(&t).1, [0.5, -0.5, -0.5, -0.5]);
    }

    #[test]
    fn bad_parts_are_refused_with_the_reason() {
        let e = from_parts("sample 2 flange", [0.0; 3], [1.0, 1.0, 0.0, 0.0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "sample 2 flange: rotation_wxyz has norm 1.4142135623730951, not a unit quaternion"
        );
        let e = from_parts("p", [f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]).unwrap_err();
        assert_eq!(e.to_string(), "p: translation_m holds NaN");
        let e = from_parts("p", [0.0, 1e3, 0.0], [1.0, 0.0, 0.0, 0.0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "p: translation_m holds 1000 m, beyond ±100 m"
        );
        let e = from_parts("p", [0.0; 3], [1.0, f64::INFINITY, 0.0, 0.0]).unwrap_err();
        assert_eq!(e.to_string(), "p: rotation_wxyz holds inf");
        let e = from_parts("p", [0.0; 3], [0.0; 4]).unwrap_err();
        assert!(e.to_string().contains("norm 0"), "{e}");
    }

    #[test]
    fn rows_round_trip() {
        let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let t = Transform::from_parts(Translation3::new(0.4, 0.0, 0.9), q);
        let back = from_rows("m", &to_rows(&t)).unwrap();
        assert!((back.to_homogeneous() - t.to_homogeneous()).abs().max() < 1e-15);
        let rows = to_rows(&t);
        assert_eq!(rows[3], [0.0, 0.0, 0.0, 1.0]);
        assert_eq!([rows[0][3], rows[1][3], rows[2][3]], [0.4, 0.0, 0.9]);
    }

    #[test]
    fn bad_rows_are_refused() {
        let id = to_rows(&Transform::identity());
        let mut m = id;
        m[3] = [0.0, 0.0, 1.0, 1.0];
        assert!(
            from_rows("m", &m)
                .unwrap_err()
                .to_string()
                .contains("last row")
        );
        let mut m = id;
        m[0][0] = -1.0; // a reflection
        assert!(
            from_rows("m", &m)
                .unwrap_err()
                .to_string()
                .contains("not a rotation")
        );
        let mut m = id;
        m[1][1] = 1.001; // a scale
        assert!(
            from_rows("m", &m)
                .unwrap_err()
                .to_string()
                .contains("not a rotation")
        );
        let mut m = id;
        m[2][3] = f64::NAN;
        assert!(from_rows("m", &m).unwrap_err().to_string().contains("NaN"));
        // Within the tolerance: accepted and made exactly orthonormal.
        let mut m = id;
        m[0][1] = 1e-7;
        let t = from_rows("m", &m).unwrap();
        let r = t.rotation.to_rotation_matrix().into_inner();
        assert!((r.transpose() * r - Matrix3::identity()).abs().max() < 1e-15);
    }

    #[test]
    fn nearest_rotation_of_a_noisy_rotation() {
        let r = Rotation3::from_euler_angles(0.1, 0.2, 0.3).into_inner();
        let noisy = r + Matrix3::from_fn(|i, j| 1e-4 * ((i * 3 + j) as f64 - 4.0));
        let p = nearest_rotation(&noisy).unwrap().into_inner();
        assert!((p.determinant() - 1.0).abs() < 1e-12);
        assert!((p - r).abs().max() < 1e-3);
        assert!(nearest_rotation(&Matrix3::from_element(f64::NAN)).is_none());
    }
}
