//! `dexmulti hand leap --port PATH {scan|state|pose}`.

use anyhow::{Context as _, bail};
use clap::{Args, Subcommand};
use dexmulti::config::CellConfig;
use dexmulti::hand::leap_motion::{MoveParams, move_to};
use dexmulti::hand::poses::{leap_pose, leap_pose_names};
use hand_drivers::dynamixel::control_table::{XC330_M288_MODEL_NUMBER, address};
use hand_drivers::dynamixel::{HardwareErrorStatus, TransferError};
use hand_drivers::leap::joints::{JOINT_NAMES, JOINT_ROLES};
use hand_drivers::leap::{LeapConfig, LeapDriver, LeapState};
use hand_drivers::serial::SerialTransport;
use std::path::PathBuf;

/// `dexmulti hand leap`.
#[derive(Debug, Args)]
pub struct LeapArgs {
    /// Serial port of the U2D2 adapter (or a virtual hand's pty link).
    #[arg(long)]
    pub port: PathBuf,
    /// Cell configuration; its `[hand.leap]` section sets baud, gains and limits.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Baud rate (bit/s), overriding the configuration.
    #[arg(long)]
    pub baud: Option<u32>,
    /// What to do.
    #[command(subcommand)]
    pub action: LeapAction,
}

/// LEAP actions.
#[derive(Debug, Subcommand)]
pub enum LeapAction {
    /// Ping IDs 0-15 and list model, firmware and hardware errors.
    Scan,
    /// Print joint angles (URDF rad), velocities and currents.
    State,
    /// Bring the hand up and move it to a named pose or to joint angles, within the
    /// configured joint speed.
    Pose {
        /// A named pose (flat, curl, pinch, spread).
        name: Option<String>,
        /// 16 joint angles in URDF radians, comma-separated, joint "0" first.
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            conflicts_with = "name"
        )]
        joints: Option<Vec<f64>>,
        /// Cycle rate while moving (Hz).
        #[arg(long, default_value_t = 100.0)]
        rate: f64,
    },
    /// Reboot motors (clears a latched hardware error such as an overload), then
    /// configure them as bring-up does and hold their position with torque on.
    Reboot {
        /// Motor IDs, comma-separated.
        #[arg(value_delimiter = ',', required = true)]
        ids: Vec<u8>,
    },
}

fn leap_config(args: &LeapArgs) -> anyhow::Result<LeapConfig> {
    let mut config = match &args.config {
        Some(path) => CellConfig::load(path)?.hand.leap,
        None => LeapConfig::default(),
    };
    if let Some(baud) = args.baud {
        config.baud_rate = baud;
    }
    config.validate().context("LEAP configuration")?;
    Ok(config)
}

fn open(args: &LeapArgs, config: LeapConfig) -> anyhow::Result<LeapDriver<SerialTransport>> {
    let port = SerialTransport::open(&args.port, config.baud_rate)?;
    Ok(LeapDriver::new(port, config)?)
}

/// Run a LEAP command.
pub fn run(args: &LeapArgs) -> anyhow::Result<()> {
    let config = leap_config(args)?;
    match &args.action {
        LeapAction::Scan => scan(args, config),
        LeapAction::State => {
            let mut driver = open(args, config)?;
            let state = match driver.read_state() {
                Ok(state) => state,
                // One missing motor breaks the combined reply, which then times out as
                // a whole: ping each to name the ones that are not there.
                Err(e) if e.is_transient() => {
                    driver
                        .diagnose()
                        .context("reading the LEAP state (the combined reply failed)")?;
                    return Err(e).context("reading the LEAP state (every motor answers a ping)");
                }
                Err(e) => return Err(e).context("reading the LEAP state"),
            };
            print_state(&state, None);
            Ok(())
        }
        LeapAction::Pose { name, joints, rate } => {
            let target = match (name, joints) {
                (Some(name), None) => match leap_pose(name) {
                    Some(pose) => pose.joints_rad,
                    None => bail!("unknown pose {name:?}; known poses: {}", leap_pose_names()),
                },
                (None, Some(values)) => {
                    let Ok(target) = <[f64; 16]>::try_from(values.as_slice()) else {
                        bail!(
                            "--joints needs 16 values (joint \"0\" first), got {}",
                            values.len()
                        );
                    };
                    super::joints_within_limits(
                        &target,
                        &config.lower_limits_rad,
                        &config.upper_limits_rad,
                        &JOINT_NAMES,
                    )?;
                    target
                }
                _ => bail!("give a pose name ({}) or --joints", leap_pose_names()),
            };
            pose(args, config, &target, *rate)
        }
        LeapAction::Reboot { ids } => {
            let mut driver = open(args, config)?;
            for &id in ids {
                anyhow::ensure!(id < 16, "motor ID {id} is not on a LEAP hand (0-15)");
                driver
                    .recover(id)
                    .with_context(|| format!("rebooting motor {id}"))?;
                crate::outln!("motor {id}: rebooted, configured, torque on");
            }
            Ok(())
        }
    }
}

fn model_name(model: u16) -> &'static str {
    if model == XC330_M288_MODEL_NUMBER {
        "XC330-M288"
    } else {
        "other"
    }
}

fn scan(args: &LeapArgs, config: LeapConfig) -> anyhow::Result<()> {
    let baud = config.baud_rate;
    let mut driver = open(args, config)?;
    crate::outln!("LEAP bus on {} at {baud} bit/s", args.port.display());
    crate::outln!(
        "{:>3}  {:>6}  {:<10}  {:>8}  hardware errors",
        "id",
        "model",
        "",
        "firmware"
    );
    let mut found = 0;
    for id in 0..16u8 {
        let client = driver.client_mut();
        match client.ping(id) {
            Ok(reply) => {
                found += 1;
                let mut status = [0u8; 1];
                let hw = match client.read(id, address::HARDWARE_ERROR_STATUS, &mut status) {
                    Ok(_) => HardwareErrorStatus(status[0]).to_string(),
                    Err(e) => format!("(read failed: {e})"),
                };
                crate::outln!(
                    "{id:>3}  {:>6}  {:<10}  {:>8}  {hw}",
                    reply.model_number,
                    model_name(reply.model_number),
                    reply.firmware_version
                );
            }
            Err(TransferError::Timeout { .. }) => {
                crate::outln!("{id:>3}  {:>6}  {:<10}  {:>8}  -", "-", "missing", "-")
            }
            Err(e) => crate::outln!("{id:>3}  error: {e}"),
        }
    }
    let stats = driver.bus_stats();
    crate::outln!(
        "{found} of 16 motors found ({} timeouts, {} CRC errors)",
        stats.timeouts,
        stats.crc_errors
    );
    if found < 16 {
        bail!("{} motors missing", 16 - found);
    }
    Ok(())
}

/// Print a joint-state table; with `target`, also the error per joint.
pub fn print_state(state: &LeapState, target: Option<&[f64; 16]>) {
    crate::outln!(
        "{:>5}  {:<16}  {:>9}  {:>11}  {:>8}{}",
        "joint",
        "role",
        "pos (rad)",
        "vel (rad/s)",
        "cur (A)",
        if target.is_some() { "  err (rad)" } else { "" }
    );
    for j in 0..16 {
        let error = target
            .map(|t| format!("  {:>9.4}", state.position_rad[j] - t[j]))
            .unwrap_or_default();
        crate::outln!(
            "{:>5}  {:<16}  {:>9.4}  {:>11.4}  {:>8.3}{error}",
            JOINT_NAMES[j],
            JOINT_ROLES[j],
            state.position_rad[j],
            state.velocity_rad_s[j],
            state.current_a[j]
        );
    }
}

fn pose(args: &LeapArgs, config: LeapConfig, target: &[f64; 16], rate: f64) -> anyhow::Result<()> {
    anyhow::ensure!(
        rate.is_finite() && (1.0..=1000.0).contains(&rate),
        "--rate must be in 1..=1000 Hz"
    );
    let velocity = config.pose_velocity_rad_s;
    let mut driver = open(args, config)?;
    let report = driver.bring_up().context("LEAP bring-up")?;
    let params = MoveParams {
        velocity_rad_s: velocity,
        rate_hz: rate,
        settle_s: 0.5,
    };
    let moved = move_to(&mut driver, &report.state.position_rad, target, params)
        .context("moving the hand")?;
    print_state(&moved.final_state, Some(target));
    let stats = driver.bus_stats();
    crate::outln!(
        "{} cycles in {:.2} s ({:.1} Hz), max error {:.4} rad, {} timeouts, {} CRC errors",
        moved.cycles,
        moved.elapsed_s,
        moved.rate_hz(),
        moved.max_error_rad,
        stats.timeouts,
        stats.crc_errors
    );
    Ok(())
}
