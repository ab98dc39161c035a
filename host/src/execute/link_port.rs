//! The robot behind `dexmulti-rt`: setpoints out and states in over its shared-memory host
//! link (rt-controller's `HostLink`).
//!
//! A state is an error when the controller has latched a fault or an e-stop, or rejected a
//! setpoint since the last state (its reason is named): the runner stops rather than
//! keep streaming into a controller that is not following.

use std::path::Path;
use std::time::Duration;

use rt_controller::messages::{
    Pose as RtPose, RtState, Setpoint, mode, reject_reason, setpoint_flags,
};
use rt_controller::runtime::host_link::HostLink;
use rt_controller::runtime::rt_thread::monotonic_ns;
use rt_controller::runtime::shm::LinkError;

use super::ExecError;
use super::ports::{Command, RobotPort, RobotState};
use crate::skills::library::Pose;

/// The robot behind a `dexmulti-rt` host link.
#[derive(Debug)]
pub struct HostLinkPort {
    link: HostLink,
    seq: u64,
    newest: Option<RtState>,
    rejected: u64,
}

/// The controller's pose type from a library pose (same fields, same units).
pub fn to_rt_pose(p: &Pose) -> RtPose {
    RtPose {
        position_m: p.position_m,
        orientation_wxyz: p.orientation_wxyz,
    }
}

/// A library pose from the controller's.
pub fn from_rt_pose(p: &RtPose) -> Pose {
    Pose {
        position_m: p.position_m,
        orientation_wxyz: p.orientation_wxyz,
    }
}

impl HostLinkPort {
    /// Attach to the link at `path`, waiting up to `wait` for `dexmulti-rt` to create it
    /// and to publish a first state.
    pub fn attach(path: &Path, wait: Duration) -> Result<Self, ExecError> {
        let give_up = monotonic_ns() + wait.as_nanos() as u64;
        let link = loop {
            match HostLink::attach(path) {
                Ok(link) => break link,
                Err(LinkError::Missing { .. }) if monotonic_ns() < give_up => {
                    std::thread::sleep(Duration::from_millis(20));
                }
                Err(e) => {
                    return Err(ExecError::Robot(format!(
                        "attaching to dexmulti-rt at {}: {e} (is dexmulti-rt running with this cell config?)",
                        path.display()
                    )));
                }
            }
        };
        let newest = loop {
            if let Some(s) = link
                .newest_state()
                .map_err(|e| ExecError::Robot(e.to_string()))?
            {
                break s;
            }
            if monotonic_ns() > give_up {
                return Err(ExecError::Robot(format!(
                    "dexmulti-rt at {} publishes no state (heartbeat {:.1} s old)",
                    path.display(),
                    link.rt_heartbeat_age_ns() as f64 * 1e-9
                )));
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        Ok(Self {
            link,
            seq: 0,
            rejected: newest.counters.rejected(),
            newest: Some(newest),
        })
    }
}

impl RobotPort for HostLinkPort {
    fn state(&mut self) -> Result<RobotState, ExecError> {
        if let Some(s) = self
            .link
            .newest_state()
            .map_err(|e| ExecError::Robot(e.to_string()))?
        {
            self.newest = Some(s);
        }
        let s = self
            .newest
            .ok_or_else(|| ExecError::Robot("no state from dexmulti-rt".into()))?;
        match s.mode {
            mode::ESTOP => return Err(ExecError::Robot("e-stop engaged".into())),
            mode::FAULT => {
                return Err(ExecError::Robot(format!(
                    "the controller is in its safe state (fault bits {:#x})",
                    s.faults
                )));
            }
            mode::STOPPING => return Err(ExecError::Robot("dexmulti-rt is stopping".into())),
            _ => {}
        }
        let now_rejected = s.counters.rejected();
        if now_rejected > self.rejected {
            self.rejected = now_rejected;
            return Err(ExecError::Robot(format!(
                "dexmulti-rt rejected a setpoint: {} (see `[rt] out_of_range` and `[arm]`'s workspace box)",
                reject_reason::name(s.last_reject_reason)
            )));
        }
        Ok(RobotState {
            time_ns: s.rt_time_ns,
            arm_joints_rad: s.arm_joints_rad,
            tcp: from_rt_pose(&s.tcp_measured),
            hand_rad: s.hand_position_rad,
        })
    }

    fn send(&mut self, command: &Command) -> Result<(), ExecError> {
        self.seq += 1;
        let setpoint = Setpoint {
            seq: self.seq,
            host_time_ns: monotonic_ns(),
            tcp: to_rt_pose(&command.tcp),
            hand_rad: command.hand_rad,
            stage: command.stage,
            flags: setpoint_flags::ARM | setpoint_flags::HAND,
        };
        self.link.send(setpoint).map_err(|_| {
            ExecError::Robot(
                "the setpoint ring is full: dexmulti-rt is not consuming setpoints".into(),
            )
        })
    }
}
