//! The LEAP driver's typed failures, generic over the serial port's error.

use super::config::ConfigError;
use super::joints::MotorSet;
use super::report::HardwareFaults;
use crate::dynamixel::TransferError;

/// A LEAP driver failure.
#[derive(Debug, thiserror::Error)]
pub enum LeapError<E> {
    /// The configuration is invalid.
    #[error("LEAP configuration: {0}")]
    Config(ConfigError),
    /// Motors did not answer a ping.
    #[error("LEAP motors not answering: {missing} (check power, cabling, IDs and baud rate)")]
    MissingMotors {
        /// IDs that did not answer.
        missing: MotorSet,
    },
    /// Motors have latched hardware errors (their torque is off until rebooted).
    #[error("LEAP hardware errors: {0} (reboot the motors to clear)")]
    HardwareFault(HardwareFaults),
    /// Motors did not enable torque.
    #[error("LEAP motors did not enable torque: {motors}")]
    TorqueNotEnabled {
        /// IDs with torque still off.
        motors: MotorSet,
    },
    /// A target is NaN or infinite.
    #[error("LEAP target for joint {joint} is not finite")]
    NonFiniteTarget {
        /// Joint index.
        joint: usize,
    },
    /// A bus transaction failed.
    #[error("LEAP {step}: {error}")]
    Transfer {
        /// What the driver was doing.
        step: &'static str,
        /// The transaction error.
        error: TransferError<E>,
    },
}

impl<E> LeapError<E> {
    /// Whether a retry of the same cycle may succeed (a lost or damaged reply).
    pub fn is_transient(&self) -> bool {
        matches!(self, Self::Transfer { error, .. } if error.is_transient())
    }
}

impl<E> From<ConfigError> for LeapError<E> {
    fn from(error: ConfigError) -> Self {
        Self::Config(error)
    }
}
