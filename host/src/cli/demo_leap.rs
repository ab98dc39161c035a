//! `dexmulti demo leap`: the LEAP Hand bring-up on the virtual hand.
//!
//! Starts the virtual LEAP hand on a pseudo-terminal, opens that pty with the same serial
//! transport a U2D2 uses, brings the hand up through the real driver, moves it through a
//! few poses at the cycle rate, and prints joint states, the cycle rate achieved and the
//! error counts. Fails (non-zero exit) on any protocol error or if a pose is missed by
//! more than 0.02 rad.

use std::time::Instant;

use anyhow::{Context as _, bail};
use clap::Args;
use dexmulti::hand::leap_motion::{MoveParams, move_to};
use dexmulti::hand::poses::{leap_pose, leap_pose_names};
use hand_drivers::leap::{LeapConfig, LeapDriver};
use hand_drivers::serial::SerialTransport;
use hand_drivers::virtual_leap::{VirtualLeapConfig, VirtualLeapServer};

use super::hand_leap::print_state;

/// `dexmulti demo leap`.
#[derive(Debug, Args)]
pub struct LeapDemoArgs {
    /// Poses to visit, in order.
    #[arg(long, value_delimiter = ',', default_value = "spread,pinch,curl")]
    pub poses: Vec<String>,
    /// Cycle rate (Hz).
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Print the full joint table after every pose (otherwise only after the last).
    #[arg(long)]
    pub tables: bool,
}

const TOLERANCE_RAD: f64 = 0.02;

/// Run the LEAP bring-up demo.
pub fn run(args: &LeapDemoArgs) -> anyhow::Result<()> {
    let mut targets = Vec::new();
    for name in &args.poses {
        let Some(pose) = leap_pose(name) else {
            bail!("unknown pose {name:?}; known poses: {}", leap_pose_names());
        };
        targets.push(pose);
    }
    crate::outln!(
        "dexmulti demo leap: LEAP Hand bring-up through the driver, against the virtual hand"
    );
    let server = VirtualLeapServer::start(&VirtualLeapConfig::default(), None)
        .context("starting the virtual LEAP hand")?;
    let config = LeapConfig::default();
    crate::outln!(
        "virtual LEAP hand: 16 x XC330-M288 on {} at {} bit/s",
        server.path().display(),
        config.baud_rate
    );
    let port = SerialTransport::open(server.path(), config.baud_rate)?;
    let mut driver = LeapDriver::new(port, config.clone())?;
    let report = driver.bring_up().context("LEAP bring-up")?;
    let first = report.motors[0];
    crate::outln!(
        "bring-up: 16 motors answered (model {}, firmware {}); mode {}, P/I/D {}/{}/{} (side joints x{}), goal current {} mA, torque on",
        first.model_number,
        first.firmware_version,
        config.operating_mode,
        config.position_p_gain,
        config.position_i_gain,
        config.position_d_gain,
        config.side_joint_gain_scale,
        config.goal_current_ma
    );
    let params = MoveParams {
        velocity_rad_s: config.pose_velocity_rad_s,
        rate_hz: args.rate,
        settle_s: 0.4,
    };
    let started = Instant::now();
    let mut cycles = 0;
    let mut worst = 0.0f64;
    let mut from = report.state.position_rad;
    for (i, pose) in targets.iter().enumerate() {
        let moved = move_to(&mut driver, &from, &pose.joints_rad, params)
            .with_context(|| format!("moving to pose {}", pose.name))?;
        crate::outln!(
            "pose {:<7} {:>4} cycles in {:.2} s ({:.1} Hz), max error {:.4} rad   ({})",
            pose.name,
            moved.cycles,
            moved.elapsed_s,
            moved.rate_hz(),
            moved.max_error_rad,
            pose.description
        );
        if args.tables || i + 1 == targets.len() {
            print_state(&moved.final_state, Some(&pose.joints_rad));
        }
        cycles += moved.cycles;
        worst = worst.max(moved.max_error_rad);
        from = moved.final_state.position_rad;
    }
    let elapsed = started.elapsed().as_secs_f64();
    let stats = driver.bus_stats();
    let (_, failed) = driver.cycle_counts();
    let virtual_stats = server.stats();
    crate::outln!(
        "summary: {cycles} cycles in {elapsed:.2} s ({:.1} Hz); errors: {} timeouts, {} CRC, {} framing, {failed} failed cycles; worst final error {worst:.4} rad",
        cycles as f64 / elapsed.max(1e-9),
        stats.timeouts,
        stats.crc_errors,
        stats.framing_errors
    );
    crate::outln!(
        "virtual hand: {} instruction packets, {} replies",
        virtual_stats.instructions,
        virtual_stats.replies
    );
    server.stop().context("stopping the virtual LEAP hand")?;
    // A damaged packet is a protocol bug. A lost reply is what a scheduling stall of a
    // loaded machine looks like from here; the move retried it (see `move_to`), so it is
    // reported, not fatal.
    if stats.crc_errors + stats.framing_errors > 0 {
        bail!("protocol errors during the demo");
    }
    if stats.timeouts > 0 {
        crate::outln!(
            "note: {} replies arrived late and were retried (a loaded machine; on an idle one expect 0)",
            stats.timeouts
        );
    }
    if worst > TOLERANCE_RAD {
        bail!("a pose was missed by {worst:.4} rad (tolerance {TOLERANCE_RAD} rad)");
    }
    crate::outln!("LEAP bring-up OK");
    Ok(())
}
