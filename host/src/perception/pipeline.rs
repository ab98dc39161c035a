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

mod radius_stages;

use std::time::{Duration, Instant};

use super::Point3;
use super::config::{ClusterSelection, PerceptionConfig};
use super::crop::{crop_indices_into, random_subset_into, select};
use super::dbscan::{Dbscan, largest_cluster, nearest_cluster};
use super::error::FilterError;
use super::fps::FarthestPointSampler;
use super::radius::cell_size;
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

#[cfg(test)]
#[path = "pipeline_tests.rs"]
mod tests;
