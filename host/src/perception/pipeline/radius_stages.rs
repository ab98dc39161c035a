//! The pipeline's radius stages: the radius outlier filter and DBSCAN, on one radius
//! grid (the statistical filter's own when its cells are small enough, else one over its
//! kept points), with the statistical filter's k-th distances deciding what they can.

use std::time::Instant;

use super::{DenoisePipeline, SOR_GRID_MIN_CELL, StageBuffers, StageReport};
use crate::perception::Point3;
use crate::perception::config::PerceptionConfig;
use crate::perception::count_bounds::KthBounds;
use crate::perception::crop::select_into;
use crate::perception::error::FilterError;
use crate::perception::grid::Grid;
use crate::perception::radius::{RadiusSearch, cell_size};

impl DenoisePipeline {
    /// The radius filter and DBSCAN after the statistical filter (which kept
    /// `b.sor_kept`, flagged in `b.alive`, indices of `points`): the radius filter's kept
    /// points into `b.after_ror` and their DBSCAN labels into `b.labels`; `b.alive` ends
    /// as the radius filter's kept flags.
    ///
    /// Both count neighbours on one radius grid. When the statistical filter's own grid
    /// has cells small enough for the radius (dense clouds), it is that grid, with the
    /// removed points marked dead; else one grid built over the statistical filter's
    /// kept points, which DBSCAN shares when its eps is the radius.
    pub(super) fn radius_stages(
        &mut self,
        points: &[Point3],
        k: usize,
        report: &mut StageReport,
        b: &mut StageBuffers,
    ) -> Result<(), FilterError> {
        let PerceptionConfig {
            ror, dbscan: db, ..
        } = self.config;
        // The statistical filter's cells must be small enough for the shortcut, and not
        // much smaller: the search's reach grows as r / h (a thin or near-coincident
        // cloud has tiny kNN cells).
        let (h, cell) = (self.sor.grid().h, cell_size(ror.radius_m));
        if db.eps_m == ror.radius_m && h <= cell && h >= SOR_GRID_MIN_CELL * cell {
            return self.radius_stages_on_sor_grid(points, k, report, b);
        }
        let t = Instant::now();
        select_into(points, &b.sor_kept, &mut b.after_sor);
        self.split_by(points, &b.alive);
        let bounds = KthBounds {
            k,
            kth_m: &self.stage_kth_m,
            removed: &self.removed,
        };
        self.ror.run_bounded(
            &b.after_sor,
            ror.radius_m,
            ror.min_points,
            Some(&bounds),
            &mut b.ror_kept,
        )?;
        let alive = b.alive.as_mut_slice();
        alive.fill(false);
        for &j in &b.ror_kept {
            alive[b.sor_kept[j]] = true;
        }
        select_mask(points, alive, &mut b.after_ror);
        report.time[3] = t.elapsed();
        report.points_after[3] = b.after_ror.len();
        if b.after_ror.is_empty() {
            return Err(FilterError::Empty { stage: "ror" });
        }

        let t = Instant::now();
        // With the radius filter's radius, DBSCAN labels its kept points on its grid.
        let shared = if db.eps_m == ror.radius_m {
            self.ror.last_grid(&mut self.alive_sorted)
        } else {
            None
        };
        b.labels.clear();
        match shared {
            Some((grid, search)) => {
                // The bounds of the grid's points (the statistical filter's kept ones),
                // and every point removed by either filter.
                unflagged(points, &b.alive, &mut self.removed);
                let bounds = KthBounds {
                    k,
                    kth_m: &self.stage_kth_m,
                    removed: &self.removed,
                };
                let all = self.dbscan.run_on_grid(
                    grid,
                    search,
                    &self.alive_sorted,
                    db.min_points,
                    Some(&bounds),
                )?;
                // In the order of the radius filter's kept points.
                b.labels.extend(b.ror_kept.iter().map(|&j| all[j]));
            }
            None => {
                self.split_by(points, &b.alive);
                let bounds = KthBounds {
                    k,
                    kth_m: &self.stage_kth_m,
                    removed: &self.removed,
                };
                let all = self.dbscan.run_bounded(
                    &b.after_ror,
                    db.eps_m,
                    db.min_points,
                    Some(&bounds),
                )?;
                b.labels.extend_from_slice(all);
            }
        }
        report.time[4] = t.elapsed();
        Ok(())
    }

    /// [`Self::radius_stages`] on the statistical filter's grid.
    fn radius_stages_on_sor_grid(
        &mut self,
        points: &[Point3],
        k: usize,
        report: &mut StageReport,
        b: &mut StageBuffers,
    ) -> Result<(), FilterError> {
        let alive = &mut b.alive;
        let PerceptionConfig {
            ror, dbscan: db, ..
        } = self.config;
        let t = Instant::now();
        let grid = self.sor.grid();
        let search = &RadiusSearch::for_grid(grid, ror.radius_m, "ror radius_m")?;
        stage_flags(
            points,
            grid,
            alive,
            &mut self.removed,
            &mut self.alive_sorted,
        );
        let bounds = KthBounds {
            k,
            kth_m: &self.kth_m,
            removed: &self.removed,
        };
        let keep = self.ror.run_on_grid(
            grid,
            search,
            &self.alive_sorted,
            ror.min_points,
            Some(&bounds),
        )?;
        alive.copy_from_slice(keep);
        select_mask(points, alive, &mut b.after_ror);
        report.time[3] = t.elapsed();
        report.points_after[3] = b.after_ror.len();
        if b.after_ror.is_empty() {
            return Err(FilterError::Empty { stage: "ror" });
        }

        let t = Instant::now();
        stage_flags(
            points,
            grid,
            alive,
            &mut self.removed,
            &mut self.alive_sorted,
        );
        let bounds = KthBounds {
            k,
            kth_m: &self.kth_m,
            removed: &self.removed,
        };
        let all = self.dbscan.run_on_grid(
            grid,
            search,
            &self.alive_sorted,
            db.min_points,
            Some(&bounds),
        )?;
        b.labels.clear();
        b.labels.extend(
            all.iter()
                .zip(alive.iter())
                .filter(|(_, a)| **a)
                .map(|(l, _)| *l),
        );
        report.time[4] = t.elapsed();
        Ok(())
    }

    /// Splits the statistical filter's input by `alive`: the k-th distance bounds of the
    /// alive points (in order) into `stage_kth_m`, the other points into `removed`.
    fn split_by(&mut self, points: &[Point3], alive: &[bool]) {
        self.stage_kth_m.clear();
        self.removed.clear();
        for ((p, &a), &b) in points.iter().zip(alive).zip(&self.kth_m) {
            if a {
                self.stage_kth_m.push(b);
            } else {
                self.removed.push(*p);
            }
        }
    }
}

/// The points of `points` not flagged in `alive`, into `out`.
fn unflagged(points: &[Point3], alive: &[bool], out: &mut Vec<Point3>) {
    out.clear();
    out.extend(
        points
            .iter()
            .zip(alive)
            .filter(|(_, a)| !**a)
            .map(|(p, _)| *p),
    );
}

/// For a stage on `grid` (over all of `points`): the points not flagged in `alive` into
/// `removed`, and the flags in the grid's sorted order into `alive_sorted`.
fn stage_flags(
    points: &[Point3],
    grid: &Grid,
    alive: &[bool],
    removed: &mut Vec<Point3>,
    alive_sorted: &mut Vec<bool>,
) {
    unflagged(points, alive, removed);
    alive_sorted.clear();
    alive_sorted.extend(grid.orig.iter().map(|&o| alive[o as usize]));
}

/// Points of `points` whose flag is set, in order, into `out` (cleared first).
fn select_mask(points: &[Point3], mask: &[bool], out: &mut Vec<Point3>) {
    out.clear();
    out.extend(
        points
            .iter()
            .zip(mask)
            .filter(|(_, m)| **m)
            .map(|(p, _)| *p),
    );
}
