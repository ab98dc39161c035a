//! `dexmulti hand allegro --can IFACE | --socketcand ADDR {info|monitor|pose}`.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context as _, bail};
use clap::{Args, Subcommand};
use dexmulti::config::CellConfig;
use dexmulti::hand::poses::{allegro_pose, allegro_pose_names};
use embedded_can::Frame as _;
use embedded_can::nb::Can as _;
use hand_drivers::allegro::joints::{JOINT_NAMES, JOINT_ROLES};
use hand_drivers::allegro::protocol::{HandType, Message, decode};
use hand_drivers::allegro::{AllegroConfig, AllegroDriver};
use hand_drivers::can::any::AnyCanBus;
use hand_drivers::can::{CanFrame, CanInterface};
use hand_drivers::transport::{Clock, MonotonicClock};

use super::signals::Termination;

/// `dexmulti hand allegro`.
#[derive(Debug, Args)]
pub struct AllegroArgs {
    /// SocketCAN interface (can0, vcan0).
    #[arg(
        long,
        conflicts_with = "socketcand",
        required_unless_present = "socketcand"
    )]
    pub can: Option<String>,
    /// socketcand server, HOST:PORT (e.g. a `dexmulti virtual allegro`).
    #[arg(long)]
    pub socketcand: Option<String>,
    /// Bus name on the socketcand server.
    #[arg(long, default_value = "can0")]
    pub bus: String,
    /// Cell configuration; its `[hand.allegro]` section sets gains and limits.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Position-stream watchdog in periods, overriding the configuration. Default: the
    /// configuration's (3) on SocketCAN; 100 (0.3 s) over socketcand, whose TCP hop adds
    /// milliseconds of jitter on a busy machine.
    #[arg(long)]
    pub watchdog_periods: Option<u32>,
    /// What to do.
    #[command(subcommand)]
    pub action: AllegroAction,
}

/// Allegro actions.
#[derive(Debug, Subcommand)]
pub enum AllegroAction {
    /// Hand information, serial, joint angles and temperatures (remote requests; the
    /// servo state is not changed).
    Info,
    /// Decoded frames with per-ID rates, like candump but readable.
    Monitor {
        /// Stop after this many seconds (default: until Ctrl-C).
        #[arg(long)]
        seconds: Option<f64>,
        /// Print only the per-second rate table.
        #[arg(long)]
        rates_only: bool,
    },
    /// Start a session and move to a named pose or joint angles within the configured
    /// joint speed, hold, then stop the session (servos off: the fingers go limp).
    Pose {
        /// A named pose (home, flat, curl, pinch).
        name: Option<String>,
        /// 16 joint angles (rad), comma-separated, index finger first.
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            conflicts_with = "name"
        )]
        joints: Option<Vec<f64>>,
        /// Hold time at the pose before stopping (s).
        #[arg(long, default_value_t = 1.0)]
        hold_s: f64,
    },
}

fn open_bus(args: &AllegroArgs) -> anyhow::Result<AnyCanBus> {
    let spec = match (&args.can, &args.socketcand) {
        (Some(iface), None) => iface.clone(),
        (None, Some(addr)) => format!("socketcand://{addr}/{}", args.bus),
        _ => bail!("give --can IFACE or --socketcand HOST:PORT"),
    };
    Ok(AnyCanBus::open(&spec)?)
}

fn allegro_config(args: &AllegroArgs) -> anyhow::Result<AllegroConfig> {
    let mut config = match &args.config {
        Some(path) => CellConfig::load(path)?.hand.allegro,
        None => AllegroConfig::default(),
    };
    match args.watchdog_periods {
        Some(n) => config.watchdog_periods = n,
        None if args.socketcand.is_some() => {
            config.watchdog_periods = config.watchdog_periods.max(100)
        }
        None => {}
    }
    config.validate().context("Allegro configuration")?;
    Ok(config)
}

/// Run an Allegro command.
pub fn run(args: &AllegroArgs) -> anyhow::Result<()> {
    let config = allegro_config(args)?;
    match &args.action {
        AllegroAction::Info => info(open_bus(args)?, config),
        AllegroAction::Monitor {
            seconds,
            rates_only,
        } => {
            if let Some(s) = seconds {
                anyhow::ensure!(
                    s.is_finite() && *s > 0.0,
                    "--seconds must be a positive number, got {s:?}"
                );
            }
            monitor(open_bus(args)?, *seconds, *rates_only)
        }
        AllegroAction::Pose {
            name,
            joints,
            hold_s,
        } => {
            let target = match (name, joints) {
                (Some(name), None) => match allegro_pose(name) {
                    Some(p) => p.joints_rad,
                    None => bail!(
                        "unknown pose {name:?}; known poses: {}",
                        allegro_pose_names()
                    ),
                },
                (None, Some(values)) => {
                    let Ok(t) = <[f64; 16]>::try_from(values.as_slice()) else {
                        bail!(
                            "--joints needs 16 values (index finger first), got {}",
                            values.len()
                        );
                    };
                    super::joints_within_limits(
                        &t,
                        &config.lower_limits_rad,
                        &config.upper_limits_rad,
                        &hand_drivers::allegro::joints::JOINT_NAMES,
                    )?;
                    t
                }
                _ => bail!("give a pose name ({}) or --joints", allegro_pose_names()),
            };
            anyhow::ensure!(
                hold_s.is_finite() && (0.0..=3600.0).contains(hold_s),
                "--hold-s must be 0..=3600 s, got {hold_s:?}"
            );
            pose(open_bus(args)?, config, &target, *hold_s)
        }
    }
}

fn info(bus: AnyCanBus, config: AllegroConfig) -> anyhow::Result<()> {
    let mut driver = AllegroDriver::new(bus, config)?;
    let q = driver
        .query(&MonotonicClock::new())
        .context("querying the Allegro hand")?;
    let serial = String::from_utf8_lossy(&q.serial);
    let i = q.hand_info;
    crate::outln!("Allegro Hand v4, serial SAH040{serial}");
    crate::outln!(
        "hardware {:#06x}, firmware {:#06x}, {} hand, board {} degC, servo {}{}{}",
        i.hardware_version,
        i.firmware_version,
        if i.hand_type == HandType::Right {
            "right"
        } else {
            "left"
        },
        i.temperature_c,
        if i.status.servo_on() { "on" } else { "off" },
        if i.status.high_temperature() {
            ", HIGH TEMPERATURE"
        } else {
            ""
        },
        if i.status.internal_communication_fault() {
            ", INTERNAL COMMUNICATION FAULT"
        } else {
            ""
        },
    );
    crate::outln!(
        "{:>10}  {:<18}  {:>9}  {:>8}",
        "joint",
        "role",
        "pos (rad)",
        "temp (C)"
    );
    for j in 0..16 {
        crate::outln!(
            "{:>10}  {:<18}  {:>9.4}  {:>8}",
            JOINT_NAMES[j],
            JOINT_ROLES[j],
            q.position_rad[j],
            q.temperature_c[j]
        );
    }
    Ok(())
}

fn describe(frame: &CanFrame) -> String {
    match decode(frame) {
        Ok((m, _)) => match m {
            Message::FingerPose { finger, counts } => {
                let rad = counts.map(hand_drivers::allegro::units::counts_to_rad);
                format!(
                    "FINGER_POSE {:<6} [{:.4}, {:.4}, {:.4}, {:.4}] rad",
                    finger.name(),
                    rad[0],
                    rad[1],
                    rad[2],
                    rad[3]
                )
            }
            Message::SetTorque { finger, pwm } => {
                format!("SET_TORQUE {:<6} pwm {:?}", finger.name(), pwm)
            }
            Message::SetPeriod {
                position_ms,
                imu_ms,
                temperature_ms,
            } => {
                format!(
                    "SET_PERIOD position {position_ms} ms, imu {imu_ms} ms, temperature {temperature_ms} ms"
                )
            }
            Message::HandInfo(i) => format!(
                "HAND_INFO hw {:#06x} fw {:#06x} servo {}",
                i.hardware_version,
                i.firmware_version,
                i.status.servo_on()
            ),
            Message::Serial(s) => format!("SERIAL SAH040{}", String::from_utf8_lossy(&s)),
            other => format!("{other:?}"),
        },
        Err(e) => format!("(not an Allegro message: {e})"),
    }
}

fn monitor(mut bus: AnyCanBus, seconds: Option<f64>, rates_only: bool) -> anyhow::Result<()> {
    let termination = Termination::install()?;
    let start = Instant::now();
    let mut window_start = start;
    let mut counts: BTreeMap<u32, u64> = BTreeMap::new();
    // Its output is all a monitor makes: a closed stdout (`monitor | head`) ends it too.
    let done = || {
        termination.requested()
            || super::stdout::gone()
            || seconds.is_some_and(|s| start.elapsed().as_secs_f64() >= s)
    };
    loop {
        if done() {
            return Ok(());
        }
        bus.wait_for_frame(Duration::from_millis(20))?;
        // A bus that never goes quiet must not keep the monitor past its time or Ctrl-C,
        // nor hold back the rate table: look every so many frames, not only when idle.
        for n in 0u64.. {
            if n % 256 == 255 {
                if done() {
                    return Ok(());
                }
                if window_start.elapsed() >= Duration::from_secs(1) {
                    break;
                }
            }
            let frame = match bus.receive() {
                Ok(f) => f,
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(e)) => return Err(e.into()),
            };
            *counts.entry(frame.raw_id()).or_default() += 1;
            if !rates_only {
                let hex: String = frame
                    .data()
                    .iter()
                    .map(|b| format!("{b:02X}"))
                    .collect::<Vec<_>>()
                    .join(" ");
                let rtr = if frame.is_remote_frame() { " RTR" } else { "" };
                crate::outln!(
                    "{:>10.6}  {:03X}{rtr}  [{}] {:<24}  {}",
                    start.elapsed().as_secs_f64(),
                    frame.raw_id(),
                    frame.dlc(),
                    hex,
                    describe(&frame)
                );
            }
        }
        let window = window_start.elapsed().as_secs_f64();
        if window >= 1.0 {
            let line: Vec<String> = counts
                .iter()
                .map(|(id, n)| format!("{id:03X} {:.1} Hz", *n as f64 / window))
                .collect();
            crate::outln!(
                "rates: {}",
                if line.is_empty() {
                    "no frames".to_string()
                } else {
                    line.join(", ")
                }
            );
            counts.clear();
            window_start = Instant::now();
        }
    }
}

fn pose(
    bus: AnyCanBus,
    config: AllegroConfig,
    target: &[f64; 16],
    hold_s: f64,
) -> anyhow::Result<()> {
    let velocity = config.pose_velocity_rad_s;
    let mut driver = AllegroDriver::new(bus, config)?;
    let clock = MonotonicClock::new();
    let session = driver
        .start(&clock)
        .context("starting the Allegro session")?;
    let from = session.state.position_rad;
    let distance = from
        .iter()
        .zip(target)
        .map(|(a, b)| (b - a).abs())
        .fold(0.0, f64::max);
    let travel_s = distance / velocity;
    let start = clock.now_ns();
    let mut sets = 0u64;
    loop {
        let t = (clock.now_ns() - start) as f64 * 1e-9;
        if t >= travel_s + hold_s {
            break;
        }
        let s = if travel_s > 0.0 {
            (t / travel_s).min(1.0)
        } else {
            1.0
        };
        let goal: [f64; 16] = std::array::from_fn(|j| from[j] + (target[j] - from[j]) * s);
        driver.set_target(&goal)?;
        if driver.poll(clock.now_ns())?.is_some() {
            sets += 1;
        }
        driver.bus_mut().wait_for_frame(Duration::from_millis(1))?;
    }
    let state = *driver.state();
    let goal = *driver.target();
    crate::outln!(
        "{:>10}  {:<18}  {:>9}  {:>9}  {:>6}",
        "joint",
        "role",
        "pos (rad)",
        "err (rad)",
        "pwm"
    );
    for j in 0..16 {
        crate::outln!(
            "{:>10}  {:<18}  {:>9.4}  {:>9.4}  {:>6}",
            JOINT_NAMES[j],
            JOINT_ROLES[j],
            state.position_rad[j],
            state.position_rad[j] - goal[j],
            state.command_pwm[j]
        );
    }
    let worst = state
        .position_rad
        .iter()
        .zip(&goal)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let elapsed = (clock.now_ns() - start) as f64 * 1e-9;
    let c = driver.counters();
    crate::outln!(
        "{sets} position sets in {elapsed:.2} s ({:.1} Hz), {} torque frames, max error {worst:.4} rad, {} decode errors, {} watchdog trips",
        sets as f64 / elapsed,
        c.torque_frames,
        c.decode_errors,
        c.watchdog_trips
    );
    driver.stop().context("stopping the Allegro session")?;
    Ok(())
}
