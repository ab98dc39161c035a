//! End to end: the `dexmulti-rt` binary with `[arm] type = "xarm"` brings up the real
//! driver against the xArm emulator on loopback (ephemeral ports) and a virtual LEAP
//! hand, a host attaches to its link with `HostLink`, streams a 5 cm line at 10 Hz, and
//! the TCP the RT loop reports (from the xArm report stream) follows. SIGTERM: the
//! controller stops the arm (state 4) and exits 0.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use dexmulti_tests::workspace_binary;
use rt_controller::messages::{Setpoint, mode, setpoint_flags};
use rt_controller::runtime::host_link::HostLink;
use rt_controller::runtime::rt_thread::monotonic_ns;
use rt_controller::xarm::emulator::{EmulatorConfig, XarmEmulator};
use rt_controller::xarm::protocol::report::ReportKind;

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn dexmulti_rt_streams_the_xarm_emulator_through_the_real_driver() {
    let emulator = XarmEmulator::start(&EmulatorConfig::ephemeral()).unwrap();
    let dir = std::env::temp_dir().join(format!("dexmulti-xarm-e2e-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let link_path = format!("/dev/shm/dexmulti-xarm-e2e-{}.link", std::process::id());
    let config = dir.join("cell.toml");
    std::fs::write(
        &config,
        format!(
            r#"name = "xarm-e2e"
[hand]
type = "leap"
device = "virtual"
[arm]
type = "xarm"
host = "127.0.0.1"
control_port = {control}
report_port = {report}
rate_hz = 100
report_timeout_s = 1.0
stream_reply_timeout_s = 1.0
[rt]
link_path = "{link_path}"
tick_rate_hz = 100
lock_memory = false
"#,
            control = emulator.control_addr().port(),
            report = emulator.report_addr(ReportKind::Real).port(),
        ),
    )
    .unwrap();
    let rt = workspace_binary("rt-controller", "dexmulti-rt");
    let mut child = Command::new(rt)
        .arg("--config")
        .arg(&config)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    // Attach once the link exists and the loop publishes.
    let deadline = Instant::now() + Duration::from_secs(30);
    let host = loop {
        if let Ok(h) = HostLink::attach(std::path::Path::new(&link_path)) {
            break h;
        }
        if let Some(status) = child.try_wait().unwrap() {
            let out = child.wait_with_output().unwrap();
            panic!(
                "dexmulti-rt exited {status}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        assert!(
            Instant::now() < deadline,
            "dexmulti-rt did not create its link"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let first = loop {
        if let Some(s) = host.newest_state().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "no state from dexmulti-rt");
        std::thread::sleep(Duration::from_millis(10));
    };
    let start = first.tcp_measured;
    assert!(
        (start.position_m[0] - 0.3999).abs() < 1e-3,
        "starts at the emulator's home: {start:?}"
    );

    // A 5 cm line along +x at 0.05 m/s, 10 Hz setpoints.
    let t0 = Instant::now();
    let mut seq = 0;
    let mut next = Instant::now();
    let end = [
        start.position_m[0] + 0.05,
        start.position_m[1],
        start.position_m[2],
    ];
    let mut max_lag = 0.0f64;
    let result = loop {
        let t = t0.elapsed().as_secs_f64();
        if Instant::now() >= next {
            next += Duration::from_millis(100);
            seq += 1;
            let mut tcp = start;
            tcp.position_m[0] = start.position_m[0] + 0.05 * (t / 1.0).min(1.0);
            let sp = Setpoint {
                seq,
                host_time_ns: monotonic_ns(),
                tcp,
                flags: setpoint_flags::ARM,
                ..Setpoint::default()
            };
            host.send(sp).ok();
        }
        if let Some(s) = host.newest_state().unwrap() {
            max_lag = max_lag.max(dist(
                &s.tcp_commanded.position_m,
                &s.tcp_measured.position_m,
            ));
            if dist(&s.tcp_measured.position_m, &end) < 3e-4 {
                break s;
            }
            assert_eq!(s.faults, 0, "faults {:#x} in mode {}", s.faults, s.mode);
        }
        assert!(t < 10.0, "the TCP did not follow to {end:?}");
        std::thread::sleep(Duration::from_millis(5));
    };
    println!(
        "dexmulti-rt + xArm emulator: 5 cm line reached in {:.2} s, max commanded-measured lag {:.2} mm, {} arm commands",
        t0.elapsed().as_secs_f64(),
        max_lag * 1e3,
        result.counters.arm_commands
    );
    assert_eq!(result.mode, mode::TRACKING);
    assert!(result.counters.arm_errors == 0, "{:?}", result.counters);
    assert!(emulator.with_arm(|a| a.stats().servo_accepted) > 50);
    drop(host);

    // SIGTERM: the arm is stopped and the process exits cleanly.
    let status = Command::new("kill")
        .arg("-TERM")
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(status.success());
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "dexmulti-rt did not exit on SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let out = child.wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(status.success(), "{status}: {log}");
    assert!(log.contains("arm: xArm at 127.0.0.1"), "{log}");
    assert_eq!(
        emulator.with_arm(|a| a.state()),
        4,
        "the safe state stopped the arm"
    );
    emulator.stop();
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn host_virtual_starts_the_emulator_inside_the_controller() {
    use rt_controller::config::{ArmKind, RtCellConfig};
    use rt_controller::runtime::Runtime;

    let mut config = RtCellConfig::from_toml(
        r#"[hand]
type = "leap"
device = "virtual"
[arm]
type = "xarm"
host = "virtual"
[rt]
tick_rate_hz = 100
lock_memory = false
"#,
        std::path::Path::new("virtual-xarm.toml"),
    )
    .unwrap();
    config.rt.link_path =
        format!("/dev/shm/dexmulti-xarm-virtual-{}.link", std::process::id()).into();
    assert_eq!(config.arm.kind, ArmKind::Xarm);
    let rt = Runtime::start(&config).unwrap();
    assert!(
        rt.description
            .iter()
            .any(|l| l.starts_with("arm: xArm 7 emulator on 127.0.0.1:")),
        "{:?}",
        rt.description
    );
    assert!(
        rt.description
            .iter()
            .any(|l| l.starts_with("arm: xArm at 127.0.0.1")),
        "the real driver connected to it: {:?}",
        rt.description
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    let state = loop {
        if let Some(s) = rt.monitor() {
            break s;
        }
        assert!(Instant::now() < deadline, "no state from the loop");
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(
        (state.tcp_measured.position_m[0] - 0.3999).abs() < 1e-3,
        "the emulator's home pose: {:?}",
        state.tcp_measured
    );
    let shutdown = rt.stop().unwrap();
    assert_eq!(shutdown.state.faults, 0, "{:?}", shutdown.state);
}
