//! `dexmulti demo`: the simulated default job, the whole method on the simulated cell.
//!
//! 1. The real-time controller of `configs/sim-cell.toml` in this process: the xArm 7
//!    emulator reached by the real xArm driver over TCP, the virtual LEAP hand reached by
//!    the real Dynamixel driver over a pseudo-terminal, the host link in shared memory.
//! 2. A skill library through the offline path: scripted Grasp+Grasp demonstrations
//!    (a box with a handle, then a can, held together), rendered by the cell's two depth
//!    cameras, recorded as MCAP, read back, segmented at the first sustained contact and
//!    built into a `.dexlib` file.
//! 3. The run of "grasp the box, then grasp the can" on a rendered static scene with the
//!    objects at a random placement and yaw (`--seed`): estimators, retrieval, alignment by
//!    the planner through the host link, interpolation and open-loop replay of each skill.
//!    There is no contact simulation: the objects stay where they are.
//! 4. The alignment error against the ground truth of the simulation (the retrieved
//!    keyframe pose moved with the true object pose); exit status 0 when every subtask
//!    is within 1 cm (and 5 degrees for the box, whose yaw is observable).
//!
//! `dexmulti demo leap` is the LEAP Hand bring-up on its own.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context as _, bail};
use clap::{Args, Subcommand};
use dexmulti::config::CellConfig;
use dexmulti::execute::{
    HostLinkPort, MonotonicClock, ObservationFeed, TaskRunner, select_library,
};
use dexmulti::rng::Rng;
use dexmulti::sim::SimHand;
use dexmulti::sim::library::{SimLibrarySpec, random_scene, simulated_library, true_keyframe_pose};
use dexmulti::skills::{read_library, write_library};
use dexmulti::world::SimWorld;
use rt_controller::math::{norm, rotation_between, sub};
use rt_controller::runtime::Runtime;

use super::demo_leap::LeapDemoArgs;
use super::run::{StagePrinter, print_report, run_recorder};

/// The simulated cell.
const SIM_CELL: &str = include_str!("../../../configs/sim-cell.toml");
/// The task of the demo.
const INSTRUCTION: &str = "grasp the box, then grasp the can";

/// `dexmulti demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Another demo instead of the task.
    #[command(subcommand)]
    pub kind: Option<DemoKind>,
    /// Seed of the objects' placement and yaws in the run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Demonstrations in the library.
    #[arg(long, default_value_t = 3)]
    pub demonstrations: u64,
    /// Length of each demonstration (s).
    #[arg(long, default_value_t = 20.0)]
    pub demo_duration_s: f64,
    /// Keep the recordings and the library in this directory (default: a temporary one,
    /// removed at the end).
    #[arg(long)]
    pub keep: Option<PathBuf>,
    /// Record the run into this MCAP file.
    #[arg(long)]
    pub record: Option<PathBuf>,
}

/// Other demos.
#[derive(Debug, Subcommand)]
pub enum DemoKind {
    /// LEAP Hand bring-up: the virtual hand through the real driver, a few poses.
    Leap(LeapDemoArgs),
}

/// A temporary directory removed when dropped.
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.0).ok();
    }
}

/// Largest alignment errors accepted (m, rad).
const TOLERANCE_M: f64 = 0.01;
const TOLERANCE_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// Run the demo.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    if let Some(DemoKind::Leap(leap)) = &args.kind {
        return super::demo_leap::run(leap);
    }
    if !(1..=10).contains(&args.demonstrations) {
        bail!("--demonstrations must be 1..=10");
    }
    if !(args.demo_duration_s.is_finite() && (10.0..=120.0).contains(&args.demo_duration_s)) {
        bail!("--demo-duration-s must be 10..=120");
    }
    let mut cell = CellConfig::from_toml(SIM_CELL, std::path::Path::new("configs/sim-cell.toml"))?;
    cell.rt.link_path = format!("/dev/shm/dexmulti-demo-{}.link", std::process::id()).into();
    crate::outln!("dexmulti demo: \"{INSTRUCTION}\" on the simulated cell (configs/sim-cell.toml)");

    let rt = Runtime::start(&cell.rt_config()).context("starting the real-time controller")?;
    let started = std::time::Instant::now();
    for line in &rt.description {
        crate::outln!("  {line}");
    }
    let (dir, temporary) = match &args.keep {
        Some(d) => (d.clone(), false),
        None => (
            std::env::temp_dir().join(format!("dexmulti-demo-{}", std::process::id())),
            true,
        ),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    // Removed on every way out, errors included.
    let _cleanup = temporary.then(|| RemoveOnDrop(dir.clone()));
    let spec = SimLibrarySpec {
        hand: SimHand::Leap,
        seeds: (1..=args.demonstrations).collect(),
        duration_s: args.demo_duration_s,
        scale_jitter: 0.0,
    };
    let bar = super::progress_bar(2 * args.demonstrations, "demonstrations");
    let (library, scenarios) = simulated_library(&spec, &cell, &dir, &mut |m| {
        bar.suspend(|| crate::outln!("  {m}"));
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    let lib_path = dir.join("grasp-grasp.dexlib");
    write_library(&lib_path, &library)?;
    let libraries = [read_library(&lib_path)?];
    crate::outln!(
        "library {}: {} demonstrations of {} ({})",
        lib_path.display(),
        libraries[0].demonstrations.len(),
        libraries[0].task,
        libraries[0].objects.join(", ")
    );

    let (which, task) = select_library(INSTRUCTION, &libraries)?;
    let library = &libraries[which];
    let mut rng = Rng::seed_from_u64(args.seed);
    let j = (args.seed % scenarios.len() as u64) as usize;
    let (scene, placed) = random_scene(&scenarios[j], &mut rng);
    for (object, p) in scene.objects.iter().zip(&placed) {
        crate::outln!(
            "scene: {} at ({:.3}, {:.3}) m, yaw {:.1} deg (the objects of demonstration {j})",
            object.label,
            p.xy_m[0],
            p.xy_m[1],
            p.yaw_rad.to_degrees()
        );
    }
    let noise = cell
        .frames
        .simulate_noise
        .then(|| cell.frames.noise.clone());
    let world = SimWorld::new(scene, &cell.perception, noise, args.seed)?;
    let feed = ObservationFeed::spawn(world, cell.frames.rate_hz)?;
    let mut robot = HostLinkPort::attach(&cell.rt.link_path, Duration::from_secs(10))?;
    let mut recorder = match &args.record {
        Some(p) => Some(run_recorder(
            p,
            &cell,
            Some(SIM_CELL),
            library,
            INSTRUCTION,
        )?),
        None => None,
    };
    let printer = StagePrinter::new(library, cell.execution.rate_hz);
    let mut runner = TaskRunner::new(&cell, &cell.execution, library, task)?;
    let result = runner.run(
        &feed,
        &mut robot,
        &mut MonotonicClock,
        recorder.as_mut(),
        &mut |e| printer.print(e),
    );
    if let Some(w) = recorder {
        super::run::close_recording(w, result.is_err())?;
    }
    let shutdown = rt.stop().context("stopping the real-time controller")?;
    for e in &shutdown.events {
        crate::outln!("controller event: {:?}: {}", e.kind, e.text());
    }
    let report = result?;
    print_report(&report);
    let demo = &library.demonstrations[report.retrieval.demo];
    let chosen = &scenarios[report.retrieval.demo];
    let mut ok = true;
    for s in &report.subtasks {
        let o = library
            .objects
            .iter()
            .position(|l| *l == s.object)
            .with_context(|| format!("the library has no object {}", s.object))?;
        let (Some(demo_placement), Some(run_placement)) = (chosen.placement(o), placed.get(o))
        else {
            bail!("no placement of {}", s.object);
        };
        let Some(truth) = true_keyframe_pose(demo, s.index, o, demo_placement, *run_placement)
        else {
            bail!(
                "demonstration {} has no keyframe for subtask {}",
                demo.name,
                s.index + 1
            );
        };
        tracing::debug!(
            "{}: canonical yaw {:.1} deg, demo yaw {:.1}, run yaw {:.1}: true theta {:.1} deg, frame yaw {:.1}",
            s.object,
            demo.objects[o].frame.yaw_rad.to_degrees(),
            demo_placement.yaw_rad.to_degrees(),
            run_placement.yaw_rad.to_degrees(),
            dexmulti::canonical::wrap_angle(
                demo.objects[o].frame.yaw_rad + run_placement.yaw_rad - demo_placement.yaw_rad
            )
            .to_degrees(),
            s.frame.yaw_rad.to_degrees()
        );
        let dp = norm(&sub(&s.converged_tcp.position_m, &truth.position_m));
        let dr = norm(&rotation_between(
            &s.converged_tcp.orientation_wxyz,
            &truth.orientation_wxyz,
        ));
        // A round object's yaw is arbitrary: only its position is judged.
        let yaw_matters = library.demonstrations[report.retrieval.demo].objects[o].yaw_observable;
        let within = dp <= TOLERANCE_M && (!yaw_matters || dr <= TOLERANCE_RAD);
        ok &= within;
        crate::outln!(
            "subtask {} {}: converged {:.4} m{} from the keyframe pose of the true object pose{}",
            s.index + 1,
            s.object,
            dp,
            if yaw_matters {
                format!(", {:.2} deg", dr.to_degrees())
            } else {
                " (round: yaw not judged)".into()
            },
            if within { "" } else { " -- OUT OF TOLERANCE" }
        );
    }
    let st = &shutdown.state;
    crate::outln!("hand joints at the end (rad, URDF):   measured  commanded");
    for (j, name) in hand_drivers::leap::joints::JOINT_ROLES.iter().enumerate() {
        crate::outln!(
            "  {j:>2} {name:<18} {:>8.4}  {:>9.4}",
            st.hand_position_rad[j],
            st.hand_command_rad[j]
        );
    }
    let c = &st.counters;
    let elapsed_s = started.elapsed().as_secs_f64();
    crate::outln!(
        "controller: {} cycles in {elapsed_s:.1} s ({:.1} Hz), {} hand measurements, {} setpoints accepted, {} rejected; errors: {} hand, {} arm, {} overruns; faults {:#x}",
        c.cycles,
        c.cycles as f64 / elapsed_s.max(1e-9),
        c.hand_measurements,
        c.setpoints_accepted,
        c.rejected(),
        c.hand_errors,
        c.arm_errors,
        c.overruns,
        st.faults
    );
    if !ok || shutdown.state.faults != 0 {
        bail!("the demo missed its tolerance (1 cm, 5 deg) or the controller faulted");
    }
    crate::outln!("demo OK");
    Ok(())
}
