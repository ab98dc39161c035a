//! Command-line interface: one module per command group.

/// `println!` to stdout that never panics (see [`stdout`]).
#[macro_export]
macro_rules! outln {
    () => {
        $crate::cli::stdout::write(format_args!(""), true)
    };
    ($($arg:tt)*) => {
        $crate::cli::stdout::write(format_args!($($arg)*), true)
    };
}

/// `print!` to stdout that never panics (see [`stdout`]).
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::stdout::write(format_args!($($arg)*), false)
    };
}

pub mod calibrate;
pub mod cloud;
pub mod demo;
pub mod demo_leap;
pub mod estop;
pub mod hand_allegro;
pub mod hand_leap;
pub mod inspect;
pub mod library;
pub mod record;
pub mod record_cell;
pub mod retrieve;
pub mod run;
pub mod signals;
pub mod stdout;
pub mod stream;
pub mod virtual_devices;

use clap::{Parser, Subcommand};

/// dexmulti: multi-stage dexterous manipulation from a few demonstrations, with an xArm 7
/// and an Allegro or LEAP hand.
#[derive(Debug, Parser)]
#[command(name = "dexmulti", version, about)]
pub struct Cli {
    /// More log output (-v debug, -vv trace). RUST_LOG overrides.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Top-level commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The simulated default job: a two-object task learnt from simulated demonstrations
    /// and run on the simulated cell (`demo leap`: the LEAP Hand bring-up alone).
    Demo(demo::DemoArgs),
    /// Run a task: retrieve, align and execute it against the cell (dexmulti-rt and its
    /// frames), recording the run.
    Run(run::RunArgs),
    /// Serve a virtual device for hardware-in-the-loop bring-up.
    Virtual {
        /// Which device.
        #[command(subcommand)]
        device: virtual_devices::VirtualCommand,
    },
    /// Stream a trajectory through dexmulti-rt's link and report the tracking error.
    Stream(stream::StreamArgs),
    /// Engage or release the e-stop input of a running dexmulti-rt.
    Estop(estop::EstopArgs),
    /// Point cloud tools for recorded clouds (.ply, .pcd, .npy): crop, filters, DBSCAN,
    /// FPS, the whole denoising pipeline, stats.
    Cloud {
        /// Which tool.
        #[command(subcommand)]
        cmd: cloud::CloudCommand,
    },
    /// Record a demonstration (MCAP) from the simulation, a DexCap-like directory or the cell.
    Record(record::RecordArgs),
    /// Duration, channels, rates, gaps and task of a recording; reports truncation.
    Inspect(inspect::InspectArgs),
    /// Skill libraries: build from recordings, show, or build from canonical clouds.
    Library {
        /// Which tool.
        #[command(subcommand)]
        cmd: library::LibraryCommand,
    },
    /// The demonstration (and yaws) of a library that best matches observed object clouds.
    Retrieve(retrieve::RetrieveArgs),
    /// Camera calibration of the cell: hand-eye (A·X = X·B) or point pairs, written into
    /// the camera sidecar's extrinsics file.
    Calibrate {
        /// Which calibration.
        #[command(subcommand)]
        cmd: calibrate::CalibrateCommand,
    },
    /// Talk to a hand (real or virtual).
    Hand {
        /// Which hand.
        #[command(subcommand)]
        hand: HandCommand,
    },
}

/// `dexmulti hand ...`
#[derive(Debug, Subcommand)]
pub enum HandCommand {
    /// LEAP Hand on a Dynamixel bus (U2D2 adapter or virtual hand pty).
    Leap(hand_leap::LeapArgs),
    /// Allegro Hand v4 on a CAN bus (SocketCAN or socketcand).
    Allegro(hand_allegro::AllegroArgs),
}

/// Refuses `--joints` targets outside the hand's joint limits (rad): the drivers clamp
/// them, so the hand would stop short of what was asked while the command waited out a
/// move to the unclamped target.
pub fn joints_within_limits(
    target: &[f64; 16],
    lower: &[f64; 16],
    upper: &[f64; 16],
    names: &[&str; 16],
) -> anyhow::Result<()> {
    for j in 0..16 {
        let v = target[j];
        if !(v.is_finite() && v >= lower[j] && v <= upper[j]) {
            anyhow::bail!(
                "--joints value {v:?} for joint {j} ({}) is outside its limits {:.4}..={:.4} rad",
                names[j],
                lower[j],
                upper[j]
            );
        }
    }
    Ok(())
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn progress_bar(len: u64, message: &'static str) -> indicatif::ProgressBar {
    let style =
        indicatif::ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> ");
    indicatif::ProgressBar::new(len)
        .with_style(style)
        .with_message(message)
}

/// Set up `tracing` output on stderr.
pub fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "info",
        1 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}

/// The message printed for a failed command: the error and its causes, outermost first,
/// joined by `": "`.
///
/// Many of the library's errors already end their own message with their cause's message
/// (so that `to_string()` alone says everything) and also return that cause from
/// `source()`. Printing the whole chain would then repeat it ("No such file or directory"
/// twice), so a cause whose message the report already contains is left out.
pub fn report(error: &anyhow::Error) -> String {
    let mut text = error.to_string();
    for cause in error.chain().skip(1) {
        let message = cause.to_string();
        if !text.contains(&message) {
            text.push_str(": ");
            text.push_str(&message);
        }
    }
    text
}

/// Run a command.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Demo(args) => demo::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Virtual { device } => virtual_devices::run(device),
        Command::Stream(args) => stream::run(&args),
        Command::Estop(args) => estop::run(&args),
        Command::Cloud { cmd } => cloud::run(cmd),
        Command::Record(args) => record::run(&args),
        Command::Inspect(args) => inspect::run(&args),
        Command::Library { cmd } => library::run(cmd),
        Command::Retrieve(args) => retrieve::run(&args),
        Command::Calibrate { cmd } => calibrate::run(&cmd),
        Command::Hand {
            hand: HandCommand::Leap(args),
        } => hand_leap::run(&args),
        Command::Hand {
            hand: HandCommand::Allegro(args),
        } => hand_allegro::run(&args),
    }
}

#[cfg(test)]
mod tests {
    use super::report;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot access {path}: {source}")]
    struct Repeats {
        path: &'static str,
        source: std::io::Error,
    }

    #[derive(Debug, thiserror::Error)]
    #[error("config is bad")]
    struct Silent {
        source: std::io::Error,
    }

    fn io() -> std::io::Error {
        std::io::Error::new(std::io::ErrorKind::NotFound, "no such file")
    }

    #[test]
    fn a_cause_already_in_the_message_is_printed_once() {
        let e = anyhow::Error::new(Repeats {
            path: "a.ply",
            source: io(),
        })
        .context("reading a.ply");
        assert_eq!(
            report(&e),
            "reading a.ply: cannot access a.ply: no such file"
        );
    }

    #[test]
    fn a_cause_not_in_the_message_is_appended() {
        let e = anyhow::Error::new(Silent { source: io() }).context("starting");
        assert_eq!(report(&e), "starting: config is bad: no such file");
        assert_eq!(report(&anyhow::anyhow!("plain")), "plain");
    }
}
