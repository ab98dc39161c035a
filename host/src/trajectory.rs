//! Trajectory files for `dexmulti stream`: CSV with a header row naming the columns
//! `t` (s), `x,y,z` (m, base frame), `qw,qx,qy,qz` (unit quaternion), `j0`..`j15` (URDF
//! rad), in any order; lines starting with `#` are comments. Rows must have strictly
//! increasing `t`.
//!
//! [`Trajectory::sample`] interpolates linearly between rows (the quaternion by
//! normalised linear interpolation on the short arc, ample for rows ≤ 0.1 s apart).

use std::path::{Path, PathBuf};

use rt_controller::math;
use rt_controller::messages::Pose;

/// One row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Time from the start (s).
    pub t: f64,
    /// TCP pose.
    pub tcp: Pose,
    /// Hand joints (URDF rad).
    pub hand_rad: [f64; 16],
}

/// A parsed trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    points: Vec<Waypoint>,
}

/// Latest time a trajectory row may have (s): a day. Times are streamed as nanosecond
/// offsets, and a row beyond this is a unit mistake, not a trajectory.
pub const MAX_TIME_S: f64 = 86_400.0;

/// A trajectory file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// Unreadable.
    #[error("reading trajectory {path}: {error}")]
    Io {
        /// File.
        path: PathBuf,
        /// OS error.
        error: std::io::Error,
    },
    /// Missing header column.
    #[error("{path}: header has no column {column:?} (needs t, x, y, z, qw, qx, qy, qz, j0..j15)")]
    MissingColumn {
        /// File.
        path: PathBuf,
        /// Column name.
        column: String,
    },
    /// Bad cell.
    #[error("{path}:{line}: column {column:?}: {message}")]
    Value {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Column name.
        column: String,
        /// What is wrong.
        message: String,
    },
    /// Bad row.
    #[error("{path}:{line}: {message}")]
    Row {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// No data.
    #[error("{path}: no data rows")]
    Empty {
        /// File.
        path: PathBuf,
    },
}

const COLUMNS: [&str; 8] = ["t", "x", "y", "z", "qw", "qx", "qy", "qz"];

impl Trajectory {
    /// Parse CSV text (`path` names it in errors).
    pub fn parse(text: &str, path: &Path) -> Result<Self, TrajectoryError> {
        let p = || path.to_path_buf();
        // Spreadsheets save CSV with a byte-order mark before the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let Some((_, header)) = lines.next() else {
            return Err(TrajectoryError::Empty { path: p() });
        };
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let wanted: Vec<String> = COLUMNS
            .iter()
            .map(|s| s.to_string())
            .chain((0..16).map(|j| format!("j{j}")))
            .collect();
        let mut index = Vec::with_capacity(wanted.len());
        for w in &wanted {
            let i = names.iter().position(|n| n == w).ok_or_else(|| {
                TrajectoryError::MissingColumn {
                    path: p(),
                    column: w.clone(),
                }
            })?;
            index.push(i);
        }
        let mut points: Vec<Waypoint> = Vec::new();
        for (n, line) in lines {
            let line_no = n + 1;
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let mut v = [0.0f64; 24];
            for (k, (&i, name)) in index.iter().zip(&wanted).enumerate() {
                let cell = cells.get(i).ok_or_else(|| TrajectoryError::Row {
                    path: p(),
                    line: line_no,
                    message: format!("{} cells, the header has {}", cells.len(), names.len()),
                })?;
                let value: f64 = cell.parse().map_err(|_| TrajectoryError::Value {
                    path: p(),
                    line: line_no,
                    column: name.clone(),
                    message: format!("{cell:?} is not a number"),
                })?;
                if !value.is_finite() {
                    return Err(TrajectoryError::Value {
                        path: p(),
                        line: line_no,
                        column: name.clone(),
                        message: "not finite".into(),
                    });
                }
                v[k] = value;
            }
            let q = [v[4], v[5], v[6], v[7]];
            if (math::quat_norm(&q) - 1.0).abs() > 1e-3 {
                return Err(TrajectoryError::Row {
                    path: p(),
                    line: line_no,
                    message: format!("quaternion {q:?} is not unit length"),
                });
            }
            if !(0.0..=MAX_TIME_S).contains(&v[0]) {
                return Err(TrajectoryError::Value {
                    path: p(),
                    line: line_no,
                    column: "t".into(),
                    message: format!("{:?} s is outside 0..={MAX_TIME_S} s", v[0]),
                });
            }
            if let Some(last) = points.last()
                && v[0] <= last.t
            {
                return Err(TrajectoryError::Row {
                    path: p(),
                    line: line_no,
                    message: format!("t = {} does not increase", v[0]),
                });
            }
            points.push(Waypoint {
                t: v[0],
                tcp: Pose {
                    position_m: [v[1], v[2], v[3]],
                    orientation_wxyz: q,
                },
                hand_rad: std::array::from_fn(|j| v[8 + j]),
            });
        }
        if points.is_empty() {
            return Err(TrajectoryError::Empty { path: p() });
        }
        Ok(Self { points })
    }

    /// Read and parse a file.
    pub fn load(path: &Path) -> Result<Self, TrajectoryError> {
        let text = std::fs::read_to_string(path).map_err(|error| TrajectoryError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text, path)
    }

    /// Duration (s) from the first row's `t` to the last's.
    pub fn duration_s(&self) -> f64 {
        match (self.points.first(), self.points.last()) {
            (Some(a), Some(b)) => b.t - a.t,
            _ => 0.0,
        }
    }

    /// The rows.
    pub fn points(&self) -> &[Waypoint] {
        &self.points
    }

    /// The trajectory at `t` seconds after its first row (held at both ends).
    pub fn sample(&self, t: f64) -> Waypoint {
        let Some(first) = self.points.first() else {
            return Waypoint {
                t,
                tcp: Pose::default(),
                hand_rad: [0.0; 16],
            };
        };
        let t_abs = first.t + t;
        let i = self.points.partition_point(|p| p.t <= t_abs);
        let (a, b) = match (
            i.checked_sub(1).and_then(|k| self.points.get(k)),
            self.points.get(i),
        ) {
            (Some(a), Some(b)) => (a, b),
            (Some(a), None) => return *a,
            (None, _) => return *first,
        };
        let s = ((t_abs - a.t) / (b.t - a.t)).clamp(0.0, 1.0);
        let lerp = |x: f64, y: f64| x + (y - x) * s;
        let (qa, mut qb) = (a.tcp.orientation_wxyz, b.tcp.orientation_wxyz);
        if qa.iter().zip(&qb).map(|(x, y)| x * y).sum::<f64>() < 0.0 {
            qb = qb.map(|c| -c);
        }
        Waypoint {
            t,
            tcp: Pose {
                position_m: std::array::from_fn(|k| lerp(a.tcp.position_m[k], b.tcp.position_m[k])),
                orientation_wxyz: math::quat_normalize(&std::array::from_fn(|k| {
                    lerp(qa[k], qb[k])
                })),
            },
            hand_rad: std::array::from_fn(|j| lerp(a.hand_rad[j], b.hand_rad[j])),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str =
        "t,x,y,z,qw,qx,qy,qz,j0,j1,j2,j3,j4,j5,j6,j7,j8,j9,j10,j11,j12,j13,j14,j15\n";

    fn row(t: f64, x: f64, j: f64) -> String {
        let mut cells = vec![t, x, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0];
        cells.extend([j; 16]);
        cells
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(",")
            + "\n"
    }

    #[test]
    fn parses_and_samples() {
        let text = format!(
            "# comment\n{HEAD}{}{}",
            row(0.0, 0.4, 0.0),
            row(1.0, 0.5, 1.0)
        );
        let tr = Trajectory::parse(&text, Path::new("t.csv")).unwrap();
        assert_eq!(tr.duration_s(), 1.0);
        let mid = tr.sample(0.25);
        assert!((mid.tcp.position_m[0] - 0.425).abs() < 1e-12);
        assert!((mid.hand_rad[7] - 0.25).abs() < 1e-12);
        assert_eq!(tr.sample(5.0).hand_rad[0], 1.0);
        assert_eq!(tr.sample(-1.0).hand_rad[0], 0.0);
    }

    #[test]
    fn errors_say_where() {
        let e = Trajectory::parse("t,x\n0,1\n", Path::new("a.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.csv") && e.contains("\"y\""), "{e}");
        let bad = format!("{HEAD}{}", row(0.0, 0.4, 0.0).replace("0.4", "abc"));
        let e = Trajectory::parse(&bad, Path::new("a.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.csv:2") && e.contains("\"x\""), "{e}");
        let back = format!("{HEAD}{}{}", row(1.0, 0.4, 0.0), row(0.5, 0.4, 0.0));
        assert!(
            Trajectory::parse(&back, Path::new("a.csv"))
                .unwrap_err()
                .to_string()
                .contains("does not increase")
        );
        let q = format!("{HEAD}{}", row(0.0, 0.4, 0.0).replacen(",1,", ",2,", 1));
        assert!(
            Trajectory::parse(&q, Path::new("a.csv"))
                .unwrap_err()
                .to_string()
                .contains("quaternion")
        );
        assert!(matches!(
            Trajectory::parse(HEAD, Path::new("a.csv")),
            Err(TrajectoryError::Empty { .. })
        ));
        // Negative times and times beyond a day are unit mistakes.
        for t in [-1.0, 1e300, MAX_TIME_S * 1.001] {
            let far = format!("{HEAD}{}{}", row(0.0, 0.4, 0.0), row(t, 0.4, 0.0));
            let e = Trajectory::parse(&far, Path::new("a.csv"))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("a.csv:3") && e.contains("outside 0..="),
                "{t}: {e}"
            );
        }
        // A byte-order mark before the header (as spreadsheets write) is not a column.
        let bom = format!("\u{feff}{HEAD}{}", row(0.0, 0.4, 0.0));
        assert_eq!(
            Trajectory::parse(&bom, Path::new("a.csv"))
                .unwrap()
                .points()
                .len(),
            1
        );
        assert!(matches!(
            Trajectory::load(Path::new("/nonexistent.csv")),
            Err(TrajectoryError::Io { .. })
        ));
    }

    #[test]
    fn shipped_example_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/trajectories/wave.csv");
        let tr = Trajectory::load(&path).unwrap();
        assert!((tr.duration_s() - 8.0).abs() < 1e-9);
    }
}
