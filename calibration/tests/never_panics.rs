//! Damaged input files through every calibration reader and solver: truncated, with
//! bytes cut out, or with numbers replaced by NaN, infinities, huge, tiny or negative
//! values. Nothing may panic; a result that comes back is finite.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use calibration::Transform;
use calibration::extrinsics::parse_extrinsics;
use calibration::hand_eye::solve;
use calibration::pose::to_parts;
use calibration::register::register_points;
use calibration::samples::{flange_from_joints, parse_hand_eye, parse_point_pairs};
use nalgebra::{Translation3, UnitQuaternion};
use proptest::prelude::*;

/// A consistent eye-to-hand samples file: six xArm postures, their exact detections of
/// a marker on the flange (so that the undamaged file solves), one of them as a pose.
fn samples_text() -> String {
    let pose = |t: [f64; 3], rpy: [f64; 3]| {
        Transform::from_parts(
            Translation3::from(t),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        )
    };
    let (x, y) = (
        pose([1.1, 0.1, 0.6], [-2.0, 0.1, 1.5]),
        pose([0.0, 0.02, 0.05], [0.1, 0.0, 0.3]),
    );
    let mut s = String::from("setup = \"eye-to-hand\"\n");
    for i in 0..6 {
        let q: [f64; 7] = std::array::from_fn(|j| {
            [0.0, -0.247, 0.0, 0.909, 0.0, 1.156, 0.0][j]
                + 0.1 * (((i * (j + 2) + j) % 7) as f64 - 3.0)
        });
        let e = flange_from_joints(&q).unwrap();
        let (ct, cq) = to_parts(&(x.inverse() * e * y));
        s += "\n[[sample]]\n";
        if i == 2 {
            let (et, eq) = to_parts(&e);
            s +=
                &format!("flange_in_base = {{ translation_m = {et:?}, rotation_wxyz = {eq:?} }}\n");
        } else {
            s += &format!("xarm_joints_rad = {q:?}\n");
        }
        s += &format!("marker_in_camera = {{ translation_m = {ct:?}, rotation_wxyz = {cq:?} }}\n");
    }
    s
}

const PAIRS: &str = "[[pair]]\ncamera_m = [0.0, 0.0, 0.6]\nbase_m = [0.5, 0.1, 0.0]\n\
[[pair]]\ncamera_m = [0.2, 0.0, 0.6]\nbase_m = [0.7, 0.1, 0.0]\n\
[[pair]]\ncamera_m = [0.0, 0.2, 0.7]\nbase_m = [0.5, 0.3, 0.1]\n";

const CAMS: &str = "{\"a\": [[1.0, 0.0, 0.0, 0.5], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.7], [0.0, 0.0, 0.0, 1.0]],\n\
 \"b\": [[0.0, -1.0, 0.0, 0.1], [1.0, 0.0, 0.0, 0.2], [0.0, 0.0, 1.0, 0.3], [0.0, 0.0, 0.0, 1.0]]}\n";

const SPECIAL: [&str; 12] = [
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "-0.0",
    "0",
    "99999999999999999999",
    "-1",
    "3.5",
    "\"x\"",
];

/// `text` with its `k`-th number replaced by `v`.
fn replace_number(text: &str, k: usize, v: &str) -> String {
    let bytes = text.as_bytes();
    let mut starts = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c.is_ascii_digit() || (c == b'-' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            let s = i;
            i += 1;
            while i < bytes.len() && (bytes[i].is_ascii_digit() || b".eE-+".contains(&bytes[i])) {
                i += 1;
            }
            starts.push((s, i));
        } else {
            i += 1;
        }
    }
    if starts.is_empty() {
        return text.to_owned();
    }
    let (s, e) = starts[k % starts.len()];
    format!("{}{v}{}", &text[..s], &text[e..])
}

/// Every reader (and the solvers behind them) on `text`.
fn everything(text: &str) -> Result<(), TestCaseError> {
    let p = Path::new("f");
    if let Ok((setup, samples)) = parse_hand_eye(text, p)
        && let Ok(r) = solve(setup, &samples)
    {
        for t in [&r.camera, &r.marker] {
            let q = t.rotation.quaternion();
            prop_assert!(t.translation.vector.iter().all(|v| v.is_finite()));
            prop_assert!([q.w, q.i, q.j, q.k].iter().all(|v| v.is_finite()));
        }
        let e = &r.residuals;
        prop_assert!(
            [
                e.rms_translation_m,
                e.max_translation_m,
                e.rms_rotation_rad,
                e.max_rotation_rad
            ]
            .iter()
            .all(|v| v.is_finite())
        );
    }
    if let Ok((a, b)) = parse_point_pairs(text, p)
        && let Ok(r) = register_points(&a, &b)
    {
        prop_assert!(r.rms_m.is_finite());
    }
    let _ = parse_extrinsics(text, p);
    Ok(())
}

/// A character-safe cut of `text` between byte fractions `a` and `b`.
fn cut(text: &str, a: f64, b: f64) -> String {
    let n = text.len();
    let mut i = ((n as f64) * a.min(b)) as usize;
    let mut j = ((n as f64) * a.max(b)) as usize;
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    while !text.is_char_boundary(j) {
        j -= 1;
    }
    format!("{}{}", &text[..i], &text[j..])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, rng_seed: proptest::test_runner::RngSeed::Fixed(0xbad_f11e), ..ProptestConfig::default() })]

    #[test]
    fn replaced_numbers(which in 0usize..3, k in 0usize..400, v in 0usize..SPECIAL.len()) {
        let samples = samples_text();
        let text = [samples.as_str(), PAIRS, CAMS][which];
        everything(&replace_number(text, k, SPECIAL[v]))?;
    }

    #[test]
    fn cut_and_truncated(which in 0usize..3, a in 0.0f64..1.0, b in 0.0f64..1.0) {
        let samples = samples_text();
        let text = [samples.as_str(), PAIRS, CAMS][which];
        everything(&cut(text, a, b))?;
        everything(&cut(text, a, 1.0))?;
    }

    #[test]
    fn any_text(s in "\\PC{0,200}") {
        everything(&s)?;
    }
}

#[test]
fn the_undamaged_files_parse() {
    let p = Path::new("f");
    let (setup, samples) = parse_hand_eye(&samples_text(), p).unwrap();
    assert_eq!(samples.len(), 6);
    let r = solve(setup, &samples).unwrap();
    assert!(r.residuals.max_translation_m < 1e-9, "{:?}", r.residuals);
    let (a, b) = parse_point_pairs(PAIRS, p).unwrap();
    assert!(register_points(&a, &b).unwrap().rms_m < 1e-12);
    assert_eq!(parse_extrinsics(CAMS, p).unwrap().len(), 2);
}
