//! Exact farthest point sampling, pick for pick the same as Open3D's
//! `PointCloud::FarthestPointDownSample(n, start_index)` (Open3D 0.20).
//!
//! Semantics: the first pick is `start`; each next pick is the point with the largest
//! squared distance to the picks so far, the **lowest index** among equal distances (Open3D
//! scans in index order with a strict `>`). When only duplicates of picked points remain
//! (largest distance 0), sampling stops: Open3D would re-pick the last point and drop the
//! repeats when selecting, so the set of points is the same. Open3D returns the picked
//! points in input order, not pick order: [`fps_indices`] returns pick order, and the
//! pipeline and CLI sort them.
//!
//! Speed: points are ordered along a space-filling curve and cut into leaves of 16, leaves
//! into groups of 16; each leaf and group keeps its bounding box and its largest current
//! distance. A new pick only visits groups, then leaves, whose box is nearer to it than
//! their largest distance; all other distances provably cannot shrink. Every distance that
//! is computed is computed exactly as in the plain algorithm, so the result is identical,
//! not approximate. Everything on the per-pick path is structure-of-arrays and fixed-size:
//! the box tests of the groups and of a group's leaves take four boxes a register and
//! give bit masks of the boxes to visit (`visit`), and the update of a leaf is one
//! fixed-size loop in four-lane registers.

use super::Point3;
use super::error::FilterError;

mod visit;

/// Points per leaf. The last leaf is padded (distance -inf, never picked), so that every
/// leaf update is one fixed-size loop the compiler unrolls and vectorises. With 16 points
/// a leaf and 16 leaves a group (groups of 256 points, as with 32 and 8) a pick updates
/// fewer distances in its tighter leaves: 8143 → 512 points took 0.37–0.39 ms against
/// 0.41–0.42 (leaves of 16 in groups of 32: 0.43–0.44; of 8 in 32: 0.47–0.50; of 16 in
/// 8: 0.43–0.47).
const LEAF: usize = 16;
/// Leaves per group (the last group is padded with empty leaves).
const GROUP: usize = 16;
/// Groups are padded to a multiple of this, for the box tests four at a time (leaves
/// are tested four at a time too).
const GROUP_PAD: usize = 4;
const _: () = assert!(GROUP.is_multiple_of(GROUP_PAD) && GROUP <= 32);
const MORTON_BITS: u32 = 5;

#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// Distance (metres) from `q` to the interval `[lo, hi]` along one axis: never above the
/// computed `|p - q|` of a point inside (rounding is monotone), and +inf for an empty box.
#[inline(always)]
fn gap(lo: f64, hi: f64, q: f64) -> f64 {
    max(max(lo - q, q - hi), 0.0)
}

/// Axis-aligned boxes (metres) and the largest current squared distance inside each,
/// structure of arrays. An empty box is `lo = +inf, hi = -inf` with `best = -inf`.
#[derive(Debug, Clone, Default)]
struct Boxes<T> {
    lo: [T; 3],
    hi: [T; 3],
    best: T,
}

/// The leaves of one group.
type LeafBoxes = Boxes<[f64; GROUP]>;

const EMPTY_LEAVES: LeafBoxes = Boxes {
    lo: [[f64::INFINITY; GROUP]; 3],
    hi: [[f64::NEG_INFINITY; GROUP]; 3],
    best: [f64::NEG_INFINITY; GROUP],
};

/// Lowers the current squared distances `md` of one leaf after picking `q` and returns the
/// largest of them, in explicit AVX registers of four f64: left to LLVM, the loop below
/// used two-lane registers even on AVX2 builds. Each distance is the portable loop's,
/// in the same order (`vminpd(d, m)` is `d < m ? d : m`); the maximum is reduced over
/// eight lanes instead of four, which cannot change it (the values are never NaN or
/// −0), so the distances and the maximum are bit for bit the portable loop's.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline(always)]
fn lower_leaf(
    x: &[f64; LEAF],
    y: &[f64; LEAF],
    z: &[f64; LEAF],
    md: &mut [f64; LEAF],
    q: Point3,
) -> f64 {
    use safe_arch::{
        add_m256d, load_unaligned_m256d, max_m256d, min_m256d, mul_m256d, set_splat_m256d,
        store_unaligned_m256d, sub_m256d,
    };
    const W: usize = 4;
    let (qx, qy, qz) = (
        set_splat_m256d(q[0]),
        set_splat_m256d(q[1]),
        set_splat_m256d(q[2]),
    );
    // Two accumulators: one running maximum would be a serial chain.
    let mut acc = [set_splat_m256d(f64::NEG_INFINITY); 2];
    let (xs, ys, zs) = (
        x.as_chunks::<W>().0,
        y.as_chunks::<W>().0,
        z.as_chunks::<W>().0,
    );
    let (mds, _) = md.as_chunks_mut::<W>();
    for (i, m_out) in mds.iter_mut().enumerate() {
        let dx = sub_m256d(load_unaligned_m256d(&xs[i]), qx);
        let dy = sub_m256d(load_unaligned_m256d(&ys[i]), qy);
        let dz = sub_m256d(load_unaligned_m256d(&zs[i]), qz);
        // Exactly dist2's order (no fused multiply-add), as Open3D.
        let d = add_m256d(
            add_m256d(mul_m256d(dx, dx), mul_m256d(dy, dy)),
            mul_m256d(dz, dz),
        );
        let m = min_m256d(d, load_unaligned_m256d(m_out));
        store_unaligned_m256d(m_out, m);
        acc[i % 2] = max_m256d(acc[i % 2], m);
    }
    let lanes: [[f64; W]; 2] = acc.map(Into::into);
    let mut all = [0.0; 2 * W];
    all[..W].copy_from_slice(&lanes[0]);
    all[W..].copy_from_slice(&lanes[1]);
    max_halving(&all)
}

// Builds without AVX2 update leaves with the portable loop.
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
use self::lower_leaf_portable as lower_leaf;

/// Lowers the current squared distances `md` of one leaf after picking `q` and returns the
/// largest of them. Written without index tracking, so that it vectorises: the position of
/// the maximum is only looked for in the one leaf that wins. (Compiled in every build, so
/// that the tests of an AVX2 build compare the two leaf updates.)
#[cfg_attr(
    all(target_arch = "x86_64", target_feature = "avx2", not(test)),
    allow(dead_code)
)]
#[inline(always)]
fn lower_leaf_portable(
    x: &[f64; LEAF],
    y: &[f64; LEAF],
    z: &[f64; LEAF],
    md: &mut [f64; LEAF],
    q: Point3,
) -> f64 {
    // The maximum is taken in the same pass, in ACC independent lanes (one running
    // maximum would be a serial chain; a second pass would reload the leaf).
    const ACC: usize = 4;
    let mut acc = [f64::NEG_INFINITY; ACC];
    for i0 in (0..LEAF).step_by(ACC) {
        for j in 0..ACC {
            let i = i0 + j;
            let (dx, dy, dz) = (x[i] - q[0], y[i] - q[1], z[i] - q[2]);
            // Exactly dist2's order (no fused multiply-add), as Open3D.
            let d = dx * dx + dy * dy + dz * dz;
            let m = if d < md[i] { d } else { md[i] };
            md[i] = m;
            acc[j] = max(acc[j], m);
        }
    }
    max_halving(&acc)
}

/// Reduction of a fixed-size array by halving: each step combines two contiguous
/// halves elementwise, which vectorises (a running reduction would be one serial chain).
#[inline(always)]
fn halving<const N: usize>(v: &[f64; N], pick: impl Fn(f64, f64) -> f64) -> f64 {
    let mut t = *v;
    let mut w = N / 2;
    while w >= 1 {
        for i in 0..w {
            t[i] = pick(t[i], t[i + w]);
        }
        w /= 2;
    }
    t[0]
}

/// Largest of a fixed-size array (see [`halving`]).
#[inline(always)]
fn max_halving<const N: usize>(v: &[f64; N]) -> f64 {
    halving(v, max)
}

/// Smallest of a fixed-size array (see [`halving`]).
#[inline(always)]
fn min_halving<const N: usize>(v: &[f64; N]) -> f64 {
    halving(v, |a, b| if b < a { b } else { a })
}

/// Reusable state of farthest point sampling.
#[derive(Debug, Default, Clone)]
pub struct FarthestPointSampler {
    /// Points in leaf order, structure of arrays, padded to whole leaves and groups.
    xs: Vec<[f64; LEAF]>,
    ys: Vec<[f64; LEAF]>,
    zs: Vec<[f64; LEAF]>,
    /// Current squared distance to the picks (metres²); -inf in the padding.
    md: Vec<[f64; LEAF]>,
    /// Original index of each slot (`u32::MAX` in the padding).
    orig: Vec<[u32; LEAF]>,
    /// The leaves of each group.
    leaves: Vec<LeafBoxes>,
    /// The groups.
    groups: Boxes<Vec<f64>>,
    perm: Vec<u32>,
    tmp: Vec<u32>,
    morton: super::morton::MortonSort,
}

impl FarthestPointSampler {
    /// Original indices of `n` farthest points in pick order, starting at `start`.
    ///
    /// Errors: `n > points.len()`, `start` out of range (for `n > 0`), non-finite points.
    pub fn sample(
        &mut self,
        points: &[Point3],
        n: usize,
        start: usize,
    ) -> Result<Vec<usize>, FilterError> {
        let mut out = Vec::new();
        self.sample_ordered(points, None, n, start, &mut out)?;
        Ok(out)
    }

    /// [`Self::sample`] into `out` (cleared first), so that a caller sampling every frame
    /// reuses one buffer.
    pub fn sample_into(
        &mut self,
        points: &[Point3],
        n: usize,
        start: usize,
        out: &mut Vec<usize>,
    ) -> Result<(), FilterError> {
        self.sample_ordered(points, None, n, start, out)
    }

    /// Like [`Self::sample_into`]; `order`, if given, is a permutation of the point
    /// indices that keeps nearby points together, used instead of the Morton order (speed
    /// only).
    pub(crate) fn sample_ordered(
        &mut self,
        points: &[Point3],
        order: Option<&[u32]>,
        n: usize,
        start: usize,
        out: &mut Vec<usize>,
    ) -> Result<(), FilterError> {
        out.clear();
        let len = points.len();
        if n > len {
            return Err(FilterError::NotEnoughPoints {
                requested: n,
                available: len,
            });
        }
        if n == 0 {
            return Ok(());
        }
        if start >= len {
            return Err(FilterError::StartIndexOutOfRange { index: start, len });
        }
        if len >= u32::MAX as usize {
            return Err(FilterError::TooManyPoints { n: len });
        }
        self.build(points, order)?;
        out.reserve(n);
        let mut cur = start;
        loop {
            out.push(cur);
            if out.len() == n {
                break;
            }
            let best = self.update(points[cur]);
            // Only duplicates of picks are left (see the module docs).
            if best <= 0.0 {
                break;
            }
            match self.argmax(best) {
                Some(i) => cur = i,
                None => break,
            }
        }
        if n == len && out.len() < n {
            // Open3D returns the whole cloud when asked for all of it: add the duplicates.
            let mut picked = vec![false; len];
            for &i in out.iter() {
                picked[i] = true;
            }
            out.extend((0..len).filter(|&i| !picked[i]));
        }
        Ok(())
    }

    fn build(&mut self, points: &[Point3], order: Option<&[u32]>) -> Result<(), FilterError> {
        let (lo, hi) = super::bounds::bounds(points)?;
        let n = points.len();
        match order {
            Some(o) if is_permutation(o, n, &mut self.tmp) => {
                self.perm.clear();
                self.perm.extend_from_slice(o);
            }
            _ => self.morton_order(points, lo, hi),
        }
        self.finish_build(points);
        Ok(())
    }

    /// Morton order of the points into `perm` (stable radix sort of 15-bit codes: two
    /// passes). A 32³ curve is fine enough for leaves of 16 points (64³ measured the
    /// same); with 128³ (three passes) the sampling measured no faster and the sort slower.
    fn morton_order(&mut self, points: &[Point3], lo: Point3, hi: Point3) {
        self.morton
            .order(points, lo, hi, MORTON_BITS, &mut self.perm);
    }

    /// Gathers the points in `perm` order into padded leaves and builds the boxes.
    fn finish_build(&mut self, points: &[Point3]) {
        let n_groups = points.len().div_ceil(LEAF * GROUP);
        let n_leaves = n_groups * GROUP;
        // Filled in place (a leaf built on the stack and pushed would be copied: five
        // 256-byte arrays per leaf). The leaves of points are written whole below, so
        // only the padding leaves after them are set here: clearing every array first
        // wrote about 290 KB a frame (8192 points) that was overwritten at once.
        let real = points.len().div_ceil(LEAF);
        for v in [&mut self.xs, &mut self.ys, &mut self.zs] {
            v.resize(n_leaves, [0.0; LEAF]);
            v[real..].fill([0.0; LEAF]);
        }
        self.md.resize(n_leaves, [f64::NEG_INFINITY; LEAF]);
        self.md[real..].fill([f64::NEG_INFINITY; LEAF]);
        self.orig.resize(n_leaves, [u32::MAX; LEAF]);
        self.orig[real..].fill([u32::MAX; LEAF]);
        self.leaves.clear();
        self.leaves.resize(n_groups, EMPTY_LEAVES);
        for (li, chunk) in self.perm.chunks(LEAF).enumerate() {
            let (x, y, z) = (&mut self.xs[li], &mut self.ys[li], &mut self.zs[li]);
            for (s, &i) in chunk.iter().enumerate() {
                let p = points[i as usize];
                (x[s], y[s], z[s]) = (p[0], p[1], p[2]);
            }
            // Padding sits on the leaf's first point, so that it does not widen the box.
            for s in chunk.len()..LEAF {
                (x[s], y[s], z[s]) = (x[0], y[0], z[0]);
            }
            let (md, orig) = (&mut self.md[li], &mut self.orig[li]);
            md[..chunk.len()].fill(f64::INFINITY);
            md[chunk.len()..].fill(f64::NEG_INFINITY);
            orig[..chunk.len()].copy_from_slice(chunk);
            orig[chunk.len()..].fill(u32::MAX);
            let (g, j) = (li / GROUP, li % GROUP);
            let boxes = &mut self.leaves[g];
            for (a, v) in [&*x, &*y, &*z].into_iter().enumerate() {
                boxes.lo[a][j] = min_halving(v);
                boxes.hi[a][j] = max_halving(v);
            }
            boxes.best[j] = f64::INFINITY;
        }
        let padded = n_groups.div_ceil(GROUP_PAD) * GROUP_PAD;
        let g = &mut self.groups;
        for a in 0..3 {
            g.lo[a].clear();
            g.lo[a].resize(padded, f64::INFINITY);
            g.hi[a].clear();
            g.hi[a].resize(padded, f64::NEG_INFINITY);
        }
        g.best.clear();
        g.best.resize(padded, f64::NEG_INFINITY);
        for (gi, leaves) in self.leaves.iter().enumerate() {
            for a in 0..3 {
                g.lo[a][gi] = leaves.lo[a].iter().fold(f64::INFINITY, |m, &v| m.min(v));
                g.hi[a][gi] = leaves.hi[a]
                    .iter()
                    .fold(f64::NEG_INFINITY, |m, &v| m.max(v));
            }
            g.best[gi] = f64::INFINITY;
        }
    }

    /// Lowers the distances after picking `q` and returns the new largest distance.
    fn update(&mut self, q: Point3) -> f64 {
        let g = &mut self.groups;
        let ng = g.best.len();
        // The groups whose box is nearer to q (squared) than their largest distance, four
        // at a time: elsewhere every point is at least as far from q as its current
        // distance, and none can change. Visiting a group changes only its own largest
        // distance, so testing a chunk after visiting earlier ones gives the same bits.
        for at in (0..ng).step_by(GROUP_PAD) {
            let mut groups = visit::four_to_visit(g, at, q);
            while groups != 0 {
                let gi = at + groups.trailing_zeros() as usize;
                groups &= groups - 1;
                let leaves = &mut self.leaves[gi];
                let mut visit = 0u32;
                for at in (0..GROUP).step_by(GROUP_PAD) {
                    visit |= visit::four_to_visit(leaves, at, q) << at;
                }
                while visit != 0 {
                    let j = visit.trailing_zeros() as usize;
                    visit &= visit - 1;
                    let li = gi * GROUP + j;
                    leaves.best[j] = lower_leaf(
                        &self.xs[li],
                        &self.ys[li],
                        &self.zs[li],
                        &mut self.md[li],
                        q,
                    );
                }
                g.best[gi] = max_halving(&leaves.best);
            }
        }
        let mut acc = [f64::NEG_INFINITY; GROUP_PAD];
        for chunk in g.best.chunks_exact(GROUP_PAD) {
            for j in 0..GROUP_PAD {
                acc[j] = max(acc[j], chunk[j]);
            }
        }
        max_halving(&acc)
    }

    /// Original index of the point with distance `best` (the current maximum); among
    /// equal distances the lowest index, as Open3D's scan with a strict `>`.
    fn argmax(&self, best: f64) -> Option<usize> {
        let mut winner = u32::MAX;
        for (gi, &gb) in self.groups.best.iter().enumerate() {
            if gb != best {
                continue;
            }
            for (j, &lb) in self.leaves[gi].best.iter().enumerate() {
                if lb != best {
                    continue;
                }
                let li = gi * GROUP + j;
                for (&m, &o) in self.md[li].iter().zip(&self.orig[li]) {
                    if m == best && o < winner {
                        winner = o;
                    }
                }
            }
        }
        (winner != u32::MAX).then_some(winner as usize)
    }
}

/// Whether `o` lists each of `0..n` exactly once (`seen` is scratch).
fn is_permutation(o: &[u32], n: usize, seen: &mut Vec<u32>) -> bool {
    if o.len() != n {
        return false;
    }
    seen.clear();
    seen.resize(n, 0);
    for &i in o {
        match seen.get_mut(i as usize) {
            Some(s) if *s == 0 => *s = 1,
            _ => return false,
        }
    }
    true
}

/// One-shot farthest point sampling: original indices in pick order.
pub fn fps_indices(points: &[Point3], n: usize, start: usize) -> Result<Vec<usize>, FilterError> {
    FarthestPointSampler::default().sample(points, n, start)
}

#[cfg(test)]
#[path = "fps_tests.rs"]
mod tests;
