//! Workspace crop and seeded random downsampling, the two cheap front stages of the pipeline.
//!
//! Crop semantics are Open3D's `PointCloud::Crop(AxisAlignedBoundingBox)`: a point is kept
//! iff `min <= p <= max` on every axis (**inclusive** bounds, metres, robot base frame).
//! A point with a NaN coordinate fails every comparison and is dropped.
//!
//! The downsample keeps a uniformly random subset of `max_points` points (all points when
//! there are no more than that) in input order, like Open3D's `random_down_sample` with
//! `ratio = (max_points + 0.5) / n`. Open3D draws from its own global Mersenne Twister; here
//! the subset comes from [`Rng`] seeded per call (Floyd's subset algorithm on a bitmap), so
//! the same seed and input always give the same subset, on any machine.

use super::Point3;
use super::error::FilterError;
use crate::rng::Rng;

/// Indices (ascending) of the points inside the closed box `[min, max]`.
pub fn crop_indices(
    points: &[Point3],
    min: Point3,
    max: Point3,
) -> Result<Vec<usize>, FilterError> {
    let mut kept = Vec::new();
    crop_indices_into(points, min, max, &mut kept)?;
    Ok(kept)
}

/// [`crop_indices`] into `kept` (cleared first), so that a caller running every frame
/// reuses one buffer.
pub fn crop_indices_into(
    points: &[Point3],
    min: Point3,
    max: Point3,
    kept: &mut Vec<usize>,
) -> Result<(), FilterError> {
    kept.clear();
    for a in 0..3 {
        if !(min[a].is_finite() && max[a].is_finite() && min[a] <= max[a]) {
            return Err(FilterError::InvalidParameter {
                name: "crop box (m)",
                reason: format!("needs finite min <= max, got min {min:?} max {max:?}"),
            });
        }
    }
    // `&` rather than `&&`: six compares without a branch each (NaN fails every one).
    let inside = |p: &Point3| {
        (p[0] >= min[0])
            & (p[0] <= max[0])
            & (p[1] >= min[1])
            & (p[1] <= max[1])
            & (p[2] >= min[2])
            & (p[2] <= max[2])
    };
    // Compacted without a branch per point (every index is written, the count only
    // grows for points inside): on a masked cloud with scattered outliers the branch
    // mispredicted.
    kept.resize(points.len(), 0);
    let mut m = 0;
    for (i, p) in points.iter().enumerate() {
        kept[m] = i;
        m += usize::from(inside(p));
    }
    kept.truncate(m);
    Ok(())
}

/// Indices (ascending) of a uniformly random subset of `k` of `0..n` (all of them if
/// `k >= n`), drawn with a generator seeded by `seed`.
pub fn random_subset(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut out = Vec::new();
    random_subset_into(n, k, seed, &mut Vec::new(), &mut out);
    out
}

/// [`random_subset`] into `out` (cleared first), with `bits` as the scratch bitmap: the
/// same subset, without allocating once the buffers are large enough.
pub fn random_subset_into(
    n: usize,
    k: usize,
    seed: u64,
    bits: &mut Vec<u64>,
    out: &mut Vec<usize>,
) {
    out.clear();
    if k >= n {
        out.extend(0..n);
        return;
    }
    let mut rng = Rng::seed_from_u64(seed);
    bits.clear();
    bits.resize(n.div_ceil(64), 0);
    let set = |i: usize, bits: &mut [u64]| -> bool {
        let (w, b) = (i / 64, 1u64 << (i % 64));
        let was = bits[w] & b != 0;
        bits[w] |= b;
        was
    };
    // Floyd: for j = n-k .. n-1 pick t in 0..=j; take t, or j if t was taken already.
    // Every k-subset is equally likely.
    for j in n - k..n {
        let t = rng.below(j as u64 + 1) as usize;
        // `j` is set when `t` was taken, without a branch: about every third draw (late
        // in the loop) hits a taken index, and that branch mispredicted.
        let taken = set(t, bits);
        bits[j / 64] |= u64::from(taken) << (j % 64);
    }
    out.reserve(k);
    for (w, &word) in bits.iter().enumerate() {
        let mut word = word;
        while word != 0 {
            out.push(w * 64 + word.trailing_zeros() as usize);
            word &= word - 1;
        }
    }
}

/// The points at `indices`, in that order.
pub fn select(points: &[Point3], indices: &[usize]) -> Vec<Point3> {
    indices.iter().map(|&i| points[i]).collect()
}

/// [`select`] into `out` (cleared first).
pub fn select_into(points: &[Point3], indices: &[usize], out: &mut Vec<Point3>) {
    out.clear();
    out.extend(indices.iter().map(|&i| points[i]));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_is_inclusive_and_drops_nan() {
        let pts = [
            [0.0, 0.0, 0.0],
            [1.0, 1.0, 1.0],
            [1.0 + 1e-12, 0.5, 0.5],
            [f64::NAN, 0.5, 0.5],
            [0.5, -1e-300, 0.5],
        ];
        assert_eq!(crop_indices(&pts, [0.0; 3], [1.0; 3]).unwrap(), vec![0, 1]);
        assert!(crop_indices(&pts, [1.0; 3], [0.0; 3]).is_err());
        assert!(crop_indices(&pts, [f64::NAN; 3], [1.0; 3]).is_err());
    }

    /// Floyd's algorithm as written in the books (a set, a branch per draw): the same
    /// subset as the bitmap version, draw for draw.
    #[test]
    fn subset_is_floyds_draw_for_draw() {
        for (n, k, seed) in [(10, 3, 1), (1000, 999, 2), (20_680, 8192, 0), (5000, 64, 9)] {
            let mut rng = Rng::seed_from_u64(seed);
            let mut taken = std::collections::BTreeSet::new();
            for j in n - k..n {
                let t = rng.below(j as u64 + 1) as usize;
                if !taken.insert(t) {
                    taken.insert(j);
                }
            }
            let want: Vec<usize> = taken.into_iter().collect();
            assert_eq!(random_subset(n, k, seed), want, "n {n} k {k}");
        }
    }

    #[test]
    fn subset_is_sorted_distinct_seeded_and_uniform() {
        let a = random_subset(1000, 300, 4);
        assert_eq!(a.len(), 300);
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(a, random_subset(1000, 300, 4));
        assert_ne!(a, random_subset(1000, 300, 5));
        assert_eq!(random_subset(5, 9, 1), vec![0, 1, 2, 3, 4]);
        assert!(random_subset(0, 3, 1).is_empty());
        // Each index is kept with probability k/n: check the counts over many seeds.
        let mut hits = [0u32; 10];
        for seed in 0..4000 {
            for i in random_subset(10, 3, seed) {
                hits[i] += 1;
            }
        }
        for h in hits {
            assert!((1080..=1320).contains(&h), "{hits:?}");
        }
    }
}
