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

use super::Point3;
use super::error::FilterError;

/// Largest number of cells along one axis. A coarser grid is used when the cloud's extent
/// would need more (huge outlier coordinates); results do not change, only speed.
const MAX_CELLS_PER_AXIS: f64 = (1u64 << 20) as f64;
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
/// Largest digit width of the radix sort.
const RADIX_BITS: u32 = 11;
/// Largest digit width of the radix sort of packed keys (see [`radix_sort`]).
const PACKED_RADIX_BITS: u32 = 9;
const PACKED_BUCKETS: usize = 1 << PACKED_RADIX_BITS;
/// Parts of the packed radix sort's array counted and scattered side by side (see
/// [`radix_sort_packed`]).
const SCATTER_PARTS: usize = 4;
const EMPTY_ROW: u64 = u64::MAX;
/// The rows are indexed densely (one entry per (y, z), no hashing) when there are at
/// most this many entries per occupied cell, or at most [`DENSE_ROWS_ALWAYS`]: on
/// object-sized clouds the table is a few tens of kilobytes, and the rows around a cell
/// share its cache lines, where the hash table's probes missed the cache (row look-ups
/// took half the time they did on the anchors' pipeline, by a sampling profile).
const DENSE_ROWS_PER_CELL: usize = 8;
const DENSE_ROWS_ALWAYS: usize = 4096;
/// Row without an x index (its cells are too sparse along x for one).
const NO_X_INDEX: u32 = u32::MAX;
/// A row gets an x index when its x extent is at most this many entries per cell (plus
/// a constant): the index stays linear in the number of cells.
const X_INDEX_PER_CELL: usize = 4;
/// Bits of the sub-cell Morton index appended to each cell number.
const SUB_BITS: u32 = 6;

/// One occupied cell: integer coordinates and its slice `start..end` of the sorted points.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cell {
    pub c: [i64; 3],
    pub start: u32,
    pub end: u32,
}

/// One occupied row of cells (fixed y, z): cells `begin..end` (into `Grid::cells`), the
/// x coordinates of its first and last cell, and the offset of its x index in `row_x`
/// ([`NO_X_INDEX`]: none, binary search).
#[derive(Debug, Clone, Copy, Default)]
struct Row {
    begin: u32,
    end: u32,
    x_index: u32,
    x_lo: u32,
    x_hi: u32,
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

#[inline]
fn row_hash(key: u64) -> u64 {
    // Fibonacci hashing: multiplicative, the top bits are well mixed.
    key.wrapping_mul(0x9E37_79B9_7F4A_7C15)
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

    fn build_rows(&mut self) {
        let ny = self.dims[1];
        let n_rows = (ny * self.dims[2]) as usize;
        let dense = n_rows <= (self.cells.len() * DENSE_ROWS_PER_CELL).max(DENSE_ROWS_ALWAYS);
        self.row_keys.clear();
        self.row_vals.clear();
        if dense {
            self.row_vals.resize(n_rows, Row::default());
            self.row_mask = 0;
        } else {
            let slots = (self.cells.len() * 2).next_power_of_two().max(16);
            self.row_keys.resize(slots, EMPTY_ROW);
            self.row_vals.resize(slots, Row::default());
            self.row_mask = slots - 1;
        }
        self.row_x.clear();
        let mut i = 0;
        while i < self.cells.len() {
            let c = self.cells[i].c;
            let mut j = i + 1;
            while j < self.cells.len() && self.cells[j].c[1] == c[1] && self.cells[j].c[2] == c[2] {
                j += 1;
            }
            let key = (c[2] * ny + c[1]) as u64;
            let slot = if dense {
                key as usize
            } else {
                let mut slot = (row_hash(key) >> 32) as usize & self.row_mask;
                while self.row_keys[slot] != EMPTY_ROW {
                    slot = (slot + 1) & self.row_mask;
                }
                self.row_keys[slot] = key;
                slot
            };
            let (x_lo, x_hi) = (self.cells[i].c[0], self.cells[j - 1].c[0]);
            let extent = (x_hi - x_lo) as usize + 1;
            let off = self.row_x.len();
            let indexed =
                extent <= X_INDEX_PER_CELL * (j - i) + 16 && off + extent < u32::MAX as usize;
            if indexed {
                let mut at = i;
                for x in x_lo..=x_hi {
                    while self.cells[at].c[0] < x {
                        at += 1;
                    }
                    self.row_x.push(at as u32);
                }
            }
            // Cell coordinates are below 2^20 (`MAX_CELLS_PER_AXIS`).
            self.row_vals[slot] = Row {
                begin: i as u32,
                end: j as u32,
                x_index: if indexed { off as u32 } else { NO_X_INDEX },
                x_lo: x_lo as u32,
                x_hi: x_hi as u32,
            };
            i = j;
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

    /// Row (y, z), or `None` if it is empty.
    #[inline]
    fn row(&self, y: i64, z: i64) -> Option<Row> {
        if y < 0 || z < 0 || y >= self.dims[1] || z >= self.dims[2] {
            return None;
        }
        let key = (z * self.dims[1] + y) as u64;
        if self.row_keys.is_empty() {
            let r = *self.row_vals.get(key as usize)?;
            return (r.begin < r.end).then_some(r);
        }
        let mut slot = (row_hash(key) >> 32) as usize & self.row_mask;
        loop {
            let k = self.row_keys[slot];
            if k == key {
                return Some(self.row_vals[slot]);
            }
            if k == EMPTY_ROW {
                return None;
            }
            slot = (slot + 1) & self.row_mask;
        }
    }

    /// Cell indices `i0..i1` (into `cells`) of the cells `x0..=x1` in row (y, z); empty
    /// when none is occupied.
    #[inline]
    fn row_range(&self, x0: i64, x1: i64, y: i64, z: i64) -> Option<(usize, usize)> {
        let r = self.row(y, z)?;
        let (b, e) = (r.begin as usize, r.end as usize);
        if r.x_index == NO_X_INDEX {
            let row = &self.cells[b..e];
            let i0 = row.partition_point(|c| c.c[0] < x0);
            let i1 = row.partition_point(|c| c.c[0] <= x1);
            return Some((b + i0, b + i1));
        }
        let (x_lo, x_hi) = (i64::from(r.x_lo), i64::from(r.x_hi));
        // First cell at or after x: b before the row, e after it, else the index.
        let first = |x: i64| -> usize {
            if x <= x_lo {
                b
            } else if x > x_hi {
                e
            } else {
                self.row_x
                    .get(r.x_index as usize + (x - x_lo) as usize)
                    .map_or(e, |&i| i as usize)
            }
        };
        Some((first(x0), first(x1.saturating_add(1))))
    }

    /// The sorted-point slice of the cells `x0..=x1` in row (y, z), if any is occupied.
    #[inline]
    pub fn row_span(&self, x0: i64, x1: i64, y: i64, z: i64) -> Option<(usize, usize)> {
        let (i0, i1) = self.row_range(x0, x1, y, z)?;
        if i0 < i1 {
            Some((
                self.cells[i0].start as usize,
                self.cells[i1 - 1].end as usize,
            ))
        } else {
            None
        }
    }

    /// Cell indices `begin..end` (into `cells`) of the cells `x0..=x1` in row (y, z).
    #[inline]
    pub fn row_cells(&self, x0: i64, x1: i64, y: i64, z: i64) -> Option<(usize, usize)> {
        let (i0, i1) = self.row_range(x0, x1, y, z)?;
        (i0 < i1).then_some((i0, i1))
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

/// Scratch buffers of [`radix_sort`], kept between calls so that a rebuild allocates
/// nothing once warm.
#[derive(Debug, Default, Clone)]
pub(crate) struct RadixScratch {
    /// Whether the last sort was the packed one (then `pairs` holds its sorted pairs).
    packed: bool,
    pairs: Vec<u64>,
    pairs_tmp: Vec<u64>,
    perm_tmp: Vec<u32>,
    counts: Vec<u32>,
}

/// Stable LSD radix sort: `perm` becomes the indices `0..keys.len()` ordered by the low
/// `bits` bits of their keys (ties in index order).
///
/// Keys of at most 32 bits (every FPS sort and the grids of ordinary clouds) travel packed
/// with their index (`key << 32 | index`), so that every pass reads its input
/// sequentially, in digits of at most 9 bits whose tables have a fixed size (no bounds
/// checks). Wider
/// keys sort the index permutation in digits of at most 11 bits (2048 buckets fit in L1).
pub(crate) fn radix_sort(keys: &[u64], bits: u32, perm: &mut Vec<u32>, scratch: &mut RadixScratch) {
    scratch.packed = bits <= 32 && keys.len() <= u32::MAX as usize;
    if scratch.packed {
        radix_sort_packed(keys, bits, perm, scratch);
    } else {
        radix_sort_wide(keys, bits, perm, scratch);
    }
}

impl RadixScratch {
    /// The sorted `(key << 32) | index` pairs of the last sort, if it was the packed one
    /// (keys cut to their sorted bits).
    pub(crate) fn sorted_packed(&self) -> Option<&[u64]> {
        self.packed.then_some(self.pairs.as_slice())
    }
}

fn radix_sort_packed(keys: &[u64], bits: u32, perm: &mut Vec<u32>, scratch: &mut RadixScratch) {
    let (pairs, tmp) = (&mut scratch.pairs, &mut scratch.pairs_tmp);
    let low = (1u64 << bits) - 1;
    pairs.clear();
    pairs.extend(keys.iter().zip(0u64..).map(|(&k, i)| ((k & low) << 32) | i));
    tmp.clear();
    tmp.resize(pairs.len(), 0);
    let passes = bits.div_ceil(PACKED_RADIX_BITS).max(1);
    let width = bits.div_ceil(passes);
    let mask = (1u64 << width) - 1;
    for pass in 0..passes {
        let shift = 32 + pass * width;
        let digit = |pk: u64| ((pk >> shift) & mask) as usize % PACKED_BUCKETS;
        // The array is cut into SCATTER_PARTS parts, each counted in its own table and
        // scattered through its own write positions, interleaved: one stream would chain
        // every write position on the previous one of its digit (a store and a reload a
        // key: consecutive keys often share a digit). Part `q`'s keys of a digit go after
        // those of the parts before it, so the sort stays stable.
        let part = pairs.len().div_ceil(SCATTER_PARTS);
        let mut hist = [[0u32; PACKED_BUCKETS]; SCATTER_PARTS];
        for (h, chunk) in hist.iter_mut().zip(pairs.chunks(part.max(1))) {
            for &pk in chunk {
                h[digit(pk)] += 1;
            }
        }
        let mut next = [[0u32; PACKED_BUCKETS]; SCATTER_PARTS];
        let mut sum = 0u32;
        for d in 0..PACKED_BUCKETS {
            for q in 0..SCATTER_PARTS {
                next[q][d] = sum;
                sum += hist[q][d];
            }
        }
        let (p0, rest) = pairs.split_at(part.min(pairs.len()));
        let (p1, rest) = rest.split_at(part.min(rest.len()));
        let (p2, p3) = rest.split_at(part.min(rest.len()));
        // Step `i` takes key `i` of every part that has one (the first part is the
        // longest; the later ones may be shorter).
        for i in 0..p0.len() {
            for (at, p) in next.iter_mut().zip([p0, p1, p2, p3]) {
                if let Some(&pk) = p.get(i) {
                    let d = digit(pk);
                    tmp[at[d] as usize] = pk;
                    at[d] += 1;
                }
            }
        }
        std::mem::swap(pairs, tmp);
    }
    perm.clear();
    perm.extend(pairs.iter().map(|&pk| pk as u32));
}

fn radix_sort_wide(keys: &[u64], bits: u32, perm: &mut Vec<u32>, scratch: &mut RadixScratch) {
    let n = keys.len();
    let passes = bits.div_ceil(RADIX_BITS).max(1);
    let width = bits.div_ceil(passes);
    let buckets = 1usize << width;
    let mask = (buckets - 1) as u64;
    let (tmp, counts) = (&mut scratch.perm_tmp, &mut scratch.counts);
    perm.clear();
    perm.extend(0..n as u32);
    tmp.clear();
    tmp.resize(n, 0);
    counts.clear();
    counts.resize(buckets, 0);
    for pass in 0..passes {
        let shift = pass * width;
        counts.fill(0);
        for &i in perm.iter() {
            counts[((keys[i as usize] >> shift) & mask) as usize] += 1;
        }
        let mut sum = 0u32;
        for c in counts.iter_mut() {
            let here = *c;
            *c = sum;
            sum += here;
        }
        for &i in perm.iter() {
            let d = ((keys[i as usize] >> shift) & mask) as usize;
            tmp[counts[d] as usize] = i;
            counts[d] += 1;
        }
        std::mem::swap(perm, tmp);
    }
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
