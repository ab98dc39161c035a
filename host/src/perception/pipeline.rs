//! The per-object denoising pipeline (method step 1):
//! workspace crop → seeded random downsample to ≤ `max_points` → statistical outlier removal
//! → radius outlier removal → DBSCAN, keep one cluster → farthest point sampling.
//!
//! Input and output are points in metres in the robot base frame. Each stage has the
//! semantics documented in its module ([`super::crop`], [`super::sor`], [`super::ror`],
//! [`super::dbscan`], [`super::fps`]); stages keep the input order of the points they
//! keep, and the output is in input order too (as Open3D's `farthest_point_down_sample`),
//! so from the same downsampled cloud the output equals Open3D's point for point.
//!
//! A [`DenoisePipeline`] owns every per-frame buffer and spatial index, so that once warm
//! a frame allocates its output (at most `fps.points` points) and a few small vectors
//! (the radius search's row offsets, the cluster sizes). Per-frame buffers of a few
//! hundred kilobytes, freed and allocated again, made the allocator hand memory back to
//! the system and fault it in again: up to a tenth of the pipeline's time.
//!
//! When the clustered cloud has no more points than `fps.points`, it is returned whole
//! (Open3D would refuse to sample).

use std::time::{Duration, Instant};

use super::Point3;
use super::config::{ClusterSelection, PerceptionConfig};
use super::count_bounds::KthBounds;
use super::crop::{crop_indices_into, random_subset_into, select, select_into};
use super::dbscan::{Dbscan, largest_cluster, nearest_cluster};
use super::error::FilterError;
use super::fps::FarthestPointSampler;
use super::grid::Grid;
use super::radius::{RadiusSearch, cell_size};
use super::ror::RadiusOutlierFilter;
use super::sor::StatisticalOutlierFilter;

/// The statistical filter's grid serves the radius stages when its cells are between
/// this fraction and all of the radius's cell size (a search reach of at most 4 cells).
const SOR_GRID_MIN_CELL: f64 = 0.5;

/// Names of the timed stages, in order.
pub const STAGES: [&str; 7] = [
    "crop",
    "downsample",
    "sor",
    "ror",
    "dbscan",
    "select_cluster",
    "fps",
];

/// What one run did: points left and time spent after each stage (same order as [`STAGES`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StageReport {
    /// Points after each stage.
    pub points_after: [usize; 7],
    /// Wall time of each stage.
    pub time: [Duration; 7],
}

/// Result of one pipeline run.
#[derive(Debug, Clone)]
pub struct PipelineOutput {
    /// The denoised, sampled object cloud (metres, base frame), in input order.
    pub points: Vec<Point3>,
    /// Per-stage counts and timings.
    pub report: StageReport,
}

/// The denoising pipeline with its reusable state.
#[derive(Debug, Clone)]
pub struct DenoisePipeline {
    config: PerceptionConfig,
    sor: StatisticalOutlierFilter,
    ror: RadiusOutlierFilter,
    dbscan: Dbscan,
    fps: FarthestPointSampler,
    /// Per input point of the statistical filter, its k-th distance bound (metres).
    kth_m: Vec<f64>,
    /// The same bounds for the current stage's input, and the points removed before it.
    stage_kth_m: Vec<f64>,
    removed: Vec<Point3>,
    /// Per sorted point of the grid the radius stages run on: alive for the stage.
    alive_sorted: Vec<bool>,
    /// The crop and downsample's buffers.
    front: FrontBuffers,
    /// The later stages' buffers.
    stages: StageBuffers,
}

/// Buffers of the crop and the downsample, reused from frame to frame.
#[derive(Debug, Clone, Default)]
struct FrontBuffers {
    /// Indices of the input inside the crop box.
    cropped: Vec<usize>,
    /// The downsample's bitmap and chosen positions among `cropped`.
    bits: Vec<u64>,
    subset: Vec<usize>,
    /// The downsampled cloud.
    down: Vec<Point3>,
}

/// Buffers of the stages after the downsample, reused from frame to frame.
#[derive(Debug, Clone, Default)]
struct StageBuffers {
    /// Indices kept by the statistical filter; per input point, alive after a stage.
    sor_kept: Vec<usize>,
    alive: Vec<bool>,
    /// The statistical filter's output and, by its indices, the radius filter's kept.
    after_sor: Vec<Point3>,
    ror_kept: Vec<usize>,
    /// The radius filter's output and its points' DBSCAN labels.
    after_ror: Vec<Point3>,
    labels: Vec<i32>,
    /// The chosen cluster and the picks of farthest point sampling.
    cluster: Vec<Point3>,
    picks: Vec<usize>,
}

impl DenoisePipeline {
    /// A pipeline with the filter parameters of `config` (validated).
    pub fn new(config: &PerceptionConfig) -> Result<Self, super::config::ConfigError> {
        config.validate()?;
        // The radius stages run on the statistical filter's grid when its cells are at
        // most the radius's cell (see `radius_stages`): a cloud whose cells would be a
        // little larger gets that size.
        let mut sor = StatisticalOutlierFilter::default();
        let (ror, db) = (&config.ror, &config.dbscan);
        sor.snap_cells_to((db.eps_m == ror.radius_m).then(|| cell_size(ror.radius_m)));
        Ok(Self {
            config: config.clone(),
            sor,
            ror: RadiusOutlierFilter::default(),
            dbscan: Dbscan::default(),
            fps: FarthestPointSampler::default(),
            kth_m: Vec::new(),
            stage_kth_m: Vec::new(),
            removed: Vec::new(),
            alive_sorted: Vec::new(),
            front: FrontBuffers::default(),
            stages: StageBuffers::default(),
        })
    }

    /// Runs every stage on one object's masked cloud. `tracked_centroid` (metres, base
    /// frame) is used by the `nearest_to_tracked` cluster selection.
    pub fn run(
        &mut self,
        points: &[Point3],
        tracked_centroid: Option<Point3>,
    ) -> Result<PipelineOutput, FilterError> {
        // The buffers are taken out for the run (no allocation), so that the stages can
        // borrow `self` beside them.
        let mut front = std::mem::take(&mut self.front);
        let out = self.run_with(points, tracked_centroid, &mut front);
        self.front = front;
        out
    }

    fn run_with(
        &mut self,
        points: &[Point3],
        tracked_centroid: Option<Point3>,
        f: &mut FrontBuffers,
    ) -> Result<PipelineOutput, FilterError> {
        let mut report = StageReport::default();
        let t = Instant::now();
        let c = &self.config.crop;
        crop_indices_into(points, c.min_m, c.max_m, &mut f.cropped)?;
        report.time[0] = t.elapsed();
        report.points_after[0] = f.cropped.len();

        // The subset is drawn among the cropped points and taken from the input directly
        // (the cropped cloud itself is never copied).
        let t = Instant::now();
        let d = &self.config.downsample;
        random_subset_into(
            f.cropped.len(),
            d.max_points,
            d.seed,
            &mut f.bits,
            &mut f.subset,
        );
        f.down.clear();
        f.down
            .extend(f.subset.iter().map(|&j| points[f.cropped[j]]));
        report.time[1] = t.elapsed();
        report.points_after[1] = f.down.len();
        self.denoise_downsampled(&f.down, tracked_centroid, report)
    }

    /// The stages after the downsample (SOR, ROR, DBSCAN, cluster choice, FPS), on an
    /// already cropped and downsampled cloud. Used directly to compare against Open3D from
    /// the same downsampled input.
    pub fn denoise_downsampled(
        &mut self,
        points: &[Point3],
        tracked_centroid: Option<Point3>,
        report: StageReport,
    ) -> Result<PipelineOutput, FilterError> {
        let mut b = std::mem::take(&mut self.stages);
        let out = self.denoise_with(points, tracked_centroid, report, &mut b);
        self.stages = b;
        out
    }

    fn denoise_with(
        &mut self,
        points: &[Point3],
        tracked_centroid: Option<Point3>,
        mut report: StageReport,
        b: &mut StageBuffers,
    ) -> Result<PipelineOutput, FilterError> {
        // Copies of the stage parameters, so that the stages can borrow `self` mutably.
        let PerceptionConfig {
            sor,
            dbscan: db,
            fps,
            ..
        } = self.config;
        if points.is_empty() {
            return Err(FilterError::Empty { stage: "crop" });
        }
        let n = points.len();
        let t = Instant::now();
        self.sor
            .run_into(points, sor.neighbors, sor.std_ratio, &mut b.sor_kept)?;
        self.sor.kth_bounds(&mut self.kth_m);
        report.time[2] = t.elapsed();
        report.points_after[2] = b.sor_kept.len();
        if b.sor_kept.is_empty() {
            return Err(FilterError::Empty { stage: "sor" });
        }
        // The radius filter and DBSCAN count neighbours; the statistical filter's k-th
        // distances decide most of those counts (see `count_bounds`).
        let k = sor.neighbors.min(n);
        b.alive.clear();
        b.alive.resize(n, false);
        // Through a slice: stores through the vector reloaded its pointer and length.
        let alive = b.alive.as_mut_slice();
        for &i in &b.sor_kept {
            alive[i] = true;
        }

        self.radius_stages(points, k, &mut report, b)?;
        let (after_ror, labels) = (&b.after_ror, &b.labels);
        report.points_after[4] = labels.iter().filter(|&&l| l >= 0).count();

        let t = Instant::now();
        let chosen = match (db.keep, tracked_centroid) {
            (ClusterSelection::NearestToTracked, Some(c)) => nearest_cluster(after_ror, labels, c),
            _ => largest_cluster(labels),
        }
        .ok_or(FilterError::Empty { stage: "dbscan" })?;
        let cluster = &mut b.cluster;
        cluster.clear();
        cluster.extend(
            after_ror
                .iter()
                .zip(labels)
                .filter(|&(_, &l)| l == chosen)
                .map(|(p, _)| *p),
        );
        report.time[5] = t.elapsed();
        report.points_after[5] = cluster.len();

        let t = Instant::now();
        let out = if cluster.len() <= fps.points {
            cluster.clone()
        } else {
            let start = fps.start_index.min(cluster.len() - 1);
            self.fps
                .sample_into(cluster, fps.points, start, &mut b.picks)?;
            b.picks.sort_unstable();
            select(cluster, &b.picks)
        };
        report.time[6] = t.elapsed();
        report.points_after[6] = out.len();
        Ok(PipelineOutput {
            points: out,
            report,
        })
    }
}

impl DenoisePipeline {
    /// The radius filter and DBSCAN after the statistical filter (which kept
    /// `b.sor_kept`, flagged in `b.alive`, indices of `points`): the radius filter's kept
    /// points into `b.after_ror` and their DBSCAN labels into `b.labels`; `b.alive` ends
    /// as the radius filter's kept flags.
    ///
    /// Both count neighbours on one radius grid. When the statistical filter's own grid
    /// has cells small enough for the radius (dense clouds), it is that grid, with the
    /// removed points marked dead; else one grid built over the statistical filter's
    /// kept points, which DBSCAN shares when its eps is the radius.
    fn radius_stages(
        &mut self,
        points: &[Point3],
        k: usize,
        report: &mut StageReport,
        b: &mut StageBuffers,
    ) -> Result<(), FilterError> {
        let PerceptionConfig {
            ror, dbscan: db, ..
        } = self.config;
        // The statistical filter's cells must be small enough for the shortcut, and not
        // much smaller: the search's reach grows as r / h (a thin or near-coincident
        // cloud has tiny kNN cells).
        let (h, cell) = (self.sor.grid().h, cell_size(ror.radius_m));
        if db.eps_m == ror.radius_m && h <= cell && h >= SOR_GRID_MIN_CELL * cell {
            return self.radius_stages_on_sor_grid(points, k, report, b);
        }
        let t = Instant::now();
        select_into(points, &b.sor_kept, &mut b.after_sor);
        self.split_by(points, &b.alive);
        let bounds = KthBounds {
            k,
            kth_m: &self.stage_kth_m,
            removed: &self.removed,
        };
        self.ror.run_bounded(
            &b.after_sor,
            ror.radius_m,
            ror.min_points,
            Some(&bounds),
            &mut b.ror_kept,
        )?;
        let alive = b.alive.as_mut_slice();
        alive.fill(false);
        for &j in &b.ror_kept {
            alive[b.sor_kept[j]] = true;
        }
        select_mask(points, alive, &mut b.after_ror);
        report.time[3] = t.elapsed();
        report.points_after[3] = b.after_ror.len();
        if b.after_ror.is_empty() {
            return Err(FilterError::Empty { stage: "ror" });
        }

        let t = Instant::now();
        // With the radius filter's radius, DBSCAN labels its kept points on its grid.
        let shared = if db.eps_m == ror.radius_m {
            self.ror.last_grid(&mut self.alive_sorted)
        } else {
            None
        };
        b.labels.clear();
        match shared {
            Some((grid, search)) => {
                // The bounds of the grid's points (the statistical filter's kept ones),
                // and every point removed by either filter.
                unflagged(points, &b.alive, &mut self.removed);
                let bounds = KthBounds {
                    k,
                    kth_m: &self.stage_kth_m,
                    removed: &self.removed,
                };
                let all = self.dbscan.run_on_grid(
                    grid,
                    search,
                    &self.alive_sorted,
                    db.min_points,
                    Some(&bounds),
                )?;
                // In the order of the radius filter's kept points.
                b.labels.extend(b.ror_kept.iter().map(|&j| all[j]));
            }
            None => {
                self.split_by(points, &b.alive);
                let bounds = KthBounds {
                    k,
                    kth_m: &self.stage_kth_m,
                    removed: &self.removed,
                };
                let all = self.dbscan.run_bounded(
                    &b.after_ror,
                    db.eps_m,
                    db.min_points,
                    Some(&bounds),
                )?;
                b.labels.extend_from_slice(all);
            }
        }
        report.time[4] = t.elapsed();
        Ok(())
    }

    /// [`Self::radius_stages`] on the statistical filter's grid.
    fn radius_stages_on_sor_grid(
        &mut self,
        points: &[Point3],
        k: usize,
        report: &mut StageReport,
        b: &mut StageBuffers,
    ) -> Result<(), FilterError> {
        let alive = &mut b.alive;
        let PerceptionConfig {
            ror, dbscan: db, ..
        } = self.config;
        let t = Instant::now();
        let grid = self.sor.grid();
        let search = &RadiusSearch::for_grid(grid, ror.radius_m, "ror radius_m")?;
        stage_flags(
            points,
            grid,
            alive,
            &mut self.removed,
            &mut self.alive_sorted,
        );
        let bounds = KthBounds {
            k,
            kth_m: &self.kth_m,
            removed: &self.removed,
        };
        let keep = self.ror.run_on_grid(
            grid,
            search,
            &self.alive_sorted,
            ror.min_points,
            Some(&bounds),
        )?;
        alive.copy_from_slice(keep);
        select_mask(points, alive, &mut b.after_ror);
        report.time[3] = t.elapsed();
        report.points_after[3] = b.after_ror.len();
        if b.after_ror.is_empty() {
            return Err(FilterError::Empty { stage: "ror" });
        }

        let t = Instant::now();
        stage_flags(
            points,
            grid,
            alive,
            &mut self.removed,
            &mut self.alive_sorted,
        );
        let bounds = KthBounds {
            k,
            kth_m: &self.kth_m,
            removed: &self.removed,
        };
        let all = self.dbscan.run_on_grid(
            grid,
            search,
            &self.alive_sorted,
            db.min_points,
            Some(&bounds),
        )?;
        b.labels.clear();
        b.labels.extend(
            all.iter()
                .zip(alive.iter())
                .filter(|(_, a)| **a)
                .map(|(l, _)| *l),
        );
        report.time[4] = t.elapsed();
        Ok(())
    }

    /// Splits the statistical filter's input by `alive`: the k-th distance bounds of the
    /// alive points (in order) into `stage_kth_m`, the other points into `removed`.
    fn split_by(&mut self, points: &[Point3], alive: &[bool]) {
        self.stage_kth_m.clear();
        self.removed.clear();
        for ((p, &a), &b) in points.iter().zip(alive).zip(&self.kth_m) {
            if a {
                self.stage_kth_m.push(b);
            } else {
                self.removed.push(*p);
            }
        }
    }
}

/// The points of `points` not flagged in `alive`, into `out`.
fn unflagged(points: &[Point3], alive: &[bool], out: &mut Vec<Point3>) {
    out.clear();
    out.extend(
        points
            .iter()
            .zip(alive)
            .filter(|(_, a)| !**a)
            .map(|(p, _)| *p),
    );
}

/// For a stage on `grid` (over all of `points`): the points not flagged in `alive` into
/// `removed`, and the flags in the grid's sorted order into `alive_sorted`.
fn stage_flags(
    points: &[Point3],
    grid: &Grid,
    alive: &[bool],
    removed: &mut Vec<Point3>,
    alive_sorted: &mut Vec<bool>,
) {
    unflagged(points, alive, removed);
    alive_sorted.clear();
    alive_sorted.extend(grid.orig.iter().map(|&o| alive[o as usize]));
}

/// Points of `points` whose flag is set, in order, into `out` (cleared first).
fn select_mask(points: &[Point3], mask: &[bool], out: &mut Vec<Point3>) {
    out.clear();
    out.extend(
        points
            .iter()
            .zip(mask)
            .filter(|(_, m)| **m)
            .map(|(p, _)| *p),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::crop::{crop_indices, random_subset};

    fn noisy_box(seed: u64) -> Vec<Point3> {
        let mut r = crate::rng::Rng::seed_from_u64(seed);
        let mut pts = Vec::new();
        // 6000 points on the faces of a 6 cm cube at (0.5, 0, 0.03), 2 mm noise
        for _ in 0..6000 {
            let f = r.below(6) as usize;
            let (u, v) = (r.next_f64() * 0.06 - 0.03, r.next_f64() * 0.06 - 0.03);
            let s = if f.is_multiple_of(2) { 0.03 } else { -0.03 };
            let mut p = match f / 2 {
                0 => [s, u, v],
                1 => [u, s, v],
                _ => [u, v, s],
            };
            p[0] += 0.5;
            p[2] += 0.03;
            for c in &mut p {
                *c += r.normal() * 0.002;
            }
            pts.push(p);
        }
        for _ in 0..200 {
            pts.push([r.next_f64(), r.next_f64() - 0.5, r.next_f64() * 0.5]);
        }
        pts
    }

    /// `n` points on the faces of a cube of half side `half` (metres) at (0.5, 0, 0.05),
    /// 0.5 mm noise, and 100 outliers in the workspace.
    fn cube_cloud(seed: u64, n: usize, half: f64) -> Vec<Point3> {
        let mut r = crate::rng::Rng::seed_from_u64(seed);
        let mut pts: Vec<Point3> = (0..n)
            .map(|_| {
                let f = r.below(6) as usize;
                let (u, v) = (
                    half * (2.0 * r.next_f64() - 1.0),
                    half * (2.0 * r.next_f64() - 1.0),
                );
                let s = if f.is_multiple_of(2) { half } else { -half };
                let p = match f / 2 {
                    0 => [s, u, v],
                    1 => [u, s, v],
                    _ => [u, v, s],
                };
                [
                    0.5 + p[0] + 0.0005 * r.normal(),
                    p[1] + 0.0005 * r.normal(),
                    0.05 + p[2] + 0.0005 * r.normal(),
                ]
            })
            .collect();
        pts.extend((0..100).map(|_| {
            [
                0.3 + 0.4 * r.next_f64(),
                0.4 * r.next_f64() - 0.2,
                0.3 * r.next_f64(),
            ]
        }));
        pts
    }

    /// One pipeline fed frames of different sizes, on both radius-stage paths, with a
    /// frame returned whole and a failing one in between, gives every frame exactly what
    /// a fresh pipeline gives it: no reused buffer carries anything into the next frame.
    #[test]
    fn reused_buffers_never_leak_between_frames() {
        let cfg = PerceptionConfig::default();
        let dense = cube_cloud(5, 30_000, 0.02);
        let sparse = cube_cloud(6, 12_000, 0.045);
        let mut blob = crate::rng::Rng::seed_from_u64(7);
        let small: Vec<Point3> = (0..300)
            .map(|_| {
                [
                    0.5 + 0.004 * blob.normal(),
                    0.004 * blob.normal(),
                    0.05 + 0.004 * blob.normal(),
                ]
            })
            .collect();
        let outside = vec![[5.0, 0.0, 0.0]; 50];
        let on_sor_grid = |p: &DenoisePipeline| {
            let (h, cell) = (p.sor.grid().h, cell_size(cfg.ror.radius_m));
            h <= cell && h >= SOR_GRID_MIN_CELL * cell
        };
        let mut reused = DenoisePipeline::new(&cfg).unwrap();
        let frames = [
            &dense, &sparse, &small, &outside, &sparse, &dense, &small, &dense,
        ];
        for (i, frame) in frames.iter().enumerate() {
            let fresh = DenoisePipeline::new(&cfg).unwrap().run(frame, None);
            let got = reused.run(frame, None);
            match (&got, &fresh) {
                (Ok(a), Ok(b)) => {
                    assert_eq!(a.points, b.points, "frame {i}");
                    assert_eq!(a.report.points_after, b.report.points_after, "frame {i}");
                }
                (Err(a), Err(b)) => assert_eq!(a, b, "frame {i}"),
                _ => panic!(
                    "frame {i}: {:?} against a fresh pipeline's {:?}",
                    got.is_ok(),
                    fresh.is_ok()
                ),
            }
            if std::ptr::eq(*frame, &dense) {
                assert!(
                    on_sor_grid(&reused),
                    "the dense cube runs on the statistical grid"
                );
                assert_eq!(got.unwrap().points.len(), 512);
            } else if std::ptr::eq(*frame, &sparse) {
                assert!(
                    !on_sor_grid(&reused),
                    "the sparse cube builds a radius grid"
                );
                assert_eq!(got.unwrap().points.len(), 512);
            } else if std::ptr::eq(*frame, &small) {
                let n = got.unwrap().points.len();
                assert!(n > 0 && n < 512, "{n} points, returned whole");
            } else {
                assert_eq!(got.unwrap_err(), FilterError::Empty { stage: "crop" });
            }
        }
    }

    #[test]
    fn denoises_to_512_surface_points_deterministically() {
        let pts = noisy_box(1);
        let cfg = PerceptionConfig::default();
        let mut p = DenoisePipeline::new(&cfg).unwrap();
        let wall = Instant::now();
        let a = p.run(&pts, None).unwrap();
        // The stages are consecutive intervals of the run: their times add up to no more
        // than its wall time (a stage timed from an earlier start would not).
        let staged: Duration = a.report.time.iter().sum();
        assert!(staged <= wall.elapsed(), "{:?}", a.report.time);
        assert_eq!(a.points.len(), 512);
        for q in &a.points {
            assert!((q[0] - 0.5).abs() < 0.04 && q[1].abs() < 0.04 && (q[2] - 0.03).abs() < 0.04);
        }
        let b = DenoisePipeline::new(&cfg).unwrap().run(&pts, None).unwrap();
        assert_eq!(a.points, b.points);
        assert!(a.report.points_after[0] < pts.len());
        assert_eq!(a.report.points_after[1], a.report.points_after[0].min(8192));
    }

    #[test]
    fn small_or_empty_results() {
        let cfg = PerceptionConfig::default();
        let mut p = DenoisePipeline::new(&cfg).unwrap();
        assert_eq!(
            p.run(&[[10.0, 0.0, 0.0]], None).unwrap_err(),
            FilterError::Empty { stage: "crop" }
        );
        // A dense 200-point blob: fewer than 512 points survive, all returned.
        let mut r = crate::rng::Rng::seed_from_u64(3);
        let blob: Vec<Point3> = (0..200)
            .map(|_| {
                [
                    0.5 + r.normal() * 0.003,
                    r.normal() * 0.003,
                    0.1 + r.normal() * 0.003,
                ]
            })
            .collect();
        let out = p.run(&blob, None).unwrap();
        assert!(out.points.len() <= 200 && out.points.len() > 150);
    }

    /// The standalone stages after the downsample, composed as the pipeline runs them.
    fn standalone(ds: &[Point3], cfg: &PerceptionConfig) -> Result<Vec<Point3>, FilterError> {
        use crate::perception::{
            dbscan::dbscan, ror::radius_outlier_removal, sor::statistical_outlier_removal,
        };
        let (s, r, d) = (cfg.sor, cfg.ror, cfg.dbscan);
        let sor = select(
            ds,
            &statistical_outlier_removal(ds, s.neighbors, s.std_ratio)?,
        );
        if sor.is_empty() {
            return Err(FilterError::Empty { stage: "sor" });
        }
        let ror = select(
            &sor,
            &radius_outlier_removal(&sor, r.radius_m, r.min_points)?,
        );
        if ror.is_empty() {
            return Err(FilterError::Empty { stage: "ror" });
        }
        let labels = dbscan(&ror, d.eps_m, d.min_points)?;
        let best = largest_cluster(&labels).ok_or(FilterError::Empty { stage: "dbscan" })?;
        let cluster: Vec<Point3> = ror
            .iter()
            .zip(&labels)
            .filter(|(_, l)| **l == best)
            .map(|(q, _)| *q)
            .collect();
        if cluster.len() <= cfg.fps.points {
            return Ok(cluster);
        }
        let mut idx = FarthestPointSampler::default().sample(&cluster, cfg.fps.points, 0)?;
        idx.sort_unstable();
        Ok(select(&cluster, &idx))
    }

    /// Thin and nearly coincident clouds have tiny kNN cells: the radius stages must not
    /// run on that grid (its reach would be millions of cells), and the results are the
    /// standalone stages'.
    #[test]
    fn thin_and_coincident_clouds_match_the_standalone_stages() {
        let line: Vec<Point3> = (0..10)
            .map(|i| [0.5 + i as f64 * 1e-6, 0.0, 0.03])
            .collect();
        let mut r = crate::rng::Rng::seed_from_u64(6);
        let patch: Vec<Point3> = (0..50)
            .map(|_| [0.5 + r.next_f64() * 0.002, r.next_f64() * 0.0015, 0.03])
            .collect();
        let blob: Vec<Point3> = (0..300)
            .map(|_| {
                [
                    0.5 + r.normal() * 1e-4,
                    r.normal() * 1e-4,
                    0.03 + r.normal() * 1e-4,
                ]
            })
            .collect();
        let cfg = PerceptionConfig::default();
        for (name, cloud) in [("line", &line), ("patch", &patch), ("blob", &blob)] {
            let mut p = DenoisePipeline::new(&cfg).unwrap();
            let got = p
                .denoise_downsampled(cloud, None, StageReport::default())
                .map(|o| o.points);
            assert_eq!(got, standalone(cloud, &cfg), "{name}");
        }
    }

    /// The pipeline's counts decided by the statistical filter's k-th distances must give
    /// the standalone stages' results, point for point.
    #[test]
    fn bounded_counts_agree_with_standalone_stages() {
        use crate::perception::{
            dbscan::dbscan, ror::radius_outlier_removal, sor::statistical_outlier_removal,
        };
        // Runs on a radius grid of their own, and on the statistical filter's grid.
        let mut paths = [0; 2];
        for seed in 0..4 {
            let mut pts = noisy_box(seed);
            // a second, sparser object and a thin bridge make several clusters and borders
            let mut r = crate::rng::Rng::seed_from_u64(seed + 100);
            for _ in 0..800 {
                pts.push([
                    0.62 + r.normal() * 0.01,
                    0.1 + r.normal() * 0.01,
                    0.05 + r.normal() * 0.01,
                ]);
            }
            let mut cfg = PerceptionConfig::default();
            cfg.downsample.max_points = 4000;
            for (eps, m, rr, rm) in [
                (0.01, 10, 0.01, 16),
                (0.006, 5, 0.004, 3),
                (0.02, 19, 0.02, 19),
            ] {
                cfg.dbscan.eps_m = eps;
                cfg.dbscan.min_points = m;
                cfg.ror.radius_m = rr;
                cfg.ror.min_points = rm;
                let mut p = DenoisePipeline::new(&cfg).unwrap();
                let crop = crop_indices(&pts, cfg.crop.min_m, cfg.crop.max_m).unwrap();
                let cropped = select(&pts, &crop);
                let ds = select(&cropped, &random_subset(cropped.len(), 4000, 0));
                let sor = select(&ds, &statistical_outlier_removal(&ds, 20, 2.0).unwrap());
                let ror = select(&sor, &radius_outlier_removal(&sor, rr, rm).unwrap());
                let labels = dbscan(&ror, eps, m).unwrap();
                let Some(best) = largest_cluster(&labels) else {
                    continue;
                };
                let cluster: Vec<Point3> = ror
                    .iter()
                    .zip(&labels)
                    .filter(|(_, l)| **l == best)
                    .map(|(q, _)| *q)
                    .collect();
                let out = p
                    .denoise_downsampled(&ds, None, StageReport::default())
                    .unwrap();
                let on_sor_grid = eps == rr
                    && RadiusSearch::for_grid(p.sor.grid(), rr, "r")
                        .unwrap()
                        .cell_within;
                paths[usize::from(on_sor_grid)] += 1;
                assert_eq!(
                    out.report.points_after[3],
                    ror.len(),
                    "seed {seed} eps {eps}"
                );
                assert_eq!(
                    out.report.points_after[5],
                    cluster.len(),
                    "seed {seed} eps {eps}"
                );
                let expected = if cluster.len() <= cfg.fps.points {
                    cluster
                } else {
                    let mut idx = FarthestPointSampler::default()
                        .sample(&cluster, cfg.fps.points, 0)
                        .unwrap();
                    idx.sort_unstable();
                    select(&cluster, &idx)
                };
                assert_eq!(out.points, expected, "seed {seed} eps {eps}");
            }
        }
        assert!(paths[0] > 0 && paths[1] > 0, "both paths ran: {paths:?}");
    }

    #[test]
    fn nearest_to_tracked_picks_the_other_object() {
        let mut pts = noisy_box(2);
        let mut r = crate::rng::Rng::seed_from_u64(4);
        for _ in 0..3000 {
            pts.push([
                0.7 + r.normal() * 0.01,
                0.15 + r.normal() * 0.01,
                0.1 + r.normal() * 0.01,
            ]);
        }
        let mut cfg = PerceptionConfig::default();
        cfg.dbscan.keep = ClusterSelection::NearestToTracked;
        let mut p = DenoisePipeline::new(&cfg).unwrap();
        let near_blob = p.run(&pts, Some([0.7, 0.15, 0.1])).unwrap();
        let c = near_blob
            .points
            .iter()
            .fold([0.0; 3], |a, q| [a[0] + q[0], a[1] + q[1], a[2] + q[2]]);
        let n = near_blob.points.len() as f64;
        assert!((c[0] / n - 0.7).abs() < 0.01 && (c[1] / n - 0.15).abs() < 0.01);
        let largest = p.run(&pts, None).unwrap();
        assert_ne!(largest.points, near_blob.points);
    }
}
