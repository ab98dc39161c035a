//! The occupied rows of a [`Grid`]: one look-up finds the contiguous slice of the sorted
//! points that holds the cells `x0..=x1` of a row (y, z). A dense table of every row on
//! object-sized grids, else an open-addressing hash table of the occupied rows; a row
//! whose cells are dense enough along x gets an x index (two loads instead of two binary
//! searches).

use super::Grid;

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

/// One occupied row of cells (fixed y, z): cells `begin..end` (into `Grid::cells`), the
/// x coordinates of its first and last cell, and the offset of its x index in `row_x`
/// ([`NO_X_INDEX`]: none, binary search).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Row {
    begin: u32,
    end: u32,
    x_index: u32,
    x_lo: u32,
    x_hi: u32,
}

#[inline]
fn row_hash(key: u64) -> u64 {
    // Fibonacci hashing: multiplicative, the top bits are well mixed.
    key.wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

impl Grid {
    pub(super) fn build_rows(&mut self) {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::grid::tests::cloud;

    #[test]
    fn row_cells_match_a_scan_on_dense_and_sparse_rows() {
        let mut pts = cloud();
        // A sparse row: two points far apart along x (no x index for that row).
        pts.push([0.0, 0.5, 0.5]);
        pts.push([40.0, 0.5, 0.5]);
        // A diagonal line through 400 cells along y and z: too many rows for a dense table.
        let mut line = pts.clone();
        line.extend((0..300).map(|i| [0.07 * i as f64; 3]));
        for (pts, dense) in [(pts, true), (line, false)] {
            let mut g = Grid::default();
            g.build(&pts, 0.05).unwrap();
            assert_eq!(g.row_keys.is_empty(), dense, "which row table");
            assert!(
                g.row_vals
                    .iter()
                    .any(|v| v.x_index == NO_X_INDEX && v.begin < v.end)
            );
            check_row_cells(&g);
            // The far point's row, looked up anywhere along it.
            let far = g.cell_of([40.0, 0.5, 0.5]);
            assert!(g.row_cells(0, far[0] - 1, far[1], far[2]).is_some());
            assert_eq!(g.row_cells(1, far[0] - 1, far[1], far[2]), None);
            // Rows outside the grid, and empty rows inside it.
            assert_eq!(g.row_cells(0, 10, -1, 0), None);
            assert_eq!(g.row_cells(0, 10, 0, g.dims[2]), None);
            let empty = (0..g.dims[1])
                .flat_map(|y| (0..g.dims[2]).map(move |z| (y, z)))
                .find(|&(y, z)| !g.cells.iter().any(|c| c.c[1] == y && c.c[2] == z))
                .unwrap();
            assert_eq!(g.row_cells(0, g.dims[0], empty.0, empty.1), None);
        }
    }

    /// Random row look-ups of `g` against a scan of its cells.
    fn check_row_cells(g: &Grid) {
        let mut r = crate::rng::Rng::seed_from_u64(9);
        for _ in 0..4000 {
            let c = g.cells[(r.next_u64() % g.cells.len() as u64) as usize].c;
            let (y, z) = (
                c[1] + (r.next_u64() % 3) as i64 - 1,
                c[2] + (r.next_u64() % 3) as i64 - 1,
            );
            let x0 = c[0] - (r.next_u64() % 5) as i64 - 2 + 2;
            let x1 = x0 + (r.next_u64() % 6) as i64;
            let want: Vec<usize> = (0..g.cells.len())
                .filter(|&i| {
                    let cc = g.cells[i].c;
                    cc[1] == y && cc[2] == z && cc[0] >= x0 && cc[0] <= x1
                })
                .collect();
            let got = g.row_cells(x0, x1, y, z);
            match want.first() {
                None => assert!(got.is_none(), "{x0} {x1} {y} {z}"),
                Some(&a) => assert_eq!(got, Some((a, want[want.len() - 1] + 1))),
            }
        }
    }
}
