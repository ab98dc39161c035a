//! Summary statistics of a point cloud (for `dexmulti cloud stats` and logs).

use super::Point3;
use super::error::FilterError;
use super::grid::Grid;
use super::knn::{Knn, knn_cell_size};

/// Summary of a cloud (metres).
#[derive(Debug, Clone, PartialEq)]
pub struct CloudStats {
    /// Number of points.
    pub points: usize,
    /// Points with a NaN or infinite coordinate (excluded from everything below).
    pub non_finite: usize,
    /// Axis-aligned bounds of the finite points.
    pub min: Point3,
    /// Axis-aligned bounds of the finite points.
    pub max: Point3,
    /// Mean of the finite points.
    pub centroid: Point3,
    /// Median distance from a point to its nearest other point (0 for fewer than 2 points);
    /// a natural scale for the radius filter and DBSCAN.
    pub median_spacing_m: f64,
}

impl CloudStats {
    /// Computes the summary.
    pub fn compute(points: &[Point3]) -> Result<Self, FilterError> {
        let finite: Vec<Point3> = points
            .iter()
            .copied()
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .collect();
        let n = finite.len();
        let (min, max) = super::bounds::bounds(&finite)?;
        let mut centroid = [0.0; 3];
        for p in &finite {
            for a in 0..3 {
                centroid[a] += p[a];
            }
        }
        if n > 0 {
            centroid = centroid.map(|v| v / n as f64);
        }
        let mut spacing = Vec::with_capacity(n);
        if n >= 2 {
            let mut probe = Grid::default();
            let mut grid = Grid::default();
            grid.build(&finite, knn_cell_size(&finite, 2, &mut probe))?;
            Knn::default().for_each(&grid, 2, |_, d2, _| {
                spacing.push(d2.iter().fold(0.0f64, |m, &v| m.max(v)).sqrt());
            });
        }
        spacing.sort_by(f64::total_cmp);
        Ok(Self {
            points: points.len(),
            non_finite: points.len() - n,
            min,
            max,
            centroid,
            median_spacing_m: spacing.get(spacing.len() / 2).copied().unwrap_or(0.0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_stats() {
        let mut pts: Vec<Point3> = (0..10).map(|i| [i as f64 * 0.01, 0.0, 1.0]).collect();
        pts.push([f64::NAN, 0.0, 0.0]);
        let s = CloudStats::compute(&pts).unwrap();
        assert_eq!(s.points, 11);
        assert_eq!(s.non_finite, 1);
        assert_eq!(s.min, [0.0, 0.0, 1.0]);
        assert!((s.max[0] - 0.09).abs() < 1e-12);
        assert!((s.centroid[0] - 0.045).abs() < 1e-12);
        assert!((s.median_spacing_m - 0.01).abs() < 1e-9);
        let e = CloudStats::compute(&[]).unwrap();
        assert_eq!((e.points, e.median_spacing_m), (0, 0.0));
    }
}
