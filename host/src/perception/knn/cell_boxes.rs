//! Boxes of a grid's occupied cells for the kNN slow path ([`super::fallback`]): one
//! vectorised pass bounds the squared distance from a query to every cell (cell units,
//! f32 with a slack far above the rounding) and, for isolated points, takes the
//! Lipschitz bound of the k-th distance from the cells' smallest known k-th distances.

use crate::perception::grid::Grid;
use glam::Vec4;

/// Lanes of the cell-box loops (the boxes are padded to a multiple).
pub(super) const LANES: usize = 8;
/// Lanes of one SSE register of f32.
const SSE: usize = 4;
/// Absolute slack (cells) on the f32 box bounds, far above their rounding.
pub(super) const BOX_SLACK: f32 = 1e-3;

/// Boxes of the occupied cells of one grid, for isolated queries.
#[derive(Debug, Default, Clone)]
pub(super) struct CellBoxes {
    /// Cell centres in cell units, padded to whole lanes with far-away boxes, and the
    /// number of points of each cell.
    cx: Vec<f32>,
    cy: Vec<f32>,
    cz: Vec<f32>,
    count: Vec<u32>,
    /// Lower bounds of the squared distance (cell units²) from the last bounded query to
    /// each cell, and upper bounds (farthest corners) from the last corner bound's.
    pub(super) lb: Vec<f32>,
    ub: Vec<f32>,
    /// Smallest known k-th distance (cell units, rounded up) of each cell's points.
    min_kth: Vec<f32>,
    pub(super) kth_ready: bool,
    /// Cells of the grid these boxes describe, and its largest dimension (cells).
    pub(super) cells: usize,
    size: f32,
}

impl CellBoxes {
    /// Forgets the boxes (a new search may use another grid); keeps the allocations.
    pub fn invalidate(&mut self) {
        self.cells = usize::MAX;
        self.kth_ready = false;
    }

    /// Records each cell's smallest known k-th distance (`kth_at`, metres, by sorted
    /// position; infinite where unknown).
    pub(super) fn known_kth(&mut self, grid: &Grid, kth_at: &[f64]) {
        self.min_kth.clear();
        self.min_kth.extend(grid.cells.iter().map(|cell| {
            let m = kth_at[cell.start as usize..cell.end as usize]
                .iter()
                .fold(f64::INFINITY, |m, &v| if v < m { v } else { m });
            (m / grid.h * (1.0 + 1e-6)).min(f64::from(f32::MAX)) as f32
        }));
        self.min_kth.resize(self.cx.len(), f32::MAX);
        self.kth_ready = true;
    }

    /// The boxes of the occupied cells of `grid`.
    pub(super) fn build(&mut self, grid: &Grid) {
        let n = grid.cells.len();
        let padded = n.next_multiple_of(LANES);
        for v in [&mut self.cx, &mut self.cy, &mut self.cz] {
            v.clear();
        }
        self.count.clear();
        for cell in &grid.cells {
            self.cx.push(cell.c[0] as f32 + 0.5);
            self.cy.push(cell.c[1] as f32 + 0.5);
            self.cz.push(cell.c[2] as f32 + 0.5);
            self.count.push(cell.end - cell.start);
        }
        for v in [&mut self.cx, &mut self.cy, &mut self.cz] {
            v.resize(padded, 1e18);
        }
        self.count.resize(padded, 0);
        self.lb.resize(padded, 0.0);
        self.ub.resize(padded, 0.0);
        // Unknown until `known_kth` (the Lipschitz bound is then infinite).
        self.min_kth.clear();
        self.min_kth.resize(padded, f32::INFINITY);
        self.cells = n;
        self.size = grid.dims.iter().fold(0.0f32, |m, &d| m.max(d as f32));
    }

    /// Lower bounds of the squared box distance (cell units²) from `qc` (cell units) to
    /// every cell, into `lb`. With `LIPSCHITZ` (and the known k-th distances recorded),
    /// also returns the smallest `min_kth + sqrt(ub)` over the cells, `ub` the squared
    /// distance to the cell's farthest corner: a bound of the query's k-th distance,
    /// since the k-th distance is 1-Lipschitz (+inf otherwise). One pass, and `ub` is not
    /// stored (only [`Self::upper`] stores it, for the rare corner bound): this pass and
    /// the scan of `lb` are most of an isolated query's search for its cells.
    pub(super) fn bound<const LIPSCHITZ: bool>(&mut self, qc: [f32; 3]) -> f32 {
        #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
        {
            self.bound_avx::<LIPSCHITZ>(qc)
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
        {
            self.bound_sse::<LIPSCHITZ>(qc)
        }
    }

    /// [`Self::bound`] in SSE lanes (`glam`).
    #[cfg_attr(
        all(target_arch = "x86_64", target_feature = "avx2", not(test)),
        allow(dead_code)
    )]
    pub(super) fn bound_sse<const LIPSCHITZ: bool>(&mut self, qc: [f32; 3]) -> f32 {
        let half = Vec4::splat(0.5 + self.slack(qc));
        let q = qc.map(Vec4::splat);
        let mut best = Vec4::INFINITY;
        // Explicit lanes: left to LLVM, the f32 `max` (NaN-aware) kept this loop scalar.
        let it = self
            .cx
            .chunks_exact(SSE)
            .zip(self.cy.chunks_exact(SSE))
            .zip(self.cz.chunks_exact(SSE))
            .zip(self.lb.chunks_exact_mut(SSE))
            .zip(self.min_kth.chunks_exact(SSE));
        for ((((xs, ys), zs), lb), mk) in it {
            let a = [xs, ys, zs].map(Vec4::from_slice);
            let a: [Vec4; 3] = std::array::from_fn(|i| (a[i] - q[i]).abs());
            let g = a.map(|v| (v - half).max(Vec4::ZERO));
            (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).write_to_slice(lb);
            if LIPSCHITZ {
                let f = a.map(|v| v + half);
                let ub = f[0] * f[0] + f[1] * f[1] + f[2] * f[2];
                best = best.min(Vec4::from_slice(mk) + ub.sqrt());
            }
        }
        best.min_element()
    }

    /// [`Self::bound`] in AVX lanes: the same lane-wise operations in the same order as
    /// [`Self::bound_sse`], so the same values.
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    pub(super) fn bound_avx<const LIPSCHITZ: bool>(&mut self, qc: [f32; 3]) -> f32 {
        use safe_arch::{
            add_m256, bitand_m256, cast_to_m256_from_m256i, load_unaligned_m256, m256, max_m256,
            min_m256, mul_m256, set_splat_i32_m256i, set_splat_m256, sqrt_m256,
            store_unaligned_m256, sub_m256, zeroed_m256,
        };
        let half = set_splat_m256(0.5 + self.slack(qc));
        let q = qc.map(set_splat_m256);
        let abs_mask = cast_to_m256_from_m256i(set_splat_i32_m256i(0x7fff_ffff));
        let norm2 = |v: [m256; 3]| {
            add_m256(
                add_m256(mul_m256(v[0], v[0]), mul_m256(v[1], v[1])),
                mul_m256(v[2], v[2]),
            )
        };
        let mut best = set_splat_m256(f32::INFINITY);
        let it = self
            .cx
            .as_chunks::<LANES>()
            .0
            .iter()
            .zip(self.cy.as_chunks::<LANES>().0)
            .zip(self.cz.as_chunks::<LANES>().0)
            .zip(self.lb.as_chunks_mut::<LANES>().0)
            .zip(self.min_kth.as_chunks::<LANES>().0);
        for ((((xs, ys), zs), lb), mk) in it {
            let a = [xs, ys, zs].map(load_unaligned_m256);
            let a: [m256; 3] = std::array::from_fn(|i| bitand_m256(sub_m256(a[i], q[i]), abs_mask));
            let g = a.map(|v| max_m256(sub_m256(v, half), zeroed_m256()));
            store_unaligned_m256(lb, norm2(g));
            if LIPSCHITZ {
                let ub = norm2(a.map(|v| add_m256(v, half)));
                best = min_m256(best, add_m256(load_unaligned_m256(mk), sqrt_m256(ub)));
            }
        }
        let lanes: [f32; LANES] = best.into();
        lanes.into_iter().fold(f32::INFINITY, f32::min)
    }

    /// The squared distance (cell units²) from `qc` to every cell's farthest corner, into
    /// `ub` (as [`Self::bound`] computes it).
    pub(super) fn upper(&mut self, qc: [f32; 3]) {
        let half = Vec4::splat(0.5 + self.slack(qc));
        let q = qc.map(Vec4::splat);
        let it = self
            .cx
            .chunks_exact(SSE)
            .zip(self.cy.chunks_exact(SSE))
            .zip(self.cz.chunks_exact(SSE))
            .zip(self.ub.chunks_exact_mut(SSE));
        for (((xs, ys), zs), ub) in it {
            let a = [xs, ys, zs].map(Vec4::from_slice);
            let f: [Vec4; 3] = std::array::from_fn(|i| (a[i] - q[i]).abs() + half);
            (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).write_to_slice(ub);
        }
    }

    /// The slack (cell units) of the f32 bounds for a query at `qc`: the f32 rounding
    /// of coordinates and offsets up to the grid's size (at most 2²¹ cells) stays far
    /// below it.
    fn slack(&self, qc: [f32; 3]) -> f32 {
        let size = qc.iter().fold(self.size, |m, &v| m.max(v.abs()));
        BOX_SLACK + 1e-6 * size
    }

    /// Points in cells whose farthest corner is within `t` (cell units²).
    pub(super) fn points_within(&self, t: f32) -> u32 {
        let mut acc = [0u32; LANES];
        for (ub, cn) in self
            .ub
            .chunks_exact(LANES)
            .zip(self.count.chunks_exact(LANES))
        {
            for l in 0..LANES {
                acc[l] += if ub[l] <= t { cn[l] } else { 0 };
            }
        }
        acc.iter().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::Point3;

    /// Boxes of a seeded cloud's grid, with seeded known k-th distances (cell units).
    fn boxes(seed: u64) -> CellBoxes {
        let mut r = crate::rng::Rng::seed_from_u64(seed);
        let pts: Vec<Point3> = (0..700)
            .map(|_| {
                [
                    r.next_f64() * 0.1,
                    r.next_f64() * 0.05,
                    0.2 + r.next_f64() * 0.02,
                ]
            })
            .collect();
        let mut grid = Grid::default();
        grid.build(&pts, 0.007).unwrap();
        let mut b = CellBoxes::default();
        b.build(&grid);
        let kth: Vec<f64> = (0..grid.len())
            .map(|_| {
                if r.below(5) == 0 {
                    f64::INFINITY
                } else {
                    0.01 * r.next_f64()
                }
            })
            .collect();
        b.known_kth(&grid, &kth);
        b
    }

    /// The fused pass gives every cell's gap bound and the Lipschitz bound of their
    /// scalar definitions, bit for bit (the same lane-wise f32 operations in order), in
    /// the build's lanes and in SSE lanes.
    #[test]
    fn box_bounds_match_their_scalar_definitions() {
        let mut b = boxes(21);
        let mut r = crate::rng::Rng::seed_from_u64(22);
        for _ in 0..50 {
            let qc = [0.0f32; 3].map(|_| (r.next_f64() * 20.0 - 3.0) as f32);
            let half = 0.5 + b.slack(qc);
            let lip = b.bound::<true>(qc);
            let lb = b.lb.clone();
            assert_eq!(b.bound_sse::<true>(qc).to_bits(), lip.to_bits());
            assert_eq!(b.lb, lb, "the SSE lanes give the same gaps");
            let mut want = f32::INFINITY;
            for i in 0..b.cx.len() {
                let a = [b.cx[i] - qc[0], b.cy[i] - qc[1], b.cz[i] - qc[2]].map(f32::abs);
                let g = a.map(|v| (v - half).max(0.0));
                assert_eq!(lb[i], g[0] * g[0] + g[1] * g[1] + g[2] * g[2], "cell {i}");
                let f = a.map(|v| v + half);
                want = want.min(b.min_kth[i] + (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt());
            }
            assert_eq!(lip.to_bits(), want.to_bits());
            // Without the Lipschitz bound: the same gaps, and no bound.
            b.lb.fill(-1.0);
            assert_eq!(b.bound::<false>(qc), f32::INFINITY);
            assert_eq!(b.lb, lb);
        }
    }
}
