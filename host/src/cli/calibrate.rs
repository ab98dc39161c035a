//! `dexmulti calibrate {hand-eye|points}`: where a camera is in the cell, written into the
//! camera sidecar's extrinsics file (`cams.json`). The solvers and file formats are the
//! `calibration` crate's.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use calibration::hand_eye::{self, Setup};
use calibration::pose::to_parts;
use calibration::{CalibrationError, Transform, extrinsics, register, samples};
use clap::{Args, Subcommand};

/// `dexmulti calibrate ...`
#[derive(Debug, Subcommand)]
pub enum CalibrateCommand {
    /// Hand-eye calibration (A·X = X·B) from flange poses or xArm joint angles paired with
    /// marker detections: a fixed camera (eye-to-hand) or a wrist camera (eye-in-hand).
    HandEye(HandEyeArgs),
    /// A fixed camera's pose from point pairs: points seen by the camera and the same
    /// points in the robot base (at least three, not on one line).
    Points(PointsArgs),
}

/// Where a fixed camera's result goes, and when it is refused.
#[derive(Debug, Args)]
pub struct Output {
    /// The camera's serial: its entry in --extrinsics is set to the result.
    #[arg(long, requires = "extrinsics")]
    pub serial: Option<String>,
    /// The sidecar's extrinsics file (JSON: serial -> 4x4 camera-to-base matrix, metres,
    /// row-major); created if missing, other cameras kept.
    #[arg(long, requires = "serial")]
    pub extrinsics: Option<PathBuf>,
    /// Refuse the result (and write nothing) when its RMS position residual exceeds this
    /// many metres.
    #[arg(long, default_value_t = 0.005)]
    pub max_rms_m: f64,
}

/// `dexmulti calibrate hand-eye`.
#[derive(Debug, Args)]
pub struct HandEyeArgs {
    /// The samples file (TOML: `setup` and one `[[sample]]` per posture; see the
    /// calibration crate's `samples` module).
    #[arg(long)]
    pub samples: PathBuf,
    /// Refuse the result when its RMS rotation residual exceeds this many radians.
    #[arg(long, default_value_t = 0.02)]
    pub max_rms_rad: f64,
    #[command(flatten)]
    pub output: Output,
}

/// `dexmulti calibrate points`.
#[derive(Debug, Args)]
pub struct PointsArgs {
    /// The point pairs file (TOML: one `[[pair]]` with `camera_m` and `base_m` each).
    #[arg(long)]
    pub pairs: PathBuf,
    #[command(flatten)]
    pub output: Output,
}

/// Run `dexmulti calibrate`.
pub fn run(cmd: &CalibrateCommand) -> anyhow::Result<()> {
    match cmd {
        CalibrateCommand::HandEye(args) => hand_eye_cmd(args),
        CalibrateCommand::Points(args) => points_cmd(args),
    }
}

fn check_limit(name: &str, v: f64) -> anyhow::Result<()> {
    if !(v.is_finite() && v > 0.0) {
        bail!("{name} must be a finite positive number, got {v}");
    }
    Ok(())
}

fn pose_line(name: &str, t: &Transform) -> String {
    let (tr, q) = to_parts(t);
    // Micrometres and nine quaternion digits for reading; the file gets every bit.
    format!(
        "{name}: translation_m = [{:.6}, {:.6}, {:.6}], rotation_wxyz = [{:.9}, {:.9}, {:.9}, {:.9}]",
        tr[0], tr[1], tr[2], q[0], q[1], q[2], q[3]
    )
}

fn hand_eye_cmd(args: &HandEyeArgs) -> anyhow::Result<()> {
    check_limit("--max-rms-m", args.output.max_rms_m)?;
    check_limit("--max-rms-rad", args.max_rms_rad)?;
    let (setup, samples) = samples::read_hand_eye(&args.samples)?;
    if setup == Setup::EyeInHand && args.output.serial.is_some() {
        bail!(
            "--serial/--extrinsics hold fixed cameras (camera in base); an eye-in-hand result \
             is the camera in the flange"
        );
    }
    let r = hand_eye::solve(setup, &samples)
        .with_context(|| format!("hand-eye calibration from {}", args.samples.display()))?;
    let motions = samples.len() * samples.len().saturating_sub(1) / 2;
    let kind = match setup {
        Setup::EyeToHand => "eye-to-hand",
        Setup::EyeInHand => "eye-in-hand",
    };
    crate::outln!(
        "hand-eye ({kind}): {} samples, {} of {motions} motions in the rotation fit",
        samples.len(),
        r.rotation_motions
    );
    crate::outln!("{}", pose_line(setup.camera_frame(), &r.camera));
    crate::outln!("{}", pose_line(setup.marker_frame(), &r.marker));
    let res = &r.residuals;
    crate::outln!(
        "residuals (marker in camera, predicted vs detected): position rms {:.6} m, max {:.6} m \
         (sample {}, from 0); rotation rms {:.6} rad, max {:.6} rad (sample {})",
        res.rms_translation_m,
        res.max_translation_m,
        res.worst,
        res.rms_rotation_rad,
        res.max_rotation_rad,
        res.worst_rotation
    );
    if res.rms_rotation_rad.is_nan() || res.rms_rotation_rad > args.max_rms_rad {
        return Err(CalibrationError::Residuals(format!(
            "rotation rms {:.6} rad is above --max-rms-rad {}; check the detections (worst: \
             sample {}) and that the marker is rigid; nothing written",
            res.rms_rotation_rad, args.max_rms_rad, res.worst_rotation
        ))
        .into());
    }
    accept(
        &args.output,
        &r.camera,
        res.rms_translation_m,
        &format!("sample {}", res.worst),
    )
}

fn points_cmd(args: &PointsArgs) -> anyhow::Result<()> {
    check_limit("--max-rms-m", args.output.max_rms_m)?;
    let (camera, base) = samples::read_point_pairs(&args.pairs)?;
    let r = register::register_points(&camera, &base)
        .with_context(|| format!("registration of {}", args.pairs.display()))?;
    crate::outln!("points: {} pairs", camera.len());
    crate::outln!("{}", pose_line("camera in base", &r.transform));
    crate::outln!(
        "residuals: rms {:.6} m, max {:.6} m (pair {}, from 0)",
        r.rms_m,
        r.max_m,
        r.worst
    );
    accept(
        &args.output,
        &r.transform,
        r.rms_m,
        &format!("pair {}", r.worst),
    )
}

/// Refuses a result above the residual limit; else writes it when asked to.
fn accept(out: &Output, camera_in_base: &Transform, rms_m: f64, worst: &str) -> anyhow::Result<()> {
    if rms_m.is_nan() || rms_m > out.max_rms_m {
        return Err(CalibrationError::Residuals(format!(
            "position rms {rms_m:.6} m is above --max-rms-m {} (worst: {worst}); nothing written",
            out.max_rms_m
        ))
        .into());
    }
    if let (Some(serial), Some(path)) = (&out.serial, &out.extrinsics) {
        write(path, serial, camera_in_base)?;
    }
    Ok(())
}

fn write(path: &Path, serial: &str, camera_in_base: &Transform) -> anyhow::Result<()> {
    let all = extrinsics::update_extrinsics(path, serial, camera_in_base)?;
    crate::outln!(
        "wrote camera {serial} to {} ({} camera(s) in it)",
        path.display(),
        all.len()
    );
    Ok(())
}
