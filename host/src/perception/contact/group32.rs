//! The contact map's group test in f32 lanes: eight hand points in one AVX register
//! (the f64 test, [`super::may_beat`], needs two), on AVX2 builds.
//!
//! The test only prunes: a cleared bit is a hand point whose aligned distance to `v`
//! provably reaches `best`; every set bit is evaluated exactly in f64 afterwards, so the
//! map is the same as without it. What has to hold is that f32 rounding never clears a
//! bit the exact values would keep. With `u = 2⁻²⁴`:
//!
//! - The hand points are stored relative to the centre `o` of the hand's box, the object
//!   point `v` likewise; `R_h` and `R_v` bound their offsets from `o` along every axis
//!   (metres). Each stored coordinate is within `u·R` of the exact offset, and the f32
//!   difference `e = h₃₂ − v₃₂` within `u·|e|` of that, so `e` differs from `h − v` by at
//!   most `δ = 2√3·u·(R_h + R_v)` (with a relative allowance of 10⁻⁶, and at least
//!   10⁻¹⁵ m so that no threshold underflows).
//! - Distance: `‖h − v‖ ≥ |e| − δ`. Direction: with the unit normal `n` (rounded to f32,
//!   `|n − n₃₂| ≤ u`), `|(h − v)·n| ≤ |e·n₃₂| + δ + 4u|e|`.
//! - So a point that beats `best` through the bound `e^x ≥ 1 + x` of the f64 test,
//!   `(1 + γ)‖h − v‖ − γ|(h − v)·n| < best`, has `|e| < best + δ` and
//!   `(1 + γ − 4γu)|e| < best + (1 + 2γ)δ + γ|e·n₃₂|`. Both are tested squared; the f32
//!   products and sums add relative errors of at most about `22u ≈ 1.3·10⁻⁶`, far
//!   inside the tests' relative margin of 10⁻⁵.
//! - Overflow: offsets are at most [`REACH_MAX_M`] and γ at most [`GAMMA_MAX`], so
//!   `(1 + γ)²|e|²` stays below 10¹⁴; a threshold that overflows to +∞ only sets bits.
//!
//! Outside those ranges (or on builds without AVX2) the f64 test is used.

use crate::perception::Point3;
use crate::perception::grid::Grid;

use super::GROUP;

/// Largest γ at which the f32 test is used.
const GAMMA_MAX: f64 = 100.0;
/// Largest offset (metres) of a hand or object point from the hand's centre, along any
/// axis, at which the f32 test is used.
const REACH_MAX_M: f64 = 1e4;
/// f32's unit roundoff.
const U: f64 = 1.0 / 16_777_216.0;
/// Relative margin of the squared tests (about eight times their rounding).
const MARGIN: f64 = 1e-5;
/// Smallest `δ` (metres): keeps the squared thresholds above f32's smallest normal.
const DELTA_FLOOR_M: f64 = 1e-15;
// The margin covers the analysis's rounding (about 22u) with room to spare.
const _: () = assert!(MARGIN >= 4.0 * 22.0 * U);

/// The hand points (in the hand grid's sorted order) in f32, relative to the centre of
/// their box, padded by a group so that every group loads whole.
#[derive(Debug, Default, Clone)]
pub(super) struct Hand32 {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    origin: Point3,
    /// Every hand point lies within this (metres) of `origin` along each axis.
    half_m: f64,
    /// Whether the test may be used with the current hand and γ.
    usable: bool,
    gamma: f64,
}

/// One object point prepared for the f32 test.
#[derive(Debug, Clone, Copy)]
pub(super) struct Probe32 {
    v: [f32; 3],
    n: [f32; 3],
    /// `δ` of the module docs.
    delta_m: f64,
    gamma: f32,
    /// `(1 + γ)²`.
    g1: f32,
    /// `1 + 2γ`.
    spread: f64,
}

impl Hand32 {
    /// Converts the sorted hand points of `g`, if the f32 test can serve them at `gamma`.
    pub fn build(&mut self, g: &Grid, gamma: f64) {
        // Without AVX2 the f64 test in SSE2 lanes is faster than eight f32 lanes in four.
        self.usable =
            cfg!(all(target_arch = "x86_64", target_feature = "avx2")) && self.convert(g, gamma);
    }

    /// The conversion of [`Self::build`] on any build; whether `g` and `gamma` are in the
    /// test's range (if not, nothing is converted).
    fn convert(&mut self, g: &Grid, gamma: f64) -> bool {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.gamma = gamma;
        if g.len() == 0 || !(0.0..=GAMMA_MAX).contains(&gamma) {
            return false;
        }
        let mut half = 0.0f64;
        for (a, c) in [&g.xs, &g.ys, &g.zs].into_iter().enumerate() {
            let (lo, hi) = c
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v), h.max(v))
                });
            self.origin[a] = 0.5 * (lo + hi);
            half = half.max(hi - self.origin[a]).max(self.origin[a] - lo);
        }
        self.half_m = half;
        if half.is_nan() || half > REACH_MAX_M {
            return false;
        }
        let o = self.origin;
        for (dst, src, oa) in [
            (&mut self.x, &g.xs, o[0]),
            (&mut self.y, &g.ys, o[1]),
            (&mut self.z, &g.zs, o[2]),
        ] {
            dst.extend(src.iter().map(|&c| (c - oa) as f32));
            dst.extend([0.0; GROUP]);
        }
        true
    }

    /// `v` (normal `n`) prepared for [`Probe32::may_beat`], if it is in the test's range.
    #[inline(always)]
    pub fn probe(&self, v: Point3, n: Point3) -> Option<Probe32> {
        if !self.usable {
            return None;
        }
        let rel = [
            v[0] - self.origin[0],
            v[1] - self.origin[1],
            v[2] - self.origin[2],
        ];
        let offset_m = rel[0].abs().max(rel[1].abs()).max(rel[2].abs());
        if offset_m.is_nan() || offset_m > REACH_MAX_M {
            return None;
        }
        // The allowance of 10⁻⁶ covers the f64 rounding of the offsets and the terms of
        // second order in u.
        let delta_m =
            (2.0 * 3f64.sqrt() * U * (self.half_m + offset_m) * (1.0 + 1e-6)).max(DELTA_FLOOR_M);
        let gamma = self.gamma;
        Some(Probe32 {
            v: rel.map(|c| c as f32),
            n: n.map(|c| c as f32),
            delta_m,
            gamma: gamma as f32,
            g1: ((1.0 + gamma) * (1.0 + gamma)) as f32,
            spread: 1.0 + 2.0 * gamma,
        })
    }
}

/// The f32 thresholds of the tests at `best` (metres): `(best + δ)²` with the relative
/// margin, and `best + (1 + 2γ)δ` (`spread` is `1 + 2γ`). Rounded to f32 by at most a
/// relative `u`, inside the margin; an overflow to +∞ only sets bits.
#[inline(always)]
fn thresholds(best: f64, delta_m: f64, spread: f64) -> (f32, f32) {
    let near = best + delta_m;
    (
        (near * near * (1.0 + MARGIN)) as f32,
        (best + spread * delta_m) as f32,
    )
}

/// The group of `c` that starts at `t`, if it lies within `c`.
#[inline(always)]
fn lanes(c: &[f32], t: usize) -> Option<&[f32; GROUP]> {
    c.get(t..).and_then(<[f32]>::first_chunk::<GROUP>)
}

impl Probe32 {
    /// Bit `l` set for each hand point `t + l` (sorted positions, `l < GROUP`) whose
    /// aligned distance may be below `best` (see the module docs); every bit when the
    /// group does not lie within the stored points (never, as they are padded).
    #[inline(always)]
    pub fn may_beat(&self, hand: &Hand32, t: usize, best: f64) -> u32 {
        let (Some(x), Some(y), Some(z)) = (lanes(&hand.x, t), lanes(&hand.y, t), lanes(&hand.z, t))
        else {
            return (1 << GROUP) - 1;
        };
        let (b2, reach) = thresholds(best, self.delta_m, self.spread);
        #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
        let bits = self.bits_avx(x, y, z, b2, reach);
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
        let bits = self.bits_portable(x, y, z, b2, reach);
        bits
    }

    /// The lanes' bits, in one AVX register.
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    #[inline(always)]
    fn bits_avx(
        &self,
        x: &[f32; GROUP],
        y: &[f32; GROUP],
        z: &[f32; GROUP],
        b2: f32,
        reach: f32,
    ) -> u32 {
        use safe_arch::{
            add_m256, bitand_m256, cmp_op, cmp_op_mask_m256, load_unaligned_m256, m256,
            move_mask_m256, mul_m256, set_splat_m256, sub_m256,
        };
        let s = set_splat_m256;
        let lt = |a, b| cmp_op_mask_m256::<{ cmp_op!(LessThanOrdered) }>(a, b);
        let dx = sub_m256(load_unaligned_m256(x), s(self.v[0]));
        let dy = sub_m256(load_unaligned_m256(y), s(self.v[1]));
        let dz = sub_m256(load_unaligned_m256(z), s(self.v[2]));
        // The portable test's operations in its order, so the same bits.
        let d2 = add_m256(
            add_m256(mul_m256(dx, dx), mul_m256(dy, dy)),
            mul_m256(dz, dz),
        );
        let dot = add_m256(
            add_m256(mul_m256(dx, s(self.n[0])), mul_m256(dy, s(self.n[1]))),
            mul_m256(dz, s(self.n[2])),
        );
        // |x| clears the sign bit.
        let dot = bitand_m256(dot, m256::from_bits([u32::MAX >> 1; GROUP]));
        let rhs = add_m256(s(reach), mul_m256(s(self.gamma), dot));
        let near = lt(d2, s(b2));
        let aligned = lt(
            mul_m256(s(self.g1), d2),
            mul_m256(mul_m256(rhs, rhs), s(1.0 + MARGIN as f32)),
        );
        move_mask_m256(bitand_m256(near, aligned)) as u32
    }

    /// The AVX test lane by lane (the lanes' operations in the same order, so the same
    /// bits); the test itself on builds without AVX2.
    #[cfg_attr(
        all(target_arch = "x86_64", target_feature = "avx2", not(test)),
        allow(dead_code)
    )]
    #[inline(always)]
    fn bits_portable(
        &self,
        x: &[f32; GROUP],
        y: &[f32; GROUP],
        z: &[f32; GROUP],
        b2: f32,
        reach: f32,
    ) -> u32 {
        let mut bits = 0;
        for l in 0..GROUP {
            let (dx, dy, dz) = (x[l] - self.v[0], y[l] - self.v[1], z[l] - self.v[2]);
            let d2 = dx * dx + dy * dy + dz * dz;
            let dot = (dx * self.n[0] + dy * self.n[1] + dz * self.n[2]).abs();
            let rhs = reach + self.gamma * dot;
            let keep = d2 < b2 && self.g1 * d2 < rhs * rhs * (1.0 + MARGIN as f32);
            bits |= u32::from(keep) << l;
        }
        bits
    }
}

#[cfg(test)]
#[path = "group32_tests.rs"]
mod tests;
