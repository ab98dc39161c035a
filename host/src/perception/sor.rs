//! Statistical outlier removal with Open3D's exact semantics
//! (`PointCloud::RemoveStatisticalOutliers`, Open3D 0.20).
//!
//! For every point, `avg` is the mean Euclidean distance (metres) to its `k` nearest
//! neighbours **including the point itself** (its own distance 0 counts as one of the k;
//! with fewer than k points, all points are used). The squared distances are exactly
//! nanoflann's; their square roots are summed in the order the search finds them and
//! divided by the number of neighbours. (Open3D sums them in ascending order: the two sums
//! can differ in the last bit, which could change a decision only for a point within about
//! 1e-16 of the threshold, relatively; on the anchors and the live comparisons the kept
//! sets are identical.)
//!
//! Over the cloud (all sums sequential in input order, as Open3D):
//! - `mean = Σ avg_i (only avg_i > 0) / n`,
//! - `std = sqrt(Σ (avg_i − mean)² (only avg_i > 0) / (n − 1))`, the **sample** standard
//!   deviation (Bessel's correction),
//! - a point is kept iff `avg_i > 0` and `avg_i < mean + std_ratio · std` (**strict**).
//!
//! A consequence worth knowing: a point whose k nearest neighbours are all exact duplicates
//! of it has `avg = 0` and is removed, as in Open3D. Kept indices are returned ascending, so
//! the filter keeps the input order.
//!
//! How it is computed: the filter first takes every `avg` in f32 with a proven error bound
//! (the `knn` module's sums), bounds the threshold's error from those bounds, and decides
//! every point whose interval lies on one side of the threshold's interval. The intervals
//! are nanometres wide, so that decides every point of a real cloud; if one is left
//! undecided, the exact f64 search decides them all. Either way the kept set is the exact
//! semantics' one. Both leave a bound of every point's k-th distance, which the pipeline's
//! later stages use (`count_bounds`).

use super::Point3;
use super::error::FilterError;
use super::grid::Grid;
use super::knn::{Knn, MeanDistance, knn_cell_size};

/// How far above the snapping cell size a kNN cell is snapped down to it (see
/// [`StatisticalOutlierFilter::snap_cells_to`]).
const SNAP_ABOVE: f64 = 1.1;

/// Reusable state of the statistical outlier filter.
#[derive(Debug, Default, Clone)]
pub struct StatisticalOutlierFilter {
    /// A cell size (metres) the kNN cells are snapped down to from at most
    /// [`SNAP_ABOVE`] times it (see [`Self::snap_cells_to`]).
    snap_cell_m: Option<f64>,
    grid: Grid,
    probe: Grid,
    knn: Knn,
    avg: Vec<f64>,
    bounded: Vec<MeanDistance>,
}

impl StatisticalOutlierFilter {
    /// Indices (ascending) of the points kept with `neighbors` nearest neighbours (self
    /// included) and `std_ratio` standard deviations.
    pub fn run(
        &mut self,
        points: &[Point3],
        neighbors: usize,
        std_ratio: f64,
    ) -> Result<Vec<usize>, FilterError> {
        let mut kept = Vec::new();
        self.run_into(points, neighbors, std_ratio, &mut kept)?;
        Ok(kept)
    }

    /// [`Self::run`] into `kept` (cleared first), so that a caller running every frame
    /// reuses one buffer.
    pub fn run_into(
        &mut self,
        points: &[Point3],
        neighbors: usize,
        std_ratio: f64,
        kept: &mut Vec<usize>,
    ) -> Result<(), FilterError> {
        kept.clear();
        validate(neighbors, std_ratio)?;
        if points.is_empty() {
            return Ok(());
        }
        // A point has at most n neighbours (itself included), as in Open3D's k-d tree
        // search; clamping here also keeps buffers sized by k within the cloud's size.
        let neighbors = neighbors.min(points.len());
        self.build_grid(points, neighbors)?;
        // The f32 means decide every point unless one lies within their error of the
        // threshold (rare: the band is a few nanometres wide); then the exact search.
        self.bounded.clear();
        self.bounded.resize(points.len(), MeanDistance::default());
        self.knn
            .mean_distances(&self.grid, neighbors, &mut self.bounded);
        if keep_by_bounded_threshold(&self.bounded, std_ratio, kept) {
            return Ok(());
        }
        self.exact_means(neighbors);
        keep_by_threshold(&self.avg, std_ratio, kept);
        Ok(())
    }

    /// The grid of the last run (over its input points, by their indices).
    pub(crate) fn grid(&self) -> &Grid {
        &self.grid
    }

    /// After [`Self::run`] on `n` points: `out[i]` bounds input point `i`'s distance to its
    /// `min(neighbors, n)`-th nearest (metres, itself included) from above, up to the
    /// rounding [`super::count_bounds`] allows for; infinite where not known.
    pub(crate) fn kth_bounds(&self, out: &mut Vec<f64>) {
        out.clear();
        out.resize(self.grid.len(), f64::INFINITY);
        // Through a slice: stores through the vector reloaded its pointer and length.
        let out = out.as_mut_slice();
        for (&o, &b) in self.grid.orig.iter().zip(self.knn.kth_found()) {
            out[o as usize] = b;
        }
    }

    /// From now on, kNN cells a little larger than `cell_m` (up to [`SNAP_ABOVE`] times)
    /// are made `cell_m` (`None`: never). Only speed depends on it: a caller that searches
    /// radii on this filter's grid when its cells are at most `cell_m` (the pipeline's
    /// radius stages) then does so for clouds just above that size too, for a statistical
    /// filter a few per cent slower instead of a grid of its own.
    pub(crate) fn snap_cells_to(&mut self, cell_m: Option<f64>) {
        self.snap_cell_m = cell_m;
    }

    /// The kNN grid of `points`, with a cell size for `k` neighbours.
    fn build_grid(&mut self, points: &[Point3], k: usize) -> Result<(), FilterError> {
        let mut h = knn_cell_size(points, k, &mut self.probe);
        if let Some(cell) = self.snap_cell_m
            && h > cell
            && h <= SNAP_ABOVE * cell
        {
            h = cell;
        }
        self.grid.build(points, h)
    }

    /// Fills `avg` with every grid point's exact mean distance to its `k` nearest (self
    /// included).
    fn exact_means(&mut self, k: usize) {
        let n = self.grid.len();
        self.avg.clear();
        self.avg.resize(n, 0.0);
        let avg = &mut self.avg;
        let mut roots = Vec::with_capacity(k);
        self.knn.for_each_distances(&self.grid, k, |o, d2| {
            // Square roots first (vectorised), then the sum in order.
            roots.clear();
            roots.extend(d2.iter().map(|d| d.sqrt()));
            let mut sum = 0.0;
            for &r in &roots {
                sum += r;
            }
            avg[o as usize] = sum / d2.len() as f64;
        });
    }
}

/// The filter's parameters: at least one neighbour, a finite positive ratio.
fn validate(neighbors: usize, std_ratio: f64) -> Result<(), FilterError> {
    if neighbors == 0 {
        return Err(FilterError::InvalidParameter {
            name: "sor neighbors",
            reason: "must be at least 1".into(),
        });
    }
    if !(std_ratio.is_finite() && std_ratio > 0.0) {
        return Err(FilterError::InvalidParameter {
            name: "sor std_ratio",
            reason: format!("must be finite and > 0, got {std_ratio}"),
        });
    }
    Ok(())
}

/// Open3D's cloud-level threshold `mean + std_ratio · std` over the per-point mean
/// distances (all sums sequential in input order).
fn threshold(avg: impl Iterator<Item = f64> + Clone, n: usize, std_ratio: f64) -> f64 {
    // Every point has at least itself as a neighbour, so Open3D's "valid" count is n.
    let valid = n as f64;
    let mut sum = 0.0;
    for a in avg.clone() {
        if a > 0.0 {
            sum += a;
        }
    }
    let mean = sum / valid;
    let mut sq = 0.0;
    for a in avg {
        if a > 0.0 {
            sq += (a - mean) * (a - mean);
        }
    }
    // n = 1 gives 0/0 = NaN, so nothing passes the threshold: Open3D behaves the same.
    let std = (sq / (valid - 1.0)).sqrt();
    mean + std_ratio * std
}

/// Lanes of [`sum_in_lanes`].
const SUM_LANES: usize = 4;

/// `Σ f(m)` over `means`, in [`SUM_LANES`] interleaved lanes added pairwise at the end.
fn sum_in_lanes(means: &[MeanDistance], f: impl Fn(&MeanDistance) -> f64) -> f64 {
    let mut lanes = [0.0f64; SUM_LANES];
    let chunks = means.chunks_exact(SUM_LANES);
    for m in chunks.remainder() {
        lanes[0] += f(m);
    }
    for c in chunks {
        for (lane, m) in lanes.iter_mut().zip(c) {
            *lane += f(m);
        }
    }
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
}

/// [`threshold`] over the bounded means, its sums in lanes (see
/// [`keep_by_bounded_threshold`]). A term that Open3D skips (a mean of 0 or NaN) is added
/// as +0, which changes no sum.
fn threshold_in_lanes(means: &[MeanDistance], std_ratio: f64) -> f64 {
    let valid = means.len() as f64;
    let positive = |a: f64| if a > 0.0 { a } else { 0.0 };
    let mean = sum_in_lanes(means, |m| positive(m.mean)) / valid;
    let sq = sum_in_lanes(means, |m| {
        let a = m.mean;
        if a > 0.0 {
            (a - mean) * (a - mean)
        } else {
            0.0
        }
    });
    let std = (sq / (valid - 1.0)).sqrt();
    mean + std_ratio * std
}

/// Open3D's decision over the exact per-point mean distances.
/// Into `kept` (cleared first).
fn keep_by_threshold(avg: &[f64], std_ratio: f64, kept: &mut Vec<usize>) {
    let threshold = threshold(avg.iter().copied(), avg.len(), std_ratio);
    kept.clear();
    kept.extend(
        avg.iter()
            .enumerate()
            .filter(|&(_, &a)| a > 0.0 && a < threshold)
            .map(|(i, _)| i),
    );
}

/// Open3D's decision from means known within their error bounds, into `kept` (cleared
/// first); false, with `kept` to be discarded, if some point is not decided by them.
/// Every inexact mean is known to be > 0, so the set `V` of points in the sums is the
/// exact one. With `eᵢ` the bounds, the mean moves by at most
/// `dm = Σeᵢ / n`, the deviations `aᵢ − mean` (i in `V`) by `eᵢ + dm` each, so their
/// Euclidean norm by at most `‖e‖ + √n·dm` and the standard deviation by that over
/// `√(n − 1)`. Each side's threshold is n-term f64 sums: a relative `(4n + 16)·2⁻⁵³`
/// covers the rounding of both. Here the sums run in [`SUM_LANES`] interleaved lanes
/// (a sequential sum is one chain of dependent additions): each term then goes through
/// fewer roundings than in a sequential sum, so the same allowance covers them.
fn keep_by_bounded_threshold(
    means: &[MeanDistance],
    std_ratio: f64,
    kept: &mut Vec<usize>,
) -> bool {
    let n = means.len();
    let t = threshold_in_lanes(means, std_ratio);
    let sum_e = sum_in_lanes(means, |m| m.err);
    let sum_e2 = sum_in_lanes(means, |m| m.err * m.err);
    let nf = n as f64;
    let dm = sum_e / nf;
    let ds = if n > 1 {
        (sum_e2.sqrt() + nf.sqrt() * dm) / (nf - 1.0).sqrt()
    } else {
        0.0
    };
    let rounding = (4.0 * nf + 16.0) * (f64::EPSILON / 2.0);
    let dt = (dm + std_ratio * ds) * (1.0 + 1e-6) + rounding * t.abs();
    kept.clear();
    kept.reserve(n);
    for (i, m) in means.iter().enumerate() {
        if m.err == 0.0 && m.mean <= 0.0 {
            continue;
        }
        // NaN (a one-point cloud) decides nothing, like an interval across the threshold.
        let removed = m.mean - m.err > t + dt;
        if m.mean + m.err < t - dt {
            kept.push(i);
        } else if !removed {
            return false;
        }
    }
    true
}

/// One-shot statistical outlier removal; see the module docs for the exact semantics.
pub fn statistical_outlier_removal(
    points: &[Point3],
    neighbors: usize,
    std_ratio: f64,
) -> Result<Vec<usize>, FilterError> {
    StatisticalOutlierFilter::default().run(points, neighbors, std_ratio)
}

#[cfg(test)]
#[path = "sor_tests.rs"]
mod tests;
