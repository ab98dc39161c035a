//! Retrieval (DESIGN.md step 4): which demonstration of the skill library best matches the
//! objects in front of the robot, and under which yaw.
//!
//! # Definition
//!
//! Each observed cloud `P_o` (one per task object) is centred on its centroid. For a yaw
//! hypothesis θ it is compared as `R_z(−θ)·P_o` with the demonstration's canonical cloud
//! `C_{d,o}` by the Chamfer distance of [`chamfer`]: the sum over both directions of the
//! mean squared nearest-neighbour distance (m²). The score of demonstration `d` is the sum
//! over the task's objects, and
//!
//! ```text
//! i*, θ* = argmin_{d, θ}  Σ_o CD(R_z(−θ_o)·P_o, C_{d,o})
//! ```
//!
//! θ is therefore the object's yaw relative to the demonstration's canonical frame: the
//! world pose of a canonical point is `c_o + R_z(θ_o)·p_canon`, which is what alignment
//! needs. (The anchor script `perception_anchor.py` indexes the opposite rotation, the one
//! applied to the observation, `R_z(+φ_k)·P_obs`: its "k = 9, 45°" is θ* = −45° here.)
//!
//! Which θ are tried is the [`YawMode`]: for an object whose yaw is unobservable, the
//! discrete set Θ = {2πk/K} (`K = [retrieval] yaw_hypotheses`, default 72); for an
//! observable one, the PCA yaw difference and the same plus π (the Chamfer distance
//! decides the axis sign; only the first when `trust_pca_sign` is set and the sign rule
//! of [`crate::canonical`] fixed both clouds' axes). Yaws are
//! either one per object ([`YawMode::PerObject`], [`YawMode::Auto`]: the method) or one
//! shared by all objects ([`YawMode::Shared`]: the anchor benchmark's objective).
//!
//! # Search
//!
//! Cylindrical distance fields ([`field`]) give an estimate of every candidate's score in
//! a few slice additions per point; the best candidates are re-scored with the exact
//! Chamfer distance (grid nearest neighbours, [`nn`]) and the exact best is returned. The
//! answer equals brute force whenever the exact best is among the re-scored candidates;
//! the benchmark and the tests compare both. [`RetrievalIndex::retrieve_exhaustive`]
//! scores every candidate exactly.

pub mod chamfer;
pub mod config;
pub mod field;
mod index;
pub mod nn;
mod search;

pub use config::RetrievalConfig;
pub use index::RetrievalIndex;

use crate::canonical::Point3;

/// Which yaws to try for one object (or for all, in shared mode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YawSet {
    /// The discrete set Θ = {2πk/K}, K from the configuration.
    Grid,
    /// One hypothesis (rad), e.g. the estimator's yaw in the canonical frame.
    Fixed {
        /// θ (rad).
        yaw_rad: f64,
    },
    /// The PCA yaw of the observed cloud minus that of the canonical cloud (and the same
    /// plus π when either sign was not fixed by the skewness rule).
    Pca,
}

/// How yaw hypotheses are formed.
#[derive(Debug, Clone, PartialEq)]
pub enum YawMode {
    /// Per object: [`YawSet::Pca`] when the observed cloud's anisotropy is at least
    /// `yaw_observable_anisotropy`, otherwise [`YawSet::Grid`].
    Auto,
    /// One set per object, in the library's object order.
    PerObject(Vec<YawSet>),
    /// One θ for all objects (with `Pca`, from the most anisotropic observed object).
    Shared(YawSet),
}

/// An observed object cloud (metres; any frame whose z axis is the base's).
#[derive(Debug, Clone, Copy)]
pub struct ObservedCloud<'a> {
    /// Object label, as in the library.
    pub label: &'a str,
    /// Points.
    pub points: &'a [Point3],
}

/// A demonstration's best score.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoScore {
    /// Summed Chamfer distance (m²): exact when `exact`, else the distance-field estimate
    /// (within about 1-2 % for close matches, lower for poor ones whose distances are capped
    /// at `field_cap_m`).
    pub score_m2: f64,
    /// Whether `score_m2` is the exact Chamfer distance of the best re-scored hypothesis.
    pub exact: bool,
    /// The yaw of each object (rad, (−π, π]).
    pub object_yaw_rad: Vec<f64>,
}

/// The result of a retrieval.
#[derive(Debug, Clone, PartialEq)]
pub struct Retrieval {
    /// Index i* of the best demonstration.
    pub demo: usize,
    /// θ* of the first object (in shared mode, the shared θ*), rad in (−π, π].
    pub yaw_rad: f64,
    /// θ* of each object, in the library's object order (rad, (−π, π]).
    pub object_yaw_rad: Vec<f64>,
    /// Exact summed Chamfer distance of i* at θ* (m²).
    pub score: f64,
    /// The best other demonstration with an exact score.
    pub runner_up: Option<usize>,
    /// Its score minus `score` (m², ≥ 0); infinite without a runner-up.
    pub runner_up_margin: f64,
    /// Every demonstration's best score, by index.
    pub scores: Vec<DemoScore>,
    /// (demonstration, yaw) hypotheses estimated (per object in per-object mode).
    pub hypotheses: usize,
    /// Exact Chamfer distances computed.
    pub exact_evaluations: usize,
    /// Centroid of each observed cloud (m, its input frame), library object order.
    pub centroids: Vec<Point3>,
    /// Anisotropy of each observed cloud's footprint.
    pub observed_anisotropy: Vec<f64>,
    /// Where the time went.
    pub timing: SearchTiming,
}

/// Wall-clock time of the phases of a search (s).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SearchTiming {
    /// Centring the observed clouds and building their grids and fields.
    pub prepare_s: f64,
    /// Distance-field estimates of every candidate.
    pub estimate_s: f64,
    /// Exact Chamfer distances of the re-scored candidates.
    pub exact_s: f64,
}

/// Why a retrieval could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RetrievalError {
    /// The retrieval parameters are invalid.
    #[error("invalid retrieval parameters: {0}")]
    Config(String),
    /// The library has no objects.
    #[error("the library has no objects")]
    NoObjects,
    /// The library has no demonstrations.
    #[error("the library has no demonstrations")]
    NoDemonstrations,
    /// A demonstration has the wrong number of object clouds.
    #[error("demonstration {demo} has {got} object clouds, the library has {expected} objects")]
    ObjectCount {
        /// Demonstration index.
        demo: usize,
        /// Objects of the library.
        expected: usize,
        /// Clouds given.
        got: usize,
    },
    /// A cloud has no points.
    #[error("the {what} is empty")]
    EmptyCloud {
        /// Which cloud.
        what: String,
    },
    /// A cloud has a NaN or infinite coordinate.
    #[error("point {index} of the {what} is not finite")]
    NonFinite {
        /// Which cloud.
        what: String,
        /// First bad point.
        index: usize,
    },
    /// A cloud has a point farther from its centroid than the configuration allows.
    #[error(
        "point {index} of the {what} is {distance_m:.3e} m from the cloud's centroid; retrieval takes object clouds within retrieval.max_cloud_radius_m = {limit_m} m (denoise it first: dexmulti cloud denoise)"
    )]
    CloudTooLarge {
        /// Which cloud.
        what: String,
        /// The farthest point.
        index: usize,
        /// Its distance from the centroid (m).
        distance_m: f64,
        /// `max_cloud_radius_m`.
        limit_m: f64,
    },
    /// A cloud whose canonical frame cannot be computed (a coordinate so large that its
    /// square overflows).
    #[error("the {what}: {error}")]
    Cloud {
        /// Which cloud.
        what: String,
        /// Why.
        error: crate::canonical::CanonicalError,
    },
    /// An observed cloud's label is not an object of the library.
    #[error("object {label:?} is not in the library (objects: {known:?})")]
    UnknownObject {
        /// The label given.
        label: String,
        /// The library's labels.
        known: Vec<String>,
    },
    /// A library object has no observed cloud.
    #[error("no observed cloud for object {label:?}")]
    MissingObject {
        /// The label.
        label: String,
    },
    /// Two observed clouds have the same label.
    #[error("two observed clouds for object {label:?}")]
    DuplicateObject {
        /// The label.
        label: String,
    },
    /// A per-object yaw mode with the wrong number of sets.
    #[error("{got} yaw sets for {expected} objects")]
    YawSetCount {
        /// Objects of the library.
        expected: usize,
        /// Sets given.
        got: usize,
    },
}
