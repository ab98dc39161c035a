//! Tests of `grid` (kept apart so that the module file holds the code alone).

use super::*;

pub(super) fn cloud() -> Vec<Point3> {
    let mut r = crate::rng::Rng::seed_from_u64(5);
    (0..500)
        .map(|_| [r.next_f64(), r.next_f64() * 0.5, r.next_f64() * 0.2 - 1.0])
        .collect()
}

#[test]
fn occupancy_pairs_count_the_built_cells_and_leave_the_grid_empty() {
    let mut pts = cloud();
    pts.extend([[0.5, 0.25, -0.9]; 7]);
    let (mut built, mut probe) = (Grid::default(), Grid::default());
    for h in [0.01, 0.07, 0.3, 5.0] {
        built.build(&pts, h).unwrap();
        let want: f64 = built
            .cells
            .iter()
            .map(|c| f64::from(c.end - c.start) * f64::from(c.end - c.start - 1))
            .sum();
        assert_eq!(probe.occupancy_pairs(&pts, h).unwrap(), want, "h {h}");
        assert_eq!(probe.len(), 0);
        assert!(probe.cells.is_empty());
        assert_eq!(probe.row_span(0, 3, 0, 0), None);
    }
    assert!(probe.occupancy_pairs(&[[f64::NAN, 0.0, 0.0]], 0.1).is_err());
    assert!(probe.occupancy_pairs(&pts, 0.0).is_err());
}

#[test]
fn every_point_lands_once_in_its_cell_sorted_by_cell() {
    let pts = cloud();
    let mut g = Grid::default();
    g.build(&pts, 0.07).unwrap();
    assert_eq!(g.len(), pts.len());
    let mut seen = vec![false; pts.len()];
    for cell in &g.cells {
        let mut prev = None;
        for s in cell.start as usize..cell.end as usize {
            let o = g.orig[s] as usize;
            assert!(!seen[o]);
            seen[o] = true;
            assert_eq!(g.cell_of(pts[o]), cell.c);
            assert_eq!(g.point(s), pts[o]);
            let _ = prev.replace(o);
        }
    }
    assert!(seen.iter().all(|&s| s));
    for w in g.cells.windows(2) {
        let k = |c: [i64; 3]| (c[2], c[1], c[0]);
        assert!(k(w[0].c) < k(w[1].c));
    }
    // The radius grid: the same cells, each one's points in input order, no triples.
    let mut r = Grid::default();
    r.build_for_radius(&pts, 0.07).unwrap();
    assert!(r.pts.is_empty());
    assert_eq!(r.cells.len(), g.cells.len());
    for (rc, gc) in r.cells.iter().zip(&g.cells) {
        assert_eq!((rc.c, rc.start, rc.end), (gc.c, gc.start, gc.end));
        let orig = &r.orig[rc.start as usize..rc.end as usize];
        assert!(
            orig.windows(2).all(|w| w[0] < w[1]),
            "input order in a cell"
        );
        for (s, &o) in (rc.start as usize..).zip(orig) {
            assert_eq!(r.point(s), pts[o as usize]);
        }
    }
}

#[test]
fn row_span_covers_exactly_the_requested_cells() {
    let pts = cloud();
    let mut g = Grid::default();
    g.build(&pts, 0.05).unwrap();
    for cell in g.cells.iter().step_by(7) {
        let [x, y, z] = cell.c;
        let (s, e) = g.row_span(x - 1, x + 1, y, z).unwrap();
        let expect: usize = g
            .cells
            .iter()
            .filter(|c| c.c[1] == y && c.c[2] == z && (c.c[0] - x).abs() <= 1)
            .map(|c| (c.end - c.start) as usize)
            .sum();
        assert_eq!(e - s, expect);
    }
    assert!(g.row_span(0, 3, -1, 0).is_none());
}

#[test]
fn rejects_bad_input() {
    let mut g = Grid::default();
    assert!(matches!(
        g.build(&[[0.0, f64::NAN, 0.0]], 0.1),
        Err(FilterError::NonFinitePoint { index: 0 })
    ));
    assert!(g.build(&[[0.0; 3]], 0.0).is_err());
    assert!(g.build(&[[0.0; 3]], f64::NAN).is_err());
    g.build(&[], 0.1).unwrap();
    assert_eq!(g.len(), 0);
}

#[test]
fn huge_extent_falls_back_to_a_coarser_grid() {
    let pts = vec![[0.0; 3], [1e12, 0.0, 0.0], [1.0, 1.0, 1.0]];
    let mut g = Grid::default();
    g.build(&pts, 1e-3).unwrap();
    assert!(g.h > 1e-3);
    assert!(g.dims[0] as f64 <= MAX_CELLS_PER_AXIS);
    assert_eq!(g.len(), 3);
}

/// `floor_small` is `floor` on integers, halves and their neighbours, and the
/// sorted cells agree with `cell_of` for points on and next to cell boundaries.
#[test]
fn keys_floor_exactly_on_cell_boundaries() {
    for i in [
        0.0f64,
        1.0,
        2.0,
        3.0,
        17.0,
        1023.0,
        4_194_303.0,
        2f64.powi(40),
    ] {
        for v in [
            i,
            i + 0.5,
            i.next_up(),
            i.next_down(),
            (i + 1.0).next_down(),
        ] {
            if v >= 0.0 {
                assert_eq!(floor_small(v), v.floor() as u64, "{v:e}");
            }
        }
    }
    let h = 0.1;
    let mut pts = Vec::new();
    for i in 0..12 {
        let x = f64::from(i) * h;
        for v in [x, x.next_up(), x.next_down(), x + 0.25 * h, x + 0.75 * h] {
            pts.push([v, 0.37 * v, 0.5 - 0.2 * v]);
        }
    }
    pts.push([0.0, 0.0, 0.0]);
    let mut g = Grid::default();
    g.build(&pts, h).unwrap();
    for cell in &g.cells {
        for s in cell.start as usize..cell.end as usize {
            assert_eq!(g.cell_of(g.point(s)), cell.c, "point {:?}", g.point(s));
        }
    }
    // A flat cloud with a zero extent along z (every z offset is 0).
    let flat: Vec<Point3> = (0..50).map(|i| [f64::from(i) * 0.013, 0.2, 1.0]).collect();
    g.build(&flat, 0.05).unwrap();
    for cell in &g.cells {
        for s in cell.start as usize..cell.end as usize {
            assert_eq!(g.cell_of(g.point(s)), cell.c);
        }
    }
}
