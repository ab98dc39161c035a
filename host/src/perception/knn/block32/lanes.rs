//! The k-nearest sums of eight queries at once, one query a lane (AVX2 and FMA builds): the
//! queries of consecutive cells of a run read one window of the run's block (the union
//! of their cells' 3×3×3 blocks, see [`super::RunBlock::group_window`]).
//!
//! Why lanes of queries: the per-query kernels ([`super::avx`]) spend about 40 % of their
//! time in the scalar bracket logic between their vector passes, whose branches
//! mispredict on the varying counts. Here one candidate's distances to the eight queries
//! are one register, so each count pass refines eight thresholds, and the bracket logic
//! (the same interpolation, Illinois weights and bisection as [`Knn::root_sum32`]) is
//! lane-wise blends, with no per-query branch.
//!
//! ```text
//!   d[j] = | d²(c_j, q_0) | d²(c_j, q_1) | ... | d²(c_j, q_7) |   one register per candidate
//!   threshold t = | t_0 | t_1 | ... | t_7 |    counts: Σ_j (d[j] <= t), lane-wise
//! ```
//!
//! Each lane's arithmetic is the per-query kernels' but for the squared distance, whose
//! last two products are fused into their additions (FMA builds only; 3 % faster): three
//! roundings instead of five, so every bound of the error analysis of
//! [`super::super::sums`] (and [`super::eps_bound`]) still holds; the roots are the f32
//! roots of those values. The sum adds two masked roots in f32 (one rounding, within the
//! analysis's `2u`) and accumulates them in f64 in the query's own lane (no lane total:
//! fewer roundings than it allows for). A lane that cannot reach `k + SURPLUS` values
//! gets no answer, and its query goes through the per-query path.
//!
//! [`Knn::root_sum32`]: crate::perception::knn::Knn

use safe_arch::{
    add_i32_m256i, add_m256, add_m256d, bitand_m256, bitandnot_m256, bitor_m256, bitxor_m256,
    blend_varying_m256, cast_to_m256i_from_m256, cmp_op, cmp_op_mask_m256,
    convert_to_m256_from_i32_m256i, div_m256, fused_mul_add_m256, load_unaligned_m256, m256, m256i,
    max_m256, move_mask_m256, mul_m256, sqrt_m256, store_unaligned_m256, sub_i32_m256i, sub_m256,
    zeroed_m256, zeroed_m256d, zeroed_m256i,
};

use super::avx::{at_most, splat, widen};
use crate::perception::knn::sums::{FIRST, REFINE, SURPLUS};

/// Queries per group: the lanes of one AVX register of f32.
pub(in crate::perception::knn) const QUERIES: usize = 8;
/// A lane whose threshold is reached by at most this many more than k values is settled
/// (each further count pass costs all eight lanes; a surplus of one needs no pass).
const SLOP: usize = 1;
/// The rows kept for the refinements are those within this multiple of the largest
/// lane's guess of some query (on the anchors: about 80 of 160 rows, and 91 % of the
/// groups keep every lane's k nearest; 1.25-1.6 gave the same times).
const KEEP: f32 = 1.4;

/// Distances of a group's candidates, one register (eight queries) each: all of them, and
/// those within reach of some query.
#[derive(Debug, Default, Clone)]
pub(in crate::perception::knn) struct LaneScratch {
    rows: Vec<Row>,
    kept: Vec<Row>,
}

/// One candidate's values for the eight queries, aligned to a whole register (an
/// unaligned one would straddle cache lines every other row).
#[repr(C, align(32))]
#[derive(Debug, Default, Clone, Copy)]
struct Row([f32; QUERIES]);

/// A group's answers, lane by lane, as [`Knn::root_sum32`] gives them: the sum of the f32
/// roots of the k smallest f32 squared distances, an upper bound of the k-th f32 distance
/// (metres) and the sum before the surplus was taken off.
///
/// [`Knn::root_sum32`]: crate::perception::knn::Knn
#[derive(Debug, Default, Clone, Copy)]
pub(in crate::perception::knn) struct LaneSums {
    pub sum: [f64; QUERIES],
    pub kth: [f64; QUERIES],
    pub gross: [f64; QUERIES],
    /// Bit `l` set: lane `l` has its answer.
    pub ok: u8,
}

/// The sums of the queries `q` (f32 coordinates relative to the candidates' origin, axis
/// by axis; unused lanes repeat a query) over the candidates `xs, ys, zs` (real points
/// only, no padding). `guess2` estimates each lane's k-th squared distance (finite and
/// positive); the first pass counts at the multiples [`FIRST`] of it.
///
/// Kept out of line: where LLVM inlined it into the run loop (a build that differed only
/// in the FPS code), the statistical filter ran 15 % slower.
#[inline(never)]
pub(in crate::perception::knn) fn group_sums(
    s: &mut LaneScratch,
    (xs, ys, zs): (&[f32], &[f32], &[f32]),
    q: [[f32; QUERIES]; 3],
    guess2: [f32; QUERIES],
    k: usize,
) -> LaneSums {
    let mut out = LaneSums::default();
    let n = xs.len().min(ys.len()).min(zs.len());
    if k == 0 || n < k {
        return out;
    }
    let g = m256::from(guess2);
    let reach = KEEP * guess2.iter().fold(0.0f32, |a, &v| a.max(v));
    let ts = [
        mul_m256(g, splat(FIRST[0])),
        mul_m256(g, splat(FIRST[1])),
        splat(reach),
    ];
    let (cs, kept) = distance_pass(s, (&xs[..n], &ys[..n], &zs[..n]), q, ts);
    // When every lane's count at `reach` is k or more, every lane's bracket stays below
    // it: only the rows (candidates) within it of some query matter.
    let d = if move_mask_m256(ge(cs[2], splat(k as f32))) == 0xff {
        &s.kept[..kept]
    } else {
        &s.rows[..]
    };
    let (hi, hi_c) = bracket(d, g, ts, cs, n, k);
    let (sums, top) = root_sum_max(d, hi);
    let top_root: [f32; QUERIES] = sqrt_m256(top).into();
    let (hi, hi_c, top): ([f32; QUERIES], [f32; QUERIES], [f32; QUERIES]) =
        (hi.into(), hi_c.into(), top.into());
    for l in 0..QUERIES {
        // Counts are exact in f32 (blocks hold far fewer than 2²⁴ points).
        let n_l = hi_c[l] as usize;
        let (sum, kth) = if n_l <= k + 1 {
            // The usual case: no surplus, or one (the largest value, found by the sum's
            // pass), with its root.
            let drop = (n_l - k) as f64;
            (sums[l] - drop * f64::from(top_root[l]), top_root[l])
        } else if n_l <= k + SURPLUS {
            match take_surplus(d, l, k, (n_l, hi[l], top[l]), sums[l]) {
                Some(v) => v,
                None => continue,
            }
        } else {
            // Clumps of nearly equal distances that counts cannot split.
            continue;
        };
        out.sum[l] = sum;
        out.kth[l] = f64::from(kth);
        out.gross[l] = sums[l];
        out.ok |= 1 << l;
    }
    out
}

/// The squared distances of every candidate to the eight queries (in the scalar order of
/// operations), in `s.rows`, and again in `s.kept` for the candidates within the third
/// threshold of `ts` of some query (their number is returned); and the lane-wise counts
/// (as f32) of the distances at most each threshold.
fn distance_pass(
    s: &mut LaneScratch,
    (xs, ys, zs): (&[f32], &[f32], &[f32]),
    q: [[f32; QUERIES]; 3],
    ts: [m256; 3],
) -> ([m256; 3], usize) {
    let n = xs.len();
    s.rows.resize(n, Row::default());
    s.kept.resize(n, Row::default());
    let (qx, qy, qz) = (m256::from(q[0]), m256::from(q[1]), m256::from(q[2]));
    let mut cs = [zeroed_m256i(); 3];
    let mut kept = 0;
    let cands = xs.iter().zip(ys).zip(zs).zip(s.rows.iter_mut());
    for (((&x, &y), &z), d_o) in cands {
        let dx = sub_m256(splat(x), qx);
        let dy = sub_m256(splat(y), qy);
        let dz = sub_m256(splat(z), qz);
        // Fused: dx² rounded, then each square added without rounding the product.
        let d = fused_mul_add_m256(dz, dz, fused_mul_add_m256(dy, dy, mul_m256(dx, dx)));
        // Every row (the rare group whose reach is too short reads them all), and the
        // rows within reach, kept in a second buffer (stored at every step, and kept
        // when the next one moves on; `kept` never passes the step's own index).
        store_unaligned_m256(&mut d_o.0, d);
        let m = ts.map(|t| at_most(d, t));
        for (c, &m) in cs.iter_mut().zip(&m) {
            *c = sub_i32_m256i(*c, mask_i(m));
        }
        if let Some(k_o) = s.kept.get_mut(kept) {
            store_unaligned_m256(&mut k_o.0, d);
        }
        kept += usize::from(move_mask_m256(m[2]) != 0);
    }
    (cs.map(convert_to_m256_from_i32_m256i), kept)
}

/// Lane-wise counts (as f32) of the distances at most each lane's threshold.
fn count_at(d: &[Row], t: m256) -> m256 {
    let mut c = [zeroed_m256i(); 2];
    let (pairs, rest) = d.as_chunks::<2>();
    for p in pairs {
        c[0] = sub_i32_m256i(c[0], mask_i(at_most(load_unaligned_m256(&p[0].0), t)));
        c[1] = sub_i32_m256i(c[1], mask_i(at_most(load_unaligned_m256(&p[1].0), t)));
    }
    for v in rest {
        c[0] = sub_i32_m256i(c[0], mask_i(at_most(load_unaligned_m256(&v.0), t)));
    }
    convert_to_m256_from_i32_m256i(add_i32_m256i(c[0], c[1]))
}

/// Moves each lane's bracket until at most `k + SLOP` values reach its upper end (or it
/// cannot be split, or [`REFINE`] passes): the per-query path's logic, lane-wise. `ts`
/// are the first thresholds and `cs` their counts; returns the upper ends and their
/// counts.
fn bracket(d: &[Row], g: m256, ts: [m256; 3], cs: [m256; 3], n: usize, k: usize) -> (m256, m256) {
    let (zero, one) = (zeroed_m256(), splat(1.0));
    let kf = splat(k as f32);
    let want = splat(k as f32 + 0.5);
    let (mut lo, mut lo_c) = (zero, zero);
    let (mut hi, mut hi_c) = (splat(f32::MAX), splat(n as f32));
    for (&t, &c) in ts.iter().zip(&cs) {
        let reach = ge(c, kf);
        let up_hi = bitand_m256(reach, lt(c, hi_c));
        hi = blend_varying_m256(hi, t, up_hi);
        hi_c = blend_varying_m256(hi_c, c, up_hi);
        let up_lo = bitandnot_m256(reach, ge(c, lo_c));
        lo = blend_varying_m256(lo, t, up_lo);
        lo_c = blend_varying_m256(lo_c, c, up_lo);
    }
    let settled = splat((k + SLOP) as f32);
    let (half, four, max) = (splat(0.5), splat(4.0), splat(f32::MAX));
    let (mut w_lo, mut w_hi) = (one, one);
    // Whether a lane has moved an end before, and whether that was its upper end.
    let (mut moved, mut last_hi) = (zero, zero);
    let mut stuck = zero;
    for _ in 0..REFINE {
        let open = bitandnot_m256(stuck, gt(hi_c, settled));
        if move_mask_m256(open) == 0 {
            break;
        }
        let finite = lt(hi, max);
        let el = mul_m256(sub_m256(want, lo_c), w_lo);
        let eh = mul_m256(sub_m256(hi_c, want), w_hi);
        let between = add_m256(
            lo,
            mul_m256(sub_m256(hi, lo), div_m256(el, add_m256(el, eh))),
        );
        let beyond = mul_m256(
            max_m256(lo, g),
            max_m256(div_m256(want, max_m256(lo_c, one)), four),
        );
        let next = blend_varying_m256(beyond, between, finite);
        let halve = blend_varying_m256(
            add_m256(lo, lo),
            add_m256(lo, mul_m256(half, sub_m256(hi, lo))),
            finite,
        );
        let next = blend_varying_m256(halve, next, inside(next, lo, hi));
        let ok = inside(next, lo, hi);
        // Ties: the bracket cannot be split.
        stuck = bitor_m256(stuck, bitandnot_m256(ok, open));
        let open = bitand_m256(open, ok);
        if move_mask_m256(open) == 0 {
            break;
        }
        let c = count_at(d, next);
        let moved_hi = ge(c, kf);
        // The same end moved again: the other end's weight halves; else both reset.
        let again = bitandnot_m256(bitxor_m256(last_hi, moved_hi), moved);
        let w_lo_next = blend_varying_m256(
            one,
            blend_varying_m256(w_lo, mul_m256(w_lo, half), moved_hi),
            again,
        );
        let w_hi_next = blend_varying_m256(
            one,
            blend_varying_m256(mul_m256(w_hi, half), w_hi, moved_hi),
            again,
        );
        w_lo = blend_varying_m256(w_lo, w_lo_next, open);
        w_hi = blend_varying_m256(w_hi, w_hi_next, open);
        moved = bitor_m256(moved, open);
        last_hi = blend_varying_m256(last_hi, moved_hi, open);
        let up_hi = bitand_m256(open, moved_hi);
        hi = blend_varying_m256(hi, next, up_hi);
        hi_c = blend_varying_m256(hi_c, c, up_hi);
        let up_lo = bitandnot_m256(moved_hi, open);
        lo = blend_varying_m256(lo, next, up_lo);
        lo_c = blend_varying_m256(lo_c, c, up_lo);
    }
    (hi, hi_c)
}

/// Lane-wise sums of the f32 roots of the distances at most `t` (two roots added in f32,
/// then accumulated in f64), and the largest of those distances (0 if none).
fn root_sum_max(d: &[Row], t: m256) -> ([f64; QUERIES], m256) {
    let mut acc = [zeroed_m256d(); 2];
    let mut top = zeroed_m256();
    let (pairs, rest) = d.as_chunks::<2>();
    for d2 in pairs {
        let (d0, d1) = (load_unaligned_m256(&d2[0].0), load_unaligned_m256(&d2[1].0));
        let (m0, m1) = (at_most(d0, t), at_most(d1, t));
        let (k0, k1) = (bitand_m256(m0, d0), bitand_m256(m1, d1));
        top = max_m256(top, max_m256(k0, k1));
        // The roots of the masked values: 0 where not kept.
        let r = add_m256(sqrt_m256(k0), sqrt_m256(k1));
        let (lo, hi) = widen(r);
        acc[0] = add_m256d(acc[0], lo);
        acc[1] = add_m256d(acc[1], hi);
    }
    for d in rest {
        let d = load_unaligned_m256(&d.0);
        let k0 = bitand_m256(at_most(d, t), d);
        top = max_m256(top, k0);
        let (lo, hi) = widen(sqrt_m256(k0));
        acc[0] = add_m256d(acc[0], lo);
        acc[1] = add_m256d(acc[1], hi);
    }
    let (lo, hi): ([f64; 4], [f64; 4]) = (acc[0].into(), acc[1].into());
    let sums = std::array::from_fn(|l| if l < 4 { lo[l] } else { hi[l - 4] });
    (sums, top)
}

/// Takes lane `l`'s surplus off its sum by value, largest first, as the per-query path
/// does: `n` values at most `hi` are summed in `sum`, `top` the largest. Returns the sum of
/// the k smallest roots and the root of the last value taken off (an upper bound of the
/// k-th f32 distance); `None` if the counts do not add up (they always do for finite
/// distances).
fn take_surplus(
    d: &[Row],
    l: usize,
    k: usize,
    (n, hi, top): (usize, f32, f32),
    sum: f64,
) -> Option<(f64, f32)> {
    let (mut sum, mut n, mut cur, mut known, mut kth) = (sum, n, hi, Some(top), top);
    while n > k {
        let t = known
            .take()
            .unwrap_or_else(|| column_max_at_most(d, l, cur));
        let copies = if n - k == 1 {
            1
        } else {
            column_count_equal(d, l, t)
        };
        if copies == 0 {
            return None;
        }
        let drop = copies.min(n - k);
        sum -= drop as f64 * f64::from(t.sqrt());
        n -= drop;
        kth = t;
        cur = t.next_down();
    }
    Some((sum, kth.sqrt()))
}

/// Largest of lane `l`'s distances at most `t` (0 if none).
fn column_max_at_most(d: &[Row], l: usize, t: f32) -> f32 {
    d.iter()
        .map(|v| v.0[l])
        .filter(|&v| v <= t)
        .fold(0.0, f32::max)
}

/// Number of lane `l`'s distances equal to `v`.
fn column_count_equal(d: &[Row], l: usize, v: f32) -> usize {
    d.iter().filter(|x| x.0[l] == v).count()
}

#[inline(always)]
fn mask_i(m: m256) -> m256i {
    cast_to_m256i_from_m256(m)
}

#[inline(always)]
fn ge(a: m256, b: m256) -> m256 {
    cmp_op_mask_m256::<{ cmp_op!(GreaterEqualOrdered) }>(a, b)
}

#[inline(always)]
fn gt(a: m256, b: m256) -> m256 {
    cmp_op_mask_m256::<{ cmp_op!(GreaterThanOrdered) }>(a, b)
}

#[inline(always)]
fn lt(a: m256, b: m256) -> m256 {
    cmp_op_mask_m256::<{ cmp_op!(LessThanOrdered) }>(a, b)
}

/// All ones where `lo < v < hi` (false for NaN).
#[inline(always)]
fn inside(v: m256, lo: m256, hi: m256) -> m256 {
    bitand_m256(gt(v, lo), lt(v, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 squared distances of the candidates to `q`, in the kernel's order (fused
    /// multiply-adds round once).
    fn dists(c: &[[f32; 3]], q: [f32; 3]) -> Vec<f32> {
        c.iter()
            .map(|p| {
                let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
                dz.mul_add(dz, dy.mul_add(dy, dx * dx))
            })
            .collect()
    }

    /// Runs one group and checks every answered lane against the sorted f32 distances:
    /// the sum of the k smallest roots within the rounding the error analysis allows,
    /// and the k-th bound between the k-th and the (k+1)-th root. Returns the answered
    /// lanes.
    fn check(c: &[[f32; 3]], qs: [[f32; 3]; QUERIES], guess2: [f32; QUERIES], k: usize) -> u8 {
        let (xs, ys, zs): (Vec<f32>, Vec<f32>, Vec<f32>) = (
            c.iter().map(|p| p[0]).collect(),
            c.iter().map(|p| p[1]).collect(),
            c.iter().map(|p| p[2]).collect(),
        );
        let q = std::array::from_fn(|a| std::array::from_fn(|l| qs[l][a]));
        let mut s = LaneScratch::default();
        let got = group_sums(&mut s, (&xs, &ys, &zs), q, guess2, k);
        for l in 0..QUERIES {
            if got.ok & (1 << l) == 0 {
                continue;
            }
            let mut d = dists(c, qs[l]);
            d.sort_by(f32::total_cmp);
            let want: f64 = d[..k].iter().map(|v| f64::from(v.sqrt())).sum();
            let tol = 4.0 * f64::from(f32::EPSILON) * got.gross[l] + 1e-12;
            assert!(
                (got.sum[l] - want).abs() <= tol,
                "lane {l} k {k}: {} vs {want}",
                got.sum[l]
            );
            let lo = f64::from(d[k - 1].sqrt());
            let hi = d.get(k).map_or(f64::INFINITY, |v| f64::from(v.sqrt()));
            assert!(
                got.kth[l] >= lo && got.kth[l] <= hi,
                "lane {l} k {k}: k-th bound {} outside [{lo}, {hi}]",
                got.kth[l]
            );
            assert!(got.gross[l] >= got.sum[l]);
        }
        got.ok
    }

    fn cloud(seed: u64, n: usize) -> Vec<[f32; 3]> {
        let mut r = crate::rng::Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| [0.0; 3].map(|_: f32| (r.next_f64() * 0.02 - 0.01) as f32))
            .collect()
    }

    #[test]
    fn group_sums_match_the_sorted_distances() {
        let mut r = crate::rng::Rng::seed_from_u64(21);
        let mut answered = 0;
        for case in 0..300u64 {
            let k = [1, 2, 5, 20, 30][case as usize % 5];
            let n = k + r.below(200) as usize;
            let c = cloud(1000 + case, n);
            // Queries: candidates themselves and free points, some repeated (the unused
            // lanes of a short group).
            let qs: [[f32; 3]; QUERIES] = std::array::from_fn(|l| {
                if l % 3 == 0 {
                    c[r.below(n as u64) as usize]
                } else if l == 7 {
                    c[0]
                } else {
                    [0.0; 3].map(|_: f32| (r.next_f64() * 0.02 - 0.01) as f32)
                }
            });
            // Guesses from far too small to far too large.
            let g = [1e-9f32, 1e-6, 1e-5, 4e-5, 1e-4, 1e-3, 1.0, 1e-5];
            let ok = check(&c, qs, g, k);
            answered += ok.count_ones();
        }
        assert!(
            answered >= 300 * 8 * 9 / 10,
            "most lanes answered: {answered}"
        );
    }

    #[test]
    fn ties_duplicates_and_a_short_block() {
        // A clump of identical points, a lattice with exact ties and its duplicates.
        let mut c = vec![[0.001f32, 0.002, 0.003]; 40];
        for i in 0..6 {
            for j in 0..6 {
                c.push([0.001 * i as f32, 0.001 * j as f32, 0.0]);
                c.push([0.001 * i as f32, 0.001 * j as f32, 0.0]);
            }
        }
        let qs: [[f32; 3]; QUERIES] = std::array::from_fn(|l| match l {
            0..=2 => [0.001, 0.002, 0.003],
            3..=5 => [0.002, 0.002, 0.0],
            _ => [0.0025, 0.0025, 0.0],
        });
        for k in [1, 3, 10, 39, 40, 41, 60] {
            check(&c, qs, [1e-6; QUERIES], k);
        }
        // Fewer candidates than k: no answer at all.
        let ok = check(&c[..5], qs, [1e-6; QUERIES], 6);
        assert_eq!(ok, 0);
    }
}
