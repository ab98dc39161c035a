//! Morton (Z-order) sorting of a cloud, for hierarchies that cut points into small
//! spatially compact runs (farthest point sampling's leaves). Only speed depends on the
//! order; every result is independent of it.

use super::Point3;
use super::grid::ROUND_MAGIC;
use super::radix::{RadixScratch, radix_sort};

/// Bit `i` of `v` (at most 10 bits) moved to bit `3 i`: the Morton interleave of one
/// axis, in shifts and masks (which vectorise, unlike a table).
#[inline(always)]
fn spread3(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    (x | (x << 2)) & 0x0924_9249
}

/// Reusable buffers of [`MortonSort::order`].
#[derive(Debug, Default, Clone)]
pub(crate) struct MortonSort {
    codes: Vec<u64>,
    radix: RadixScratch,
}

impl MortonSort {
    /// `perm` becomes the indices of `points` in the Morton order of a grid of `2^bits`
    /// cells a side spanning the bounds `lo..hi` (a stable radix sort of `3 bits`-bit
    /// codes; `bits` is clamped to 1..=10). Finite points only; a degenerate axis
    /// contributes nothing.
    pub(crate) fn order(
        &mut self,
        points: &[Point3],
        lo: Point3,
        hi: Point3,
        bits: u32,
        perm: &mut Vec<u32>,
    ) {
        let bits = bits.clamp(1, 10);
        let mask = (1u32 << bits) - 1;
        let mut scale = [0.0; 3];
        for a in 0..3 {
            let ext = hi[a] - lo[a];
            if ext > 0.0 {
                scale[a] = f64::from(mask) / ext;
            }
        }
        self.codes.clear();
        self.codes.extend(points.iter().map(|p| {
            // In 0..2^bits: the scaled offsets lie in [0, 2^bits - 1] (up to rounding,
            // which the mask absorbs; only speed depends on the order).
            let q = |a: usize| {
                let v = ((p[a] - lo[a]) * scale[a] + ROUND_MAGIC).to_bits() as u32;
                spread3(v & mask)
            };
            u64::from(q(0) | (q(1) << 1) | (q(2) << 2))
        }));
        radix_sort(&self.codes, 3 * bits, perm, &mut self.radix);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_interleaves_ten_bits() {
        assert_eq!(spread3(0b1), 0b1);
        assert_eq!(spread3(0b11), 0b1001);
        assert_eq!(spread3(0x3ff), 0x0924_9249);
        // Bits above the tenth are ignored.
        assert_eq!(spread3(0x400), 0);
    }

    #[test]
    fn order_is_the_z_curve_and_a_permutation() {
        // The eight corners of a cube: Morton order is x fastest, then y, then z.
        let mut pts = Vec::new();
        for z in [1.0, 0.0] {
            for y in [1.0, 0.0] {
                for x in [1.0, 0.0] {
                    pts.push([x, y, z]);
                }
            }
        }
        let mut perm = Vec::new();
        MortonSort::default().order(&pts, [0.0; 3], [1.0; 3], 1, &mut perm);
        let sorted: Vec<Point3> = perm.iter().map(|&i| pts[i as usize]).collect();
        let mut want = Vec::new();
        for code in 0..8u32 {
            want.push([
                f64::from(code & 1),
                f64::from((code >> 1) & 1),
                f64::from((code >> 2) & 1),
            ]);
        }
        assert_eq!(sorted, want);
        // A flat cloud (one degenerate axis) still gives a permutation.
        let flat: Vec<Point3> = (0..50)
            .map(|i| [f64::from(i % 7), f64::from(i), 0.0])
            .collect();
        MortonSort::default().order(&flat, [0.0; 3], [6.0, 49.0, 0.0], 5, &mut perm);
        let mut seen = perm.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..50).collect::<Vec<u32>>());
    }
}
