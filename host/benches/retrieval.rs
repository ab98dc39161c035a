//! Retrieval benchmark on the anchor workload (`../shared/anchors/data`, or the directory
//! in `DEXMULTI_ANCHORS`): 40 demonstrations x 2 objects x 72 yaws x 512 points.
//!
//! Prints the fast search's median time on one core, checks that its (i*, θ*) equal the
//! exact brute-force Chamfer argmin (pairwise, f64) in shared-yaw mode (the anchor's
//! objective) and per-object mode, and prints the ratio to scipy's cKDTree loop: measured
//! in the same run when a Python with numpy and scipy is found (`DEXMULTI_BENCH_PYTHON`,
//! else `<workspace>/.venv-bench`; `benches/python/retrieval_reference.py`), otherwise against the stored anchor figure.
//!
//! `cargo bench -p dexmulti --bench retrieval`

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::needless_range_loop
)]

#[path = "common/reference_python.rs"]
mod reference_python;

use std::path::{Path, PathBuf};
use std::time::Instant;

use dexmulti::canonical::{Point3, wrap_angle};
use dexmulti::perception::io::npy::parse_floats;
use dexmulti::retrieval::chamfer::chamfer_brute_yaw;
use dexmulti::retrieval::{ObservedCloud, RetrievalConfig, RetrievalIndex, YawMode, YawSet};

/// scipy cKDTree, 5760 Chamfers, workers=1, from `perception_anchor.json` on this machine.
const ANCHOR_SCIPY_MS: f64 = 2466.0;
const TRUE_DEMO: usize = 17;
/// Timed searches per mode.
const RUNS: usize = 101;

fn anchors() -> PathBuf {
    std::env::var_os("DEXMULTI_ANCHORS").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/anchors/data"),
        PathBuf::from,
    )
}

fn load(path: &Path) -> (Vec<usize>, Vec<f64>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    parse_floats(&bytes).unwrap()
}

fn clouds(path: &Path) -> Vec<Vec<Point3>> {
    let (shape, v) = load(path);
    let [d, n, 3] = shape[..] else {
        panic!("{}: shape {shape:?}", path.display())
    };
    (0..d)
        .map(|i| {
            (0..n)
                .map(|j| [0, 1, 2].map(|a| v[(i * n + j) * 3 + a]))
                .collect()
        })
        .collect()
}

fn cloud(path: &Path) -> Vec<Point3> {
    let (shape, v) = load(path);
    assert_eq!(shape.len(), 2, "{}", path.display());
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn centred(p: &[Point3]) -> Vec<Point3> {
    let n = p.len() as f64;
    let c = [0, 1, 2].map(|a| p.iter().map(|q| q[a]).sum::<f64>() / n);
    p.iter()
        .map(|q| [q[0] - c[0], q[1] - c[1], q[2] - c[2]])
        .collect()
}

/// Pairwise brute force over every demonstration and yaw: shared or per-object optimum.
fn brute(lib: &[Vec<Vec<Point3>>], obs: &[Vec<Point3>], yaws: usize) -> [(usize, Vec<usize>); 2] {
    let n_demo = lib[0].len();
    let mut cd = vec![vec![vec![0.0; yaws]; n_demo]; obs.len()];
    for (o, per_demo) in cd.iter_mut().enumerate() {
        for (d, row) in per_demo.iter_mut().enumerate() {
            for (k, v) in row.iter_mut().enumerate() {
                let theta = std::f64::consts::TAU * k as f64 / yaws as f64;
                *v = chamfer_brute_yaw(&obs[o], &lib[o][d], theta);
            }
        }
    }
    let argmin = |v: &[f64]| (0..v.len()).min_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
    // shared
    let mut best = (f64::INFINITY, 0, 0);
    for d in 0..n_demo {
        for k in 0..yaws {
            let s: f64 = (0..obs.len()).map(|o| cd[o][d][k]).sum();
            if s < best.0 {
                best = (s, d, k);
            }
        }
    }
    // per object
    let totals: Vec<f64> = (0..n_demo)
        .map(|d| (0..obs.len()).map(|o| cd[o][d][argmin(&cd[o][d])]).sum())
        .collect();
    let d_po = argmin(&totals);
    let ks = (0..obs.len()).map(|o| argmin(&cd[o][d_po])).collect();
    [(best.1, vec![best.2; obs.len()]), (d_po, ks)]
}

fn python_reference(dir: &Path) -> Option<f64> {
    let python = reference_python::reference_python("DEXMULTI_BENCH_PYTHON")?;
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/python/retrieval_reference.py");
    let out = std::process::Command::new(python)
        .arg(script)
        .arg(dir)
        .arg("3")
        .output()
        .expect("running the Python reference");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    println!("python reference: {}", text.trim());
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("reference JSON");
    assert_eq!(v["demo"].as_u64(), Some(TRUE_DEMO as u64), "reference demo");
    v["median_ms"].as_f64()
}

fn main() {
    let dir = anchors();
    if !dir.join("lib_A.npy").exists() {
        println!(
            "retrieval bench skipped: no anchor data in {}",
            dir.display()
        );
        return;
    }
    let lib_a = clouds(&dir.join("lib_A.npy"));
    let lib_b = clouds(&dir.join("lib_B.npy"));
    let obs = [
        centred(&cloud(&dir.join("objA_fps512.npy"))),
        centred(&cloud(&dir.join("objB_fps512.npy"))),
    ];
    let config = RetrievalConfig::default();
    let yaws = config.yaw_hypotheses;
    let demos: Vec<Vec<Vec<Point3>>> = lib_a
        .iter()
        .zip(&lib_b)
        .map(|(a, b)| vec![a.clone(), b.clone()])
        .collect();
    let t = Instant::now();
    let index = RetrievalIndex::new(vec!["A".into(), "B".into()], demos, &config).unwrap();
    println!(
        "index: {} demonstrations x 2 objects, built in {:.1} ms, fields {:.1} MB",
        index.demonstrations(),
        t.elapsed().as_secs_f64() * 1e3,
        index.field_bytes() as f64 / 1e6
    );
    let observed = [
        ObservedCloud {
            label: "A",
            points: &obs[0],
        },
        ObservedCloud {
            label: "B",
            points: &obs[1],
        },
    ];
    let t = Instant::now();
    let brute_force = brute(&[lib_a, lib_b], &obs, yaws);
    println!(
        "brute force (pairwise f64, 2 x 5760 Chamfers): {:.0} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    let step = 360.0 / yaws as f64;
    let mut fast_ms = 0.0;
    for (name, mode, want) in [
        ("shared yaw", YawMode::Shared(YawSet::Grid), &brute_force[0]),
        (
            "per-object yaw",
            YawMode::PerObject(vec![YawSet::Grid; 2]),
            &brute_force[1],
        ),
    ] {
        let mut times = Vec::new();
        let mut result = None;
        for _ in 0..RUNS {
            let t = Instant::now();
            let r = index.retrieve(&observed, &mode).unwrap();
            times.push(t.elapsed().as_secs_f64() * 1e3);
            result = Some(r);
        }
        let r = result.unwrap();
        let fastest = times.iter().copied().fold(f64::INFINITY, f64::min);
        let ms = median(times);
        let got_k: Vec<usize> = r
            .object_yaw_rad
            .iter()
            .map(|y| {
                ((y.rem_euclid(std::f64::consts::TAU) / step.to_radians()).round() as usize) % yaws
            })
            .collect();
        println!(
            "fast {name}: {ms:.2} ms median of {RUNS} (fastest {fastest:.2} ms); demo {} yaw {:.1} deg \
             (k {:?}), score {:.4e} m2, runner-up {:?} margin {:.3e} m2, {} hypotheses, {} exact Chamfers",
            r.demo,
            wrap_angle(r.yaw_rad).to_degrees(),
            got_k,
            r.score,
            r.runner_up,
            r.runner_up_margin,
            r.hypotheses,
            r.exact_evaluations
        );
        println!(
            "  phases of the last run: prepare {:.2} ms, estimate {:.2} ms, exact {:.2} ms",
            r.timing.prepare_s * 1e3,
            r.timing.estimate_s * 1e3,
            r.timing.exact_s * 1e3
        );
        println!(
            "brute force {name}: demo {} k {:?}  ->  {}",
            want.0,
            want.1,
            if (r.demo, &got_k) == (want.0, &want.1) {
                "SAME"
            } else {
                "DIFFERENT"
            }
        );
        assert_eq!(
            (r.demo, &got_k),
            (want.0, &want.1),
            "{name}: fast differs from brute force"
        );
        if name == "shared yaw" {
            assert_eq!(r.demo, TRUE_DEMO);
            assert!((wrap_angle(r.yaw_rad) + 45f64.to_radians()).abs() < 1e-9);
            fast_ms = ms;
        }
    }
    match python_reference(&dir) {
        Some(py_ms) => println!(
            "ratio to scipy cKDTree measured in this run ({py_ms:.0} ms): {:.0}x",
            py_ms / fast_ms
        ),
        None => println!(
            "ratio to the stored anchor figure (scipy cKDTree {ANCHOR_SCIPY_MS} ms, not measured \
             in this run; run scripts/bench once, or set DEXMULTI_BENCH_PYTHON): {:.0}x",
            ANCHOR_SCIPY_MS / fast_ms
        ),
    }
}
