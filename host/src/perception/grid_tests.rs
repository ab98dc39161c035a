//! Tests of `grid` (kept apart so that the module file holds the code alone).

use super::*;

fn cloud() -> Vec<Point3> {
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

/// The bounds of the plain per-axis loop (strict compares in point order), as bits.
fn plain(pts: &[Point3]) -> ([u64; 3], [u64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in pts {
        for a in 0..3 {
            lo[a] = if p[a] < lo[a] { p[a] } else { lo[a] };
            hi[a] = if p[a] > hi[a] { p[a] } else { hi[a] };
        }
    }
    (lo.map(f64::to_bits), hi.map(f64::to_bits))
}

/// The lane-wise bounds against the plain loop, bit for bit (signed zeros included),
/// on clouds of every length modulo the four-point step, and the first non-finite
/// coordinate found on any axis.
#[test]
fn bounds_are_the_plain_minima_and_maxima_per_axis() {
    let mut r = crate::rng::Rng::seed_from_u64(21);
    // −0 before +0 in point order, but after it in lane order (points 1 and 4), on x's
    // minimum and, mirrored, y's maximum.
    let mut zeros: Vec<Point3> = (0..8).map(|i| [1.0 + i as f64, -1.0, 0.5]).collect();
    (zeros[1][0], zeros[4][0]) = (-0.0, 0.0);
    (zeros[2][1], zeros[4][1]) = (-0.0, 0.0);
    let (lo, hi) = bounds(&zeros).unwrap();
    assert_eq!((lo.map(f64::to_bits), hi.map(f64::to_bits)), plain(&zeros));
    assert!(lo[0].is_sign_negative() && hi[1].is_sign_negative());
    for n in 0..40 {
        let pts: Vec<Point3> = (0..n)
            .map(|_| std::array::from_fn(|a| (r.next_f64() - 0.5) * (a + 1) as f64))
            .collect();
        let (lo, hi) = bounds(&pts).unwrap();
        if n == 0 {
            assert_eq!((lo, hi), ([0.0; 3], [0.0; 3]));
            continue;
        }
        assert_eq!(
            (lo.map(f64::to_bits), hi.map(f64::to_bits)),
            plain(&pts),
            "n {n}"
        );
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (i, a) = (r.below(n as u64) as usize, r.below(3) as usize);
            let mut p = pts.clone();
            p[i][a] = bad;
            if i + 1 < n {
                p[n - 1][(a + 1) % 3] = f64::NAN;
            }
            assert!(
                matches!(bounds(&p), Err(FilterError::NonFinitePoint { index }) if index == i),
                "n {n}: point {i} axis {a} = {bad}"
            );
        }
    }
}

/// Coordinates up to the limit are accepted (with either sign); beyond it, where
/// squared distances overflow, the first such point is named.
#[test]
fn coordinates_beyond_the_limit_are_refused() {
    let mut pts: Vec<Point3> = (0..30).map(|i| [f64::from(i) * 0.01, 0.2, 0.3]).collect();
    pts[4][2] = -MAX_ABS_COORDINATE_M;
    pts[9][0] = MAX_ABS_COORDINATE_M;
    assert!(bounds(&pts).is_ok());
    pts[21][1] = -9.8e229;
    pts[25][0] = 1e200;
    assert_eq!(
        bounds(&pts),
        Err(FilterError::CoordinateOutOfRange {
            index: 21,
            value: -9.8e229,
            limit_m: MAX_ABS_COORDINATE_M
        })
    );
    // A non-finite coordinate is reported as such, wherever it is.
    pts[27][2] = f64::NAN;
    assert_eq!(bounds(&pts), Err(FilterError::NonFinitePoint { index: 27 }));
    let mut g = Grid::default();
    pts[27][2] = 0.0;
    assert!(matches!(
        g.build(&pts, 0.05),
        Err(FilterError::CoordinateOutOfRange { index: 21, .. })
    ));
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

#[test]
fn radix_sort_is_a_stable_sort_by_the_low_bits() {
    let mut r = crate::rng::Rng::seed_from_u64(5);
    let mut scratch = RadixScratch::default();
    let mut perm = Vec::new();
    // Packed (<= 32 bits, one to four passes) and wide keys; the high bits above
    // `bits` must be ignored, and small key ranges give many ties.
    for (bits, range_bits, n) in [
        (9, 9, 0),
        (9, 3, 1),
        (9, 3, 2),
        (12, 5, 3),
        (20, 4, 5),
        (27, 27, 4099),
        (1, 1, 50),
        (7, 3, 300),
        (21, 21, 5000),
        (23, 6, 4000),
        (32, 32, 2000),
        (45, 40, 3000),
        (64, 64, 1000),
    ] {
        let keys: Vec<u64> = (0..n)
            .map(|_| {
                let hi = (r.next_u64() >> 40) << 40;
                let lo = if range_bits == 64 {
                    r.next_u64()
                } else {
                    r.next_u64() & ((1u64 << range_bits) - 1)
                };
                if bits < 64 { lo | hi } else { lo }
            })
            .collect();
        radix_sort(&keys, bits, &mut perm, &mut scratch);
        let low = |k: u64| {
            if bits == 64 {
                k
            } else {
                k & ((1u64 << bits) - 1)
            }
        };
        let mut want: Vec<u32> = (0..n as u32).collect();
        want.sort_by_key(|&i| low(keys[i as usize]));
        assert_eq!(perm, want, "bits {bits}");
    }
}

#[test]
fn row_cells_match_a_scan_on_dense_and_sparse_rows() {
    let mut pts = cloud();
    // A sparse row: two points far apart along x (no x index for that row).
    pts.push([0.0, 0.5, 0.5]);
    pts.push([40.0, 0.5, 0.5]);
    // A diagonal line through 400 cells along y and z: too many rows for a dense table.
    let mut line = pts.clone();
    line.extend((0..300).map(|i| [0.07 * i as f64; 3]));
    for (pts, dense) in [(pts, true), (line, false)] {
        let mut g = Grid::default();
        g.build(&pts, 0.05).unwrap();
        assert_eq!(g.row_keys.is_empty(), dense, "which row table");
        assert!(
            g.row_vals
                .iter()
                .any(|v| v.x_index == NO_X_INDEX && v.begin < v.end)
        );
        check_row_cells(&g);
        // The far point's row, looked up anywhere along it.
        let far = g.cell_of([40.0, 0.5, 0.5]);
        assert!(g.row_cells(0, far[0] - 1, far[1], far[2]).is_some());
        assert_eq!(g.row_cells(1, far[0] - 1, far[1], far[2]), None);
        // Rows outside the grid, and empty rows inside it.
        assert_eq!(g.row_cells(0, 10, -1, 0), None);
        assert_eq!(g.row_cells(0, 10, 0, g.dims[2]), None);
        let empty = (0..g.dims[1])
            .flat_map(|y| (0..g.dims[2]).map(move |z| (y, z)))
            .find(|&(y, z)| !g.cells.iter().any(|c| c.c[1] == y && c.c[2] == z))
            .unwrap();
        assert_eq!(g.row_cells(0, g.dims[0], empty.0, empty.1), None);
    }
}

/// Random row look-ups of `g` against a scan of its cells.
fn check_row_cells(g: &Grid) {
    let mut r = crate::rng::Rng::seed_from_u64(9);
    for _ in 0..4000 {
        let c = g.cells[(r.next_u64() % g.cells.len() as u64) as usize].c;
        let (y, z) = (
            c[1] + (r.next_u64() % 3) as i64 - 1,
            c[2] + (r.next_u64() % 3) as i64 - 1,
        );
        let x0 = c[0] - (r.next_u64() % 5) as i64 - 2 + 2;
        let x1 = x0 + (r.next_u64() % 6) as i64;
        let want: Vec<usize> = (0..g.cells.len())
            .filter(|&i| {
                let cc = g.cells[i].c;
                cc[1] == y && cc[2] == z && cc[0] >= x0 && cc[0] <= x1
            })
            .collect();
        let got = g.row_cells(x0, x1, y, z);
        match want.first() {
            None => assert!(got.is_none(), "{x0} {x1} {y} {z}"),
            Some(&a) => assert_eq!(got, Some((a, want[want.len() - 1] + 1))),
        }
    }
}
