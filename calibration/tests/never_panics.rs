//! Damaged input files through every calibration reader and solver: truncated, with
//! bytes cut out, or with numbers replaced by NaN, infinities, huge, tiny or negative
//! values. Nothing may panic; a result that comes back is finite.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use calibration::extrinsics::parse_extrinsics;
use calibration::hand_eye::solve;
use calibration::register::register_points;
use calibration::samples::{parse_hand_eye, parse_point_pairs};
use proptest::prelude::*;

const SAMPLES: &str = r#"setup = "eye-to-hand"
[[sample]]
xarm_joints_rad = [0.0, -0.247, 0.0, 0.909, 0.0, 1.156, 0.0]
marker_in_camera = { translation_m = [0.02, -0.05, 0.61], rotation_wxyz = [0.1, 0.9, 0.3, 0.3] }
[[sample]]
xarm_joints_rad = [0.3, -0.1, 0.2, 0.7, -0.2, 1.0, 0.4]
marker_in_camera = { translation_m = [0.05, -0.02, 0.58], rotation_wxyz = [0.6, 0.8, 0.0, 0.0] }
[[sample]]
flange_in_base = { translation_m = [0.4, 0.1, 0.3], rotation_wxyz = [0.0, 1.0, 0.0, 0.0] }
marker_in_camera = { translation_m = [-0.03, 0.01, 0.63], rotation_wxyz = [0.0, 0.6, 0.8, 0.0] }
[[sample]]
xarm_joints_rad = [-0.4, -0.3, -0.2, 1.1, 0.3, 1.3, -0.6]
marker_in_camera = { translation_m = [0.0, 0.04, 0.6], rotation_wxyz = [0.5, 0.5, 0.5, 0.5] }
"#;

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
        prop_assert!(r.camera.translation.vector.iter().all(|v| v.is_finite()));
        prop_assert!(r.residuals.rms_translation_m.is_finite());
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
    fn replaced_numbers(which in 0usize..3, k in 0usize..200, v in 0usize..SPECIAL.len()) {
        let text = [SAMPLES, PAIRS, CAMS][which];
        everything(&replace_number(text, k, SPECIAL[v]))?;
    }

    #[test]
    fn cut_and_truncated(which in 0usize..3, a in 0.0f64..1.0, b in 0.0f64..1.0) {
        let text = [SAMPLES, PAIRS, CAMS][which];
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
    let (setup, samples) = parse_hand_eye(SAMPLES, p).unwrap();
    assert_eq!(samples.len(), 4);
    // These hand-written detections are not one rigid setup: refused, not solved.
    assert!(solve(setup, &samples).is_err());
    let (a, b) = parse_point_pairs(PAIRS, p).unwrap();
    assert!(register_points(&a, &b).unwrap().rms_m < 1e-12);
    assert_eq!(parse_extrinsics(CAMS, p).unwrap().len(), 2);
}
