//! The LEAP Hand: 16 Dynamixel XC330-M288 servos on one U2D2 bus.
//!
//! * [`units`]: every conversion between device units and SI (ticks, rpm units, mA) and
//!   between motor angles and URDF joint angles (`motor = URDF + π`), in one place.
//! * [`joints`]: the joint map (motor ID = URDF joint name; the URDF tree order differs)
//!   and the URDF joint limits.
//! * [`config`]: bring-up and cycle parameters with the LEAP API's defaults.
//! * [`driver`]: bring-up, the control cycle (sync write goals, one fast sync read of
//!   current + velocity + position), fault reporting and motor recovery;
//! * [`error`]: the driver's typed failures; [`report`]: what it measures and counts.
//!
//! # Frames and units
//!
//! Joint vectors are indexed by URDF joint name: entry `k` is the joint named `"k"` in
//! the LEAP URDF, driven by motor ID `k`. Angles are URDF radians (0 = flat hand, the
//! "sim zero"); the driver adds π on the way to the motors. Velocities are rad/s,
//! currents amperes.

pub mod config;
pub mod driver;
pub mod error;
pub mod joints;
pub mod report;
pub mod units;

pub use config::LeapConfig;
pub use driver::LeapDriver;
pub use error::LeapError;
pub use joints::{JOINT_COUNT, MotorSet};
pub use report::{BringUpReport, HardwareFaults, LeapState, MotorCounters};
