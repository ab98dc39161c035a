//! `dexmulti record`: write a recording (MCAP, `docs/recording.md`) from a source.
//!
//! Sources: `sim` (a scripted synthetic demonstration, [`dexmulti::sim`]), `dexcap`
//! (a directory of frames in the DexCap-like layout of `docs/recording.md`) and `cell`
//! (live from a cell, [`super::record_cell`]). The file is
//! flushed after every frame, so an interrupted recording stays readable.

use std::path::PathBuf;

use anyhow::{Context as _, bail};
use clap::{Args, ValueEnum};
use dexmulti::config::CellConfig;
use dexmulti::recording::RecordingWriter;
use dexmulti::recording::dexcap;
use dexmulti::sim::{DemoScenario, SimDemoSource, SimHand, rendered_object_clouds};

use super::progress_bar;

/// Where the frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Source {
    /// A scripted synthetic demonstration (Grasp+Grasp: a box with a handle, then a ball).
    Sim,
    /// A DexCap-like directory of frames (`--dir`).
    Dexcap,
    /// Live from the cell: `dexmulti-rt` executes `--trajectory` while the robot state and
    /// the `--objects` clouds of `[frames]` are recorded.
    Cell,
}

/// Hand of the simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum HandArg {
    /// Allegro V4.
    Allegro,
    /// LEAP.
    Leap,
}

/// `dexmulti record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Source of the frames.
    #[arg(long, value_enum, default_value = "sim")]
    pub source: Source,
    /// Output recording (.mcap).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
    /// Cell configuration (TOML); its text is stored in the recording. Default: defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Simulation: seed of the object placement, yaws, surfaces and noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Simulation: hand.
    #[arg(long, value_enum, default_value = "allegro")]
    pub hand: HandArg,
    /// Simulation: duration (s).
    #[arg(long, default_value_t = 60.0)]
    pub duration_s: f64,
    /// Simulation: skip the contact maps (they take most of the simulation's time).
    #[arg(long)]
    pub no_contact_maps: bool,
    /// Simulation: object clouds as the cell's cameras see them (rendered by `[perception]`
    /// cameras and denoised) instead of whole-surface samples; use it for libraries that
    /// will run against camera clouds.
    #[arg(long)]
    pub rendered: bool,
    /// Cell: the motion to execute while recording (CSV of `dexmulti stream`).
    #[arg(long)]
    pub trajectory: Option<std::path::PathBuf>,
    /// DexCap import: the directory holding `frame_<k>/` folders.
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// DexCap import and cell: task name.
    #[arg(long, default_value = "imported")]
    pub task: String,
    /// DexCap import and cell: instruction text.
    #[arg(long, default_value = "")]
    pub instruction: String,
    /// DexCap import and cell: object labels in the instruction's order, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub objects: Vec<String>,
    /// Fault injection for tests: stop the process like a crash after this many frames
    /// (no destructors run, the file is never closed; exit status 3).
    #[arg(long, hide = true)]
    pub abort_after_frames: Option<u64>,
}

/// Run `dexmulti record`.
pub fn run(args: &RecordArgs) -> anyhow::Result<()> {
    if args.output.exists() && !args.force {
        bail!(
            "{} exists; pass --force to replace it",
            args.output.display()
        );
    }
    if let Some((i, label)) = args
        .objects
        .iter()
        .enumerate()
        .find(|(i, l)| args.objects[..*i].contains(l))
    {
        bail!("--objects lists {label:?} twice (at {i}); each object needs its own label");
    }
    let (cell, cell_text) = match &args.config {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("reading cell config {}", p.display()))?;
            (CellConfig::from_toml(&text, p)?, Some(text))
        }
        None => (CellConfig::default(), None),
    };
    match args.source {
        Source::Sim => record_sim(args, &cell, cell_text.as_deref()),
        Source::Cell => super::record_cell::record_cell(args, &cell, cell_text.as_deref()),
        Source::Dexcap => {
            let Some(dir) = &args.dir else {
                bail!("--source dexcap needs --dir DIRECTORY");
            };
            let header = dexcap::ImportHeader {
                task: args.task.clone(),
                instruction: args.instruction.clone(),
                objects: args.objects.clone(),
                hand: match args.hand {
                    HandArg::Allegro => "allegro".into(),
                    HandArg::Leap => "leap".into(),
                },
                rate_hz: cell.recording.rate_hz,
            };
            let summary = dexcap::import(dir, &args.output, &header, cell_text.as_deref())
                .with_context(|| format!("importing {}", dir.display()))?;
            crate::outln!(
                "imported {} frames from {} into {} ({} with object clouds, {} with colour, {} with depth)",
                summary.frames,
                dir.display(),
                args.output.display(),
                summary.with_clouds,
                summary.with_color,
                summary.with_depth
            );
            Ok(())
        }
    }
}

/// Longest simulated demonstration (s).
const MAX_SIM_DURATION_S: f64 = 3600.0;

fn record_sim(args: &RecordArgs, cell: &CellConfig, cell_text: Option<&str>) -> anyhow::Result<()> {
    let hand = match args.hand {
        HandArg::Allegro => SimHand::Allegro,
        HandArg::Leap => SimHand::Leap,
    };
    let mut scenario = DemoScenario::grasp_grasp(args.seed, hand);
    // An hour of frames is about 500 MB at the default rate: more is a typo that would
    // fill the disk.
    if !(args.duration_s.is_finite()
        && args.duration_s > 0.0
        && args.duration_s <= MAX_SIM_DURATION_S)
    {
        bail!(
            "--duration-s must be in (0, {MAX_SIM_DURATION_S}] s, got {:?}",
            args.duration_s
        );
    }
    scenario.duration_s = args.duration_s;
    scenario.rate_hz = cell.recording.rate_hz;
    scenario.hand_points_per_link = cell.skills.hand_points_per_link;
    let contact = (!args.no_contact_maps).then_some(&cell.perception.contact);
    let mut source = SimDemoSource::new(&scenario, contact).context("preparing the simulation")?;
    if args.rendered {
        let noise = cell
            .frames
            .simulate_noise
            .then(|| cell.frames.noise.clone());
        let clouds = rendered_object_clouds(&scenario, &cell.perception, noise, scenario.seed)
            .context("rendering the objects with the cell's cameras")?;
        source = source.with_object_clouds(clouds)?;
    }
    let task = source.task_info(0);
    let mut writer = RecordingWriter::create(&args.output, &task, cell_text, &[])?;
    let bar = progress_bar(scenario.frames() as u64, "recording");
    tracing::info!(
        "simulated {}: {} at {:?} (yaw {:.1} deg), {} at {:?} (yaw {:.1} deg)",
        scenario.task,
        scenario.objects[0].label,
        scenario.objects[0].xy_m,
        scenario.objects[0].yaw_rad.to_degrees(),
        scenario.objects[1].label,
        scenario.objects[1].xy_m,
        scenario.objects[1].yaw_rad.to_degrees()
    );
    while let Some(frame) = source.next_frame()? {
        writer.write_frame(&frame)?;
        bar.inc(1);
        if args.abort_after_frames == Some(writer.frames()) {
            // Fault injection: die like a killed process, without closing the file (no
            // destructor runs; unlike abort() this leaves no core dump behind).
            std::process::exit(3);
        }
    }
    bar.finish_and_clear();
    let frames = writer.frames();
    writer.finish()?;
    crate::outln!(
        "recorded {frames} frames ({:.1} s at {} Hz) of {} with the {} hand into {}",
        scenario.duration_s,
        scenario.rate_hz,
        scenario.task,
        hand.name(),
        args.output.display()
    );
    Ok(())
}
