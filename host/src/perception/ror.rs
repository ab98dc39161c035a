//! Radius outlier removal with Open3D's exact semantics (`PointCloud::RemoveRadiusOutliers`,
//! Open3D 0.20).
//!
//! A point is kept iff **more than** `min_points` points, **itself included**, lie
//! **strictly** within `radius_m` of it (`dist² < radius²`). For example, an isolated
//! cluster of 5 coincident points survives `min_points = 4` and one of 4 does not. Kept
//! indices are returned ascending (input order).

use super::Point3;
use super::count_bounds::KthBounds;
use super::error::FilterError;
use super::grid::Grid;
use super::radius::RadiusSearch;

/// Reusable state of the radius outlier filter.
#[derive(Debug, Default, Clone)]
pub struct RadiusOutlierFilter {
    grid: Grid,
    work: Work,
    /// The radius of the last successful run (its grid is `grid`).
    search: Option<RadiusSearch>,
}

impl RadiusOutlierFilter {
    /// Indices (ascending) of the points with more than `min_points` neighbours (self
    /// included) strictly within `radius_m`.
    pub fn run(
        &mut self,
        points: &[Point3],
        radius_m: f64,
        min_points: usize,
    ) -> Result<Vec<usize>, FilterError> {
        let mut kept = Vec::new();
        self.run_bounded(points, radius_m, min_points, None, &mut kept)?;
        Ok(kept)
    }

    /// [`Self::run`] into `kept` (cleared first), with the statistical filter's k-th
    /// distances deciding the points they can (see [`super::count_bounds`]); the result
    /// is the same.
    pub(crate) fn run_bounded(
        &mut self,
        points: &[Point3],
        radius_m: f64,
        min_points: usize,
        bounds: Option<&KthBounds<'_>>,
        kept: &mut Vec<usize>,
    ) -> Result<(), FilterError> {
        self.search = None;
        kept.clear();
        validate(min_points)?;
        let search = RadiusSearch::build(points, radius_m, "ror radius_m", &mut self.grid)?;
        decide(&mut self.work, &self.grid, &search, &[], min_points, bounds);
        self.search = Some(search);
        kept.extend(
            self.work
                .keep
                .iter()
                .enumerate()
                .filter(|(_, k)| **k)
                .map(|(i, _)| i),
        );
        Ok(())
    }

    /// The decision for the points of `grid` (a radius grid of `search`) with
    /// `alive[sorted]`, among the alive points only: per original index of the grid,
    /// whether it is kept (dead points never are). The same decisions as [`Self::run`]
    /// on the alive points alone.
    pub(crate) fn run_on_grid(
        &mut self,
        grid: &Grid,
        search: &RadiusSearch,
        alive: &[bool],
        min_points: usize,
        bounds: Option<&KthBounds<'_>>,
    ) -> Result<&[bool], FilterError> {
        self.search = None;
        validate(min_points)?;
        decide(&mut self.work, grid, search, alive, min_points, bounds);
        Ok(&self.work.keep)
    }

    /// The grid and radius of the last successful run, and per sorted point of that grid
    /// whether it was kept (into `kept_sorted`): DBSCAN with the same radius on the kept
    /// points can label them on this grid.
    pub(crate) fn last_grid(&self, kept_sorted: &mut Vec<bool>) -> Option<(&Grid, &RadiusSearch)> {
        let search = self.search.as_ref()?;
        kept_sorted.clear();
        kept_sorted.extend(self.grid.orig.iter().map(|&o| self.work.keep[o as usize]));
        Some((&self.grid, search))
    }
}

/// Per-point buffers of one decision.
#[derive(Debug, Default, Clone)]
struct Work {
    /// Per original index: kept.
    keep: Vec<bool>,
    surely: Vec<bool>,
    near_removed: Vec<u32>,
}

fn validate(min_points: usize) -> Result<(), FilterError> {
    if min_points == 0 {
        return Err(FilterError::InvalidParameter {
            name: "ror min_points",
            reason: "must be at least 1".into(),
        });
    }
    Ok(())
}

/// Fills `w.keep` (by the grid's original index) for the points with `alive[sorted]`
/// (empty: all), counting alive neighbours only.
fn decide(
    w: &mut Work,
    g: &Grid,
    search: &RadiusSearch,
    alive: &[bool],
    min_points: usize,
    bounds: Option<&KthBounds<'_>>,
) {
    // "More than min_points": at least min_points + 1 (none can have more than
    // usize::MAX neighbours, so the saturation keeps nothing, as it should).
    let need = min_points.saturating_add(1);
    match bounds {
        Some(b) => b.surely_at_least(g, search, need, &mut w.near_removed, &mut w.surely),
        None => w.surely.clear(),
    }
    let live = |s: usize| alive.is_empty() || alive[s];
    w.keep.clear();
    w.keep.resize(g.len(), false);
    for cell in &g.cells {
        let (cs, ce) = (cell.start as usize, cell.end as usize);
        if search.cell_within {
            let m = if alive.is_empty() {
                ce - cs
            } else {
                alive[cs..ce].iter().filter(|&&a| a).count()
            };
            if m >= need {
                for s in (cs..ce).filter(|&s| live(s)) {
                    w.keep[g.orig[s] as usize] = true;
                }
                continue;
            }
        }
        for s in (cs..ce).filter(|&s| live(s)) {
            let surely = w.surely.get(s).copied().unwrap_or(false);
            if surely || search.has_at_least(g, s, cell, need, alive) {
                w.keep[g.orig[s] as usize] = true;
            }
        }
    }
}

/// One-shot radius outlier removal; see the module docs for the exact semantics.
pub fn radius_outlier_removal(
    points: &[Point3],
    radius_m: f64,
    min_points: usize,
) -> Result<Vec<usize>, FilterError> {
    RadiusOutlierFilter::default().run(points, radius_m, min_points)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::grid::dist2;
    use crate::perception::radius::RadiusSearch;

    fn reference(points: &[Point3], r: f64, min_points: usize) -> Vec<usize> {
        (0..points.len())
            .filter(|&i| {
                points
                    .iter()
                    .filter(|p| dist2(points[i], **p) < r * r)
                    .count()
                    > min_points
            })
            .collect()
    }

    #[test]
    fn matches_brute_force_reference() {
        let mut rng = crate::rng::Rng::seed_from_u64(9);
        let mut pts: Vec<Point3> = (0..1500)
            .map(|_| {
                [
                    rng.normal() * 0.03,
                    rng.normal() * 0.03,
                    rng.normal() * 0.003,
                ]
            })
            .collect();
        for _ in 0..40 {
            pts.push([rng.next_f64() - 0.5, rng.next_f64() - 0.5, rng.next_f64()]);
        }
        for (r, m) in [(0.01, 16), (0.004, 3), (0.05, 100), (0.001, 1)] {
            assert_eq!(
                radius_outlier_removal(&pts, r, m).unwrap(),
                reference(&pts, r, m),
                "r {r} m {m}"
            );
        }
    }

    /// Deciding on a grid over more points, with the others marked dead, equals the
    /// filter on the alive points alone: dead points count for nothing (a cell full
    /// only with its dead points is not kept whole) and are never kept.
    #[test]
    fn alive_points_on_a_larger_grid() {
        let mut rng = crate::rng::Rng::seed_from_u64(12);
        let mut pts: Vec<Point3> = (0..900)
            .map(|_| {
                [
                    rng.normal() * 0.02,
                    rng.normal() * 0.02,
                    rng.normal() * 0.002,
                ]
            })
            .collect();
        // A clump of 20 in one cell, 14 of them dead: 6 alive is too few for 8.
        for i in 0..20 {
            pts.push([0.3 + 1e-5 * i as f64, 0.3, 0.3]);
        }
        let alive: Vec<bool> = (0..pts.len())
            .map(|i| if i >= 900 { i >= 914 } else { i % 4 != 2 })
            .collect();
        let alive_pts: Vec<Point3> = pts
            .iter()
            .zip(&alive)
            .filter(|(_, a)| **a)
            .map(|(p, _)| *p)
            .collect();
        for (r, m) in [(0.01, 8), (0.004, 3), (0.02, 30)] {
            let mut grid = Grid::default();
            let search = RadiusSearch::build(&pts, r, "r", &mut grid).unwrap();
            let alive_sorted: Vec<bool> = grid.orig.iter().map(|&o| alive[o as usize]).collect();
            let mut f = RadiusOutlierFilter::default();
            let keep = f
                .run_on_grid(&grid, &search, &alive_sorted, m, None)
                .unwrap();
            assert!(keep.iter().zip(&alive).all(|(k, a)| *a || !*k), "dead kept");
            let got: Vec<usize> = keep
                .iter()
                .zip(&alive)
                .filter(|(_, a)| **a)
                .enumerate()
                .filter(|(_, (k, _))| **k)
                .map(|(j, _)| j)
                .collect();
            assert_eq!(got, reference(&alive_pts, r, m), "r {r} m {m}");
            assert_eq!(keep[919], m < 6, "the clump, r {r} m {m}");
        }
    }

    #[test]
    fn open3d_crafted_clusters_and_strict_radius() {
        // Open3D keeps a cluster of 5 coincident points with nb_points = 4, not one of 4.
        let five = vec![[0.0; 3]; 5];
        assert_eq!(radius_outlier_removal(&five, 0.01, 4).unwrap().len(), 5);
        assert!(
            radius_outlier_removal(&five[..4], 0.01, 4)
                .unwrap()
                .is_empty()
        );
        // A neighbour exactly at the radius does not count.
        let pair = [[0.0; 3], [0.5, 0.0, 0.0]];
        assert!(radius_outlier_removal(&pair, 0.5, 1).unwrap().is_empty());
        assert_eq!(
            radius_outlier_removal(&pair, 0.5000001, 1).unwrap(),
            vec![0, 1]
        );
    }

    #[test]
    fn invalid_parameters() {
        assert!(radius_outlier_removal(&[[0.0; 3]], 0.0, 1).is_err());
        assert!(radius_outlier_removal(&[[0.0; 3]], -1.0, 1).is_err());
        assert!(radius_outlier_removal(&[[0.0; 3]], 0.1, 0).is_err());
        assert!(radius_outlier_removal(&[], 0.1, 2).unwrap().is_empty());
    }
}
