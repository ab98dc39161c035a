//! `dexmulti virtual ...`: serve virtual devices until SIGINT/SIGTERM.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use clap::{Args, Subcommand};
use hand_drivers::virtual_leap::{VirtualLeapConfig, VirtualLeapServer};
use rt_controller::xarm::emulator::{EmulatorConfig, XarmEmulator};
use rt_controller::xarm::protocol::report::ReportKind;

use super::signals::Termination;

/// Virtual devices.
#[derive(Debug, Subcommand)]
pub enum VirtualCommand {
    /// 16 virtual XC330-M288 servos (a LEAP hand) on a pseudo-terminal.
    Leap(VirtualLeapArgs),
    /// A virtual Allegro Hand v4 on a virtual CAN bus served over socketcand.
    Allegro(VirtualAllegroArgs),
    /// An xArm 7 controller emulator: the control port and the three report streams.
    Xarm(VirtualXarmArgs),
}

/// `dexmulti virtual allegro`.
#[derive(Debug, Args)]
pub struct VirtualAllegroArgs {
    /// Serve the bus over socketcand at this address (python-can, `dexmulti hand
    /// allegro --socketcand`, any socketcand client).
    #[arg(long, default_value = "127.0.0.1:29536")]
    pub socketcand: std::net::SocketAddr,
    /// Bus name clients open.
    #[arg(long, default_value = "can0")]
    pub bus: String,
    /// Serial characters the hand reports (8 ASCII characters).
    #[arg(long, default_value = "VIRT0001")]
    pub serial: String,
    /// Probability that a position set is not sent.
    #[arg(long, default_value_t = 0.0)]
    pub drop_rate: f64,
    /// Extra latency of every position set (ms).
    #[arg(long, default_value_t = 0.0)]
    pub delay_ms: f64,
}

/// `dexmulti virtual xarm`.
#[derive(Debug, Args)]
pub struct VirtualXarmArgs {
    /// Address to listen on (loopback by default; the official SDK needs a dotted IPv4
    /// address or `localhost`).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: std::net::IpAddr,
    /// Control port (the controller's: 502; below 1024 needs root or
    /// CAP_NET_BIND_SERVICE; 0 = any free port).
    #[arg(long, default_value_t = 502)]
    pub port: u16,
    /// Report ports "normal,rich,real" (the controller's: 30001,30002,30003).
    #[arg(long, value_delimiter = ',', default_values_t = [30001, 30002, 30003])]
    pub report_ports: Vec<u16>,
}

/// `dexmulti virtual leap`.
#[derive(Debug, Args)]
pub struct VirtualLeapArgs {
    /// Put a symlink to the pty here (the path clients open). An existing symlink is
    /// replaced; any other file is left alone and is an error.
    #[arg(long)]
    pub pty_link: Option<PathBuf>,
    /// The motors' baud rate (bit/s): clients must open the port at this rate.
    #[arg(long, default_value_t = 4_000_000)]
    pub baud: u32,
    /// The motors' Return Delay Time (us).
    #[arg(long, default_value_t = 0)]
    pub return_delay_us: u32,
    /// Motor IDs that are missing from the bus, e.g. `3,11`.
    #[arg(long, value_delimiter = ',')]
    pub absent: Vec<u8>,
    /// Probability that a reply packet is lost.
    #[arg(long, default_value_t = 0.0)]
    pub drop_rate: f64,
    /// Probability that a reply packet's CRC is damaged.
    #[arg(long, default_value_t = 0.0)]
    pub corrupt_rate: f64,
    /// Motor IDs that report an overload (torque off until rebooted) from the start.
    #[arg(long, value_delimiter = ',')]
    pub overload: Vec<u8>,
    /// Seed of the fault generator.
    #[arg(long, default_value_t = 0x1EAF)]
    pub seed: u64,
}

/// Run a virtual device command.
pub fn run(command: VirtualCommand) -> anyhow::Result<()> {
    match command {
        VirtualCommand::Leap(args) => serve_leap(&args),
        VirtualCommand::Allegro(args) => serve_allegro(&args),
        VirtualCommand::Xarm(args) => serve_xarm(&args),
    }
}

/// Longest extra latency of the virtual Allegro's position sets (ms).
const MAX_DELAY_MS: f64 = 10_000.0;

fn serve_allegro(args: &VirtualAllegroArgs) -> anyhow::Result<()> {
    use hand_drivers::can::socketcand::SocketcandServer;
    use hand_drivers::can::virtual_bus::VirtualCanBus;
    use hand_drivers::virtual_allegro::{VirtualAllegroConfig, VirtualAllegroServer};

    let drop_rate = probability("drop-rate", args.drop_rate)?;
    // Held frames queue up for the delay: bounded, so is the queue (and the deadline
    // in nanoseconds cannot overflow).
    anyhow::ensure!(
        args.delay_ms.is_finite() && (0.0..=MAX_DELAY_MS).contains(&args.delay_ms),
        "--delay-ms must be 0..={MAX_DELAY_MS} ms, got {:?}",
        args.delay_ms
    );
    // A socketcand client opens the bus with `< open NAME >`: a name it can send.
    anyhow::ensure!(
        (1..=15).contains(&args.bus.len())
            && args
                .bus
                .bytes()
                .all(|b| b.is_ascii_graphic() && b != b'<' && b != b'>'),
        "--bus must be 1-15 printable ASCII characters without spaces or angle brackets (like can0), got {:?}",
        args.bus
    );
    let serial: [u8; 8] = args
        .serial
        .as_bytes()
        .try_into()
        .ok()
        .filter(|s: &[u8; 8]| s.is_ascii())
        .ok_or_else(|| anyhow::anyhow!("--serial must be exactly 8 ASCII characters"))?;
    let termination = Termination::install()?;
    let bus = VirtualCanBus::new(args.bus.clone());
    let server = SocketcandServer::start(bus.clone(), args.socketcand, &args.bus)
        .with_context(|| format!("serving socketcand on {}", args.socketcand))?;
    let config = VirtualAllegroConfig {
        serial,
        ..VirtualAllegroConfig::default()
    };
    let hand = VirtualAllegroServer::start(bus.attach()?, config)
        .context("starting the virtual Allegro")?;
    hand.with(|s| {
        s.faults.drop_probability = drop_rate;
        s.faults.delay_s = args.delay_ms / 1000.0;
    });
    crate::outln!("{}", server.local_addr());
    tracing::info!(
        "virtual Allegro Hand v4 (serial SAH040{}) on bus {:?}, socketcand at {}; Ctrl-C to stop",
        args.serial,
        args.bus,
        server.local_addr()
    );
    while !termination.requested() {
        anyhow::ensure!(hand.is_running(), "the virtual Allegro thread stopped");
        std::thread::sleep(Duration::from_millis(50));
    }
    let stats = hand.stats();
    hand.stop();
    server.stop();
    tracing::info!(
        sets_sent = stats.sets_sent,
        torque_frames = stats.torque_frames,
        replies = stats.replies,
        "virtual Allegro stopped"
    );
    Ok(())
}

fn probability(name: &str, p: f64) -> anyhow::Result<f64> {
    anyhow::ensure!(
        (0.0..=1.0).contains(&p),
        "--{name} must be a probability in [0, 1], got {p}"
    );
    Ok(p)
}

fn serve_leap(args: &VirtualLeapArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        hand_drivers::dynamixel::control_table::code_from_baud(args.baud).is_some(),
        "--baud {} is not a Dynamixel X-series rate",
        args.baud
    );
    let drop_rate = probability("drop-rate", args.drop_rate)?;
    let corrupt_rate = probability("corrupt-rate", args.corrupt_rate)?;
    // The motors' Return Delay Time register holds 0-254 units of 2 us.
    anyhow::ensure!(
        args.return_delay_us <= 508,
        "--return-delay-us must be 0..=508 us (the motors' register), got {}",
        args.return_delay_us
    );
    let ids = hand_drivers::leap::driver::MOTOR_IDS;
    for (flag, list) in [("absent", &args.absent), ("overload", &args.overload)] {
        if let Some(id) = list.iter().find(|id| !ids.contains(id)) {
            anyhow::bail!(
                "--{flag}: motor {id} is not on the LEAP bus (IDs {}..={})",
                ids[0],
                ids[ids.len() - 1]
            );
        }
    }
    let termination = Termination::install()?;
    let config = VirtualLeapConfig {
        baud_rate: args.baud,
        return_delay_us: args.return_delay_us,
        seed: args.seed,
        ..VirtualLeapConfig::default()
    };
    let server = VirtualLeapServer::start(&config, args.pty_link.as_deref())
        .context("starting the virtual LEAP hand")?;
    server.with_bus(|bus| {
        args.absent
            .iter()
            .for_each(|&id| bus.faults.absent.insert(id));
        bus.faults.drop_probability = drop_rate;
        bus.faults.corrupt_probability = corrupt_rate;
        for &id in &args.overload {
            bus.inject_overload(id);
        }
    });
    crate::outln!("{}", server.path().display());
    tracing::info!(
        pty = %server.slave_path().display(),
        baud = args.baud,
        "virtual LEAP hand serving 16 XC330-M288 (IDs 0-15); Ctrl-C to stop"
    );
    while !termination.requested() {
        anyhow::ensure!(
            server.is_running(),
            "the virtual LEAP serving thread stopped"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let stats = server.stats();
    server.stop().context("stopping the virtual LEAP hand")?;
    tracing::info!(
        instructions = stats.instructions,
        replies = stats.replies,
        dropped = stats.dropped,
        corrupted = stats.corrupted,
        "virtual LEAP hand stopped"
    );
    Ok(())
}

fn serve_xarm(args: &VirtualXarmArgs) -> anyhow::Result<()> {
    let [normal, rich, real] = args.report_ports[..] else {
        anyhow::bail!("--report-ports takes three ports: normal,rich,real");
    };
    let termination = Termination::install()?;
    let config = EmulatorConfig {
        host: args.host,
        control_port: args.port,
        normal_port: normal,
        rich_port: rich,
        real_port: real,
        ..EmulatorConfig::default()
    };
    let emulator = XarmEmulator::start(&config).context("starting the xArm emulator")?;
    for warning in emulator.warnings() {
        tracing::warn!("{warning}");
    }
    crate::outln!("xarm control {}", emulator.control_addr());
    for kind in [ReportKind::Normal, ReportKind::Rich, ReportKind::Real] {
        crate::outln!(
            "xarm report {} {} ({} Hz)",
            kind.name(),
            emulator.report_addr(kind),
            kind.rate_hz()
        );
    }
    tracing::info!(
        version = %config.model.version,
        "virtual xArm 7 serving (motors disabled, state 4, at the home pose); Ctrl-C to stop"
    );
    while !termination.requested() {
        anyhow::ensure!(emulator.is_running(), "an xArm emulator thread stopped");
        std::thread::sleep(Duration::from_millis(50));
    }
    let stats = emulator.with_arm(|arm| arm.stats());
    emulator.stop();
    tracing::info!(
        requests = stats.requests,
        servo_accepted = stats.servo_accepted,
        servo_refused = stats.servo_refused,
        "virtual xArm stopped"
    );
    Ok(())
}
