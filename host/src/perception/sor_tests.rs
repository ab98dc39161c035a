//! Tests of `sor` (kept apart so that the module file holds the code alone).

use super::*;
use crate::perception::grid::dist2;

/// [`keep_by_bounded_threshold`] as an option (`None`: undecided).
fn bounded(means: &[MeanDistance], ratio: f64) -> Option<Vec<usize>> {
    let mut kept = vec![usize::MAX; 3];
    keep_by_bounded_threshold(means, ratio, &mut kept).then_some(kept)
}

/// [`keep_by_threshold`] into a new vector.
fn plain_rule(avg: &[f64], ratio: f64) -> Vec<usize> {
    let mut kept = vec![usize::MAX; 3];
    keep_by_threshold(avg, ratio, &mut kept);
    kept
}

/// Direct transcription of the semantics with brute-force neighbours.
fn reference(points: &[Point3], k: usize, ratio: f64) -> Vec<usize> {
    let avg: Vec<f64> = points
        .iter()
        .map(|q| {
            let mut d: Vec<f64> = points.iter().map(|p| dist2(*q, *p)).collect();
            d.sort_by(f64::total_cmp);
            let kk = k.min(d.len());
            let mut s = 0.0;
            for v in &d[..kk] {
                s += v.sqrt();
            }
            s / kk as f64
        })
        .collect();
    plain_rule(&avg, ratio)
}

#[test]
fn matches_brute_force_reference() {
    let mut r = crate::rng::Rng::seed_from_u64(2);
    let mut pts: Vec<Point3> = (0..800)
        .map(|_| [r.normal() * 0.02, r.normal() * 0.02, r.normal() * 0.002])
        .collect();
    for _ in 0..15 {
        pts.push([r.next_f64() - 0.5, r.next_f64() - 0.5, r.next_f64()]);
    }
    let got = statistical_outlier_removal(&pts, 20, 2.0).unwrap();
    assert_eq!(got, reference(&pts, 20, 2.0));
    assert!(got.len() < pts.len() && got.len() > 700);
}

#[test]
fn f32_path_matches_the_exact_semantics_on_many_clouds() {
    for seed in 0..12 {
        let mut r = crate::rng::Rng::seed_from_u64(100 + seed);
        let n = 300 + 150 * seed as usize;
        let mut pts: Vec<Point3> = (0..n)
            .map(|_| {
                [
                    r.normal() * 0.03,
                    r.normal() * 0.01,
                    r.normal() * 0.001 + 0.7,
                ]
            })
            .collect();
        for _ in 0..n / 40 {
            pts.push([r.next_f64() - 0.5, r.next_f64() - 0.5, r.next_f64()]);
        }
        pts.extend([pts[1]; 4]);
        let k = [5, 12, 20, 30][seed as usize % 4];
        let ratio = [0.5, 1.0, 2.0][seed as usize % 3];
        let got = statistical_outlier_removal(&pts, k, ratio).unwrap();
        assert_eq!(
            got,
            reference(&pts, k, ratio),
            "seed {seed} k {k} ratio {ratio}"
        );
    }
}

#[test]
fn f32_path_matches_on_adversarial_clouds() {
    let mut r = crate::rng::Rng::seed_from_u64(77);
    let sheet = |r: &mut crate::rng::Rng, n: usize, o: Point3| -> Vec<Point3> {
        (0..n)
            .map(|_| {
                [
                    o[0] + r.next_f64() * 0.1,
                    o[1] + r.next_f64() * 0.1,
                    o[2] + 0.001 * r.normal(),
                ]
            })
            .collect()
    };
    // Far from the origin (f32 cannot hold the absolute coordinates).
    let far = sheet(&mut r, 1500, [1.0e4, -2.0e4, 3.0e3]);
    // An extreme outlier and a distant clump of exact duplicates.
    let mut wild = sheet(&mut r, 1500, [0.0; 3]);
    wild.push([1.0e7, 0.0, 0.0]);
    wild.extend([[0.5, 0.5, 0.5]; 30]);
    // Collinear points with equal spacing (ties everywhere) and a few off the line.
    let mut line: Vec<Point3> = (0..900).map(|i| [i as f64 * 1e-3, 0.0, 0.0]).collect();
    line.extend((0..9).map(|i| [0.3, 0.05 * i as f64, 0.01]));
    for (name, pts) in [("far", far), ("wild", wild), ("line", line)] {
        for (k, ratio) in [(20, 2.0), (7, 1.0), (30, 0.3)] {
            let got = statistical_outlier_removal(&pts, k, ratio).unwrap();
            assert_eq!(got, reference(&pts, k, ratio), "{name} k {k} ratio {ratio}");
        }
    }
}

#[test]
fn bounded_decision_defers_points_within_the_error_of_the_threshold() {
    let exact = |v: f64| MeanDistance { mean: v, err: 0.0 };
    let mut means: Vec<MeanDistance> = (1..=50).map(|i| exact(i as f64 * 1e-3)).collect();
    let t = threshold(means.iter().map(|m| m.mean), means.len(), 1.0);
    let all_exact = bounded(&means, 1.0).unwrap();
    let plain: Vec<f64> = means.iter().map(|m| m.mean).collect();
    assert_eq!(all_exact, plain_rule(&plain, 1.0));
    // A mean whose error bound reaches the threshold is undecided.
    let (j, gap) = means.iter().map(|m| (m.mean - t).abs()).enumerate().fold(
        (0, f64::INFINITY),
        |b, (i, g)| if g < b.1 { (i, g) } else { b },
    );
    means[j].err = 1.01 * gap;
    assert_eq!(bounded(&means, 1.0), None);
    // A tight bound decides every point, as the exact rule does.
    means[j].err = 0.5 * gap;
    assert_eq!(bounded(&means, 1.0).unwrap(), all_exact);
}

#[test]
fn duplicates_only_neighbourhood_is_removed_like_open3d() {
    // Three copies of one point far from the rest: with k = 3 their avg is 0.
    let mut pts: Vec<Point3> = (0..30).map(|i| [i as f64 * 0.01, 0.0, 0.0]).collect();
    pts.extend([[5.0, 5.0, 5.0]; 3]);
    let got = statistical_outlier_removal(&pts, 3, 10.0).unwrap();
    assert!(got.iter().all(|&i| i < 30));
}

#[test]
fn cells_snap_down_only_from_just_above_the_snapping_size() {
    let mut r = crate::rng::Rng::seed_from_u64(3);
    let pts: Vec<Point3> = (0..3000)
        .map(|_| [r.next_f64() * 0.2, r.next_f64() * 0.2, 0.001 * r.normal()])
        .collect();
    let want = reference(&pts, 20, 2.0);
    let mut f = StatisticalOutlierFilter::default();
    assert_eq!(f.run(&pts, 20, 2.0).unwrap(), want);
    let natural = f.grid().h;
    for (cell, snapped) in [
        (natural / 1.05, true),
        (natural / 1.2, false),
        (natural * 1.5, false),
    ] {
        f.snap_cells_to(Some(cell));
        assert_eq!(f.run(&pts, 20, 2.0).unwrap(), want, "cell {cell}");
        let expected = if snapped { cell } else { natural };
        assert_eq!(f.grid().h, expected, "cell {cell}");
    }
    f.snap_cells_to(None);
    f.run(&pts, 20, 2.0).unwrap();
    assert_eq!(f.grid().h, natural);
}

#[test]
fn tiny_and_invalid_inputs() {
    assert!(statistical_outlier_removal(&[], 5, 1.0).unwrap().is_empty());
    assert!(
        statistical_outlier_removal(&[[0.0; 3]], 5, 1.0)
            .unwrap()
            .is_empty()
    );
    assert!(statistical_outlier_removal(&[[0.0; 3]], 0, 1.0).is_err());
    assert!(statistical_outlier_removal(&[[0.0; 3]], 3, 0.0).is_err());
    assert!(statistical_outlier_removal(&[[0.0; 3]], 3, f64::NAN).is_err());
    assert_eq!(
        statistical_outlier_removal(&[[f64::NAN, 0.0, 0.0], [0.0; 3]], 3, 1.0),
        Err(FilterError::NonFinitePoint { index: 0 })
    );
    // More neighbours than points: every point's n nearest, without buffers of k.
    let pts: Vec<Point3> = (0..40)
        .map(|i| [f64::from(i % 7) * 0.01, f64::from(i / 7) * 0.013, 0.0])
        .collect();
    let all = statistical_outlier_removal(&pts, pts.len(), 0.5).unwrap();
    assert!(!all.is_empty() && all.len() < pts.len());
    for k in [41, 1 << 32, usize::MAX] {
        assert_eq!(statistical_outlier_removal(&pts, k, 0.5).unwrap(), all);
    }
}
