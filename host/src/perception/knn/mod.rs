//! Exact k-nearest neighbours of every point of a cloud (the query points are the cloud
//! itself, so each point is its own neighbour at distance 0, as in Open3D).
//!
//! The work is organised by grid cell. The row slices of the 3×3×3 block of cells around a
//! cell are found once (nine hash look-ups) and read in place from the grid's sorted point
//! triples. Each query of the cell makes one pass over them that computes the squared
//! distances and keeps, without branches, those below a guess derived from the previous
//! query's k-th distance; the k smallest of those few are then picked around that guess.
//! The answer is exact when at least k values were kept (so the guess bounded the k-th
//! distance) and the k-th distance does not exceed the query's distance to the outside of
//! the block; otherwise the query is redone on the 5×5×5 block and, failing that, on every
//! cell within a proven bound ([`fallback`]). Isolated points (fewer than k in the block)
//! are deferred to the end, where the known k-th distances of the others bound theirs.
//! Squared distances use [`dist2`]'s summation order, so they equal nanoflann's (Open3D's
//! k-d tree) bit for bit.

mod block32;
mod cell_boxes;
mod fallback;
mod gather;
mod lane_groups;
mod select;
mod sums;

use super::Point3;
use super::grid::{Grid, dist2};
use block32::{Block32, Relative32, RunBlock};
use cell_boxes::CellBoxes;
pub(crate) use sums::MeanDistance;

/// Relative safety margin on distances derived from cell boundaries, far above the rounding
/// error of cell assignment, so that a bound never excludes a point it should not.
const BOUND_MARGIN: f64 = 1e-9;
/// The first pass keeps squared distances up to `SLACK²` times the previous query's k-th.
const SLACK: f64 = 1.2;
/// Target point-weighted occupancy of a kNN cell, in units of k (tuned on the anchors: the
/// block must usually hold the k nearest, and not many more points; 0.55 made the
/// pipeline's statistical filter about 5 % faster than 0.5 on both objects, 0.6 and more
/// were slower on A).
const KNN_OCCUPANCY: f64 = 0.55;
/// Values moved one by one after the partition; beyond that, a quickselect.
const FEW: usize = 8;

/// Reusable buffers of the all-kNN search.
#[derive(Debug, Default, Clone)]
pub(crate) struct Knn {
    /// The gathered block's points (structure of arrays) and their sorted positions.
    bx: Vec<f64>,
    by: Vec<f64>,
    bz: Vec<f64>,
    bp: Vec<u32>,
    /// Values kept by the last pass; after selection the first k are the answer.
    near_d: Vec<f64>,
    near_p: Vec<u32>,
    n_near: usize,
    /// Scratch of the selection.
    tmp_d: Vec<f64>,
    tmp_p: Vec<u32>,
    pairs: Vec<(f64, u32)>,
    /// Row slices `(start, end)` of the current cell's 3×3×3 block, and their total.
    spans: [(usize, usize); 9],
    n_spans: usize,
    block_len: usize,
    /// The f32 block and the cell boxes of isolated queries (boxes built on the first).
    b32: Block32,
    /// The f32 5×5×5 block of a sums query whose 3×3×3 block could not prove it.
    b32_wide: Block32,
    /// The sums' blocks of a whole run of cells (small grids, see [`RunBlock`]).
    run: RunBlock,
    /// The grid's points in f32, which the sums' blocks copy.
    rel: Relative32,
    /// The sums of the current run's queries, eight at a time (AVX2 and FMA builds).
    lanes: lane_groups::LaneRun,
    boxes: CellBoxes,
    /// k-th distance (metres) of every sorted point found so far (infinite: not yet).
    kth_at: Vec<f64>,
    /// Isolated points (sorted positions), searched after the others.
    deferred: Vec<u32>,
    /// Row slices of the cells within an isolated query's bound.
    far_spans: Vec<(usize, usize)>,
    /// Whether the current search reports neighbour positions.
    with_pos: bool,
}

/// A cell size for the kNN grid. Only speed depends on it: the 3×3×3 block around a cell
/// should usually contain the k nearest of its points (cells not much smaller than the k-th
/// distance) and not many more points (cells not much larger).
///
/// Estimated from the occupancy of a probe grid over every 4th point: on a surface-like
/// cloud the point-weighted occupancy grows as h², which gives the cell size at which it
/// equals `KNN_OCCUPANCY · k`.
pub(crate) fn knn_cell_size(points: &[Point3], k: usize, probe: &mut Grid) -> f64 {
    const STRIDE: usize = 4;
    let n = points.len();
    let Ok((lo, hi)) = super::bounds::bounds(points) else {
        return 1.0;
    };
    // The cube root of the volume per point, taken axis by axis: the volume itself
    // overflows for clouds beyond about 1e102 m (coordinates are accepted up to 1e150).
    let side: f64 = (0..3).map(|a| (hi[a] - lo[a]).max(1e-9).cbrt()).product();
    let h0 = (0.5 * side / (n.max(1) as f64).cbrt()).max(1e-9);
    if n < 64 {
        return h0;
    }
    let mut sample = std::mem::take(&mut probe.sample);
    sample.clear();
    sample.extend(points.iter().step_by(STRIDE).copied());
    // Unbiased estimate of the full cloud's point-weighted occupancy sum(c^2)/n from the
    // subsample's counts: E[c_s (c_s - 1)] = p^2 c (c - 1) with p = 1/STRIDE.
    let pairs = probe.occupancy_pairs(&sample, h0);
    let p = sample.len() as f64 / n as f64;
    probe.sample = sample;
    let Ok(pairs) = pairs else {
        return h0;
    };
    let w = 1.0 + pairs / (p * p * n as f64);
    let target = (k as f64 * KNN_OCCUPANCY).max(1.0);
    (h0 * (target / w).sqrt()).clamp(h0 / 16.0, h0 * 8.0)
}

impl Knn {
    /// After a search or [`Self::mean_distances`] over `grid`: per sorted point, an upper
    /// bound of its exact k-th distance (metres), or the root of the computed k-th squared
    /// distance for exact answers (within a few units in the last place of the exact
    /// one); infinite where the search did not record one.
    pub fn kth_found(&self) -> &[f64] {
        &self.kth_at
    }

    /// Calls `visit(orig_index, d2, pos)` once for every point of `grid`, with the squared
    /// distances and grid positions of its `min(k, n)` nearest neighbours, in unspecified
    /// order (the point itself among them; `grid.orig[pos]` is a neighbour's original
    /// index). Among neighbours at exactly the k-th distance, which ones are returned is
    /// unspecified; the distances are not.
    pub fn for_each(&mut self, grid: &Grid, k: usize, visit: impl FnMut(u32, &[f64], &[u32])) {
        self.with_pos = true;
        self.search(grid, k, visit);
    }

    /// Like [`Self::for_each`] with distances only (the positions slice is empty), which
    /// saves moving them around.
    pub fn for_each_distances(
        &mut self,
        grid: &Grid,
        k: usize,
        mut visit: impl FnMut(u32, &[f64]),
    ) {
        self.with_pos = false;
        self.search(grid, k, |o, d, _| visit(o, d));
    }

    fn search(&mut self, grid: &Grid, k: usize, mut visit: impl FnMut(u32, &[f64], &[u32])) {
        let k = k.min(grid.len());
        if k == 0 {
            return;
        }
        self.boxes.invalidate();
        self.kth_at.clear();
        self.kth_at.resize(grid.len(), f64::INFINITY);
        self.deferred.clear();
        // The previous query and its k-th distance: the k-th distance is 1-Lipschitz, so
        // `prev_kth + |q - prev|` bounds the current one.
        let mut prev: Option<(Point3, f64)> = None;
        for cell in &grid.cells {
            let c = cell.c;
            self.row_spans(grid, c);
            let (lo, hi) = block_bounds(grid, c, 1);
            for s in cell.start as usize..cell.end as usize {
                let q = grid.point(s);
                let Some(kth2) = self.block_query(grid, q, c, (lo, hi), k, prev) else {
                    self.deferred.push(s as u32);
                    continue;
                };
                prev = Some((q, kth2.sqrt()));
                self.kth_at[s] = kth2.sqrt();
                let (d2, pos) = self.answer(k);
                visit(grid.orig[s], d2, pos);
            }
        }
        for i in 0..self.deferred.len() {
            let s = self.deferred[i] as usize;
            let kth2 = self.isolated(grid, s, k);
            self.kth_at[s] = kth2.sqrt();
            let (d2, pos) = self.answer(k);
            visit(grid.orig[s], d2, pos);
        }
    }

    /// Exact k nearest of grid point `q` of cell `c` (whose 3×3×3 block's rows are in
    /// `spans` and whose metric bounds are `block`), left in `near`; returns the k-th
    /// squared distance, or `None` for an isolated point (to be deferred). `prev` is an
    /// earlier query with an upper bound of its k-th distance.
    #[inline]
    fn block_query(
        &mut self,
        grid: &Grid,
        q: Point3,
        c: [i64; 3],
        block: ([f64; 3], [f64; 3]),
        k: usize,
        prev: Option<(Point3, f64)>,
    ) -> Option<f64> {
        let margin = BOUND_MARGIN * grid.h;
        let mut kth2 = f64::INFINITY;
        let (guess2, bound2) = match prev {
            Some((p, kth)) => {
                let b = (kth + dist2(p, q).sqrt()) * (1.0 + BOUND_MARGIN);
                (kth * kth, b * b)
            }
            None => (f64::INFINITY, f64::INFINITY),
        };
        if self.block_len >= k {
            // A tight guess first; if it keeps fewer than k values, the proven bound.
            let mut th = (guess2 * (SLACK * SLACK)).min(bound2);
            self.pass_rows(grid, q, th);
            if self.n_near < k && th < bound2 {
                th = bound2;
                self.pass_rows(grid, q, th);
            }
            if self.n_near >= k {
                // Counts grow about linearly with d² on a surface: this query's own
                // estimate of its k-th is a better pivot than the previous k-th.
                let pivot = if th.is_finite() {
                    th * k as f64 / self.n_near as f64
                } else {
                    guess2
                };
                kth2 = self.select(k, pivot);
            }
        }
        if kth2 > guarantee2(q, block.0, block.1, margin) {
            kth2 = self.fallback(grid, q, c, k, kth2)?;
        }
        Some(kth2)
    }

    /// The last query's answer: its k nearest squared distances, and their grid positions
    /// when the search reports them (else empty).
    fn answer(&self, k: usize) -> (&[f64], &[u32]) {
        let pos: &[u32] = if self.with_pos {
            &self.near_p[..k]
        } else {
            &[]
        };
        (&self.near_d[..k], pos)
    }

    /// The row slices of the 3×3×3 block of cells around `c` (read in place).
    fn row_spans(&mut self, grid: &Grid, c: [i64; 3]) {
        self.n_spans = 0;
        self.block_len = 0;
        for dz in -1..=1 {
            for dy in -1..=1 {
                if let Some((s0, e0)) = grid.row_span(c[0] - 1, c[0] + 1, c[1] + dy, c[2] + dz) {
                    self.spans[self.n_spans] = (s0, e0);
                    self.n_spans += 1;
                    self.block_len += e0 - s0;
                }
            }
        }
    }

    /// One fused pass (as the fallback's) over the block's row slices in the grid itself
    /// (no copy): squared distances to `q`, keeping (branch-free) those at most `th`.
    #[inline]
    fn pass_rows(&mut self, grid: &Grid, q: Point3, th: f64) {
        let n = self.block_len;
        if self.near_d.len() < n + 1 {
            self.near_d.resize(n + 1, 0.0);
            self.near_p.resize(n + 1, 0);
        }
        let nd = &mut self.near_d[..n + 1];
        let np = &mut self.near_p[..n + 1];
        let mut m = 0usize;
        for &(s0, e0) in &self.spans[..self.n_spans] {
            let pts = &grid.pts[s0..e0];
            if self.with_pos {
                for (s, &p) in (s0 as u32..).zip(pts) {
                    let d = dist2(p, q);
                    // m <= items seen so far < n + 1.
                    nd[m] = d;
                    np[m] = s;
                    m += usize::from(d <= th);
                }
            } else {
                for &p in pts {
                    let d = dist2(p, q);
                    nd[m] = d;
                    m += usize::from(d <= th);
                }
            }
        }
        self.n_near = m;
    }
}

/// Metric bounds of the block of cells `c - r ..= c + r`; a side on the grid's border is
/// infinite because no point lies beyond it.
fn block_bounds(grid: &Grid, c: [i64; 3], r: i64) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::NEG_INFINITY; 3];
    let mut hi = [f64::INFINITY; 3];
    for a in 0..3 {
        if c[a] - r > 0 {
            lo[a] = grid.cell_lo(c[a] - r, a);
        }
        if c[a] + r < grid.dims[a] - 1 {
            hi[a] = grid.cell_lo(c[a] + r + 1, a);
        }
    }
    (lo, hi)
}

/// Squared distance from `q` (inside the block) to the block's outside, shrunk by the
/// margin: any point outside the block is at least this far.
#[inline]
fn guarantee2(q: Point3, lo: [f64; 3], hi: [f64; 3], margin: f64) -> f64 {
    let mut g = f64::INFINITY;
    for a in 0..3 {
        g = g.min(q[a] - lo[a]).min(hi[a] - q[a]);
    }
    let g = g - margin;
    if g > 0.0 { g * g } else { -1.0 }
}

/// A regular lattice of `n[0] × n[1] × n[2]` points `step` metres apart (tests: many
/// neighbours at exactly equal distances).
#[cfg(test)]
pub(super) fn lattice(n: [usize; 3], step: f64) -> Vec<Point3> {
    let mut pts = Vec::new();
    for i in 0..n[0] {
        for j in 0..n[1] {
            for l in 0..n[2] {
                pts.push([i as f64 * step, j as f64 * step, l as f64 * step]);
            }
        }
    }
    pts
}

/// `n` seeded points on a sphere shell of `radius` around `(c, c, c)`, with Gaussian
/// noise of `noise` metres per axis (tests: an object-sized surface whose grid is read
/// run by run).
#[cfg(test)]
pub(super) fn shell(
    r: &mut crate::rng::Rng,
    n: usize,
    c: f64,
    radius: f64,
    noise: f64,
) -> Vec<Point3> {
    (0..n)
        .map(|_| {
            let v = [r.normal(), r.normal(), r.normal()];
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-9);
            std::array::from_fn(|a| c + radius * v[a] / len + noise * r.normal())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(points: &[Point3], i: usize, k: usize) -> Vec<f64> {
        let mut d: Vec<f64> = points.iter().map(|p| dist2(points[i], *p)).collect();
        d.sort_by(f64::total_cmp);
        d.truncate(k);
        d
    }

    #[test]
    fn matches_brute_force_on_mixed_density_cloud() {
        let mut r = crate::rng::Rng::seed_from_u64(11);
        let mut pts: Vec<Point3> = (0..1500)
            .map(|_| [r.next_f64() * 0.1, r.next_f64() * 0.1, 0.002 * r.normal()])
            .collect();
        // isolated outliers far from the sheet
        for _ in 0..20 {
            pts.push([r.next_f64() * 2.0 - 1.0, r.next_f64(), r.next_f64() * 3.0]);
        }
        // exact duplicates
        pts.push(pts[3]);
        pts.push(pts[3]);
        for k in [1, 5, 20, 30] {
            let mut probe = Grid::default();
            for h in [knn_cell_size(&pts, k, &mut probe), 0.002, 0.05] {
                let mut g = Grid::default();
                g.build(&pts, h).unwrap();
                let mut knn = Knn::default();
                let mut count = 0;
                knn.for_each(&g, k, |o, d2, pos| {
                    count += 1;
                    let mut d = d2.to_vec();
                    d.sort_by(f64::total_cmp);
                    assert_eq!(d, brute(&pts, o as usize, k), "point {o} k {k} h {h}");
                    for (&d, &p) in d2.iter().zip(pos) {
                        assert_eq!(dist2(pts[o as usize], g.point(p as usize)), d);
                    }
                });
                assert_eq!(count, pts.len());
            }
        }
    }

    #[test]
    fn ties_at_the_kth_distance_are_exact() {
        // A lattice: many neighbours at exactly equal distances.
        let pts = lattice([12, 12, 3], 0.01);
        for k in [2, 7, 9, 20] {
            for h in [0.01, 0.013, 0.031] {
                let mut g = Grid::default();
                g.build(&pts, h).unwrap();
                let mut knn = Knn::default();
                knn.for_each(&g, k, |o, d2, _| {
                    let mut d = d2.to_vec();
                    d.sort_by(f64::total_cmp);
                    assert_eq!(d, brute(&pts, o as usize, k), "point {o} k {k} h {h}");
                });
            }
        }
    }

    #[test]
    fn small_clouds_return_all_points() {
        let pts = vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 3.0, 0.0]];
        let mut g = Grid::default();
        g.build(&pts, 0.1).unwrap();
        let mut knn = Knn::default();
        knn.for_each(&g, 10, |o, d2, _| {
            let mut d = d2.to_vec();
            d.sort_by(f64::total_cmp);
            assert_eq!(d, brute(&pts, o as usize, 3));
        });
    }
}
