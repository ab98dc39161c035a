//! The real xArm driver, streamed by the controller's `Controller`/`Cycle`, tracks a
//! 10 cm line at ≤ 0.10 m/s on the emulator (loopback, ephemeral ports), in real time:
//! 10 Hz setpoints through the link, 100 Hz servo targets out of the cycle. Prints the
//! pose error between commanded and measured TCP (max and RMS) and the speeds.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use rt_controller::config::RtCellConfig;
use rt_controller::controller::Controller;
use rt_controller::cycle::Cycle;
use rt_controller::device::{HandDevice, HandMeasurement};
use rt_controller::messages::{Pose, Setpoint, fault_bits, mode, setpoint_flags};
use rt_controller::runtime::rt_thread::{LinuxClock, monotonic_ns, sleep_until};
use rt_controller::runtime::shm::SharedLink;
use rt_controller::runtime::xarm_arm::XarmArm;
use rt_controller::xarm::driver::XarmConfig;
use rt_controller::xarm::emulator::{EmulatorConfig, XarmEmulator};
use rt_controller::xarm::protocol::report::ReportKind;

/// A hand that is not there.
#[derive(Debug)]
struct NoHand;

impl HandDevice for NoHand {
    type Error = core::convert::Infallible;
    fn command(&mut self, _: u64, _: &[f64; 16]) -> Result<Option<HandMeasurement>, Self::Error> {
        Ok(None)
    }
    fn poll(&mut self, _: u64) -> Result<Option<HandMeasurement>, Self::Error> {
        Ok(None)
    }
    fn hold(&mut self, _: u64) -> Result<(), Self::Error> {
        Ok(())
    }
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn tracks_a_10_cm_line_at_0_1_m_s_through_the_controller() {
    let emulator = XarmEmulator::start(&EmulatorConfig::ephemeral()).unwrap();
    let xarm = XarmConfig {
        host: "127.0.0.1".into(),
        control_port: emulator.control_addr().port(),
        report_port: emulator.report_addr(ReportKind::Real).port(),
        report_timeout_s: 1.0,
        stream_reply_timeout_s: 1.0,
        ..XarmConfig::default()
    };
    let (arm, up) = XarmArm::open(&xarm).unwrap();
    let start: Pose = up.tcp;
    let cell = RtCellConfig::default();
    let period_ns = 10_000_000; // 100 Hz tick = the arm rate
    let link_path =
        std::env::temp_dir().join(format!("dexmulti-xarm-line-{}.link", std::process::id()));
    let link = SharedLink::create(&link_path, monotonic_ns()).unwrap();
    let controller = Controller::new(cell.controller(), monotonic_ns(), &start, &[0.0; 16]);
    let mut cycle = Cycle::new(controller, arm, NoHand, link.region(), period_ns, 1);

    let speed_m_s = 0.10;
    let length_m = 0.10;
    let line_s = length_m / speed_m_s;
    let end = [
        start.position_m[0] + length_m,
        start.position_m[1],
        start.position_m[2],
    ];
    let t0 = monotonic_ns();
    let mut deadline = t0;
    let mut seq = 0u64;
    let mut next_setpoint = t0;
    let (mut max_err, mut sum_sq, mut samples) = (0.0f64, 0.0f64, 0u64);
    let mut max_cross = 0.0f64;
    let mut prev_cmd: Option<[f64; 3]> = None;
    let mut max_cmd_speed = 0.0f64;
    let mut arrived_at = None;
    let clock = LinuxClock;
    loop {
        deadline += period_ns;
        sleep_until(deadline);
        let now = monotonic_ns();
        let t = (now - t0) as f64 * 1e-9;
        if now >= next_setpoint {
            // 10 Hz, as the host sends; it keeps sending the end pose after the line.
            next_setpoint += 100_000_000;
            seq += 1;
            let s = (t / line_s).min(1.0);
            let mut tcp = start;
            tcp.position_m[0] = start.position_m[0] + s * length_m;
            let sp = Setpoint {
                seq,
                host_time_ns: now,
                tcp,
                flags: setpoint_flags::ARM,
                ..Setpoint::default()
            };
            link.region().setpoints.try_push(sp).unwrap();
        }
        cycle.run_once(&clock, deadline);
        if let Some(e) = cycle.take_arm_error() {
            panic!("arm error while tracking: {e}");
        }
        let state = cycle.controller().state(now, 0);
        assert_eq!(state.faults & fault_bits::ARM_DEVICE, 0);
        let cmd = state.tcp_commanded.position_m;
        let meas = state.tcp_measured.position_m;
        if let Some(p) = prev_cmd {
            max_cmd_speed = max_cmd_speed.max(dist(&cmd, &p) / (period_ns as f64 * 1e-9));
        }
        prev_cmd = Some(cmd);
        if t > 0.05 {
            let e = dist(&cmd, &meas);
            max_err = max_err.max(e);
            sum_sq += e * e;
            samples += 1;
            max_cross = max_cross.max(
                ((meas[1] - start.position_m[1]).powi(2) + (meas[2] - start.position_m[2]).powi(2))
                    .sqrt(),
            );
        }
        if arrived_at.is_none() && dist(&meas, &end) < 2e-4 {
            arrived_at = Some(t);
        }
        if arrived_at.is_some_and(|a| t > a + 0.2) {
            break;
        }
        assert!(
            t < line_s + 5.0,
            "did not reach the end of the line: at {meas:?}, mode {}",
            state.mode
        );
    }
    while link.region().states.try_pop().is_some() {}
    let state = cycle.controller().state(monotonic_ns(), 0);
    assert_eq!(state.mode, mode::TRACKING);
    let final_err = dist(&state.tcp_measured.position_m, &end);
    let rms = (sum_sq / samples.max(1) as f64).sqrt();
    let travel_s = arrived_at.unwrap_or(f64::NAN);
    println!(
        "xArm line 10 cm: commanded speed max {max_cmd_speed:.4} m/s; pose error (commanded vs measured TCP) max {:.2} mm, RMS {:.2} mm over {samples} cycles; cross-track max {:.3} mm; end reached after {travel_s:.2} s (mean {:.3} m/s), final error {:.3} mm",
        max_err * 1e3,
        rms * 1e3,
        max_cross * 1e3,
        length_m / travel_s,
        final_err * 1e3
    );
    assert!(max_cmd_speed <= 0.10 + 1e-3, "{max_cmd_speed}");
    // About one servo period of lag at 0.1 m/s (1 mm); a loaded machine adds scheduling delay.
    assert!(max_err < 1e-2, "max pose error {max_err}");
    // The end was reached within 0.2 mm (arrived_at); the state read after the loop can
    // carry a report frame that arrived late on a loaded machine.
    assert!(arrived_at.is_some() && final_err < 2e-3, "{final_err}");
    // The emulated arm moves every joint to its goal at its own top speed, so a late (so
    // larger) servo step leaves the line by a fraction of the step: the cross-track
    // allowance grows with the worst lag seen (0.5 mm on an idle machine, where the lag is
    // about 1 mm; one loaded CI run saw 0.63 mm off the line with a 6 mm lag).
    assert!(
        max_cross < 5e-4 + 0.15 * max_err,
        "cross-track {max_cross} m with a worst lag of {max_err} m"
    );
    let (arm_result, _) = cycle.shutdown(monotonic_ns());
    arm_result.unwrap();
    let (arm, _) = cycle.into_devices();
    let stats = arm.driver().stats();
    assert!(stats.servo_commands > 90 && stats.refused == 0, "{stats:?}");
    arm.into_driver().close();
    drop(link);
    emulator.stop();
}
