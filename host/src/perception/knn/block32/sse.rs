//! The explicit SSE kernels of the k-nearest sums ([`super::super::sums`]) over the
//! gathered f32 block: one pass of squared distances with two counts, counts, the
//! largest value with its multiplicity, and the sum of roots.
//!
//! They use `glam::Vec4` (SSE2 in the x86-64 baseline, no `unsafe`) in steps of four
//! registers, with independent accumulators: left to LLVM, the same loops were either
//! scalar (float reductions are not reassociated) or vectorised across chunks with
//! transposes and spills. The arithmetic is lane-wise IEEE f32, in the scalar order, so
//! the error analysis of the sums holds.

use glam::{DVec4, Vec4};

use super::Block32;

/// Lanes of one SSE register of f32.
const SSE: usize = 4;
/// Values per step (four registers); the block (a run block's window, from its start) is
/// padded to a multiple of it.
pub(super) const WIDE: usize = 16;

impl Block32 {
    /// Like [`Self::pass`] (explicit SSE lanes), counting the distances at most each of
    /// the thresholds `ts`.
    #[inline]
    pub fn pass_counts<const N: usize>(&mut self, q: [f32; 3], ts: [f32; N]) -> [usize; N] {
        let (qx, qy, qz) = (Vec4::splat(q[0]), Vec4::splat(q[1]), Vec4::splat(q[2]));
        let ts = ts.map(Vec4::splat);
        let mut cs = [Vec4::ZERO; N];
        // From the window's start; `d` has the window's length.
        let s = self.start;
        let pts = self.x[s..]
            .chunks_exact(WIDE)
            .zip(self.y[s..].chunks_exact(WIDE))
            .zip(self.z[s..].chunks_exact(WIDE));
        for (((xs, ys), zs), ds) in pts.zip(self.d.chunks_exact_mut(WIDE)) {
            let d: [Vec4; 4] = std::array::from_fn(|j| {
                let r = j * SSE..(j + 1) * SSE;
                let dx = Vec4::from_slice(&xs[r.clone()]) - qx;
                let dy = Vec4::from_slice(&ys[r.clone()]) - qy;
                let dz = Vec4::from_slice(&zs[r]) - qz;
                // The scalar evaluation order, so the error analysis of the f32 path holds.
                dx * dx + dy * dy + dz * dz
            });
            for (j, v) in d.iter().enumerate() {
                v.write_to_slice(&mut ds[j * SSE..(j + 1) * SSE]);
            }
            for (c, &t) in cs.iter_mut().zip(&ts) {
                *c += ones(d, t);
            }
        }
        cs.map(lanes_count)
    }

    /// Number of the last pass's distances at most `t`.
    #[inline]
    pub fn count4(&self, t: f32) -> usize {
        let t = Vec4::splat(t);
        let mut c = Vec4::ZERO;
        for ds in self.d.chunks_exact(WIDE) {
            c += ones(load4(ds), t);
        }
        lanes_count(c)
    }

    /// Number of the last pass's distances equal to `v`.
    #[inline]
    pub fn count_equal(&self, v: f32) -> usize {
        let v = Vec4::splat(v);
        let mut c = Vec4::ZERO;
        for ds in self.d.chunks_exact(WIDE) {
            let d = load4(ds);
            let one = |x: Vec4| Vec4::select(x.cmpeq(v), Vec4::ONE, Vec4::ZERO);
            c += (one(d[0]) + one(d[1])) + (one(d[2]) + one(d[3]));
        }
        lanes_count(c)
    }

    /// Largest of the last pass's distances at most `t` (0 if none).
    #[inline]
    pub fn max_at_most(&self, t: f32) -> f32 {
        let t = Vec4::splat(t);
        let mut top = [Vec4::ZERO; 4];
        for ds in self.d.chunks_exact(WIDE) {
            for (tp, d) in top.iter_mut().zip(load4(ds)) {
                *tp = tp.max(Vec4::select(d.cmple(t), d, Vec4::ZERO));
            }
        }
        top[0].max(top[1]).max(top[2].max(top[3])).max_element()
    }

    /// Sum of the f32 square roots of the last pass's distances at most `t`, and the
    /// largest of those distances (0 if none). Each lane adds four roots in f32 (two
    /// roundings deep: relative error at most `2u` of the sum), then accumulates in f64
    /// (the caller bounds that part too).
    #[inline]
    pub fn root_sum_max(&self, t: f32) -> (f64, f32) {
        let t = Vec4::splat(t);
        let mut acc = DVec4::ZERO;
        let mut top = Vec4::ZERO;
        for ds in self.d.chunks_exact(WIDE) {
            let r = load4(ds).map(|d| Vec4::select(d.cmple(t), d, Vec4::ZERO));
            top = top.max(r[0].max(r[1]).max(r[2].max(r[3])));
            let s = (r[0].sqrt() + r[1].sqrt()) + (r[2].sqrt() + r[3].sqrt());
            acc += s.as_dvec4();
        }
        (acc.element_sum(), top.max_element())
    }
}

/// Four SSE registers from a chunk of `WIDE` values.
#[inline(always)]
fn load4(ds: &[f32]) -> [Vec4; 4] {
    std::array::from_fn(|j| Vec4::from_slice(&ds[j * SSE..(j + 1) * SSE]))
}

/// Per lane, how many of the four registers are at most `t` (as f32).
#[inline(always)]
fn ones(d: [Vec4; 4], t: Vec4) -> Vec4 {
    let one = |x: Vec4| Vec4::select(x.cmple(t), Vec4::ONE, Vec4::ZERO);
    (one(d[0]) + one(d[1])) + (one(d[2]) + one(d[3]))
}

/// Total of f32 lane counts: exact below 2²⁴ points, and only counts near k (far below)
/// decide anything.
#[inline(always)]
fn lanes_count(c: Vec4) -> usize {
    c.element_sum() as usize
}
