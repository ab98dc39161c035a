//! Import of demonstrations recorded as a directory of frames, in a layout like DexCap's
//! (`STEP1_collect_data`: one `frame_<k>/` folder per frame with images and text files):
//!
//! ```text
//! DIR/frame_<k>/            k = 0, 1, 2 ... (frame k is at (k - first k) / rate: a missing
//!                           number is a gap in time, not the next frame)
//!   pose.txt                4 x 4 homogeneous TCP pose in the robot base frame (m), 4 rows
//!   hand_joints.txt         16 hand joint angles (rad, hardware order), whitespace-separated
//!   arm_joints.txt          optional: 7 xArm joint angles (rad)
//!   objects/<label>.npy     optional: object clouds in the base frame (.npy, .ply or .pcd)
//!   color_image.jpg         optional: stored as is (camera "chest", CompressedImage jpeg)
//!   depth_image.png         optional: stored as is (camera "chest", CompressedImage png)
//! ```
//!
//! Values are checked for being plausible, not only finite: TCP positions within
//! [`MAX_POSITION_M`] of the base, joint angles within [`MAX_JOINT_RAD`], object clouds
//! non-empty with finite points, frame numbers within [`MAX_DURATION_S`] of the first.
//! The recording is written to a temporary file beside `output`, synced and renamed over
//! it once every frame is in: a failed import leaves `output` as it was (no partial
//! recording that looks complete).
//!
//! DexCap's own `pose*.txt` are tracker poses and its `*_hand_joint.txt` are glove key
//! points: retarget them to robot TCP poses and hand joints first (as DexCap's STEP2
//! does); the file formats here are the same (numbers separated by white space).

use std::path::{Path, PathBuf};

use super::model::{CameraFrame, EncodedImage, Frame, ObjectCloud, TaskInfo};
use super::{RecordingError, RecordingWriter};
use crate::kinematics::Transform;
use crate::kinematics::transform::det3;
use crate::perception::io::read_cloud;
use crate::skills::library::Pose;
use rt_controller::math::quat_normalize;

/// Largest distance of an imported TCP position from the robot base, per axis (m): an
/// xArm 7 reaches 0.7 m; anything beyond this is a unit or frame mistake.
pub const MAX_POSITION_M: f64 = 10.0;
/// Longest imported demonstration (s): frame numbers beyond this after the first are
/// refused.
pub const MAX_DURATION_S: f64 = 3600.0;
/// Largest magnitude of an imported joint angle (rad): two turns either way.
pub const MAX_JOINT_RAD: f64 = 4.0 * std::f64::consts::PI;

/// What the import writes into the recording's task.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportHeader {
    /// Task name.
    pub task: String,
    /// Instruction.
    pub instruction: String,
    /// Object labels in the instruction's order.
    pub objects: Vec<String>,
    /// Hand type.
    pub hand: String,
    /// Frame rate (Hz).
    pub rate_hz: f64,
}

/// What was imported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ImportSummary {
    /// Frames.
    pub frames: usize,
    /// Frames with at least one object cloud.
    pub with_clouds: usize,
    /// Frames with a colour image.
    pub with_color: usize,
    /// Frames with a depth image.
    pub with_depth: usize,
}

/// An import failed.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// A file or directory could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// No `frame_<k>` folders.
    #[error("{dir}: no frame_<k> folders")]
    NoFrames {
        /// The directory.
        dir: PathBuf,
    },
    /// A text file does not hold what the layout says.
    #[error("{path}: {reason}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// An object label is given twice.
    #[error(
        "object {label:?} is listed twice (at position {position}); each object needs its own label"
    )]
    DuplicateObject {
        /// The label.
        label: String,
        /// Its second position in the list (from 0).
        position: usize,
    },
    /// Writing the recording failed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
}

fn numbers(path: &Path) -> Result<Vec<f64>, ImportError> {
    let text = std::fs::read_to_string(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    text.split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| ImportError::BadFile {
                    path: path.to_path_buf(),
                    reason: format!("not a finite number: {t:?}"),
                })
        })
        .collect()
}

/// `N` joint angles (rad), each within ±[`MAX_JOINT_RAD`].
fn joints<const N: usize>(path: &Path) -> Result<[f64; N], ImportError> {
    let v = fixed::<N>(path)?;
    if let Some((j, q)) = v.iter().enumerate().find(|(_, q)| q.abs() > MAX_JOINT_RAD) {
        return Err(ImportError::BadFile {
            path: path.to_path_buf(),
            reason: format!(
                "joint {j} is {q} rad, beyond ±{MAX_JOINT_RAD:.2} rad (degrees instead of radians?)"
            ),
        });
    }
    Ok(v)
}

/// The object cloud in `path`: read, non-empty, every point finite.
fn object_cloud(path: &Path) -> Result<Vec<crate::perception::Point3>, ImportError> {
    let bad = |reason: String| ImportError::BadFile {
        path: path.to_path_buf(),
        reason,
    };
    let points = read_cloud(path).map_err(|e| bad(e.to_string()))?;
    if points.is_empty() {
        return Err(bad(
            "no points (leave the file out for a frame where the object is not seen)".into(),
        ));
    }
    if let Some(i) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(bad(format!("point {i} is not finite: {:?}", points[i])));
    }
    Ok(points)
}

fn fixed<const N: usize>(path: &Path) -> Result<[f64; N], ImportError> {
    let v = numbers(path)?;
    v.as_slice().try_into().map_err(|_| ImportError::BadFile {
        path: path.to_path_buf(),
        reason: format!("{} numbers, expected {N}", v.len()),
    })
}

/// The pose of a 4 x 4 homogeneous matrix file (row-major; the last row 0 0 0 1; the
/// upper-left block a rotation within 1e-3, whose unit quaternion is taken).
pub fn read_pose(path: &Path) -> Result<Pose, ImportError> {
    let m = fixed::<16>(path)?;
    let bad = |reason: String| ImportError::BadFile {
        path: path.to_path_buf(),
        reason,
    };
    if (m[12].abs() + m[13].abs() + m[14].abs()) > 1e-6 || (m[15] - 1.0).abs() > 1e-6 {
        return Err(bad("the last row is not 0 0 0 1".into()));
    }
    let rotation = [[m[0], m[1], m[2]], [m[4], m[5], m[6]], [m[8], m[9], m[10]]];
    // A rotation: R Rᵀ = I within 1e-3 and det +1.
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| rotation[i][k] * rotation[j][k]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            if (dot - want).abs() > 1e-3 {
                return Err(bad("the upper-left 3 x 3 block is not a rotation".into()));
            }
        }
    }
    // Orthonormal rows may still be a reflection (det −1), which no TCP pose is and which
    // has no quaternion: converting one gives some unrelated rotation.
    let det = det3(&rotation);
    if det < 0.0 {
        return Err(bad(format!(
            "the upper-left 3 x 3 block is a reflection (determinant {det:.3}), not a rotation"
        )));
    }
    let translation = [m[3], m[7], m[11]];
    if translation.iter().any(|v| v.abs() > MAX_POSITION_M) {
        return Err(bad(format!(
            "the translation {translation:?} is beyond {MAX_POSITION_M} m of the base (millimetres instead of metres?)"
        )));
    }
    let t = Transform {
        rotation,
        translation,
    };
    // Within the tolerance the rows are not exactly orthonormal (files often round to a
    // few decimals), and neither is the quaternion converted from them: normalised here,
    // it is the rotation the file means.
    let mut pose = Pose::from_transform(&t);
    pose.orientation_wxyz = quat_normalize(&pose.orientation_wxyz);
    Ok(pose)
}

fn frame_dirs(dir: &Path) -> Result<Vec<(u64, PathBuf)>, ImportError> {
    let io = |source| ImportError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let name = entry.file_name();
        let Some(k) = name
            .to_str()
            .and_then(|n| n.strip_prefix("frame_"))
            .and_then(|n| n.parse::<u64>().ok())
        else {
            continue;
        };
        if entry.path().is_dir() {
            out.push((k, entry.path()));
        }
    }
    out.sort();
    // `frame_1` and `frame_01` would be two frames at one time.
    if let Some(w) = out.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(ImportError::BadFile {
            path: w[1].1.clone(),
            reason: format!("frame number {} is also {}", w[1].0, w[0].1.display()),
        });
    }
    if out.is_empty() {
        return Err(ImportError::NoFrames {
            dir: dir.to_path_buf(),
        });
    }
    Ok(out)
}

fn read_bytes(path: &Path) -> Result<Option<Vec<u8>>, ImportError> {
    if !path.exists() {
        return Ok(None);
    }
    std::fs::read(path)
        .map(Some)
        .map_err(|source| ImportError::Io {
            path: path.to_path_buf(),
            source,
        })
}

/// One frame folder as a frame at `time_s`.
pub fn read_frame(dir: &Path, objects: &[String], time_s: f64) -> Result<Frame, ImportError> {
    let tcp = read_pose(&dir.join("pose.txt"))?;
    let hand = joints::<16>(&dir.join("hand_joints.txt"))?;
    let arm_path = dir.join("arm_joints.txt");
    let arm = if arm_path.exists() {
        Some(joints::<7>(&arm_path)?)
    } else {
        None
    };
    let mut clouds = Vec::new();
    for label in objects {
        for ext in ["npy", "ply", "pcd"] {
            let p = dir.join("objects").join(format!("{label}.{ext}"));
            if p.exists() {
                clouds.push(ObjectCloud {
                    label: label.clone(),
                    points: object_cloud(&p)?,
                    contact: None,
                });
                break;
            }
        }
    }
    let color = read_bytes(&dir.join("color_image.jpg"))?.map(|data| EncodedImage {
        format: "jpeg".into(),
        data,
    });
    let depth = read_bytes(&dir.join("depth_image.png"))?.map(|data| EncodedImage {
        format: "png".into(),
        data,
    });
    let cameras = if color.is_some() || depth.is_some() {
        vec![CameraFrame {
            name: "chest".into(),
            depth: None,
            mask: None,
            color,
            depth_compressed: depth,
        }]
    } else {
        Vec::new()
    };
    Ok(Frame {
        time_s,
        arm_joints_rad: arm,
        tcp: Some(tcp),
        hand_joints_rad: Some(hand),
        tcp_target: None,
        hand_targets_rad: None,
        objects: clouds,
        cameras,
    })
}

/// Imports `dir` into a new recording `output`.
pub fn import(
    dir: &Path,
    output: &Path,
    header: &ImportHeader,
    cell_config: Option<&str>,
) -> Result<ImportSummary, ImportError> {
    let frames = frame_dirs(dir)?;
    let task = TaskInfo {
        task: header.task.clone(),
        instruction: header.instruction.clone(),
        objects: header.objects.clone(),
        hand: header.hand.clone(),
        arm: "xarm7".into(),
        source: format!("dexcap-import {}", dir.display()),
        rate_hz: header.rate_hz,
        hand_mount_position_m: [0.0; 3],
        hand_mount_orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        start_time_ns: 0,
    };
    if let Some((i, label)) = header
        .objects
        .iter()
        .enumerate()
        .find(|(i, l)| header.objects[..*i].contains(l))
    {
        return Err(ImportError::DuplicateObject {
            label: label.clone(),
            position: i,
        });
    }
    // Beside the output (a rename within one file system), named by this process so that
    // two imports never share it.
    let mut partial = output.as_os_str().to_owned();
    partial.push(format!(".{}.partial", std::process::id()));
    let partial = PathBuf::from(partial);
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ImportError::Io { path, source }
    };
    let written = write_frames(&frames, &partial, &task, header, cell_config).and_then(|s| {
        // On disk before it replaces anything: a crash after the rename must not leave a
        // torn file where a good recording was.
        std::fs::File::open(&partial)
            .and_then(|f| f.sync_all())
            .map_err(io(&partial))?;
        std::fs::rename(&partial, output).map_err(io(output))?;
        let dir = output.parent().filter(|d| !d.as_os_str().is_empty());
        std::fs::File::open(dir.unwrap_or(Path::new(".")))
            .and_then(|d| d.sync_all())
            .map_err(io(output))?;
        Ok(s)
    });
    if written.is_err() {
        // Best effort: the error says what failed; a leftover is overwritten next time.
        let _ = std::fs::remove_file(&partial);
    }
    written
}

/// The frames of `frames` (numbered folders) into a new recording at `path`.
fn write_frames(
    frames: &[(u64, PathBuf)],
    path: &Path,
    task: &TaskInfo,
    header: &ImportHeader,
    cell_config: Option<&str>,
) -> Result<ImportSummary, ImportError> {
    let first = frames.first().map_or(0, |(k, _)| *k);
    // Frame numbers are periods: a stray folder far beyond the others is a hole of days.
    if let Some((k, dir)) = frames
        .iter()
        .find(|(k, _)| (k - first) as f64 / header.rate_hz > MAX_DURATION_S)
    {
        return Err(ImportError::BadFile {
            path: dir.clone(),
            reason: format!(
                "frame {k} is {:.0} s after frame {first} at {} Hz, beyond {MAX_DURATION_S} s",
                (k - first) as f64 / header.rate_hz,
                header.rate_hz
            ),
        });
    }
    let mut writer = RecordingWriter::create(path, task, cell_config, &[])?;
    let mut summary = ImportSummary::default();
    for (k, dir) in frames {
        // Frame numbers count periods: a missing number is a gap in time.
        let time_s = (k - first) as f64 / header.rate_hz;
        let frame = read_frame(dir, &header.objects, time_s)?;
        summary.frames += 1;
        summary.with_clouds += usize::from(!frame.objects.is_empty());
        summary.with_color += usize::from(frame.cameras.iter().any(|c| c.color.is_some()));
        summary.with_depth +=
            usize::from(frame.cameras.iter().any(|c| c.depth_compressed.is_some()));
        writer.write_frame(&frame)?;
    }
    writer.finish()?;
    Ok(summary)
}
