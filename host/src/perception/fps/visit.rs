//! Which boxes a new pick visits: one bit per box whose squared distance to the pick is
//! below the box's largest current distance (elsewhere no distance can fall).
//!
//! Each lower bound is [`super::gap`]'s, squared and summed in the scalar order, and
//! compared with a strict `<`, so the bits are exactly those of the scalar test; only
//! how they are gathered differs. On AVX2 builds four boxes are tested per register and
//! their bits taken by `movmskpd`: the scalar compaction (a store and an add per box)
//! cost as much as the tests themselves, and its list is walked by a loop whose trip
//! count the branch predictor cannot know either way.

use crate::perception::Point3;

use super::{Boxes, GROUP_PAD as W, gap};

/// Bit `j` set for each box `at + j` (`j < 4`) of `b` that a pick at `q` must visit.
/// The slices of `b` must hold `at + 4` boxes.
#[inline(always)]
pub(super) fn four_to_visit(b: &Boxes<impl AsRef<[f64]>>, at: usize, q: Point3) -> u32 {
    let four = |v: &[f64]| v.get(at..).and_then(<[f64]>::first_chunk::<W>).copied();
    let (Some(lx), Some(ly), Some(lz), Some(hx), Some(hy), Some(hz), Some(best)) = (
        four(b.lo[0].as_ref()),
        four(b.lo[1].as_ref()),
        four(b.lo[2].as_ref()),
        four(b.hi[0].as_ref()),
        four(b.hi[1].as_ref()),
        four(b.hi[2].as_ref()),
        four(b.best.as_ref()),
    ) else {
        // Never (the boxes are padded to whole registers); visiting all is always safe.
        return (1 << W) - 1;
    };
    lanes(([lx, ly, lz], [hx, hy, hz], best), q)
}

/// [`four_to_visit`]'s bits of boxes (`lo`, `hi`, `best`), in AVX registers.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline(always)]
fn lanes((lo, hi, best): ([[f64; W]; 3], [[f64; W]; 3], [f64; W]), q: Point3) -> u32 {
    use safe_arch::{
        add_m256d, cmp_op, cmp_op_mask_m256d, m256d, max_m256d, move_mask_m256d, mul_m256d,
        set_splat_m256d, sub_m256d,
    };
    let zero = set_splat_m256d(0.0);
    // `max_m256d(a, b)` is `a > b ? a : b`, which is `super::max`.
    let g: [m256d; 3] = std::array::from_fn(|a| {
        let qa = set_splat_m256d(q[a]);
        let below = sub_m256d(m256d::from_array(lo[a]), qa);
        let above = sub_m256d(qa, m256d::from_array(hi[a]));
        max_m256d(max_m256d(below, above), zero)
    });
    let lb = add_m256d(
        add_m256d(mul_m256d(g[0], g[0]), mul_m256d(g[1], g[1])),
        mul_m256d(g[2], g[2]),
    );
    let visit = cmp_op_mask_m256d::<{ cmp_op!(LessThanOrdered) }>(lb, m256d::from_array(best));
    move_mask_m256d(visit) as u32
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
use self::lanes_portable as lanes;

/// [`lanes`] box by box (the same operations, so the same bits; compiled in every build,
/// so that the tests of an AVX2 build compare the two).
#[cfg_attr(
    all(target_arch = "x86_64", target_feature = "avx2", not(test)),
    allow(dead_code)
)]
#[inline(always)]
fn lanes_portable((lo, hi, best): ([[f64; W]; 3], [[f64; W]; 3], [f64; W]), q: Point3) -> u32 {
    let mut bits = 0;
    for j in 0..W {
        let (gx, gy, gz) = (
            gap(lo[0][j], hi[0][j], q[0]),
            gap(lo[1][j], hi[1][j], q[1]),
            gap(lo[2][j], hi[2][j], q[2]),
        );
        bits |= u32::from(gx * gx + gy * gy + gz * gz < best[j]) << j;
    }
    bits
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lanes' bits are the scalar test's, on random boxes around the pick, boxes
    /// that contain it, empty boxes (±inf bounds, best −inf) and ties of the strict `<`.
    #[test]
    fn lanes_give_the_scalar_bits() {
        let mut r = crate::rng::Rng::seed_from_u64(5);
        let (mut set, mut clear) = (0, 0);
        for _ in 0..20_000 {
            let q = [r.normal(), r.normal(), r.normal()].map(|c| c * 0.05);
            let mut lo = [[0.0; W]; 3];
            let mut hi = [[0.0; W]; 3];
            let mut best = [0.0; W];
            for j in 0..W {
                for a in 0..3 {
                    let c = r.normal() * 0.05;
                    let h = r.next_f64() * 0.02;
                    (lo[a][j], hi[a][j]) = (c - h, c + h);
                }
                best[j] = r.next_f64() * 0.01;
                match r.below(6) {
                    0 => {
                        lo[0][j] = f64::INFINITY;
                        hi[0][j] = f64::NEG_INFINITY;
                        best[j] = f64::NEG_INFINITY;
                    }
                    1 => {
                        // A tie: best is the box's own bound.
                        let g = [0, 1, 2].map(|a| gap(lo[a][j], hi[a][j], q[a]));
                        best[j] = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
                    }
                    2 => best[j] = f64::INFINITY,
                    _ => {}
                }
            }
            let bits = lanes((lo, hi, best), q);
            assert_eq!(bits, lanes_portable((lo, hi, best), q));
            set += bits.count_ones();
            clear += W as u32 - bits.count_ones();
        }
        assert!(set > 10_000 && clear > 10_000, "{set} set, {clear} clear");
    }
}
