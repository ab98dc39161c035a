//! The calibration crate's errors: what was wrong, with the sample or file it was in.

use std::path::PathBuf;

/// Everything the calibration solvers and files can refuse.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// A pose that is not a rigid transform (NaN, out of range, not a unit quaternion,
    /// not a rotation matrix).
    #[error("{what}: {reason}")]
    BadPose {
        /// Which pose, e.g. "sample 3 marker_in_camera".
        what: String,
        /// Why it was refused.
        reason: String,
    },
    /// Fewer samples than the solver needs.
    #[error("{what}: {needed} needed, got {got}")]
    TooFew {
        /// What was counted.
        what: &'static str,
        /// The least the solver can work with.
        needed: usize,
        /// How many there were.
        got: usize,
    },
    /// More samples than the solver takes.
    #[error("{what}: at most {limit}, got {got}")]
    TooMany {
        /// What was counted.
        what: &'static str,
        /// The most the solver takes.
        limit: usize,
        /// How many there were.
        got: usize,
    },
    /// A camera serial the extrinsics file cannot hold.
    #[error("camera serial {serial:?}: {reason}")]
    BadSerial {
        /// The serial as given.
        serial: String,
        /// Why it was refused.
        reason: String,
    },
    /// Samples that do not determine the answer (points on a line, rotations about one
    /// axis only, ...).
    #[error("degenerate samples: {0}")]
    Degenerate(String),
    /// Samples that contradict each other or the setup (a marker that turns by another
    /// angle than the flange, ...).
    #[error("inconsistent samples: {0}")]
    Inconsistent(String),
    /// A result whose residuals exceed the caller's limit (nothing was written).
    #[error("residuals too large: {0}")]
    Residuals(String),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A file that is not what it should be (syntax, missing or unknown fields, shapes).
    #[error("{path}: {reason}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the place when known.
        reason: String,
    },
}
