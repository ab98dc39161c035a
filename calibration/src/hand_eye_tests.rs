use super::*;
use crate::samples::flange_from_joints;
use proptest::prelude::*;

/// A small seeded generator (splitmix64) for joint sets and noise.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

const HOME: [f64; 7] = [0.0, -0.247, 0.0, 0.909, 0.0, 1.15644, 0.0];

/// Flange poses around the home posture, each joint moved by up to `spread` rad.
fn flanges(rng: &mut Rng, n: usize, spread: f64) -> Vec<Transform> {
    (0..n)
        .map(|_| {
            let q: [f64; 7] = std::array::from_fn(|i| HOME[i] + rng.range(-spread, spread));
            flange_from_joints(&q).unwrap()
        })
        .collect()
}

fn pose(t: [f64; 3], rpy: [f64; 3]) -> Transform {
    Transform::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// A camera 1.1 m in front of the robot looking back at it, and a marker on the flange.
fn eye_to_hand_truth() -> (Transform, Transform) {
    (
        pose([1.1, 0.15, 0.65], [-2.2, 0.05, 1.6]),
        pose([0.01, -0.02, 0.06], [0.1, -0.2, 0.4]),
    )
}

fn samples_for(setup: Setup, es: &[Transform], x: &Transform, y: &Transform) -> Vec<Sample> {
    es.iter()
        .map(|e| Sample {
            flange_in_base: *e,
            marker_in_camera: match setup {
                Setup::EyeToHand => x.inverse() * e * y,
                Setup::EyeInHand => x.inverse() * e.inverse() * y,
            },
        })
        .collect()
}

fn max_diff(a: &Transform, b: &Transform) -> f64 {
    (a.to_homogeneous() - b.to_homogeneous()).abs().max()
}

#[test]
fn exact_eye_to_hand() {
    let mut rng = Rng(1);
    let (x, y) = eye_to_hand_truth();
    let s = samples_for(Setup::EyeToHand, &flanges(&mut rng, 8, 0.5), &x, &y);
    let r = solve(Setup::EyeToHand, &s).unwrap();
    assert!(max_diff(&r.camera, &x) < 1e-9, "{:?}", r.camera);
    assert!(max_diff(&r.marker, &y) < 1e-9, "{:?}", r.marker);
    assert!(r.residuals.max_translation_m < 1e-9 && r.residuals.max_rotation_rad < 1e-7);
    assert!(r.rotation_motions >= 20, "{}", r.rotation_motions);
}

#[test]
fn exact_eye_in_hand() {
    let mut rng = Rng(2);
    // A wrist camera 8 cm off the flange, a marker on the table.
    let x = pose([0.06, 0.0, 0.05], [0.0, -0.3, 1.2]);
    let y = pose([0.45, -0.1, 0.02], [0.0, 0.0, 0.7]);
    let s = samples_for(Setup::EyeInHand, &flanges(&mut rng, 8, 0.4), &x, &y);
    let r = solve(Setup::EyeInHand, &s).unwrap();
    assert!(max_diff(&r.camera, &x) < 1e-9);
    assert!(max_diff(&r.marker, &y) < 1e-9);
}

#[test]
fn noisy_detections_give_millimetres() {
    let mut rng = Rng(3);
    let (x, y) = eye_to_hand_truth();
    let mut s = samples_for(Setup::EyeToHand, &flanges(&mut rng, 15, 0.5), &x, &y);
    // A marker detector's noise: 1 mm and 0.3° a sample.
    add_noise(&mut rng, &mut s, 1e-3, 0.005);
    let r = solve(Setup::EyeToHand, &s).unwrap();
    let dt = (r.camera.translation.vector - x.translation.vector).norm();
    let da = (r.camera.rotation.inverse() * x.rotation).angle();
    assert!(dt < 5e-3 && da < 0.01, "camera off by {dt} m, {da} rad");
    assert!(r.residuals.rms_translation_m < 4e-3, "{:?}", r.residuals);
    assert!(
        r.residuals.rms_translation_m > 1e-4,
        "the noise shows: {:?}",
        r.residuals
    );
}

#[test]
fn a_bad_detection_is_the_worst_sample() {
    let mut rng = Rng(4);
    let (x, y) = eye_to_hand_truth();
    let mut s = samples_for(Setup::EyeToHand, &flanges(&mut rng, 10, 0.5), &x, &y);
    s[6].marker_in_camera = pose([0.03, 0.0, 0.0], [0.0; 3]) * s[6].marker_in_camera;
    let r = solve(Setup::EyeToHand, &s).unwrap();
    assert_eq!(r.residuals.worst, 6, "{:?}", r.residuals);
}

#[test]
fn turning_one_joint_only_is_refused() {
    let (x, y) = eye_to_hand_truth();
    let es: Vec<_> = (0..6)
        .map(|i| {
            let mut q = HOME;
            q[6] = -1.0 + 0.4 * i as f64;
            flange_from_joints(&q).unwrap()
        })
        .collect();
    let e = solve(
        Setup::EyeToHand,
        &samples_for(Setup::EyeToHand, &es, &x, &y),
    )
    .unwrap_err();
    assert!(matches!(e, CalibrationError::Degenerate(_)), "{e}");
    assert!(e.to_string().contains("one axis"), "{e}");
}

#[test]
fn tiny_motions_are_refused() {
    let mut rng = Rng(5);
    let (x, y) = eye_to_hand_truth();
    let s = samples_for(Setup::EyeToHand, &flanges(&mut rng, 6, 0.005), &x, &y);
    let e = solve(Setup::EyeToHand, &s).unwrap_err();
    assert!(e.to_string().contains("0 motion(s)"), "{e}");
}

#[test]
fn too_few_and_non_finite_samples() {
    let mut rng = Rng(6);
    let (x, y) = eye_to_hand_truth();
    let mut s = samples_for(Setup::EyeToHand, &flanges(&mut rng, 4, 0.5), &x, &y);
    let e = solve(Setup::EyeToHand, &s[..2]).unwrap_err();
    assert_eq!(e.to_string(), "hand-eye samples: 3 needed, got 2");
    s[2].marker_in_camera.translation.vector.x = f64::NAN;
    let e = solve(Setup::EyeToHand, &s).unwrap_err();
    assert_eq!(
        e.to_string(),
        "sample 2 marker_in_camera: the transform holds a NaN or an infinity"
    );
}

#[test]
fn setups_name_their_frames() {
    assert_eq!(Setup::EyeToHand.camera_frame(), "camera in base");
    assert_eq!(Setup::EyeInHand.marker_frame(), "marker in base");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, rng_seed: proptest::test_runner::RngSeed::Fixed(0xca11), ..ProptestConfig::default() })]
    /// Any camera and marker, eight postures: exact samples give them back.
    #[test]
    fn recovers_any_setup(
        eye_in_hand in any::<bool>(),
        xt in prop::array::uniform3(-1.5f64..1.5),
        xr in prop::array::uniform3(-3.1f64..3.1),
        yt in prop::array::uniform3(-0.3f64..0.3),
        yr in prop::array::uniform3(-3.1f64..3.1),
        seed in any::<u64>(),
    ) {
        let setup = if eye_in_hand { Setup::EyeInHand } else { Setup::EyeToHand };
        let (x, y) = (pose(xt, xr), pose(yt, yr));
        let s = samples_for(setup, &flanges(&mut Rng(seed), 8, 0.5), &x, &y);
        let r = solve(setup, &s).unwrap();
        prop_assert!(max_diff(&r.camera, &x) < 1e-8, "camera {:?} vs {:?}", r.camera, x);
        prop_assert!(max_diff(&r.marker, &y) < 1e-8);
    }
}

#[test]
fn markers_that_do_not_turn_with_the_flange_are_refused() {
    let mut rng = Rng(7);
    let (x, y) = eye_to_hand_truth();
    // Detections that do not turn at all.
    let s = samples_for(Setup::EyeToHand, &flanges(&mut rng, 6, 0.5), &x, &y);
    let mut wrong = s.clone();
    for v in &mut wrong {
        v.marker_in_camera.rotation = UnitQuaternion::identity();
    }
    let e = solve(Setup::EyeToHand, &wrong).unwrap_err();
    assert!(matches!(e, CalibrationError::Inconsistent(_)), "{e}");
    assert!(e.to_string().contains("turn by different angles"), "{e}");
    // Degrees where radians belong, in the detections.
    let mut degrees = s;
    for v in &mut degrees {
        let (axis, angle) = v.marker_in_camera.rotation.axis_angle().unwrap();
        v.marker_in_camera.rotation =
            UnitQuaternion::from_axis_angle(&axis, angle.to_degrees() % 6.0);
    }
    let e = solve(Setup::EyeToHand, &degrees).unwrap_err();
    assert!(matches!(e, CalibrationError::Inconsistent(_)), "{e}");
}

#[test]
fn the_wrong_setup_shows_in_the_residuals() {
    let mut rng = Rng(8);
    let (x, y) = eye_to_hand_truth();
    let s = samples_for(Setup::EyeToHand, &flanges(&mut rng, 10, 0.5), &x, &y);
    let right = solve(Setup::EyeToHand, &s).unwrap();
    assert!(right.residuals.rms_translation_m < 1e-9);
    // The turns match in either setup; the solution of the wrong one does not fit.
    match solve(Setup::EyeInHand, &s) {
        Ok(wrong) => assert!(
            wrong.residuals.rms_translation_m > 0.01,
            "{:?}",
            wrong.residuals
        ),
        Err(e) => panic!("the wrong setup should solve, badly: {e}"),
    }
}

fn add_noise(rng: &mut Rng, s: &mut [Sample], m: f64, rad: f64) {
    for v in s {
        let dt: [f64; 3] = std::array::from_fn(|_| rng.range(-m, m));
        let dr: [f64; 3] = std::array::from_fn(|_| rng.range(-rad, rad));
        v.marker_in_camera = pose(dt, dr) * v.marker_in_camera;
    }
}

#[test]
fn noisy_eye_in_hand() {
    let mut rng = Rng(9);
    let x = pose([0.06, 0.0, 0.05], [0.0, -0.3, 1.2]);
    let y = pose([0.45, -0.1, 0.02], [0.0, 0.0, 0.7]);
    let mut s = samples_for(Setup::EyeInHand, &flanges(&mut rng, 15, 0.5), &x, &y);
    add_noise(&mut rng, &mut s, 1e-3, 0.005);
    let r = solve(Setup::EyeInHand, &s).unwrap();
    let dt = (r.camera.translation.vector - x.translation.vector).norm();
    let da = (r.camera.rotation.inverse() * x.rotation).angle();
    assert!(dt < 5e-3 && da < 0.01, "camera off by {dt} m, {da} rad");
}

#[test]
fn outlier_detections_are_named_not_fatal() {
    let mut rng = Rng(10);
    let (x, y) = eye_to_hand_truth();
    let mut s = samples_for(Setup::EyeToHand, &flanges(&mut rng, 15, 0.5), &x, &y);
    add_noise(&mut rng, &mut s, 5e-4, 0.003);
    // Two detections with the marker's rotation badly wrong (a flipped board pose).
    for i in [3, 11] {
        s[i].marker_in_camera.rotation =
            UnitQuaternion::from_euler_angles(0.0, 0.8, 0.0) * s[i].marker_in_camera.rotation;
    }
    let r = solve(Setup::EyeToHand, &s).unwrap();
    assert!(
        [3, 11].contains(&r.residuals.worst_rotation),
        "{:?}",
        r.residuals
    );
    assert!(r.residuals.max_rotation_rad > 0.3, "{:?}", r.residuals);
}

#[test]
fn turns_near_half_a_turn_stay_out_of_the_rotation_fit() {
    let (x, y) = eye_to_hand_truth();
    let mut rng = Rng(11);
    let mut es = flanges(&mut rng, 6, 0.4);
    // Two postures with the wrist rolled by almost π against the first.
    for k in [1.0, -1.0] {
        let mut q = HOME;
        q[6] = k * (std::f64::consts::PI - 0.05);
        es.push(flange_from_joints(&q).unwrap());
    }
    let s = samples_for(Setup::EyeToHand, &es, &x, &y);
    let r = solve(Setup::EyeToHand, &s).unwrap();
    assert!(
        r.rotation_motions < 28,
        "{} of 28 motions",
        r.rotation_motions
    );
    assert!(max_diff(&r.camera, &x) < 1e-9);
}

#[test]
fn too_many_samples_are_refused() {
    let (x, y) = eye_to_hand_truth();
    let e = flange_from_joints(&HOME).unwrap();
    let s = samples_for(Setup::EyeToHand, &vec![e; MAX_SAMPLES + 1], &x, &y);
    let err = solve(Setup::EyeToHand, &s).unwrap_err();
    assert_eq!(err.to_string(), "hand-eye samples: at most 500, got 501");
}
