//! The explicit SSE kernels of the k-nearest sums ([`super::super::sums`]) over the
//! gathered f32 block: one pass of squared distances (and their roots) with two counts,
//! counts, the largest value with its multiplicity, and the sum of roots.
//!
//! They use `glam::Vec4` (SSE2 in the x86-64 baseline, no `unsafe`), and integer counts
//! through `safe_arch`'s safe SSE2 wrappers, in steps of four registers, with independent
//! accumulators: left to LLVM, the same loops were either
//! scalar (float reductions are not reassociated) or vectorised across chunks with
//! transposes and spills. The arithmetic is lane-wise IEEE f32, in the scalar order, so
//! the error analysis of the sums holds.

use glam::{DVec4, Vec4};

use super::{Block32, WIDE};

/// Lanes of one SSE register of f32.
const SSE: usize = 4;

/// Like [`Block32::pass`] (explicit SSE lanes), counting the distances at most each of
/// the thresholds `ts`, and keeping the distances' square roots for
/// [`root_sum_max`].
#[inline]
pub(super) fn pass_counts<const N: usize>(
    b: &mut Block32,
    q: [f32; 3],
    ts: [f32; N],
) -> [usize; N] {
    let (qx, qy, qz) = (Vec4::splat(q[0]), Vec4::splat(q[1]), Vec4::splat(q[2]));
    let ts = ts.map(Vec4::splat);
    let mut cs = [Counts::zero(); N];
    // From the window's start; `d` has the window's length.
    let s = b.start;
    let pts = b.x[s..]
        .chunks_exact(WIDE)
        .zip(b.y[s..].chunks_exact(WIDE))
        .zip(b.z[s..].chunks_exact(WIDE));
    let out =
        b.d.chunks_exact_mut(WIDE)
            .zip(b.roots.chunks_exact_mut(WIDE));
    for (((xs, ys), zs), (ds, rs)) in pts.zip(out) {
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
            // The roots here, where the square-root unit is otherwise idle, rather
            // than in the sum's pass (which they bounded).
            v.sqrt().write_to_slice(&mut rs[j * SSE..(j + 1) * SSE]);
        }
        for (c, &t) in cs.iter_mut().zip(&ts) {
            c.add_at_most(d, t);
        }
    }
    cs.map(Counts::total)
}

/// Number of the last pass's distances at most `t`.
#[inline]
pub(super) fn count4(b: &Block32, t: f32) -> usize {
    let t = Vec4::splat(t);
    let mut c = Counts::zero();
    for ds in b.d.chunks_exact(WIDE) {
        c.add_at_most(load4(ds), t);
    }
    c.total()
}

/// Number of the last pass's distances equal to `v`.
#[inline]
pub(super) fn count_equal(b: &Block32, v: f32) -> usize {
    let v = Vec4::splat(v);
    let mut c = Counts::zero();
    for ds in b.d.chunks_exact(WIDE) {
        c.add_equal(load4(ds), v);
    }
    c.total()
}

/// Largest of the last pass's distances at most `t` (0 if none).
#[inline]
pub(super) fn max_at_most(b: &Block32, t: f32) -> f32 {
    let t = Vec4::splat(t);
    let mut top = [Vec4::ZERO; 4];
    for ds in b.d.chunks_exact(WIDE) {
        for (tp, d) in top.iter_mut().zip(load4(ds)) {
            *tp = tp.max(Vec4::select(d.cmple(t), d, Vec4::ZERO));
        }
    }
    top[0].max(top[1]).max(top[2].max(top[3])).max_element()
}

/// Sum of the f32 square roots of the distances at most `t` of the last
/// [`pass_counts`] (which keeps the roots; [`Block32::pass`] does not), and the
/// largest of those distances (0 if none). Each lane adds four roots in f32 (two
/// roundings deep: relative error at most `2u` of the sum), then accumulates in f64
/// (the caller bounds that part too).
#[inline]
pub(super) fn root_sum_max(b: &Block32, t: f32) -> (f64, f32) {
    let t = Vec4::splat(t);
    let mut acc = DVec4::ZERO;
    let mut top = Vec4::ZERO;
    for (ds, rs) in b.d.chunks_exact(WIDE).zip(b.roots.chunks_exact(WIDE)) {
        let d = load4(ds);
        let m = d.map(|d| d.cmple(t));
        let kept = |x: [Vec4; 4], j: usize| Vec4::select(m[j], x[j], Vec4::ZERO);
        top = top.max(kept(d, 0).max(kept(d, 1)).max(kept(d, 2).max(kept(d, 3))));
        let r = load4(rs);
        let s = (kept(r, 0) + kept(r, 1)) + (kept(r, 2) + kept(r, 3));
        acc += s.as_dvec4();
    }
    (acc.element_sum(), top.max_element())
}

/// Four SSE registers from a chunk of `WIDE` values.
#[inline(always)]
fn load4(ds: &[f32]) -> [Vec4; 4] {
    std::array::from_fn(|j| Vec4::from_slice(&ds[j * SSE..(j + 1) * SSE]))
}

/// Per-lane counts of the values passing a comparison. On x86-64 they are integer lanes
/// from which each compare mask (all ones, −1) is subtracted: SSE2 `paddd`/`psubd`
/// through `safe_arch`'s safe wrappers, two instructions a register fewer than masking
/// 1.0 into f32 lanes and a one-cycle add chain (SOR A 1.92 → 1.76 ms). Elsewhere, f32
/// lanes of 1.0 (exact below 2²⁴ values; only counts near k decide anything).
#[derive(Clone, Copy)]
struct Counts(
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))] safe_arch::m128i,
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))] Vec4,
);

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
impl Counts {
    #[inline(always)]
    fn zero() -> Self {
        Self(safe_arch::zeroed_m128i())
    }

    /// Counts the true lanes of the four compare masks: subtracts them (−1 per true lane).
    #[inline(always)]
    fn add_masks(&mut self, m: [glam::BVec4A; 4]) {
        use safe_arch::{add_i32_m128i, cast_to_m128i_from_m128, m128, sub_i32_m128i};
        let m = m.map(|b| cast_to_m128i_from_m128(m128(b.into())));
        let s = add_i32_m128i(add_i32_m128i(m[0], m[1]), add_i32_m128i(m[2], m[3]));
        self.0 = sub_i32_m128i(self.0, s);
    }

    #[inline(always)]
    fn total(self) -> usize {
        let lanes: [i32; 4] = self.0.into();
        // Subtracting the masks (−1) counted up: every lane holds its count.
        lanes.iter().fold(0u32, |a, &c| a.wrapping_add(c as u32)) as usize
    }
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
impl Counts {
    #[inline(always)]
    fn zero() -> Self {
        Self(Vec4::ZERO)
    }

    /// Counts the true lanes of the four compare masks: adds 1.0 per true lane.
    #[inline(always)]
    fn add_masks(&mut self, m: [glam::BVec4A; 4]) {
        let one = |b| Vec4::select(b, Vec4::ONE, Vec4::ZERO);
        self.0 += (one(m[0]) + one(m[1])) + (one(m[2]) + one(m[3]));
    }

    #[inline(always)]
    fn total(self) -> usize {
        self.0.element_sum() as usize
    }
}

impl Counts {
    /// Adds, per lane, how many of the four registers are at most `t`.
    #[inline(always)]
    fn add_at_most(&mut self, d: [Vec4; 4], t: Vec4) {
        self.add_masks(d.map(|x| x.cmple(t)));
    }

    /// Adds, per lane, how many of the four registers equal `v`.
    #[inline(always)]
    fn add_equal(&mut self, d: [Vec4; 4], v: Vec4) {
        self.add_masks(d.map(|x| x.cmpeq(v)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_counts_total_the_passing_values() {
        let d = [
            Vec4::new(1.0, 2.0, 3.0, 4.0),
            Vec4::new(2.5, 2.5, 9.0, f32::INFINITY),
            Vec4::new(f32::NAN, 0.0, -1.0, 2.6),
            Vec4::splat(2.5),
        ];
        let scalar = |f: &dyn Fn(f32) -> bool| {
            d.iter()
                .flat_map(|v| v.to_array())
                .filter(|&x| f(x))
                .count()
        };
        let mut c = Counts::zero();
        for _ in 0..3 {
            c.add_at_most(d, Vec4::splat(2.5));
        }
        assert_eq!(c.total(), 3 * scalar(&|x| x <= 2.5));
        assert_eq!(c.total(), 3 * 10);
        let mut e = Counts::zero();
        e.add_equal(d, Vec4::splat(2.5));
        assert_eq!(e.total(), scalar(&|x| x == 2.5));
        assert_eq!(e.total(), 6);
        assert_eq!(Counts::zero().total(), 0);
    }

    /// The roots kept by the distance pass give the sum the pass used to compute itself:
    /// per lane `(√r0 + √r1) + (√r2 + √r3)` in f32 over the masked values, in f64 across
    /// steps, lanes added in order; bit for bit, as the error analysis assumes.
    #[test]
    fn root_sum_is_the_masked_sum_of_roots_bit_for_bit() {
        let mut r = crate::rng::Rng::seed_from_u64(9);
        let n = 3 * WIDE;
        let mut b = Block32::default();
        for v in [&mut b.x, &mut b.y, &mut b.z] {
            v.extend((0..n).map(|_| (r.next_f64() * 0.02 - 0.01) as f32));
        }
        b.x[n - 1] = f32::MAX; // padding: an infinite distance
        b.d.resize(n, 0.0);
        b.roots.resize(n, 0.0);
        let q = [0.001f32, -0.002, 0.0005];
        pass_counts(&mut b, q, [1e-5, 4e-5]);
        for t in [0.0f32, 2e-5, 6e-5, f32::MAX] {
            let (sum, top) = root_sum_max(&b, t);
            let kept = |i: usize| if b.d[i] <= t { b.d[i] } else { 0.0 };
            let mut acc = [0.0f64; SSE];
            for c in (0..n).step_by(WIDE) {
                for (l, a) in acc.iter_mut().enumerate() {
                    let root = |j: usize| kept(c + j * SSE + l).sqrt();
                    *a += f64::from((root(0) + root(1)) + (root(2) + root(3)));
                }
            }
            let want = ((acc[0] + acc[1]) + acc[2]) + acc[3];
            assert_eq!(sum.to_bits(), want.to_bits(), "t {t}");
            let want_top = (0..n).map(kept).fold(0.0f32, f32::max);
            assert_eq!(top, want_top, "t {t}");
        }
    }
}
