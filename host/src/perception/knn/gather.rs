//! Gathering the cells around a query: the f64 block of the exact fallback, and the row
//! slices of a block cut to the cells within reach of a bound.

use super::{BOUND_MARGIN, Knn};
use crate::perception::Point3;
use crate::perception::grid::Grid;

impl Knn {
    pub(super) fn clear_block(&mut self) {
        self.bx.clear();
        self.by.clear();
        self.bz.clear();
        self.bp.clear();
    }

    /// Appends the sorted points `s0..e0` of `g` to the gathered block; `map` translates
    /// their positions into the main grid's.
    #[inline]
    pub(super) fn push_points(&mut self, g: &Grid, map: Option<&[u32]>, s0: usize, e0: usize) {
        self.bx.extend_from_slice(&g.xs[s0..e0]);
        self.by.extend_from_slice(&g.ys[s0..e0]);
        self.bz.extend_from_slice(&g.zs[s0..e0]);
        match map {
            Some(m) => self.bp.extend_from_slice(&m[s0..e0]),
            None => self.bp.extend(s0 as u32..e0 as u32),
        }
    }

    /// Gathers the cells of `g`'s `(2r+1)^3` block around `c` that may hold points within
    /// `sqrt(bound2)` of `q` (all of them for an infinite bound), as [`Self::reach_spans`]
    /// finds them. `map` translates `g`'s sorted positions into the main grid's.
    pub(super) fn gather_reach(
        &mut self,
        g: &Grid,
        map: Option<&[u32]>,
        q: Point3,
        c: [i64; 3],
        r: i64,
        bound2: f64,
    ) {
        self.clear_block();
        self.reach_spans(g, q, c, r, bound2);
        for i in 0..self.far_spans.len() {
            let (s0, e0) = self.far_spans[i];
            self.push_points(g, map, s0, e0);
        }
    }

    /// The row slices (in `far_spans`) of the cells of `g`'s `(2r+1)^3` block around `c`
    /// that may hold points within `sqrt(bound2)` of `q`: rows out of reach are skipped
    /// and each row is cut to the x range in reach.
    pub(super) fn reach_spans(&mut self, g: &Grid, q: Point3, c: [i64; 3], r: i64, bound2: f64) {
        self.far_spans.clear();
        let b = if bound2.is_finite() {
            bound2.sqrt() * (1.0 + BOUND_MARGIN) + BOUND_MARGIN * g.h
        } else {
            f64::INFINITY
        };
        let cell_at = |v: f64, a: usize| {
            let x = ((v - g.origin[a]) / g.h).floor();
            if x.is_finite() {
                x.clamp(-1e15, 1e15) as i64
            } else if x > 0.0 {
                i64::MAX
            } else {
                i64::MIN
            }
        };
        let (x0, x1) = (
            cell_at(q[0] - b, 0).max(c[0] - r),
            cell_at(q[0] + b, 0).min(c[0] + r),
        );
        let (y0, y1) = (
            cell_at(q[1] - b, 1).max(c[1] - r),
            cell_at(q[1] + b, 1).min(c[1] + r),
        );
        let (z0, z1) = (
            cell_at(q[2] - b, 2).max(c[2] - r),
            cell_at(q[2] + b, 2).min(c[2] + r),
        );
        for z in z0..=z1 {
            for y in y0..=y1 {
                if let Some(span) = g.row_span(x0, x1, y, z) {
                    self.far_spans.push(span);
                }
            }
        }
    }
}
