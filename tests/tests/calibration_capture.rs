//! The hand-eye capture script (`host/sidecar/dexmulti_calib_capture.py`) with OpenCV and
//! xarm-python-sdk, unmodified, through `tests/python/calib_capture_peer.py`:
//! - its board detection on rendered views of a ChArUco board on the xArm's flange,
//!   written as a samples file that `calibration` reads and solves back to the camera;
//! - its joint reading from the dexmulti xArm emulator through the SDK;
//! - its rotation-to-quaternion conversion and its handling of the samples file.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

use calibration::Transform;
use calibration::hand_eye::{Setup, solve};
use calibration::pose::to_rows;
use calibration::samples::{flange_from_joints, read_hand_eye};
use dexmulti_tests::{peer_script, python_peer};
use nalgebra::{Translation3, UnitQuaternion};
use rt_controller::xarm::emulator::{EmulatorConfig, XarmEmulator};

const HOME: [f64; 7] = [0.0, -0.247, 0.0, 0.909, 0.0, 1.15644, 0.0];

fn pose(t: [f64; 3], rpy: [f64; 3]) -> Transform {
    Transform::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// Postures around home: joint `j` of posture `i` moved by a fixed pattern within
/// ±0.3 rad (distinct for every `i < 17`: 17 is prime).
fn postures(n: usize) -> Vec<[f64; 7]> {
    (0..n)
        .map(|i| {
            std::array::from_fn(|j| {
                let f = ((i * (j + 2) + 5 * j) % 17) as f64 / 16.0 - 0.5;
                HOME[j] + 0.6 * f
            })
        })
        .collect()
}

#[test]
fn rendered_board_views_calibrate_the_camera() {
    let Some(python) = python_peer("rendered_board_views_calibrate_the_camera") else {
        return;
    };
    // The board's centre on the flange axis, 6 cm out; at home it faces the camera
    // 0.55 m away on the optical axis.
    let (cols, rows, square_m) = (7usize, 5usize, 0.03);
    let (cx, cy) = (cols as f64 * square_m / 2.0, rows as f64 * square_m / 2.0);
    let board_in_flange = pose([-cx, -cy, 0.06], [0.0; 3]);
    let board_in_camera_home = pose([-cx, -cy, 0.55], [0.05, -0.04, 0.3]);
    let home = flange_from_joints(&HOME).unwrap();
    let camera_in_base = home * board_in_flange * board_in_camera_home.inverse();
    let qs = postures(14);
    let mut views: Vec<_> = qs
        .iter()
        .map(|q| {
            let c = camera_in_base.inverse() * flange_from_joints(q).unwrap() * board_in_flange;
            serde_json::json!({ "joints_rad": q, "board_in_camera": to_rows(&c) })
        })
        .collect();
    // One more view with the board out of the picture: refused, not captured.
    views.push(serde_json::json!({
        "joints_rad": HOME,
        "board_in_camera": to_rows(&pose([1.0, 0.0, 0.55], [0.0; 3])),
    }));
    let spec = serde_json::json!({
        "setup": "eye-to-hand",
        "board": { "cols": cols, "rows": rows, "square_m": square_m, "marker_m": 0.022,
                   "dictionary": "DICT_5X5_100" },
        "camera_matrix": [[615.0, 0.0, 320.0], [0.0, 615.0, 240.0], [0.0, 0.0, 1.0]],
        "size": [640, 480],
        "seed": 7,
        "views": views,
    });
    let dir = std::env::temp_dir().join(format!("dexmulti-capture-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (spec_path, samples) = (dir.join("spec.json"), dir.join("samples.toml"));
    std::fs::write(&spec_path, spec.to_string()).unwrap();
    let report = peer_json(
        &python,
        &[
            "render",
            spec_path.to_str().unwrap(),
            samples.to_str().unwrap(),
        ],
    );
    println!("{report}");
    assert!(report["captured"].as_u64().unwrap() >= 10, "{report}");
    let refused = report["refused"].as_array().unwrap();
    assert!(
        refused
            .iter()
            .any(|r| r == "view 14: 0 board corners found, at least 6 needed"),
        "{report}"
    );
    assert!(report["max_error_m"].as_f64().unwrap() < 5e-3, "{report}");
    assert!(report["max_error_rad"].as_f64().unwrap() < 0.02, "{report}");
    // The file the script wrote, through the Rust reader and solver.
    let (setup, s) = read_hand_eye(&samples).unwrap();
    assert_eq!(setup, Setup::EyeToHand);
    assert_eq!(s.len() as u64, report["captured"].as_u64().unwrap());
    let r = solve(setup, &s).unwrap();
    let dt = (r.camera.translation.vector - camera_in_base.translation.vector).norm();
    let da = (r.camera.rotation.inverse() * camera_in_base.rotation).angle();
    println!(
        "camera from rendered views: {dt:.2e} m, {da:.2e} rad off; {:?}",
        r.residuals
    );
    assert!(dt < 5e-3 && da < 0.01, "camera off by {dt} m, {da} rad");
}

#[test]
fn joints_come_from_the_xarm_through_the_sdk() {
    let Some(python) = python_peer("joints_come_from_the_xarm_through_the_sdk") else {
        return;
    };
    // A posture of its own, so that the joints read cannot be a default.
    let mut config = EmulatorConfig::default();
    config.model.initial_joints_rad = [0.1, -0.3, 0.2, 0.8, -0.15, 1.0, 0.35];
    let emulator = XarmEmulator::start(&config)
        .unwrap_or_else(|e| panic!("the SDK test needs the default ports on 127.0.0.1: {e}"));
    // The SDK logs to stdout too: the result is the JSON line.
    let v = peer_json(&python, &["xarm", "127.0.0.1"]);
    let got: Vec<f64> = v["joints_rad"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let want = emulator.with_arm(|a| a.joints());
    assert_eq!(want, config.model.initial_joints_rad);
    assert_eq!(got.len(), 7);
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-4, "{got:?} vs {want:?}");
    }
    emulator.stop();
}

/// Runs the peer with `args`; its JSON line.
fn peer_json(python: &std::path::Path, args: &[&str]) -> serde_json::Value {
    let out = Command::new(python)
        .arg(peer_script("calib_capture_peer.py"))
        .args(args)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "capture peer failed: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout
        .lines()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON line in {stdout}"));
    serde_json::from_str(line).unwrap()
}

#[test]
fn quaternions_of_every_branch() {
    let Some(python) = python_peer("quaternions_of_every_branch") else {
        return;
    };
    let v = peer_json(&python, &["quaternions"]);
    assert_eq!(v["cases"], 1006, "{v}");
    assert!(v["max_error"].as_f64().unwrap() < 1e-12, "{v}");
}

#[test]
fn the_samples_file_is_never_mixed() {
    let Some(python) = python_peer("the_samples_file_is_never_mixed") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("dexmulti-capture-out-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let v = peer_json(&python, &["outfile", dir.to_str().unwrap()]);
    assert_eq!(v["new"], 0, "{v}");
    assert_eq!(v["empty"], 0, "{v}");
    assert_eq!(v["after_two"], 2, "{v}");
    assert!(
        v["mismatch"]
            .as_str()
            .unwrap()
            .ends_with("holds eye-to-hand samples; this session is eye-in-hand: use another --out"),
        "{v}"
    );
    assert!(
        v["no_setup"]
            .as_str()
            .unwrap()
            .ends_with("exists but has no setup line"),
        "{v}"
    );
    // An empty file got its setup line before the samples: the Rust reader takes it.
    let (setup, s) = read_hand_eye(std::path::Path::new(v["path"].as_str().unwrap())).unwrap();
    assert_eq!(setup, Setup::EyeToHand);
    assert_eq!(s.len(), 2);
}
