//! The k-nearest sums of a whole run of cells, eight queries at a time (AVX2 and FMA
//! builds; the kernel is `block32/lanes.rs`).
//!
//! When a run's block is gathered, its queries (the sorted points of its cells, in order)
//! are taken in groups of eight consecutive ones. A group's candidates are the window of
//! the run's block that covers the 3×3×3 blocks of all its cells (usually two adjacent
//! cells: four columns instead of three), so the window holds every query's own block and
//! the per-query proof ([`Knn::mean_distances`]: the k-th distance inside the query's own
//! block) applies unchanged; the extra candidates are farther points, never missing ones.
//! A proven answer is written at once; an unproven one leaves its bound of the k-th
//! distance for the wider searches, and a query without an answer goes through the
//! per-query path. A cell whose queries are all settled is skipped by the per-cell loop.
//!
//! On the anchors the groups settle 98 % of the queries, and the statistical filter in the
//! pipeline takes 1.52-1.55 ms on A instead of 1.68-1.72 (docs/perception.md, round 15).
//!
//! Elsewhere (builds without AVX2 and FMA) no group is run and every query takes the per-query
//! path.

#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
use super::block32::lanes::{LaneScratch, QUERIES, group_sums};
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
use super::{BOUND_MARGIN, block_bounds};
use super::{Knn, MeanDistance};
use crate::perception::grid::Grid;

/// What a query's group found.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(
    not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    )),
    allow(dead_code, reason = "no group runs without AVX2 and FMA")
)]
pub(super) enum GroupOutcome {
    /// No answer (no group ran, or its lane could not settle): the per-query path.
    #[default]
    None,
    /// The answer is proven and written.
    Settled,
    /// An f32 answer that the query's own block could not prove; this bounds the k-th
    /// squared distance (metres²) for the wider searches.
    Bound(f64),
}

/// The outcomes of the current run's queries and the kernel's buffers.
#[derive(Debug, Default, Clone)]
pub(super) struct LaneRun {
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    scratch: LaneScratch,
    /// Per query of the run (its sorted position minus `start`).
    outcomes: Vec<GroupOutcome>,
    start: usize,
    /// Each lane's guess of the k-th squared distance: its query's in the last group.
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    guess: [f32; QUERIES],
    /// Queries settled since the last [`Self::reset`] (for the tests).
    pub settled: usize,
}

impl LaneRun {
    /// Forgets every outcome and guess (a new search).
    pub fn reset(&mut self) {
        self.outcomes.clear();
        self.start = 0;
        self.settled = 0;
        #[cfg(all(
            target_arch = "x86_64",
            target_feature = "avx2",
            target_feature = "fma"
        ))]
        {
            self.guess = [0.0; QUERIES];
        }
    }

    /// What the group of sorted point `s` found.
    #[inline]
    pub fn outcome(&self, s: usize) -> GroupOutcome {
        self.outcomes
            .get(s.wrapping_sub(self.start))
            .copied()
            .unwrap_or_default()
    }

    /// Whether the groups settled every sorted point of `s0..s1` (false when empty).
    #[inline]
    pub fn all_settled(&self, s0: usize, s1: usize) -> bool {
        let (a, b) = (s0.wrapping_sub(self.start), s1.wrapping_sub(self.start));
        s0 < s1
            && self
                .outcomes
                .get(a..b)
                .is_some_and(|o| o.iter().all(|&v| v == GroupOutcome::Settled))
    }
}

impl Knn {
    /// Answers the queries of the run of cells `grid.cells[first..end]`, whose block
    /// `self.run` holds, in groups of eight (see the module docs): a proven answer goes
    /// to `out` (and `kth_at`) at once.
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    // Out of line, as the run gather: the per-cell loop around them is 20 KB of code
    // (measured 1-2 % faster), and pinning what is inlined keeps unrelated changes from
    // flipping it (round 16: such a flip of the kernel cost 15 %).
    #[inline(never)]
    pub(super) fn lane_run(
        &mut self,
        grid: &Grid,
        first: usize,
        end: usize,
        k: usize,
        out: &mut [MeanDistance],
    ) {
        let lanes = &mut self.lanes;
        let (start, stop) = (
            grid.cells[first].start as usize,
            grid.cells[end - 1].end as usize,
        );
        lanes.outcomes.clear();
        lanes.outcomes.resize(stop - start, GroupOutcome::None);
        lanes.start = start;
        let o = self.run.origin();
        let margin = BOUND_MARGIN * grid.h;
        let fallback = (grid.h * grid.h) as f32;
        let (mut ci, mut s) = (first, start);
        while s < stop {
            let m = (stop - s).min(QUERIES);
            while (grid.cells[ci].end as usize) <= s {
                ci += 1;
            }
            // The cell of each lane's query.
            let mut cells = [ci; QUERIES];
            let mut cj = ci;
            for (lane, cl) in cells.iter_mut().enumerate().take(m) {
                while (grid.cells[cj].end as usize) <= s + lane {
                    cj += 1;
                }
                *cl = cj;
            }
            let Some((xyz, l)) =
                self.run
                    .group_window(grid, &self.rel, grid.cells[ci].c, grid.cells[cj].c[0])
            else {
                s += m;
                continue;
            };
            let mut q = [[0.0f32; QUERIES]; 3];
            for lane in 0..QUERIES {
                // Unused lanes repeat the last query.
                let p = grid.point(s + lane.min(m - 1));
                for a in 0..3 {
                    q[a][lane] = (p[a] - o[a]) as f32;
                }
            }
            // A previous k-th of 0 (duplicates) says nothing about this one.
            let guess = lanes.guess.map(|g| {
                if g > 0.0 && g.is_finite() {
                    g
                } else {
                    fallback
                }
            });
            let sums = group_sums(&mut lanes.scratch, (xyz[0], xyz[1], xyz[2]), q, guess, k);
            for lane in 0..m {
                if sums.ok & (1 << lane) == 0 {
                    continue;
                }
                let (sp, kth) = (s + lane, sums.kth[lane]);
                lanes.guess[lane] = (kth * kth) as f32;
                let block = block_bounds(grid, grid.cells[cells[lane]].c, 1);
                let found = (sums.sum[lane], kth, sums.gross[lane]);
                let (mean, kth_up, proven) =
                    Self::proven_mean(l, grid.point(sp), k, found, block, margin);
                lanes.outcomes[sp - start] = if proven {
                    out[grid.orig[sp] as usize] = mean;
                    self.kth_at[sp] = kth_up;
                    lanes.settled += 1;
                    GroupOutcome::Settled
                } else {
                    GroupOutcome::Bound(kth_up * kth_up)
                };
            }
            s += m;
        }
    }

    /// Without AVX2 and FMA no group is run: every query takes the per-query path.
    #[cfg(not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    )))]
    pub(super) fn lane_run(
        &mut self,
        _grid: &Grid,
        _first: usize,
        _end: usize,
        _k: usize,
        _out: &mut [MeanDistance],
    ) {
        self.lanes.outcomes.clear();
    }
}
