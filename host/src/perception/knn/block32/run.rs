//! One f32 block for a whole run of cells, column by column, so that every cell's 3×3×3
//! block is a contiguous window of it (the k-nearest sums of small grids).
//!
//! A run is a stretch of occupied cells `a..=b` along x in one (y, z) row (on the anchors
//! about 3.7 cells). The nine rows around it are looked up once for the run, and their
//! cells `a − 1 ..= b + 1` are copied from [`Relative32`] in column order: for each x, the
//! cells of the nine rows at that x. Columns `x − 1 ..= x + 1` are then cell x's block,
//! without a copy per cell (a point is copied once for each run whose columns and rows
//! cover it, instead of once for each of the 27 cells around it, and the rows are looked up
//! once a run instead of once a cell).
//!
//! ```text
//!   run block:  | col a−1 | col a | col a+1 | col a+2 | ... | col b+1 | f32::MAX × 16 |
//!   cell a:     [ col a−1 ... col a+1 ]+tail
//!   cell a+1:             [ col a ... col a+2 ]+tail
//! ```
//!
//! The window is read in whole steps of [`WIDE`] values, so its last step runs on past the
//! block (real points of the following columns, several when they hold few points, or the
//! padding after the run). Those points are extra candidates, never missing ones: the
//! window holds the whole 3×3×3 block, and a query's answer is only accepted when its k-th
//! distance is proven inside that block (then every nearer point is in the window too).
//! The error bound covers them: it is taken out to the last column the window reaches.

use super::{Block32, CELL_COPY, Relative32, WIDE};
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
use super::{MAX_REL, half_extent_for, within_around};
use crate::perception::grid::Grid;

/// Rows (y, z) around a run: 3 × 3.
const ROWS: usize = 9;

/// The column-major block of one run of cells, and the window of its current cell.
#[derive(Debug, Default, Clone)]
pub(in crate::perception::knn) struct RunBlock {
    /// The block the sums read; its window is the current cell's.
    pub block: Block32,
    /// Start of column `x_first + i` at `cols[i]`; the last entry is the end.
    cols: Vec<u32>,
    /// x of the first column (the run's first cell minus 1).
    x_first: i64,
    /// Real points in the run block.
    total: usize,
}

impl RunBlock {
    /// Gathers the run of cells `grid.cells[first..end]` (consecutive x, one row), from
    /// `rel` (which must be usable).
    // Out of line, like the groups' run (`lane_groups.rs`): measured 1-2 % faster.
    #[inline(never)]
    pub fn gather(&mut self, grid: &Grid, rel: &Relative32, first: usize, end: usize) {
        let (c0, x_last) = (grid.cells[first].c, grid.cells[end - 1].c[0] + 1);
        self.x_first = c0[0] - 1;
        // Cell ranges (indices into `grid.cells`) of the nine rows within the columns.
        let mut rows = [(0usize, 0usize); ROWS];
        let mut n_rows = 0;
        let mut total = 0;
        for dz in -1..=1 {
            for dy in -1..=1 {
                if let Some((i0, i1)) = grid.row_cells(self.x_first, x_last, c0[1] + dy, c0[2] + dz)
                {
                    rows[n_rows] = (i0, i1);
                    n_rows += 1;
                    total += (grid.cells[i1 - 1].end - grid.cells[i0].start) as usize;
                }
            }
        }
        let b = &mut self.block;
        b.generation = b.generation.wrapping_add(1);
        b.origin = rel.origin;
        b.pos.clear();
        // Room for the copies' overshoot and the padding after the run.
        for v in [&mut b.x, &mut b.y, &mut b.z] {
            v.resize(total + WIDE + CELL_COPY, 0.0);
        }
        self.cols.clear();
        let mut at = 0usize;
        for x in self.x_first..=x_last {
            self.cols.push(at as u32);
            for (i, i_end) in &mut rows[..n_rows] {
                if *i < *i_end && grid.cells[*i].c[0] == x {
                    let cell = grid.cells[*i];
                    let (s0, e0) = (cell.start as usize, cell.end as usize);
                    b.copy_from(rel, s0, e0 - s0, at);
                    at += e0 - s0;
                    *i += 1;
                }
            }
        }
        self.cols.push(at as u32);
        self.total = at;
        for v in [&mut b.x, &mut b.y, &mut b.z] {
            // Padding: f32::MAX coordinates give an infinite distance.
            v[at..].fill(f32::MAX);
        }
    }

    /// The window of the run's cells at x `c[0] ..= x_last` (one row, so `c` gives y and z):
    /// the union of their 3×3×3 blocks, real points only, as f32 coordinates relative to
    /// [`Self::origin`], and the bound `l` (metres) of every point's offset from it along
    /// each axis; `None` where f32 cannot be used.
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    pub fn group_window(
        &self,
        grid: &Grid,
        rel: &Relative32,
        c: [i64; 3],
        x_last: i64,
    ) -> Option<([&[f32]; 3], f64)> {
        let j = (c[0] - 1 - self.x_first) as usize;
        let j_end = (x_last + 2 - self.x_first) as usize;
        let (s, e) = (*self.cols.get(j)? as usize, *self.cols.get(j_end)? as usize);
        // Every point lies within `x_last − c[0] + 1.5` cells of the centre of `c` along x,
        // and 1.5 along y and z.
        let o = self.block.origin;
        let within = within_around(grid, rel, o, c, (x_last - c[0] + 1) as f64);
        let l = half_extent_for(grid, o, within);
        if l.is_nan() || l > MAX_REL {
            return None;
        }
        let b = &self.block;
        Some(([&b.x[s..e], &b.y[s..e], &b.z[s..e]], l))
    }

    /// The origin of the run's coordinates (the grid's centre).
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    pub fn origin(&self) -> crate::perception::Point3 {
        self.block.origin
    }

    /// Makes the window of cell `c` (a cell of the gathered run) current and returns the
    /// number of points of its 3×3×3 block.
    pub fn select_cell(&mut self, grid: &Grid, rel: &Relative32, c: [i64; 3]) -> usize {
        let j = (c[0] - 1 - self.x_first) as usize;
        let (s, e) = (self.cols[j] as usize, self.cols[j + 3] as usize);
        let padded = (e - s).next_multiple_of(WIDE);
        let b = &mut self.block;
        b.start = s;
        b.d.resize(padded, 0.0);
        b.roots.resize(padded, 0.0);
        let end = (s + padded).min(self.total);
        b.len = end - s;
        // The last column the window reaches: its tail runs on past column x + 1, through
        // as many columns as hold fewer points than the tail (`cols[i + 1]` is the end of
        // column i, and the last entry is `total`, so this stops).
        let mut last = j + 2;
        while (self.cols[last + 1] as usize) < end {
            last += 1;
        }
        // Every point of the window lies within `reach + 0.5` cells of the cell's centre
        // along each axis (1.5 along y and z).
        let reach = (self.x_first + last as i64 - c[0]).max(1) as f64;
        b.set_bound_around(grid, rel, c, reach);
        e - s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::Point3;
    use crate::perception::knn::Knn;

    fn sorted_triples(x: &[f32], y: &[f32], z: &[f32]) -> Vec<[u32; 3]> {
        let mut v: Vec<[u32; 3]> = x
            .iter()
            .zip(y)
            .zip(z)
            .map(|((a, b), c)| [a.to_bits(), b.to_bits(), c.to_bits()])
            .collect();
        v.sort_unstable();
        v
    }

    #[test]
    fn every_cell_window_holds_exactly_its_block_then_farther_points_or_padding() {
        let mut r = crate::rng::Rng::seed_from_u64(11);
        // A noisy sphere shell (runs of several cells) and a few scattered points.
        let mut pts = crate::perception::knn::shell(&mut r, 3000, 0.4, 0.05, 0.001);
        pts.extend((0..20).map(|_| [0.35 + 0.1 * r.next_f64(), 0.4, 0.45]));
        let runs = check_windows(&pts, 0.008);
        assert!(runs.0 < runs.1, "some runs have several cells");
    }

    #[test]
    fn a_window_tail_through_sparse_columns_stays_within_its_bound() {
        // A full cell followed along x by five cells of one point each, far along x from
        // the grid's centre (one distant point makes the grid wide, not tall): the window of
        // the run's second cell reads through columns x + 2 ..= x + 4 into the padding, and
        // x is the axis of the largest offset from the grid's centre.
        let h = 0.01;
        let mut pts = vec![[-0.4, 0.0, 0.0]];
        pts.extend((0..20).map(|i| {
            let f = f64::from(i);
            [0.0005 * f + 0.0002, 0.0004 * (f % 5.0), 0.0003 * (f % 7.0)]
        }));
        pts.extend((1..=5).map(|i| [(f64::from(i) + 0.5) * h, 0.001, 0.001]));
        let (runs, cells) = check_windows(&pts, h);
        assert!(runs < cells);
    }

    /// Checks every cell's window of every run of a grid over `points` (cells of `h`);
    /// returns the number of runs and of cells.
    fn check_windows(pts: &[Point3], h: f64) -> (usize, usize) {
        let mut grid = Grid::default();
        grid.build(pts, h).unwrap();
        let mut rel = Relative32::default();
        rel.build(&grid);
        assert!(rel.usable(), "a small grid");
        let (mut knn, mut run) = (Knn::default(), RunBlock::default());
        let (mut runs, mut first) = (0, 0);
        while first < grid.cells.len() {
            let mut end = first + 1;
            while end < grid.cells.len() && {
                let (a, b) = (grid.cells[end - 1].c, grid.cells[end].c);
                b[0] == a[0] + 1 && b[1] == a[1] && b[2] == a[2]
            } {
                end += 1;
            }
            run.gather(&grid, &rel, first, end);
            runs += 1;
            for ci in first..end {
                let c = grid.cells[ci].c;
                let n = run.select_cell(&grid, &rel, c);
                knn.row_spans(&grid, c);
                assert_eq!(n, knn.block_len, "cell {c:?}: the 3×3×3 block's size");
                let b = &run.block;
                let (s, padded) = (b.start, b.d.len());
                assert_eq!(padded % WIDE, 0);
                let (mut ex, mut ey, mut ez) = (vec![], vec![], vec![]);
                for &(s0, e0) in &knn.spans[..knn.n_spans] {
                    ex.extend_from_slice(&rel.x[s0..e0]);
                    ey.extend_from_slice(&rel.y[s0..e0]);
                    ez.extend_from_slice(&rel.z[s0..e0]);
                }
                assert_eq!(
                    sorted_triples(&b.x[s..s + n], &b.y[s..s + n], &b.z[s..s + n]),
                    sorted_triples(&ex, &ey, &ez),
                    "cell {c:?}: the window starts with exactly its block"
                );
                // The rest of the window: real points (counted in `len`) then padding.
                let real = (s..s + padded).filter(|&i| b.x[i] != f32::MAX).count();
                assert_eq!(real, b.len(), "cell {c:?}: real points of the window");
                assert!((s + n..s + padded).all(|i| b.x[i] == f32::MAX || i < s + b.len()));
                // Every real point is within the error bound's half extent of the origin
                // (which bounds the exact offsets; the f32 ones are rounded).
                let l = b.half_extent() * (1.0 + 1e-6);
                for i in s..s + b.len() {
                    for v in [b.x[i], b.y[i], b.z[i]] {
                        assert!(f64::from(v).abs() <= l, "cell {c:?}: {v} beyond {l}");
                    }
                }
            }
            first = end;
        }
        (runs, grid.cells.len())
    }
}
