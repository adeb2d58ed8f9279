//! Moments of the envelope cells: per block, the sums of `x − shift` and `(x − shift)²` and
//! the smallest and largest value, in an order fixed by each value's place in the block,
//! so that the sums are the same bits for any threads, scheduling or shards.

use multiversion::multiversion;

/// Ways of [`add_moments`]: values per step of its accumulators.
const WAYS: usize = 8;

/// Σ(x − shift), Σ(x − shift)², and the smallest and largest of `values`, added to
/// `sums` and `range`. Eight interleaved sums keep the additions independent (they
/// vectorise); which value goes to which sum depends on its place in `values` alone, so
/// the result is the same for any threads or scheduling.
pub fn add_moments(values: &[f64], shift: f64, sums: &mut [f64; 2], range: &mut [f64; 2]) {
    let whole = values.len() / WAYS * WAYS;
    let start = [[0.0; WAYS], [0.0; WAYS], [range[0]; WAYS], [range[1]; WAYS]];
    let mut acc = accumulate_ways(&values[..whole], shift, start);
    for (l, &v) in values[whole..].iter().enumerate() {
        add_to_way(&mut acc, l, v, shift);
    }
    let [s1, s2, lo, hi] = acc;
    sums[0] += s1.iter().sum::<f64>();
    sums[1] += s2.iter().sum::<f64>();
    range[0] = lo.into_iter().fold(range[0], f64::min);
    range[1] = hi.into_iter().fold(range[1], f64::max);
}

/// The accumulators of [`add_moments`] (Σ d, Σ d², min, max per way, d = x − shift) over
/// `values`, whose length is a multiple of [`WAYS`]. A function of its own, compiled for
/// AVX-512, AVX2 and baseline x86-64 and chosen at run time: each update is then one
/// vector instruction (inside `add_moments`, whose sums over the ways read every way
/// alone, the compiler kept all of it scalar). Every variant gives the same bits.
#[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2+avx"))]
fn accumulate_ways(values: &[f64], shift: f64, mut acc: [[f64; WAYS]; 4]) -> [[f64; WAYS]; 4] {
    for chunk in values.chunks_exact(WAYS) {
        let v: &[f64; WAYS] = chunk.try_into().expect("WAYS values");
        for (l, &v) in v.iter().enumerate() {
            add_to_way(&mut acc, l, v, shift);
        }
    }
    acc
}

/// Value `v` added to way `l` of the accumulators `[Σ d, Σ d², min, max]` (d = v − shift).
#[inline(always)]
fn add_to_way([s1, s2, lo, hi]: &mut [[f64; WAYS]; 4], l: usize, v: f64, shift: f64) {
    let d = v - shift;
    s1[l] += d;
    s2[l] += d * d;
    // Comparisons rather than `f64::min` (no NaN here: failed winds are not staged).
    lo[l] = if v < lo[l] { v } else { lo[l] };
    hi[l] = if v > hi[l] { v } else { hi[l] };
}

/// The smallest, largest, mean and sample standard deviation of a cell's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (NaN for fewer than two values).
    pub std: f64,
}

/// The [`Summary`] of `n` values from the sums and ranges that [`add_moments`] gave each
/// block with `shift`, `(sums, range)` in block order: added in that order, the result
/// is the same bits however the blocks were run.
pub fn summary<'a>(blocks: impl IntoIterator<Item = (&'a [f64; 2], &'a [f64; 2])>, shift: f64, n: u64) -> Summary {
    let (mut s1, mut s2) = (0.0, 0.0);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (sums, range) in blocks {
        s1 += sums[0];
        s2 += sums[1];
        lo = lo.min(range[0]);
        hi = hi.max(range[1]);
    }
    let nf = n as f64;
    Summary {
        min: lo,
        max: hi,
        mean: shift + s1 / nf,
        std: if n > 1 { ((s2 - s1 * s1 / nf) / (nf - 1.0)).max(0.0).sqrt() } else { f64::NAN },
    }
}
