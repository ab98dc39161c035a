//! The `dexmulti` binary end to end: the LEAP bring-up demo, `virtual leap` as a separate process, and
//! `hand leap` against it.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::{dexmulti, text};

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

/// The tests below each run a virtual hand in real time; one at a time keeps them from
/// competing for the two CPUs of a CI machine.
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

struct VirtualLeap {
    child: Child,
    link: PathBuf,
}

impl VirtualLeap {
    fn start(extra: &[&str]) -> Self {
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("dexmulti-cli-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let link = dir.join("leap");
        let mut child = dexmulti()
            .args(["virtual", "leap", "--pty-link"])
            .arg(&link)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // The first stdout line is the path clients open: it is printed once serving.
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        assert_eq!(line.trim(), link.to_str().unwrap());
        Self { child, link }
    }

    fn terminate(mut self) -> std::process::ExitStatus {
        // SIGTERM, as a service manager or Ctrl-C in a terminal would send.
        let status = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
        self.child.wait().unwrap()
    }
}

impl Drop for VirtualLeap {
    fn drop(&mut self) {
        // A failed test must not leave a serving process behind.
        self.child.kill().ok();
        self.child.wait().ok();
    }
}

#[test]
fn leap_bring_up_demo_runs_clean() {
    let _serial = serial();
    let output = dexmulti().args(["demo", "leap"]).output().unwrap();
    let all = text(&output);
    assert!(output.status.success(), "{all}");
    assert!(
        all.contains("LEAP bring-up OK") && all.contains(" timeouts, 0 CRC"),
        "{all}"
    );
}

#[test]
fn virtual_leap_process_serves_scan_state_and_pose_until_sigterm() {
    let _serial = serial();
    let leap = VirtualLeap::start(&[]);
    let port = leap.link.to_str().unwrap().to_string();
    let scan = dexmulti()
        .args(["hand", "leap", "--port", &port, "scan"])
        .output()
        .unwrap();
    let all = text(&scan);
    assert!(scan.status.success(), "{all}");
    assert!(
        all.contains("16 of 16 motors found") && all.contains("XC330-M288"),
        "{all}"
    );

    let state = dexmulti()
        .args(["hand", "leap", "--port", &port, "state"])
        .output()
        .unwrap();
    let all = text(&state);
    assert!(state.status.success(), "{all}");
    assert!(all.contains("index MCP flex"), "{all}");

    let pose = dexmulti()
        .args(["hand", "leap", "--port", &port, "pose", "curl"])
        .output()
        .unwrap();
    let all = text(&pose);
    assert!(pose.status.success(), "{all}");
    // A reply lost to a scheduling stall of the test machine is retried and counted as a
    // timeout; a damaged one would be a protocol bug.
    assert!(all.contains(" timeouts, 0 CRC errors"), "{all}");

    let joints = "0,0.5,0.5,0.5,0,0.5,0.5,0.5,0,0.5,0.5,0.5,0.5,0.2,0.2,0.2";
    let pose = dexmulti()
        .args(["hand", "leap", "--port", &port, "pose", "--joints", joints])
        .output()
        .unwrap();
    assert!(pose.status.success(), "{}", text(&pose));

    let status = leap.terminate();
    assert!(
        status.success(),
        "virtual leap exits 0 on SIGTERM: {status:?}"
    );
}

#[test]
fn faults_on_the_command_line_reach_the_driver() {
    let _serial = serial();
    let leap = VirtualLeap::start(&["--absent", "2,13"]);
    let port = leap.link.to_str().unwrap().to_string();
    let scan = dexmulti()
        .args(["hand", "leap", "--port", &port, "scan"])
        .output()
        .unwrap();
    let all = text(&scan);
    assert!(!scan.status.success());
    assert!(
        all.contains("14 of 16 motors found") && all.contains("2 motors missing"),
        "{all}"
    );
    let pose = dexmulti()
        .args(["hand", "leap", "--port", &port, "pose", "flat"])
        .output()
        .unwrap();
    let all = text(&pose);
    assert!(!pose.status.success());
    assert!(all.contains("LEAP motors not answering: 2, 13"), "{all}");
    // `state` names them too (its combined read only times out as a whole).
    let state = dexmulti()
        .args(["hand", "leap", "--port", &port, "state"])
        .output()
        .unwrap();
    let all = text(&state);
    assert!(!state.status.success());
    assert!(all.contains("LEAP motors not answering: 2, 13"), "{all}");
    leap.terminate();
}

#[test]
fn overload_is_reported_then_cleared_by_reboot() {
    let _serial = serial();
    let leap = VirtualLeap::start(&["--overload", "6"]);
    let port = leap.link.to_str().unwrap().to_string();
    let scan = dexmulti()
        .args(["hand", "leap", "--port", &port, "scan"])
        .output()
        .unwrap();
    assert!(text(&scan).contains("overload"), "{}", text(&scan));
    let pose = dexmulti()
        .args(["hand", "leap", "--port", &port, "pose", "flat"])
        .output()
        .unwrap();
    assert!(!pose.status.success());
    assert!(text(&pose).contains("motor 6: overload"), "{}", text(&pose));
    let reboot = dexmulti()
        .args(["hand", "leap", "--port", &port, "reboot", "6"])
        .output()
        .unwrap();
    assert!(reboot.status.success(), "{}", text(&reboot));
    let pose = dexmulti()
        .args(["hand", "leap", "--port", &port, "pose", "flat"])
        .output()
        .unwrap();
    assert!(pose.status.success(), "{}", text(&pose));
    leap.terminate();
}

#[test]
fn bad_input_gets_clear_errors() {
    let output = dexmulti()
        .args(["hand", "leap", "--port", "/dev/nonexistent-leap", "state"])
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(
        text(&output).contains("no serial device at /dev/nonexistent-leap"),
        "{}",
        text(&output)
    );
    let output = dexmulti()
        .args(["demo", "leap", "--poses", "fist"])
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(text(&output).contains("known poses: flat, curl, pinch, spread"));
    let output = dexmulti()
        .args(["hand", "leap", "--port", "/x", "pose", "--joints", "1,2"])
        .output()
        .unwrap();
    assert!(
        text(&output).contains("--joints needs 16 values"),
        "{}",
        text(&output)
    );
    let output = dexmulti()
        .args(["virtual", "leap", "--drop-rate", "2"])
        .output()
        .unwrap();
    assert!(text(&output).contains("probability"), "{}", text(&output));
}

/// The virtual devices refuse fault settings that name nothing or cannot be served, before
/// they start: motors that are not on the bus, a return delay beyond the register, a
/// latency that would queue frames without bound, a bus name no client can open.
#[test]
fn virtual_devices_refuse_settings_they_cannot_serve() {
    for (args, says) in [
        (
            &["leap", "--absent", "3,16"][..],
            "--absent: motor 16 is not on the LEAP bus",
        ),
        (
            &["leap", "--overload", "99"][..],
            "--overload: motor 99 is not on the LEAP bus",
        ),
        (
            &["leap", "--return-delay-us", "1000"][..],
            "--return-delay-us must be 0..=508",
        ),
        (
            &["allegro", "--delay-ms", "1e9"][..],
            "--delay-ms must be 0..=10000 ms",
        ),
        (
            &["allegro", "--bus", "a b"][..],
            "--bus must be 1-15 printable",
        ),
        (
            &["allegro", "--bus", ""][..],
            "--bus must be 1-15 printable",
        ),
    ] {
        let out = dexmulti().arg("virtual").args(args).output().unwrap();
        let t = text(&out);
        assert!(!out.status.success(), "{args:?}: {t}");
        assert!(t.contains(says), "{args:?}: {t}");
    }
    let out = dexmulti()
        .args([
            "record",
            "--duration-s",
            "1e300",
            "-o",
            "/nonexistent/x.mcap",
        ])
        .output()
        .unwrap();
    let twice = dexmulti()
        .args([
            "record",
            "--source",
            "dexcap",
            "--dir",
            "/nonexistent",
            "--objects",
            "box,box",
        ])
        .args(["-o", "/nonexistent/x.mcap"])
        .output()
        .unwrap();
    assert!(
        text(&twice).contains("--objects lists \"box\" twice"),
        "{}",
        text(&twice)
    );
    assert!(
        text(&out).contains("--duration-s must be in (0, 3600] s, got 1e300"),
        "{}",
        text(&out)
    );
}
