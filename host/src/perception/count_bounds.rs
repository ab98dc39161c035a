//! Lower bounds of neighbour counts for the pipeline's radius filter and DBSCAN, from the
//! statistical filter's k-th distances.
//!
//! Inside the pipeline both later stages ask, for each point of their input, "are there at
//! least `need` points of my input strictly within r (`dist2 < r²`, itself included)?". The
//! statistical filter has already found, for every point of *its* input, an upper bound `b`
//! of the distance to its k-th nearest (itself among the k). When `b` is below r, those k
//! points all lie within r, so at least `k − m` points of the stage's input do, where `m`
//! counts the points the earlier stages removed that lie within r. Removed points are few
//! (outliers, a few dozen of 8192), so `m` is found by one radius search around each of
//! them on the stage's grid (a grid of the stage's input, or one that also holds the
//! removed points as dead ones: each then counts once more, against itself, which only
//! weakens its own bound, never read). A point whose bound reaches `need` is decided without a
//! search; every other point is counted exactly as in the standalone stage, so the results
//! are the standalone stages' (which the tests check).
//!
//! Rounding. `b` bounds the exact (real) k-th distance from above for f32 answers; for
//! exact answers it is the root of the computed k-th squared distance, which may lie a
//! few units in the last place below the exact one. The stages compare the *computed*
//! `dist2` with r², which exceeds the exact squared distance by at most about 6·2⁻⁵³
//! relatively. So the k points are surely within r when `b² (1 + 10⁻⁹) < r²`: the margin
//! is far above both.

use super::Point3;
use super::grid::Grid;
use super::radius::RadiusSearch;

/// Relative margin of `b²` against r² (see the module docs): far above rounding.
const MARGIN: f64 = 1e-9;

/// What the statistical filter knows about the input of a later stage.
#[derive(Debug, Clone, Copy)]
pub(crate) struct KthBounds<'a> {
    /// The k of the bounds: `min(neighbours, points in the statistical filter's input)`.
    pub k: usize,
    /// Per point of the stage's grid (by its original index): an upper bound of the
    /// distance (metres) to its k-th nearest in the statistical filter's input (itself
    /// included); infinite if unknown.
    pub kth_m: &'a [f64],
    /// The statistical filter's input points that are not in the stage's input (on a
    /// grid that holds them too, they are its dead points).
    pub removed: &'a [Point3],
}

impl KthBounds<'_> {
    /// Sets `surely[s]` (by sorted position in `grid`, the stage's grid over its input) to
    /// whether the point surely has at least `need` neighbours within the radius of
    /// `search`, itself included, among the grid's points. False means "not known".
    pub fn surely_at_least(
        &self,
        grid: &Grid,
        search: &RadiusSearch,
        need: usize,
        near_removed: &mut Vec<u32>,
        surely: &mut Vec<bool>,
    ) {
        let n = grid.len();
        surely.clear();
        surely.resize(n, false);
        if self.k < need || self.kth_m.len() != n {
            return;
        }
        near_removed.clear();
        near_removed.resize(n, 0);
        for &q in self.removed {
            search.for_each_within(grid, q, grid.cell_of(q), |t| near_removed[t] += 1);
        }
        let limit = search.r2 / (1.0 + MARGIN);
        for s in 0..n {
            let b = self.kth_m[grid.orig[s] as usize];
            let known = self.k.saturating_sub(near_removed[s] as usize);
            surely[s] = b * b < limit && known >= need;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::grid::dist2;

    /// k-th distances by brute force (exact), as the statistical filter finds them.
    fn kth(points: &[Point3], k: usize) -> Vec<f64> {
        points
            .iter()
            .map(|q| {
                let mut d: Vec<f64> = points.iter().map(|p| dist2(*q, *p)).collect();
                d.sort_by(f64::total_cmp);
                d[k - 1].sqrt()
            })
            .collect()
    }

    fn count_within(points: &[Point3], q: Point3, r: f64) -> usize {
        points.iter().filter(|p| dist2(q, **p) < r * r).count()
    }

    /// Every "surely" is true (never a wrong decision), and most dense points are decided,
    /// on a cloud whose removed points lie among the kept ones.
    #[test]
    fn surely_is_never_wrong_and_decides_dense_points() {
        let mut rng = crate::rng::Rng::seed_from_u64(5);
        let all: Vec<Point3> = (0..2000)
            .map(|_| {
                [
                    rng.normal() * 0.02,
                    rng.normal() * 0.02,
                    rng.normal() * 0.002,
                ]
            })
            .collect();
        let k = 20;
        let kth_all = kth(&all, k);
        // Every 7th point removed: many removed neighbours, weak bounds; every 97th: about
        // one removed point within 1 cm.
        for every in [7, 97] {
            let (mut kept, mut removed, mut kth_kept) = (Vec::new(), Vec::new(), Vec::new());
            for (i, p) in all.iter().enumerate() {
                if i % every == 3 {
                    removed.push(*p);
                } else {
                    kept.push(*p);
                    kth_kept.push(kth_all[i]);
                }
            }
            let bounds = KthBounds {
                k,
                kth_m: &kth_kept,
                removed: &removed,
            };
            let mut grid = Grid::default();
            let (mut near, mut surely) = (Vec::new(), Vec::new());
            for (r, need) in [(0.01, 17), (0.01, 10), (0.004, 5), (0.02, 20), (0.01, 21)] {
                let search = RadiusSearch::build(&kept, r, "r", &mut grid).unwrap();
                bounds.surely_at_least(&grid, &search, need, &mut near, &mut surely);
                let mut decided = 0;
                for s in 0..grid.len() {
                    if surely[s] {
                        decided += 1;
                        let q = kept[grid.orig[s] as usize];
                        assert!(count_within(&kept, q, r) >= need, "r {r} need {need}");
                    }
                }
                let msg = format!("every {every}, r {r}, need {need}: {decided} decided");
                if need > k {
                    assert_eq!(decided, 0, "{msg}");
                } else if every == 97 && r >= 0.01 && need <= 17 {
                    assert!(decided > grid.len() * 3 / 4, "{msg}");
                } else if every == 7 && r >= 0.01 && need == 17 {
                    assert!(decided < grid.len() / 10, "{msg}: removed points count");
                }
            }
        }
    }

    /// A removed point just inside the radius counts against the bound, one just outside
    /// does not; a bound at exactly the radius decides nothing (strict comparison).
    #[test]
    fn removed_neighbours_and_the_strict_radius() {
        let r = 0.01;
        let kept = [[0.0; 3]; 3];
        let mut grid = Grid::default();
        let search = RadiusSearch::build(&kept, r, "r", &mut grid).unwrap();
        let (mut near, mut surely) = (Vec::new(), Vec::new());
        let inside = [[0.0099, 0.0, 0.0]];
        let outside = [[0.0, 0.0101, 0.0], [0.0, 0.0, 0.01], [5.0, -3.0, 2.0]];
        let case = |kth: f64, removed: &[Point3], need: usize| {
            let kth_m = [kth; 3];
            let b = KthBounds {
                k: 4,
                kth_m: &kth_m,
                removed,
            };
            let (mut near, mut surely) = (near.clone(), surely.clone());
            b.surely_at_least(&grid, &search, need, &mut near, &mut surely);
            surely.iter().all(|&s| s)
        };
        assert!(case(0.0099, &outside, 4));
        assert!(case(0.0099, &inside, 3));
        assert!(!case(0.0099, &inside, 4));
        assert!(!case(0.01, &outside, 1));
        assert!(!case(f64::INFINITY, &outside, 1));
        let b = KthBounds {
            k: 4,
            kth_m: &[0.0; 2],
            removed: &[],
        };
        b.surely_at_least(&grid, &search, 1, &mut near, &mut surely);
        assert_eq!(
            surely,
            vec![false; 3],
            "bounds of another cloud decide nothing"
        );
    }
}
