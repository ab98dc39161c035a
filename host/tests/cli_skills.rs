//! `dexmulti record / inspect / library / retrieve` end to end through the binary,
//! including a recorder killed mid-recording and damaged library files.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dexmulti::perception::io::write_cloud;
use dexmulti::recording::read_recording;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dexmulti"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexmulti-cli-skills-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> Output {
    let out = bin().args(args).output().unwrap();
    if !out.status.success() {
        eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    }
    out
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn record_inspect_build_show_retrieve() {
    let d = tmpdir("flow");
    let mut recs = Vec::new();
    for seed in ["21", "22"] {
        let r = d.join(format!("demo{seed}.mcap"));
        let out = run(&[
            "record",
            "--source",
            "sim",
            "--seed",
            seed,
            "--duration-s",
            "20",
            "--no-contact-maps",
            "-o",
            p(&r),
        ]);
        assert!(out.status.success());
        assert!(
            stdout(&out).contains("recorded 200 frames"),
            "{}",
            stdout(&out)
        );
        recs.push(r);
    }
    // an existing output is not replaced without --force
    let again = run(&["record", "--duration-s", "1", "-o", p(&recs[0])]);
    assert!(!again.status.success() && stderr(&again).contains("--force"));
    let out = run(&["inspect", p(&recs[0])]);
    assert!(out.status.success());
    let text = stdout(&out);
    for want in [
        "grasp-grasp",
        "box, can",
        "status:    complete",
        "200 frames",
        "/objects/box/cloud",
        "foxglove.PointCloud",
        "gaps:      none",
    ] {
        assert!(text.contains(want), "{want:?} missing from\n{text}");
    }
    // Each channel once (the summary section repeats the channel records).
    let box_rows = text
        .lines()
        .filter(|l| l.trim_start().starts_with("/objects/box/cloud"));
    assert_eq!(box_rows.count(), 1, "{text}");
    let json: serde_json::Value =
        serde_json::from_str(&stdout(&run(&["inspect", "--json", p(&recs[0])]))).unwrap();
    assert_eq!(json["frames"], 200);
    let topics: Vec<&str> = json["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["topic"].as_str().unwrap())
        .collect();
    let mut unique = topics.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(unique.len(), topics.len(), "{topics:?}");
    // The output may not be one of the inputs: the library would replace a recording.
    let out = run(&[
        "library",
        "build",
        p(&recs[0]),
        p(&recs[1]),
        "-o",
        p(&recs[1]),
    ]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("is the input"), "{}", stderr(&out));
    assert!(run(&["inspect", p(&recs[1])]).status.success());
    let lib = d.join("lib.dexlib");
    let out = run(&["library", "build", p(&recs[0]), p(&recs[1]), "-o", p(&lib)]);
    assert!(out.status.success());
    assert!(
        stdout(&out).contains("keyframes box at frame"),
        "{}",
        stdout(&out)
    );
    let out = run(&["library", "show", p(&lib)]);
    assert!(out.status.success());
    let text = stdout(&out);
    assert!(
        text.contains("2 demonstrations") && text.contains("skill box"),
        "{text}"
    );
    // retrieve demo 1 back from its own first frame's clouds
    let rec = read_recording(&recs[1]).unwrap();
    let mut args = vec![
        "retrieve".to_string(),
        p(&lib).to_string(),
        "--json".to_string(),
    ];
    for o in &rec.frames[0].objects {
        let f = d.join(format!("{}.npy", o.label));
        write_cloud(&f, &o.points).unwrap();
        args.push("--cloud".into());
        args.push(format!("{}={}", o.label, f.display()));
    }
    let out = bin().args(&args).output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(v["demo"], 1, "{v}");
    assert!(v["search_ms"].as_f64().unwrap() > 0.0);
    assert!(v["runner_up_margin"].as_f64().unwrap() > 0.0);
    // the same view in the base frame is the canonical one turned by the PCA yaw
    let canon_yaw = rec.task.is_some().then(|| {
        let lib = dexmulti::skills::read_library(&lib).unwrap();
        lib.demonstrations[1].objects[0].frame.yaw_rad
    });
    let got = v["objects"][0]["yaw_rad"].as_f64().unwrap();
    assert!(
        dexmulti::canonical::wrap_angle(got - canon_yaw.unwrap()).abs() < 0.05,
        "{got}"
    );
    // an unknown label is a clear error
    let out = run(&[
        "retrieve",
        p(&lib),
        "--cloud",
        &format!("cat={}", d.join("can.npy").display()),
    ]);
    assert!(
        !out.status.success() && stderr(&out).contains("\"cat\""),
        "{}",
        stderr(&out)
    );
    // A stray far point is named, with the limit that refused it: up to where squares
    // overflow, and 1e46 m off (which once hung the nearest-point search).
    let first = &rec.frames[0].objects[0];
    for far in [-3e200, 1e46, 2.5] {
        let mut points = first.points.clone();
        points[5][2] = far;
        let f = d.join("far.npy");
        write_cloud(&f, &points).unwrap();
        let mut far_args = args.clone();
        far_args[4] = format!("{}={}", first.label, f.display());
        let out = bin().args(&far_args).output().unwrap();
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{far}: {err}");
        assert!(
            err.contains(&format!(
                "point 5 of the observed cloud of object {:?}",
                first.label
            )) && err.contains("max_cloud_radius_m = 1 m"),
            "{err}"
        );
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_killed_recorder_leaves_a_readable_recording() {
    let d = tmpdir("killed");
    let r = d.join("killed.mcap");
    let out = run(&[
        "record",
        "--duration-s",
        "20",
        "--no-contact-maps",
        "--abort-after-frames",
        "37",
        "-o",
        p(&r),
    ]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "the recorder died mid-recording"
    );
    let rec = read_recording(&r).unwrap();
    assert_eq!(
        rec.frames.len(),
        37,
        "every frame written before the crash is there"
    );
    let out = run(&["inspect", p(&r)]);
    assert!(out.status.success(), "inspect reports, it does not fail");
    let text = stdout(&out);
    assert!(
        text.contains("not closed") && text.contains("37 frames"),
        "{text}"
    );
    // and cutting it mid-record is a truncation, still readable
    let bytes = std::fs::read(&r).unwrap();
    std::fs::write(&r, &bytes[..bytes.len() - 100]).unwrap();
    let out = run(&["inspect", p(&r)]);
    assert!(out.status.success());
    assert!(
        stdout(&out).contains("status:    truncated"),
        "{}",
        stdout(&out)
    );
    // a library build from it fails cleanly: the second object was never reached
    let out = run(&["library", "build", p(&r), "-o", p(&d.join("x.dexlib"))]);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(
        err.contains("killed.mcap") && err.contains("never gets sustained contact"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn damaged_libraries_are_clear_errors() {
    let d = tmpdir("damaged");
    let clouds = d.join("a.npy");
    // a 2 x 3 x 3 stack: two demonstrations of one object
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    let mut header = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3, 3), }".to_string();
    while !(10 + header.len() + 1).is_multiple_of(64) {
        header.push(' ');
    }
    header.push('\n');
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for v in [
        0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 0.03,
        0.0f64,
    ] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(&clouds, &bytes).unwrap();
    let lib = d.join("a.dexlib");
    let out = run(&[
        "library",
        "from-clouds",
        "--task",
        "t",
        "--object",
        &format!("a={}", clouds.display()),
        "-o",
        p(&lib),
    ]);
    assert!(out.status.success());
    assert!(stdout(&out).contains("2 demonstrations"));
    let good = std::fs::read(&lib).unwrap();
    for (name, bytes, want) in [
        ("truncated", good[..good.len() / 2].to_vec(), "truncated"),
        (
            "flipped",
            {
                let mut b = good.clone();
                let i = b.len() - 30;
                b[i] ^= 1;
                b
            },
            "corrupt",
        ),
        (
            "version",
            {
                let mut b = good.clone();
                b[8] = 9;
                b
            },
            "format version 9 is not supported",
        ),
        (
            "garbage",
            b"hello world".to_vec(),
            "not a dexmulti skill library",
        ),
    ] {
        let f = d.join(format!("{name}.dexlib"));
        std::fs::write(&f, &bytes).unwrap();
        for args in [
            vec!["library", "show", p(&f)],
            vec!["retrieve", p(&f), "--cloud", "a=x.npy"],
        ] {
            let out = run(&args);
            assert!(!out.status.success(), "{name}");
            let err = stderr(&out);
            assert!(
                err.contains(want) && err.contains(&format!("{name}.dexlib")),
                "{name}: {err}"
            );
            assert!(!err.contains("panicked"), "{err}");
        }
    }
    // a cloud file of the wrong shape
    let flat = d.join("flat.npy");
    write_cloud(&flat, &[[0.0; 3]; 4]).unwrap();
    let out = run(&[
        "library",
        "from-clouds",
        "--task",
        "t",
        "--object",
        &format!("a={}", flat.display()),
        "-o",
        p(&d.join("b.dexlib")),
    ]);
    assert!(
        !out.status.success() && stderr(&out).contains("D x N x 3"),
        "{}",
        stderr(&out)
    );
    std::fs::remove_dir_all(&d).ok();
}

/// The anchor workload through the CLI: demonstration 17 at θ = −45° (the anchor script's
/// "k = 9, 45°" is the opposite rotation, applied to the observation).
#[test]
fn anchor_library_from_clouds_retrieves_demo_17() {
    let data = std::env::var_os("DEXMULTI_ANCHORS").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/anchors/data"),
        PathBuf::from,
    );
    if !data.join("lib_A.npy").exists() {
        eprintln!("skipped: no anchor data in {}", data.display());
        return;
    }
    let d = tmpdir("anchor");
    let lib = d.join("anchor.dexlib");
    let a = format!("A={}", data.join("lib_A.npy").display());
    let b = format!("B={}", data.join("lib_B.npy").display());
    assert!(
        run(&[
            "library",
            "from-clouds",
            "--task",
            "anchor",
            "--object",
            &a,
            "--object",
            &b,
            "-o",
            p(&lib)
        ])
        .status
        .success()
    );
    let oa = format!("A={}", data.join("objA_fps512.npy").display());
    let ob = format!("B={}", data.join("objB_fps512.npy").display());
    for extra in [
        &["--yaws", "72", "--shared-yaw"][..],
        &["--yaws", "72"][..],
        &[][..],
    ] {
        let mut args = vec![
            "retrieve",
            p(&lib),
            "--cloud",
            &oa,
            "--cloud",
            &ob,
            "--json",
        ];
        args.extend_from_slice(extra);
        let out = run(&args);
        assert!(out.status.success());
        let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
        assert_eq!(v["demo"], 17, "{extra:?}: {v}");
        let yaw = v["yaw_rad"].as_f64().unwrap();
        assert!(
            (yaw + std::f64::consts::FRAC_PI_4).abs() < 2f64.to_radians(),
            "{extra:?}: {yaw}"
        );
    }
    std::fs::remove_dir_all(&d).ok();
}
