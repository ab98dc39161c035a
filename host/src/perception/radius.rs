//! Fixed-radius neighbourhoods on a grid, shared by radius outlier removal and DBSCAN.
//!
//! A point `p` is a neighbour of `q` iff `dist2(p, q) < r²` (**strict**, as nanoflann's
//! radius search in Open3D), computed with [`dist2`]'s summation order; `q` is its own
//! neighbour. A grid built for the radius has cells of side `r / √3` shrunk by a small
//! margin ([`cell_size`]), so that all points of one cell are neighbours of each other: a
//! cell holding enough points settles all of them without a single distance, and other
//! points stop counting as soon as they have enough. The search also runs on other grids
//! ([`RadiusSearch::for_grid`], the pipeline's statistical-filter grid): the shortcut then
//! holds only if their cells are no larger.

use super::Point3;
use super::error::FilterError;
use super::grid::{Grid, dist2};

/// Shrink factor of the cell side below `r / √3`, far above floating-point error.
const CELL_MARGIN: f64 = 1e-6;
/// Relative margin on row lower bounds (see [`RadiusSearch::rows`]).
const BOUND_MARGIN: f64 = 1e-9;

/// The cell side (metres) at which all points of a cell are within `radius` of each
/// other: `radius / √3`, shrunk by a margin far above rounding.
pub(crate) fn cell_size(radius: f64) -> f64 {
    radius / 3f64.sqrt() * (1.0 - CELL_MARGIN)
}

fn check(radius: f64, name: &'static str) -> Result<(), FilterError> {
    if radius.is_finite() && radius > 0.0 {
        Ok(())
    } else {
        Err(FilterError::InvalidParameter {
            name,
            reason: format!("must be finite and > 0, got {radius}"),
        })
    }
}

/// A validated radius and the derived grid parameters.
#[derive(Debug, Clone)]
pub(crate) struct RadiusSearch {
    pub r2: f64,
    /// Cells to search on each side of the query's cell.
    pub reach: i64,
    /// All points of one cell are within the radius of each other.
    pub cell_within: bool,
    /// Row offsets (dy, dz), nearest first.
    rows: Vec<(i64, i64)>,
}

impl RadiusSearch {
    /// Checks `radius` and builds `grid` over `points` for it.
    pub fn build(
        points: &[Point3],
        radius: f64,
        name: &'static str,
        grid: &mut Grid,
    ) -> Result<Self, FilterError> {
        check(radius, name)?;
        grid.build_for_radius(points, cell_size(radius))?;
        Self::for_grid(grid, radius, name)
    }

    /// The search of `radius` on an existing grid. The cell shortcut holds when the
    /// grid's cells are at most [`cell_size`]`(radius)`. The reach, and the
    /// `(2·reach + 1)²` rows of every query, grow as `radius / h`: callers keep `h`
    /// within a small factor of [`cell_size`].
    pub fn for_grid(grid: &Grid, radius: f64, name: &'static str) -> Result<Self, FilterError> {
        check(radius, name)?;
        let cell_within = grid.h <= cell_size(radius);
        let reach = ((radius / grid.h * (1.0 + BOUND_MARGIN)).floor() as i64).saturating_add(1);
        // One allocation for the usual reaches (the capacity is only a hint).
        let side = usize::try_from(reach.saturating_mul(2).saturating_add(1)).unwrap_or(0);
        let mut rows = Vec::with_capacity(side.min(64).pow(2));
        for dz in -reach..=reach {
            for dy in -reach..=reach {
                rows.push((dy, dz));
            }
        }
        let key = |&(dy, dz): &(i64, i64)| {
            let g = |d: i64| (d.abs() - 1).max(0);
            (g(dy) * g(dy) + g(dz) * g(dz), dy.abs() + dz.abs())
        };
        rows.sort_by_key(key);
        Ok(Self {
            r2: radius * radius,
            reach,
            cell_within,
            rows,
        })
    }

    /// Row offsets around cell `c` that may hold neighbours of `q`, nearest first, as
    /// `(dy, dz)`: rows whose distance from `q` across y and z alone reaches the radius are
    /// skipped. The bound is shrunk by a margin so that a point at the edge of a cell after
    /// rounding is never skipped.
    #[inline]
    pub fn rows<'a>(
        &'a self,
        grid: &'a Grid,
        q: Point3,
        c: [i64; 3],
    ) -> impl Iterator<Item = (i64, i64)> + 'a {
        let margin = BOUND_MARGIN * grid.h + 8.0 * f64::EPSILON * q[1].abs().max(q[2].abs());
        let gap = move |d: i64, a: usize| -> f64 {
            let g = if d > 0 {
                grid.cell_lo(c[a] + d, a) - q[a]
            } else if d < 0 {
                q[a] - grid.cell_lo(c[a] + d + 1, a)
            } else {
                0.0
            };
            (g - margin).max(0.0)
        };
        self.rows.iter().copied().filter(move |&(dy, dz)| {
            let (gy, gz) = (gap(dy, 1), gap(dz, 2));
            gy * gy + gz * gz < self.r2
        })
    }

    /// Whether the point at sorted position `s` (in cell `cell`) has at least `need`
    /// neighbours, itself included, among the points with `alive[sorted] == true`
    /// (`alive` empty: all points). Stops counting at `need`.
    pub fn has_at_least(
        &self,
        grid: &Grid,
        s: usize,
        cell: &super::grid::Cell,
        need: usize,
        alive: &[bool],
    ) -> bool {
        let q = grid.point(s);
        let live = |t: usize| alive.is_empty() || alive[t];
        let (cs, ce) = (cell.start as usize, cell.end as usize);
        let mut count = 0usize;
        if self.cell_within {
            count = if alive.is_empty() {
                ce - cs
            } else {
                alive[cs..ce].iter().filter(|&&a| a).count()
            };
            if count >= need {
                return true;
            }
        }
        let c = cell.c;
        for (dy, dz) in self.rows(grid, q, c) {
            let Some((s0, e0)) =
                grid.row_span(c[0] - self.reach, c[0] + self.reach, c[1] + dy, c[2] + dz)
            else {
                continue;
            };
            let own = dy == 0 && dz == 0 && self.cell_within;
            for t in s0..e0 {
                if own && (cs..ce).contains(&t) {
                    continue;
                }
                if live(t) && dist2(q, grid.point(t)) < self.r2 {
                    count += 1;
                    if count >= need {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// Calls `f(t)` for every neighbour `t` (sorted position) of the point at `s`, itself
    /// included.
    pub fn for_each_neighbour(
        &self,
        grid: &Grid,
        s: usize,
        cell: &super::grid::Cell,
        f: impl FnMut(usize),
    ) {
        self.for_each_within(grid, grid.point(s), cell.c, f);
    }

    /// Calls `f(t)` for every grid point `t` (sorted position) with `dist2(q, t) < r²`,
    /// where `c` is `q`'s cell, [`Grid::cell_of`]. `q` need not be a grid point, nor lie
    /// inside the grid: a cell clamped into the grid is no farther from any grid cell
    /// than `q`'s own, and the row bounds stay lower bounds.
    pub fn for_each_within(&self, grid: &Grid, q: Point3, c: [i64; 3], mut f: impl FnMut(usize)) {
        for (dy, dz) in self.rows(grid, q, c) {
            let Some((s0, e0)) =
                grid.row_span(c[0] - self.reach, c[0] + self.reach, c[1] + dy, c[2] + dz)
            else {
                continue;
            };
            for t in s0..e0 {
                if dist2(q, grid.point(t)) < self.r2 {
                    f(t);
                }
            }
        }
    }
}
