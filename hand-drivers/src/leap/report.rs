//! What the LEAP driver reports: the measured joint state (SI units), per-motor error
//! counters, latched hardware faults and the result of bring-up.

use core::fmt;

use super::driver::MOTOR_IDS;
use super::joints::{JOINT_COUNT, MotorSet};
use crate::dynamixel::HardwareErrorStatus;
use crate::dynamixel::instructions::ping::PingReply;

/// Measured joint state, URDF joint order, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LeapState {
    /// Joint angles (URDF rad).
    pub position_rad: [f64; JOINT_COUNT],
    /// Joint velocities (rad/s).
    pub velocity_rad_s: [f64; JOINT_COUNT],
    /// Motor currents (A).
    pub current_a: [f64; JOINT_COUNT],
}

/// Error counts of one motor since the driver was created.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MotorCounters {
    /// Unicast transactions that timed out.
    pub timeouts: u32,
    /// Replies with a CRC mismatch.
    pub crc_errors: u32,
    /// Replies with an error number in the status byte.
    pub status_errors: u32,
    /// Replies with the alert bit.
    pub alerts: u32,
    /// Last Hardware Error Status read.
    pub hardware_error: HardwareErrorStatus,
}

/// Latched hardware faults, per motor in joint order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HardwareFaults(pub [HardwareErrorStatus; JOINT_COUNT]);

impl HardwareFaults {
    /// Motors with a latched fault.
    pub fn motors(&self) -> MotorSet {
        MOTOR_IDS
            .iter()
            .zip(&self.0)
            .filter(|(_, s)| !s.is_clear())
            .map(|(&id, _)| id)
            .collect()
    }
}

impl fmt::Display for HardwareFaults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for (id, status) in MOTOR_IDS.iter().zip(&self.0).filter(|(_, s)| !s.is_clear()) {
            if !first {
                write!(f, "; ")?;
            }
            write!(f, "motor {id}: {status}")?;
            first = false;
        }
        Ok(())
    }
}

/// What bring-up found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BringUpReport {
    /// Ping replies in joint order.
    pub motors: [PingReply; JOINT_COUNT],
    /// State right after torque was enabled.
    pub state: LeapState,
}
