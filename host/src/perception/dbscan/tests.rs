//! Tests of `dbscan` (kept apart so that the module file holds the code alone).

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
