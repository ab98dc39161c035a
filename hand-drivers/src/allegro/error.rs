//! The Allegro driver's typed failures, generic over the CAN transport's error.

use super::config::{ConfigError, SafeAction};

/// An Allegro driver failure.
#[derive(Debug, thiserror::Error)]
pub enum AllegroError<E: core::fmt::Debug> {
    /// The configuration is invalid.
    #[error("Allegro configuration: {0}")]
    Config(ConfigError),
    /// The CAN transport failed.
    #[error("Allegro {step}: CAN bus error {error:?}")]
    Bus {
        /// What the driver was doing.
        step: &'static str,
        /// The transport's error.
        error: E,
    },
    /// A reply did not arrive in time during session start.
    #[error(
        "Allegro {what}: no reply within {timeout_ms} ms (is the hand powered and on this bus? can this transport send remote frames?)"
    )]
    NoReply {
        /// What was awaited.
        what: &'static str,
        /// How long we waited (ms).
        timeout_ms: u64,
    },
    /// The position stream stopped: the watchdog tripped and the safe action is applied.
    #[error(
        "Allegro watchdog: no complete position set for {silent_ms} ms ({periods} periods); applying safe action {action:?}"
    )]
    Watchdog {
        /// Time since the last complete set (ms).
        silent_ms: u64,
        /// The configured threshold in periods.
        periods: u32,
        /// The safe action now applied.
        action: SafeAction,
    },
    /// A target is NaN or infinite.
    #[error("Allegro target for joint {joint} is not finite")]
    NonFiniteTarget {
        /// Joint index.
        joint: usize,
    },
}
