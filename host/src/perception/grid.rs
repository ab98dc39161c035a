//! Uniform grid over a point cloud: the spatial index behind SOR, ROR, DBSCAN and the
//! contact map.
//!
//! Points (metres, any frame) are bucketed into cubic cells of side `h` metres, anchored at
//! the cloud's minimum corner. The points are stored again, sorted by cell in (z, y, x)
//! order with x fastest and, inside a cell, along a Morton curve of 4×4×4 sub-cells (ties
//! by original index; grids for radius searches keep the input order inside a cell), as
//! structure-of-arrays coordinates so that distance loops vectorise. Because x is fastest,
//! the cells `x0..=x1` of one (y, z) row are one contiguous slice of the sorted points: a
//! neighbourhood of `(2r+1)^3` cells is `(2r+1)^2` slices, found by one look-up each: in
//! a table of every (y, z) row on object-sized grids, else in a hash table of the occupied
//! rows.
//!
//! Building is a stable LSD radix sort on the dense cell number (no comparisons): about
//! 19 ns a point for 8192 points with sub-cells, all of it included (bounds, keys, sort,
//! gathers, rows). Nothing here decides a filter's result: every filter computes exact
//! distances and only uses the grid to skip points that are provably too far.

mod rows;

use super::Point3;
use super::bounds::bounds;
use super::error::FilterError;
use super::radix::{RadixScratch, radix_sort};
use rows::Row;

/// Largest number of cells along one axis. A coarser grid is used when the cloud's extent
/// would need more (huge outlier coordinates); results do not change, only speed.
const MAX_CELLS_PER_AXIS: f64 = (1u64 << 20) as f64;
/// Bits of the sub-cell Morton index appended to each cell number.
const SUB_BITS: u32 = 6;

/// One occupied cell: integer coordinates and its slice `start..end` of the sorted points.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cell {
    pub c: [i64; 3],
    pub start: u32,
    pub end: u32,
}

/// A grid over one point set. Reusable: [`Grid::build`] keeps the allocations.
#[derive(Debug, Default, Clone)]
pub(crate) struct Grid {
    pub origin: [f64; 3],
    pub h: f64,
    inv_h: f64,
    pub dims: [i64; 3],
    /// Sorted coordinates (metres).
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    pub zs: Vec<f64>,
    /// The same sorted points as triples, for scalar loops (kNN grids; empty on grids
    /// built for radius searches).
    pub pts: Vec<Point3>,
    /// Original index of each sorted point.
    pub orig: Vec<u32>,
    /// Occupied cells in (z, y, x) order.
    pub cells: Vec<Cell>,
    /// The occupied rows. Dense (`row_keys` empty): indexed by the row number
    /// `z * ny + y`, an empty row has no cells. Else an open-addressing table: row number
    /// in `row_keys`, its row in `row_vals` at the same slot.
    row_keys: Vec<u64>,
    row_vals: Vec<Row>,
    row_mask: usize,
    /// Per indexed row, for each x from its first to its last cell: the index (into
    /// `cells`) of the first cell at or after x. Replaces two binary searches per row
    /// look-up by two loads.
    row_x: Vec<u32>,
    // build scratch
    keys: Vec<u64>,
    perm: Vec<u32>,
    radix: RadixScratch,
    /// A caller's subsample for [`Grid::occupancy_pairs`] (kept, so that estimating a
    /// cell size every frame does not allocate).
    pub sample: Vec<Point3>,
}

impl Grid {
    /// Rebuilds the grid over `points` with cells of (at least) `h` metres, the points
    /// of a cell along a Morton curve of 4×4×4 sub-cells (so that consecutive points of a
    /// cell are close, which helps the kNN search's guesses), with the sorted triples
    /// `pts`.
    ///
    /// Errors on a non-finite point or a non-positive / non-finite `h`.
    pub fn build(&mut self, points: &[Point3], h: f64) -> Result<(), FilterError> {
        self.build_as(points, h, SUB_BITS)
    }

    /// [`Self::build`] for radius searches, which read the coordinate arrays only and
    /// take a cell's points in any order: the points of a cell keep their input order
    /// (six key bits fewer: a radix pass fewer on most clouds) and `pts` stays empty.
    pub fn build_for_radius(&mut self, points: &[Point3], h: f64) -> Result<(), FilterError> {
        self.build_as(points, h, 0)
    }

    /// The build, with `sub_bits` bits of sub-cell order (0 or [`SUB_BITS`]).
    fn build_as(&mut self, points: &[Point3], h: f64, sub_bits: u32) -> Result<(), FilterError> {
        self.set_frame(points, h)?;
        // Dense cell numbers, refined by the sub-cell index, then a stable radix sort of
        // the point indices by them.
        let (origin, inv_h, dims) = (self.origin, self.inv_h, self.dims);
        let quarter_limit = dims.map(|d| (4 * d - 1) as f64);
        self.keys.clear();
        self.keys.extend(
            points
                .iter()
                .map(|p| cell_key(origin, inv_h, dims, quarter_limit, *p) >> (SUB_BITS - sub_bits)),
        );
        let bits = self.cell_bits() + sub_bits;
        radix_sort(&self.keys, bits.max(1), &mut self.perm, &mut self.radix);
        self.cut_cells(points, sub_bits);
        self.build_rows();
        Ok(())
    }

    /// `Σ m(m − 1)` over the cells (side at least `h`, as [`Grid::build`] would make them)
    /// of `points`, where `m` is a cell's number of points: the occupancy the kNN cell size
    /// is estimated from. Only the cell numbers are sorted (no coordinates, no rows); the
    /// grid is left empty.
    pub fn occupancy_pairs(&mut self, points: &[Point3], h: f64) -> Result<f64, FilterError> {
        self.set_frame(points, h)?;
        let (origin, inv_h, dims) = (self.origin, self.inv_h, self.dims);
        let quarter_limit = dims.map(|d| (4 * d - 1) as f64);
        self.keys.clear();
        self.keys.extend(
            points
                .iter()
                .map(|p| cell_key(origin, inv_h, dims, quarter_limit, *p) >> SUB_BITS),
        );
        let bits = self.cell_bits();
        radix_sort(&self.keys, bits.max(1), &mut self.perm, &mut self.radix);
        let mut counter = PairCounter::default();
        match self.radix.sorted_packed() {
            Some(sorted) => sorted.iter().for_each(|&pk| counter.add(pk >> 32)),
            None => self
                .perm
                .iter()
                .for_each(|&i| counter.add(self.keys[i as usize])),
        }
        let pairs = counter.total();
        for v in [&mut self.xs, &mut self.ys, &mut self.zs] {
            v.clear();
        }
        self.pts.clear();
        self.orig.clear();
        self.cells.clear();
        self.build_rows();
        Ok(pairs)
    }

    /// Bits of the dense cell numbers.
    fn cell_bits(&self) -> u32 {
        let total = (self.dims[0] as u128) * (self.dims[1] as u128) * (self.dims[2] as u128);
        128 - (total.saturating_sub(1)).leading_zeros()
    }

    /// Origin, cell size and dimensions for `points` with cells of (at least) `h` metres.
    fn set_frame(&mut self, points: &[Point3], h: f64) -> Result<(), FilterError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(FilterError::InvalidParameter {
                name: "grid cell size (m)",
                reason: format!("must be finite and > 0, got {h}"),
            });
        }
        let n = points.len();
        if n > u32::MAX as usize {
            return Err(FilterError::TooManyPoints { n });
        }
        let (lo, hi) = bounds(points)?;
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(hi[2] - lo[2]);
        let h = if extent / h >= MAX_CELLS_PER_AXIS {
            extent / (MAX_CELLS_PER_AXIS - 1.0)
        } else {
            h
        };
        self.origin = lo;
        self.h = h;
        self.inv_h = 1.0 / h;
        for a in 0..3 {
            self.dims[a] = ((hi[a] - lo[a]) * self.inv_h) as i64 + 1;
        }
        Ok(())
    }

    /// Gathers the sorted coordinates (in `perm` order) and cuts the cells; the triples
    /// too with sub-cell order (the kNN grid's).
    fn cut_cells(&mut self, points: &[Point3], sub_bits: u32) {
        let n = points.len();
        let [nx, ny, _] = self.dims;
        // Each array filled by one extend: a push per value would store five lengths per
        // point (the compiler cannot keep them in registers across the stores).
        self.pts.clear();
        self.xs.clear();
        self.ys.clear();
        self.zs.clear();
        if sub_bits > 0 {
            self.pts
                .extend(self.perm.iter().map(|&i| points[i as usize]));
            self.xs.extend(self.pts.iter().map(|p| p[0]));
            self.ys.extend(self.pts.iter().map(|p| p[1]));
            self.zs.extend(self.pts.iter().map(|p| p[2]));
        } else {
            for (a, v) in [&mut self.xs, &mut self.ys, &mut self.zs]
                .into_iter()
                .enumerate()
            {
                v.extend(self.perm.iter().map(|&i| points[i as usize][a]));
            }
        }
        self.orig.clear();
        self.orig.extend_from_slice(&self.perm);
        self.cells.clear();
        // The sorted keys are read in order from the packed sort's pairs when it ran (a
        // look-up through `perm` per point otherwise).
        match self.radix.sorted_packed() {
            Some(pairs) => cut_runs(
                &mut self.cells,
                pairs.iter().map(|&pk| pk >> (32 + sub_bits)),
                [nx, ny],
            ),
            None => cut_runs(
                &mut self.cells,
                self.perm.iter().map(|&i| self.keys[i as usize] >> sub_bits),
                [nx, ny],
            ),
        }
        if let Some(last) = self.cells.last_mut() {
            last.end = n as u32;
        }
    }

    /// Number of points in the grid.
    pub fn len(&self) -> usize {
        self.xs.len()
    }

    /// Integer cell coordinates of a point (clamped into the grid).
    #[inline]
    pub fn cell_of(&self, p: Point3) -> [i64; 3] {
        let mut c = [0i64; 3];
        for a in 0..3 {
            // The offset from the grid's minimum corner is never negative, so truncation is
            // floor; `floor()` itself is a libm call on baseline x86-64 (no SSE4.1).
            let v = ((p[a] - self.origin[a]) * self.inv_h) as i64;
            c[a] = v.clamp(0, self.dims[a] - 1);
        }
        c
    }

    /// Lower corner of cell `c` along axis `a` (metres).
    #[inline]
    pub fn cell_lo(&self, c: i64, a: usize) -> f64 {
        self.origin[a] + c as f64 * self.h
    }

    /// Sorted point `s` as a coordinate triple.
    #[inline]
    pub fn point(&self, s: usize) -> Point3 {
        [self.xs[s], self.ys[s], self.zs[s]]
    }
}

/// `Σ m(m − 1)` over the runs of equal keys fed to it in sorted order.
#[derive(Default)]
struct PairCounter {
    pairs: f64,
    run: f64,
    prev: Option<u64>,
}

impl PairCounter {
    fn add(&mut self, key: u64) {
        if self.prev != Some(key) {
            self.pairs += self.run * (self.run - 1.0);
            self.run = 0.0;
            self.prev = Some(key);
        }
        self.run += 1.0;
    }

    fn total(&self) -> f64 {
        self.pairs + self.run * (self.run - 1.0)
    }
}

/// Appends to `cells` one cell per run of equal cell numbers in `sorted_keys`
/// (ascending); the last cell's end is left to the caller.
fn cut_runs(cells: &mut Vec<Cell>, sorted_keys: impl Iterator<Item = u64>, [nx, ny]: [i64; 2]) {
    let mut prev = u64::MAX;
    for (s, key) in sorted_keys.enumerate() {
        if key != prev {
            if let Some(last) = cells.last_mut() {
                last.end = s as u32;
            }
            cells.push(Cell {
                c: unflatten(key, nx, ny),
                start: s as u32,
                end: s as u32,
            });
            prev = key;
        }
    }
}

/// The cell coordinates of dense cell number `key` (x fastest, `nx` by `ny` per layer);
/// in 32-bit divisions when everything fits (several times faster than 64-bit ones).
#[inline]
fn unflatten(key: u64, nx: i64, ny: i64) -> [i64; 3] {
    if let (Ok(k), Ok(nx32), Ok(ny32)) = (u32::try_from(key), u32::try_from(nx), u32::try_from(ny))
    {
        let yz = k / nx32;
        return [
            i64::from(k - yz * nx32),
            i64::from(yz % ny32),
            i64::from(yz / ny32),
        ];
    }
    let (nx, ny) = (nx as u64, ny as u64);
    let yz = key / nx;
    [(key % nx) as i64, (yz % ny) as i64, (yz / ny) as i64]
}

/// The dense cell number of point `p` (cells of `1 / inv_h` metres from `origin`, `dims`
/// per axis, x fastest), refined by the Morton index (6 bits) of its 4×4×4 sub-cell.
/// Scaling by 4 is exact, so the cell agrees with [`Grid::cell_of`]. `quarter_limit` is
/// `4 · dims − 1` per axis, the last quarter cell.
///
/// The quarter-cell index is clamped and floored in f64 and read from the mantissa of
/// `v + 2⁵²`, which the compiler vectorises: `as i64` saturates and checks every value
/// (and AVX2 has no f64 → i64 conversion), which made this loop a quarter of a grid build.
/// The offset from the minimum corner is never negative, so floor is truncation, as in
/// [`Grid::cell_of`].
#[inline]
fn cell_key(
    origin: [f64; 3],
    inv_h: f64,
    dims: [i64; 3],
    quarter_limit: [f64; 3],
    p: Point3,
) -> u64 {
    let mut c = [0u64; 3];
    let mut sub = 0u64;
    for a in 0..3 {
        let v = ((p[a] - origin[a]) * inv_h) * 4.0;
        // Compare-selects (plain min/max instructions); a NaN (a zero offset times an
        // infinite `inv_h`) becomes 0, as `as i64` makes it in `cell_of`.
        let v = if v > 0.0 { v } else { 0.0 };
        let v = if v < quarter_limit[a] {
            v
        } else {
            quarter_limit[a]
        };
        let f = floor_small(v);
        c[a] = f >> 2;
        let s = f & 3;
        // bits: x0 y0 z0 x1 y1 z1 (Morton order within the cell)
        sub |= ((s & 1) << a) | ((s >> 1) << (a + 3));
    }
    let cell = (c[2] * dims[1] as u64 + c[1]) * dims[0] as u64 + c[0];
    (cell << SUB_BITS) | sub
}

/// 2⁵²: `v + 2⁵²` holds `v ∈ [0, 2⁵²)` rounded to an integer in its low mantissa bits
/// (a conversion without the saturation checks of `as`).
pub(crate) const ROUND_MAGIC: f64 = 4_503_599_627_370_496.0;

/// `⌊v⌋` for `v ∈ [0, 2⁵¹)`, without a conversion instruction: rounded to the nearest
/// integer through [`ROUND_MAGIC`] (exact in that range), one less when that rounded up.
#[inline(always)]
fn floor_small(v: f64) -> u64 {
    let r = (v + ROUND_MAGIC) - ROUND_MAGIC;
    let r = if r > v { r - 1.0 } else { r };
    (r + ROUND_MAGIC).to_bits() & ((1u64 << 52) - 1)
}

/// Squared distance with the summation order nanoflann (Open3D's k-d tree) uses:
/// `(dx² + dy²) + dz²`, so that threshold tests agree bit for bit.
#[inline(always)]
pub(crate) fn dist2(a: Point3, b: Point3) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    dx * dx + dy * dy + dz * dz
}

#[cfg(test)]
#[path = "grid_tests.rs"]
mod tests;
