//! `dexmulti calibrate`: hand-eye and point-pair calibrations from files, through the
//! binary, into the camera sidecar's extrinsics file.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::{Path, PathBuf};

use calibration::Transform;
use calibration::extrinsics::read_extrinsics;
use calibration::pose::{to_parts, to_rows};
use calibration::samples::flange_from_joints;
use common::{dexmulti, text};
use nalgebra::{Point3, Translation3, UnitQuaternion};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexmulti-calibrate-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `dexmulti calibrate KIND --INPUT-FLAG input --serial S --extrinsics cams [extra]`.
fn calibrate(
    what: &[&str; 2],
    input: &Path,
    serial: &str,
    cams: &Path,
    extra: &[&str],
) -> std::process::Output {
    dexmulti()
        .args(["calibrate", what[0], what[1]])
        .arg(input)
        .args(["--serial", serial, "--extrinsics"])
        .arg(cams)
        .args(extra)
        .output()
        .unwrap()
}

fn pose(t: [f64; 3], rpy: [f64; 3]) -> Transform {
    Transform::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

fn inline(t: &Transform) -> String {
    let (tr, q) = to_parts(t);
    format!("{{ translation_m = {tr:?}, rotation_wxyz = {q:?} }}")
}

/// Twelve distinct postures around the xArm's home, as joint angles.
fn postures() -> Vec<[f64; 7]> {
    (0..12)
        .map(|i| {
            // A different fraction for each joint and posture (13 is prime, i < 13).
            let s = |k: usize| (((i * (k + 2) + 3 * k) % 13) as f64 / 12.0 - 0.5) * 0.8;
            [
                s(0),
                -0.247 + s(1),
                s(2),
                0.909 + s(3),
                s(4),
                1.156 + s(5),
                s(6),
            ]
        })
        .collect()
}

/// A samples file for a fixed camera `x` and a flange marker `y`; `bump` moves one
/// detection by that many metres, `turn` turns one by that many radians.
fn eye_to_hand_file(
    path: &Path,
    x: &Transform,
    y: &Transform,
    bump: Option<(usize, f64)>,
    turn: Option<(usize, f64)>,
) {
    let mut s = String::from("setup = \"eye-to-hand\"\n");
    for (i, q) in postures().iter().enumerate() {
        let mut c = x.inverse() * flange_from_joints(q).unwrap() * y;
        if let Some((j, d)) = bump
            && i == j
        {
            c.translation.vector.x += d;
        }
        if let Some((j, a)) = turn
            && i == j
        {
            c.rotation = UnitQuaternion::from_euler_angles(a, 0.0, 0.0) * c.rotation;
        }
        s += &format!(
            "\n[[sample]]\nxarm_joints_rad = {q:?}\nmarker_in_camera = {}\n",
            inline(&c)
        );
    }
    std::fs::write(path, s).unwrap();
}

fn camera() -> Transform {
    pose([1.05, -0.2, 0.7], [-2.3, 0.1, 1.9])
}

fn marker() -> Transform {
    pose([0.0, 0.03, 0.05], [0.2, 0.1, -0.5])
}

#[test]
fn hand_eye_writes_the_camera_and_keeps_the_others() {
    let d = dir("hand-eye");
    let (samples, cams) = (d.join("samples.toml"), d.join("cams.json"));
    eye_to_hand_file(&samples, &camera(), &marker(), None, None);
    let other = "{\"other\": [[0.0, -1.0, 0.0, 0.125], [1.0, 0.0, 0.0, 0.5], [0.0, 0.0, 1.0, 0.75], [0.0, 0.0, 0.0, 1.0]]}";
    std::fs::write(&cams, other).unwrap();
    let out = calibrate(
        &["hand-eye", "--samples"],
        &samples,
        "233722070001",
        &cams,
        &[],
    );
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(t.contains("hand-eye (eye-to-hand): 12 samples"), "{t}");
    assert!(
        t.contains("camera in base: translation_m = [1.050000, -0.200000, 0.700000]"),
        "{t}"
    );
    assert!(t.contains("wrote camera 233722070001"), "{t}");
    let all = read_extrinsics(&cams).unwrap();
    let got = all["233722070001"];
    let want = to_rows(&camera());
    for (g, w) in got.iter().flatten().zip(want.iter().flatten()) {
        assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
    }
    assert_eq!(
        all["other"],
        [
            [0.0, -1.0, 0.0, 0.125],
            [1.0, 0.0, 0.0, 0.5],
            [0.0, 0.0, 1.0, 0.75],
            [0.0, 0.0, 0.0, 1.0]
        ]
    );
}

#[test]
fn a_bad_detection_writes_nothing_and_is_named() {
    let d = dir("bad-detection");
    let (samples, cams) = (d.join("samples.toml"), d.join("cams.json"));
    eye_to_hand_file(&samples, &camera(), &marker(), Some((4, 0.05)), None);
    let out = calibrate(&["hand-eye", "--samples"], &samples, "1", &cams, &[]);
    let t = text(&out);
    assert!(!out.status.success(), "{t}");
    assert!(
        t.contains("(worst: sample 4)") && t.contains("nothing written"),
        "{t}"
    );
    assert!(!cams.exists());
    assert!(!t.contains("panicked"), "{t}");
}

#[test]
fn a_turned_detection_is_refused_by_its_rotation_residual() {
    let d = dir("turned");
    let (samples, cams) = (d.join("samples.toml"), d.join("cams.json"));
    // The marker's rotation alone wrong in one detection; positions stay right.
    eye_to_hand_file(&samples, &camera(), &marker(), None, Some((7, 0.4)));
    let before = "{\"a\": [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]}";
    std::fs::write(&cams, before).unwrap();
    let run = |extra: &[&str]| calibrate(&["hand-eye", "--samples"], &samples, "1", &cams, extra);
    let out = run(&["--max-rms-m", "1.0"]);
    let t = text(&out);
    assert!(!out.status.success(), "{t}");
    assert!(
        t.contains("above --max-rms-rad 0.02") && t.contains("(worst: sample 7)"),
        "{t}"
    );
    assert_eq!(std::fs::read_to_string(&cams).unwrap(), before);
    // Looser limits accept it.
    let out = run(&["--max-rms-m", "1.0", "--max-rms-rad", "1.0"]);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(read_extrinsics(&cams).unwrap().len(), 2);
}

#[test]
fn points_give_the_camera() {
    let d = dir("points");
    let (pairs, cams) = (d.join("pairs.toml"), d.join("cams.json"));
    let x = camera();
    let mut s = String::new();
    for p in [
        [0.0, 0.0, 0.6],
        [0.15, 0.0, 0.62],
        [0.0, 0.12, 0.7],
        [0.1, 0.1, 0.55],
        [-0.1, 0.05, 0.65],
    ] {
        let b: [f64; 3] = (x * Point3::from(p)).coords.into();
        s += &format!("[[pair]]\ncamera_m = {p:?}\nbase_m = {b:?}\n");
    }
    std::fs::write(&pairs, s).unwrap();
    let out = calibrate(&["points", "--pairs"], &pairs, "cam-a", &cams, &[]);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(t.contains("points: 5 pairs"), "{t}");
    let got = read_extrinsics(&cams).unwrap()["cam-a"];
    let want = to_rows(&x);
    for (g, w) in got.iter().flatten().zip(want.iter().flatten()) {
        assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
    }
}

#[test]
fn points_with_a_wrong_pair_leave_the_file_alone() {
    let d = dir("points-refused");
    let (pairs, cams) = (d.join("pairs.toml"), d.join("cams.json"));
    let x = camera();
    let mut s = String::new();
    for (i, p) in [
        [0.0, 0.0, 0.6],
        [0.2, 0.0, 0.62],
        [0.0, 0.2, 0.7],
        [0.2, 0.2, 0.55],
    ]
    .iter()
    .enumerate()
    {
        let mut b: [f64; 3] = (x * Point3::from(*p)).coords.into();
        if i == 2 {
            b[2] += 0.04;
        }
        s += &format!("[[pair]]\ncamera_m = {p:?}\nbase_m = {b:?}\n");
    }
    std::fs::write(&pairs, s).unwrap();
    let before = "{\"cam-a\": [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]}\n";
    std::fs::write(&cams, before).unwrap();
    let out = calibrate(&["points", "--pairs"], &pairs, "cam-a", &cams, &[]);
    let t = text(&out);
    assert!(!out.status.success(), "{t}");
    assert!(t.contains("nothing written"), "{t}");
    assert_eq!(std::fs::read_to_string(&cams).unwrap(), before);
}

#[test]
fn refusals_are_clear() {
    let d = dir("refusals");
    let samples = d.join("samples.toml");
    // A wrist camera's result is not a fixed camera's extrinsics.
    std::fs::write(&samples, "setup = \"eye-in-hand\"\n").unwrap();
    let out = dexmulti()
        .args(["calibrate", "hand-eye", "--samples"])
        .arg(&samples)
        .args(["--serial", "1", "--extrinsics"])
        .arg(d.join("cams.json"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        text(&out).contains("an eye-in-hand result is the camera in the flange"),
        "{}",
        text(&out)
    );
    // Too few samples.
    std::fs::write(&samples, "setup = \"eye-to-hand\"\n").unwrap();
    let out = dexmulti()
        .args(["calibrate", "hand-eye", "--samples"])
        .arg(&samples)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        text(&out).contains("hand-eye samples: 3 needed, got 0"),
        "{}",
        text(&out)
    );
    // A missing file, and --serial without --extrinsics.
    let out = dexmulti()
        .args(["calibrate", "points", "--pairs"])
        .arg(d.join("missing.toml"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(text(&out).contains("missing.toml"), "{}", text(&out));
    let out = dexmulti()
        .args(["calibrate", "points", "--pairs", "x.toml", "--serial", "1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(text(&out).contains("--extrinsics"), "{}", text(&out));
    let out = dexmulti()
        .args([
            "calibrate",
            "points",
            "--pairs",
            "x.toml",
            "--max-rms-m",
            "NaN",
        ])
        .output()
        .unwrap();
    assert!(
        text(&out).contains("--max-rms-m must be a finite positive number"),
        "{}",
        text(&out)
    );
}
