//! Exact nearest-neighbour distances to a fixed cloud, on a uniform grid (metres, m²).
//!
//! The cloud's points are sorted by cell (x fastest) into structure-of-arrays coordinates
//! with a compressed row of cell starts. Every cell also has the list of the points of its
//! 3 x 3 x 3 block of cells, so that the common query (the nearest point within about a
//! cell) is one contiguous scan. Otherwise a query searches shells of cells at growing
//! Chebyshev distance and stops once the best squared distance is at most the squared
//! distance to the nearest unsearched shell, so the answer is the exact minimum (the same
//! value as a brute-force scan, compared in the tests).

use crate::canonical::Point3;

/// Largest number of cells along an axis.
const MAX_DIM: usize = 1024;
/// A query farther than this many cells from the grid's corner along an axis is compared
/// with every point: its cell index would lose the fractional precision the shell
/// search's stopping rule needs (and saturate the integer cell far enough out, where the
/// shells never reached it: a cloud 1e46 m off searched for minutes).
const FAR_CELLS: f64 = (1u64 << 20) as f64;

/// `floor(x)` as an integer, saturating (NaN gives 0). Without SSE4.1 `f64::floor` is a
/// library call; this is a few instructions in the hot loops.
#[inline]
pub(crate) fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// A cloud prepared for exact nearest-neighbour queries.
#[derive(Debug, Clone)]
pub struct NnGrid {
    lo: Point3,
    h: f64,
    inv_h: f64,
    dims: [usize; 3],
    /// `starts[c]..starts[c + 1]` are the points of cell `c`.
    starts: Vec<u32>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    zs: Vec<f64>,
    /// `block_starts[c]..block_starts[c + 1]` are the points of the block around cell `c`.
    block_starts: Vec<u32>,
    block: [Vec<f64>; 3],
}

impl NnGrid {
    /// Builds the grid; `points` must be non-empty and finite (checked by the callers).
    /// About two points per occupied cell for a surface cloud.
    pub fn new(points: &[Point3]) -> Self {
        Self::build(points, true)
    }

    /// As [`Self::new`] without the block lists: cheaper to build, slower to query (for a
    /// cloud queried a few hundred times only).
    pub fn new_light(points: &[Point3]) -> Self {
        Self::build(points, false)
    }

    fn build(points: &[Point3], blocks: bool) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        if points.is_empty() {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        let ext = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        // Surface clouds: cells of about the mean point spacing on a box's surface
        // (area ~ 2(xy + yz + xz)), so a query's own shell usually holds its neighbour.
        let area = 2.0 * (ext[0] * ext[1] + ext[1] * ext[2] + ext[0] * ext[2]);
        // Cells no smaller than the extent allows with MAX_DIM per axis: a point must lie
        // in its cell's box (the shell search's bound), never be clamped into the last
        // cell from beyond it (a far outlier stretches the extent).
        let widest = ext[0].max(ext[1]).max(ext[2]);
        let mut h = (0.8 * (area / points.len().max(1) as f64).sqrt())
            .max(1e-4)
            .max(widest / (MAX_DIM - 2) as f64);
        let mut dims = ext.map(|e| (floor_i64(e / h).max(0) as usize + 1).min(MAX_DIM));
        // Bound the memory for volumetric clouds: at most ~8 cells per point.
        while dims[0] * dims[1] * dims[2] > 8 * points.len() + 1000 {
            h *= 1.25;
            dims = ext.map(|e| (floor_i64(e / h).max(0) as usize + 1).min(MAX_DIM));
        }
        let cells = dims[0] * dims[1] * dims[2];
        let inv_h = 1.0 / h;
        let cell_of = |p: &Point3| -> usize {
            let idx = |a: usize| (((p[a] - lo[a]) * inv_h) as usize).min(dims[a] - 1);
            (idx(2) * dims[1] + idx(1)) * dims[0] + idx(0)
        };
        let mut counts = vec![0u32; cells + 1];
        for p in points {
            counts[cell_of(p) + 1] += 1;
        }
        for c in 0..cells {
            counts[c + 1] += counts[c];
        }
        let starts = counts.clone();
        let mut fill = counts;
        let n = points.len();
        let (mut xs, mut ys, mut zs) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for p in points {
            let c = cell_of(p);
            let s = fill[c] as usize;
            fill[c] += 1;
            xs[s] = p[0];
            ys[s] = p[1];
            zs[s] = p[2];
        }
        let mut grid = Self {
            lo,
            h,
            inv_h,
            dims,
            starts,
            xs,
            ys,
            zs,
            block_starts: Vec::with_capacity(cells + 1),
            block: [Vec::new(), Vec::new(), Vec::new()],
        };
        if blocks {
            grid.build_blocks();
        }
        grid
    }

    fn build_blocks(&mut self) {
        let d = self.dims.map(|d| d as i64);
        self.block_starts.push(0);
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    for bz in (z - 1).max(0)..=(z + 1).min(d[2] - 1) {
                        for by in (y - 1).max(0)..=(y + 1).min(d[1] - 1) {
                            let row = (bz * d[1] + by) * d[0];
                            let first = (row + (x - 1).max(0)) as usize;
                            let last = (row + (x + 1).min(d[0] - 1)) as usize;
                            let (a, b) =
                                (self.starts[first] as usize, self.starts[last + 1] as usize);
                            self.block[0].extend_from_slice(&self.xs[a..b]);
                            self.block[1].extend_from_slice(&self.ys[a..b]);
                            self.block[2].extend_from_slice(&self.zs[a..b]);
                        }
                    }
                    self.block_starts.push(self.block[0].len() as u32);
                }
            }
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.xs.len()
    }

    /// Whether the cloud is empty.
    pub fn is_empty(&self) -> bool {
        self.xs.is_empty()
    }

    /// Squared distance from `q` to its nearest point (infinity for an empty cloud).
    /// Stops early with a value `>= give_up` once the answer is known to be at least that
    /// (pass infinity for the exact value).
    pub fn nearest_d2(&self, q: Point3, give_up: f64) -> f64 {
        if self.is_empty() {
            return f64::INFINITY;
        }
        // Unclamped cell of the query (it may lie outside the grid) and the query's
        // smallest distance to a face of that cell.
        let f = [0, 1, 2].map(|a| (q[a] - self.lo[a]) * self.inv_h);
        if f.iter().any(|v| v.is_nan() || v.abs() > FAR_CELLS) {
            let mut best = f64::INFINITY;
            self.scan_cells(q, 0, self.dims.iter().product::<usize>() - 1, &mut best);
            return best;
        }
        let cell = f.map(floor_i64);
        let mut margin_cells: f64 = 0.5;
        for a in 0..3 {
            let t = f[a] - cell[a] as f64;
            margin_cells = margin_cells.min(t).min(1.0 - t);
        }
        let margin = margin_cells.max(0.0) * self.h;
        let dims = self.dims.map(|d| d as i64);
        let inside =
            !self.block_starts.is_empty() && (0..3).all(|a| (0..dims[a]).contains(&cell[a]));
        let mut best = f64::INFINITY;
        let mut first_shell = 0;
        if inside {
            // Shells 0 and 1 at once: the block list of the query's cell (the fast path).
            let c = ((cell[2] * dims[1] + cell[1]) * dims[0] + cell[0]) as usize;
            let (a, b) = (
                self.block_starts[c] as usize,
                self.block_starts[c + 1] as usize,
            );
            let [bx, by, bz] = &self.block;
            for ((x, y), z) in bx[a..b].iter().zip(&by[a..b]).zip(&bz[a..b]) {
                let (dx, dy, dz) = (x - q[0], y - q[1], z - q[2]);
                let d2 = dx * dx + dy * dy + dz * dz;
                if d2 < best {
                    best = d2;
                }
            }
            let reach = self.h + margin;
            if best <= reach * reach || (best >= give_up && reach * reach >= give_up) {
                return best;
            }
            first_shell = 2;
        }
        self.search_shells(q, cell, margin, first_shell, best, give_up)
    }

    /// The shell search from shell `first` (0, or 2 after the block list), with `best`
    /// found so far.
    fn search_shells(
        &self,
        q: Point3,
        cell: [i64; 3],
        margin: f64,
        first: i64,
        mut best: f64,
        give_up: f64,
    ) -> f64 {
        let dims = self.dims.map(|d| d as i64);
        // Shells nearer than the grid's box are empty: start at the first that is not.
        let s0 = (0..3)
            .map(|a| (-cell[a]).max(cell[a] - (dims[a] - 1)).max(0))
            .max()
            .unwrap_or(0);
        let s_max = (0..3)
            .map(|a| cell[a].max(dims[a] - 1 - cell[a]).max(0))
            .max()
            .unwrap_or(0);
        let mut s = s0.max(first);
        while s <= s_max {
            self.scan_shell(q, cell, s, &mut best);
            // Every unsearched point lies beyond the cube of shells <= s.
            let reach = s as f64 * self.h + margin;
            let reach2 = reach * reach;
            if best <= reach2 || (best >= give_up && reach2 >= give_up) {
                return best;
            }
            s += 1;
        }
        best
    }

    /// Lower bound of the squared distance from coordinate `v` to cell `i` along axis `a`.
    #[inline]
    fn axis_gap2(&self, v: f64, i: i64, a: usize) -> f64 {
        let lo = self.lo[a] + i as f64 * self.h;
        let gap = (lo - v).max(v - (lo + self.h)).max(0.0);
        gap * gap
    }

    /// Updates `best` with the points of the cells at Chebyshev distance exactly `s`,
    /// skipping rows of cells that cannot hold a nearer point.
    fn scan_shell(&self, q: Point3, c: [i64; 3], s: i64, best: &mut f64) {
        let d = self.dims.map(|d| d as i64);
        for z in (c[2] - s).max(0)..=(c[2] + s).min(d[2] - 1) {
            let gz = self.axis_gap2(q[2], z, 2);
            if gz >= *best {
                continue;
            }
            for y in (c[1] - s).max(0)..=(c[1] + s).min(d[1] - 1) {
                let gyz = gz + self.axis_gap2(q[1], y, 1);
                if gyz >= *best {
                    continue;
                }
                let full_row = (z - c[2]).abs() == s || (y - c[1]).abs() == s;
                let row = (z * d[1] + y) * d[0];
                if full_row {
                    // Only the cells of the row within sqrt(best - gyz) of q along x.
                    let reach = (*best - gyz).sqrt();
                    let cell_x = |v: f64| floor_i64((v - self.lo[0]) * self.inv_h);
                    let near_lo = cell_x(q[0] - reach);
                    let near_hi = cell_x(q[0] + reach);
                    let x0 = (c[0] - s).max(0).max(near_lo);
                    let x1 = (c[0] + s).min(d[0] - 1).min(near_hi);
                    if x0 <= x1 {
                        self.scan_cells(q, (row + x0) as usize, (row + x1) as usize, best);
                    }
                } else {
                    for x in [c[0] - s, c[0] + s] {
                        if (0..d[0]).contains(&x) && gyz + self.axis_gap2(q[0], x, 0) < *best {
                            let i = (row + x) as usize;
                            self.scan_cells(q, i, i, best);
                        }
                        if s == 0 {
                            break;
                        }
                    }
                }
            }
        }
    }

    /// Points of the cells `first..=last` (contiguous in storage).
    #[inline]
    fn scan_cells(&self, q: Point3, first: usize, last: usize, best: &mut f64) {
        let (a, b) = (self.starts[first] as usize, self.starts[last + 1] as usize);
        let mut m = *best;
        for i in a..b {
            let dx = self.xs[i] - q[0];
            let dy = self.ys[i] - q[1];
            let dz = self.zs[i] - q[2];
            m = m.min(dx * dx + dy * dy + dz * dz);
        }
        *best = m;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn brute(points: &[Point3], q: Point3) -> f64 {
        points
            .iter()
            .map(|p| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2))
            .fold(f64::INFINITY, f64::min)
    }

    /// `n` points of an object-sized blob (about 10 × 4 × 10 cm).
    fn object_blob(rng: &mut Rng, n: usize) -> Vec<Point3> {
        (0..n)
            .map(|_| {
                [
                    rng.normal() * 0.05,
                    rng.normal() * 0.02,
                    rng.next_f64() * 0.1,
                ]
            })
            .collect()
    }

    #[test]
    fn equals_brute_force_inside_and_far_outside_the_cloud() {
        let mut rng = Rng::seed_from_u64(11);
        for n in [1usize, 2, 7, 100, 600] {
            let pts = object_blob(&mut rng, n);
            let g = NnGrid::new(&pts);
            assert_eq!(g.len(), n);
            for i in 0..300 {
                let scale = if i % 3 == 0 { 1.0 } else { 0.1 };
                let q = [
                    rng.normal() * scale,
                    rng.normal() * scale,
                    rng.normal() * scale,
                ];
                assert_eq!(
                    g.nearest_d2(q, f64::INFINITY),
                    brute(&pts, q),
                    "n {n} q {q:?}"
                );
            }
            // each point is its own nearest neighbour
            for p in pts.iter().take(50) {
                assert_eq!(g.nearest_d2(*p, f64::INFINITY), 0.0);
            }
        }
    }

    /// Queries millions of cells away (up to where squared distances overflow), and a
    /// cloud whose far outlier stretches it over more than `MAX_DIM` cells of its
    /// spacing: the exact minimum, as a scan of every point gives.
    #[test]
    fn far_queries_and_stretched_clouds_equal_brute_force() {
        let mut rng = Rng::seed_from_u64(12);
        let mut pts = object_blob(&mut rng, 500);
        let g = NnGrid::new(&pts);
        for q in [
            [1e46, 0.0, 0.0],
            [-3.0e4, 0.01, 2.0e3],
            [0.0, 0.0, -1e150],
            [2e5, -7e5, 1e300],
        ] {
            assert_eq!(g.nearest_d2(q, f64::INFINITY), brute(&pts, q), "{q:?}");
        }
        for far in [30.0, 1e3, 1e9, 1e46] {
            pts[17] = [far, -0.5 * far, 0.01];
            let g = NnGrid::new(&pts);
            assert!(g.dims.iter().all(|&d| d <= MAX_DIM));
            for i in 0..200 {
                let scale = [0.1, 1.0, far][i % 3];
                let q = [rng.normal() * scale, rng.normal() * 0.1, rng.normal() * 0.1];
                assert_eq!(
                    g.nearest_d2(q, f64::INFINITY),
                    brute(&pts, q),
                    "{far} {q:?}"
                );
                let p = pts[(i * 7) % pts.len()];
                assert_eq!(g.nearest_d2(p, f64::INFINITY), 0.0, "{far} {p:?}");
            }
        }
    }

    /// Two far points whose rows differ, beyond 1024 cells of the blob's spacing along z:
    /// clamped into the last cell row, the row of the second was skipped by its box's
    /// gap (farther than the first point's distance) and its own query found the first.
    #[test]
    fn points_beyond_the_cell_limit_keep_their_cells() {
        let mut rng = Rng::seed_from_u64(13);
        let mut pts = object_blob(&mut rng, 5000);
        pts.push([0.0, 0.0, 1e4]);
        pts.push([0.0, 10.0, 1e4]);
        let g = NnGrid::new(&pts);
        for q in [[0.0, 10.0, 1e4], [0.0, 9.0, 1e4 - 3.0], [0.1, 0.0, 1e4]] {
            assert_eq!(g.nearest_d2(q, f64::INFINITY), brute(&pts, q), "{q:?}");
        }
    }

    #[test]
    fn give_up_returns_a_value_at_least_the_threshold_or_the_exact_one() {
        let mut rng = Rng::seed_from_u64(5);
        let pts: Vec<Point3> = (0..400)
            .map(|_| [rng.next_f64() * 0.1, rng.next_f64() * 0.1, 0.0])
            .collect();
        let g = NnGrid::new(&pts);
        for _ in 0..200 {
            let q = [rng.normal() * 0.2, rng.normal() * 0.2, rng.normal() * 0.2];
            let exact = brute(&pts, q);
            let give_up = 1e-3;
            let got = g.nearest_d2(q, give_up);
            if exact < give_up {
                assert_eq!(got, exact);
            } else {
                assert!(got >= give_up, "{got} {exact}");
            }
        }
    }

    #[test]
    fn floor_matches_the_library_floor() {
        for x in [
            -2.5,
            -2.0,
            -1e-300,
            -0.0,
            0.0,
            0.3,
            1.0,
            7.9,
            1e30,
            -1e30,
            f64::NAN,
        ] {
            let want = if x.is_nan() { 0 } else { x.floor() as i64 };
            assert_eq!(floor_i64(x), want, "{x}");
        }
    }

    #[test]
    fn degenerate_clouds() {
        let g = NnGrid::new(&[]);
        assert!(g.is_empty());
        assert_eq!(g.nearest_d2([0.0; 3], f64::INFINITY), f64::INFINITY);
        let same = vec![[0.3, 0.3, 0.3]; 10];
        let g = NnGrid::new(&same);
        assert!((g.nearest_d2([0.3, 0.3, 0.4], f64::INFINITY) - 0.01).abs() < 1e-15);
    }
}
