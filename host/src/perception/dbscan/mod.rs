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
mod tests;
