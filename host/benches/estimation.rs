//! EKF benchmark on the reference Kalman workload (`shared/anchors/data/kf_meas.npy`,
//! 10,000 steps at 30 Hz, 8 states, 4 measurements; the anchor's Q, R, P0 and x0).
//!
//! Prints: ns per predict + update (median of repeated whole-track runs), the ratio to
//! filterpy measured in the same run when a Python with numpy + filterpy is found
//! (`DEXMULTI_BENCH_PYTHON`, else `<workspace>/.venv-bench`, which `scripts/bench` sets up) (else to the stored anchor figure, 18 µs, labelled as such), the
//! position and yaw RMS errors against `kf_truth.npy`, the largest difference to the
//! reference's final state, and the cost of a whole `ObjectEstimator::update` step.
//!
//! `cargo bench -p dexmulti --bench estimation`. Timings are printed, never asserted.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "common/reference_python.rs"]
mod reference_python;

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use dexmulti::canonical::wrap_angle;
use dexmulti::estimation::config::EkfNoise;
use dexmulti::estimation::{CloudMeasurement, Ekf, EstimationConfig, ObjectEstimator};
use dexmulti::perception::io::npy::parse_floats;

const DT: f64 = 1.0 / 30.0;
/// The anchor's stored filterpy figure (perception_anchor.json, median, µs).
const ANCHOR_FILTERPY_US: f64 = 0.017_948 * 1000.0;
const REPEATS: usize = 21;

fn load(dir: &Path, name: &str) -> Vec<[f64; 4]> {
    let bytes = std::fs::read(dir.join(name)).unwrap();
    let (shape, v) = parse_floats(&bytes).unwrap();
    assert_eq!(shape[1], 4, "{name}: {shape:?}");
    v.chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect()
}

fn anchor_filter(first: &[f64; 4]) -> Ekf {
    let noise = EkfNoise {
        accel_psd_m2_s3: 0.01,
        yaw_accel_psd_rad2_s3: 0.01,
        centroid_sigma_m: 0.002,
        yaw_sigma_rad: 0.02,
    };
    let sig = [0.01, 0.01, 0.01, 0.1, 0.2, 0.2, 0.2, 1.0];
    let mut p = [[0.0; 8]; 8];
    for i in 0..8 {
        p[i][i] = sig[i] * sig[i];
    }
    Ekf::from_state(
        [first[0], first[1], first[2], first[3], 0.0, 0.0, 0.0, 0.0],
        &p,
        noise,
    )
}

fn run(meas: &[[f64; 4]], states: &mut [[f64; 4]]) -> Ekf {
    let mut ekf = anchor_filter(&meas[0]);
    for (i, z) in meas.iter().enumerate().skip(1) {
        ekf.predict(black_box(DT));
        ekf.update([z[0], z[1], z[2]], z[3]).unwrap();
        let c = ekf.centroid_m();
        states[i] = [c[0], c[1], c[2], ekf.yaw_rad()];
    }
    ekf
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn python_reference(dir: &Path) -> Option<(f64, Vec<f64>)> {
    let python = reference_python::reference_python("DEXMULTI_BENCH_PYTHON")?;
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/python/ekf_reference.py");
    let out = Command::new(&python)
        .arg(&script)
        .arg(dir)
        .arg("3")
        .output()
        .map_err(|e| eprintln!("filterpy reference: cannot run {}: {e}", python.display()))
        .ok()?;
    if !out.status.success() {
        eprintln!(
            "filterpy reference failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    // One JSON line; pick the two fields by hand (no JSON dependency for a bench).
    let field = |name: &str| {
        text.split(&format!("\"{name}\": "))
            .nth(1)
            .map(str::to_owned)
    };
    let median_us: f64 = field("median_us")?
        .split([',', '}'])
        .next()?
        .trim()
        .parse()
        .ok()?;
    let state = field("final_state")?;
    let list = state.trim_start_matches('[').split(']').next()?.to_owned();
    let values = list
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    Some((median_us, values))
}

fn main() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/anchors/data");
    if !dir.join("kf_meas.npy").is_file() {
        println!("SKIP estimation bench: {} not found", dir.display());
        return;
    }
    let meas = load(&dir, "kf_meas.npy");
    let truth = load(&dir, "kf_truth.npy");
    let steps = meas.len() - 1;
    let mut states = vec![[0.0; 4]; meas.len()];

    let mut per_step_ns = Vec::with_capacity(REPEATS);
    let mut last = run(&meas, &mut states);
    for _ in 0..REPEATS {
        let t = Instant::now();
        last = run(black_box(&meas), &mut states);
        per_step_ns.push(t.elapsed().as_secs_f64() * 1e9 / steps as f64);
    }
    let ns = median(&mut per_step_ns);

    // Errors from step 101 on, as the anchor times them (the start-up transient excluded).
    let (mut se_pos, mut se_yaw, mut n) = (0.0, 0.0, 0.0);
    for i in 101..meas.len() {
        let d: f64 = (0..3).map(|a| (states[i][a] - truth[i][a]).powi(2)).sum();
        se_pos += d;
        se_yaw += wrap_angle(states[i][3] - truth[i][3]).powi(2);
        n += 1.0;
    }
    let (mut mp, mut my) = (0.0, 0.0);
    for i in 101..meas.len() {
        mp += (0..3)
            .map(|a| (meas[i][a] - truth[i][a]).powi(2))
            .sum::<f64>();
        my += wrap_angle(meas[i][3] - truth[i][3]).powi(2);
    }
    println!(
        "EKF predict+update on the anchor workload ({steps} steps, 30 Hz, 8 states / 4 measurements)"
    );
    println!("  time: {ns:.1} ns per step (median of {REPEATS} whole-track runs)");
    println!(
        "  RMS error vs kf_truth (steps 101..): position {:.3} mm (3D), yaw {:.3} mrad; raw measurements {:.3} mm, {:.3} mrad",
        (se_pos / n).sqrt() * 1e3,
        (se_yaw / n).sqrt() * 1e3,
        (mp / n).sqrt() * 1e3,
        (my / n).sqrt() * 1e3
    );

    match python_reference(&dir) {
        Some((us, state)) => {
            let ours = last.state();
            let diff = (0..8)
                .map(|i| {
                    let d = ours[i] - state.get(i).copied().unwrap_or(f64::NAN);
                    if i == 3 { wrap_angle(d).abs() } else { d.abs() }
                })
                .fold(0.0, f64::max);
            println!(
                "  filterpy (same run): {:.2} µs per step -> ratio filterpy / ours = {:.0}x; final state max |diff| {diff:.2e}",
                us,
                us * 1e3 / ns
            );
        }
        None => println!(
            "  filterpy not run (run scripts/bench once, or set DEXMULTI_BENCH_PYTHON to a python with numpy + filterpy); \
             ratio to the STORED anchor figure {ANCHOR_FILTERPY_US:.1} µs: {:.0}x",
            ANCHOR_FILTERPY_US * 1e3 / ns
        ),
    }

    // The whole estimator step (observability, π resolution, task yaw, convergence) on the
    // same track, anisotropy of an 8 x 5 cm box; the cloud PCA is not included.
    let mut est_ns = Vec::with_capacity(REPEATS);
    for _ in 0..REPEATS {
        let mut e = ObjectEstimator::new(&EstimationConfig::default()).unwrap();
        let t = Instant::now();
        for (i, z) in meas.iter().enumerate() {
            let m = CloudMeasurement {
                centroid_m: [z[0], z[1], z[2]],
                yaw_rad: wrap_angle(z[3]),
                anisotropy: 0.44,
            };
            black_box(e.update(&m, i as f64 * DT).unwrap());
        }
        est_ns.push(t.elapsed().as_secs_f64() * 1e9 / meas.len() as f64);
    }
    println!(
        "  ObjectEstimator::update (EKF + observability + task yaw): {:.1} ns per step",
        median(&mut est_ns)
    );
}
