//! The cell configuration sections the real-time controller reads: `[hand]`, `[arm]`
//! and `[rt]`. The host reads the same file with its own sections added; this parser
//! ignores tables it does not know at the top level and is strict inside its own (an
//! unknown key there is an error, so a typo cannot silently fall back to a default).
//!
//! Units are SI unless the key names its unit (`watchdog_ms`, `max_angular_velocity_deg_s`).

use std::path::{Path, PathBuf};
use std::prelude::rust_2024::*;

use hand_drivers::allegro::AllegroConfig;
use hand_drivers::leap::LeapConfig;
use serde::Deserialize;

use crate::controller::ControllerConfig;
use crate::interp::{AxisLimits, CartesianLimits};
use crate::messages::Pose;
use crate::safety::OutOfRangePolicy;

/// Which hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HandKind {
    /// LEAP Hand (Dynamixel).
    #[default]
    Leap,
    /// Allegro Hand v4 (CAN).
    Allegro,
}

/// `[hand]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HandSection {
    /// Hand type.
    #[serde(rename = "type")]
    pub kind: HandKind,
    /// Where the hand is. LEAP: a serial path, or `"virtual"` (dexmulti-rt starts the
    /// virtual LEAP on a pty). Allegro: `"virtual"` (virtual hand on the built-in
    /// virtual CAN bus), a SocketCAN interface (`can0`, `vcan0`), or
    /// `socketcand://HOST:PORT/BUS`.
    pub device: String,
    /// Where a virtual hand's pty is linked (LEAP), so other programs can find it.
    pub virtual_pty_link: Option<PathBuf>,
    /// Serve the virtual CAN bus over socketcand at this address (Allegro, virtual), so
    /// python-can and candump-like tools can watch it.
    pub virtual_socketcand: Option<String>,
    /// Hand command rate (Hz). LEAP default 100 (>= 40); the Allegro runs its PD at the
    /// stream rate and gets new targets at this rate (default 333).
    pub rate_hz: Option<f64>,
    /// Per-joint speed limit of the interpolator (rad/s).
    pub max_velocity_rad_s: [f64; 16],
    /// Per-joint acceleration limit of the interpolator (rad/s²).
    pub max_acceleration_rad_s2: [f64; 16],
    /// LEAP parameters.
    pub leap: LeapConfig,
    /// Allegro parameters.
    pub allegro: AllegroConfig,
}

impl Default for HandSection {
    fn default() -> Self {
        Self {
            kind: HandKind::Leap,
            device: "virtual".into(),
            virtual_pty_link: None,
            virtual_socketcand: None,
            rate_hz: None,
            // dexmulti's defaults: brisk but well inside the servos' abilities.
            max_velocity_rad_s: [2.0; 16],
            max_acceleration_rad_s2: [20.0; 16],
            leap: LeapConfig::default(),
            allegro: AllegroConfig::default(),
        }
    }
}

impl HandSection {
    /// Command rate (Hz) with the per-hand default.
    pub fn rate(&self) -> f64 {
        self.rate_hz.unwrap_or(match self.kind {
            HandKind::Leap => 100.0,
            HandKind::Allegro => 1000.0 / f64::from(self.allegro.period_ms.max(1)),
        })
    }

    /// URDF joint limits of the configured hand.
    pub fn joint_limits(&self) -> ([f64; 16], [f64; 16]) {
        match self.kind {
            HandKind::Leap => (self.leap.lower_limits_rad, self.leap.upper_limits_rad),
            HandKind::Allegro => (self.allegro.lower_limits_rad, self.allegro.upper_limits_rad),
        }
    }
}

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ArmKind {
    /// A simulated arm inside dexmulti-rt: follows the commanded TCP with a first-order lag.
    #[default]
    Simulated,
    /// A UFACTORY xArm 7 over its TCP protocol.
    Xarm,
}

/// `[arm]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmSection {
    /// Arm type.
    #[serde(rename = "type")]
    pub kind: ArmKind,
    /// Controller address (xArm): host name or IP, or "virtual" for the built-in emulator.
    pub host: String,
    /// xArm control port (the controller's: 502).
    pub control_port: u16,
    /// xArm "real" report port (100 Hz; the controller's: 30003).
    pub report_port: u16,
    /// xArm TCP connect timeout (s).
    pub connect_timeout_s: f64,
    /// xArm bring-up request timeout (s); the official SDK waits 2 s.
    pub reply_timeout_s: f64,
    /// xArm streaming: a servo request unanswered this long is a lost connection (s).
    pub stream_reply_timeout_s: f64,
    /// xArm streaming: no report frame for this long is a lost stream (s).
    pub report_timeout_s: f64,
    /// Command rate (Hz).
    pub rate_hz: f64,
    /// Start pose of the simulated arm: position (m).
    pub initial_position_m: [f64; 3],
    /// Start pose of the simulated arm: orientation (w, x, y, z).
    pub initial_orientation_wxyz: [f64; 4],
    /// Time constant of the simulated arm's response (s).
    pub simulated_lag_s: f64,
    /// Workspace box, lower corner (m, base frame).
    pub workspace_min_m: [f64; 3],
    /// Workspace box, upper corner (m).
    pub workspace_max_m: [f64; 3],
    /// TCP speed limit (m/s). The method's limit: 0.10.
    pub max_velocity_m_s: f64,
    /// TCP acceleration limit (m/s²). The xArm SDK's default TCP acceleration is 2.
    pub max_acceleration_m_s2: f64,
    /// Rotation speed limit (deg/s). The method's limit: 25.
    pub max_angular_velocity_deg_s: f64,
    /// Rotation acceleration limit (deg/s²).
    pub max_angular_acceleration_deg_s2: f64,
}

impl Default for ArmSection {
    fn default() -> Self {
        Self {
            kind: ArmKind::Simulated,
            // UFACTORY's factory address of the control box.
            host: "192.168.1.100".into(),
            control_port: 502,
            report_port: 30003,
            connect_timeout_s: 3.0,
            reply_timeout_s: 2.0,
            // 20 frames of the 100 Hz report: tolerant of a busy host, and a pulled
            // cable still stops the cell within a quarter of a second.
            stream_reply_timeout_s: 0.2,
            report_timeout_s: 0.2,
            rate_hz: 100.0,
            // 40 cm in front of the base, 30 cm up, flange pointing down (π about x).
            initial_position_m: [0.4, 0.0, 0.3],
            initial_orientation_wxyz: [0.0, 1.0, 0.0, 0.0],
            simulated_lag_s: 0.02,
            // The method's ±25 cm around a table centre 0.45 m in front, with margin.
            workspace_min_m: [0.15, -0.45, 0.02],
            workspace_max_m: [0.75, 0.45, 0.65],
            max_velocity_m_s: 0.10,
            max_acceleration_m_s2: 2.0,
            max_angular_velocity_deg_s: 25.0,
            max_angular_acceleration_deg_s2: 180.0,
        }
    }
}

impl ArmSection {
    /// The xArm driver parameters of this section.
    pub fn xarm(&self) -> crate::xarm::driver::XarmConfig {
        crate::xarm::driver::XarmConfig {
            host: self.host.clone(),
            control_port: self.control_port,
            report_port: self.report_port,
            connect_timeout_s: self.connect_timeout_s,
            reply_timeout_s: self.reply_timeout_s,
            stream_reply_timeout_s: self.stream_reply_timeout_s,
            report_timeout_s: self.report_timeout_s,
            ready_timeout_s: self.reply_timeout_s,
            servo_speed_m_s: self.max_velocity_m_s,
            servo_acceleration_m_s2: self.max_acceleration_m_s2,
        }
    }
}

/// `[rt]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RtSection {
    /// Shared-memory file of the host ↔ RT link.
    pub link_path: PathBuf,
    /// Base tick rate of the control loop (Hz).
    pub tick_rate_hz: f64,
    /// SCHED_FIFO priority (1-99); ros2_control uses 50, cyclictest examples 80.
    pub priority: i32,
    /// Pin the RT thread to this CPU.
    pub cpu: Option<usize>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) before the loop.
    pub lock_memory: bool,
    /// Setpoint watchdog (ms).
    pub watchdog_ms: f64,
    /// Out-of-range setpoints: `"reject"` or `"clamp"`.
    pub out_of_range: OutOfRangePolicy,
    /// Allowed |‖q‖ − 1| of setpoint quaternions.
    pub quaternion_tolerance: f64,
    /// Consecutive device errors (a lost reply, a damaged frame) tolerated before the
    /// cell goes to the safe state; each one is still counted and logged. 1 = fault on
    /// the first error.
    pub device_error_tolerance: u32,
}

impl Default for RtSection {
    fn default() -> Self {
        Self {
            link_path: PathBuf::from("/dev/shm/dexmulti.link"),
            tick_rate_hz: 1000.0,
            priority: 80,
            cpu: None,
            lock_memory: true,
            watchdog_ms: 300.0,
            out_of_range: OutOfRangePolicy::Reject,
            quaternion_tolerance: 1e-3,
            device_error_tolerance: 3,
        }
    }
}

/// What dexmulti-rt reads of a cell file.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(default)]
pub struct RtCellConfig {
    /// Cell name.
    pub name: String,
    /// `[hand]`.
    pub hand: HandSection,
    /// `[arm]`.
    pub arm: ArmSection,
    /// `[rt]`.
    pub rt: RtSection,
}

/// A configuration could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Unreadable file.
    #[error("reading cell config {path}: {error}")]
    Io {
        /// File.
        path: PathBuf,
        /// OS error.
        error: std::io::Error,
    },
    /// Not TOML, or unknown/mistyped keys.
    #[error("parsing cell config {path}: {message}")]
    Parse {
        /// File.
        path: PathBuf,
        /// Parser message with line and column.
        message: String,
    },
    /// A value out of range.
    #[error("cell config {path}: {message}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Slowest control tick (Hz).
pub const MIN_TICK_RATE_HZ: f64 = 10.0;
/// Fastest control tick (Hz).
pub const MAX_TICK_RATE_HZ: f64 = 10_000.0;

fn positive(name: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("{name} must be a positive number, got {v}"))
    }
}

impl RtCellConfig {
    /// Parse and check TOML text (`path` names it in errors).
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        config.validate().map_err(|message| ConfigError::Invalid {
            path: path.to_path_buf(),
            message,
        })?;
        Ok(config)
    }

    /// Read and check a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::from_toml(&text, path)
    }

    /// Check every value.
    pub fn validate(&self) -> Result<(), String> {
        self.hand
            .leap
            .validate()
            .map_err(|e| format!("[hand.leap] {e}"))?;
        self.hand
            .allegro
            .validate()
            .map_err(|e| format!("[hand.allegro] {e}"))?;
        positive("[hand] rate_hz", self.hand.rate())?;
        for j in 0..16 {
            positive("[hand] max_velocity_rad_s", self.hand.max_velocity_rad_s[j])?;
            positive(
                "[hand] max_acceleration_rad_s2",
                self.hand.max_acceleration_rad_s2[j],
            )?;
        }
        let a = &self.arm;
        positive("[arm] rate_hz", a.rate_hz)?;
        positive("[arm] max_velocity_m_s", a.max_velocity_m_s)?;
        positive("[arm] max_acceleration_m_s2", a.max_acceleration_m_s2)?;
        positive(
            "[arm] max_angular_velocity_deg_s",
            a.max_angular_velocity_deg_s,
        )?;
        positive(
            "[arm] max_angular_acceleration_deg_s2",
            a.max_angular_acceleration_deg_s2,
        )?;
        positive("[arm] simulated_lag_s", a.simulated_lag_s)?;
        positive("[arm] connect_timeout_s", a.connect_timeout_s)?;
        positive("[arm] reply_timeout_s", a.reply_timeout_s)?;
        positive("[arm] stream_reply_timeout_s", a.stream_reply_timeout_s)?;
        positive("[arm] report_timeout_s", a.report_timeout_s)?;
        for i in 0..3 {
            if !(a.workspace_min_m[i].is_finite()
                && a.workspace_max_m[i].is_finite()
                && a.workspace_min_m[i] < a.workspace_max_m[i])
            {
                return Err(format!(
                    "[arm] workspace_min_m[{i}] must be below workspace_max_m[{i}]"
                ));
            }
        }
        let n = crate::math::quat_norm(&a.initial_orientation_wxyz);
        if !n.is_finite() || (n - 1.0).abs() > 1e-3 {
            return Err(
                "[arm] initial_orientation_wxyz must be a unit quaternion (w, x, y, z)".into(),
            );
        }
        let r = &self.rt;
        // A slow tick is a slow stop (a signal is seen between ticks) and no real-time
        // control; a fast one is below the timer's resolution.
        if !(r.tick_rate_hz.is_finite()
            && (MIN_TICK_RATE_HZ..=MAX_TICK_RATE_HZ).contains(&r.tick_rate_hz))
        {
            return Err(format!(
                "[rt] tick_rate_hz must be {MIN_TICK_RATE_HZ}..={MAX_TICK_RATE_HZ} Hz, got {:?}",
                r.tick_rate_hz
            ));
        }
        positive("[rt] watchdog_ms", r.watchdog_ms)?;
        positive("[rt] quaternion_tolerance", r.quaternion_tolerance)?;
        if !(1..=99).contains(&r.priority) {
            return Err(format!("[rt] priority must be 1..=99, got {}", r.priority));
        }
        if self.hand.rate() > r.tick_rate_hz || a.rate_hz > r.tick_rate_hz {
            return Err("[rt] tick_rate_hz must be at least the hand and arm rates".into());
        }
        Ok(())
    }

    /// The start pose of the arm.
    pub fn initial_pose(&self) -> Pose {
        Pose {
            position_m: self.arm.initial_position_m,
            orientation_wxyz: self.arm.initial_orientation_wxyz,
        }
    }

    /// The controller parameters.
    pub fn controller(&self) -> ControllerConfig {
        let a = &self.arm;
        let (lower, upper) = self.hand.joint_limits();
        let deg = core::f64::consts::PI / 180.0;
        ControllerConfig {
            arm: CartesianLimits {
                workspace_min_m: a.workspace_min_m,
                workspace_max_m: a.workspace_max_m,
                max_velocity_m_s: a.max_velocity_m_s,
                max_acceleration_m_s2: a.max_acceleration_m_s2,
                max_angular_velocity_rad_s: a.max_angular_velocity_deg_s * deg,
                max_angular_acceleration_rad_s2: a.max_angular_acceleration_deg_s2 * deg,
            },
            hand: core::array::from_fn(|j| AxisLimits {
                lower: lower[j],
                upper: upper[j],
                max_velocity: self.hand.max_velocity_rad_s[j],
                max_acceleration: self.hand.max_acceleration_rad_s2[j],
            }),
            arm_period_ns: (1e9 / a.rate_hz) as u64,
            hand_period_ns: (1e9 / self.hand.rate()) as u64,
            watchdog_ns: (self.rt.watchdog_ms * 1e6) as u64,
            policy: self.rt.out_of_range,
            quaternion_tolerance: self.rt.quaternion_tolerance,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_foreign_tables() {
        let c = RtCellConfig::from_toml("name = \"x\"\n[cameras]\nfoo = 1\n", Path::new("c.toml"))
            .unwrap();
        assert_eq!(c.hand.rate(), 100.0);
        assert_eq!(c.controller().hand_period_ns, 10_000_000);
        assert!((c.controller().arm.max_angular_velocity_rad_s - 0.436_332).abs() < 1e-6);
        let allegro =
            RtCellConfig::from_toml("[hand]\ntype = \"allegro\"\n", Path::new("c.toml")).unwrap();
        assert!((allegro.hand.rate() - 333.333).abs() < 0.01);
    }

    #[test]
    fn the_xarm_template_parses_with_its_driver_settings() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/xarm-template.toml");
        let c = RtCellConfig::load(&path).unwrap();
        assert_eq!(c.arm.kind, ArmKind::Xarm);
        let x = c.arm.xarm();
        assert_eq!((x.control_port, x.report_port), (502, 30003));
        assert_eq!(x.host, "192.168.1.100");
        assert!((x.servo_speed_m_s - 0.10).abs() < 1e-12);
        let e = RtCellConfig::from_toml("[arm]\nreport_timeout_s = 0\n", Path::new("c.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("report_timeout_s"), "{e}");
    }

    #[test]
    fn errors_name_the_file_and_key() {
        let e = RtCellConfig::from_toml("[rt]\nwatchdog = 3\n", Path::new("cell.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("cell.toml") && e.contains("watchdog"), "{e}");
        let e = RtCellConfig::from_toml("[rt]\npriority = 200\n", Path::new("cell.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("priority"), "{e}");
        for tick in ["0.2", "0", "nan", "1e6"] {
            let e = RtCellConfig::from_toml(
                &format!("[rt]\ntick_rate_hz = {tick}\n"),
                Path::new("c.toml"),
            )
            .unwrap_err()
            .to_string();
            assert!(
                e.contains("tick_rate_hz must be 10..=10000 Hz"),
                "{tick}: {e}"
            );
        }
        let e = RtCellConfig::from_toml(
            "[arm]\nworkspace_min_m = [1, 0, 0]\n",
            Path::new("cell.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("workspace_min_m[0]"), "{e}");
    }
}
