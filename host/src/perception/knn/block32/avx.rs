//! The AVX2 kernels of the k-nearest sums ([`super::super::sums`]): the same five loops
//! as [`super::sse`], in 256-bit registers of eight f32 lanes, two registers a step of
//! [`WIDE`] values (so the blocks keep the SSE kernels' padding).
//!
//! They are compiled instead of the SSE kernels when the build targets AVX2 (the
//! workspace's `.cargo/config.toml` builds for the CPU it runs on), through `safe_arch`'s
//! safe wrappers, which exist only under that target feature: no `unsafe`, and no
//! run-time dispatch. The arithmetic is lane-wise IEEE f32 in the scalar order, as in
//! [`super::sse`]; the distances and their counts are bit for bit the SSE kernels'. The
//! sum of roots groups its additions differently: each of eight lanes adds two roots in
//! f32 (one rounding, within the `2u` the error analysis allows for), then accumulates in
//! f64 (eight lanes instead of four; the analysis's `(k + 24)·2⁻⁵³` covers the four
//! more additions of the lane total).

use safe_arch::{
    add_i32_m256i, add_m256, add_m256d, bitand_m256, cast_to_m256i_from_m256, cmp_op,
    cmp_op_mask_m256, convert_to_m256d_from_m128, extract_m128_from_m256, load_unaligned_m256,
    m256, m256d, m256i, max_m256, mul_m256, set_splat_m256, sqrt_m256, store_unaligned_m256,
    sub_i32_m256i, sub_m256, zeroed_m256, zeroed_m256d, zeroed_m256i,
};

use super::{Block32, WIDE};

/// Lanes of one AVX register of f32.
const AVX: usize = 8;
/// Registers a step.
const REGS: usize = WIDE / AVX;

/// Like [`Block32::pass`] (explicit AVX lanes), counting the distances at most each of
/// the thresholds `ts`, and keeping the distances' square roots for
/// [`root_sum_max`].
#[inline]
pub(super) fn pass_counts<const N: usize>(
    b: &mut Block32,
    q: [f32; 3],
    ts: [f32; N],
) -> [usize; N] {
    let (qx, qy, qz) = (splat(q[0]), splat(q[1]), splat(q[2]));
    let ts = ts.map(splat);
    let mut cs = [Counts::zero(); N];
    // From the window's start; `d` has the window's length.
    let s = b.start;
    let (xs, _) = b.x[s..].as_chunks::<AVX>();
    let (ys, _) = b.y[s..].as_chunks::<AVX>();
    let (zs, _) = b.z[s..].as_chunks::<AVX>();
    let (ds, _) = b.d.as_chunks_mut::<AVX>();
    let (rs, _) = b.roots.as_chunks_mut::<AVX>();
    let steps = xs
        .chunks_exact(REGS)
        .zip(ys.chunks_exact(REGS))
        .zip(zs.chunks_exact(REGS))
        .zip(ds.chunks_exact_mut(REGS).zip(rs.chunks_exact_mut(REGS)));
    for (((x, y), z), (d_out, r_out)) in steps {
        let d: [m256; REGS] = std::array::from_fn(|j| {
            let dx = sub_m256(load_unaligned_m256(&x[j]), qx);
            let dy = sub_m256(load_unaligned_m256(&y[j]), qy);
            let dz = sub_m256(load_unaligned_m256(&z[j]), qz);
            // The scalar evaluation order, so the error analysis of the f32 path holds.
            add_m256(
                add_m256(mul_m256(dx, dx), mul_m256(dy, dy)),
                mul_m256(dz, dz),
            )
        });
        for ((v, d_o), r_o) in d.iter().zip(d_out.iter_mut()).zip(r_out.iter_mut()) {
            store_unaligned_m256(d_o, *v);
            // The roots here, where the square-root unit is otherwise idle.
            store_unaligned_m256(r_o, sqrt_m256(*v));
        }
        for (c, &t) in cs.iter_mut().zip(&ts) {
            c.add_masks(d.map(|v| at_most(v, t)));
        }
    }
    cs.map(Counts::total)
}

/// Number of the last pass's distances at most `t`.
#[inline]
pub(super) fn count4(b: &Block32, t: f32) -> usize {
    let t = splat(t);
    let mut c = Counts::zero();
    for ds in steps(b) {
        c.add_masks(load(ds).map(|v| at_most(v, t)));
    }
    c.total()
}

/// Number of the last pass's distances equal to `v`.
#[inline]
pub(super) fn count_equal(b: &Block32, v: f32) -> usize {
    let v = splat(v);
    let mut c = Counts::zero();
    for ds in steps(b) {
        c.add_masks(load(ds).map(|d| cmp_op_mask_m256::<{ cmp_op!(EqualOrdered) }>(d, v)));
    }
    c.total()
}

/// Largest of the last pass's distances at most `t` (0 if none).
#[inline]
pub(super) fn max_at_most(b: &Block32, t: f32) -> f32 {
    let t = splat(t);
    let mut top = [zeroed_m256(); REGS];
    for ds in steps(b) {
        for (tp, d) in top.iter_mut().zip(load(ds)) {
            *tp = max_m256(*tp, bitand_m256(at_most(d, t), d));
        }
    }
    lanes_max(top.into_iter().fold(zeroed_m256(), max_m256))
}

/// Sum of the f32 square roots of the distances at most `t` of the last
/// [`pass_counts`], and the largest of those distances (0 if none). Each lane
/// adds two roots in f32, then accumulates in f64 (see the module docs).
#[inline]
pub(super) fn root_sum_max(b: &Block32, t: f32) -> (f64, f32) {
    let t = splat(t);
    let mut acc = [zeroed_m256d(); 2];
    let mut top = zeroed_m256();
    let (rs, _) = b.roots.as_chunks::<AVX>();
    for (ds, rs) in steps(b).zip(rs.chunks_exact(REGS)) {
        let d = load(ds);
        let m = d.map(|d| at_most(d, t));
        top = max_m256(
            top,
            max_m256(bitand_m256(m[0], d[0]), bitand_m256(m[1], d[1])),
        );
        let r0 = bitand_m256(m[0], load_unaligned_m256(&rs[0]));
        let r1 = bitand_m256(m[1], load_unaligned_m256(&rs[1]));
        let (lo, hi) = widen(add_m256(r0, r1));
        acc[0] = add_m256d(acc[0], lo);
        acc[1] = add_m256d(acc[1], hi);
    }
    let lanes: [[f64; 4]; 2] = acc.map(Into::into);
    let sum = lanes.iter().flatten().fold(0.0, |a, &v| a + v);
    (sum, lanes_max(top))
}

/// The last pass's distances in steps of [`REGS`] registers.
#[inline(always)]
fn steps(b: &Block32) -> std::slice::ChunksExact<'_, [f32; AVX]> {
    b.d.as_chunks::<AVX>().0.chunks_exact(REGS)
}

#[inline(always)]
pub(super) fn splat(v: f32) -> m256 {
    set_splat_m256(v)
}

/// The registers of one step.
#[inline(always)]
fn load(ds: &[[f32; AVX]]) -> [m256; REGS] {
    std::array::from_fn(|j| load_unaligned_m256(&ds[j]))
}

/// All ones in the lanes of `d` at most `t` (false for NaN, as `<=`).
#[inline(always)]
pub(super) fn at_most(d: m256, t: m256) -> m256 {
    cmp_op_mask_m256::<{ cmp_op!(LessEqualOrdered) }>(d, t)
}

/// Largest lane (the lanes are ≥ 0 or NaN-free masked values).
#[inline(always)]
fn lanes_max(v: m256) -> f32 {
    let lanes: [f32; AVX] = v.into();
    lanes.into_iter().fold(0.0, f32::max)
}

/// The eight f32 lanes as f64, low four and high four.
#[inline(always)]
pub(super) fn widen(v: m256) -> (m256d, m256d) {
    (
        convert_to_m256d_from_m128(extract_m128_from_m256::<0>(v)),
        convert_to_m256d_from_m128(extract_m128_from_m256::<1>(v)),
    )
}

/// Per-lane counts of the values passing a comparison: integer lanes from which each
/// compare mask (all ones, −1) is subtracted, as in [`super::sse`].
#[derive(Clone, Copy)]
struct Counts(m256i);

impl Counts {
    #[inline(always)]
    fn zero() -> Self {
        Self(zeroed_m256i())
    }

    /// Counts the true lanes of the step's compare masks.
    #[inline(always)]
    fn add_masks(&mut self, m: [m256; REGS]) {
        let m = m.map(cast_to_m256i_from_m256);
        self.0 = sub_i32_m256i(self.0, add_i32_m256i(m[0], m[1]));
    }

    #[inline(always)]
    fn total(self) -> usize {
        let lanes: [i32; AVX] = self.0.into();
        // Subtracting the masks (−1) counted up: every lane holds its count.
        lanes.iter().fold(0u32, |a, &c| a.wrapping_add(c as u32)) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::super::sse;
    use super::*;

    /// A block of `n` seeded points within a centimetre of the origin, padded to whole
    /// steps with points at an infinite distance (as the gathers pad).
    fn block(seed: u64, n: usize) -> Block32 {
        let mut r = crate::rng::Rng::seed_from_u64(seed);
        let padded = n.next_multiple_of(WIDE);
        let mut b = Block32::default();
        for v in [&mut b.x, &mut b.y, &mut b.z] {
            v.extend((0..n).map(|_| (r.next_f64() * 0.02 - 0.01) as f32));
            v.resize(padded, 0.0);
        }
        b.x[n..].fill(f32::MAX);
        b.d.resize(padded, 0.0);
        b.roots.resize(padded, 0.0);
        b
    }

    /// The AVX counts and sum against their scalar definitions: the counts exactly, the
    /// sum bit for bit in this kernel's grouping (two roots a lane in f32, eight lanes in
    /// f64).
    #[test]
    fn avx_kernels_match_their_scalar_definitions() {
        let n = 3 * WIDE - 1;
        let mut b = block(11, n);
        let q = [0.001f32, -0.002, 0.0005];
        let ts = [1e-5f32, 4e-5];
        let cs = pass_counts(&mut b, q, ts);
        for (c, t) in cs.iter().zip(ts) {
            assert_eq!(*c, b.d.iter().filter(|&&d| d <= t).count());
        }
        for i in 0..n {
            let (dx, dy, dz) = (b.x[i] - q[0], b.y[i] - q[1], b.z[i] - q[2]);
            assert_eq!(b.d[i].to_bits(), (dx * dx + dy * dy + dz * dz).to_bits());
            assert_eq!(b.roots[i].to_bits(), b.d[i].sqrt().to_bits());
        }
        assert_eq!(b.d[n], f32::INFINITY, "padding is infinitely far");
        let len = b.d.len();
        for t in [0.0f32, 2e-5, 6e-5, f32::MAX] {
            assert_eq!(count4(&b, t), b.d.iter().filter(|&&d| d <= t).count());
            let kept = |i: usize| if b.d[i] <= t { b.d[i] } else { 0.0 };
            let (sum, top) = root_sum_max(&b, t);
            let mut acc = [0.0f64; AVX];
            for c in (0..len).step_by(WIDE) {
                for (l, a) in acc.iter_mut().enumerate() {
                    *a += f64::from(kept(c + l).sqrt() + kept(c + AVX + l).sqrt());
                }
            }
            let want = acc.iter().fold(0.0, |a, &v| a + v);
            assert_eq!(sum.to_bits(), want.to_bits(), "t {t}");
            let want_top = (0..len).map(kept).fold(0.0f32, f32::max);
            assert_eq!(top, want_top, "t {t}");
            assert_eq!(max_at_most(&b, t), want_top, "t {t}");
        }
        let v = b.d[5];
        assert_eq!(count_equal(&b, v), b.d.iter().filter(|&&d| d == v).count());
    }

    /// Counts, equal counts and maxima over hand-set distances with NaN, ±inf, −1 and
    /// exact ties, against the SSE kernels and the scalar predicates (NaN passes no
    /// comparison).
    #[test]
    fn avx_counts_treat_nan_inf_and_ties_like_sse() {
        let mut a = block(13, 2 * WIDE);
        let vals = [
            1.0,
            2.0,
            3.0,
            4.0,
            2.5,
            2.5,
            9.0,
            f32::INFINITY,
            f32::NAN,
            0.0,
            -1.0,
            2.6,
            2.5,
            f32::NEG_INFINITY,
            f32::MAX,
            2.5,
        ];
        for (i, d) in a.d.iter_mut().enumerate() {
            *d = vals[(i * 7) % vals.len()];
        }
        let s = a.clone();
        for t in [2.5f32, -1.0, 0.0, f32::MAX, f32::INFINITY, f32::NAN] {
            let want = a.d.iter().filter(|&&d| d <= t).count();
            assert_eq!(count4(&a, t), want, "t {t}");
            assert_eq!(sse::count4(&s, t), want, "t {t}");
            let want_eq = a.d.iter().filter(|&&d| d == t).count();
            assert_eq!(count_equal(&a, t), want_eq, "t {t}");
            assert_eq!(sse::count_equal(&s, t), want_eq, "t {t}");
            let top = max_at_most(&a, t);
            assert_eq!(top.to_bits(), sse::max_at_most(&s, t).to_bits(), "t {t}");
        }
        // Nine of the sixteen values (four of them the tie 2.5), each placed twice.
        assert_eq!(count4(&a, 2.5), 18);
        assert_eq!(count_equal(&a, 2.5), 8);
    }

    /// The AVX kernels give the SSE kernels' distances, roots, counts and maxima bit for
    /// bit, and their sums within the rounding of the different grouping, on blocks of
    /// many sizes (one to nine steps, partial last steps) and windows.
    #[test]
    fn avx_and_sse_kernels_agree() {
        let mut r = crate::rng::Rng::seed_from_u64(12);
        for case in 0..200u64 {
            let n = 1 + r.below(9 * WIDE as u64) as usize;
            let mut a = block(100 + case, n);
            if case % 3 == 0 && n > 1 {
                // A run block's window: from `start`, in whole steps.
                a.start = r.below(n as u64) as usize;
                let window = (a.x.len() - a.start) / WIDE * WIDE;
                a.d.resize(window, 0.0);
                a.roots.resize(window, 0.0);
                if window == 0 {
                    continue;
                }
            }
            let n = a.d.len();
            let mut s = a.clone();
            let q = [0.0f32, 1.0, 2.0].map(|_| (r.next_f64() * 0.02 - 0.01) as f32);
            let ts = [2e-5f32, 1e-4, 3e-4];
            assert_eq!(pass_counts(&mut a, q, ts), sse::pass_counts(&mut s, q, ts));
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.d), bits(&s.d), "case {case}");
            assert_eq!(bits(&a.roots), bits(&s.roots), "case {case}");
            // A real point's distance (the padding's is infinite).
            let mid = a.d[r.below(n as u64) as usize];
            let mid = if mid.is_finite() { mid } else { 1e-4 };
            for t in [0.0f32, 5e-5, mid, mid.next_down(), 4e-4, f32::MAX] {
                assert_eq!(count4(&a, t), sse::count4(&s, t), "case {case} t {t}");
                assert_eq!(max_at_most(&a, t), sse::max_at_most(&s, t), "case {case}");
                let ((sa, ta), (ss, ts)) = (root_sum_max(&a, t), sse::root_sum_max(&s, t));
                assert_eq!(ta, ts, "case {case} t {t}");
                let kept = a.d.iter().filter(|&&d| d <= t).count() as f64;
                // Each sum is within 2u (f32) plus its f64 rounding of the exact sum of the
                // f32 roots.
                assert!(
                    (sa - ss).abs() <= 5.0 * f64::from(f32::EPSILON) * ss + 1e-12 * kept,
                    "case {case} t {t}: {sa} vs {ss}"
                );
            }
            assert_eq!(
                count_equal(&a, mid),
                sse::count_equal(&s, mid),
                "case {case}"
            );
        }
    }
}
