//! Tests of `group32` (kept apart so that the module file holds the code alone).

use super::*;
use crate::perception::grid::dist2;

/// The exact aligned distance (the map's own evaluation, without its shortcuts).
fn aligned(h: Point3, v: Point3, n: Point3, gamma: f64) -> f64 {
    let d = dist2(h, v).sqrt();
    if d == 0.0 {
        return 0.0;
    }
    let dot = (h[0] - v[0]) * n[0] + (h[1] - v[1]) * n[1] + (h[2] - v[2]) * n[2];
    (gamma * (1.0 - (dot / d).abs().min(1.0))).exp() * d
}

/// Whether [`Hand32::build`] uses the f32 test on this build.
const F32_BUILD: bool = cfg!(all(target_arch = "x86_64", target_feature = "avx2"));

fn unit(r: &mut crate::rng::Rng) -> Point3 {
    let m = [r.normal(), r.normal(), r.normal()];
    let l = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
    m.map(|c| c / l)
}

/// No bit is cleared for a hand point whose exact value is below `best`, with `best`
/// at or just above a point's exact value, and the normal half of the time straight
/// at that point (where the bound `1 + x` of `e^x` is tight): the near-ties the
/// margins are for. Three scenes: a hand-sized one a kilometre from the origin; a
/// compact hand with far object points (where the relative margin matters); and a
/// hand of two clusters a kilometre apart, probed near one (where `δ` matters). The
/// lanes give the portable test's bits, and the test prunes.
#[test]
fn never_clears_a_point_that_beats_best() {
    let mut r = crate::rng::Rng::seed_from_u64(11);
    let (mut kept, mut cleared) = (0u32, 0u32);
    for scene in 0..3 {
        let hand: Vec<Point3> = (0..96)
            .map(|i| {
                let (c, s) = match scene {
                    0 => ([900.0, 0.0, 0.0], 0.03),
                    1 => ([0.0; 3], 0.003),
                    _ => ([if i % 2 == 0 { -500.0 } else { 500.0 }, 0.0, 0.0], 0.03),
                };
                [
                    c[0] + r.normal() * s,
                    c[1] + r.normal() * s,
                    c[2] + r.normal() * s,
                ]
            })
            .collect();
        let mut g = Grid::default();
        g.build(&hand, 0.02).unwrap();
        for gamma in [0.0, 1.0, 2.5, 40.0, GAMMA_MAX] {
            let mut h32 = Hand32::default();
            h32.build(&g, gamma);
            assert_eq!(h32.usable, F32_BUILD);
            // The portable lanes on other builds.
            h32.usable = h32.convert(&g, gamma);
            assert!(h32.usable);
            for _ in 0..3000 {
                let t = r.below((g.len() - GROUP + 1) as u64) as usize;
                let target = g.point(t + r.below(GROUP as u64) as usize);
                let spread = [0.04, 0.5 + 4.0 * r.next_f64(), 0.04][scene];
                // Now and then on the hand point itself (value 0).
                let spread = if r.below(50) == 0 { 0.0 } else { spread };
                let v = target.map(|c| c + r.normal() * spread);
                let mut n = unit(&mut r);
                if r.below(2) == 0 {
                    let d = dist2(target, v).sqrt();
                    if d > 0.0 {
                        n = [0, 1, 2].map(|a| (target[a] - v[a]) / d);
                    }
                }
                let values: Vec<f64> = (0..GROUP)
                    .map(|l| aligned(g.point(t + l), v, n, gamma))
                    .collect();
                let tie = aligned(target, v, n, gamma);
                let best = match r.below(8) {
                    0..=2 => tie * (1.0 + 1e-15),
                    3..=4 => tie,
                    5 => [0.0, 1e-30, f64::INFINITY][r.below(3) as usize],
                    _ => r.next_f64() * 2.0 * tie,
                };
                let p = h32.probe(v, n).unwrap();
                let bits = p.may_beat(&h32, t, best);
                let (x, y, z) = (
                    lanes(&h32.x, t).unwrap(),
                    lanes(&h32.y, t).unwrap(),
                    lanes(&h32.z, t).unwrap(),
                );
                let (b2, reach) = thresholds(best, p.delta_m, p.spread);
                assert_eq!(bits, p.bits_portable(x, y, z, b2, reach));
                // The f32 differences are within δ of the exact ones.
                for l in 0..GROUP {
                    let h = g.point(t + l);
                    let e = [x[l] - p.v[0], y[l] - p.v[1], z[l] - p.v[2]];
                    let err = dist2(e.map(f64::from), [0, 1, 2].map(|a| h[a] - v[a]));
                    assert!(err.sqrt() <= p.delta_m, "{} > δ {}", err.sqrt(), p.delta_m);
                }
                for (l, &e) in values.iter().enumerate() {
                    let set = bits & (1 << l) != 0;
                    assert!(
                        set || e >= best,
                        "scene {scene}, γ {gamma}: value {e} < best {best} cleared"
                    );
                    kept += u32::from(set);
                    cleared += u32::from(!set);
                }
            }
        }
    }
    assert!(
        kept > 10_000 && cleared > 10_000,
        "{kept} kept, {cleared} cleared"
    );
}

/// The allowance δ is what keeps a point whose f32 offsets are rounded apart: hand
/// points at ±(256 + 1.001·2⁻¹⁶) m (their f32 values round up by almost 2⁻¹⁶) and an
/// object point 1 cm short of one, rounded down by almost 2⁻¹⁷, straight along its
/// normal, at a best just above its value. The bit is set, and a fifth of δ clears it
/// (the case's f32 error is 0.22 δ), so a δ five times too small fails here.
#[test]
fn the_allowance_keeps_a_point_rounded_apart() {
    let x = 256.0 + 1.001 * 2f64.powi(-16);
    let mut g = Grid::default();
    g.build(&[[x, 0.0, 0.0], [-x, 0.0, 0.0]], 1.0).unwrap();
    let t = (0..g.len()).find(|&t| g.point(t)[0] > 0.0).unwrap();
    let v = [
        ((256.0 - 0.01) / 2f64.powi(-16)).floor() * 2f64.powi(-16) + 0.999 * 2f64.powi(-17),
        0.0,
        0.0,
    ];
    let n = [1.0, 0.0, 0.0];
    for gamma in [0.0, 1.0, GAMMA_MAX] {
        let mut h32 = Hand32::default();
        assert!(h32.convert(&g, gamma));
        h32.usable = true;
        let p = h32.probe(v, n).unwrap();
        let best = aligned(g.point(t), v, n, gamma) * (1.0 + 1e-15);
        let (x32, y32, z32) = (
            lanes(&h32.x, t).unwrap(),
            lanes(&h32.y, t).unwrap(),
            lanes(&h32.z, t).unwrap(),
        );
        let with = |delta_m: f64| {
            let (b2, reach) = thresholds(best, delta_m, p.spread);
            p.bits_portable(x32, y32, z32, b2, reach) & 1
        };
        assert_eq!(p.may_beat(&h32, t, best) & 1, 1, "γ {gamma}");
        assert_eq!(with(p.delta_m), 1, "γ {gamma}");
        assert_eq!(
            with(p.delta_m / 5.0),
            0,
            "γ {gamma}: the case must be sharp"
        );
    }
}

/// Out of range: a large γ, or points too far from the hand's centre for f32 (the
/// range checks run on every build; only AVX2 builds use the test).
#[test]
fn out_of_range_inputs_take_the_f64_test() {
    let hand: Vec<Point3> = (0..20).map(|i| [0.01 * f64::from(i), 0.0, 0.0]).collect();
    let mut g = Grid::default();
    g.build(&hand, 0.05).unwrap();
    let mut h32 = Hand32::default();
    assert!(!h32.convert(&g, GAMMA_MAX * 2.0));
    h32.build(&g, GAMMA_MAX * 2.0);
    assert!(h32.probe([0.0; 3], [0.0, 0.0, 1.0]).is_none());
    h32.build(&g, 1.0);
    assert_eq!(h32.probe([0.0; 3], [0.0, 0.0, 1.0]).is_some(), F32_BUILD);
    h32.usable = h32.convert(&g, 1.0);
    assert!(h32.usable);
    assert!(h32.probe([0.0; 3], [0.0, 0.0, 1.0]).is_some());
    assert!(h32.probe([2e4, 0.0, 0.0], [0.0, 0.0, 1.0]).is_none());
    let far: Vec<Point3> = vec![[0.0; 3], [3e4, 0.0, 0.0]];
    g.build(&far, 1e3).unwrap();
    assert!(!h32.convert(&g, 1.0));
    h32.build(&g, 1.0);
    assert!(h32.probe([0.0; 3], [0.0, 0.0, 1.0]).is_none());
}
