//! Stable LSD radix sort of integer keys: the grids' cell order and the Morton order of
//! farthest point sampling. No comparisons, and no allocation once its scratch is warm.

/// Largest digit width of the radix sort.
const RADIX_BITS: u32 = 11;
/// Largest digit width of the radix sort of packed keys (see [`radix_sort`]).
const PACKED_RADIX_BITS: u32 = 9;
const PACKED_BUCKETS: usize = 1 << PACKED_RADIX_BITS;
/// Parts of the packed radix sort's array counted and scattered side by side (see
/// [`radix_sort_packed`]).
const SCATTER_PARTS: usize = 4;

/// Scratch buffers of [`radix_sort`], kept between calls so that a rebuild allocates
/// nothing once warm.
#[derive(Debug, Default, Clone)]
pub(crate) struct RadixScratch {
    /// Whether the last sort was the packed one (then `pairs` holds its sorted pairs).
    packed: bool,
    pairs: Vec<u64>,
    pairs_tmp: Vec<u64>,
    perm_tmp: Vec<u32>,
    counts: Vec<u32>,
}

/// Stable LSD radix sort: `perm` becomes the indices `0..keys.len()` ordered by the low
/// `bits` bits of their keys (ties in index order).
///
/// Keys of at most 32 bits (every FPS sort and the grids of ordinary clouds) travel packed
/// with their index (`key << 32 | index`), so that every pass reads its input
/// sequentially, in digits of at most 9 bits whose tables have a fixed size (no bounds
/// checks). Wider
/// keys sort the index permutation in digits of at most 11 bits (2048 buckets fit in L1).
pub(crate) fn radix_sort(keys: &[u64], bits: u32, perm: &mut Vec<u32>, scratch: &mut RadixScratch) {
    scratch.packed = bits <= 32 && keys.len() <= u32::MAX as usize;
    if scratch.packed {
        radix_sort_packed(keys, bits, perm, scratch);
    } else {
        radix_sort_wide(keys, bits, perm, scratch);
    }
}

impl RadixScratch {
    /// The sorted `(key << 32) | index` pairs of the last sort, if it was the packed one
    /// (keys cut to their sorted bits).
    pub(crate) fn sorted_packed(&self) -> Option<&[u64]> {
        self.packed.then_some(self.pairs.as_slice())
    }
}

fn radix_sort_packed(keys: &[u64], bits: u32, perm: &mut Vec<u32>, scratch: &mut RadixScratch) {
    let (pairs, tmp) = (&mut scratch.pairs, &mut scratch.pairs_tmp);
    let low = (1u64 << bits) - 1;
    pairs.clear();
    pairs.extend(keys.iter().zip(0u64..).map(|(&k, i)| ((k & low) << 32) | i));
    tmp.clear();
    tmp.resize(pairs.len(), 0);
    let passes = bits.div_ceil(PACKED_RADIX_BITS).max(1);
    let width = bits.div_ceil(passes);
    let mask = (1u64 << width) - 1;
    for pass in 0..passes {
        let shift = 32 + pass * width;
        let digit = |pk: u64| ((pk >> shift) & mask) as usize % PACKED_BUCKETS;
        // The array is cut into SCATTER_PARTS parts, each counted in its own table and
        // scattered through its own write positions, interleaved: one stream would chain
        // every write position on the previous one of its digit (a store and a reload a
        // key: consecutive keys often share a digit). Part `q`'s keys of a digit go after
        // those of the parts before it, so the sort stays stable.
        let part = pairs.len().div_ceil(SCATTER_PARTS);
        let mut hist = [[0u32; PACKED_BUCKETS]; SCATTER_PARTS];
        for (h, chunk) in hist.iter_mut().zip(pairs.chunks(part.max(1))) {
            for &pk in chunk {
                h[digit(pk)] += 1;
            }
        }
        let mut next = [[0u32; PACKED_BUCKETS]; SCATTER_PARTS];
        let mut sum = 0u32;
        for d in 0..PACKED_BUCKETS {
            for q in 0..SCATTER_PARTS {
                next[q][d] = sum;
                sum += hist[q][d];
            }
        }
        let (p0, rest) = pairs.split_at(part.min(pairs.len()));
        let (p1, rest) = rest.split_at(part.min(rest.len()));
        let (p2, p3) = rest.split_at(part.min(rest.len()));
        // Step `i` takes key `i` of every part that has one (the first part is the
        // longest; the later ones may be shorter).
        for i in 0..p0.len() {
            for (at, p) in next.iter_mut().zip([p0, p1, p2, p3]) {
                if let Some(&pk) = p.get(i) {
                    let d = digit(pk);
                    tmp[at[d] as usize] = pk;
                    at[d] += 1;
                }
            }
        }
        std::mem::swap(pairs, tmp);
    }
    perm.clear();
    perm.extend(pairs.iter().map(|&pk| pk as u32));
}

fn radix_sort_wide(keys: &[u64], bits: u32, perm: &mut Vec<u32>, scratch: &mut RadixScratch) {
    let n = keys.len();
    let passes = bits.div_ceil(RADIX_BITS).max(1);
    let width = bits.div_ceil(passes);
    let buckets = 1usize << width;
    let mask = (buckets - 1) as u64;
    let (tmp, counts) = (&mut scratch.perm_tmp, &mut scratch.counts);
    perm.clear();
    perm.extend(0..n as u32);
    tmp.clear();
    tmp.resize(n, 0);
    counts.clear();
    counts.resize(buckets, 0);
    for pass in 0..passes {
        let shift = pass * width;
        counts.fill(0);
        for &i in perm.iter() {
            counts[((keys[i as usize] >> shift) & mask) as usize] += 1;
        }
        let mut sum = 0u32;
        for c in counts.iter_mut() {
            let here = *c;
            *c = sum;
            sum += here;
        }
        for &i in perm.iter() {
            let d = ((keys[i as usize] >> shift) & mask) as usize;
            tmp[counts[d] as usize] = i;
            counts[d] += 1;
        }
        std::mem::swap(perm, tmp);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
