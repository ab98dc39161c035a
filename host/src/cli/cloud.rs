//! `dexmulti cloud ...`: the perception filters on recorded point clouds.
//!
//! Files are `.ply`, `.pcd` or `.npy` (chosen by extension), coordinates in metres. Every
//! filter keeps the input order of the points it keeps; the exact semantics of each one are
//! those of the library module it calls (Open3D-compatible, see `perception::*`).

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};

use dexmulti::perception::Point3;
use dexmulti::perception::config::PerceptionConfig;
use dexmulti::perception::crop::{crop_indices, select};
use dexmulti::perception::dbscan::{dbscan, largest_cluster};
use dexmulti::perception::fps::fps_indices;
use dexmulti::perception::io::{read_cloud, write_cloud, write_labels};
use dexmulti::perception::pipeline::{DenoisePipeline, STAGES};
use dexmulti::perception::ror::radius_outlier_removal;
use dexmulti::perception::sor::statistical_outlier_removal;
use dexmulti::perception::stats::CloudStats;

/// Point cloud tools.
#[derive(Debug, clap::Subcommand)]
pub enum CloudCommand {
    /// Keep the points inside a box (bounds included), in metres.
    Crop {
        /// Input cloud.
        #[arg(long = "in")]
        input: PathBuf,
        /// Output cloud.
        #[arg(long)]
        out: PathBuf,
        /// Lower corner X,Y,Z (m).
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
        min: [f64; 3],
        /// Upper corner X,Y,Z (m).
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
        max: [f64; 3],
    },
    /// Statistical outlier removal (Open3D semantics).
    Sor {
        /// Input cloud.
        #[arg(long = "in")]
        input: PathBuf,
        /// Output cloud.
        #[arg(long)]
        out: PathBuf,
        /// Nearest neighbours per point, the point itself included.
        #[arg(long)]
        neighbors: usize,
        /// Standard deviations above the mean that are kept.
        #[arg(long)]
        std_ratio: f64,
    },
    /// Radius outlier removal (Open3D semantics).
    Ror {
        /// Input cloud.
        #[arg(long = "in")]
        input: PathBuf,
        /// Output cloud.
        #[arg(long)]
        out: PathBuf,
        /// Neighbourhood radius (m).
        #[arg(long)]
        radius: f64,
        /// Keep a point with more than this many points within the radius, itself included.
        #[arg(long)]
        min_points: usize,
    },
    /// DBSCAN; writes the largest cluster and optionally every point's label.
    Dbscan {
        /// Input cloud.
        #[arg(long = "in")]
        input: PathBuf,
        /// Output cloud: the largest cluster.
        #[arg(long)]
        out: PathBuf,
        /// Neighbourhood radius (m).
        #[arg(long)]
        eps: f64,
        /// Neighbours, itself included, that make a core point.
        #[arg(long)]
        min_points: usize,
        /// Write every input point's label (-1 = noise) to this .npy file (int32).
        #[arg(long)]
        labels: Option<PathBuf>,
    },
    /// Farthest point sampling (Open3D semantics; output in input order).
    Fps {
        /// Input cloud.
        #[arg(long = "in")]
        input: PathBuf,
        /// Output cloud.
        #[arg(long)]
        out: PathBuf,
        /// Number of points to keep.
        #[arg(long)]
        n: usize,
        /// Index of the first pick.
        #[arg(long, default_value_t = 0)]
        start: usize,
    },
    /// The whole denoising pipeline (crop, downsample, SOR, ROR, DBSCAN, FPS).
    Denoise {
        /// Input cloud.
        #[arg(long = "in")]
        input: PathBuf,
        /// Output cloud.
        #[arg(long)]
        out: PathBuf,
        /// Cell file whose [perception] table sets the parameters (defaults otherwise).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print each stage's time in milliseconds.
        #[arg(long)]
        timing: bool,
    },
    /// Print a cloud's size, bounds, centroid and point spacing.
    Stats {
        /// The cloud.
        file: PathBuf,
    },
}

/// Parses "X,Y,Z".
fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [x, y, z] = parts[..] else {
        return Err(format!("expected X,Y,Z, got {s:?}"));
    };
    let num = |t: &str| t.parse::<f64>().map_err(|_| format!("not a number: {t:?}"));
    Ok([num(x)?, num(y)?, num(z)?])
}

fn load(path: &Path) -> anyhow::Result<Vec<Point3>> {
    let pts = read_cloud(path).with_context(|| format!("reading {}", path.display()))?;
    tracing::info!(points = pts.len(), "read {}", path.display());
    Ok(pts)
}

fn save(path: &Path, points: &[Point3]) -> anyhow::Result<()> {
    write_cloud(path, points).with_context(|| format!("writing {}", path.display()))?;
    tracing::info!(points = points.len(), "wrote {}", path.display());
    Ok(())
}

/// Runs one `cloud` subcommand.
pub fn run(cmd: CloudCommand) -> anyhow::Result<()> {
    match cmd {
        CloudCommand::Crop {
            input,
            out,
            min,
            max,
        } => {
            let pts = load(&input)?;
            let kept = crop_indices(&pts, min, max).context("crop")?;
            save(&out, &select(&pts, &kept))
        }
        CloudCommand::Sor {
            input,
            out,
            neighbors,
            std_ratio,
        } => {
            let pts = load(&input)?;
            let kept = statistical_outlier_removal(&pts, neighbors, std_ratio).context("sor")?;
            save(&out, &select(&pts, &kept))
        }
        CloudCommand::Ror {
            input,
            out,
            radius,
            min_points,
        } => {
            let pts = load(&input)?;
            let kept = radius_outlier_removal(&pts, radius, min_points).context("ror")?;
            save(&out, &select(&pts, &kept))
        }
        CloudCommand::Dbscan {
            input,
            out,
            eps,
            min_points,
            labels,
        } => {
            let pts = load(&input)?;
            let lab = dbscan(&pts, eps, min_points).context("dbscan")?;
            let clusters = lab.iter().copied().max().map_or(0, |m| (m + 1).max(0));
            let noise = lab.iter().filter(|&&l| l < 0).count();
            crate::outln!("{clusters} clusters, {noise} noise points");
            if let Some(path) = &labels {
                write_labels(path, &lab).with_context(|| format!("writing {}", path.display()))?;
            }
            let Some(best) = largest_cluster(&lab) else {
                bail!("no cluster found: all {} points are noise", pts.len());
            };
            let cluster: Vec<Point3> = pts
                .iter()
                .zip(&lab)
                .filter(|(_, l)| **l == best)
                .map(|(p, _)| *p)
                .collect();
            save(&out, &cluster)
        }
        CloudCommand::Fps {
            input,
            out,
            n,
            start,
        } => {
            let pts = load(&input)?;
            let mut idx = fps_indices(&pts, n, start).context("fps")?;
            idx.sort_unstable();
            save(&out, &select(&pts, &idx))
        }
        CloudCommand::Denoise {
            input,
            out,
            config,
            timing,
        } => {
            let cfg = match &config {
                Some(path) => {
                    let text = std::fs::read_to_string(path)
                        .with_context(|| format!("reading {}", path.display()))?;
                    PerceptionConfig::from_cell_toml(&text)
                        .with_context(|| format!("in {}", path.display()))?
                }
                None => PerceptionConfig::default(),
            };
            let pts = load(&input)?;
            let mut pipeline = DenoisePipeline::new(&cfg).context("pipeline config")?;
            let result = pipeline.run(&pts, None).context("denoise")?;
            if timing {
                let r = &result.report;
                for (i, name) in STAGES.iter().enumerate() {
                    crate::outln!(
                        "{name:>15}: {:8.3} ms  {:6} points",
                        r.time[i].as_secs_f64() * 1e3,
                        r.points_after[i]
                    );
                }
                let total: f64 = r.time.iter().map(|t| t.as_secs_f64() * 1e3).sum();
                crate::outln!("{:>15}: {total:8.3} ms", "total");
            }
            save(&out, &result.points)
        }
        CloudCommand::Stats { file } => {
            let pts = load(&file)?;
            let s = CloudStats::compute(&pts).context("stats")?;
            crate::outln!("file: {}", file.display());
            crate::outln!("points: {} ({} non-finite)", s.points, s.non_finite);
            if s.points == s.non_finite {
                // No finite point: bounds and centroid are undefined, not 0.
                crate::outln!("min, max, centroid (m): none (no finite point)");
            } else {
                let xyz = |p: [f64; 3]| p.map(metres).join(" ");
                crate::outln!("min (m): {}", xyz(s.min));
                crate::outln!("max (m): {}", xyz(s.max));
                crate::outln!("centroid (m): {}", xyz(s.centroid));
                crate::outln!("median point spacing (m): {}", metres(s.median_spacing_m));
            }
            Ok(())
        }
    }
}

/// A length in metres for `cloud stats`: six decimals (micrometres) at object scales,
/// scientific notation where that would print dozens of digits or nothing but zeros.
fn metres(v: f64) -> String {
    if v != 0.0 && !(1e-6..1e6).contains(&v.abs()) {
        format!("{v:.6e}")
    } else {
        format!("{v:.6}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vec3_parsing() {
        assert_eq!(
            parse_vec3("0.25,-0.25, -0.02").unwrap(),
            [0.25, -0.25, -0.02]
        );
        assert!(parse_vec3("1,2").is_err());
        assert!(parse_vec3("1,2,x").is_err());
    }
}
