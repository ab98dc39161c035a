//! Mean distance of every point to its k nearest, for the statistical filter alone: in
//! f32 on the cell's gathered block (on small grids a window of its run's block, see
//! [`super::block32::RunBlock`]), with a proven error bound per point.
//!
//! The statistical filter only needs each point's mean k-nearest distance, not which
//! points are the neighbours. So the query never compacts its candidates: the f32 squared
//! distances to the block (see [`super::block32`]) are computed once, vectorised counts
//! move a threshold (interpolated, Illinois-weighted when one end stays) until exactly k
//! values (or a few more) are at most it, and one masked
//! pass sums their f32 square roots (in f64). Surplus values at the threshold are taken
//! off by value. A query whose 3×3×3 block cannot prove its answer is summed over its
//! 5×5×5 block; isolated points (fewer than k in their block) over the cells within a
//! proven bound. What that cannot prove either, clumps that counts cannot split and
//! means too close to 0 to be told from 0 go through the exact search (error 0).
//!
//! On AVX2 (and FMA) builds most queries of small grids are first answered eight at a
//! time, one query a lane ([`super::lane_groups`]), by the same counts, sums, proof and
//! error bound (the lane distances and sums round less: fused squares, no lane total).
//!
//! Error bound. The block origin is the grid's centre when the blocks are copied from
//! one f32 set (small grids), else the centre of the query's cell; either way `l` bounds
//! every offset in the block, the block's own offset from the origin included. With
//! `u = 2⁻²⁴`, offsets from the block origin bounded by `l` per axis
//! (the f64 offset, then f32 rounding: within `u·l(1 + 2⁻²⁸)` of the exact offset), a
//! difference of two coordinates is within `2ul′ + u·|δ|` of the exact difference
//! (`l′ = l(1 + 2⁻²⁸)`), so the f32 vector is within `2√3·ul′ + u·s` of the exact one in
//! length (`s` the exact distance). Its squared length carries `γ₃ ≤ 3.01u` relative
//! error, the root halves it and adds `u`: the f32 root is within `3.52u·s + 3.47u·l′` of
//! the exact distance, to first order. `5u(s + l)` bounds it with a wide margin. Picking
//! the k smallest of values each within `e` of the exact ones changes their sum by at most
//! `k·e`, with `e` taken at the largest distance involved (the k-th f32 distance plus `e`
//! bounds the exact k-th one). The summed roots carry `2u` relative error from the f32
//! additions of four roots per lane (the SSE kernels; two roots, `u`, in the AVX2 ones),
//! and `(k + 24)·2⁻⁵³` from the f64 accumulation (only the at most `k + SURPLUS` non-zero
//! terms round), the lane total (3 additions, 7 with AVX2's eight lanes) and at most
//! `SURPLUS` subtractions (relative to the sum before them): `k + 23` roundings at most.

use super::block32::Block32;
use super::lane_groups::GroupOutcome;
use super::{BOUND_MARGIN, Knn, block_bounds, guarantee2};
use crate::perception::Point3;
use crate::perception::grid::Grid;

/// `2⁻²⁴`, the unit roundoff of f32.
const U32: f64 = 1.0 / 16_777_216.0;
/// `2⁻⁵³`, the unit roundoff of f64.
const U64: f64 = f64::EPSILON / 2.0;
/// Count refinements of the threshold per query.
pub(super) const REFINE: usize = 16;
/// A threshold reached by at most this many more than k values is accepted.
const SLOP: usize = 2;
/// Beyond this many surplus values after the refinements, the query is searched exactly.
pub(super) const SURPLUS: usize = 8;
/// The first pass counts at these multiples of the previous k-th squared distance.
pub(super) const FIRST: [f32; 2] = [0.9, 1.25];
/// The first pass of an isolated point counts at these multiples of its proven bound of
/// the k-th squared distance, which exceeds it by about 5–20 % on the anchors (far
/// outliers: often a small clump, then a whole surface at nearly one distance, which
/// counts from 0 would approach slowly).
const FIRST_ISOLATED: [f32; 2] = [0.85, 1.0];

/// One point's mean k-nearest distance (metres) and a bound of its error (0: exact).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct MeanDistance {
    pub mean: f64,
    pub err: f64,
}

impl Knn {
    /// Fills `out[orig]` with the mean distance of every point of `grid` to its `k`
    /// nearest (itself included; all points when `k >= n`) and its error bound.
    pub fn mean_distances(&mut self, grid: &Grid, k: usize, out: &mut [MeanDistance]) {
        let k = k.min(grid.len());
        if k == 0 {
            return;
        }
        self.with_pos = false;
        self.boxes.invalidate();
        self.kth_at.clear();
        self.kth_at.resize(grid.len(), f64::INFINITY);
        self.deferred.clear();
        self.rel.build(grid);
        self.lanes.reset();
        let margin = BOUND_MARGIN * grid.h;
        let mut prev: Option<(Point3, f64)> = None;
        // Small grids read every cell's block from its run's block (no copy per cell and
        // no row look-ups per cell); the rows are then looked up only for the exact search.
        let by_runs = self.rel.usable();
        let mut run_end = 0;
        for (ci, cell) in grid.cells.iter().enumerate() {
            let c = cell.c;
            let block = block_bounds(grid, c, 1);
            let (s0, s1) = (cell.start as usize, cell.end as usize);
            if by_runs && ci >= run_end {
                run_end = run_end_of(grid, ci);
                self.run.gather(grid, &self.rel, ci, run_end);
                self.lane_run(grid, ci, run_end, k, out);
            }
            if self.lanes.all_settled(s0, s1) {
                // The groups proved every answer of the cell.
                let last = s1 - 1;
                prev = Some((grid.point(last), self.kth_at[last]));
                continue;
            }
            let mut spans_ready = !by_runs;
            let mut f32_ok = if by_runs {
                self.block_len = self.run.select_cell(grid, &self.rel, c);
                self.block_len >= k && self.run.block.len() >= k
            } else {
                self.row_spans(grid, c);
                self.block_len >= k && self.gather32(grid, c)
            };
            let mut gathered = self.b32.generation();
            for s in s0..s1 {
                let q = grid.point(s);
                let o = grid.orig[s] as usize;
                // An upper bound of the k-th squared distance when the f32 answer was
                // found but the block could not prove it (the exact search then starts
                // from the wider block).
                let mut known2 = None;
                match self.lanes.outcome(s) {
                    GroupOutcome::Settled => {
                        prev = Some((q, self.kth_at[s]));
                        continue;
                    }
                    GroupOutcome::Bound(b2) => known2 = Some(b2),
                    GroupOutcome::None if f32_ok => {
                        let guess2 = prev.map_or(f64::INFINITY, |(_, kth)| kth * kth);
                        let b = if by_runs {
                            &mut self.run.block
                        } else {
                            &mut self.b32
                        };
                        if let Some((sum, kth, gross)) =
                            Self::root_sum32(b, grid.h, q, k, guess2, FIRST)
                        {
                            let l = b.half_extent();
                            let (m, kth_up, proven) =
                                Self::proven_mean(l, q, k, (sum, kth, gross), block, margin);
                            if proven {
                                out[o] = m;
                                self.kth_at[s] = kth_up;
                                prev = Some((q, kth_up));
                                continue;
                            }
                            known2 = Some(kth_up * kth_up);
                        }
                    }
                    GroupOutcome::None => {}
                }
                if let Some(b2) = known2
                    && let Some((m, kth_up)) = self.wide_mean(grid, q, c, k, b2)
                {
                    out[o] = m;
                    self.kth_at[s] = kth_up;
                    prev = Some((q, kth_up));
                    continue;
                }
                if !spans_ready {
                    self.row_spans(grid, c);
                    spans_ready = true;
                }
                let found = match known2 {
                    Some(b2) => self.fallback(grid, q, c, k, b2),
                    None => self.block_query(grid, q, c, block, k, prev),
                };
                let Some(kth2) = found else {
                    self.deferred.push(s as u32);
                    continue;
                };
                out[o] = self.exact_mean(k);
                self.kth_at[s] = kth2.sqrt();
                prev = Some((q, kth2.sqrt()));
                // The exact search may have gathered another block into `b32` (an
                // isolated-style search): then gather this cell's again (a run's block
                // is never replaced).
                if f32_ok && !by_runs && self.b32.generation() != gathered {
                    f32_ok = self.gather32(grid, c);
                    gathered = self.b32.generation();
                }
            }
        }
        for i in 0..self.deferred.len() {
            let s = self.deferred[i] as usize;
            out[grid.orig[s] as usize] = self.isolated_mean(grid, s, k);
        }
    }

    /// The f32 mean of grid point `q` of cell `c` over its 5×5×5 block, cut to the cells
    /// within `bound2` (an upper bound of its k-th squared distance), with an upper bound
    /// of its k-th distance; `None` if that block cannot prove it either. Uses its own
    /// block buffer, so the cell's 3×3×3 block stays gathered.
    fn wide_mean(
        &mut self,
        grid: &Grid,
        q: Point3,
        c: [i64; 3],
        k: usize,
        bound2: f64,
    ) -> Option<(MeanDistance, f64)> {
        self.reach_spans(grid, q, c, 2, bound2);
        let b = &mut self.b32_wide;
        b.gather_coords(grid, &self.rel, c, &self.far_spans, 2);
        if b.len() < k {
            return None;
        }
        let (sum, kth, gross) = Self::root_sum32(b, grid.h, q, k, bound2, FIRST)?;
        let block = block_bounds(grid, c, 2);
        let margin = BOUND_MARGIN * grid.h;
        let l = b.half_extent();
        let (m, kth_up, proven) = Self::proven_mean(l, q, k, (sum, kth, gross), block, margin);
        proven.then_some((m, kth_up))
    }

    /// The bounded mean of an f32 sum `(sum, kth, gross)` over a block whose offsets from
    /// its origin are bounded by `l` (metres, [`Block32::half_extent`]), an upper bound
    /// of the k-th distance, and whether the answer is proven: the k nearest lie inside
    /// the block of metric bounds `block` (within `margin`) and the mean is told from 0.
    pub(super) fn proven_mean(
        l: f64,
        q: Point3,
        k: usize,
        (sum, kth, gross): (f64, f64, f64),
        block: ([f64; 3], [f64; 3]),
        margin: f64,
    ) -> (MeanDistance, f64, bool) {
        let m = Self::bounded_mean(l, k, sum, kth, gross);
        let kth_up = (kth + m.err) * (1.0 + BOUND_MARGIN);
        let inside = kth_up * kth_up <= guarantee2(q, block.0, block.1, margin);
        (m, kth_up, inside && m.mean > m.err)
    }

    /// The mean of an isolated grid point `s` (fewer than k points in its block), after
    /// all the others: every cell within a proven bound of its k-th distance is gathered
    /// (so the block holds its k nearest) and summed in f32 as the other queries are.
    fn isolated_mean(&mut self, grid: &Grid, s: usize, k: usize) -> MeanDistance {
        let q = grid.point(s);
        let c = grid.cell_of(q);
        let bound2 = self.isolated_bound(grid, q, k);
        if bound2.is_finite() {
            let t = Self::box_threshold(grid, bound2);
            let reach = self.cells_within(grid, c, t);
            self.b32
                .gather_coords(grid, &self.rel, c, &self.far_spans, reach);
            if self.b32.len() >= k
                && let Some((sum, kth, gross)) =
                    Self::root_sum32(&mut self.b32, grid.h, q, k, bound2, FIRST_ISOLATED)
                && let m = Self::bounded_mean(self.b32.half_extent(), k, sum, kth, gross)
                && m.mean > m.err
            {
                return m;
            }
        }
        let kth2 = self.within_bound(grid, q, c, k, bound2);
        self.kth_at[s] = kth2.sqrt();
        self.exact_mean(k)
    }

    /// The mean of an f32 sum over a block whose offsets from its origin are bounded by `l`
    /// (metres), with its error bound (module docs).
    fn bounded_mean(l: f64, k: usize, sum: f64, kth: f64, gross: f64) -> MeanDistance {
        let e = 5.0 * U32 * (kth + l) * (1.0 + 1e-6);
        MeanDistance {
            mean: sum / k as f64,
            err: e + (2.0 * U32 + (k + 24) as f64 * U64) * (gross / k as f64) * (1.0 + 1e-6),
        }
    }

    /// Gathers the current 3×3×3 block (`spans`) of cell `c` in f32 (see
    /// [`Block32::gather_coords`]); false if f32 cannot represent it.
    #[inline]
    fn gather32(&mut self, grid: &Grid, c: [i64; 3]) -> bool {
        self.b32
            .gather_coords(grid, &self.rel, c, &self.spans[..self.n_spans], 1);
        self.b32.len() >= 1
    }

    /// Mean of the square roots of the last exact answer (as the exact filter).
    fn exact_mean(&self, k: usize) -> MeanDistance {
        let mut sum = 0.0;
        for &d in &self.near_d[..k] {
            sum += d.sqrt();
        }
        MeanDistance {
            mean: sum / k as f64,
            err: 0.0,
        }
    }

    /// Sum of the f32 roots of the `k` smallest f32 squared distances from `q` to the
    /// gathered block (at least `k` points), an upper bound of the k-th f32 distance
    /// (metres), and the sum before the surplus was taken off (its f32 additions bound the
    /// rounding error). `guess2` estimates the k-th squared distance (or is infinite); the
    /// first pass counts at the multiples `first` of it.
    #[inline]
    fn root_sum32(
        b: &mut Block32,
        h: f64,
        q: Point3,
        k: usize,
        guess2: f64,
        first: [f32; 2],
    ) -> Option<(f64, f64, f64)> {
        debug_assert!(b.len() >= k, "the block holds at least k points");
        let q32 = b.relative(q);
        // A previous k-th of 0 (duplicates) says nothing about this one.
        let g = if guess2.is_finite() && guess2 > 0.0 {
            guess2
        } else {
            h * h
        };
        let g = g.min(f64::from(f32::MAX)) as f32;
        let ts = first.map(|f| g * f);
        let cs = b.pass_counts(q32, ts);
        // Bracket: lo is reached by fewer than k values, hi by at least k. The padding
        // lies at an infinite distance, so f32::MAX is reached by every real point.
        let (mut lo, mut lo_c) = (0.0f32, 0usize);
        let (mut hi, mut hi_c) = (f32::MAX, b.len());
        for (&t, &c) in ts.iter().zip(&cs) {
            if c >= k {
                if c < hi_c {
                    (hi, hi_c) = (t, c);
                }
            } else if c >= lo_c {
                (lo, lo_c) = (t, c);
            }
        }
        let want = k as f32 + 0.5;
        // Weights of the two ends' count errors in the interpolation (Illinois): an end
        // kept twice in a row has its weight halved, so that the next guess moves
        // towards it geometrically.
        let (mut w_lo, mut w_hi) = (1.0f32, 1.0f32);
        let mut last_hi: Option<bool> = None;
        for _ in 0..REFINE {
            if hi_c <= k + SLOP {
                break;
            }
            // Counts grow about linearly with d² on a surface; where they do not (an
            // isolated point: a clump, then a whole surface at nearly one distance),
            // plain interpolation creeps from the far end. Stop when the bracket cannot
            // be split (ties).
            let mut next = if hi < f32::MAX {
                let (el, eh) = ((want - lo_c as f32) * w_lo, (hi_c as f32 - want) * w_hi);
                lo + (hi - lo) * (el / (el + eh))
            } else {
                lo.max(g) * (want / lo_c.max(1) as f32).max(4.0)
            };
            if !(next > lo && next < hi) {
                next = if hi < f32::MAX {
                    lo + 0.5 * (hi - lo)
                } else {
                    lo * 2.0
                };
                if !(next > lo && next < hi) {
                    break;
                }
            }
            let c = b.count4(next);
            let moved_hi = c >= k;
            if last_hi == Some(moved_hi) {
                // The other end was kept again.
                if moved_hi {
                    w_lo *= 0.5;
                } else {
                    w_hi *= 0.5;
                }
            } else {
                (w_lo, w_hi) = (1.0, 1.0);
            }
            last_hi = Some(moved_hi);
            if c >= k {
                (hi, hi_c) = (next, c);
            } else {
                (lo, lo_c) = (next, c);
            }
        }
        if hi_c > k + SURPLUS {
            // Clumps of nearly equal distances that counts cannot split: exact search.
            return None;
        }
        let (mut sum, mut kth) = b.root_sum_max(hi);
        let gross = sum;
        // Take the surplus off by value, largest first (ties: as many copies as needed).
        // `kth` stays an upper bound of the k-th f32 distance (the last value taken off).
        // The sum's pass found the largest value: one surplus value needs no other pass.
        let (mut n, mut cur, mut known) = (hi_c, hi, Some(kth));
        while n > k {
            let top = known.take().unwrap_or_else(|| b.max_at_most(cur));
            let copies = if n - k == 1 { 1 } else { b.count_equal(top) };
            let drop = copies.min(n - k);
            sum -= drop as f64 * f64::from(top.sqrt());
            n -= drop;
            kth = top;
            cur = top.next_down();
        }
        Some((sum, f64::from(kth.sqrt()), gross))
    }
}

/// End (index into `grid.cells`) of the run of cells starting at `first`: the cells that
/// follow it at consecutive x in the same (y, z) row.
fn run_end_of(grid: &Grid, first: usize) -> usize {
    let mut end = first + 1;
    while let (Some(a), Some(b)) = (grid.cells.get(end - 1), grid.cells.get(end)) {
        if b.c[0] != a.c[0] + 1 || b.c[1] != a.c[1] || b.c[2] != a.c[2] {
            break;
        }
        end += 1;
    }
    end
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::grid::dist2;
    use crate::perception::knn::knn_cell_size;

    /// Exact mean distance to the k nearest, by brute force.
    fn brute_mean(points: &[Point3], i: usize, k: usize) -> f64 {
        let mut d: Vec<f64> = points.iter().map(|p| dist2(points[i], *p)).collect();
        d.sort_by(f64::total_cmp);
        let k = k.min(d.len());
        d[..k].iter().map(|v| v.sqrt()).sum::<f64>() / k as f64
    }

    /// Checks every mean against brute force; returns the inexact ones and the ones the
    /// groups of eight settled.
    fn check(points: &[Point3], k: usize, h: f64) -> (usize, usize) {
        let mut g = Grid::default();
        g.build(points, h).unwrap();
        let mut knn = Knn::default();
        let mut out = vec![MeanDistance::default(); points.len()];
        knn.mean_distances(&g, k, &mut out);
        let mut inexact = 0;
        for (i, m) in out.iter().enumerate() {
            let exact = brute_mean(points, i, k);
            let tol = m.err + 1e-15 * exact;
            assert!(
                (m.mean - exact).abs() <= tol,
                "point {i} k {k} h {h}: {} vs {exact} (bound {})",
                m.mean,
                m.err
            );
            // The bound is honest but not absurd: a few ulps of f32 at the block's offset
            // from its origin (up to 50 cells).
            assert!(
                m.err <= 3e-5 * (h + exact),
                "point {i} k {k} h {h}: bound {} mean {}",
                m.err,
                m.mean
            );
            inexact += usize::from(m.err > 0.0);
        }
        (inexact, knn.lanes.settled)
    }

    #[test]
    fn f32_means_are_within_their_bounds_of_the_exact_means() {
        let mut r = crate::rng::Rng::seed_from_u64(5);
        // A noisy sheet far from the origin (large coordinates, small offsets), outliers,
        // exact duplicates and a dense clump.
        let mut pts: Vec<Point3> = (0..2500)
            .map(|_| {
                [
                    3.0 + r.next_f64() * 0.1,
                    -2.0 + r.next_f64() * 0.1,
                    1.5 + 0.002 * r.normal(),
                ]
            })
            .collect();
        for _ in 0..25 {
            pts.push([3.0 + r.next_f64(), -2.0 + r.next_f64(), 1.0 + r.next_f64()]);
        }
        for _ in 0..40 {
            pts.push(pts[7]);
        }
        for _ in 0..60 {
            pts.push([3.05 + 1e-5 * r.normal(), -1.95, 1.5 + 1e-5 * r.normal()]);
        }
        let mut probe = Grid::default();
        for k in [1, 4, 20, 30] {
            let tuned = knn_cell_size(&pts, k, &mut probe);
            for h in [tuned, 0.003, 0.02] {
                let (inexact, _) = check(&pts, k, h);
                if h == tuned && k > 1 {
                    assert!(inexact > pts.len() / 2, "k {k} h {h}: the f32 path ran");
                }
            }
        }
    }

    /// An object-sized cloud (a small grid, read run by run): a noisy sphere shell, a few
    /// near outliers, duplicates and a dense clump. On AVX2 (and FMA) builds most of its
    /// queries are answered eight at a time, and every answer stays within its bound.
    #[test]
    fn small_grids_answer_most_queries_in_groups_of_eight() {
        let mut r = crate::rng::Rng::seed_from_u64(8);
        let mut pts = super::super::shell(&mut r, 3000, 0.5, 0.04, 0.002);
        pts.extend((0..30).map(|_| [0.0; 3].map(|_: f64| 0.42 + 0.16 * r.next_f64())));
        for _ in 0..25 {
            pts.push(pts[11]);
        }
        pts.extend((0..40).map(|_| [0.54 + 1e-5 * r.normal(), 0.5, 0.5 + 1e-5 * r.normal()]));
        let lanes = cfg!(all(
            target_arch = "x86_64",
            target_feature = "avx2",
            target_feature = "fma"
        ));
        let mut probe = Grid::default();
        for k in [1, 4, 20, 30] {
            let h = knn_cell_size(&pts, k, &mut probe);
            let (_, grouped) = check(&pts, k, h);
            // (For k = 1 the cells are too small for the grid to be read run by run.)
            if k > 1 {
                assert_eq!(grouped > pts.len() / 2, lanes, "k {k} h {h}: {grouped}");
            }
            check(&pts, k, 1.7 * h);
        }
    }

    #[test]
    fn lattice_ties_and_tiny_clouds() {
        let pts = super::super::lattice([10, 10, 2], 0.01);
        for k in [2, 5, 9, 20] {
            for h in [0.01, 0.013, 0.031] {
                check(&pts, k, h);
            }
        }
        check(&[[0.0; 3]], 3, 0.1);
        check(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 3.0, 0.0]], 10, 0.1);
    }
}
