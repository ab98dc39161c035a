//! Errors of the cloud filters and the denoising pipeline.

/// A filter or pipeline stage refused its input.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FilterError {
    /// A parameter is out of its valid range.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// Parameter name, with its unit.
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A point has a NaN or infinite coordinate (only the crop drops such points).
    #[error("point {index} has a non-finite coordinate")]
    NonFinitePoint {
        /// Index of the point in the stage's input.
        index: usize,
    },
    /// A point has a coordinate so large that squared distances would overflow (a
    /// corrupt file, most likely: no cloud of a robot cell is within a factor 1e140 of it).
    #[error(
        "point {index} has coordinate {value:e} m, beyond ±{limit_m:e} m where squared distances overflow"
    )]
    CoordinateOutOfRange {
        /// Index of the point in the stage's input.
        index: usize,
        /// The coordinate (metres).
        value: f64,
        /// The largest magnitude accepted (metres).
        limit_m: f64,
    },
    /// The cloud has more points than the 32-bit indices used inside the filters.
    #[error("cloud has {n} points; at most 4294967295 are supported")]
    TooManyPoints {
        /// Number of points given.
        n: usize,
    },
    /// Farthest point sampling was asked for more points than the cloud has.
    #[error("cannot sample {requested} points from a cloud of {available}")]
    NotEnoughPoints {
        /// Points requested.
        requested: usize,
        /// Points in the cloud.
        available: usize,
    },
    /// The start index of farthest point sampling is not a point of the cloud.
    #[error("start index {index} is out of range for a cloud of {len} points")]
    StartIndexOutOfRange {
        /// Index given.
        index: usize,
        /// Points in the cloud.
        len: usize,
    },
    /// A pipeline stage left no points (the stage is named).
    #[error("no points left after {stage}")]
    Empty {
        /// The stage that removed the last point.
        stage: &'static str,
    },
}
