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
    keep: Vec<bool>,
    surely: Vec<bool>,
    near_removed: Vec<u32>,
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
        self.run_bounded(points, radius_m, min_points, None)
    }

    /// [`Self::run`], with the statistical filter's k-th distances deciding the points
    /// they can (see [`super::count_bounds`]); the result is the same.
    pub(crate) fn run_bounded(
        &mut self,
        points: &[Point3],
        radius_m: f64,
        min_points: usize,
        bounds: Option<&KthBounds<'_>>,
    ) -> Result<Vec<usize>, FilterError> {
        self.search = None;
        if min_points == 0 {
            return Err(FilterError::InvalidParameter {
                name: "ror min_points",
                reason: "must be at least 1".into(),
            });
        }
        let search = RadiusSearch::build(points, radius_m, "ror radius_m", &mut self.grid)?;
        // "More than min_points": at least min_points + 1 (none can have more than
        // usize::MAX neighbours, so the saturation keeps nothing, as it should).
        let need = min_points.saturating_add(1);
        match bounds {
            Some(b) => b.surely_at_least(
                &self.grid,
                &search,
                need,
                &mut self.near_removed,
                &mut self.surely,
            ),
            None => self.surely.clear(),
        }
        let g = &self.grid;
        self.keep.clear();
        self.keep.resize(points.len(), false);
        for cell in &g.cells {
            let (cs, ce) = (cell.start as usize, cell.end as usize);
            if search.cell_within && ce - cs >= need {
                for s in cs..ce {
                    self.keep[g.orig[s] as usize] = true;
                }
                continue;
            }
            for s in cs..ce {
                let surely = self.surely.get(s).copied().unwrap_or(false);
                if surely || search.has_at_least(g, s, cell, need, &[]) {
                    self.keep[g.orig[s] as usize] = true;
                }
            }
        }
        self.search = Some(search);
        Ok(self
            .keep
            .iter()
            .enumerate()
            .filter(|(_, k)| **k)
            .map(|(i, _)| i)
            .collect())
    }

    /// The grid and radius of the last successful run, and per sorted point of that grid
    /// whether it was kept (into `kept_sorted`): DBSCAN with the same radius on the kept
    /// points can label them on this grid.
    pub(crate) fn last_grid(&self, kept_sorted: &mut Vec<bool>) -> Option<(&Grid, &RadiusSearch)> {
        let search = self.search.as_ref()?;
        kept_sorted.clear();
        kept_sorted.extend(self.grid.orig.iter().map(|&o| self.keep[o as usize]));
        Some((&self.grid, search))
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
