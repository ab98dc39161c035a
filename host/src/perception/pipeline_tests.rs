//! Tests of `pipeline` (kept apart so that the module file holds the code alone).

use super::*;
use crate::perception::crop::{crop_indices, random_subset};
use crate::perception::radius::RadiusSearch;

fn noisy_box(seed: u64) -> Vec<Point3> {
    let mut r = crate::rng::Rng::seed_from_u64(seed);
    let mut pts = Vec::new();
    // 6000 points on the faces of a 6 cm cube at (0.5, 0, 0.03), 2 mm noise
    for _ in 0..6000 {
        let f = r.below(6) as usize;
        let (u, v) = (r.next_f64() * 0.06 - 0.03, r.next_f64() * 0.06 - 0.03);
        let s = if f.is_multiple_of(2) { 0.03 } else { -0.03 };
        let mut p = match f / 2 {
            0 => [s, u, v],
            1 => [u, s, v],
            _ => [u, v, s],
        };
        p[0] += 0.5;
        p[2] += 0.03;
        for c in &mut p {
            *c += r.normal() * 0.002;
        }
        pts.push(p);
    }
    for _ in 0..200 {
        pts.push([r.next_f64(), r.next_f64() - 0.5, r.next_f64() * 0.5]);
    }
    pts
}

/// `n` points on the faces of a cube of half side `half` (metres) at (0.5, 0, 0.05),
/// 0.5 mm noise, and 100 outliers in the workspace.
fn cube_cloud(seed: u64, n: usize, half: f64) -> Vec<Point3> {
    let mut r = crate::rng::Rng::seed_from_u64(seed);
    let mut pts: Vec<Point3> = (0..n)
        .map(|_| {
            let f = r.below(6) as usize;
            let (u, v) = (
                half * (2.0 * r.next_f64() - 1.0),
                half * (2.0 * r.next_f64() - 1.0),
            );
            let s = if f.is_multiple_of(2) { half } else { -half };
            let p = match f / 2 {
                0 => [s, u, v],
                1 => [u, s, v],
                _ => [u, v, s],
            };
            [
                0.5 + p[0] + 0.0005 * r.normal(),
                p[1] + 0.0005 * r.normal(),
                0.05 + p[2] + 0.0005 * r.normal(),
            ]
        })
        .collect();
    pts.extend((0..100).map(|_| {
        [
            0.3 + 0.4 * r.next_f64(),
            0.4 * r.next_f64() - 0.2,
            0.3 * r.next_f64(),
        ]
    }));
    pts
}

/// One pipeline fed frames of different sizes, on both radius-stage paths, with a
/// frame returned whole and a failing one in between, gives every frame exactly what
/// a fresh pipeline gives it: no reused buffer carries anything into the next frame.
#[test]
fn reused_buffers_never_leak_between_frames() {
    let cfg = PerceptionConfig::default();
    let dense = cube_cloud(5, 30_000, 0.02);
    let sparse = cube_cloud(6, 12_000, 0.045);
    let mut blob = crate::rng::Rng::seed_from_u64(7);
    let small: Vec<Point3> = (0..300)
        .map(|_| {
            [
                0.5 + 0.004 * blob.normal(),
                0.004 * blob.normal(),
                0.05 + 0.004 * blob.normal(),
            ]
        })
        .collect();
    let outside = vec![[5.0, 0.0, 0.0]; 50];
    let on_sor_grid = |p: &DenoisePipeline| {
        let (h, cell) = (p.sor.grid().h, cell_size(cfg.ror.radius_m));
        h <= cell && h >= SOR_GRID_MIN_CELL * cell
    };
    let mut reused = DenoisePipeline::new(&cfg).unwrap();
    let frames = [
        &dense, &sparse, &small, &outside, &sparse, &dense, &small, &dense,
    ];
    for (i, frame) in frames.iter().enumerate() {
        let fresh = DenoisePipeline::new(&cfg).unwrap().run(frame, None);
        let got = reused.run(frame, None);
        match (&got, &fresh) {
            (Ok(a), Ok(b)) => {
                assert_eq!(a.points, b.points, "frame {i}");
                assert_eq!(a.report.points_after, b.report.points_after, "frame {i}");
            }
            (Err(a), Err(b)) => assert_eq!(a, b, "frame {i}"),
            _ => panic!(
                "frame {i}: {:?} against a fresh pipeline's {:?}",
                got.is_ok(),
                fresh.is_ok()
            ),
        }
        if std::ptr::eq(*frame, &dense) {
            assert!(
                on_sor_grid(&reused),
                "the dense cube runs on the statistical grid"
            );
            assert_eq!(got.unwrap().points.len(), 512);
        } else if std::ptr::eq(*frame, &sparse) {
            assert!(
                !on_sor_grid(&reused),
                "the sparse cube builds a radius grid"
            );
            assert_eq!(got.unwrap().points.len(), 512);
        } else if std::ptr::eq(*frame, &small) {
            let n = got.unwrap().points.len();
            assert!(n > 0 && n < 512, "{n} points, returned whole");
        } else {
            assert_eq!(got.unwrap_err(), FilterError::Empty { stage: "crop" });
        }
    }
}

#[test]
fn denoises_to_512_surface_points_deterministically() {
    let pts = noisy_box(1);
    let cfg = PerceptionConfig::default();
    let mut p = DenoisePipeline::new(&cfg).unwrap();
    let wall = Instant::now();
    let a = p.run(&pts, None).unwrap();
    // The stages are consecutive intervals of the run: their times add up to no more
    // than its wall time (a stage timed from an earlier start would not).
    let staged: Duration = a.report.time.iter().sum();
    assert!(staged <= wall.elapsed(), "{:?}", a.report.time);
    assert_eq!(a.points.len(), 512);
    for q in &a.points {
        assert!((q[0] - 0.5).abs() < 0.04 && q[1].abs() < 0.04 && (q[2] - 0.03).abs() < 0.04);
    }
    let b = DenoisePipeline::new(&cfg).unwrap().run(&pts, None).unwrap();
    assert_eq!(a.points, b.points);
    assert!(a.report.points_after[0] < pts.len());
    assert_eq!(a.report.points_after[1], a.report.points_after[0].min(8192));
}

#[test]
fn small_or_empty_results() {
    let cfg = PerceptionConfig::default();
    let mut p = DenoisePipeline::new(&cfg).unwrap();
    assert_eq!(
        p.run(&[[10.0, 0.0, 0.0]], None).unwrap_err(),
        FilterError::Empty { stage: "crop" }
    );
    // A dense 200-point blob: fewer than 512 points survive, all returned.
    let mut r = crate::rng::Rng::seed_from_u64(3);
    let blob: Vec<Point3> = (0..200)
        .map(|_| {
            [
                0.5 + r.normal() * 0.003,
                r.normal() * 0.003,
                0.1 + r.normal() * 0.003,
            ]
        })
        .collect();
    let out = p.run(&blob, None).unwrap();
    assert!(out.points.len() <= 200 && out.points.len() > 150);
}

/// The standalone stages after the downsample, composed as the pipeline runs them.
fn standalone(ds: &[Point3], cfg: &PerceptionConfig) -> Result<Vec<Point3>, FilterError> {
    use crate::perception::{
        dbscan::dbscan, ror::radius_outlier_removal, sor::statistical_outlier_removal,
    };
    let (s, r, d) = (cfg.sor, cfg.ror, cfg.dbscan);
    let sor = select(
        ds,
        &statistical_outlier_removal(ds, s.neighbors, s.std_ratio)?,
    );
    if sor.is_empty() {
        return Err(FilterError::Empty { stage: "sor" });
    }
    let ror = select(
        &sor,
        &radius_outlier_removal(&sor, r.radius_m, r.min_points)?,
    );
    if ror.is_empty() {
        return Err(FilterError::Empty { stage: "ror" });
    }
    let labels = dbscan(&ror, d.eps_m, d.min_points)?;
    let best = largest_cluster(&labels).ok_or(FilterError::Empty { stage: "dbscan" })?;
    let cluster: Vec<Point3> = ror
        .iter()
        .zip(&labels)
        .filter(|(_, l)| **l == best)
        .map(|(q, _)| *q)
        .collect();
    if cluster.len() <= cfg.fps.points {
        return Ok(cluster);
    }
    let mut idx = FarthestPointSampler::default().sample(&cluster, cfg.fps.points, 0)?;
    idx.sort_unstable();
    Ok(select(&cluster, &idx))
}

/// Thin and nearly coincident clouds have tiny kNN cells: the radius stages must not
/// run on that grid (its reach would be millions of cells), and the results are the
/// standalone stages'.
#[test]
fn thin_and_coincident_clouds_match_the_standalone_stages() {
    let line: Vec<Point3> = (0..10)
        .map(|i| [0.5 + i as f64 * 1e-6, 0.0, 0.03])
        .collect();
    let mut r = crate::rng::Rng::seed_from_u64(6);
    let patch: Vec<Point3> = (0..50)
        .map(|_| [0.5 + r.next_f64() * 0.002, r.next_f64() * 0.0015, 0.03])
        .collect();
    let blob: Vec<Point3> = (0..300)
        .map(|_| {
            [
                0.5 + r.normal() * 1e-4,
                r.normal() * 1e-4,
                0.03 + r.normal() * 1e-4,
            ]
        })
        .collect();
    let cfg = PerceptionConfig::default();
    for (name, cloud) in [("line", &line), ("patch", &patch), ("blob", &blob)] {
        let mut p = DenoisePipeline::new(&cfg).unwrap();
        let got = p
            .denoise_downsampled(cloud, None, StageReport::default())
            .map(|o| o.points);
        assert_eq!(got, standalone(cloud, &cfg), "{name}");
    }
}

/// The pipeline's counts decided by the statistical filter's k-th distances must give
/// the standalone stages' results, point for point.
#[test]
fn bounded_counts_agree_with_standalone_stages() {
    use crate::perception::{
        dbscan::dbscan, ror::radius_outlier_removal, sor::statistical_outlier_removal,
    };
    // Runs on a radius grid of their own, and on the statistical filter's grid.
    let mut paths = [0; 2];
    for seed in 0..4 {
        let mut pts = noisy_box(seed);
        // a second, sparser object and a thin bridge make several clusters and borders
        let mut r = crate::rng::Rng::seed_from_u64(seed + 100);
        for _ in 0..800 {
            pts.push([
                0.62 + r.normal() * 0.01,
                0.1 + r.normal() * 0.01,
                0.05 + r.normal() * 0.01,
            ]);
        }
        let mut cfg = PerceptionConfig::default();
        cfg.downsample.max_points = 4000;
        for (eps, m, rr, rm) in [
            (0.01, 10, 0.01, 16),
            (0.006, 5, 0.004, 3),
            (0.02, 19, 0.02, 19),
        ] {
            cfg.dbscan.eps_m = eps;
            cfg.dbscan.min_points = m;
            cfg.ror.radius_m = rr;
            cfg.ror.min_points = rm;
            let mut p = DenoisePipeline::new(&cfg).unwrap();
            let crop = crop_indices(&pts, cfg.crop.min_m, cfg.crop.max_m).unwrap();
            let cropped = select(&pts, &crop);
            let ds = select(&cropped, &random_subset(cropped.len(), 4000, 0));
            let sor = select(&ds, &statistical_outlier_removal(&ds, 20, 2.0).unwrap());
            let ror = select(&sor, &radius_outlier_removal(&sor, rr, rm).unwrap());
            let labels = dbscan(&ror, eps, m).unwrap();
            let Some(best) = largest_cluster(&labels) else {
                continue;
            };
            let cluster: Vec<Point3> = ror
                .iter()
                .zip(&labels)
                .filter(|(_, l)| **l == best)
                .map(|(q, _)| *q)
                .collect();
            let out = p
                .denoise_downsampled(&ds, None, StageReport::default())
                .unwrap();
            let on_sor_grid = eps == rr
                && RadiusSearch::for_grid(p.sor.grid(), rr, "r")
                    .unwrap()
                    .cell_within;
            paths[usize::from(on_sor_grid)] += 1;
            assert_eq!(
                out.report.points_after[3],
                ror.len(),
                "seed {seed} eps {eps}"
            );
            assert_eq!(
                out.report.points_after[5],
                cluster.len(),
                "seed {seed} eps {eps}"
            );
            let expected = if cluster.len() <= cfg.fps.points {
                cluster
            } else {
                let mut idx = FarthestPointSampler::default()
                    .sample(&cluster, cfg.fps.points, 0)
                    .unwrap();
                idx.sort_unstable();
                select(&cluster, &idx)
            };
            assert_eq!(out.points, expected, "seed {seed} eps {eps}");
        }
    }
    assert!(paths[0] > 0 && paths[1] > 0, "both paths ran: {paths:?}");
}

#[test]
fn nearest_to_tracked_picks_the_other_object() {
    let mut pts = noisy_box(2);
    let mut r = crate::rng::Rng::seed_from_u64(4);
    for _ in 0..3000 {
        pts.push([
            0.7 + r.normal() * 0.01,
            0.15 + r.normal() * 0.01,
            0.1 + r.normal() * 0.01,
        ]);
    }
    let mut cfg = PerceptionConfig::default();
    cfg.dbscan.keep = ClusterSelection::NearestToTracked;
    let mut p = DenoisePipeline::new(&cfg).unwrap();
    let near_blob = p.run(&pts, Some([0.7, 0.15, 0.1])).unwrap();
    let c = near_blob
        .points
        .iter()
        .fold([0.0; 3], |a, q| [a[0] + q[0], a[1] + q[1], a[2] + q[2]]);
    let n = near_blob.points.len() as f64;
    assert!((c[0] / n - 0.7).abs() < 0.01 && (c[1] / n - 0.15).abs() < 0.01);
    let largest = p.run(&pts, None).unwrap();
    assert_ne!(largest.points, near_blob.points);
}
