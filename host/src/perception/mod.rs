//! Host perception (method steps 1-2): RGB-D views to object-centric clouds in the robot
//! base frame, the denoising pipeline, and the CordViP contact map.
//!
//! Units and frames: every point is metres; clouds from cameras are in the robot base frame
//! (z up). Each filter documents its exact, Open3D-compatible semantics in its module, and
//! every filter keeps the input order of the points it keeps.
//!
//! Bad points: the filters, FPS and the contact map refuse a cloud with a NaN or infinite
//! coordinate ([`FilterError::NonFinitePoint`]) or one beyond ±1e150 m, where squared
//! distances overflow ([`FilterError::CoordinateOutOfRange`]); both name the first such
//! point. The workspace crop drops non-finite points instead, as it drops any outside its
//! box (whose bounds are finite), so the pipeline's later stages see neither kind.

// Geometry code indexes several per-axis arrays with one axis index (`for a in 0..3`);
// iterator chains over three zipped arrays say the same thing less clearly.
#![allow(clippy::needless_range_loop)]

pub mod backproject;
mod bounds;
pub mod bvh;
pub mod camera;
pub mod config;
pub mod contact;
mod count_bounds;
pub mod crop;
pub mod dbscan;
pub mod error;
pub mod fps;
pub mod frame_stream;
mod grid;
pub mod io;
mod knn;
mod morton;
pub mod pipeline;
pub mod protocol;
mod radius;
mod radix;
pub mod render;
pub mod render_noise;
pub mod render_shapes;
pub mod ror;
pub mod sor;
pub mod stats;

/// A point (metres).
pub type Point3 = [f64; 3];

pub(crate) use bounds::{MAX_ABS_COORDINATE_M, first_out_of_range};
pub use config::PerceptionConfig;
pub use error::FilterError;
pub use pipeline::{DenoisePipeline, PipelineOutput};
