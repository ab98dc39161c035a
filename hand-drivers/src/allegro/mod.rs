//! The Allegro Hand v4: 16 joints, torque-controlled over CAN at 1 Mbit/s.
//!
//! * [`protocol`]: every v4 message with the wire-ID rule, encode and decode;
//! * [`units`]: counts ↔ rad, normalised torque ↔ PWM, per-joint PWM clamps (the only
//!   place these conversions live);
//! * [`joints`]: joint order, names, URDF limits, home pose;
//! * [`config`]: gains, limits, watchdog and safe action, with the official defaults;
//! * [`pd`]: the velocity-saturated PD law the PC runs at the stream rate;
//! * [`assembler`]: four finger frames → one joint set;
//! * [`driver`]: session start/stop, the control loop, the watchdog;
//! * [`error`]: the driver's typed failures; [`report`]: its state, faults and counters.
//!
//! Frames: joint index = 4 × finger + joint, fingers in CAN order index, middle, ring,
//! thumb. Angles in rad, commands in PWM duty counts (±1200 full scale).

pub mod assembler;
pub mod config;
pub mod driver;
pub mod error;
pub mod joints;
pub mod pd;
pub mod protocol;
pub mod report;
pub mod units;

pub use config::{AllegroConfig, SafeAction};
pub use driver::AllegroDriver;
pub use error::AllegroError;
pub use protocol::{Finger, HandInfo, Message};
pub use report::{AllegroCounters, AllegroFault, AllegroState, HandQuery, SessionInfo};
