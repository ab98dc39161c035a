//! `dexmulti virtual allegro` as a separate process and `dexmulti hand allegro` against it
//! over socketcand.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::{dexmulti, text};

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

struct VirtualAllegro {
    child: Child,
    addr: String,
}

impl VirtualAllegro {
    fn start() -> Self {
        let mut child = dexmulti()
            .args([
                "virtual",
                "allegro",
                "--socketcand",
                "127.0.0.1:0",
                "--serial",
                "TEST1234",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        Self {
            child,
            addr: line.trim().to_string(),
        }
    }
}

impl Drop for VirtualAllegro {
    fn drop(&mut self) {
        self.child.kill().ok();
        self.child.wait().ok();
    }
}

#[test]
fn info_monitor_and_pose_against_a_virtual_allegro_process() {
    let mut hand = VirtualAllegro::start();
    let info = dexmulti()
        .args(["hand", "allegro", "--socketcand", &hand.addr, "info"])
        .output()
        .unwrap();
    let all = text(&info);
    assert!(info.status.success(), "{all}");
    assert!(
        all.contains("serial SAH040TEST1234")
            && all.contains("right hand")
            && all.contains("thumb distal"),
        "{all}"
    );

    let pose = dexmulti()
        .args([
            "hand",
            "allegro",
            "--socketcand",
            &hand.addr,
            "pose",
            "curl",
            "--hold-s",
            "0.5",
        ])
        .output()
        .unwrap();
    let all = text(&pose);
    assert!(pose.status.success(), "{all}");
    assert!(all.contains("0 watchdog trips"), "{all}");

    // The pose command stopped the stream on exit; a session makes the hand stream again.
    let monitor = std::thread::scope(|s| {
        let addr = hand.addr.clone();
        let m = s.spawn(move || {
            dexmulti()
                .args([
                    "hand",
                    "allegro",
                    "--socketcand",
                    &addr,
                    "monitor",
                    "--seconds",
                    "2.5",
                    "--rates-only",
                ])
                .output()
                .unwrap()
        });
        std::thread::sleep(std::time::Duration::from_millis(300));
        let pose = dexmulti()
            .args([
                "hand",
                "allegro",
                "--socketcand",
                &hand.addr,
                "pose",
                "home",
                "--hold-s",
                "1.0",
            ])
            .output()
            .unwrap();
        assert!(pose.status.success(), "{}", text(&pose));
        m.join().unwrap()
    });
    let all = text(&monitor);
    assert!(monitor.status.success(), "{all}");
    // The one-second windows are not aligned with the session, so only check that the
    // monitor decodes and rates both streams (the exact 333 Hz is the python-can test's).
    let rate = |line: &str, id: &str| -> f64 {
        line.split(", ")
            .find_map(|part| {
                part.trim_start_matches("rates: ")
                    .strip_prefix(&format!("{id} "))
            })
            .and_then(|r| r.trim_end_matches(" Hz").parse().ok())
            .unwrap_or(0.0)
    };
    assert!(
        all.lines()
            .any(|l| rate(l, "080") > 150.0 && rate(l, "180") > 150.0),
        "position and torque frames rated: {all}"
    );

    let status = Command::new("kill")
        .args(["-TERM", &hand.child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    assert!(hand.child.wait().unwrap().success(), "exits 0 on SIGTERM");
}

#[test]
fn allegro_bad_input_gets_clear_errors() {
    let out = dexmulti()
        .args(["hand", "allegro", "--can", "dxnone0", "info"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let all = text(&out);
    assert!(
        all.contains("dxnone0")
            && (all.contains("no CAN support") || all.contains("no such network interface")),
        "{all}"
    );
    let out = dexmulti()
        .args(["hand", "allegro", "--socketcand", "127.0.0.1:1", "info"])
        .output()
        .unwrap();
    assert!(!out.status.success(), "{}", text(&out));
    // Checked before the bus is opened (no hand at 127.0.0.1:1): joints outside their
    // limits (the driver would clamp them and the move would wait out the rest), holds
    // and monitor times that never end.
    let mut far = vec!["0"; 16];
    far[5] = "100";
    for (args, says) in [
        (
            vec!["pose", "--joints", &far.join(",")],
            "--joints value 100.0 for joint 5",
        ),
        (
            vec!["pose", "home", "--hold-s", "1e300"],
            "--hold-s must be 0..=3600 s",
        ),
        (
            vec!["monitor", "--seconds", "nan"],
            "--seconds must be a positive number",
        ),
        (
            vec!["monitor", "--seconds=-1"],
            "--seconds must be a positive number",
        ),
    ] {
        let out = dexmulti()
            .args(["hand", "allegro", "--socketcand", "127.0.0.1:1"])
            .args(&args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?}");
        assert!(text(&out).contains(says), "{args:?}: {}", text(&out));
    }
    let out = dexmulti()
        .args(["virtual", "allegro", "--serial", "short"])
        .output()
        .unwrap();
    assert!(
        text(&out).contains("exactly 8 ASCII characters"),
        "{}",
        text(&out)
    );
}
