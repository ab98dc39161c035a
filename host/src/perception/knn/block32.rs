//! The f32 block of kNN queries: exact queries over large gathered blocks (isolated
//! points), and the block of the k-nearest sums ([`super::sums`]).
//!
//! The cells are gathered as f32 coordinates relative to the centre of the query's cell
//! (the sums copy theirs from one f32 set relative to the grid's centre, see
//! [`Relative32`], and on small grids read each cell's block as a window of its run's
//! block, see [`RunBlock`]; structure of arrays, padded to whole lanes), so the distance
//! pass is a plain 8-lane loop that LLVM vectorises for the build's target (the sums'
//! kernels use explicit lanes: 256-bit ones in `avx` on AVX2 builds, else SSE2 ones in
//! [`sse`]). The f32 squared distances differ from the f64 ones (nanoflann's, see
//! [`dist2`]) by at most `ε` ([`eps_bound`] has the proof). With `t` any threshold that
//! at least k f32 distances reach, the k-th exact distance is at most `t + ε`, so every
//! point among the exact k nearest has an f32 distance at most `t + 2ε`: only those
//! (usually exactly k) are recomputed in f64 and, if more than k, selected exactly. The
//! threshold comes from vectorised counts, starting from the previous query's k-th
//! distance.

// The sums' kernels: 256-bit when the build targets AVX2, else SSE2 (the x86-64
// baseline; `glam`'s portable lanes elsewhere). The SSE kernels are compiled in every
// build, so that the tests of an AVX2 build check the two against each other.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
mod avx;
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
pub(super) mod lanes;
mod run;
#[cfg_attr(
    all(target_arch = "x86_64", target_feature = "avx2", not(test)),
    allow(dead_code)
)]
mod sse;
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
use avx as kernels;
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
use sse as kernels;

use super::Knn;
use crate::perception::Point3;
use crate::perception::grid::{Grid, dist2};
pub(super) use run::RunBlock;

/// Lanes of the distance and count loops.
const LANES: usize = 8;
/// Values per step of the sums' kernels (four SSE or two AVX registers); the block (a
/// run block's window, from its start) is padded to a multiple of it.
const WIDE: usize = 16;
/// Relative coordinates beyond this go to the f64 fallback (f32 squares would overflow).
const MAX_REL: f64 = 1e15;
/// Values per copy of the sums' gathers of spans longer than [`CELL_COPY`].
const COPY: usize = 4;
/// A run block copies a cell of up to this many points in one fixed-size step.
const CELL_COPY: usize = 16;
/// Largest half extent (cells) of a grid whose points the sums copy from one f32 set
/// relative to its centre: the error bounds are then at most about `50·5u·h`.
const GLOBAL_HALF_CELLS: f64 = 48.0;
/// Count refinements of the threshold per query.
const REFINE: usize = 4;
/// A threshold reached by at most this many more than k values is accepted.
const SLOP: usize = 1;
/// Up to this many surplus candidates are dropped one by one; beyond, a selection.
const DROP: usize = 4;

/// The gathered block in f32 (coordinates relative to `origin`).
#[derive(Debug, Default, Clone)]
pub(super) struct Block32 {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    /// Grid positions of the gathered points (padding: 0).
    pos: Vec<u32>,
    /// Real (non-padding) points; 0 when the block cannot use f32.
    len: usize,
    /// Start of the points the sums read (a cell's window of a [`RunBlock`]; else 0).
    start: usize,
    origin: Point3,
    /// Bound of the f32 distance error (metres²).
    eps: f64,
    /// Bound (metres) of every gathered point's offset from `origin`, along each axis.
    half_extent: f64,
    /// Counts the gathers, so that a caller can tell whether its block was replaced.
    generation: u64,
    /// f32 squared distances of the last pass.
    d: Vec<f32>,
    /// Their f32 square roots (the sums' passes only).
    roots: Vec<f32>,
    /// Scratch of the compaction: one bit per lane, and the kept lanes.
    masks: Vec<u8>,
    idx: Vec<u32>,
}

/// Every sorted point of a grid in f32, relative to the centre of the grid's box: the
/// sums' blocks copy their spans from here (no conversion per block). The f32 error bounds
/// grow with a block's distance from the centre (see [`Block32::gather_coords`]), so this
/// is only used for grids at most [`GLOBAL_HALF_CELLS`] cells from the centre; on an
/// object-sized cloud the bounds stay well below a micrometre.
#[derive(Debug, Default, Clone)]
pub(super) struct Relative32 {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    origin: Point3,
    /// Whether the grid is small enough (in cells) to be copied from here.
    usable: bool,
    /// Every point of the grid lies within this (metres) of `origin` along each axis.
    half_m: f64,
}

impl Relative32 {
    /// Whether the grid is small enough for its blocks to be copied from here.
    pub fn usable(&self) -> bool {
        self.usable
    }

    /// Converts the sorted points of `grid`, if it is small enough to use them.
    pub fn build(&mut self, grid: &Grid) {
        // Half the grid's extent, in cells: beyond it (a cloud with far outliers) the
        // bounds would be too wide, and the blocks are converted cell by cell instead.
        let half = 0.5 * (0..3).map(|a| grid.dims[a] as f64).fold(0.0, f64::max);
        self.usable = half <= GLOBAL_HALF_CELLS;
        self.half_m = half * grid.h;
        self.x.clear();
        self.y.clear();
        self.z.clear();
        if !self.usable {
            return;
        }
        for a in 0..3 {
            self.origin[a] = grid.origin[a] + 0.5 * grid.dims[a] as f64 * grid.h;
        }
        let o = self.origin;
        push_rel(&mut self.x, &grid.xs, o[0]);
        push_rel(&mut self.y, &grid.ys, o[1]);
        push_rel(&mut self.z, &grid.zs, o[2]);
        // Room for the block copies' overshoot (a run block copies cells in one step of
        // `CELL_COPY`).
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            v.extend([0.0; CELL_COPY]);
        }
    }
}

/// Bound of `|d32 − d64|` for coordinates whose offsets from the block origin are at most
/// `l` (metres) in absolute value.
///
/// With `u = 2⁻²⁴`: each relative f32 coordinate is within `u·l(1 + 2⁻²⁹)` of the exact
/// offset (one f64 subtraction, then rounding to f32). A difference of two is at most `2l`,
/// so its f32 value is within `2ul + u·2l = 4ul` of the exact difference (to first order);
/// its square within `4ul · 4l + u·4l² = 20ul²`; the two f32 additions of values at most
/// `12l²` add `24ul²`: `3·20 + 24 = 84 ul²` in all. The f64 result is within `1e-15·l²` of
/// the exact value. 128 covers all of it with a wide margin for the second-order terms.
fn eps_bound(l: f64) -> f64 {
    128.0 * f64::from(f32::EPSILON) * 0.5 * l * l
}

/// How far (metres, along each axis) from `origin` the points within `reach + 0.5` cells
/// of the centre of cell `c` lie: that centre's offset from `origin` (0 when the origin is
/// the centre itself) plus the reach; when the origin is the grid's centre (`rel` usable),
/// the whole grid also lies within its half extent of it.
fn within_around(grid: &Grid, rel: &Relative32, origin: Point3, c: [i64; 3], reach: f64) -> f64 {
    let off = (0..3)
        .map(|a| (grid.cell_lo(c[a], a) + 0.5 * grid.h - origin[a]).abs())
        .fold(0.0, f64::max);
    let within = off + (reach + 0.5) * grid.h;
    if rel.usable {
        within.min(rel.half_m)
    } else {
        within
    }
}

/// The bound `l` of the error analyses for points within `within` (metres) of `origin`
/// along each axis: up to the rounding of the points' cell assignment (relative 2⁻⁵³ of
/// the grid's extent, at most 2²⁰ cells) and of the origin and `within` themselves, which
/// the last term covers many times over. NaN or beyond [`MAX_REL`]: f32 cannot be used.
fn half_extent_for(grid: &Grid, origin: Point3, within: f64) -> f64 {
    let extent = (0..3).map(|a| grid.dims[a] as f64).fold(0.0, f64::max) * grid.h;
    let mag = origin.iter().fold(0.0f64, |m, &v| m.max(v.abs()));
    within * (1.0 + 1e-9) + 64.0 * f64::EPSILON * (mag + extent + grid.h)
}

/// Appends `xs − o` in f32.
#[inline]
fn push_rel(v: &mut Vec<f32>, xs: &[f64], o: f64) {
    v.extend(xs.iter().map(|&x| (x - o) as f32));
}

impl Block32 {
    /// Starts a block relative to the centre of cell `c`.
    pub fn begin(&mut self, grid: &Grid, c: [i64; 3]) {
        self.generation = self.generation.wrapping_add(1);
        self.start = 0;
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.pos.clear();
        for a in 0..3 {
            self.origin[a] = grid.cell_lo(c[a], a) + 0.5 * grid.h;
        }
    }

    /// Appends the grid's sorted points `s0..e0`.
    #[inline]
    pub fn push_span(&mut self, grid: &Grid, s0: usize, e0: usize) {
        let o = self.origin;
        push_rel(&mut self.x, &grid.xs[s0..e0], o[0]);
        push_rel(&mut self.y, &grid.ys[s0..e0], o[1]);
        push_rel(&mut self.z, &grid.zs[s0..e0], o[2]);
        self.pos.extend(s0 as u32..e0 as u32);
    }

    /// Pads the block and sets its error bound; every pushed point lies in a cell at most
    /// `reach` cells from the origin's cell along each axis.
    #[inline]
    pub fn finish(&mut self, grid: &Grid, reach: i64) {
        self.len = self.pos.len();
        // Padding: f32::MAX coordinates give an infinite distance, beyond every threshold.
        let padded = self.len.next_multiple_of(WIDE);
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            v.resize(padded, f32::MAX);
        }
        self.pos.resize(padded, 0);
        self.d.resize(padded, 0.0);
        self.roots.resize(padded, 0.0);
        self.masks.resize(padded / LANES, 0);
        self.idx.resize(padded, 0);
        self.set_bound(grid, (reach as f64 + 0.5) * grid.h);
    }

    /// Gathers the grid's sorted points `s0..e0` of every span in f32, for the k-nearest
    /// sums, which never ask which point is which: copied from `rel` (relative to the
    /// grid's centre) when it is usable, else converted relative to the centre of cell
    /// `c`. Every span lies in cells at most `reach` cells from `c` along each axis.
    #[inline]
    pub fn gather_coords(
        &mut self,
        grid: &Grid,
        rel: &Relative32,
        c: [i64; 3],
        spans: &[(usize, usize)],
        reach: i64,
    ) {
        self.generation = self.generation.wrapping_add(1);
        self.start = 0;
        let total: usize = spans.iter().map(|&(s0, e0)| e0 - s0).sum();
        let padded = total.next_multiple_of(WIDE);
        let centre: Point3 = std::array::from_fn(|a| grid.cell_lo(c[a], a) + 0.5 * grid.h);
        if rel.usable {
            self.origin = rel.origin;
            self.copy_spans(rel, spans, padded);
        } else {
            self.origin = centre;
            self.convert_spans(grid, spans, padded);
        }
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            // Padding: f32::MAX coordinates give an infinite distance.
            v[total..].fill(f32::MAX);
            v.truncate(padded);
        }
        self.pos.clear();
        self.d.resize(padded, 0.0);
        self.roots.resize(padded, 0.0);
        self.len = total;
        self.set_bound_around(grid, rel, c, reach as f64);
    }

    /// Sets the error bounds for points within `reach + 0.5` cells of the centre of cell
    /// `c` along each axis (see [`within_around`]).
    fn set_bound_around(&mut self, grid: &Grid, rel: &Relative32, c: [i64; 3], reach: f64) {
        let within = within_around(grid, rel, self.origin, c, reach);
        self.set_bound(grid, within);
    }

    /// Copies the spans from `rel`.
    #[inline]
    fn copy_spans(&mut self, rel: &Relative32, spans: &[(usize, usize)], padded: usize) {
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            v.resize(padded + CELL_COPY, 0.0);
        }
        let mut at = 0;
        for &(s0, e0) in spans {
            self.copy_from(rel, s0, e0 - s0, at);
            at += e0 - s0;
        }
    }

    /// Copies `n` sorted points from `s0` in `rel` to `at`. Spans are short (a few cells):
    /// up to [`CELL_COPY`] points are copied in one fixed step (a loop's exit would
    /// mispredict on their varying sizes), longer ones in whole groups of [`COPY`], rather
    /// than by a call to memcpy per span and axis. The overshoot (`rel` and the block have
    /// room for it) is overwritten by the next copy or the padding.
    #[inline]
    fn copy_from(&mut self, rel: &Relative32, s0: usize, n: usize, at: usize) {
        if n <= CELL_COPY {
            let r = s0..s0 + CELL_COPY;
            self.x[at..at + CELL_COPY].copy_from_slice(&rel.x[r.clone()]);
            self.y[at..at + CELL_COPY].copy_from_slice(&rel.y[r.clone()]);
            self.z[at..at + CELL_COPY].copy_from_slice(&rel.z[r]);
            return;
        }
        let n = n.next_multiple_of(COPY);
        let dst = self.x[at..at + n]
            .chunks_exact_mut(COPY)
            .zip(self.y[at..at + n].chunks_exact_mut(COPY))
            .zip(self.z[at..at + n].chunks_exact_mut(COPY));
        let src = rel.x[s0..s0 + n]
            .chunks_exact(COPY)
            .zip(rel.y[s0..s0 + n].chunks_exact(COPY))
            .zip(rel.z[s0..s0 + n].chunks_exact(COPY));
        for (((dx, dy), dz), ((sx, sy), sz)) in dst.zip(src) {
            dx.copy_from_slice(sx);
            dy.copy_from_slice(sy);
            dz.copy_from_slice(sz);
        }
    }

    /// Converts the spans relative to the block's origin.
    #[inline]
    fn convert_spans(&mut self, grid: &Grid, spans: &[(usize, usize)], padded: usize) {
        let o = self.origin;
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            v.resize(padded, 0.0);
        }
        let (mut xs, mut ys, mut zs) = (&mut self.x[..], &mut self.y[..], &mut self.z[..]);
        for &(s0, e0) in spans {
            let n = e0 - s0;
            let (x, xr) = xs.split_at_mut(n);
            let (y, yr) = ys.split_at_mut(n);
            let (z, zr) = zs.split_at_mut(n);
            for (((x, y), z), p) in x.iter_mut().zip(y).zip(z).zip(&grid.pts[s0..e0]) {
                *x = (p[0] - o[0]) as f32;
                *y = (p[1] - o[1]) as f32;
                *z = (p[2] - o[2]) as f32;
            }
            (xs, ys, zs) = (xr, yr, zr);
        }
    }

    /// Sets the error bounds for points within `within` (metres) of the origin along each
    /// axis.
    fn set_bound(&mut self, grid: &Grid, within: f64) {
        let l = half_extent_for(grid, self.origin, within);
        if l.is_nan() || l > MAX_REL {
            self.len = 0;
        }
        self.eps = eps_bound(l);
        self.half_extent = l;
    }

    /// Changes whenever another block is gathered.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Number of real points in the block (0 when the block cannot use f32).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Bound (metres) of every gathered point's offset from the origin along each axis.
    pub fn half_extent(&self) -> f64 {
        self.half_extent
    }

    /// `q` relative to the block's origin, in f32 (as the gathered points).
    pub fn relative(&self, q: Point3) -> [f32; 3] {
        let o = self.origin;
        [
            (q[0] - o[0]) as f32,
            (q[1] - o[1]) as f32,
            (q[2] - o[2]) as f32,
        ]
    }

    /// Computes the f32 distances to `q` (relative) and counts those at most `t`.
    #[inline]
    pub fn pass(&mut self, q: [f32; 3], t: f32) -> usize {
        // The exact path's blocks start at 0 (only a run block's window does not).
        debug_assert_eq!(self.start, 0);
        let mut cnt = [0u32; LANES];
        let pts = self
            .x
            .chunks_exact(LANES)
            .zip(self.y.chunks_exact(LANES))
            .zip(self.z.chunks_exact(LANES));
        for (((xs, ys), zs), ds) in pts.zip(self.d.chunks_exact_mut(LANES)) {
            for l in 0..LANES {
                let dx = xs[l] - q[0];
                let dy = ys[l] - q[1];
                let dz = zs[l] - q[2];
                let d = dx * dx + dy * dy + dz * dz;
                ds[l] = d;
                cnt[l] += u32::from(d <= t);
            }
        }
        cnt.iter().map(|&c| c as usize).sum()
    }

    /// Computes the f32 distances to `q` (relative) from the block's start (a run block's
    /// window), keeps their square roots, and counts the distances at most each of `ts`.
    #[inline(always)]
    pub fn pass_counts<const N: usize>(&mut self, q: [f32; 3], ts: [f32; N]) -> [usize; N] {
        kernels::pass_counts(self, q, ts)
    }

    /// Number of [`Self::pass_counts`]'s distances at most `t`.
    #[inline(always)]
    pub fn count4(&self, t: f32) -> usize {
        kernels::count4(self, t)
    }

    /// Number of [`Self::pass_counts`]'s distances equal to `v`.
    #[inline(always)]
    pub fn count_equal(&self, v: f32) -> usize {
        kernels::count_equal(self, v)
    }

    /// Largest of [`Self::pass_counts`]'s distances at most `t` (0 if none).
    #[inline(always)]
    pub fn max_at_most(&self, t: f32) -> f32 {
        kernels::max_at_most(self, t)
    }

    /// Sum of the f32 square roots of [`Self::pass_counts`]'s distances at most `t`, and
    /// the largest of those distances (0 if none); the kernels' docs give the order of
    /// the additions, which the error analysis of the sums covers.
    #[inline(always)]
    pub fn root_sum_max(&self, t: f32) -> (f64, f32) {
        kernels::root_sum_max(self, t)
    }

    /// Number of the last pass's distances at most `t`.
    #[inline]
    pub fn count(&self, t: f32) -> usize {
        let mut cnt = [0u32; LANES];
        for ds in self.d.chunks_exact(LANES) {
            for l in 0..LANES {
                cnt[l] += u32::from(ds[l] <= t);
            }
        }
        cnt.iter().map(|&c| c as usize).sum()
    }
}

impl Knn {
    /// Exact k nearest of `q` (grid point) within the gathered f32 block, written to the
    /// front of `near`; returns the k-th squared distance. `guess2` estimates it (or is
    /// infinite). Requires `self.b32.len() >= k`.
    pub(super) fn query32(&mut self, grid: &Grid, q: Point3, k: usize, guess2: f64) -> f64 {
        let b = &mut self.b32;
        let o = b.origin;
        let q32 = [
            (q[0] - o[0]) as f32,
            (q[1] - o[1]) as f32,
            (q[2] - o[2]) as f32,
        ];
        let g = if guess2.is_finite() {
            guess2
        } else {
            grid.h * grid.h
        };
        let mut t = g.min(f64::from(f32::MAX)) as f32;
        let mut c = b.pass(q32, t);
        // Bracket: lo is reached by fewer than k values, hi by at least k.
        let (mut lo, mut lo_c) = (0.0f32, 0usize);
        let (mut hi, mut hi_c) = (f32::MAX, b.len);
        let mut refined = 0;
        loop {
            if c >= k {
                if c <= hi_c {
                    (hi, hi_c) = (t, c);
                }
            } else {
                (lo, lo_c) = (t, c);
            }
            if hi_c <= k + SLOP || refined == REFINE {
                break;
            }
            refined += 1;
            // Counts grow about linearly with d² on a surface.
            let want = k as f32 + 0.5;
            let next = if hi < f32::MAX && lo_c > 0 {
                lo + (hi - lo) * (want - lo_c as f32) / (hi_c - lo_c) as f32
            } else if hi < f32::MAX {
                hi * want / hi_c as f32
            } else {
                t * (want / c.max(1) as f32).max(2.0)
            };
            if !(next > lo && next < hi) {
                break;
            }
            t = next;
            c = b.count(t);
        }
        // Everything among the exact k nearest has an f32 distance at most hi + 2ε; the
        // f32 rounding of the threshold is covered by the relative bump.
        let keep = if hi < f32::MAX {
            ((f64::from(hi) + 2.0 * b.eps) * (1.0 + 1e-6)) as f32
        } else {
            f32::MAX
        };
        for (mk, ds) in b.masks.iter_mut().zip(b.d.chunks_exact(LANES)) {
            let mut m = 0u8;
            for l in 0..LANES {
                m |= u8::from(ds[l] <= keep) << l;
            }
            *mk = m;
        }
        let mut m = 0usize;
        let idx = &mut b.idx;
        for (ci, &mk) in b.masks.iter().enumerate() {
            if mk != 0 {
                // m + LANES <= padded length: at most the lanes of earlier chunks are kept.
                for l in 0..LANES {
                    idx[m] = (ci * LANES + l) as u32;
                    m += usize::from((mk >> l) & 1);
                }
            }
        }
        if self.near_d.len() < m {
            self.near_d.resize(m, 0.0);
            self.near_p.resize(m, 0);
        }
        for ((&j, d), p) in idx[..m].iter().zip(&mut self.near_d).zip(&mut self.near_p) {
            let s = b.pos[j as usize];
            *d = dist2(grid.point(s as usize), q);
            *p = s;
        }
        self.n_near = m;
        if m > k && m <= k + DROP {
            // Drop the largest exact values one by one (ties: any of them).
            let (d, p) = (&mut self.near_d, &mut self.near_p);
            for len in (k + 1..=m).rev() {
                let mut at = 0;
                for i in 1..len {
                    if d[i] > d[at] {
                        at = i;
                    }
                }
                d.swap(at, len - 1);
                p.swap(at, len - 1);
            }
            self.n_near = k;
            return d[..k].iter().fold(0.0f64, |a, &v| a.max(v));
        }
        if m == k {
            self.near_d[..k].iter().fold(0.0f64, |a, &v| a.max(v))
        } else {
            self.select(k, f64::from(hi))
        }
    }
}
