//! Hand-eye calibration: where a camera is relative to the robot, from poses of the
//! flange (forward kinematics) paired with poses of a marker seen by the camera.
//!
//! Two setups, with `E_i` the flange in the base and `C_i` the marker in the camera at
//! sample `i`, and two constant unknowns:
//!
//! ```text
//!   eye-to-hand (camera fixed, marker on the flange):  X·C_i = E_i·Y
//!       X = camera in base,   Y = marker in flange
//!       motions  A = E_j·E_i⁻¹,  B = C_j·C_i⁻¹      A·X = X·B
//!   eye-in-hand (camera on the flange, marker fixed):  E_i·X·C_i = Y
//!       X = camera in flange, Y = marker in base
//!       motions  A = E_j⁻¹·E_i,  B = C_j·C_i⁻¹      A·X = X·B
//! ```
//!
//! Every pair of samples `i < j` is a motion. The rotation solves `R_A·R_X = R_X·R_B`,
//! i.e. `α = R_X·β` for the rotation vectors `α = log R_A`, `β = log R_B` (Park and
//! Martin, 1994), as the rotation that best aligns the `β` onto the `α` (the SVD
//! solution, which is never a reflection). Only motions that turn by
//! [`MIN_MOTION_RAD`] to [`MAX_MOTION_RAD`] take part in it: a small turn's axis is
//! noise, and near π the sign of the rotation vector is. The translation is the linear
//! least-squares solution of `(R_A − I)·t_X = R_X·t_B − t_A` over every motion. `Y` is
//! the mean of its per-sample values (rotations projected back onto a rotation).
//!
//! A rigid setup turns the flange and the marker by the same angle in every motion; when
//! the median difference exceeds [`MAX_TURN_MISMATCH_RAD`] the samples are refused with
//! the worst motion named (mismatched pairs, degrees for radians). The other setup's
//! motions turn by the same angles, so a wrong `setup` shows in the residuals instead. The
//! motions' rotation axes must not all be parallel (see [`MIN_AXIS_SPREAD`]): a robot
//! that only turns its last joint cannot say how far along that axis the camera is. Each sample's residual
//! compares the marker pose the result predicts in the camera with the detected one.

use nalgebra::{Matrix3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::CalibrationError;
use crate::pose::{Transform, check_finite, nearest_rotation};

/// The smallest turn (rad) of a motion that takes part in the rotation fit (≈ 5.7°).
pub const MIN_MOTION_RAD: f64 = 0.1;
/// The largest turn (rad) of a motion that takes part in the rotation fit.
pub const MAX_MOTION_RAD: f64 = 3.0;
/// The largest median difference (rad) between the flange's and the marker's turn over
/// the motions: a rigid setup turns both by the same angle, so more means mismatched
/// samples, the wrong setup, or poses in other units.
pub const MAX_TURN_MISMATCH_RAD: f64 = 0.05;
/// The least axis spread of the motions: the square root of the ratio of the second to
/// the first singular value of their axis alignment `Σ β·αᵀ`. Those singular values
/// are the motions' squared turns summed along principal axes, so the spread is the
/// ratio of the RMS turn about the second axis to that about the first (1 for evenly
/// spread axes, 0 for parallel ones): 0.1 accepts 6° tilts among 60° rolls.
pub const MIN_AXIS_SPREAD: f64 = 0.1;
/// The most samples a solve takes: every pair of them is a motion, so the work and the
/// memory grow with the square of their number (500 samples: 124 750 motions, 16 MB).
pub const MAX_SAMPLES: usize = 500;
/// The least ratio of the smallest to the largest eigenvalue of the translation's normal
/// equations (the axis spread check keeps real sets well above it).
const MIN_TRANSLATION_CONDITION: f64 = 1e-3;

/// Where the camera and the marker are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Setup {
    /// The camera is fixed in the cell; the marker rides on the flange.
    EyeToHand,
    /// The camera rides on the flange; the marker is fixed in the cell.
    EyeInHand,
}

impl Setup {
    /// What the result's `camera` transform is.
    pub fn camera_frame(self) -> &'static str {
        match self {
            Setup::EyeToHand => "camera in base",
            Setup::EyeInHand => "camera in flange",
        }
    }

    /// What the result's `marker` transform is.
    pub fn marker_frame(self) -> &'static str {
        match self {
            Setup::EyeToHand => "marker in flange",
            Setup::EyeInHand => "marker in base",
        }
    }
}

/// One sample: the flange pose from the robot and the marker pose from the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// `E_i`: the flange in the robot base.
    pub flange_in_base: Transform,
    /// `C_i`: the marker in the camera.
    pub marker_in_camera: Transform,
}

/// How well a result explains its samples: the marker pose it predicts in the camera
/// against the detected one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Residuals {
    /// Root mean square of the rotation differences (rad).
    pub rms_rotation_rad: f64,
    /// Largest rotation difference (rad).
    pub max_rotation_rad: f64,
    /// Root mean square of the position differences (m).
    pub rms_translation_m: f64,
    /// Largest position difference (m).
    pub max_translation_m: f64,
    /// The sample (from 0) with the largest position difference.
    pub worst: usize,
    /// The sample (from 0) with the largest rotation difference.
    pub worst_rotation: usize,
}

/// A hand-eye result.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEye {
    /// The setup it was solved for.
    pub setup: Setup,
    /// `X`: the camera in the base (eye-to-hand) or in the flange (eye-in-hand).
    pub camera: Transform,
    /// `Y`: the marker in the flange (eye-to-hand) or in the base (eye-in-hand).
    pub marker: Transform,
    /// Per-sample agreement.
    pub residuals: Residuals,
    /// Motions (sample pairs) that took part in the rotation fit.
    pub rotation_motions: usize,
}

/// Solves `A·X = X·B` for `samples` (see the module docs).
pub fn solve(setup: Setup, samples: &[Sample]) -> Result<HandEye, CalibrationError> {
    if samples.len() < 3 {
        return Err(CalibrationError::TooFew {
            what: "hand-eye samples",
            needed: 3,
            got: samples.len(),
        });
    }
    if samples.len() > MAX_SAMPLES {
        return Err(CalibrationError::TooMany {
            what: "hand-eye samples",
            limit: MAX_SAMPLES,
            got: samples.len(),
        });
    }
    for (i, s) in samples.iter().enumerate() {
        check_finite(&format!("sample {i} flange_in_base"), &s.flange_in_base)?;
        check_finite(&format!("sample {i} marker_in_camera"), &s.marker_in_camera)?;
    }
    let motions = motions(setup, samples);
    let (r_x, rotation_motions) = rotation(&motions)?;
    let t_x = translation(&motions, &r_x)?;
    let camera = Transform::from_parts(Translation3::from(t_x), r_x);
    let marker = mean_marker(setup, samples, &camera)?;
    let residuals = residuals(setup, samples, &camera, &marker);
    // Finite inputs so large that the arithmetic overflowed: no answer rather than NaN.
    check_finite("the camera", &camera)
        .and_then(|()| check_finite("the marker", &marker))
        .map_err(|_| {
            CalibrationError::Degenerate("the solution is not finite (inputs too large)".into())
        })?;
    Ok(HandEye {
        setup,
        camera,
        marker,
        residuals,
        rotation_motions,
    })
}

/// A motion between samples `i < j`: `A` (flange) and `B` (marker).
struct Motion {
    i: usize,
    j: usize,
    a: Transform,
    b: Transform,
}

/// Every motion of the sample pairs `i < j`.
fn motions(setup: Setup, s: &[Sample]) -> Vec<Motion> {
    let mut out = Vec::with_capacity(s.len() * s.len().saturating_sub(1) / 2);
    for (i, a) in s.iter().enumerate() {
        for (j, b) in s.iter().enumerate().skip(i + 1) {
            let (e_i, e_j) = (a.flange_in_base, b.flange_in_base);
            let motion_a = match setup {
                Setup::EyeToHand => e_j * e_i.inverse(),
                Setup::EyeInHand => e_j.inverse() * e_i,
            };
            out.push(Motion {
                i,
                j,
                a: motion_a,
                b: b.marker_in_camera * a.marker_in_camera.inverse(),
            });
        }
    }
    out
}

/// `R_X` from the motions' rotation vectors, and how many motions it used.
fn rotation(motions: &[Motion]) -> Result<(UnitQuaternion<f64>, usize), CalibrationError> {
    let mut h = Matrix3::zeros();
    let mut used = 0;
    let mut mismatch = Vec::with_capacity(motions.len());
    for m in motions {
        let (angle_a, angle_b) = (m.a.rotation.angle(), m.b.rotation.angle());
        mismatch.push(((angle_a - angle_b).abs(), m));
        // Both turns in range: one outlier detection near 0 or π must not steer the fit.
        let range = MIN_MOTION_RAD..=MAX_MOTION_RAD;
        if !(range.contains(&angle_a) && range.contains(&angle_b)) {
            continue;
        }
        // α = R_X·β: the rotation that best maps the β onto the α.
        h += m.b.rotation.scaled_axis() * m.a.rotation.scaled_axis().transpose();
        used += 1;
    }
    mismatch.sort_by(|x, y| x.0.total_cmp(&y.0));
    if let (Some(median), Some((_, m))) = (mismatch.get(mismatch.len() / 2), mismatch.last())
        && median.0 > MAX_TURN_MISMATCH_RAD
    {
        return Err(CalibrationError::Inconsistent(format!(
            "the marker and the flange turn by different angles (median difference {:.3} rad, \
             at most {MAX_TURN_MISMATCH_RAD} expected; worst between samples {} and {}: the \
             flange turns {:.3} rad, the marker {:.3} rad). Check that each detection belongs \
             to its posture and that angles are in radians",
            median.0,
            m.i,
            m.j,
            m.a.rotation.angle(),
            m.b.rotation.angle(),
        )));
    }
    if used < 2 {
        return Err(CalibrationError::Degenerate(format!(
            "{used} motion(s) turn the flange by {MIN_MOTION_RAD}-{MAX_MOTION_RAD} rad; \
             at least two about different axes are needed"
        )));
    }
    let s = h.singular_values();
    let mut s: Vec<f64> = s.iter().copied().collect();
    s.sort_by(|a, b| b.total_cmp(a));
    let spread = if s[0] > 0.0 {
        (s[1] / s[0]).sqrt()
    } else {
        0.0
    };
    if spread.is_nan() || spread < MIN_AXIS_SPREAD {
        return Err(CalibrationError::Degenerate(format!(
            "the flange turned about (nearly) one axis only (axis spread {spread:.3}, at \
             least {MIN_AXIS_SPREAD} needed): turn it about two different axes"
        )));
    }
    // H = Σ β·αᵀ = U·S·Vᵀ; the best R is V·diag(1, 1, d)·Uᵀ, the nearest rotation to Hᵀ.
    let r = nearest_rotation(&h.transpose())
        .ok_or_else(|| CalibrationError::Degenerate("the axis alignment has no SVD".into()))?;
    Ok((UnitQuaternion::from_rotation_matrix(&r), used))
}

/// `t_X` by least squares over every motion.
fn translation(
    motions: &[Motion],
    r_x: &UnitQuaternion<f64>,
) -> Result<Vector3<f64>, CalibrationError> {
    let mut n = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for Motion { a, b, .. } in motions {
        let c = a.rotation.to_rotation_matrix().into_inner() - Matrix3::identity();
        let d = r_x * b.translation.vector - a.translation.vector;
        n += c.transpose() * c;
        rhs += c.transpose() * d;
    }
    let e = n.symmetric_eigenvalues();
    let (lo, hi) = (e.min(), e.max());
    if !(hi > 0.0 && lo / hi >= MIN_TRANSLATION_CONDITION) {
        return Err(CalibrationError::Degenerate(
            "the motions do not fix the camera's position (too little rotation)".into(),
        ));
    }
    n.cholesky()
        .map(|c| c.solve(&rhs))
        .ok_or_else(|| CalibrationError::Degenerate("the translation system is singular".into()))
}

/// `Y` from every sample, averaged.
fn mean_marker(
    setup: Setup,
    samples: &[Sample],
    camera: &Transform,
) -> Result<Transform, CalibrationError> {
    let mut r = Matrix3::zeros();
    let mut t = Vector3::zeros();
    for s in samples {
        let y = marker_of(setup, s, camera);
        r += y.rotation.to_rotation_matrix().into_inner();
        t += y.translation.vector;
    }
    let r = nearest_rotation(&r).ok_or_else(|| {
        CalibrationError::Degenerate("the marker rotations do not average".into())
    })?;
    Ok(Transform::from_parts(
        Translation3::from(t / samples.len() as f64),
        UnitQuaternion::from_rotation_matrix(&r),
    ))
}

/// `Y` as sample `s` alone gives it.
fn marker_of(setup: Setup, s: &Sample, camera: &Transform) -> Transform {
    match setup {
        Setup::EyeToHand => s.flange_in_base.inverse() * camera * s.marker_in_camera,
        Setup::EyeInHand => s.flange_in_base * camera * s.marker_in_camera,
    }
}

/// The marker in the camera as `X` and `Y` predict it for sample `s`.
pub fn predicted_marker_in_camera(
    setup: Setup,
    s: &Sample,
    camera: &Transform,
    marker: &Transform,
) -> Transform {
    match setup {
        Setup::EyeToHand => camera.inverse() * s.flange_in_base * marker,
        Setup::EyeInHand => camera.inverse() * s.flange_in_base.inverse() * marker,
    }
}

fn residuals(
    setup: Setup,
    samples: &[Sample],
    camera: &Transform,
    marker: &Transform,
) -> Residuals {
    let mut r = Residuals {
        rms_rotation_rad: 0.0,
        max_rotation_rad: 0.0,
        rms_translation_m: 0.0,
        max_translation_m: 0.0,
        worst: 0,
        worst_rotation: 0,
    };
    for (i, s) in samples.iter().enumerate() {
        let p = predicted_marker_in_camera(setup, s, camera, marker);
        let da = (p.rotation.inverse() * s.marker_in_camera.rotation).angle();
        let dt = (p.translation.vector - s.marker_in_camera.translation.vector).norm();
        r.rms_rotation_rad += da * da;
        r.rms_translation_m += dt * dt;
        if da > r.max_rotation_rad {
            (r.max_rotation_rad, r.worst_rotation) = (da, i);
        }
        if dt > r.max_translation_m {
            (r.max_translation_m, r.worst) = (dt, i);
        }
    }
    let n = samples.len() as f64;
    r.rms_rotation_rad = (r.rms_rotation_rad / n).sqrt();
    r.rms_translation_m = (r.rms_translation_m / n).sqrt();
    r
}

#[cfg(test)]
#[path = "hand_eye_tests.rs"]
mod tests;
