//! `dexmulti record --source cell`: a demonstration recorded live from a cell.
//!
//! The cell executes a motion while it is recorded: `--trajectory FILE.csv` (the format of
//! `dexmulti stream`: t, TCP pose, 16 hand joints), streamed at the recording rate through
//! `dexmulti-rt`'s host link, e.g. a teleoperation log or a scripted motion. Every tick
//! records the measured arm joints, TCP and hand joints, the commanded TCP and hand
//! targets, and the newest cloud of each `--objects` label from `[frames]` (the simulated
//! cameras or the camera sidecar). The file is flushed per frame, so a recording cut off
//! by a crash stays readable.

use std::time::Duration;

use anyhow::{Context as _, bail};
use dexmulti::config::{CellConfig, FrameSource};
use dexmulti::execute::link_port::from_rt_pose;
use dexmulti::execute::ports::StateWatch;
use dexmulti::execute::{Clock, Command, HostLinkPort, MonotonicClock, ObservationFeed, RobotPort};
use dexmulti::recording::model::ObjectCloud;
use dexmulti::recording::{RecordingWriter, TaskInfo};
use dexmulti::trajectory::Trajectory;
use dexmulti::world::SimWorld;

use super::progress_bar;
use super::record::RecordArgs;

/// Record from the cell.
pub fn record_cell(
    args: &RecordArgs,
    cell: &CellConfig,
    cell_text: Option<&str>,
) -> anyhow::Result<()> {
    let Some(path) = &args.trajectory else {
        bail!(
            "--source cell needs --trajectory FILE.csv: the motion the cell executes while it is recorded"
        );
    };
    if args.objects.is_empty() {
        bail!(
            "--source cell needs --objects LABEL,...: the segmentation labels to record, in the instruction's order"
        );
    }
    let trajectory = Trajectory::load(path)?;
    let feed = match cell.frames.source {
        FrameSource::Simulated => {
            let world = SimWorld::from_cell(cell).context("setting up the simulated cameras")?;
            for label in &args.objects {
                if world.scene().object(label).is_none() {
                    bail!("--objects: the simulated scene has no object {label:?}");
                }
            }
            ObservationFeed::spawn(world, cell.frames.rate_hz)?
        }
        FrameSource::Socket => super::run::sidecar_feed(cell, args.objects.clone())?,
    };
    let mut robot = HostLinkPort::attach(&cell.rt.link_path, Duration::from_secs(10))?;
    let rate_hz = cell.recording.rate_hz;
    let task = TaskInfo {
        task: args.task.clone(),
        instruction: args.instruction.clone(),
        objects: args.objects.clone(),
        hand: format!("{:?}", cell.hand.kind).to_lowercase(),
        arm: "xarm7".into(),
        source: format!("cell {}", cell.name),
        rate_hz,
        hand_mount_position_m: [0.0; 3],
        hand_mount_orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        start_time_ns: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64),
    };
    let mut writer = RecordingWriter::create(&args.output, &task, cell_text, &[])?;
    let frames = (trajectory.duration_s() * rate_hz).floor() as u64 + 1;
    let bar = progress_bar(frames, "recording");
    let mut clock = MonotonicClock;
    let period_ns = (1e9 / rate_hz) as u64;
    let start = clock.now_ns();
    let mut seen = 0u64;
    let mut with_clouds = 0u64;
    // A controller that stopped publishing must not fill the recording with one
    // repeated state.
    let mut watch = StateWatch::new(cell.execution.state_timeout_s);
    for k in 0..frames {
        clock.sleep_until(start + k * period_ns);
        let t = k as f64 / rate_hz;
        let w = trajectory.sample(t);
        let state = robot.state()?;
        if let Err(e) = watch.check(&state, clock.now_ns()) {
            writer.finish()?;
            bail!("{e}; the recording keeps the {k} frames before");
        }
        let command = Command {
            tcp: from_rt_pose(&w.tcp),
            hand_rad: w.hand_rad,
            stage: 0,
        };
        robot.send(&command)?;
        let mut objects = Vec::new();
        if let Some((n, obs)) = feed.newer_than(seen)? {
            seen = n;
            for label in &args.objects {
                if let Some(points) = obs.clouds.get(label) {
                    objects.push(ObjectCloud {
                        label: label.clone(),
                        points: points.clone(),
                        contact: None,
                    });
                }
            }
        }
        with_clouds += u64::from(!objects.is_empty());
        writer.write_frame(&state.frame(t, &command, objects))?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let written = writer.frames();
    writer.finish()?;
    crate::outln!(
        "recorded {written} frames ({:.1} s at {rate_hz} Hz) from cell {} into {} ({with_clouds} with object clouds)",
        trajectory.duration_s(),
        cell.name,
        args.output.display()
    );
    Ok(())
}
