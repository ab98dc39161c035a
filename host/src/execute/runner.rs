//! The task runner: settle the estimators, retrieve, then align and execute each subtask
//! in order (module docs of [`super`]).
//!
//! Every control cycle is paced by the [`Clock`] at `[execution] rate_hz`; it takes the
//! newest observation from the feed (each one is fused once), reads the robot state,
//! computes and sends one command, and records one frame when a recorder is given.

use std::io::{Seek, Write};

use super::ports::{Clock, Command, Observation, Observations, RobotPort, RobotState, StateWatch};
use super::reach::followable;
use super::report::{RunEvent, RunReport};
use super::skill_map::{keyframe_step, playback};
use super::{ExecError, ExecutionConfig};
use crate::canonical::Point3;
use crate::config::CellConfig;
use crate::estimation::{ObjectEstimate, ObjectEstimator, RetrievalYaw, YawSelector};
use crate::planning::{ObstacleEnvelope, Planner};
use crate::recording::RecordingWriter;
use crate::recording::model::ObjectCloud;
use crate::retrieval::{ObservedCloud, Retrieval, RetrievalIndex, YawMode};
use crate::skills::library::{HAND_JOINTS, Library, Skill};
use crate::task::Task;

/// The loop's connections to the world.
struct Io<'x, W: Write + Seek> {
    feed: &'x dyn Observations,
    robot: &'x mut dyn RobotPort,
    clock: &'x mut dyn Clock,
    recorder: Option<&'x mut RecordingWriter<W>>,
    next_ns: u64,
}

/// Runs one task with one library.
pub struct TaskRunner<'a> {
    hand_kind: rt_controller::config::HandKind,
    workspace_m: ([f64; 3], [f64; 3]),
    planning: crate::planning::PlanningConfig,
    exec: ExecutionConfig,
    library: &'a Library,
    task: Task,
    index: RetrievalIndex,
    estimators: Vec<ObjectEstimator>,
    envelopes: Vec<ObstacleEnvelope>,
    planner: Planner,
    clouds: Vec<Option<Vec<Point3>>>,
    fresh: Vec<bool>,
    observed: u64,
    /// Time of the last observation fused (s since the start).
    last_fused_s: Option<f64>,
    /// Whether the controller still publishes.
    state_watch: StateWatch,
    t0_ns: u64,
    cycles: u64,
}

impl std::fmt::Debug for TaskRunner<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TaskRunner")
            .field("task", &self.task.key())
            .field("library", &self.library.task)
            .field("cycles", &self.cycles)
            .finish_non_exhaustive()
    }
}

impl<'a> TaskRunner<'a> {
    /// A runner for `task` (from [`super::select_library`]) with `library` in `cell`.
    pub fn new(
        cell: &'a CellConfig,
        exec: &ExecutionConfig,
        library: &'a Library,
        task: Task,
    ) -> Result<Self, ExecError> {
        exec.validate()?;
        let lib_err = |reason: String| ExecError::Library {
            task: library.task.clone(),
            reason,
        };
        for s in &task.subtasks {
            if !library.objects.contains(&s.object) {
                return Err(lib_err(format!("has no object \"{}\"", s.object)));
            }
        }
        if library
            .demonstrations
            .iter()
            .any(|d| d.skills.len() < task.subtasks.len())
        {
            return Err(lib_err(format!(
                "a demonstration has fewer skills than the task's {} subtasks (built from clouds only?)",
                task.subtasks.len()
            )));
        }
        if (library.control_rate_hz - exec.rate_hz).abs() > 1e-9 {
            return Err(lib_err(format!(
                "its skills are at {} Hz and [execution] rate_hz is {} Hz: one step is replayed per cycle, so they must agree",
                library.control_rate_hz, exec.rate_hz
            )));
        }
        let hand = format!("{:?}", cell.hand.kind).to_lowercase();
        if let Some(h) = library.hand.as_deref().filter(|h| **h != hand) {
            return Err(lib_err(format!(
                "was demonstrated with the {h} hand and the cell has the {hand} hand"
            )));
        }
        let index = RetrievalIndex::from_library(library, &cell.retrieval)?;
        let estimators = library
            .objects
            .iter()
            .map(|_| ObjectEstimator::new(&cell.estimation))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| ExecError::Config(e.to_string()))?;
        let envelopes = library
            .objects
            .iter()
            .map(|_| ObstacleEnvelope::new(cell.planning.envelope_params()))
            .collect();
        let planner =
            Planner::new(&cell.planning, &cell.arm).map_err(|error| ExecError::Planning {
                subtask: 0,
                object: String::new(),
                error,
            })?;
        let n = library.objects.len();
        Ok(Self {
            hand_kind: cell.hand.kind,
            workspace_m: (cell.arm.workspace_min_m, cell.arm.workspace_max_m),
            planning: cell.planning.clone(),
            exec: exec.clone(),
            library,
            task,
            index,
            estimators,
            envelopes,
            planner,
            clouds: vec![None; n],
            fresh: vec![false; n],
            observed: 0,
            last_fused_s: None,
            state_watch: StateWatch::new(exec.state_timeout_s),
            t0_ns: 0,
            cycles: 0,
        })
    }

    /// The parsed task.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// Seconds since the run started; negative for an observation the feed began before
    /// it (the feed runs ahead of the runner).
    fn seconds(&self, ns: u64) -> f64 {
        (i128::from(ns) - i128::from(self.t0_ns)) as f64 * 1e-9
    }

    /// Fuse the newest observation, if there is one.
    fn absorb(&mut self, feed: &dyn Observations) -> Result<(), ExecError> {
        let Some((n, obs)) = feed.newer_than(self.observed)? else {
            return Ok(());
        };
        self.observed = n;
        self.fuse(&obs)
    }

    fn fuse(&mut self, obs: &Observation) -> Result<(), ExecError> {
        let t = self.seconds(obs.timestamp_ns);
        // A source whose clock does not advance (a replayed file, a restarted sidecar)
        // would break the filters' time order: such an observation is skipped.
        if self.last_fused_s.is_some_and(|last| t <= last) {
            return Ok(());
        }
        self.last_fused_s = Some(t);
        for (o, label) in self.library.objects.iter().enumerate() {
            let Some(cloud) = obs.clouds.get(label) else {
                continue;
            };
            let estimation = |error| ExecError::Estimation {
                label: label.clone(),
                error,
            };
            self.estimators[o]
                .update_cloud(cloud, t)
                .map_err(estimation)?;
            self.envelopes[o]
                .update(cloud, t)
                .map_err(|e| ExecError::Observation(format!("envelope of \"{label}\": {e}")))?;
            self.clouds[o] = Some(cloud.clone());
            self.fresh[o] = true;
        }
        Ok(())
    }

    fn record<W: Write + Seek>(
        &mut self,
        recorder: &mut Option<&mut RecordingWriter<W>>,
        scheduled_ns: u64,
        state: &RobotState,
        command: &Command,
    ) -> Result<(), ExecError> {
        let Some(rec) = recorder else {
            return Ok(());
        };
        let mut objects = Vec::new();
        for (o, label) in self.library.objects.iter().enumerate() {
            if let (true, Some(points)) = (self.fresh[o], &self.clouds[o]) {
                objects.push(ObjectCloud {
                    label: label.clone(),
                    points: points.clone(),
                    contact: None,
                });
            }
            self.fresh[o] = false;
        }
        // Stamped with the cycle's scheduled start: strictly increasing, and true to the
        // clock after an overrun.
        rec.write_frame(&state.frame(self.seconds(scheduled_ns).max(0.0), command, objects))?;
        Ok(())
    }

    /// Runs the task to its end (or the first error).
    pub fn run<W: Write + Seek>(
        &mut self,
        feed: &dyn Observations,
        robot: &mut dyn RobotPort,
        clock: &mut dyn Clock,
        recorder: Option<&mut RecordingWriter<W>>,
        on_event: &mut dyn FnMut(&RunEvent<'_>),
    ) -> Result<RunReport, ExecError> {
        self.t0_ns = clock.now_ns();
        let first = robot.state()?;
        let next_ns = clock.now_ns();
        let mut io = Io {
            feed,
            robot,
            clock,
            recorder,
            next_ns,
        };
        // Hold where the robot is while the estimators settle.
        let hold = Command {
            tcp: first.tcp,
            hand_rad: first.hand_rad,
            stage: 0,
        };
        let settle_start = next_ns;
        loop {
            self.cycle(&mut io, &hold)?;
            let waited = (io.clock.now_ns() - settle_start) as f64 * 1e-9;
            let all_seen = self.estimators.iter().all(|e| e.estimate().is_some());
            let all_converged = self
                .estimators
                .iter()
                .all(|e| e.estimate().is_some_and(|s| s.converged));
            if all_converged || (all_seen && waited >= self.exec.settle_timeout_s) {
                break;
            }
            if !all_seen && waited >= self.exec.observe_timeout_s {
                let missing = self
                    .library
                    .objects
                    .iter()
                    .zip(&self.estimators)
                    .find(|(_, e)| e.estimate().is_none())
                    .map(|(l, _)| l.clone())
                    .unwrap_or_default();
                return Err(ExecError::NoObservation {
                    label: missing,
                    timeout_s: self.exec.observe_timeout_s,
                });
            }
        }
        let estimates: Vec<ObjectEstimate> = self
            .estimators
            .iter()
            .filter_map(|e| e.estimate().copied())
            .collect();
        on_event(&RunEvent::Settled {
            estimates: &estimates,
            waited_s: (io.clock.now_ns() - settle_start) as f64 * 1e-9,
        });
        let retrieval = self.retrieve()?;
        let demo = &self.library.demonstrations[retrieval.demo];
        on_event(&RunEvent::Retrieved {
            retrieval: &retrieval,
            demo_name: &demo.name,
        });
        let mut selectors = Vec::with_capacity(estimates.len());
        for (o, est) in estimates.iter().enumerate() {
            let mut s = YawSelector::new();
            s.set_retrieval(RetrievalYaw {
                yaw_rad: retrieval.object_yaw_rad[o],
                task_yaw_rad: est.task_yaw_rad,
                observable: est.observable,
            })
            .map_err(|error| ExecError::Estimation {
                label: self.library.objects[o].clone(),
                error,
            })?;
            selectors.push(s);
        }
        let mut reports = Vec::new();
        for k in 0..self.task.subtasks.len() {
            let skill = skill_for(&demo.skills, &self.task, k)?.clone();
            let mut report = self.align(k, &skill, &mut selectors, &mut io, on_event)?;
            on_event(&RunEvent::Converged(&report));
            if self.exec.replay {
                let steps = (self.exec.interpolation_s * self.exec.rate_hz).round() as usize;
                let from = (report.converged_tcp, keyframe_hand(&skill)?);
                let commands = playback(&skill, &report.frame, &from, steps, k as u32 + 1)?;
                let (inside, stop) =
                    followable(&commands, &self.workspace_m, &report.converged_joints_rad);
                for c in &commands[..inside] {
                    self.cycle(&mut io, c)?;
                }
                report.executed_commands = inside;
                report.skipped_commands = commands.len() - inside;
                report.replay_stop = stop;
                on_event(&RunEvent::Executed {
                    subtask: k,
                    commands: inside,
                    skipped: commands.len() - inside,
                    stop,
                });
            }
            reports.push(report);
        }
        Ok(RunReport {
            demo_name: demo.name.clone(),
            retrieval,
            subtasks: reports,
            cycles: self.cycles,
            observations: self.observed,
        })
    }

    /// One paced cycle that sends `command`: wait for the period, fuse the newest
    /// observation, read the state, send, record. Returns the state read.
    fn cycle<W: Write + Seek>(
        &mut self,
        io: &mut Io<'_, W>,
        command: &Command,
    ) -> Result<RobotState, ExecError> {
        self.pace(io)?;
        let state = self.read_state(io)?;
        io.robot.send(command)?;
        self.finish_cycle(io, &state, command)?;
        Ok(state)
    }

    /// The robot's state, refused when the controller's clock has not moved for
    /// `state_timeout_s` (a controller that stopped publishing).
    fn read_state<W: Write + Seek>(&mut self, io: &mut Io<'_, W>) -> Result<RobotState, ExecError> {
        let state = io.robot.state()?;
        self.state_watch.check(&state, io.clock.now_ns())?;
        Ok(state)
    }

    /// The first half of a cycle: wait for its start, fuse the newest observation.
    fn pace<W: Write + Seek>(&mut self, io: &mut Io<'_, W>) -> Result<(), ExecError> {
        let period = self.exec.period_ns();
        io.next_ns += period;
        // After an overrun of more than a period (a slow machine) the schedule restarts
        // from now instead of running the missed cycles back to back; a shorter overrun
        // is caught up by the next cycle starting at once.
        let now = io.clock.now_ns();
        if io.next_ns + period < now {
            io.next_ns = now;
        }
        io.clock.sleep_until(io.next_ns);
        self.absorb(io.feed)
    }

    /// The last half: record the cycle.
    fn finish_cycle<W: Write + Seek>(
        &mut self,
        io: &mut Io<'_, W>,
        state: &RobotState,
        command: &Command,
    ) -> Result<(), ExecError> {
        self.record(&mut io.recorder, io.next_ns, state, command)?;
        self.cycles += 1;
        Ok(())
    }

    fn retrieve(&self) -> Result<Retrieval, ExecError> {
        let mut observed = Vec::with_capacity(self.clouds.len());
        for (label, cloud) in self.library.objects.iter().zip(&self.clouds) {
            let points = cloud.as_deref().ok_or_else(|| ExecError::NoObservation {
                label: label.clone(),
                timeout_s: self.exec.observe_timeout_s,
            })?;
            observed.push(ObservedCloud { label, points });
        }
        Ok(self.index.retrieve(&observed, &YawMode::Auto)?)
    }
}

/// The skill of subtask `k` in a demonstration: the `n`-th skill on that object, where
/// `n` counts the earlier subtasks on the same object.
fn skill_for<'s>(skills: &'s [Skill], task: &Task, k: usize) -> Result<&'s Skill, ExecError> {
    let object = &task.subtasks[k].object;
    let nth = task.subtasks[..k]
        .iter()
        .filter(|s| s.object == *object)
        .count();
    skills
        .iter()
        .filter(|s| s.object == *object)
        .nth(nth)
        .ok_or_else(|| ExecError::Library {
            task: task.key(),
            reason: format!("the demonstration has no skill for subtask {k} on \"{object}\""),
        })
}

/// Hand targets while aligning: the keyframe step's (the demonstration's hand at first
/// contact, which still holds the earlier subtasks' objects).
fn keyframe_hand(skill: &Skill) -> Result<[f64; HAND_JOINTS], ExecError> {
    Ok(skill.steps[keyframe_step(skill)?].hand_targets_rad)
}

mod align;
