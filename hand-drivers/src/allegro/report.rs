//! What the Allegro driver reports: the state at each complete position set, latched
//! faults, what a session start and a query found, and its counters.

use super::joints::JOINT_COUNT;
use super::protocol::HandInfo;

/// The hand's state at the last complete position set.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AllegroState {
    /// Joint angles (rad).
    pub position_rad: [f64; JOINT_COUNT],
    /// Filtered joint velocities (rad/s).
    pub velocity_rad_s: [f64; JOINT_COUNT],
    /// PWM sent in reply to this set.
    pub command_pwm: [i16; JOINT_COUNT],
    /// When the set was completed (driver clock, ns).
    pub timestamp_ns: u64,
}

/// A latched fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AllegroFault {
    /// The position stream stopped.
    Watchdog,
}

/// What a session start found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionInfo {
    /// Hand-info reply (None if not required and not answered).
    pub hand_info: Option<HandInfo>,
    /// Serial characters (the full serial is "SAH040" + these).
    pub serial: Option<[u8; 8]>,
    /// First state after SYSTEM_ON.
    pub state: AllegroState,
}

/// What [`AllegroDriver::query`](super::AllegroDriver::query) found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandQuery {
    /// Hand information.
    pub hand_info: HandInfo,
    /// Serial characters ("SAH040" + these).
    pub serial: [u8; 8],
    /// Joint angles (rad).
    pub position_rad: [f64; JOINT_COUNT],
    /// Joint temperatures (deg C).
    pub temperature_c: [u8; JOINT_COUNT],
}

/// Counters since the driver was created.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AllegroCounters {
    /// Complete position sets received.
    pub position_sets: u64,
    /// Torque frames sent.
    pub torque_frames: u64,
    /// Frames the transmit queue refused (the next set retries).
    pub transmit_refused: u64,
    /// Frames that did not decode.
    pub decode_errors: u64,
    /// Finger frames seen twice before their set completed.
    pub repeated_frames: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
}
