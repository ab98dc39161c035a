//! Tests of `fps` (kept apart so that the module file holds the code alone).

use super::*;
use crate::perception::grid::dist2;

/// Open3D's loop, transcribed.
fn reference(points: &[Point3], n: usize, start: usize) -> Vec<usize> {
    let mut dist = vec![f64::INFINITY; points.len()];
    let mut out = Vec::new();
    let mut far = start;
    for _ in 0..n {
        out.push(far);
        let sel = points[far];
        let mut max = 0.0;
        for (j, p) in points.iter().enumerate() {
            dist[j] = dist[j].min(dist2(*p, sel));
            if dist[j] > max {
                max = dist[j];
                far = j;
            }
        }
    }
    out
}

#[test]
fn identical_to_the_plain_algorithm() {
    let mut r = crate::rng::Rng::seed_from_u64(33);
    let pts: Vec<Point3> = (0..3000)
        .map(|_| [r.normal() * 0.05, r.next_f64() * 0.1, r.normal() * 0.002])
        .collect();
    for (n, start) in [(512, 0), (100, 1234), (3000, 7), (1, 5)] {
        assert_eq!(
            fps_indices(&pts, n, start).unwrap(),
            reference(&pts, n, start)
        );
    }
}

/// One sampler over clouds of falling and rising sizes: after each build every slot
/// of a point holds +inf and its index, every padding slot (the tail of the last
/// leaf, and the leaves after it) -inf and `u32::MAX`, whatever the last cloud left
/// there; and the picks are the plain algorithm's.
#[test]
fn a_reused_sampler_keeps_nothing_of_the_last_cloud() {
    let mut r = crate::rng::Rng::seed_from_u64(35);
    let mut f = FarthestPointSampler::default();
    let mut got = Vec::new();
    for n in [3000, 517, 1, 260, 2999, 16, 3000] {
        let pts: Vec<Point3> = (0..n)
            .map(|_| [r.next_f64(), r.next_f64(), r.normal() * 0.01])
            .collect();
        f.build(&pts, None).unwrap();
        let mut seen = vec![false; n];
        for (md, orig) in f.md.iter().zip(&f.orig) {
            for (&m, &o) in md.iter().zip(orig) {
                if o == u32::MAX {
                    assert_eq!(m, f64::NEG_INFINITY, "{n} points: a padding slot");
                } else {
                    assert_eq!(m, f64::INFINITY, "{n} points: a point's slot");
                    assert!(!std::mem::replace(&mut seen[o as usize], true));
                }
            }
        }
        assert!(seen.iter().all(|&s| s), "{n} points: each in one slot");
        let m = n.min(300);
        f.sample_into(&pts, m, n / 2, &mut got).unwrap();
        assert_eq!(got, reference(&pts, m, n / 2), "{n} points");
    }
}

#[test]
fn ties_pick_the_lowest_index_and_duplicates_stop_early() {
    // A regular lattice is full of exact ties.
    let mut pts = Vec::new();
    for i in 0..6 {
        for j in 0..6 {
            pts.push([i as f64, j as f64, 0.0]);
        }
    }
    assert_eq!(fps_indices(&pts, 20, 14).unwrap(), reference(&pts, 20, 14));
    let dup = [[0.0; 3], [1.0, 0.0, 0.0], [0.0; 3], [1.0, 0.0, 0.0]];
    assert_eq!(fps_indices(&dup, 3, 0).unwrap(), vec![0, 1]);
    assert_eq!(fps_indices(&dup, 4, 0).unwrap(), vec![0, 1, 2, 3]);
}

#[test]
fn any_order_gives_the_same_picks() {
    let mut r = crate::rng::Rng::seed_from_u64(34);
    let pts: Vec<Point3> = (0..2000)
        .map(|_| [r.next_f64(), r.next_f64(), r.next_f64() * 0.1])
        .collect();
    let want = reference(&pts, 300, 17);
    let shuffled: Vec<u32> = crate::perception::crop::random_subset(2000, 2000, 1)
        .into_iter()
        .rev()
        .map(|i| i as u32)
        .collect();
    let mut f = FarthestPointSampler::default();
    // A stale, longer output buffer is cleared, not appended to.
    let mut got = vec![usize::MAX; 400];
    f.sample_ordered(&pts, Some(&shuffled), 300, 17, &mut got)
        .unwrap();
    assert_eq!(got, want);
    // not a permutation: ignored (Morton order is used)
    f.sample_ordered(&pts, Some(&[0, 0, 1]), 300, 17, &mut got)
        .unwrap();
    assert_eq!(got, want);
}

/// The leaf update of this build (AVX2 or portable) gives the portable loop's
/// distances and maximum bit for bit, padding (-inf) included.
#[test]
fn leaf_update_is_the_portable_loop_bit_for_bit() {
    let mut r = crate::rng::Rng::seed_from_u64(31);
    for case in 0..100 {
        let coords = |r: &mut crate::rng::Rng| -> [f64; LEAF] {
            std::array::from_fn(|_| r.next_f64() * 0.1 - 0.05)
        };
        let (x, y, z) = (coords(&mut r), coords(&mut r), coords(&mut r));
        let mut md: [f64; LEAF] = std::array::from_fn(|_| r.next_f64() * 0.004);
        let pad = case % LEAF;
        md[LEAF - pad..].fill(f64::NEG_INFINITY);
        if case % 5 == 0 {
            md[case % LEAF] = f64::INFINITY; // never lowered yet
        }
        let q = [0.0, 1.0, 2.0].map(|_| r.next_f64() * 0.1 - 0.05);
        let mut want = md;
        let best = lower_leaf(&x, &y, &z, &mut md, q);
        let want_best = lower_leaf_portable(&x, &y, &z, &mut want, q);
        assert_eq!(best.to_bits(), want_best.to_bits(), "case {case}");
        assert_eq!(md.map(f64::to_bits), want.map(f64::to_bits), "case {case}");
    }
}

#[test]
fn errors() {
    let pts = [[0.0; 3], [1.0; 3]];
    assert_eq!(
        fps_indices(&pts, 3, 0),
        Err(FilterError::NotEnoughPoints {
            requested: 3,
            available: 2
        })
    );
    assert_eq!(
        fps_indices(&pts, 1, 2),
        Err(FilterError::StartIndexOutOfRange { index: 2, len: 2 })
    );
    assert!(fps_indices(&pts, 0, 9).unwrap().is_empty());
    assert!(fps_indices(&[[f64::INFINITY, 0.0, 0.0]], 1, 0).is_err());
}
