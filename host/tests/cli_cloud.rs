//! `dexmulti cloud ...` end to end through the binary: every subcommand on small files,
//! outputs checked against the library, and bad input gives a non-zero exit.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use dexmulti::perception::Point3;
use dexmulti::perception::io::{read_cloud, read_labels, write_cloud};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dexmulti"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexmulti-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Two blobs and sparse outliers.
fn scene() -> Vec<Point3> {
    let mut r = dexmulti::rng::Rng::seed_from_u64(8);
    let mut pts = Vec::new();
    for c in [[0.5, 0.0, 0.05], [0.6, 0.1, 0.05]] {
        for _ in 0..1500 {
            pts.push([
                c[0] + r.normal() * 0.01,
                c[1] + r.normal() * 0.01,
                c[2] + r.normal() * 0.01,
            ]);
        }
    }
    for _ in 0..50 {
        pts.push([r.next_f64(), r.next_f64() - 0.5, r.next_f64() * 0.3]);
    }
    pts
}

fn run(args: &[&str]) -> std::process::Output {
    let out = bin().args(args).output().unwrap();
    if !out.status.success() {
        eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    }
    out
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn every_subcommand_on_every_format() {
    let d = tmpdir("all");
    let pts = scene();
    for ext in ["npy", "ply", "pcd"] {
        let input = d.join(format!("in.{ext}"));
        write_cloud(&input, &pts).unwrap();
        let out = d.join(format!("out.{ext}"));

        assert!(
            run(&[
                "cloud",
                "crop",
                "--in",
                p(&input),
                "--out",
                p(&out),
                "--min",
                "0.4,-0.1,-0.1",
                "--max",
                "0.7,0.2,0.2"
            ])
            .status
            .success()
        );
        let want: Vec<Point3> = pts
            .iter()
            .copied()
            .filter(|q| {
                q[0] >= 0.4
                    && q[0] <= 0.7
                    && q[1] >= -0.1
                    && q[1] <= 0.2
                    && q[2] >= -0.1
                    && q[2] <= 0.2
            })
            .collect();
        assert_eq!(read_cloud(&out).unwrap(), want);

        assert!(
            run(&[
                "cloud",
                "sor",
                "--in",
                p(&input),
                "--out",
                p(&out),
                "--neighbors",
                "20",
                "--std-ratio",
                "2.0"
            ])
            .status
            .success()
        );
        let kept = dexmulti::perception::sor::statistical_outlier_removal(&pts, 20, 2.0).unwrap();
        assert_eq!(read_cloud(&out).unwrap().len(), kept.len());

        assert!(
            run(&[
                "cloud",
                "ror",
                "--in",
                p(&input),
                "--out",
                p(&out),
                "--radius",
                "0.01",
                "--min-points",
                "5"
            ])
            .status
            .success()
        );
        let kept = dexmulti::perception::ror::radius_outlier_removal(&pts, 0.01, 5).unwrap();
        assert_eq!(read_cloud(&out).unwrap().len(), kept.len());

        let labels = d.join("labels.npy");
        let o = run(&[
            "cloud",
            "dbscan",
            "--in",
            p(&input),
            "--out",
            p(&out),
            "--eps",
            "0.01",
            "--min-points",
            "10",
            "--labels",
            p(&labels),
        ]);
        assert!(o.status.success());
        let lab = read_labels(&labels).unwrap();
        let want = dexmulti::perception::dbscan::dbscan(&pts, 0.01, 10).unwrap();
        assert_eq!(lab, want.iter().map(|&l| i64::from(l)).collect::<Vec<_>>());
        assert!(String::from_utf8_lossy(&o.stdout).contains("clusters"));

        assert!(
            run(&[
                "cloud",
                "fps",
                "--in",
                p(&input),
                "--out",
                p(&out),
                "--n",
                "64",
                "--start",
                "3"
            ])
            .status
            .success()
        );
        let fps = read_cloud(&out).unwrap();
        assert_eq!(fps.len(), 64);
        // input order kept
        let pos: Vec<usize> = fps
            .iter()
            .map(|q| pts.iter().position(|r| r == q).unwrap())
            .collect();
        assert!(pos.windows(2).all(|w| w[0] < w[1]));

        let o = run(&["cloud", "stats", p(&input)]);
        assert!(o.status.success());
        assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("points: {}", pts.len())));
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn denoise_with_config_and_timing() {
    let d = tmpdir("denoise");
    let input = d.join("in.npy");
    write_cloud(&input, &scene()).unwrap();
    let cfg = d.join("cell.toml");
    std::fs::write(
        &cfg,
        "[perception.fps]\npoints = 100\n[perception.dbscan]\nmin_points = 5\n",
    )
    .unwrap();
    let out = d.join("out.ply");
    let o = run(&[
        "cloud",
        "denoise",
        "--in",
        p(&input),
        "--out",
        p(&out),
        "--config",
        p(&cfg),
        "--timing",
    ]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for stage in ["crop", "downsample", "sor", "ror", "dbscan", "fps", "total"] {
        assert!(text.contains(stage), "{text}");
    }
    assert_eq!(read_cloud(&out).unwrap().len(), 100);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_input_fails_with_a_message() {
    let d = tmpdir("bad");
    let garbage = d.join("g.ply");
    std::fs::write(&garbage, b"definitely not a ply file").unwrap();
    let out = d.join("o.ply");
    for args in [
        vec!["cloud", "stats", p(&garbage)],
        vec![
            "cloud",
            "sor",
            "--in",
            p(&garbage),
            "--out",
            p(&out),
            "--neighbors",
            "5",
            "--std-ratio",
            "1",
        ],
        vec!["cloud", "stats", "missing.npy"],
        vec!["cloud", "stats", "file.xyz"],
    ] {
        let o = bin().args(&args).output().unwrap();
        assert!(!o.status.success(), "{args:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("error"),
            "{args:?}"
        );
    }
    // The cause is in the message once, not once per level of the error chain.
    let o = bin()
        .args(["cloud", "stats", "missing.npy"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(stderr.matches("(os error 2)").count(), 1, "{stderr}");
    assert!(stderr.contains("missing.npy"), "{stderr}");
    // A coordinate whose square overflows (a corrupt file) is named, not a panic.
    let mut far = scene();
    far[3][1] = -9.8e229;
    let far_file = d.join("far.npy");
    write_cloud(&far_file, &far).unwrap();
    for args in [
        vec!["cloud", "stats", p(&far_file)],
        vec![
            "cloud",
            "dbscan",
            "--in",
            p(&far_file),
            "--out",
            p(&out),
            "--eps",
            "0.02",
            "--min-points",
            "3",
        ],
    ] {
        let o = bin().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(
            stderr.contains("point 3 has coordinate -9.8e229 m"),
            "{stderr}"
        );
    }
    let good = d.join("c.npy");
    write_cloud(&good, &scene()).unwrap();
    let o = bin()
        .args([
            "cloud",
            "fps",
            "--in",
            p(&good),
            "--out",
            p(&out),
            "--n",
            "999999",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let o = bin()
        .args([
            "cloud",
            "ror",
            "--in",
            p(&good),
            "--out",
            p(&out),
            "--radius",
            "-1",
            "--min-points",
            "3",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let bad_cfg = d.join("bad.toml");
    std::fs::write(&bad_cfg, "[perception.sor]\nneighbours = 3\n").unwrap();
    let o = bin()
        .args([
            "cloud",
            "denoise",
            "--in",
            p(&good),
            "--out",
            p(&out),
            "--config",
            p(&bad_cfg),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    std::fs::remove_dir_all(&d).unwrap();
}

/// A closed standard output (`dexmulti cloud stats FILE | head -0`) is not a panic: the
/// command runs to its end and exits 0, saying nothing on stderr.
#[test]
fn a_closed_stdout_is_not_a_panic() {
    let d = tmpdir("epipe");
    let input = d.join("in.npy");
    write_cloud(&input, &scene()).unwrap();
    // The read end is closed before the command starts, so its first write fails with
    // EPIPE (Rust ignores SIGPIPE), whatever the timing.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = bin()
        .args(["cloud", "stats", p(&input)])
        .stdout(writer)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// `cloud stats` says when a cloud has no finite point (its bounds are undefined, not
/// 0), and prints clouds far beyond object scale in scientific notation; the kNN cell
/// estimate behind it no longer overflows for such clouds (it refused them, blaming a
/// grid cell size the user never set).
#[test]
fn stats_of_empty_and_huge_clouds() {
    let d = tmpdir("stats");
    for (name, pts) in [
        ("nan", vec![[f64::NAN, 0.0, 0.0]; 4]),
        ("empty", Vec::new()),
    ] {
        let f = d.join(format!("{name}.npy"));
        write_cloud(&f, &pts).unwrap();
        let out = run(&["cloud", "stats", p(&f)]);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{name}");
        assert!(text.contains("none (no finite point)"), "{name}: {text}");
    }
    let mut r = dexmulti::rng::Rng::seed_from_u64(3);
    let huge: Vec<Point3> = (0..200)
        .map(|_| std::array::from_fn(|_| (r.next_f64() - 0.5) * 2e140))
        .collect();
    let f = d.join("huge.npy");
    write_cloud(&f, &huge).unwrap();
    let out = run(&["cloud", "stats", p(&f)]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("e139") && !text.contains("000000000000"),
        "{text}"
    );
    let sor = d.join("sor.npy");
    let out = run(&[
        "cloud",
        "sor",
        "--in",
        p(&f),
        "--out",
        p(&sor),
        "--neighbors",
        "20",
        "--std-ratio",
        "2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
