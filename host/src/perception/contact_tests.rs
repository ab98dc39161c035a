//! Tests of `contact` (kept apart so that the module file holds the code alone).

use super::*;

fn brute(v: Point3, n: Point3, hand: &[Point3], gamma: f64) -> f64 {
    hand.iter()
        .map(|h| {
            let d = dist2(*h, v).sqrt();
            if d == 0.0 {
                return 0.0;
            }
            let c = (((h[0] - v[0]) * n[0] + (h[1] - v[1]) * n[1] + (h[2] - v[2]) * n[2]) / d)
                .abs()
                .min(1.0);
            (gamma * (1.0 - c)).exp() * d
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn normals_of_a_plane_and_a_sphere() {
    let mut r = crate::rng::Rng::seed_from_u64(1);
    let plane: Vec<Point3> = (0..400)
        .map(|_| [r.next_f64() * 0.1, r.next_f64() * 0.1, 0.3])
        .collect();
    let mut cm = ContactMap::default();
    for n in cm.estimate_normals(&plane, 30).unwrap() {
        assert!((n[2].abs() - 1.0).abs() < 1e-9);
    }
    let sphere: Vec<Point3> = (0..2000)
        .map(|_| {
            let v = [r.normal(), r.normal(), r.normal()];
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            [v[0] / l * 0.05, v[1] / l * 0.05, v[2] / l * 0.05]
        })
        .collect();
    let normals = cm.estimate_normals(&sphere, 30).unwrap().to_vec();
    for (p, n) in sphere.iter().zip(&normals) {
        let radial = [p[0] / 0.05, p[1] / 0.05, p[2] / 0.05];
        let c = (radial[0] * n[0] + radial[1] * n[1] + radial[2] * n[2]).abs();
        assert!(c > 0.99, "{c}");
    }
}

#[test]
fn map_equals_the_brute_force_formula() {
    let mut r = crate::rng::Rng::seed_from_u64(2);
    let object: Vec<Point3> = (0..300)
        .map(|_| [r.next_f64() * 0.08, r.next_f64() * 0.08, 0.002 * r.normal()])
        .collect();
    for offset in [0.0, 0.01, 0.3] {
        let hand: Vec<Point3> = (0..700)
            .map(|_| {
                [
                    0.04 + r.normal() * 0.03,
                    0.04 + r.normal() * 0.03,
                    offset + r.next_f64() * 0.05,
                ]
            })
            .collect();
        let mut cm = ContactMap::default();
        let normals = cm.estimate_normals(&object, 30).unwrap().to_vec();
        // γ = 0 (plain distance) and a strong direction weight exercise the
        // group test's bound at both ends.
        for gamma in [0.0, 1.0, 2.5] {
            let vals = cm.compute(&object, &hand, gamma, 10.0).unwrap().to_vec();
            for ((v, n), c) in object.iter().zip(&normals).zip(&vals) {
                let want = 1.0 - (10.0 * brute(*v, *n, &hand, gamma) / 2.0).tanh();
                assert!((c - want).abs() < 1e-12, "γ {gamma}: {c} vs {want}");
            }
        }
    }
    // Clouds far outside the grouped test's range (distances whose squares would
    // underflow or overflow) take the exact path for every point.
    for scale in [1e-160, 1e101] {
        let object: Vec<Point3> = object.iter().map(|p| p.map(|c| c * scale)).collect();
        let hand: Vec<Point3> = object
            .iter()
            .step_by(3)
            .map(|p| [p[0] + 0.3 * scale, p[1], p[2] + 0.01 * scale])
            .collect();
        let mut cm = ContactMap::default();
        let normals = cm.estimate_normals(&object, 30).unwrap().to_vec();
        // The sheet's normals at any scale (they overflowed to NaN beyond about 10⁵⁰).
        let mean_z = normals.iter().map(|n| n[2].abs()).sum::<f64>() / normals.len() as f64;
        assert!(mean_z > 0.9, "scale {scale}: mean |n_z| {mean_z}");
        let vals = cm
            .compute(&object, &hand, 1.0, 10.0 / scale)
            .unwrap()
            .to_vec();
        for ((v, n), c) in object.iter().zip(&normals).zip(&vals) {
            let want = 1.0 - (10.0 / scale * brute(*v, *n, &hand, 1.0) / 2.0).tanh();
            assert!((c - want).abs() < 1e-12, "scale {scale}: {c} vs {want}");
        }
    }
    // A hand point on an object point: contact 1 there.
    let mut cm = ContactMap::default();
    cm.estimate_normals(&object, 30).unwrap();
    let hand: Vec<Point3> = object[..7]
        .iter()
        .map(|p| [p[0], p[1], p[2] + 0.02])
        .chain([object[3]])
        .collect();
    let vals = cm.compute(&object, &hand, 1.0, 10.0).unwrap();
    assert_eq!(vals[3], 1.0);
}

/// A huge γ with far hand points: `(1 + γ)²·d²` must not overflow in the group test
/// (it cleared the bit of a hand point straight along the normal, the only finite
/// value, when the hint's value was infinite).
#[test]
fn huge_gamma_keeps_the_one_finite_value() {
    let object: Vec<Point3> = (0..16)
        .map(|i| [f64::from(i % 4), f64::from(i / 4), 0.0])
        .collect();
    let mut cm = ContactMap::default();
    let normals = cm.estimate_normals(&object, 16).unwrap().to_vec();
    assert_eq!(normals[0].map(f64::abs), [0.0, 0.0, 1.0]);
    // First in the grid's order (lowest z): off the normal, an infinite value.
    let mut hand = vec![[1e60, 0.0, 0.0]];
    hand.extend([[0.0, 0.0, 1e60]; 4]);
    let (gamma, theta) = (1e100, 1e-61);
    let vals = cm.compute(&object, &hand, gamma, theta).unwrap().to_vec();
    let want = 1.0 - (theta * brute(object[0], normals[0], &hand, gamma) / 2.0).tanh();
    assert!(want > 0.9, "{want}");
    assert_eq!(vals[0], want);
}

/// The group test in lanes (AVX2 or SSE2) gives the portable one's bits, on random
/// groups and on near-ties of its distance test.
#[test]
fn group_test_lanes_agree_with_the_portable_test() {
    let mut r = crate::rng::Rng::seed_from_u64(7);
    let hand: Vec<Point3> = (0..64)
        .map(|_| [r.normal() * 0.02, r.normal() * 0.02, r.normal() * 0.02])
        .collect();
    let mut g = Grid::default();
    g.build(&hand, 0.01).unwrap();
    let mut set = 0;
    for _ in 0..20_000 {
        let v = [r.normal() * 0.02, r.normal() * 0.02, r.normal() * 0.02];
        let m = [r.normal(), r.normal(), r.normal()];
        let l = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
        let n = [m[0] / l, m[1] / l, m[2] / l];
        let gamma = [0.0, 1.0, 2.5][r.below(3) as usize];
        let t = r.below(64 - GROUP as u64 + 1) as usize;
        // Half of the time a best at the root of one point's squared distance:
        // near-ties of the strict `<` (exact ties where the root squares back).
        let best = if r.below(2) == 0 {
            dist2(g.point(t), v).sqrt()
        } else {
            r.next_f64() * 0.05
        };
        let bits = may_beat(&g, t, v, n, gamma, best);
        assert_eq!(bits, may_beat_portable(&g, t, v, n, gamma, best));
        #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
        assert_eq!(bits, may_beat_sse(&g, t, v, n, gamma, best));
        set += bits.count_ones();
    }
    assert!(set > 1000, "the test must exercise set bits: {set}");
}

#[test]
fn reference_scale_and_signals() {
    // D = 1 cm straight along the normal gives C = 1 - tanh(0.05) = 0.95.
    let object = vec![
        [0.0, 0.0, 0.0],
        [0.01, 0.0, 0.0],
        [0.0, 0.01, 0.0],
        [0.01, 0.01, 0.0],
    ];
    let mut cm = ContactMap::default();
    cm.estimate_normals(&object, 4).unwrap();
    let vals = cm
        .compute(&object, &[[0.0, 0.0, 0.01]], 1.0, 10.0)
        .unwrap()
        .to_vec();
    assert!((vals[0] - (1.0 - 0.05f64.tanh())).abs() < 1e-12);
    assert!((vals[0] - 0.95).abs() < 0.001);
    let on = cm
        .compute(&object, &[[0.0, 0.0, 0.0]], 1.0, 10.0)
        .unwrap()
        .to_vec();
    assert_eq!(on[0], 1.0);
    assert_eq!(
        contact_signal(&[0.1, 0.9, 0.5, 0.7], ContactSignal::TopKMean { k: 2 }),
        0.8
    );
    assert_eq!(
        contact_signal(
            &[0.1, 0.9, 0.5, 0.7],
            ContactSignal::FractionAbove { threshold: 0.6 }
        ),
        0.5
    );
    assert_eq!(contact_signal(&[], ContactSignal::TopKMean { k: 2 }), 0.0);
    assert!(cm.compute(&object[..2], &[[0.0; 3]], 1.0, 10.0).is_err());
    assert!(cm.compute(&object, &[[0.0; 3]], 1.0, 0.0).is_err());
    let none = cm.compute(&object, &[], 1.0, 10.0).unwrap();
    assert!(none.iter().all(|&c| c == 0.0));
}
