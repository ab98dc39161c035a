//! Robot models and kinematics: URDF loading (urdf-rs) with STL/OBJ meshes, a compiled
//! kinematic tree with allocation-free forward kinematics and geometric Jacobians, the
//! project's own Allegro / LEAP / xArm 7 models, and the hand point cloud.
//!
//! Units: metres and radians. Frames: URDF link frames; poses are in the model's root link
//! frame (hand palm, or the arm's base).

// Geometry code indexes several per-axis arrays with one axis index (`for a in 0..3`).
#![allow(clippy::needless_range_loop)]

pub mod error;
pub mod hand_cloud;
pub mod mesh;
pub mod model;
pub mod models;
pub mod transform;
pub mod tree;
mod urdf_numbers;

pub use error::KinematicsError;
pub use hand_cloud::{GeometrySet, HandPointCloud};
pub use model::RobotModel;
pub use transform::Transform;
pub use tree::KinematicTree;
