//! The DexCap-like import (`dexmulti record --source dexcap`): a directory of frame folders
//! becomes a recording whose frames hold exactly the files' values, in numeric frame order,
//! and every malformed file is refused with an error naming it.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use dexmulti::perception::io::write_cloud;
use dexmulti::recording::dexcap::{ImportError, ImportHeader, import, read_pose};
use dexmulti::recording::read_recording;

/// A fresh directory under the system's temporary one.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexmulti-dexcap-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn header() -> ImportHeader {
    ImportHeader {
        task: "grasp-grasp".into(),
        instruction: "grasp the box, then grasp the can".into(),
        objects: vec!["box".into(), "can".into()],
        hand: "leap".into(),
        rate_hz: 10.0,
    }
}

/// A TCP pose at `x` m along the base x axis, turned 90° about z.
fn pose_text(x: f64) -> String {
    format!("0 -1 0 {x}\n1 0 0 0.1\n0 0 1 0.3\n0 0 0 1\n")
}

fn hand_text(k: usize) -> String {
    (0..16)
        .map(|j| format!("{}", 0.01 * (k * 16 + j) as f64))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Frame folder `frame_<k>` with a pose and hand joints.
fn write_frame(dir: &Path, k: usize) -> PathBuf {
    let f = dir.join(format!("frame_{k}"));
    std::fs::create_dir_all(&f).unwrap();
    std::fs::write(f.join("pose.txt"), pose_text(0.4 + 0.01 * k as f64)).unwrap();
    std::fs::write(f.join("hand_joints.txt"), hand_text(k)).unwrap();
    f
}

#[test]
fn frames_are_imported_in_numeric_order_with_their_values() {
    let d = scratch("order");
    let src = d.join("demo");
    // 0, 2, 10: numeric order, not the names' order (which puts 10 before 2).
    for k in [10, 0, 2] {
        write_frame(&src, k);
    }
    let f2 = src.join("frame_2");
    std::fs::write(f2.join("arm_joints.txt"), "0 0.1 0.2 0.3 0.4 0.5 0.6").unwrap();
    std::fs::create_dir_all(f2.join("objects")).unwrap();
    let cloud = vec![[0.5, 0.0, 0.05], [0.51, 0.01, 0.06], [0.49, -0.02, 0.04]];
    write_cloud(&f2.join("objects/box.npy"), &cloud).unwrap();
    std::fs::write(f2.join("color_image.jpg"), b"\xff\xd8 jpeg bytes").unwrap();
    // Entries that are not frame folders are ignored.
    std::fs::write(src.join("frame_3"), b"a file, not a folder").unwrap();
    std::fs::create_dir_all(src.join("frame_x")).unwrap();

    let out = d.join("demo.mcap");
    let summary = import(&src, &out, &header(), None).unwrap();
    assert_eq!(
        (
            summary.frames,
            summary.with_clouds,
            summary.with_color,
            summary.with_depth
        ),
        (3, 1, 1, 0)
    );
    let rec = read_recording(&out).unwrap();
    let task = rec.task.unwrap();
    assert_eq!(task.objects, ["box", "can"]);
    assert!(task.source.starts_with("dexcap-import"), "{}", task.source);
    assert_eq!(rec.frames.len(), 3);
    for (i, (frame, k)) in rec.frames.iter().zip([0usize, 2, 10]).enumerate() {
        // Frame numbers count periods at 10 Hz: the missing ones are gaps in time.
        assert!((frame.time_s - k as f64 / 10.0).abs() < 1e-12, "frame {i}");
        let tcp = frame.tcp.as_ref().unwrap();
        let x = 0.4 + 0.01 * k as f64;
        assert_eq!(tcp.position_m, [x, 0.1, 0.3], "frame {i}");
        // 90° about z: w = cos 45°, z = sin 45° (either sign of the quaternion).
        let q = tcp.orientation_wxyz;
        let s = if q[0] < 0.0 { -1.0 } else { 1.0 };
        let h = std::f64::consts::FRAC_1_SQRT_2;
        for (got, want) in q.iter().map(|v| s * v).zip([h, 0.0, 0.0, h]) {
            assert!((got - want).abs() < 1e-12, "frame {i}: {q:?}");
        }
        let hand = frame.hand_joints_rad.unwrap();
        for (j, v) in hand.iter().enumerate() {
            assert!((v - 0.01 * (k * 16 + j) as f64).abs() < 1e-12);
        }
    }
    let f = &rec.frames[1];
    assert_eq!(f.arm_joints_rad, Some([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]));
    assert_eq!(rec.frames[0].arm_joints_rad, None);
    let boxes = f.object("box").unwrap();
    assert_eq!(boxes.points.len(), 3);
    for (p, q) in boxes.points.iter().zip(&cloud) {
        for a in 0..3 {
            assert!((p[a] - q[a]).abs() < 1e-6, "{p:?} vs {q:?}");
        }
    }
    assert!(f.object("can").is_none());
    let color = f.cameras[0].color.as_ref().unwrap();
    assert_eq!(
        (color.format.as_str(), &color.data[..]),
        ("jpeg", &b"\xff\xd8 jpeg bytes"[..])
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// The reason an import of `src` gave, which must be a bad-file error naming `file`.
fn bad_file(src: &Path, d: &Path, file: &str) -> String {
    match import(src, &d.join("out.mcap"), &header(), None) {
        Err(ImportError::BadFile { path, reason }) => {
            assert!(path.ends_with(file), "{} is not {file}", path.display());
            reason
        }
        other => panic!("expected a bad {file}, got {other:?}"),
    }
}

#[test]
fn malformed_files_are_refused_and_named() {
    let d = scratch("bad");
    let src = d.join("demo");
    let f = write_frame(&src, 0);
    let cases: [(&str, &str, &str); 9] = [
        (
            "pose.txt",
            "1 0 0 0\n0 1 0 0\n0 0 1 0\n",
            "12 numbers, expected 16",
        ),
        (
            "pose.txt",
            "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n",
            "last row is not 0 0 0 1",
        ),
        (
            "pose.txt",
            "1 0 0 0\n0 2 0 0\n0 0 1 0\n0 0 0 1\n",
            "is not a rotation",
        ),
        // Orthonormal but a mirror image: no TCP pose, and no quaternion.
        (
            "pose.txt",
            "1 0 0 0\n0 1 0 0\n0 0 -1 0\n0 0 0 1\n",
            "is a reflection",
        ),
        (
            "hand_joints.txt",
            "0 0 0 NaN 0 0 0 0 0 0 0 0 0 0 0 0",
            "not a finite number",
        ),
        ("arm_joints.txt", "0 0 0", "3 numbers, expected 7"),
        // Finite but implausible: millimetres for metres, degrees for radians.
        (
            "pose.txt",
            "1 0 0 450\n0 1 0 0\n0 0 1 300\n0 0 0 1\n",
            "beyond 10 m of the base",
        ),
        (
            "hand_joints.txt",
            "0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 90",
            "joint 15 is 90 rad",
        ),
        (
            "arm_joints.txt",
            "0 0 0 0 -1e6 0 0",
            "joint 4 is -1000000 rad",
        ),
    ];
    for (file, text, reason) in cases {
        write_frame(&src, 0);
        std::fs::write(f.join(file), text).unwrap();
        let got = bad_file(&src, &d, file);
        assert!(got.contains(reason), "{file} {text:?}: {got}");
        let _ = std::fs::remove_file(f.join("arm_joints.txt"));
    }
    // A missing pose, a damaged cloud, and no frame folders at all.
    write_frame(&src, 0);
    std::fs::remove_file(f.join("pose.txt")).unwrap();
    let err = import(&src, &d.join("out.mcap"), &header(), None).unwrap_err();
    assert!(matches!(err, ImportError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains("pose.txt"), "{err}");
    write_frame(&src, 0);
    std::fs::create_dir_all(f.join("objects")).unwrap();
    std::fs::write(f.join("objects/can.npy"), b"\x93NUMPY garbage").unwrap();
    let got = bad_file(&src, &d, "objects/can.npy");
    assert!(got.contains("npy"), "{got}");
    // Clouds with no points or a non-finite point.
    write_cloud(&f.join("objects/can.npy"), &[]).unwrap();
    let got = bad_file(&src, &d, "objects/can.npy");
    assert!(got.contains("no points"), "{got}");
    write_cloud(
        &f.join("objects/can.npy"),
        &[[0.5, 0.0, 0.0], [f64::NAN, 0.0, 0.0]],
    )
    .unwrap();
    let got = bad_file(&src, &d, "objects/can.npy");
    assert!(got.contains("point 1 is not finite"), "{got}");
    std::fs::remove_dir_all(f.join("objects")).unwrap();
    // Two folders with one frame number.
    write_frame(&src, 1);
    std::fs::rename(src.join("frame_1"), src.join("frame_01")).unwrap();
    write_frame(&src, 1);
    let got = bad_file(&src, &d, "frame_1");
    assert!(got.contains("frame number 1 is also"), "{got}");
    std::fs::remove_dir_all(src.join("frame_01")).unwrap();
    // A stray frame number far beyond the others (an hour and more at 10 Hz).
    write_frame(&src, 36_001);
    let got = bad_file(&src, &d, "frame_36001");
    assert!(got.contains("beyond 3600 s"), "{got}");
    std::fs::remove_dir_all(src.join("frame_36001")).unwrap();
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let err = import(&empty, &d.join("out.mcap"), &header(), None).unwrap_err();
    assert!(matches!(err, ImportError::NoFrames { .. }), "{err:?}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// A failed import leaves the output as it was, with no partial file beside it: an
/// existing recording survives, and none appears where there was none.
#[test]
fn a_failed_import_leaves_the_output_as_it_was() {
    let d = scratch("atomic");
    let src = d.join("demo");
    for k in 0..5 {
        write_frame(&src, k);
    }
    let out = d.join("demo.mcap");
    assert_eq!(import(&src, &out, &header(), None).unwrap().frames, 5);
    let before = std::fs::read(&out).unwrap();
    // Frame 3 goes bad after frames 0-2 have been written.
    std::fs::write(src.join("frame_3/hand_joints.txt"), "0 0 0").unwrap();
    let got = bad_file(&src, &d, "frame_3/hand_joints.txt");
    assert!(got.contains("3 numbers"), "{got}");
    assert!(import(&src, &out, &header(), None).is_err());
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "the recording is untouched"
    );
    let fresh = d.join("fresh.mcap");
    assert!(import(&src, &fresh, &header(), None).is_err());
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n != "demo")
        .collect();
    assert_eq!(left, ["demo.mcap"], "no new or partial files");
    assert_eq!(read_recording(&out).unwrap().frames.len(), 5);
    // An object listed twice is refused before anything is read.
    let mut twice = header();
    twice.objects = vec!["box".into(), "box".into()];
    std::fs::write(src.join("frame_3/hand_joints.txt"), hand_text(3)).unwrap();
    let err = import(&src, &fresh, &twice, None).unwrap_err();
    assert!(
        matches!(&err, ImportError::DuplicateObject { label, position: 1 } if label == "box"),
        "{err:?}"
    );
    assert!(!fresh.exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_rotation_within_the_tolerance_is_accepted() {
    let d = scratch("tolerance");
    let p = d.join("pose.txt");
    // Rounded to four decimals, as text files of poses often are.
    std::fs::write(
        &p,
        "0.7071 -0.7071 0 0\n0.7071 0.7071 0 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
    let pose = read_pose(&p).unwrap();
    let q = pose.orientation_wxyz;
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!((n - 1.0).abs() < 1e-9, "a unit quaternion: {q:?}");
    assert!(
        (q[3].abs() - (std::f64::consts::PI / 8.0).sin()).abs() < 1e-4,
        "{q:?}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn the_cli_imports_a_directory() {
    let d = scratch("cli");
    let src = d.join("demo");
    for k in 0..3 {
        write_frame(&src, k);
    }
    let out = d.join("demo.mcap");
    let run = Command::new(env!("CARGO_BIN_EXE_dexmulti"))
        .args(["record", "--source", "dexcap", "--dir"])
        .arg(&src)
        .arg("--output")
        .arg(&out)
        .args(["--objects", "box,can"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("imported 3 frames"), "{stdout}");
    assert_eq!(read_recording(&out).unwrap().frames.len(), 3);
    // A reflection in one frame: exit status 1 and the file named.
    std::fs::write(
        src.join("frame_1/pose.txt"),
        "-1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_dexmulti"))
        .args(["record", "--force", "--source", "dexcap", "--dir"])
        .arg(&src)
        .arg("--output")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("frame_1/pose.txt"), "{stderr}");
    assert!(stderr.contains("reflection"), "{stderr}");
    std::fs::remove_dir_all(&d).unwrap();
}
