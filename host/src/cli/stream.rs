//! `dexmulti stream --config CELL.toml --trajectory FILE.csv`: the bring-up tool for a
//! cell. It attaches to `dexmulti-rt`'s link as the host, streams the trajectory at
//! 10 Hz (after an approach to its first point), reads the controller's state back and
//! prints the tracking error per device (max and RMS). Exit status 0 when every error is
//! within tolerance.
//!
//! The error compares what the devices measured with the trajectory delayed by `--lag-s`:
//! the interpolator reaches each 10 Hz setpoint one setpoint period after it was sent,
//! and the devices follow with their own lag.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context as _, bail};
use clap::Args;
use dexmulti::config::CellConfig;
use dexmulti::trajectory::{Trajectory, Waypoint};
use rt_controller::math;
use rt_controller::messages::{RtState, Setpoint, mode, reject_reason, setpoint_flags};
use rt_controller::runtime::host_link::HostLink;
use rt_controller::runtime::rt_thread::{monotonic_ns, sleep_until};
use rt_controller::runtime::shm::LinkError;

/// `dexmulti stream`.
#[derive(Debug, Args)]
pub struct StreamArgs {
    /// Cell configuration (for the link path and the hand).
    #[arg(long)]
    pub config: PathBuf,
    /// Trajectory CSV (t, x, y, z, qw, qx, qy, qz, j0..j15).
    #[arg(long)]
    pub trajectory: PathBuf,
    /// Setpoint rate (Hz).
    #[arg(long, default_value_t = 10.0)]
    pub rate: f64,
    /// Time spent moving to the first point before the trajectory starts (s; not scored).
    #[arg(long, default_value_t = 2.0)]
    pub approach_s: f64,
    /// Time the last point is held after the trajectory (s; scored).
    #[arg(long, default_value_t = 1.0)]
    pub settle_s: f64,
    /// Delay of the reference the measurements are compared with (s).
    #[arg(long, default_value_t = 0.15)]
    pub lag_s: f64,
    /// Largest allowed TCP position error (m).
    #[arg(long, default_value_t = 0.01)]
    pub tolerance_m: f64,
    /// Largest allowed hand joint and TCP orientation error (rad).
    #[arg(long, default_value_t = 0.05)]
    pub tolerance_rad: f64,
    /// Ask the controller to clear latched faults before streaming.
    #[arg(long)]
    pub clear_faults: bool,
    /// Wait this long for dexmulti-rt's link to appear (s).
    #[arg(long, default_value_t = 5.0)]
    pub wait_s: f64,
}

/// Longest approach, settle or wait (s).
const MAX_PHASE_S: f64 = 3600.0;
/// Largest reference delay (s): the interpolator and the devices lag by a fraction of a
/// second; more is a mistake.
const MAX_LAG_S: f64 = 5.0;

fn mode_name(m: u32) -> &'static str {
    match m {
        mode::IDLE => "idle",
        mode::TRACKING => "tracking",
        mode::WATCHDOG_HOLD => "watchdog hold",
        mode::ESTOP => "e-stop",
        mode::FAULT => "fault",
        mode::STOPPING => "stopping",
        _ => "unknown",
    }
}

fn attach(args: &StreamArgs, path: &std::path::Path) -> anyhow::Result<HostLink> {
    let give_up = monotonic_ns() + (args.wait_s.max(0.0) * 1e9) as u64;
    loop {
        match HostLink::attach(path) {
            Ok(link) => return Ok(link),
            Err(LinkError::Missing { .. }) if monotonic_ns() < give_up => {
                std::thread::sleep(Duration::from_millis(50))
            }
            Err(e) => return Err(e).context("attaching to dexmulti-rt"),
        }
    }
}

#[derive(Debug, Default)]
struct Errors {
    samples: Vec<f64>,
}

impl Errors {
    fn push(&mut self, e: f64) {
        self.samples.push(e);
    }
    fn max(&self) -> f64 {
        self.samples.iter().copied().fold(0.0, f64::max)
    }
    fn rms(&self) -> f64 {
        if self.samples.is_empty() {
            return 0.0;
        }
        (self.samples.iter().map(|e| e * e).sum::<f64>() / self.samples.len() as f64).sqrt()
    }
}

fn setpoint(w: &Waypoint, seq: u64, clear: bool) -> Setpoint {
    Setpoint {
        seq,
        host_time_ns: monotonic_ns(),
        tcp: w.tcp,
        hand_rad: w.hand_rad,
        stage: 0,
        flags: setpoint_flags::ARM
            | setpoint_flags::HAND
            | if clear {
                setpoint_flags::CLEAR_FAULTS
            } else {
                0
            },
    }
}

/// Run `dexmulti stream`.
pub fn run(args: &StreamArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.rate.is_finite() && (1.0..=100.0).contains(&args.rate),
        "--rate must be 1..=100 Hz"
    );
    // Durations become nanosecond offsets on the monotonic clock: bounded, so that no
    // sum of them overflows (and a typo of 1e300 is an error, not a skipped phase).
    for (name, v, max) in [
        ("approach-s", args.approach_s, MAX_PHASE_S),
        ("settle-s", args.settle_s, MAX_PHASE_S),
        ("wait-s", args.wait_s, MAX_PHASE_S),
        ("lag-s", args.lag_s, MAX_LAG_S),
    ] {
        anyhow::ensure!(
            v.is_finite() && (0.0..=max).contains(&v),
            "--{name} must be a number of seconds in 0..={max}, got {v:?}"
        );
    }
    for (name, v) in [
        ("tolerance-m", args.tolerance_m),
        ("tolerance-rad", args.tolerance_rad),
    ] {
        anyhow::ensure!(
            v.is_finite() && v > 0.0,
            "--{name} must be a positive number, got {v:?}"
        );
    }
    let config = CellConfig::load(&args.config)?;
    let trajectory = Trajectory::load(&args.trajectory)?;
    let link = attach(args, &config.rt.link_path)?;
    // A controller that is still starting has a link but no heartbeat yet: wait for it.
    let give_up = monotonic_ns() + (args.wait_s.max(0.0) * 1e9) as u64;
    while link.rt_heartbeat_age_ns() > 1_000_000_000 {
        if monotonic_ns() > give_up {
            let age = link.rt_heartbeat_age_ns();
            bail!(
                "dexmulti-rt is not running (its heartbeat is {:.1} s old)",
                age as f64 * 1e-9
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut states: Vec<RtState> = Vec::new();
    link.drain_states(&mut states)?;
    if let Some(s) = states.last() {
        let now = s.rt_time_ns;
        crate::outln!(
            "attached to dexmulti-rt (pid {}): mode {} for {} ms; last setpoint {} ms before that; hand speed {:.3} rad/s; e-stop input {}",
            link.region().rt_pid(),
            mode_name(s.mode),
            now.saturating_sub(s.mode_since_ns) / 1_000_000,
            now.saturating_sub(s.last_setpoint_rt_ns) / 1_000_000,
            s.hand_velocity_rad_s
                .iter()
                .map(|v| v.abs())
                .fold(0.0, f64::max),
            if link.region().estop() {
                "engaged"
            } else {
                "released"
            }
        );
        if s.mode == mode::WATCHDOG_HOLD && s.mode_since_ns >= s.last_setpoint_rt_ns {
            crate::outln!(
                "the controller entered its watchdog hold {} ms after the last setpoint",
                (s.mode_since_ns - s.last_setpoint_rt_ns) / 1_000_000
            );
        }
    }
    let first_rejections = states.last().map(rejected).unwrap_or(0);
    states.clear();
    let period_ns = (1e9 / args.rate) as u64;
    let first = trajectory.sample(0.0);
    let last = trajectory.sample(trajectory.duration_s());
    crate::outln!(
        "streaming {} ({:.1} s, {} rows) at {} Hz after a {:.1} s approach; settle {:.1} s",
        args.trajectory.display(),
        trajectory.duration_s(),
        trajectory.points().len(),
        args.rate,
        args.approach_s,
        args.settle_s
    );
    let mut seq = 0u64;
    let mut deadline = monotonic_ns();
    let approach_end = deadline + (args.approach_s * 1e9) as u64;
    while deadline < approach_end {
        seq += 1;
        send(&link, setpoint(&first, seq, args.clear_faults && seq == 1))?;
        deadline += period_ns;
        sleep_until(deadline);
        link.drain_states(&mut states)?;
    }
    states.clear();
    let t0 = monotonic_ns();
    let end = t0 + (trajectory.duration_s() * 1e9) as u64;
    let settle_end = end + (args.settle_s * 1e9) as u64;
    let mut deadline = t0;
    while deadline <= settle_end {
        let t = (deadline - t0) as f64 * 1e-9;
        let w = if deadline <= end {
            trajectory.sample(t)
        } else {
            last
        };
        seq += 1;
        send(&link, setpoint(&w, seq, false))?;
        deadline += period_ns;
        sleep_until(deadline);
        link.drain_states(&mut states)?;
    }
    report(args, &trajectory, &states, t0, first_rejections)
}

fn send(link: &HostLink, sp: Setpoint) -> anyhow::Result<()> {
    if link.send(sp).is_err() {
        bail!("the setpoint ring is full: dexmulti-rt is not consuming setpoints (is it running?)");
    }
    Ok(())
}

fn rejected(s: &RtState) -> u64 {
    s.counters.rejected()
}

fn report(
    args: &StreamArgs,
    trajectory: &Trajectory,
    states: &[RtState],
    t0: u64,
    rejections_before: u64,
) -> anyhow::Result<()> {
    let Some(final_state) = states.last() else {
        bail!("no state came back from dexmulti-rt");
    };
    let (mut arm_pos, mut arm_rot, mut hand) =
        (Errors::default(), Errors::default(), Errors::default());
    let lag_ns = (args.lag_s * 1e9) as u64;
    for s in states {
        let Some(since) = s.rt_time_ns.checked_sub(t0 + lag_ns) else {
            continue;
        };
        let w = trajectory.sample(since as f64 * 1e-9);
        arm_pos.push(math::norm(&math::sub(
            &s.tcp_measured.position_m,
            &w.tcp.position_m,
        )));
        arm_rot.push(math::norm(&math::rotation_between(
            &s.tcp_measured.orientation_wxyz,
            &w.tcp.orientation_wxyz,
        )));
        hand.push(
            s.hand_position_rad
                .iter()
                .zip(&w.hand_rad)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max),
        );
    }
    let end = trajectory.sample(trajectory.duration_s());
    let final_pos = math::norm(&math::sub(
        &final_state.tcp_measured.position_m,
        &end.tcp.position_m,
    ));
    let final_hand = final_state
        .hand_position_rad
        .iter()
        .zip(&end.hand_rad)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    crate::outln!(
        "{} states scored (reference delayed {:.2} s)",
        arm_pos.samples.len(),
        args.lag_s
    );
    if arm_pos.samples.is_empty() {
        bail!(
            "no state to score: every state came before the delayed reference started (--lag-s {} against {:.1} s of trajectory and settle)",
            args.lag_s,
            trajectory.duration_s() + args.settle_s
        );
    }
    crate::outln!(
        "{:<22} {:>10} {:>10} {:>10} {:>10}",
        "device",
        "max",
        "rms",
        "final",
        "tolerance"
    );
    crate::outln!(
        "{:<22} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
        "arm position (m)",
        arm_pos.max(),
        arm_pos.rms(),
        final_pos,
        args.tolerance_m
    );
    crate::outln!(
        "{:<22} {:>10.4} {:>10.4} {:>10} {:>10.4}",
        "arm orientation (rad)",
        arm_rot.max(),
        arm_rot.rms(),
        "",
        args.tolerance_rad
    );
    crate::outln!(
        "{:<22} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
        "hand joints (rad)",
        hand.max(),
        hand.rms(),
        final_hand,
        args.tolerance_rad
    );
    let c = &final_state.counters;
    crate::outln!(
        "controller: mode {}, {} setpoints accepted, {} rejected (last: {}), {} watchdog holds, {} hand / {} arm errors",
        mode_name(final_state.mode),
        c.setpoints_accepted,
        rejected(final_state),
        reject_reason::name(final_state.last_reject_reason),
        c.watchdog_holds,
        c.hand_errors,
        c.arm_errors
    );
    if rejected(final_state) > rejections_before {
        bail!(
            "dexmulti-rt rejected setpoints ({}): check the trajectory against the cell's limits",
            reject_reason::name(final_state.last_reject_reason)
        );
    }
    if final_state.mode != mode::TRACKING {
        bail!(
            "the controller is in {} mode, not tracking",
            mode_name(final_state.mode)
        );
    }
    if arm_pos.max() > args.tolerance_m
        || arm_rot.max() > args.tolerance_rad
        || hand.max() > args.tolerance_rad
    {
        bail!("tracking error above tolerance");
    }
    crate::outln!("tracking within tolerance");
    Ok(())
}
