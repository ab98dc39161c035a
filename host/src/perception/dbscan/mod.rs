//! DBSCAN with Open3D's exact labels (`PointCloud::ClusterDBSCAN`, Open3D 0.20).
//!
//! - Neighbours: `dist² < eps²` (**strict**), the point itself included.
//! - Core point: at least `min_points` neighbours, **itself included** (as scikit-learn's
//!   `min_samples`).
//! - Clusters are the connected components of core points (two cores are linked when they
//!   are neighbours), plus every non-core point that neighbours a core point (border).
//! - Labels: Open3D grows clusters in input order, starting each new cluster at the first
//!   unlabelled core point. Hence cluster `c` is the component whose lowest-index core point
//!   is the `c`-th smallest, and a border point reachable from several clusters takes the
//!   **lowest** of their labels. Everything else is noise, `-1`.
//!
//! The result is therefore order-independent and computed without a breadth-first search:
//! core flags by early-exit counting on the grid, components by union-find over the cells
//! (`components`: one linking pair per cell pair suffices, because a cell's cores are
//! already connected), and border labels as a minimum over core neighbours.

mod components;

use super::Point3;
use super::count_bounds::KthBounds;
use super::error::FilterError;
use super::grid::{Grid, dist2};
use super::radius::RadiusSearch;
use components::Components;

/// Reusable state of DBSCAN.
#[derive(Debug, Default, Clone)]
pub struct Dbscan {
    grid: Grid,
    work: Work,
}

/// Per-point buffers of one labelling.
#[derive(Debug, Default, Clone)]
struct Work {
    core: Vec<bool>,
    components: Components,
    surely: Vec<bool>,
    near_removed: Vec<u32>,
    /// Per component: its lowest original core index; the components by it; their labels.
    first: Vec<u32>,
    roots: Vec<(u32, usize)>,
    label_of: Vec<i32>,
    /// The last labelling, by original index.
    labels: Vec<i32>,
}

impl Dbscan {
    /// Labels per input point: cluster number from 0, or -1 for noise.
    pub fn run(
        &mut self,
        points: &[Point3],
        eps_m: f64,
        min_points: usize,
    ) -> Result<Vec<i32>, FilterError> {
        Ok(self.run_bounded(points, eps_m, min_points, None)?.to_vec())
    }

    /// [`Self::run`], with the statistical filter's k-th distances deciding the core
    /// points they can (see [`super::count_bounds`]); the labels are the same.
    pub(crate) fn run_bounded(
        &mut self,
        points: &[Point3],
        eps_m: f64,
        min_points: usize,
        bounds: Option<&KthBounds<'_>>,
    ) -> Result<&[i32], FilterError> {
        validate(min_points)?;
        let search = RadiusSearch::build(points, eps_m, "dbscan eps_m", &mut self.grid)?;
        Ok(self
            .work
            .labels(&self.grid, &search, &[], min_points, bounds))
    }

    /// Labels of the points of `grid` (a radius grid for `eps`, `search`) with
    /// `alive[sorted]` (empty: all), by the grid's original index; the others get -1. The
    /// same labels as [`Self::run`] on the alive points alone, in their order.
    pub(crate) fn run_on_grid(
        &mut self,
        grid: &Grid,
        search: &RadiusSearch,
        alive: &[bool],
        min_points: usize,
        bounds: Option<&KthBounds<'_>>,
    ) -> Result<&[i32], FilterError> {
        validate(min_points)?;
        Ok(self.work.labels(grid, search, alive, min_points, bounds))
    }
}

fn validate(min_points: usize) -> Result<(), FilterError> {
    if min_points == 0 {
        return Err(FilterError::InvalidParameter {
            name: "dbscan min_points",
            reason: "must be at least 1".into(),
        });
    }
    Ok(())
}

impl Work {
    /// See [`Dbscan::run_on_grid`].
    fn labels(
        &mut self,
        g: &Grid,
        search: &RadiusSearch,
        alive: &[bool],
        min_points: usize,
        bounds: Option<&KthBounds<'_>>,
    ) -> &[i32] {
        match bounds {
            Some(b) => b.surely_at_least(
                g,
                search,
                min_points,
                &mut self.near_removed,
                &mut self.surely,
            ),
            None => self.surely.clear(),
        }
        let live = |s: usize| alive.is_empty() || alive[s];
        let n = g.len();
        self.core.clear();
        self.core.resize(n, false);
        // Through slices: stores through the vectors reloaded their pointers and lengths.
        let (core, surely) = (self.core.as_mut_slice(), self.surely.as_slice());
        for cell in &g.cells {
            let (cs, ce) = (cell.start as usize, cell.end as usize);
            if search.cell_within {
                let m = if alive.is_empty() {
                    ce - cs
                } else {
                    alive[cs..ce].iter().filter(|&&a| a).count()
                };
                if m >= min_points {
                    for s in cs..ce {
                        core[s] = live(s);
                    }
                    continue;
                }
            }
            for s in (cs..ce).filter(|&s| live(s)) {
                core[s] = surely.get(s).copied().unwrap_or(false)
                    || search.has_at_least(g, s, cell, min_points, alive);
            }
        }

        self.components.find(g, &self.core, search);
        let (core, comp) = (&self.core, self.components.of_points());
        let ids = self.components.id_bound();

        // Cluster numbers: components ordered by their lowest original core index.
        let first = &mut self.first;
        first.clear();
        first.resize(ids, u32::MAX);
        for s in 0..n {
            if core[s] {
                let c = comp[s] as usize;
                first[c] = first[c].min(g.orig[s]);
            }
        }
        let roots = &mut self.roots;
        roots.clear();
        roots.extend(
            (0..ids)
                .filter(|&c| first[c] != u32::MAX)
                .map(|c| (first[c], c)),
        );
        roots.sort_unstable();
        let label_of = &mut self.label_of;
        label_of.clear();
        label_of.resize(ids, -1);
        for (l, &(_, c)) in roots.iter().enumerate() {
            label_of[c] = l as i32;
        }

        self.labels.clear();
        self.labels.resize(n, -1);
        let labels = self.labels.as_mut_slice();
        for cell in &g.cells {
            for s in (cell.start as usize..cell.end as usize).filter(|&s| live(s)) {
                let label = if core[s] {
                    label_of[comp[s] as usize]
                } else {
                    let mut best = i32::MAX;
                    search.for_each_neighbour(g, s, cell, |t| {
                        if core[t] {
                            best = best.min(label_of[comp[t] as usize]);
                        }
                    });
                    if best == i32::MAX { -1 } else { best }
                };
                labels[g.orig[s] as usize] = label;
            }
        }
        &self.labels
    }
}

/// One-shot DBSCAN; see the module docs for the exact labels.
pub fn dbscan(points: &[Point3], eps_m: f64, min_points: usize) -> Result<Vec<i32>, FilterError> {
    Dbscan::default().run(points, eps_m, min_points)
}

/// The label of the largest cluster (ties: the lowest label), or `None` if all is noise.
pub fn largest_cluster(labels: &[i32]) -> Option<i32> {
    let max = labels.iter().copied().max()?;
    if max < 0 {
        return None;
    }
    let mut counts = vec![0usize; max as usize + 1];
    for &l in labels {
        if l >= 0 {
            counts[l as usize] += 1;
        }
    }
    let mut best = 0;
    for (l, &c) in counts.iter().enumerate() {
        if c > counts[best] {
            best = l;
        }
    }
    Some(best as i32)
}

/// The label of the cluster whose centroid is nearest to `target` (ties: the lowest label),
/// or `None` if all is noise.
pub fn nearest_cluster(points: &[Point3], labels: &[i32], target: Point3) -> Option<i32> {
    let max = labels.iter().copied().max()?;
    if max < 0 {
        return None;
    }
    let mut sums = vec![([0.0f64; 3], 0usize); max as usize + 1];
    for (p, &l) in points.iter().zip(labels) {
        if l >= 0 {
            let e = &mut sums[l as usize];
            for k in 0..3 {
                e.0[k] += p[k];
            }
            e.1 += 1;
        }
    }
    let mut best: Option<(f64, i32)> = None;
    for (l, (s, c)) in sums.iter().enumerate() {
        if *c == 0 {
            continue;
        }
        let m = [s[0] / *c as f64, s[1] / *c as f64, s[2] / *c as f64];
        let d = dist2(m, target);
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, l as i32));
        }
    }
    best.map(|(_, l)| l)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Open3D's algorithm, transcribed (breadth-first growth in input order).
    fn reference(points: &[Point3], eps: f64, min_points: usize) -> Vec<i32> {
        let n = points.len();
        let nbs: Vec<Vec<usize>> = (0..n)
            .map(|i| {
                (0..n)
                    .filter(|&j| dist2(points[i], points[j]) < eps * eps)
                    .collect()
            })
            .collect();
        let mut labels = vec![-2i32; n];
        let mut cluster = 0;
        for i in 0..n {
            if labels[i] != -2 {
                continue;
            }
            if nbs[i].len() < min_points {
                labels[i] = -1;
                continue;
            }
            let mut next: std::collections::BTreeSet<usize> = nbs[i].iter().copied().collect();
            let mut visited = std::collections::BTreeSet::from([i]);
            labels[i] = cluster;
            while let Some(nb) = next.pop_first() {
                visited.insert(nb);
                if labels[nb] == -1 {
                    labels[nb] = cluster;
                }
                if labels[nb] != -2 {
                    continue;
                }
                labels[nb] = cluster;
                if nbs[nb].len() >= min_points {
                    for &q in &nbs[nb] {
                        if !visited.contains(&q) {
                            next.insert(q);
                        }
                    }
                }
            }
            cluster += 1;
        }
        labels
    }

    #[test]
    fn matches_open3d_growth_on_blobs_bridges_and_noise() {
        let mut r = crate::rng::Rng::seed_from_u64(21);
        let mut pts = Vec::new();
        for c in [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.08, 0.02]] {
            for _ in 0..300 {
                pts.push([
                    c[0] + r.normal() * 0.006,
                    c[1] + r.normal() * 0.006,
                    c[2] + r.normal() * 0.006,
                ]);
            }
        }
        for _ in 0..200 {
            pts.push([
                r.next_f64() * 0.2 - 0.1,
                r.next_f64() * 0.2 - 0.05,
                r.next_f64() * 0.1,
            ]);
        }
        for (eps, m) in [(0.01, 10), (0.006, 4), (0.02, 30), (0.003, 1)] {
            let got = dbscan(&pts, eps, m).unwrap();
            assert_eq!(got, reference(&pts, eps, m), "eps {eps} min {m}");
        }
    }

    /// Clumps linked only across an empty cell (cells two apart): after the adjacent
    /// sweep they are separate components, and the farther sweep must join them, whether
    /// they are the largest component or not.
    #[test]
    fn clumps_linked_across_an_empty_cell() {
        let eps = 0.01;
        let h = eps / 3f64.sqrt();
        let clump = |x: f64, y: f64, n: usize, pts: &mut Vec<Point3>| {
            for i in 0..n {
                let f = i as f64 * 1e-5;
                pts.push([x + f, y + 0.5 * f, 0.3 * h + f]);
            }
        };
        let mut pts = vec![[0.0; 3]];
        // Two small clumps 0.9 eps apart in cells 0 and 2 along x: linked.
        clump(0.95 * h, 0.3 * h, 12, &mut pts);
        clump(0.95 * h + 0.9 * eps, 0.3 * h, 12, &mut pts);
        // Two clumps 1.1 eps apart across an empty cell: not linked.
        clump(0.95 * h, 6.0 * h, 12, &mut pts);
        clump(0.95 * h + 1.1 * eps, 6.0 * h, 12, &mut pts);
        // The largest component: two big clumps linked across an empty cell too.
        clump(0.95 * h, 12.0 * h, 40, &mut pts);
        clump(0.95 * h + 0.9 * eps, 12.0 * h, 30, &mut pts);
        for m in [1, 5, 12, 13] {
            let got = dbscan(&pts, eps, m).unwrap();
            assert_eq!(got, reference(&pts, eps, m), "min {m}");
        }
        let got = dbscan(&pts, eps, 5).unwrap();
        assert_eq!(got[1], got[13], "first pair linked");
        assert_ne!(got[25], got[37], "second pair apart");
        assert_eq!(got[49], got[89], "big pair linked");
    }

    /// A far outlier makes the grid coarser than asked (no cell shortcut): the components
    /// then come from unions of core neighbours, with the same labels.
    #[test]
    fn coarse_grid_without_the_cell_shortcut() {
        let mut r = crate::rng::Rng::seed_from_u64(4);
        let mut pts = Vec::new();
        for c in [[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.0, 0.05, 0.0]] {
            for _ in 0..150 {
                pts.push([
                    c[0] + r.normal() * 0.005,
                    c[1] + r.normal() * 0.005,
                    c[2] + r.normal() * 0.005,
                ]);
            }
        }
        pts.push([2.0e5, 0.0, 0.0]);
        let mut grid = Grid::default();
        let search = RadiusSearch::build(&pts, 0.01, "eps", &mut grid).unwrap();
        assert!(
            !search.cell_within,
            "the grid is coarser than the radius asks"
        );
        for m in [1, 6, 15] {
            assert_eq!(
                dbscan(&pts, 0.01, m).unwrap(),
                reference(&pts, 0.01, m),
                "min {m}"
            );
        }
    }

    /// Labelling on a grid over more points, with the others marked dead, equals DBSCAN
    /// on the alive points alone: dead points count for nothing (a cell with enough
    /// points only when the dead are counted is not all core), and get -1.
    #[test]
    fn alive_points_on_a_larger_grid() {
        let mut r = crate::rng::Rng::seed_from_u64(8);
        let mut pts = Vec::new();
        for c in [[0.0, 0.0, 0.0], [0.04, 0.0, 0.0], [0.0, 0.03, 0.01]] {
            for _ in 0..200 {
                pts.push([
                    c[0] + r.normal() * 0.004,
                    c[1] + r.normal() * 0.004,
                    c[2] + r.normal() * 0.004,
                ]);
            }
        }
        // A tight clump of 12 in one cell: 8 of them dead, so it is not a cluster.
        for i in 0..12 {
            pts.push([0.2 + 1e-5 * i as f64, 0.2, 0.2]);
        }
        let alive: Vec<bool> = (0..pts.len())
            .map(|i| if i >= 600 { i >= 608 } else { i % 3 != 1 })
            .collect();
        let alive_pts: Vec<Point3> = pts
            .iter()
            .zip(&alive)
            .filter(|(_, a)| **a)
            .map(|(p, _)| *p)
            .collect();
        let mut grid = Grid::default();
        let search = RadiusSearch::build(&pts, 0.01, "eps", &mut grid).unwrap();
        let alive_sorted: Vec<bool> = grid.orig.iter().map(|&o| alive[o as usize]).collect();
        for m in [4, 8, 10] {
            let mut db = Dbscan::default();
            let all = db
                .run_on_grid(&grid, &search, &alive_sorted, m, None)
                .unwrap();
            let got: Vec<i32> = all
                .iter()
                .zip(&alive)
                .filter(|(_, a)| **a)
                .map(|(l, _)| *l)
                .collect();
            assert_eq!(got, reference(&alive_pts, 0.01, m), "min {m}");
            assert!(all.iter().zip(&alive).all(|(l, a)| *a || *l == -1));
            // The clump's 4 alive points are a cluster for 4, noise for more.
            assert_eq!(all[611] >= 0, m <= 4, "min {m}");
        }
    }

    #[test]
    fn open3d_crafted_clusters() {
        let tiny = |n| vec![[0.0; 3]; n];
        assert_eq!(dbscan(&tiny(3), 0.01, 4).unwrap(), vec![-1; 3]);
        assert_eq!(dbscan(&tiny(4), 0.01, 4).unwrap(), vec![0; 4]);
        assert_eq!(dbscan(&tiny(5), 0.01, 4).unwrap(), vec![0; 5]);
        assert!(dbscan(&[], 0.01, 4).unwrap().is_empty());
        assert!(dbscan(&tiny(2), 0.0, 4).is_err());
        assert!(dbscan(&tiny(2), 0.1, 0).is_err());
    }

    #[test]
    fn cluster_selection() {
        let labels = [0, 1, 1, -1, 0, 2, 1];
        assert_eq!(largest_cluster(&labels), Some(1));
        assert_eq!(largest_cluster(&[0, 1, -1, 1, 0]), Some(0));
        assert_eq!(largest_cluster(&[-1, -1]), None);
        assert_eq!(largest_cluster(&[]), None);
        let pts = [[0.0; 3], [5.0, 0.0, 0.0], [5.0, 0.2, 0.0], [9.0; 3]];
        assert_eq!(
            nearest_cluster(&pts, &[0, 1, 1, -1], [4.0, 0.0, 0.0]),
            Some(1)
        );
        assert_eq!(
            nearest_cluster(&pts, &[0, 1, 1, -1], [0.5, 0.0, 0.0]),
            Some(0)
        );
        assert_eq!(nearest_cluster(&pts, &[-1; 4], [0.0; 3]), None);
    }
}
