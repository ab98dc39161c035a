//! `dexmulti run --config CELL.toml --library LIB... "instruction"`: retrieve, align and
//! execute a task against whatever the cell points to.
//!
//! Clouds come from `[frames] source`: `simulated` renders `[scene]` with the cell's
//! cameras, `socket` listens on `[frames] socket_path` for the camera sidecar. The robot is
//! `dexmulti-rt` on `[rt] link_path` (virtual devices or hardware, as its config says).
//! The instruction selects the library among those given. One line is printed per stage;
//! the run is recorded (MCAP, `docs/recording.md`) unless `--no-record`.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context as _, bail};
use clap::Args;
use dexmulti::config::{CellConfig, FrameSource};
use dexmulti::execute::ports::SocketClouds;
use dexmulti::execute::{
    HostLinkPort, MonotonicClock, ObservationFeed, RunEvent, RunReport, TaskRunner, select_library,
};
use dexmulti::perception::frame_stream::FrameServer;
use dexmulti::recording::{RecordingWriter, TaskInfo};
use dexmulti::skills::{Library, read_library};
use dexmulti::world::SimWorld;

/// `dexmulti run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Cell configuration (devices via dexmulti-rt, frames, scene, every parameter).
    #[arg(long)]
    pub config: PathBuf,
    /// Skill library (.dexlib); repeat for several: the instruction picks one.
    #[arg(long = "library", required = true)]
    pub libraries: Vec<PathBuf>,
    /// The task, e.g. "grasp the box, then grasp the can".
    pub instruction: String,
    /// Where to record the run (default: run-<unix seconds>.mcap here).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Do not record.
    #[arg(long, conflicts_with = "record")]
    pub no_record: bool,
    /// Stop each subtask at convergence (alignment only; no skill replay).
    #[arg(long)]
    pub no_replay: bool,
    /// Wait this long for dexmulti-rt (s).
    #[arg(long, default_value_t = 10.0)]
    pub wait_s: f64,
}

/// Prints one line per stage of a run (and alignment progress about once a second).
#[derive(Debug)]
pub struct StagePrinter {
    objects: Vec<String>,
    rate_hz: f64,
}

impl StagePrinter {
    /// A printer for `library`'s objects at `rate_hz`.
    pub fn new(library: &Library, rate_hz: f64) -> Self {
        Self {
            objects: library.objects.clone(),
            rate_hz,
        }
    }

    /// Print `event`.
    pub fn print(&self, event: &RunEvent<'_>) {
        match event {
            RunEvent::Settled {
                estimates,
                waited_s,
            } => {
                for (label, e) in self.objects.iter().zip(*estimates) {
                    crate::outln!(
                        "estimate {label:<8} centroid ({:.3}, {:.3}, {:.3}) m, yaw {:6.1} deg, observable {}, {} clouds",
                        e.centroid_m[0],
                        e.centroid_m[1],
                        e.centroid_m[2],
                        e.task_yaw_rad.to_degrees(),
                        if e.observable { "yes" } else { "no" },
                        e.updates
                    );
                }
                crate::outln!("settled after {waited_s:.1} s");
            }
            RunEvent::Retrieved {
                retrieval,
                demo_name,
            } => {
                let yaws: Vec<String> = self
                    .objects
                    .iter()
                    .zip(&retrieval.object_yaw_rad)
                    .map(|(l, y)| format!("{l} {:.1} deg", y.to_degrees()))
                    .collect();
                crate::outln!(
                    "retrieved demonstration {} ({demo_name}): score {:.4e} m^2, runner-up margin {:.4e} m^2; yaws {} ({:.2} ms)",
                    retrieval.demo,
                    retrieval.score,
                    retrieval.runner_up_margin,
                    yaws.join(", "),
                    (retrieval.timing.prepare_s
                        + retrieval.timing.estimate_s
                        + retrieval.timing.exact_s)
                        * 1e3
                );
            }
            RunEvent::Aligning {
                subtask,
                cycle,
                position_error_m,
                orientation_error_rad,
            } => {
                let every = self.rate_hz.round().max(1.0) as u32;
                if cycle % every == 1 {
                    tracing::info!(
                        "aligning subtask {subtask}: cycle {cycle}, {position_error_m:.4} m, {:.2} deg to the keyframe pose",
                        orientation_error_rad.to_degrees()
                    );
                }
            }
            RunEvent::Converged(s) => {
                let held = if s.holding.is_empty() {
                    String::new()
                } else {
                    format!(", holding {}", s.holding.join(", "))
                };
                crate::outln!(
                    "subtask {} {:?} {}: aligned in {} cycles ({:.1} s){held}; frame ({:.3}, {:.3}, {:.3}) m, yaw {:.1} deg ({:?})",
                    s.index + 1,
                    s.kind,
                    s.object,
                    s.align_cycles,
                    s.align_s,
                    s.frame.centroid[0],
                    s.frame.centroid[1],
                    s.frame.centroid[2],
                    s.frame.yaw_rad.to_degrees(),
                    s.yaw_source
                );
            }
            RunEvent::Executed {
                subtask,
                commands,
                skipped,
                stop,
            } => {
                let tail = match stop {
                    Some(why) if *skipped > 0 => format!(
                        "; the next step {} (the tail of the segment: the transfer towards the next object), so the last {skipped} were not sent",
                        why.describe()
                    ),
                    _ => String::new(),
                };
                crate::outln!(
                    "subtask {}: executed {commands} steps ({:.1} s) open loop in the frozen frame{tail}",
                    subtask + 1,
                    *commands as f64 / self.rate_hz
                );
            }
        }
    }
}

/// The recording of a run.
pub fn run_recorder(
    path: &Path,
    cell: &CellConfig,
    cell_text: Option<&str>,
    library: &Library,
    instruction: &str,
) -> anyhow::Result<RecordingWriter<BufWriter<File>>> {
    let start_time_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let task = TaskInfo {
        task: library.task.clone(),
        instruction: instruction.into(),
        objects: library.objects.clone(),
        hand: format!("{:?}", cell.hand.kind).to_lowercase(),
        arm: "xarm7".into(),
        source: "run".into(),
        rate_hz: cell.execution.rate_hz,
        hand_mount_position_m: [0.0; 3],
        hand_mount_orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        start_time_ns,
    };
    RecordingWriter::create(path, &task, cell_text, &[])
        .with_context(|| format!("creating the run recording {}", path.display()))
}

/// Close a run's recording. When the run itself failed, a failure to close is logged
/// and the run's error is the one reported.
pub fn close_recording(
    writer: RecordingWriter<BufWriter<File>>,
    run_failed: bool,
) -> anyhow::Result<()> {
    let frames = writer.frames();
    match writer.finish() {
        Ok(_) => {
            crate::outln!("recorded {frames} frames of the run");
            Ok(())
        }
        Err(e) if run_failed => {
            tracing::error!("closing the run's recording: {e}");
            Ok(())
        }
        Err(e) => Err(e.into()),
    }
}

/// Print the summary lines of a finished run.
pub fn print_report(report: &RunReport) {
    crate::outln!(
        "task done: {} subtasks with demonstration {} in {} cycles ({} observations fused)",
        report.subtasks.len(),
        report.demo_name,
        report.cycles,
        report.observations
    );
}

/// Run `dexmulti run`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let Ok(wait) = Duration::try_from_secs_f64(args.wait_s) else {
        bail!("--wait-s must be a non-negative number");
    };
    let cell_text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("reading {}", args.config.display()))?;
    let mut cell = CellConfig::from_toml(&cell_text, &args.config)?;
    if args.no_replay {
        cell.execution.replay = false;
    }
    let mut libraries = Vec::with_capacity(args.libraries.len());
    for path in &args.libraries {
        libraries.push(read_library(path)?);
    }
    let (which, task) = select_library(&args.instruction, &libraries)?;
    let library = &libraries[which];
    crate::outln!(
        "task \"{}\": {}; library {} ({}, {} demonstrations)",
        args.instruction,
        task.key(),
        args.libraries[which].display(),
        library.task,
        library.demonstrations.len()
    );
    // Everything that can be refused is checked before anything starts.
    let mut runner = TaskRunner::new(&cell, &cell.execution, library, task)?;
    let feed = match cell.frames.source {
        FrameSource::Simulated => {
            let world = SimWorld::from_cell(&cell).context("setting up the simulated cameras")?;
            crate::outln!(
                "frames: simulated, {} objects rendered by the cell's cameras",
                world.scene().objects.len()
            );
            ObservationFeed::spawn(world, cell.frames.rate_hz)?
        }
        FrameSource::Socket => sidecar_feed(&cell, library.objects.clone())?,
    };
    let mut robot = HostLinkPort::attach(&cell.rt.link_path, wait)?;
    crate::outln!("robot: dexmulti-rt on {}", cell.rt.link_path.display());
    let mut recorder = if args.no_record {
        None
    } else {
        let path = args.record.clone().unwrap_or_else(|| {
            let secs = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            PathBuf::from(format!("run-{secs}.mcap"))
        });
        crate::outln!("recording the run into {}", path.display());
        Some((
            run_recorder(&path, &cell, Some(&cell_text), library, &args.instruction)?,
            path,
        ))
    };
    let printer = StagePrinter::new(library, cell.execution.rate_hz);
    let result = runner.run(
        &feed,
        &mut robot,
        &mut MonotonicClock,
        recorder.as_mut().map(|(w, _)| w),
        &mut |e| printer.print(e),
    );
    // The recording is closed whatever happened: a failed run is the one to look at.
    if let Some((writer, path)) = recorder {
        close_recording(writer, result.is_err())?;
        crate::outln!("the run's recording: {}", path.display());
    }
    let report = result?;
    print_report(&report);
    Ok(())
}

/// Observations from the camera sidecar: listens on the cell's frame socket, waits for
/// the sidecar to connect, and denoises the clouds of `objects` at the cell's frame rate.
pub(crate) fn sidecar_feed(
    cell: &CellConfig,
    objects: Vec<String>,
) -> anyhow::Result<ObservationFeed> {
    let path = &cell.frames.socket_path;
    let server = FrameServer::bind(path)
        .with_context(|| format!("listening for the camera sidecar on {}", path.display()))?;
    crate::outln!(
        "frames: waiting for the camera sidecar on {}",
        path.display()
    );
    let reader = server.accept()?;
    let clouds = SocketClouds::new(reader, &cell.perception, objects)?;
    Ok(ObservationFeed::spawn(clouds, cell.frames.rate_hz)?)
}
