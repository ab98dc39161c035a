//! Offline skill decomposition (DESIGN.md step 2) and the skill library.
//!
//! | module | what it is |
//! |---|---|
//! | [`config`] | `[skills]`: contact threshold and window, approach frames, hand cloud |
//! | [`segment`](mod@segment) | per-frame contact signal (hand cloud by FK, CordViP map) and keyframes |
//! | [`build`] | segments, canonical frames and skills; demonstrations into a library |
//! | [`library`](mod@library) | the library: demonstrations, canonical objects, skills (10 Hz steps) |
//! | [`file`](mod@file) | the versioned, checksummed library file (`docs/skill-library.md`) |

pub mod build;
pub mod config;
pub mod file;
pub mod library;
mod manifest;
pub mod segment;

pub use build::{BuildConfig, Segmentation, demonstration, library, segment};
pub use config::SkillsConfig;
pub use file::{FormatError, LibraryFileError, read_library, write_library};
pub use library::{CanonicalObject, Demonstration, Library, LibraryError, Pose, Skill, SkillStep};

/// A recording could not be segmented into skills. Every variant names the recording.
#[derive(Debug, thiserror::Error)]
pub enum SegmentError {
    /// No recordings were given.
    #[error("no recordings to build a library from")]
    NoRecordings,
    /// The recording has no task message (not a dexmulti recording, or cut before it).
    #[error(
        "recording {recording}: no task (not a dexmulti recording, or cut off before its task)"
    )]
    NoTask {
        /// Recording.
        recording: String,
    },
    /// The recording's hand has no model.
    #[error("recording {recording}: unknown hand {hand:?} (expected allegro or leap)")]
    UnknownHand {
        /// Recording.
        recording: String,
        /// Hand named by the task.
        hand: String,
    },
    /// An object never gets sustained contact.
    #[error(
        "recording {recording}: object {object:?} never gets sustained contact (signal >= \
         {threshold} for {window} frames); its highest signal is {highest:.3} at frame {highest_frame}"
    )]
    NoContact {
        /// Recording.
        recording: String,
        /// Object label.
        object: String,
        /// Contact threshold.
        threshold: f64,
        /// Window (frames).
        window: usize,
        /// Highest signal evaluated.
        highest: f64,
        /// Its frame.
        highest_frame: usize,
    },
    /// Contacts in an order that contradicts the instruction.
    #[error(
        "recording {recording}: object {object:?} first gets contact at frame {keyframe}, not \
         after {previous:?} (frame {previous_keyframe}), but the instruction lists {previous:?} first"
    )]
    Order {
        /// Recording.
        recording: String,
        /// The object out of order.
        object: String,
        /// Its keyframe.
        keyframe: usize,
        /// The object listed before it.
        previous: String,
        /// That object's keyframe.
        previous_keyframe: usize,
    },
    /// A frame lacks the robot state segmentation needs.
    #[error("recording {recording}: frame {frame} has no {what}")]
    MissingState {
        /// Recording.
        recording: String,
        /// Frame.
        frame: usize,
        /// What is missing.
        what: &'static str,
    },
    /// An object has no cloud at its keyframe.
    #[error("recording {recording}: object {object:?} has no cloud at its keyframe {frame}")]
    MissingCloud {
        /// Recording.
        recording: String,
        /// Object.
        object: String,
        /// Frame.
        frame: usize,
    },
    /// The contact map refused a cloud.
    #[error("recording {recording}: contact map of {object:?} at frame {frame}: {source}")]
    Contact {
        /// Recording.
        recording: String,
        /// Object.
        object: String,
        /// Frame.
        frame: usize,
        /// The filter's error.
        source: crate::perception::FilterError,
    },
    /// The canonical frame could not be computed.
    #[error("recording {recording}: canonical frame of {object:?}: {source}")]
    Canonical {
        /// Recording.
        recording: String,
        /// Object.
        object: String,
        /// The error.
        source: crate::canonical::CanonicalError,
    },
    /// The hand model failed.
    #[error("recording {recording}: hand model: {source}")]
    Kinematics {
        /// Recording.
        recording: String,
        /// The error.
        source: crate::kinematics::KinematicsError,
    },
    /// Recordings of different tasks.
    #[error("recording {recording}: task {got}, the library's is {expected}")]
    TaskMismatch {
        /// Recording.
        recording: String,
        /// The first recording's task.
        expected: String,
        /// This one's.
        got: String,
    },
    /// The result breaks a library invariant.
    #[error(transparent)]
    Library {
        /// The error.
        #[from]
        source: LibraryError,
    },
}
