//! CordViP's soft contact map between an object cloud and the hand cloud (method step 2),
//! and the per-object contact signal.
//!
//! For each object point `v` with unit normal `n` (PCA over its k nearest object points,
//! itself included; the sign is irrelevant) and hand points `h` (metres, same frame):
//!
//! ```text
//! D(v) = min_h exp(γ (1 − |cos∠(h − v, n)|)) · ‖h − v‖        (metres)
//! C(v) = 1 − tanh(θ D(v) / 2)                                 (in (0, 1], 1 at contact)
//! ```
//!
//! with γ = 1 and θ = 10 /m by default (CordViP's call site). A hand point at `v` itself has
//! `D = 0`. The direction factor lies in [1, e^γ], so `D ≥ ‖h − v‖`: the search bounds whole
//! cells of hand points (the distance to their bounding sphere) and evaluates the
//! exponential only for points that can still beat the best value. The result equals the
//! brute-force minimum.

use super::Point3;
use super::config::ContactSignal;
use super::error::FilterError;
use super::grid::{Grid, dist2};
use super::knn::{Knn, knn_cell_size};

mod group32;
mod normals;

/// Reusable state of the contact computation.
#[derive(Debug, Default, Clone)]
pub struct ContactMap {
    probe: Grid,
    grid: Grid,
    knn: Knn,
    hand_grid: Grid,
    /// Bounding sphere (centre, radius) of every hand cell.
    spheres: Vec<(Point3, f64)>,
    /// The hand points in f32, for the group test in f32 lanes.
    hand32: group32::Hand32,
    normals: Vec<Point3>,
    values: Vec<f64>,
}

/// `e^x` from below for `x >= 0`, cheaply: `1 + x + x²/2 + x³/6`, lowered by a relative
/// 10⁻¹⁵ so that rounding never lifts it above `e^x` (near 0 the series is tight to the
/// last bit). A multiplication by 1/6, not a division: the division's latency made this
/// bound a quarter of the map's time.
#[inline]
fn exp_lower(x: f64) -> f64 {
    const SIXTH: f64 = 1.0 / 6.0;
    (1.0 + x * (1.0 + x * (0.5 + x * SIXTH))) * (1.0 - 1e-15)
}

impl ContactMap {
    /// The contact value of every object point (with the normals of the last
    /// [`Self::estimate_normals`], which must be of the same cloud) against `hand`.
    pub fn compute(
        &mut self,
        object: &[Point3],
        hand: &[Point3],
        gamma: f64,
        theta_per_m: f64,
    ) -> Result<&[f64], FilterError> {
        if self.normals.len() != object.len() {
            return Err(FilterError::InvalidParameter {
                name: "contact normals",
                reason: format!("{} normals for {} points", self.normals.len(), object.len()),
            });
        }
        if !(gamma.is_finite() && gamma >= 0.0 && theta_per_m.is_finite() && theta_per_m > 0.0) {
            return Err(FilterError::InvalidParameter {
                name: "contact gamma / theta_per_m",
                reason: format!("need gamma >= 0 and theta > 0, got {gamma} and {theta_per_m}"),
            });
        }
        super::bounds::bounds(object)?;
        self.values.clear();
        if hand.is_empty() {
            // No hand: infinitely far.
            self.values.resize(object.len(), 0.0);
            return Ok(&self.values);
        }
        // About 40 hand points per cell: few cells to bound, each pruned as a whole
        // (64 a cell was 3 % slower, 25 a cell 20 %).
        let h = knn_cell_size(hand, 100, &mut self.probe);
        self.hand_grid.build(hand, h)?;
        self.hand32.build(&self.hand_grid, gamma);
        let g = &self.hand_grid;
        self.spheres.clear();
        for cell in &g.cells {
            let (s, e) = (cell.start as usize, cell.end as usize);
            let inv = 1.0 / (e - s) as f64;
            let mut c = [0.0; 3];
            for t in s..e {
                let p = g.point(t);
                for a in 0..3 {
                    c[a] += p[a] * inv;
                }
            }
            let r2 = (s..e).map(|t| dist2(c, g.point(t))).fold(0.0f64, f64::max);
            // Slightly inflated so that rounding never makes a point leave its sphere.
            self.spheres.push((c, r2.sqrt() * (1.0 + 1e-9) + 1e-12));
        }
        // Object points in the normal grid's order (spatially coherent when the normals
        // are of this cloud), each starting from the previous one's best hand point: its
        // value is an upper bound that is usually almost tight.
        self.values.resize(object.len(), 0.0);
        let coherent = self.grid.len() == object.len();
        let grouped =
            gamma <= GROUPED_GAMMA_MAX && in_grouped_range(object) && in_grouped_range(hand);
        let mut hint = 0usize;
        for s in 0..object.len() {
            let o = if coherent {
                self.grid.orig[s] as usize
            } else {
                s
            };
            let (d, at) = self.aligned_distance(object[o], self.normals[o], gamma, hint, grouped);
            hint = at;
            self.values[o] = 1.0 - (theta_per_m * d / 2.0).tanh();
        }
        Ok(&self.values)
    }

    /// `min_h exp(γ(1 − |cos|)) ‖h − v‖` over the hand grid, and the sorted position of the
    /// minimising hand point; `hint` (a hand position) seeds the search.
    /// `grouped`: the inputs are in the range where the squared group test holds
    /// ([`may_beat_portable`]).
    fn aligned_distance(
        &self,
        v: Point3,
        n: Point3,
        gamma: f64,
        hint: usize,
        grouped: bool,
    ) -> (f64, usize) {
        let g = &self.hand_grid;
        let exact = |h: Point3| -> f64 {
            let d = dist2(h, v).sqrt();
            if d == 0.0 {
                return 0.0;
            }
            let dot = (h[0] - v[0]) * n[0] + (h[1] - v[1]) * n[1] + (h[2] - v[2]) * n[2];
            let c = (dot / d).abs().min(1.0);
            (gamma * (1.0 - c)).exp() * d
        };
        let mut best = exact(g.point(hint.min(g.len() - 1)));
        let mut best_at = hint.min(g.len() - 1);
        // Each cell is skipped if the distance to its bounding sphere reaches the best so
        // far (squared, with a relative margin for rounding). Most cells are far: they are
        // compared first against the first best (`best` only falls), a chunk of cells at
        // a time without branches (a branch a cell mispredicted on every few); the cells
        // left are tested again with the current best. The direction factor is left to
        // the points' group test: bounding it over a cell's sphere (the largest |cos| the
        // sphere allows) took three roots and two divisions a near cell, more than the
        // group tests of the points it spared (the bench's map 0.245-0.257 → 0.225-0.233
        // ms, minima, interleaved).
        let best0 = best;
        let probe = self.hand32.probe(v, n);
        for chunk in (0..self.spheres.len()).step_by(SPHERE_CHUNK) {
            let spheres = &self.spheres[chunk..(chunk + SPHERE_CHUNK).min(self.spheres.len())];
            let mut near_cells = 0u64;
            for (i, &(c, r)) in spheres.iter().enumerate() {
                near_cells |= u64::from(!sphere_far(c, r, v, best0)) << i;
            }
            while near_cells != 0 {
                let ci = chunk + near_cells.trailing_zeros() as usize;
                near_cells &= near_cells - 1;
                let (c, r) = self.spheres[ci];
                if !sphere_far(c, r, v, best)
                    && let Some(t) =
                        self.scan_cell(ci, (v, n, probe), gamma, grouped, (&mut best, &mut best_at))
                {
                    return (0.0, t);
                }
            }
        }
        (best, best_at)
    }

    /// Lowers `best` (a value and its hand point) to the aligned distances of hand cell
    /// `ci`'s points below it; returns a point at `v` itself (distance 0) if there is one.
    #[inline(always)]
    fn scan_cell(
        &self,
        ci: usize,
        (v, n, probe): (Point3, Point3, Option<group32::Probe32>),
        gamma: f64,
        grouped: bool,
        (best, best_at): (&mut f64, &mut usize),
    ) -> Option<usize> {
        let g = &self.hand_grid;
        let cell = &g.cells[ci];
        let (mut t0, cell_end) = (cell.start as usize, cell.end as usize);
        while t0 < cell_end {
            let t1 = (t0 + GROUP).min(cell_end);
            // Which points may beat `best`, a group at a time without branches: about a
            // quarter of a cell's points pass the distance test alone, a branch that
            // mispredicted on every few points (most of the map's time). A cell's last
            // group is tested whole where the sorted arrays run on (the following cell's
            // points), and its bits cut to the cell.
            let in_cell = (1u32 << (t1 - t0)) - 1;
            let mut maybe = if let Some(p) = &probe {
                p.may_beat(&self.hand32, t0, *best) & in_cell
            } else if grouped && t0 + GROUP <= g.len() {
                may_beat(g, t0, v, n, gamma, *best) & in_cell
            } else {
                in_cell
            };
            while maybe != 0 {
                let t = t0 + maybe.trailing_zeros() as usize;
                maybe &= maybe - 1;
                let h = g.point(t);
                let d2 = dist2(h, v);
                if d2 >= *best * *best {
                    continue;
                }
                let d = d2.sqrt();
                if d == 0.0 {
                    return Some(t);
                }
                let dot = (h[0] - v[0]) * n[0] + (h[1] - v[1]) * n[1] + (h[2] - v[2]) * n[2];
                // e^x >= 1 + x first, which needs no division: d (1 + γ(1 − |dot|/d))
                // = (1 + γ) d − γ |dot| (lowered by a relative 10⁻¹² for rounding).
                if ((1.0 + gamma) * d - gamma * dot.abs()) * (1.0 - 1e-12) >= *best {
                    continue;
                }
                let x = gamma * (1.0 - (dot / d).abs().min(1.0));
                if d * exp_lower(x) >= *best {
                    continue;
                }
                let e = x.exp() * d;
                if e < *best {
                    *best = e;
                    *best_at = t;
                }
            }
            t0 = t1;
        }
        None
    }

    /// The values of the last [`Self::compute`].
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

/// Whether every point of a hand cell inside the sphere (`c`, `r`) is at least `best`
/// from `v`, so that none has an aligned distance below it (the direction factor is at
/// least 1): squared, with a relative margin for rounding; a NaN keeps the cell.
#[inline(always)]
fn sphere_far(c: Point3, r: f64, v: Point3, best: f64) -> bool {
    let reach = best + r;
    dist2(c, v) >= reach * reach * (1.0 + 1e-12)
}

/// Cells whose bounding spheres are compared at once (bits of one mask).
const SPHERE_CHUNK: usize = 64;

/// Hand points tested at once before the exact evaluation: two AVX registers of f64 (the
/// bench's map, median: 4 a group in SSE2 lanes 0.415–0.425 ms, in one AVX register
/// 0.395–0.399, 8 with each cell's last group tested too 0.380).
const GROUP: usize = 8;

/// Largest coordinate magnitude, and smallest non-zero coordinate magnitude, at which
/// the group test is used (see [`may_beat_portable`]).
const GROUPED_MAX: f64 = 1e100;

/// Largest γ at which the group test is used: with coordinates within [`GROUPED_MAX`],
/// `(1 + γ)²·d² ≤ 10¹⁰⁰ · 1.2·10²⁰¹`, far from overflow (at γ = 10¹⁰⁰ it overflowed to
/// +∞, and `+∞ < +∞` cleared the bit of a point when `best` was infinite).
const GROUPED_GAMMA_MAX: f64 = 1e50;

/// Whether every coordinate of `points` is 0 or of a magnitude within
/// `[1 / GROUPED_MAX, GROUPED_MAX]`.
fn in_grouped_range(points: &[Point3]) -> bool {
    // Without short-circuits, so that it vectorises.
    points.iter().flatten().fold(true, |ok, &c| {
        let a = c.abs();
        ok & ((a == 0.0) | (1.0 / GROUPED_MAX..=GROUPED_MAX).contains(&a))
    })
}

/// Bit `l` set for each hand point `t + l` (sorted positions, `l < GROUP`) whose aligned
/// distance to `v` (normal `n`) may be below `best`: `dist2(h, v) < best²` and
/// `(1 + γ)·d − γ·|dot| < best` (the bound `e^x ≥ 1 + x` of the exact value), the latter
/// squared, `(1 + γ)²·d² < (best + γ·|dot|)²`, so that it needs no square root (both
/// sides are non-negative: `compute` admits only γ ≥ 0), with a relative margin of 10⁻¹⁰
/// for rounding. A cleared bit is a point that cannot beat `best`, provided the squares
/// neither underflow nor overflow: `compute` uses it only when γ is at most 10⁵⁰, every
/// coordinate magnitude at most 10¹⁰⁰ and every non-zero coordinate magnitude at least
/// 10⁻¹⁰⁰ (distinct coordinates then differ by far more than 10⁻¹⁴⁵; `best²` and
/// `rhs²` may overflow to +∞, which only sets bits).
#[cfg(any(test, not(all(target_arch = "x86_64", target_feature = "sse2"))))]
#[inline(always)]
fn may_beat_portable(g: &Grid, t: usize, v: Point3, n: Point3, gamma: f64, best: f64) -> u32 {
    let (xs, ys, zs) = (
        &g.xs[t..t + GROUP],
        &g.ys[t..t + GROUP],
        &g.zs[t..t + GROUP],
    );
    let b2 = best * best;
    let g1 = (1.0 + gamma) * (1.0 + gamma);
    let mut maybe = [0u32; GROUP];
    for l in 0..GROUP {
        let (dx, dy, dz) = (xs[l] - v[0], ys[l] - v[1], zs[l] - v[2]);
        let d2 = dx * dx + dy * dy + dz * dz;
        let dot = (dx * n[0] + dy * n[1] + dz * n[2]).abs();
        let rhs = best + gamma * dot;
        let near = d2 < b2;
        // The normals are finite (`smallest_eigenvector` scales its input), so `rhs` is.
        let aligned = g1 * d2 < rhs * rhs * (1.0 + 1e-10);
        maybe[l] = u32::from(near & aligned) << l;
    }
    maybe.iter().fold(0, |m, &b| m | b)
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
use may_beat_portable as may_beat;
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "sse2",
    not(target_feature = "avx2")
))]
use may_beat_sse as may_beat;

/// [`may_beat_portable`] in AVX registers of four f64 lanes on AVX2 builds: the SSE2
/// test's operations, lane for lane, so the same bits.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline(always)]
fn may_beat(g: &Grid, t: usize, v: Point3, n: Point3, gamma: f64, best: f64) -> u32 {
    use safe_arch::{bitand_m256d, cmp_op, cmp_op_mask_m256d, m256d, move_mask_m256d};
    let splat = safe_arch::set_splat_m256d;
    let (vx, vy, vz) = (splat(v[0]), splat(v[1]), splat(v[2]));
    let (nx, ny, nz) = (splat(n[0]), splat(n[1]), splat(n[2]));
    let (b2, gam, bestv) = (splat(best * best), splat(gamma), splat(best));
    let (g1, margin) = (splat((1.0 + gamma) * (1.0 + gamma)), splat(1.0 + 1e-10));
    // |x| clears the sign bit.
    let abs = m256d::from_bits([u64::MAX >> 1; 4]);
    let lt = |a, b| cmp_op_mask_m256d::<{ cmp_op!(LessThanOrdered) }>(a, b);
    let mut bits = 0u32;
    for quarter in 0..GROUP / 4 {
        let at = t + 4 * quarter;
        let load = |c: &[f64]| m256d::from_array([c[at], c[at + 1], c[at + 2], c[at + 3]]);
        let (dx, dy, dz) = (load(&g.xs) - vx, load(&g.ys) - vy, load(&g.zs) - vz);
        let d2 = dx * dx + dy * dy + dz * dz;
        let dot = bitand_m256d(dx * nx + dy * ny + dz * nz, abs);
        let rhs = bestv + gam * dot;
        let near = lt(d2, b2);
        // The normals are finite (`smallest_eigenvector` scales its input), so `rhs` is.
        let aligned = lt(g1 * d2, rhs * rhs * margin);
        bits |= (move_mask_m256d(bitand_m256d(near, aligned)) as u32) << (4 * quarter);
    }
    bits
}

/// [`may_beat_portable`] in explicit SSE2 lanes (`safe_arch`'s safe wrappers), two points a
/// register: the same IEEE operations in the same order, so the same bits. Left to
/// LLVM, the scalar loop's lane masks were gathered into bits through shifts and ors
/// (the bench's map: 0.48 → 0.43 ms). On AVX2 builds the tests check it against the
/// portable test too.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[cfg_attr(all(target_feature = "avx2", not(test)), allow(dead_code))]
#[inline(always)]
fn may_beat_sse(g: &Grid, t: usize, v: Point3, n: Point3, gamma: f64, best: f64) -> u32 {
    use safe_arch::{bitand_m128d, cmp_lt_mask_m128d, m128d, move_mask_m128d, set_splat_m128d};
    let splat = set_splat_m128d;
    let (vx, vy, vz) = (splat(v[0]), splat(v[1]), splat(v[2]));
    let (nx, ny, nz) = (splat(n[0]), splat(n[1]), splat(n[2]));
    let b2 = splat(best * best);
    let g1 = splat((1.0 + gamma) * (1.0 + gamma));
    let (gam, bestv, margin) = (splat(gamma), splat(best), splat(1.0 + 1e-10));
    // |x| clears the sign bit.
    let abs = m128d::from_bits([u64::MAX >> 1; 2]);
    let mut bits = 0u32;
    for half in 0..GROUP / 2 {
        let at = t + 2 * half;
        let load = |c: &[f64]| m128d::from_array([c[at], c[at + 1]]);
        let (dx, dy, dz) = (load(&g.xs) - vx, load(&g.ys) - vy, load(&g.zs) - vz);
        let d2 = dx * dx + dy * dy + dz * dz;
        let dot = bitand_m128d(dx * nx + dy * ny + dz * nz, abs);
        let rhs = bestv + gam * dot;
        let near = cmp_lt_mask_m128d(d2, b2);
        // The normals are finite (`smallest_eigenvector` scales its input), so `rhs` is.
        let aligned = cmp_lt_mask_m128d(g1 * d2, rhs * rhs * margin);
        bits |= (move_mask_m128d(bitand_m128d(near, aligned)) as u32) << (2 * half);
    }
    bits
}

/// The per-object contact signal of a contact map (0 for an empty map).
pub fn contact_signal(values: &[f64], signal: ContactSignal) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    match signal {
        ContactSignal::TopKMean { k } => {
            let k = k.clamp(1, values.len());
            let mut v = values.to_vec();
            v.select_nth_unstable_by(values.len() - k, f64::total_cmp);
            v[values.len() - k..].iter().sum::<f64>() / k as f64
        }
        ContactSignal::FractionAbove { threshold } => {
            values.iter().filter(|&&c| c >= threshold).count() as f64 / values.len() as f64
        }
    }
}

#[cfg(test)]
#[path = "contact_tests.rs"]
mod tests;
