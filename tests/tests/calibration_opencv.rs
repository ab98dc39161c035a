//! Hand-eye calibration against OpenCV's `cv2.calibrateHandEye` (the Python wheel,
//! unmodified) on the same noisy samples, for both setups.
//!
//! Our rotation is Park and Martin's over every pair of samples, our translation their
//! least squares: OpenCV's PARK method is the same estimator, so the two must agree far
//! below the noise. The other methods (TSAI, HORAUD, ANDREFF, DANIILIDIS) are different
//! estimators; they must agree within the noise's effect.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

use calibration::Transform;
use calibration::hand_eye::{Sample, Setup, solve};
use calibration::pose::to_rows;
use calibration::samples::flange_from_joints;
use dexmulti_tests::{peer_script, python_peer};
use nalgebra::{Translation3, UnitQuaternion};

/// splitmix64, for seeded postures and noise.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        lo + (hi - lo) * (((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn pose(t: [f64; 3], rpy: [f64; 3]) -> Transform {
    Transform::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// Fifteen xArm postures around home, detections with 1 mm and 0.3° of noise.
fn noisy_samples(setup: Setup, x: &Transform, y: &Transform, seed: u64) -> Vec<Sample> {
    let mut rng = Rng(seed);
    let home = [0.0, -0.247, 0.0, 0.909, 0.0, 1.15644, 0.0];
    (0..15)
        .map(|_| {
            let q: [f64; 7] = std::array::from_fn(|i| home[i] + rng.uniform(-0.5, 0.5));
            let e = flange_from_joints(&q).unwrap();
            let c = match setup {
                Setup::EyeToHand => x.inverse() * e * y,
                Setup::EyeInHand => x.inverse() * e.inverse() * y,
            };
            let dt: [f64; 3] = std::array::from_fn(|_| rng.uniform(-1e-3, 1e-3));
            let dr: [f64; 3] = std::array::from_fn(|_| rng.uniform(-0.005, 0.005));
            Sample {
                flange_in_base: e,
                marker_in_camera: pose(dt, dr) * c,
            }
        })
        .collect()
}

fn rows_diff(a: &[[f64; 4]; 4], b: &serde_json::Value) -> (f64, f64) {
    let m = |i: usize, j: usize| b[i][j].as_f64().unwrap();
    let mut rot = 0.0f64;
    let mut pos = 0.0f64;
    for (i, row) in a.iter().take(3).enumerate() {
        for (j, v) in row.iter().take(3).enumerate() {
            rot = rot.max((v - m(i, j)).abs());
        }
        pos += (row[3] - m(i, 3)).powi(2);
    }
    (rot, pos.sqrt())
}

fn compare(setup: Setup, name: &str, x: Transform, y: Transform) {
    let Some(python) = python_peer(name) else {
        return;
    };
    let samples = noisy_samples(setup, &x, &y, 42);
    let ours = solve(setup, &samples).unwrap();
    let dir = std::env::temp_dir().join(format!("dexmulti-opencv-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("samples.json");
    let json = serde_json::json!({
        "setup": match setup { Setup::EyeToHand => "eye-to-hand", Setup::EyeInHand => "eye-in-hand" },
        "samples": samples.iter().map(|s| serde_json::json!({
            "flange_in_base": to_rows(&s.flange_in_base),
            "marker_in_camera": to_rows(&s.marker_in_camera),
        })).collect::<Vec<_>>(),
    });
    std::fs::write(&input, json.to_string()).unwrap();
    let out = Command::new(python)
        .arg(peer_script("opencv_hand_eye_peer.py"))
        .arg(&input)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "OpenCV peer failed: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let theirs: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let ours_rows = to_rows(&ours.camera);
    let truth = to_rows(&x);
    println!("OpenCV {}: {name}", theirs["opencv"]);
    for method in ["PARK", "TSAI", "HORAUD", "ANDREFF", "DANIILIDIS"] {
        let (rot, pos) = rows_diff(&ours_rows, &theirs[method]);
        let (rot_t, pos_t) = rows_diff(&truth, &theirs[method]);
        println!(
            "  {method:<10} vs ours: rotation entries {rot:.2e}, position {pos:.2e} m; vs truth \
             {rot_t:.2e}, {pos_t:.2e} m"
        );
        if method == "PARK" {
            assert!(
                rot < 1e-12 && pos < 1e-12,
                "PARK differs from ours: {rot:e}, {pos:e} m"
            );
        } else {
            assert!(
                rot < 5e-3 && pos < 5e-3,
                "{method} differs from ours: {rot:e}, {pos:e} m"
            );
        }
    }
    let (rot, pos) = rows_diff(&ours_rows, &serde_json::json!(truth));
    println!("  ours vs truth: rotation entries {rot:.2e}, position {pos:.2e} m");
    assert!(rot < 0.01 && pos < 5e-3);
}

#[test]
fn eye_to_hand_matches_opencv() {
    compare(
        Setup::EyeToHand,
        "eye_to_hand_matches_opencv",
        pose([1.1, 0.15, 0.65], [-2.2, 0.05, 1.6]),
        pose([0.01, -0.02, 0.06], [0.1, -0.2, 0.4]),
    );
}

#[test]
fn eye_in_hand_matches_opencv() {
    compare(
        Setup::EyeInHand,
        "eye_in_hand_matches_opencv",
        pose([0.06, 0.0, 0.05], [0.0, -0.3, 1.2]),
        pose([0.45, -0.1, 0.02], [0.0, 0.0, 0.7]),
    );
}
