//! `dexmulti demo` (the main job) and `dexmulti run` as processes: the demo builds and
//! keeps a library; `run` then executes the task against a real-time controller started
//! here (the code of `dexmulti-rt`) on the same simulated cell, records the run, and
//! `inspect` reads the recording back. Bad input gets clear errors.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::{dexmulti, text};

use std::path::{Path, PathBuf};

use dexmulti::config::CellConfig;
use rt_controller::runtime::Runtime;

fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dexmulti-cli-run-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sim_cell() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/sim-cell.toml"))
        .unwrap()
}

#[test]
fn the_demo_then_run_against_the_controller_and_inspect_the_recording() {
    let dir = scratch("flow");
    let demo = dexmulti()
        .args(["demo", "--seed", "4", "--demonstrations", "2", "--keep"])
        .arg(&dir)
        .output()
        .unwrap();
    let all = text(&demo);
    assert!(demo.status.success(), "{all}");
    for expected in [
        "retrieved demonstration",
        "subtask 1 Grasp box: aligned in",
        "subtask 2 Grasp can: aligned in",
        ", holding box;",
        "from the keyframe pose of the true object pose",
        "hand joints at the end",
        "thumb DIP",
        " Hz), ",
        "errors: ",
        "faults 0x0",
        "demo OK",
    ] {
        assert!(all.contains(expected), "missing {expected:?} in:\n{all}");
    }
    let library = dir.join("grasp-grasp.dexlib");
    assert!(library.exists());

    // The same simulated cell, its own link, alignment only (a shorter run).
    let link = format!("/dev/shm/dexmulti-cli-run-{}.link", std::process::id());
    let cell_text = sim_cell().replace("/dev/shm/dexmulti-sim-cell.link", &link);
    let cell_path = dir.join("cell.toml");
    std::fs::write(&cell_path, &cell_text).unwrap();
    let cell = CellConfig::from_toml(&cell_text, &cell_path).unwrap();
    let rt = Runtime::start(&cell.rt_config()).unwrap();
    let record = dir.join("run.mcap");
    let run = dexmulti()
        .args(["run", "--config"])
        .arg(&cell_path)
        .arg("--library")
        .arg(&library)
        .args(["--no-replay", "--record"])
        .arg(&record)
        .arg("Grasp the box and then grasp the can.")
        .output()
        .unwrap();
    let all = text(&run);
    assert!(run.status.success(), "{all}");
    for expected in [
        "grasp box, grasp can",
        "frames: simulated, 2 objects",
        "robot: dexmulti-rt on",
        "settled after",
        "subtask 2 Grasp can: aligned in",
        "task done: 2 subtasks",
        "recorded ",
    ] {
        assert!(all.contains(expected), "missing {expected:?} in:\n{all}");
    }
    let shutdown = rt.stop().unwrap();
    assert_eq!(shutdown.state.faults, 0);
    assert!(shutdown.state.counters.setpoints_accepted > 10);

    let inspect = dexmulti().arg("inspect").arg(&record).output().unwrap();
    let all = text(&inspect);
    assert!(inspect.status.success(), "{all}");
    assert!(all.contains("grasp-grasp"), "{all}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn run_reports_bad_input_clearly() {
    let dir = scratch("bad");
    let cell_path = dir.join("cell.toml");
    let link = format!("/dev/shm/dexmulti-cli-run-bad-{}.link", std::process::id());
    std::fs::write(
        &cell_path,
        sim_cell().replace("/dev/shm/dexmulti-sim-cell.link", &link),
    )
    .unwrap();
    let missing = dexmulti()
        .args(["run", "--config"])
        .arg(&cell_path)
        .args(["--library", "/nonexistent/lib.dexlib", "grasp the box"])
        .output()
        .unwrap();
    assert!(!missing.status.success());
    assert!(
        text(&missing).contains("/nonexistent/lib.dexlib"),
        "{}",
        text(&missing)
    );

    // A library from clouds only: the instruction's vocabulary is named, and a task it
    // cannot run (no skills) is refused before anything moves.
    let clouds = dir.join("box.npy");
    let cloud_text: Vec<u8> = npy_one_cloud();
    std::fs::write(&clouds, cloud_text).unwrap();
    let lib = dir.join("clouds.dexlib");
    let built = dexmulti()
        .args([
            "library",
            "from-clouds",
            "--task",
            "grasp the box",
            "--object",
        ])
        .arg(format!("box={}", clouds.display()))
        .arg("-o")
        .arg(&lib)
        .output()
        .unwrap();
    assert!(built.status.success(), "{}", text(&built));
    let unknown = dexmulti()
        .args(["run", "--config"])
        .arg(&cell_path)
        .arg("--library")
        .arg(&lib)
        .arg("juggle the box")
        .output()
        .unwrap();
    assert!(!unknown.status.success());
    let all = text(&unknown);
    assert!(all.contains("juggle") && all.contains("grasp"), "{all}");
    let no_rt = dexmulti()
        .args(["run", "--wait-s", "0.2", "--config"])
        .arg(&cell_path)
        .arg("--library")
        .arg(&lib)
        .arg("grasp the box")
        .output()
        .unwrap();
    assert!(!no_rt.status.success());
    let all = text(&no_rt);
    // Refused before anything is started or attached.
    assert!(all.contains("fewer skills"), "{all}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A 1 x 64 x 3 float64 `.npy` array: one canonical cloud (a small box's corners and
/// edges), enough for a library.
fn npy_one_cloud() -> Vec<u8> {
    let n = 64;
    let header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': (1, {n}, 3), }}");
    let mut h = header.into_bytes();
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(b' ');
    }
    h.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(&h);
    for i in 0..n {
        let t = i as f64 / n as f64;
        for v in [
            0.04 * (t * std::f64::consts::TAU).cos(),
            0.025 * (t * std::f64::consts::TAU).sin(),
            0.12 * t,
        ] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

#[test]
fn record_from_the_cell_while_it_executes_a_trajectory() {
    let dir = scratch("cell");
    let link = format!("/dev/shm/dexmulti-cli-record-{}.link", std::process::id());
    let cell_text = sim_cell().replace("/dev/shm/dexmulti-sim-cell.link", &link);
    let cell_path = dir.join("cell.toml");
    std::fs::write(&cell_path, &cell_text).unwrap();
    let cell = CellConfig::from_toml(&cell_text, &cell_path).unwrap();
    let rt = Runtime::start(&cell.rt_config()).unwrap();
    let wave = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/trajectories/wave.csv");
    let out = dir.join("live.mcap");
    let rec = dexmulti()
        .args(["record", "--source", "cell", "--config"])
        .arg(&cell_path)
        .arg("--trajectory")
        .arg(&wave)
        .args(["--objects", "box,can", "--task", "wave", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let all = text(&rec);
    assert!(rec.status.success(), "{all}");
    assert!(
        all.contains("recorded 81 frames (8.0 s at 10 Hz) from cell sim-cell"),
        "{all}"
    );
    let shutdown = rt.stop().unwrap();
    assert_eq!(shutdown.state.faults, 0);
    // Every one of the 81 setpoints reached the controller and none was refused. A
    // recorder that a loaded machine wakes late sends two in one control cycle; the
    // older is then superseded, not lost, so the two counts add up to 81.
    let c = shutdown.state.counters;
    assert_eq!(c.setpoints_accepted + c.setpoints_superseded, 81, "{c:?}");
    let rejected = c.rejected_non_finite
        + c.rejected_quaternion
        + c.rejected_workspace
        + c.rejected_joint_limits
        + c.rejected_stale;
    assert_eq!(rejected, 0, "{c:?}");
    assert!(c.setpoints_accepted >= 40, "{c:?}");
    let read = dexmulti::recording::read_recording(&out).unwrap();
    assert_eq!(read.frames.len(), 81);
    let with_box = read
        .frames
        .iter()
        .filter(|f| f.object("box").is_some())
        .count();
    assert!(
        with_box > 40,
        "clouds at the camera rate: {with_box} of 81 frames"
    );
    // The measured TCP followed the wave (the arm moved).
    let first = read.frames[0].tcp.unwrap().position_m;
    let moved = read
        .frames
        .iter()
        .map(|f| {
            let p = f.tcp.unwrap().position_m;
            ((p[0] - first[0]).powi(2) + (p[1] - first[1]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    assert!(moved > 0.02, "the arm moved {moved} m");

    // Missing pieces are named.
    let no_traj = dexmulti()
        .args(["record", "--source", "cell", "--config"])
        .arg(&cell_path)
        .args(["--objects", "box", "-o"])
        .arg(dir.join("x.mcap"))
        .output()
        .unwrap();
    assert!(!no_traj.status.success());
    assert!(
        text(&no_traj).contains("--trajectory"),
        "{}",
        text(&no_traj)
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `stream`'s numbers are checked before anything is attached: a NaN or negative
/// tolerance would pass every error, and durations of 1e300 s overflowed the clock's
/// nanoseconds (a skipped approach, an immediate give-up).
#[test]
fn stream_refuses_tolerances_and_durations_it_cannot_use() {
    for (flag, value, says) in [
        (
            "--tolerance-m",
            "nan",
            "--tolerance-m must be a positive number",
        ),
        (
            "--tolerance-rad",
            "-0.1",
            "--tolerance-rad must be a positive number",
        ),
        (
            "--lag-s",
            "20",
            "--lag-s must be a number of seconds in 0..=5",
        ),
        ("--approach-s", "1e300", "--approach-s must be"),
        ("--settle-s", "inf", "--settle-s must be"),
        ("--wait-s", "1e300", "--wait-s must be"),
    ] {
        let out = dexmulti()
            .args(["stream", "--config", "/nonexistent/cell.toml"])
            .args([
                "--trajectory",
                "/nonexistent/t.csv",
                &format!("{flag}={value}"),
            ])
            .output()
            .unwrap();
        let t = text(&out);
        assert!(!out.status.success(), "{flag} {value}: {t}");
        assert!(t.contains(says), "{flag} {value}: {t}");
    }
}
