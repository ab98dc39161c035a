//! The slow path of a kNN query whose 3×3×3 block answer is not provably exact.
//!
//! First the 5×5×5 block, cut to the cells within the block's k-th distance (a query near
//! the side of its cell). Failing that, and for isolated points (the block held fewer
//! than k points: they are deferred to the end of the search, when the k-th distances of
//! the other points are known), every occupied cell is bounded in one vectorised pass over
//! the cell boxes (cell units, f32 with a margin), a proven bound of the k-th distance is
//! taken (the k-th distance is 1-Lipschitz: `kth(p) + |q − p|` for a point `p` of the
//! nearest cell, else the farthest corners of the nearest boxes), and all cells within it
//! are searched on the f32 block of [`super::block32`].

use super::cell_boxes::{BOX_SLACK, LANES};
use super::{BOUND_MARGIN, Knn, block_bounds, guarantee2};
use crate::perception::Point3;
use crate::perception::grid::{Grid, dist2};
use glam::Vec4;

/// Lanes of one SSE register of f32.
const SSE: usize = 4;

impl Knn {
    /// Redoes one query whose block answer was not provably exact; `bound2` is an upper
    /// bound of its k-th squared distance. Returns the k-th squared distance with the
    /// answer in `near`, or `None` (the point is isolated) when `bound2` is infinite.
    pub(super) fn fallback(
        &mut self,
        grid: &Grid,
        q: Point3,
        c: [i64; 3],
        k: usize,
        mut bound2: f64,
    ) -> Option<f64> {
        if !bound2.is_finite() {
            return None;
        }
        let margin = BOUND_MARGIN * grid.h;
        self.gather_reach(grid, None, q, c, 2, bound2);
        if self.bx.len() >= k {
            let (lo, hi) = block_bounds(grid, c, 2);
            self.pass(q, bound2);
            if self.n_near >= k {
                let kth2 = self.select(k, bound2);
                if kth2 <= guarantee2(q, lo, hi, margin) {
                    return Some(kth2);
                }
                bound2 = bound2.min(kth2);
            }
        }
        self.bound_boxes::<false>(grid, q);
        Some(self.within_bound(grid, q, c, k, bound2))
    }

    /// The k nearest of an isolated grid point `s`, once the other points' k-th distances
    /// (`kth_at`, infinite where unknown) are known.
    pub(super) fn isolated(&mut self, grid: &Grid, s: usize, k: usize) -> f64 {
        let q = grid.point(s);
        let c = grid.cell_of(q);
        let bound2 = self.isolated_bound(grid, q, k);
        self.within_bound(grid, q, c, k, bound2)
    }

    /// Bounds the cell boxes for `q` (see [`CellBoxes::bound`]); returns the Lipschitz
    /// bound (cell units) with `LIPSCHITZ`.
    fn bound_boxes<const LIPSCHITZ: bool>(&mut self, grid: &Grid, q: Point3) -> f32 {
        if self.boxes.cells != grid.cells.len() {
            self.boxes.build(grid);
        }
        self.boxes.bound::<LIPSCHITZ>(Self::cell_units(grid, q))
    }

    /// `q` in cell units from the grid's origin.
    fn cell_units(grid: &Grid, q: Point3) -> [f32; 3] {
        std::array::from_fn(|a| ((q[a] - grid.origin[a]) / grid.h) as f32)
    }

    /// A bound (metres²) of the k-th squared distance of `q` from the boxes' farthest
    /// corners: doubling from the nearest other box's gap plus two cells until k points
    /// are reached, then narrowed by bisection. Uses the last [`Self::bound_boxes`].
    fn corner_bound(&mut self, grid: &Grid, q: Point3, k: usize) -> f64 {
        self.boxes.upper(Self::cell_units(grid, q));
        let b = &self.boxes;
        let near = b.lb[..b.cells]
            .iter()
            .fold(f32::INFINITY, |m, &v| if v > 1.0 { m.min(v) } else { m });
        let near = if near.is_finite() { near.sqrt() } else { 0.0 };
        let mut t = (near + 2.0) * (near + 2.0);
        let mut lo = 0.0f32;
        while t < f32::MAX && (b.points_within(t) as usize) < k {
            lo = t;
            t = (t * 2.0).min(f32::MAX);
        }
        for _ in 0..2 {
            let mid = 0.5 * (lo + t);
            if b.points_within(mid) as usize >= k {
                t = mid;
            } else {
                lo = mid;
            }
        }
        if t >= f32::MAX {
            return f64::INFINITY;
        }
        f64::from(t) * (1.0 + 1e-5) * grid.h * grid.h
    }

    /// Exact k nearest of `q` given a proven bound of its k-th squared distance, over
    /// every cell whose box (bounded by the last [`Self::bound_boxes`]) is within it.
    pub(super) fn within_bound(
        &mut self,
        grid: &Grid,
        q: Point3,
        c: [i64; 3],
        k: usize,
        bound2: f64,
    ) -> f64 {
        let t = Self::box_threshold(grid, bound2);
        let reach = self.cells_within(grid, c, t);
        self.b32.begin(grid, c);
        for i in 0..self.far_spans.len() {
            let (s0, e0) = self.far_spans[i];
            self.b32.push_span(grid, s0, e0);
        }
        self.b32.finish(grid, reach);
        if self.b32.len() < k {
            return self.brute_force(grid, q, k);
        }
        self.query32(grid, q, k, bound2.min(f64::from(t) * grid.h * grid.h))
    }

    /// Collects in `far_spans` the points of the cells whose box (bounded by the last
    /// [`Self::bound_boxes`]) is within `t` (cell units²); returns how many cells from
    /// `c` they reach along any axis.
    pub(super) fn cells_within(&mut self, grid: &Grid, c: [i64; 3], t: f32) -> i64 {
        self.far_spans.clear();
        let mut reach = 0i64;
        // The bounds are tested LANES at a time into a bit mask (vector compares), and
        // only the few cells within are visited: a scan of every cell per isolated
        // point was a tenth of the statistical filter's query loop.
        let cells = &grid.cells;
        let tv = Vec4::splat(t);
        for (chunk_at, lbs) in (0..).step_by(LANES).zip(self.boxes.lb.chunks_exact(LANES)) {
            // Two compares and their sign masks (`movmskps`): left to LLVM, the mask was
            // built from eight scalar compares.
            let half = |j: usize| Vec4::from_slice(&lbs[j..j + SSE]).cmple(tv).bitmask();
            let mut within = half(0) | (half(SSE) << SSE);
            while within != 0 {
                let i = chunk_at + within.trailing_zeros() as usize;
                within &= within - 1;
                // The padding's far boxes are past the last cell.
                let Some(cell) = cells.get(i) else { break };
                // Cells next to each other in the grid's order are one span of points
                // (fewer, longer copies).
                let (s0, e0) = (cell.start as usize, cell.end as usize);
                match self.far_spans.last_mut() {
                    Some(last) if last.1 == s0 => last.1 = e0,
                    _ => self.far_spans.push((s0, e0)),
                }
                for a in 0..3 {
                    reach = reach.max((cell.c[a] - c[a]).abs());
                }
            }
        }
        reach
    }

    /// A proven bound (metres², possibly infinite) of the k-th squared distance of an
    /// isolated grid point `q`, once the other points' k-th distances are known; the
    /// cell boxes are left bounded for `q`.
    pub(super) fn isolated_bound(&mut self, grid: &Grid, q: Point3, k: usize) -> f64 {
        if self.boxes.cells != grid.cells.len() {
            self.boxes.build(grid);
        }
        if !self.boxes.kth_ready {
            self.boxes.known_kth(grid, &self.kth_at);
        }
        // kth(p) + |q − p| for the point of smallest known k-th distance of each cell.
        let bound = f64::from(self.bound_boxes::<true>(grid, q)) * (1.0 + 1e-5) * grid.h;
        if bound.is_finite() {
            bound * bound
        } else {
            self.corner_bound(grid, q, k)
        }
    }

    /// `bound2` (metres²) as a threshold on the f32 box bounds (cell units²), with the
    /// margin that covers their rounding.
    pub(super) fn box_threshold(grid: &Grid, bound2: f64) -> f32 {
        if bound2.is_finite() {
            ((bound2 / (grid.h * grid.h)) * (1.0 + 1e-5)).min(f64::from(f32::MAX)) as f32
                + BOX_SLACK
        } else {
            f32::MAX
        }
    }

    /// Every point in f64, for blocks f32 cannot represent (coordinates beyond 1e15).
    fn brute_force(&mut self, grid: &Grid, q: Point3, k: usize) -> f64 {
        self.clear_block();
        self.push_points(grid, None, 0, grid.len());
        self.pass(q, f64::INFINITY);
        self.select(k, f64::INFINITY)
    }

    /// One pass over the gathered points: squared distances to `q`, keeping (branch-free)
    /// those at most `th` in `near`.
    #[inline]
    fn pass(&mut self, q: Point3, th: f64) {
        let n = self.bx.len();
        if self.near_d.len() < n + 1 {
            self.near_d.resize(n + 1, 0.0);
            self.near_p.resize(n + 1, 0);
        }
        let nd = &mut self.near_d[..n + 1];
        let mut m = 0usize;
        let pts = self.bx.iter().zip(&self.by).zip(&self.bz);
        if self.with_pos {
            let np = &mut self.near_p[..n + 1];
            for (((&x, &y), &z), &p) in pts.zip(&self.bp) {
                let d = dist2([x, y, z], q);
                // m <= items seen so far < n + 1.
                nd[m] = d;
                np[m] = p;
                m += usize::from(d <= th);
            }
        } else {
            for ((&x, &y), &z) in pts {
                let d = dist2([x, y, z], q);
                nd[m] = d;
                m += usize::from(d <= th);
            }
        }
        self.n_near = m;
    }
}
