//! The bounds of a cloud, and the coordinate range every filter accepts.

use super::Point3;
use super::error::FilterError;

/// Largest coordinate magnitude (metres) the filters accept: the squared distance of
/// any two points, at most `3 · (2 · 1e150)²`, is then finite in f64. Up to it the
/// filters give Open3D's results; beyond it Open3D's distances are infinite.
pub(crate) const MAX_ABS_COORDINATE_M: f64 = 1e150;

/// The first point with a coordinate beyond ±[`MAX_ABS_COORDINATE_M`], and that coordinate.
pub(crate) fn first_out_of_range(points: &[Point3]) -> Option<(usize, f64)> {
    points.iter().enumerate().find_map(|(i, p)| {
        p.iter()
            .find(|v| v.abs() > MAX_ABS_COORDINATE_M)
            .map(|&v| (i, v))
    })
}

/// Axis-aligned bounds of a cloud; errors on the first non-finite coordinate.
pub(crate) fn bounds(points: &[Point3]) -> Result<(Point3, Point3), FilterError> {
    // Four points (twelve coordinates) a step, as three four-lane accumulators each of
    // the minimum, the maximum and a flag: lane `j` of accumulator `m` holds axis
    // `(4m + j) % 3`. Plain compare-selects, and `v · 0`, which is 0 for a finite
    // coordinate and NaN otherwise, summed into the flag; the rare non-finite case is
    // located afterwards. (Over `[x, y, z]` points directly, the compiler packed the three
    // axes into vector lanes with a blend per value, twice as slow on AVX2 builds.)
    const STEP: usize = 12;
    let flat = points.as_flattened();
    let (steps, rest) = flat.as_chunks::<STEP>();
    let mut lo = [f64::INFINITY; STEP];
    let mut hi = [f64::NEG_INFINITY; STEP];
    let mut flag = [0.0f64; STEP];
    for c in steps {
        for i in 0..STEP {
            let v = c[i];
            lo[i] = if v < lo[i] { v } else { lo[i] };
            hi[i] = if v > hi[i] { v } else { hi[i] };
            flag[i] += v * 0.0;
        }
    }
    let (mut lo3, mut hi3, mut flag3) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3], [0.0; 3]);
    let lanes = lo
        .iter()
        .zip(&hi)
        .zip(&flag)
        .map(|((&l, &h), &f)| (l, h, f));
    let tail = rest.iter().map(|&v| (v, v, v * 0.0));
    for (i, (l, h, f)) in lanes.chain(tail).enumerate() {
        // The step's lanes and the remaining points' coordinates both cycle x, y, z.
        let a = i % 3;
        lo3[a] = if l < lo3[a] { l } else { lo3[a] };
        hi3[a] = if h > hi3[a] { h } else { hi3[a] };
        flag3[a] += f;
    }
    for a in 0..3 {
        // The plain loop keeps the first of equal extremes in point order, the lanes in
        // lane order: they differ only between −0 and +0, so a zero bound is taken from
        // the first zero coordinate in point order (rare; a scan then).
        for b in [&mut lo3[a], &mut hi3[a]] {
            if *b == 0.0
                && let Some(z) = points.iter().map(|p| p[a]).find(|&v| v == 0.0)
            {
                *b = z;
            }
        }
    }
    if flag3.iter().any(|f| *f != 0.0) {
        let index = points
            .iter()
            .position(|p| !p.iter().all(|v| v.is_finite()))
            .unwrap_or(0);
        return Err(FilterError::NonFinitePoint { index });
    }
    if points.is_empty() {
        return Ok(([0.0; 3], [0.0; 3]));
    }
    if (0..3).any(|a| lo3[a] < -MAX_ABS_COORDINATE_M || hi3[a] > MAX_ABS_COORDINATE_M) {
        let (index, value) = first_out_of_range(points).unwrap_or((0, f64::NAN));
        return Err(FilterError::CoordinateOutOfRange {
            index,
            value,
            limit_m: MAX_ABS_COORDINATE_M,
        });
    }
    Ok((lo3, hi3))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::grid::Grid;

    /// The bounds of the plain per-axis loop (strict compares in point order), as bits.
    fn plain(pts: &[Point3]) -> ([u64; 3], [u64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in pts {
            for a in 0..3 {
                lo[a] = if p[a] < lo[a] { p[a] } else { lo[a] };
                hi[a] = if p[a] > hi[a] { p[a] } else { hi[a] };
            }
        }
        (lo.map(f64::to_bits), hi.map(f64::to_bits))
    }

    /// The lane-wise bounds against the plain loop, bit for bit (signed zeros included),
    /// on clouds of every length modulo the four-point step, and the first non-finite
    /// coordinate found on any axis.
    #[test]
    fn bounds_are_the_plain_minima_and_maxima_per_axis() {
        let mut r = crate::rng::Rng::seed_from_u64(21);
        // −0 before +0 in point order, but after it in lane order (points 1 and 4), on x's
        // minimum and, mirrored, y's maximum.
        let mut zeros: Vec<Point3> = (0..8).map(|i| [1.0 + i as f64, -1.0, 0.5]).collect();
        (zeros[1][0], zeros[4][0]) = (-0.0, 0.0);
        (zeros[2][1], zeros[4][1]) = (-0.0, 0.0);
        let (lo, hi) = bounds(&zeros).unwrap();
        assert_eq!((lo.map(f64::to_bits), hi.map(f64::to_bits)), plain(&zeros));
        assert!(lo[0].is_sign_negative() && hi[1].is_sign_negative());
        for n in 0..40 {
            let pts: Vec<Point3> = (0..n)
                .map(|_| std::array::from_fn(|a| (r.next_f64() - 0.5) * (a + 1) as f64))
                .collect();
            let (lo, hi) = bounds(&pts).unwrap();
            if n == 0 {
                assert_eq!((lo, hi), ([0.0; 3], [0.0; 3]));
                continue;
            }
            assert_eq!(
                (lo.map(f64::to_bits), hi.map(f64::to_bits)),
                plain(&pts),
                "n {n}"
            );
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let (i, a) = (r.below(n as u64) as usize, r.below(3) as usize);
                let mut p = pts.clone();
                p[i][a] = bad;
                if i + 1 < n {
                    p[n - 1][(a + 1) % 3] = f64::NAN;
                }
                assert!(
                    matches!(bounds(&p), Err(FilterError::NonFinitePoint { index }) if index == i),
                    "n {n}: point {i} axis {a} = {bad}"
                );
            }
        }
    }

    /// Coordinates up to the limit are accepted (with either sign); beyond it, where
    /// squared distances overflow, the first such point is named.
    #[test]
    fn coordinates_beyond_the_limit_are_refused() {
        let mut pts: Vec<Point3> = (0..30).map(|i| [f64::from(i) * 0.01, 0.2, 0.3]).collect();
        pts[4][2] = -MAX_ABS_COORDINATE_M;
        pts[9][0] = MAX_ABS_COORDINATE_M;
        assert!(bounds(&pts).is_ok());
        pts[21][1] = -9.8e229;
        pts[25][0] = 1e200;
        assert_eq!(
            bounds(&pts),
            Err(FilterError::CoordinateOutOfRange {
                index: 21,
                value: -9.8e229,
                limit_m: MAX_ABS_COORDINATE_M
            })
        );
        // A non-finite coordinate is reported as such, wherever it is.
        pts[27][2] = f64::NAN;
        assert_eq!(bounds(&pts), Err(FilterError::NonFinitePoint { index: 27 }));
        let mut g = Grid::default();
        pts[27][2] = 0.0;
        assert!(matches!(
            g.build(&pts, 0.05),
            Err(FilterError::CoordinateOutOfRange { index: 21, .. })
        ));
    }
}
