//! Connected components of DBSCAN's core points on a radius grid.
//!
//! Two cores are linked when they are neighbours (`dist2 < r²`). With the cell shortcut
//! (cell diagonal below r) the cores of one cell are all linked, so the components are
//! found on the cells: a union-find over cell indices, where two cells are joined as soon
//! as one core pair between them is linked.
//!
//! Which cell pairs are tested, and why that is enough:
//! - First every cell and its 26 adjacent cells (each pair once), swept row by row: the
//!   four neighbouring rows ahead of a row are looked up once for the whole row and walked
//!   alongside it. On a surface this joins almost everything.
//! - Cells farther apart (up to the search reach) only matter between two different
//!   components, one of which is not the largest. So only the cells outside the largest
//!   component test their farther cells, in both directions: on an object cloud that is a
//!   few noise cells instead of every cell's (2·reach + 1)³ neighbourhood.
//!
//! Without the shortcut (a grid coarser than asked, for clouds of enormous extent) a
//! cell's cores need not be linked, and every core is unioned with its core neighbours.

use super::super::grid::{Grid, dist2};
use super::super::radius::RadiusSearch;

/// The neighbouring rows `(dy, dz)` ahead of a row in grid order ((z, y, x), x fastest).
const ROWS_AHEAD: [(i64, i64); 4] = [(1, 0), (-1, 1), (0, 1), (1, 1)];

/// Union-find and per-cell scratch, reused between runs.
#[derive(Debug, Default, Clone)]
pub(super) struct Components {
    /// Union-find parents: of cells with the shortcut, of sorted points without.
    parent: Vec<u32>,
    /// Per cell: whether it holds a core.
    has_core: Vec<bool>,
    /// Per sorted point: its component (meaningful for cores only).
    comp: Vec<u32>,
    /// Scratch of [`Self::largest`]: per root, its number of cells.
    cells_of_root: Vec<u32>,
    /// Scratch of [`Self::link_adjacent_dense`]: per cell of the padded grid, the index
    /// of the occupied cell there, or the number of cells (a sentinel) where empty.
    dense: Vec<u32>,
}

/// The 13 neighbours ahead of a cell in grid order ((z, y, x), x fastest): each
/// adjacent pair of cells once.
const AHEAD: [[i64; 3]; 13] = [
    [1, 0, 0],
    [-1, 1, 0],
    [0, 1, 0],
    [1, 1, 0],
    [-1, -1, 1],
    [0, -1, 1],
    [1, -1, 1],
    [-1, 0, 1],
    [0, 0, 1],
    [1, 0, 1],
    [-1, 1, 1],
    [0, 1, 1],
    [1, 1, 1],
];

/// Largest padded grid [`Components::link_adjacent_dense`] indexes, per occupied cell.
const DENSE_PER_CELL: usize = 16;

impl Components {
    /// Finds the components of the cores (`core[sorted]`) of `g`.
    pub fn find(&mut self, g: &Grid, core: &[bool], search: &RadiusSearch) {
        self.find_with(g, core, search, true);
    }

    /// [`Self::find`]; the adjacent cells are linked through the dense index when
    /// `allow_dense` and the grid is small enough, else row by row. Returns whether the
    /// dense index was used. (The components are the same either way, and so are their
    /// identifiers: a root is always the lowest cell index of its component.)
    fn find_with(
        &mut self,
        g: &Grid,
        core: &[bool],
        search: &RadiusSearch,
        allow_dense: bool,
    ) -> bool {
        let n = g.len();
        self.comp.clear();
        self.comp.resize(n, u32::MAX);
        self.parent.clear();
        if !search.cell_within {
            self.parent.extend(0..n as u32);
            for cell in &g.cells {
                for s in (cell.start as usize..cell.end as usize).filter(|&s| core[s]) {
                    search.for_each_neighbour(g, s, cell, |t| {
                        if core[t] {
                            union(&mut self.parent, s as u32, t as u32);
                        }
                    });
                }
            }
            for s in (0..n).filter(|&s| core[s]) {
                self.comp[s] = root(&mut self.parent, s as u32);
            }
            return false;
        }
        self.parent.extend(0..g.cells.len() as u32);
        self.has_core.clear();
        self.has_core.extend(
            g.cells
                .iter()
                .map(|c| core[c.start as usize..c.end as usize].contains(&true)),
        );
        let dense = allow_dense && self.link_adjacent_dense(g, core, search);
        if !dense {
            self.link_adjacent(g, core, search);
        }
        self.link_farther(g, core, search);
        for (ci, cell) in g.cells.iter().enumerate() {
            if self.has_core[ci] {
                let r = root(&mut self.parent, ci as u32);
                self.comp[cell.start as usize..cell.end as usize].fill(r);
            }
        }
        dense
    }

    /// Per sorted point, an identifier of its component (cores only), below
    /// [`Self::id_bound`].
    pub fn of_points(&self) -> &[u32] {
        &self.comp
    }

    /// A bound of the component identifiers of the last [`Self::find`]: the number of
    /// cells with the cell shortcut, else of points (an identifier is a root of the
    /// union-find). Tables by identifier need only this many entries.
    pub fn id_bound(&self) -> usize {
        self.parent.len()
    }

    /// Joins cells `a` and `b` if both hold cores, are not one component yet and a core
    /// pair between them is linked.
    #[inline(always)]
    fn try_link(&mut self, g: &Grid, core: &[bool], search: &RadiusSearch, a: usize, b: usize) {
        // Most pairs already share a parent (the cells are pointed straight at their
        // roots by `link_roots`): decided here, inline, without root walks.
        if self.has_core[a] && self.has_core[b] && self.parent[a] != self.parent[b] {
            self.link_roots(g, core, search, a, b);
        }
    }

    /// [`Self::try_link`] for two core cells (which need not have different parents any
    /// more), out of line.
    #[inline(never)]
    fn link_roots(&mut self, g: &Grid, core: &[bool], search: &RadiusSearch, a: usize, b: usize) {
        let parent = &mut self.parent;
        let (pa, pb) = (parent[a], parent[b]);
        let (ra, rb) = (root(parent, pa), root(parent, pb));
        let r = if ra != rb && cells_linked(g, core, search, a, b) {
            join(parent, ra, rb)
        } else if ra == rb {
            ra
        } else {
            parent[a] = ra;
            parent[b] = rb;
            return;
        };
        parent[a] = r;
        parent[b] = r;
    }

    /// Every cell with its adjacent cells ahead of it, through a dense index of the grid
    /// padded by one cell on every side (so that no neighbour falls outside): 13 loads a
    /// cell instead of row look-ups and walks whose varying lengths mispredict. Returns
    /// false, doing nothing, when the padded grid has more than [`DENSE_PER_CELL`]
    /// entries per occupied cell.
    fn link_adjacent_dense(&mut self, g: &Grid, core: &[bool], search: &RadiusSearch) -> bool {
        let cells = &g.cells;
        let [px, py, pz] = g.dims.map(|d| d.saturating_add(2));
        let total = px
            .checked_mul(py)
            .and_then(|v| v.checked_mul(pz))
            .and_then(|v| usize::try_from(v).ok());
        let Some(total) = total.filter(|&t| t <= DENSE_PER_CELL * cells.len().max(64)) else {
            return false;
        };
        let index = |c: [i64; 3]| (((c[2] + 1) * py + c[1] + 1) * px + c[0] + 1) as usize;
        let offsets = AHEAD.map(|[dx, dy, dz]| (dz * py + dy) * px + dx);
        // Empty places hold a sentinel cell past the last, without cores, so that the
        // tests below need no branch per neighbour (an occupied neighbour is about as
        // likely as an empty one on a surface: that branch mispredicted about every
        // other time).
        let empty = cells.len() as u32;
        let mut dense = std::mem::take(&mut self.dense);
        dense.clear();
        dense.resize(total, empty);
        for (i, cell) in cells.iter().enumerate() {
            dense[index(cell.c)] = i as u32;
        }
        self.has_core.push(false);
        self.parent.push(empty);
        for a in 0..cells.len() {
            if !self.has_core[a] {
                continue;
            }
            let at = index(cells[a].c) as i64;
            let pa = self.parent[a];
            // The neighbours that may need a link, compacted without branches: most
            // share `a`'s parent already, and usually none is left.
            let mut todo = [0u32; AHEAD.len()];
            let mut count = 0;
            for off in offsets {
                let b = dense[(at + off) as usize];
                todo[count] = b;
                let bi = b as usize;
                count += usize::from(self.has_core[bi] & (self.parent[bi] != pa));
            }
            for &b in &todo[..count] {
                self.link_roots(g, core, search, a, b as usize);
            }
        }
        self.has_core.pop();
        self.parent.pop();
        self.dense = dense;
        true
    }

    /// Every cell with its adjacent cells ahead of it, row by row.
    fn link_adjacent(&mut self, g: &Grid, core: &[bool], search: &RadiusSearch) {
        let cells = &g.cells;
        let mut i0 = 0;
        while i0 < cells.len() {
            let [x0, y, z] = cells[i0].c;
            let mut i1 = i0 + 1;
            while i1 < cells.len() && cells[i1].c[1] == y && cells[i1].c[2] == z {
                i1 += 1;
            }
            for a in i0..i1 - 1 {
                if cells[a + 1].c[0] == cells[a].c[0] + 1 {
                    self.try_link(g, core, search, a, a + 1);
                }
            }
            let x1 = cells[i1 - 1].c[0];
            for (dy, dz) in ROWS_AHEAD {
                let Some((b0, b1)) = g.row_cells(x0 - 1, x1 + 1, y + dy, z + dz) else {
                    continue;
                };
                // Both rows ascend in x: the first candidate only moves forward.
                let mut first = b0;
                for a in i0..i1 {
                    let ax = cells[a].c[0];
                    while first < b1 && cells[first].c[0] < ax - 1 {
                        first += 1;
                    }
                    let mut b = first;
                    while b < b1 && cells[b].c[0] <= ax + 1 {
                        self.try_link(g, core, search, a, b);
                        b += 1;
                    }
                }
            }
            i0 = i1;
        }
    }

    /// The cells outside the largest component with their cells two or more apart, up
    /// to the reach, in both directions.
    fn link_farther(&mut self, g: &Grid, core: &[bool], search: &RadiusSearch) {
        let r = search.reach;
        if r < 2 {
            return;
        }
        // A cell of the largest component: its root, not a fixed root id, tells the
        // component (a lower-index fragment that joins it becomes the root).
        let Some(member) = self.largest() else {
            return;
        };
        for (ai, a) in g.cells.iter().enumerate() {
            if !self.has_core[ai] {
                continue;
            }
            if root(&mut self.parent, ai as u32) == root(&mut self.parent, member) {
                continue;
            }
            let c = a.c;
            for dz in -r..=r {
                for dy in -r..=r {
                    let Some((b0, b1)) = g.row_cells(c[0] - r, c[0] + r, c[1] + dy, c[2] + dz)
                    else {
                        continue;
                    };
                    for bi in b0..b1 {
                        let dx = g.cells[bi].c[0] - c[0];
                        if dx.abs().max(dy.abs()).max(dz.abs()) >= 2 {
                            self.try_link(g, core, search, ai, bi);
                        }
                    }
                }
            }
        }
    }

    /// The root of the component with the most cells (one of its cells), if any cell
    /// holds a core.
    fn largest(&mut self) -> Option<u32> {
        let cells_of_root = &mut self.cells_of_root;
        cells_of_root.clear();
        cells_of_root.resize(self.parent.len(), 0);
        let mut best: Option<(u32, u32)> = None;
        for ci in 0..self.parent.len() {
            if !self.has_core[ci] {
                continue;
            }
            let r = root(&mut self.parent, ci as u32);
            let n = &mut cells_of_root[r as usize];
            *n += 1;
            if best.is_none_or(|(m, _)| *n > m) {
                best = Some((*n, r));
            }
        }
        best.map(|(_, r)| r)
    }
}

/// Whether some core of cell `a` and some core of cell `b` are neighbours. Cores of `a`
/// farther from `b`'s box than the radius are skipped without distances.
fn cells_linked(g: &Grid, core: &[bool], search: &RadiusSearch, a: usize, b: usize) -> bool {
    let (ca, cb) = (g.cells[a], g.cells[b]);
    let lo: [f64; 3] = std::array::from_fn(|k| g.cell_lo(cb.c[k], k));
    let hi: [f64; 3] = std::array::from_fn(|k| g.cell_lo(cb.c[k] + 1, k));
    for s in ca.start as usize..ca.end as usize {
        if !core[s] {
            continue;
        }
        let p = g.point(s);
        // The box edges are rounded sums of the origin and cell multiples: the margin
        // covers that rounding at any coordinate size, as the radius search's does.
        let size = p[0].abs().max(p[1].abs()).max(p[2].abs());
        let margin = 1e-9 * g.h + 8.0 * f64::EPSILON * size;
        let mut lb = 0.0;
        for k in 0..3 {
            let gap = (lo[k] - p[k]).max(p[k] - hi[k]).max(0.0) - margin;
            if gap > 0.0 {
                lb += gap * gap;
            }
        }
        if lb >= search.r2 {
            continue;
        }
        for t in cb.start as usize..cb.end as usize {
            if core[t] && dist2(p, g.point(t)) < search.r2 {
                return true;
            }
        }
    }
    false
}

/// The root of `x`, halving the path on the way.
fn root(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let p = parent[x as usize];
        parent[x as usize] = parent[p as usize];
        x = p;
    }
    x
}

/// Joins two roots: the larger index goes under the smaller (deterministic), which is
/// the joined root.
fn join(parent: &mut [u32], ra: u32, rb: u32) -> u32 {
    let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
    parent[hi as usize] = lo;
    lo
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (root(parent, a), root(parent, b));
    if ra != rb {
        join(parent, ra, rb);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::Point3;

    /// Core flags by brute force, per sorted point of `g`.
    fn cores(g: &Grid, r: f64, min_points: usize) -> Vec<bool> {
        (0..g.len())
            .map(|s| {
                let p = g.point(s);
                (0..g.len())
                    .filter(|&t| dist2(p, g.point(t)) < r * r)
                    .count()
                    >= min_points
            })
            .collect()
    }

    /// The dense index and the row walk link the same adjacent cells: the same
    /// components with the same identifiers, on a noisy shell with stray points and on
    /// clumps linked only across an empty cell, for several densities.
    #[test]
    fn dense_index_and_row_walk_give_the_same_components() {
        let mut r = crate::rng::Rng::seed_from_u64(17);
        let r_eps = 0.01;
        let h = r_eps / 3f64.sqrt();
        let mut clouds: Vec<Vec<Point3>> = Vec::new();
        for (n, noise) in [(3000, 0.001), (800, 0.003), (200, 0.0)] {
            let mut pts: Vec<Point3> = (0..n)
                .map(|_| {
                    let v = [r.normal(), r.normal(), r.normal()];
                    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    let rad = 0.03 + r.normal() * noise;
                    v.map(|c| c / len * rad)
                })
                .collect();
            pts.extend((0..n / 20).map(|_| [0.0; 3].map(|_| r.next_f64() * 0.08 - 0.04)));
            clouds.push(pts);
        }
        let mut clumps = Vec::new();
        for (x, y, m) in [
            (0.95, 0.3, 12),
            (0.95 + 0.9 * 3f64.sqrt(), 0.3, 12),
            (0.95, 6.0, 40),
        ] {
            for i in 0..m {
                let f = i as f64 * 1e-5;
                clumps.push([x * h + f, y * h + 0.5 * f, 0.3 * h + f]);
            }
        }
        clouds.push(clumps);
        let mut joined = 0;
        for (ci, pts) in clouds.iter().enumerate() {
            let mut g = Grid::default();
            let search = RadiusSearch::build(pts, r_eps, "eps", &mut g).unwrap();
            assert!(search.cell_within);
            for min_points in [1, 4, 10] {
                let core = cores(&g, r_eps, min_points);
                let (mut dense, mut rows) = (Components::default(), Components::default());
                assert!(
                    dense.find_with(&g, &core, &search, true),
                    "cloud {ci}: the dense index is used"
                );
                assert!(!rows.find_with(&g, &core, &search, false));
                assert_eq!(
                    dense.of_points(),
                    rows.of_points(),
                    "cloud {ci}, min_points {min_points}"
                );
                // The adjacent links alone (before the farther sweep repairs some).
                let adjacent =
                    |c: &mut Components, use_dense: bool| -> Vec<u32> {
                        c.parent.clear();
                        c.parent.extend(0..g.cells.len() as u32);
                        c.has_core.clear();
                        c.has_core.extend(g.cells.iter().map(|cell| {
                            core[cell.start as usize..cell.end as usize].contains(&true)
                        }));
                        if use_dense {
                            assert!(c.link_adjacent_dense(&g, &core, &search));
                        } else {
                            c.link_adjacent(&g, &core, &search);
                        }
                        (0..g.cells.len() as u32)
                            .map(|i| root(&mut c.parent, i))
                            .collect()
                    };
                let by_dense = adjacent(&mut dense, true);
                let by_rows = adjacent(&mut rows, false);
                assert_eq!(by_dense, by_rows, "adjacent links, cloud {ci}");
                joined += by_rows
                    .iter()
                    .enumerate()
                    .filter(|&(i, &r)| r != i as u32)
                    .count();
            }
        }
        assert!(joined > 1000, "the clouds join many cells ({joined})");
    }
}
