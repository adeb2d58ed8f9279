//! Moments of the envelope cells: the smallest and largest value and the sums of
//! `x − shift` and `(x − shift)²`, held in fixed point ([`MomentSums`]) so that they add
//! the same in any order: the same bits for any threads, scheduling, shards or resumes,
//! in a few bytes per cell whatever the number of winds.

use multiversion::multiversion;

/// Ways of [`add_moments`]: values per step of its accumulators.
const WAYS: usize = 8;

/// Σ(x − shift), Σ(x − shift)², and the smallest and largest of `values`, added to
/// `sums` and `range`. Eight interleaved sums keep the additions independent (they
/// vectorise); which value goes to which sum depends on its place in `values` alone, so
/// the result is the same for any threads or scheduling.
pub fn add_moments(values: &[f64], shift: f64, sums: &mut [f64; 2], range: &mut [f64; 2]) {
    let mut ways = [[0.0; WAYS]; 2];
    add_to_ways(values, 0, shift, &mut ways, range);
    for (sum, ways) in sums.iter_mut().zip(&ways) {
        *sum += ways.iter().sum::<f64>();
    }
}

/// The interleaved sums of [`add_moments`] (Σ d and Σ d² per way, d = x − shift), with
/// `values` the values from place `at` on of a longer run whose earlier ones are in
/// `ways`: the sums come out the same as over the whole run at once. The smallest and
/// largest are added to `range`.
fn add_to_ways(values: &[f64], at: usize, shift: f64, ways: &mut [[f64; WAYS]; 2], range: &mut [f64; 2]) {
    // Up to the next place that starts a way's turn, one value at a time.
    let lead = ((WAYS - at % WAYS) % WAYS).min(values.len());
    let mut acc = [ways[0], ways[1], [range[0]; WAYS], [range[1]; WAYS]];
    for (l, &v) in values[..lead].iter().enumerate() {
        add_to_way(&mut acc, (at + l) % WAYS, v, shift);
    }
    let values = &values[lead..];
    let whole = values.len() / WAYS * WAYS;
    accumulate_ways(&values[..whole], shift, &mut acc);
    for (l, &v) in values[whole..].iter().enumerate() {
        add_to_way(&mut acc, l, v, shift);
    }
    let [s1, s2, lo, hi] = acc;
    *ways = [s1, s2];
    range[0] = lo.into_iter().fold(range[0], f64::min);
    range[1] = hi.into_iter().fold(range[1], f64::max);
}

/// The accumulators of [`add_moments`] (Σ d, Σ d², min, max per way, d = x − shift) over
/// `values`, whose length is a multiple of [`WAYS`]. A function of its own, compiled for
/// AVX-512, AVX2 and baseline x86-64 and chosen at run time: each update is then one
/// vector instruction (inside `add_moments`, whose sums over the ways read every way
/// alone, the compiler kept all of it scalar). Every variant gives the same bits. The
/// accumulators are borrowed, not passed by value: a cell's visit may bring a few dozen
/// values, and the copy of their 256 bytes in and out through the dispatch took 0.8 % of a
/// two-plane flexible vehicle's run.
#[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2+avx"))]
fn accumulate_ways(values: &[f64], shift: f64, acc: &mut [[f64; WAYS]; 4]) {
    for chunk in values.chunks_exact(WAYS) {
        let v: &[f64; WAYS] = chunk.try_into().expect("WAYS values");
        for (l, &v) in v.iter().enumerate() {
            add_to_way(acc, l, v, shift);
        }
    }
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

/// Fractional bits of [`MomentSums`] below a cell's scale: its sums are kept to
/// 2^−60 of the scale (of its square for the squares), far below the rounding of the f64
/// sums they come from, with room for sums of 2^67 times the scale (its square).
const FRACTION_BITS: i32 = 60;
/// Bounds of a cell's scale exponent, so that every power of two the fixed point uses
/// (down to 2^(2·e − 60)) is a normal f64.
const SCALE_EXPONENTS: std::ops::RangeInclusive<i32> = -480..=480;

/// 2^k for `k` in the normal range.
fn pow2(k: i32) -> f64 {
    debug_assert!((-1022..=1023).contains(&k));
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// The exponent e with |x| < 2^e (x finite and non-zero), clamped to [`SCALE_EXPONENTS`].
pub fn scale_exponent(x: f64) -> i32 {
    let biased = ((x.abs().to_bits() >> 52) & 0x7ff) as i32;
    // A subnormal is below 2^−1022, far below the clamp.
    (biased - 1022).clamp(*SCALE_EXPONENTS.start(), *SCALE_EXPONENTS.end())
}

/// `x` as a multiple of 2^`lsb`, truncated; `None` where it does not fit 127 bits.
fn fixed(x: f64, lsb: i32) -> Option<i128> {
    let y = x * pow2(-lsb);
    (y.abs() < pow2(126)).then_some(y as i128)
}

/// Every cell's moment sums and range over the winds added so far.
///
/// Each [`MomentsMut::add`] sums its values in f64 as [`add_moments`] does (in an order
/// fixed by their places in the slice), then rounds the two sums to fixed point at the cell's scale
/// exponent e: Σ(x − shift) to a multiple of 2^(e − 60), Σ(x − shift)² of 2^(2e − 60).
/// The fixed-point sums are integers, so adding them, and merging workers, shards or
/// resumed partials, is exact and the same in any order. A sum beyond the fixed point's
/// room (2^67 times the scale, which only a value some 10^10 times the pilot's spread
/// reaches) marks the cell, and the run refuses to report its moments
/// ([`Self::summary`]).
#[derive(Debug, Clone, PartialEq)]
pub struct MomentSums {
    /// Per cell: Σ(x − shift) in units of 2^(e − 60), Σ(x − shift)² in 2^(2e − 60).
    pub sums: Vec<[i128; 2]>,
    /// Per cell: smallest and largest value.
    pub range: Vec<[f64; 2]>,
    /// Per cell: whether a sum overflowed the fixed point.
    pub overflowed: Vec<bool>,
}

impl MomentSums {
    /// No values yet, for `cells` cells.
    pub fn new(cells: usize) -> MomentSums {
        MomentSums {
            sums: vec![[0; 2]; cells],
            range: vec![[f64::INFINITY, f64::NEG_INFINITY]; cells],
            overflowed: vec![false; cells],
        }
    }

    /// Every cell's sums, borrowed, to be split among the workers that add to them.
    pub fn as_mut(&mut self) -> MomentsMut<'_> {
        MomentsMut { sums: &mut self.sums, range: &mut self.range, overflowed: &mut self.overflowed }
    }

    /// Add `other`'s sums and ranges (of the same cells and scales).
    pub fn merge(&mut self, other: &MomentSums) {
        for cell in 0..self.sums.len() {
            for k in 0..2 {
                match self.sums[cell][k].checked_add(other.sums[cell][k]) {
                    Some(s) => self.sums[cell][k] = s,
                    None => self.overflowed[cell] = true,
                }
            }
            self.overflowed[cell] |= other.overflowed[cell];
            self.range[cell][0] = self.range[cell][0].min(other.range[cell][0]);
            self.range[cell][1] = self.range[cell][1].max(other.range[cell][1]);
        }
    }

    /// The [`Summary`] of `cell`'s `n` values (added with `shift` and `exponent`), or
    /// `None` where its sums overflowed.
    pub fn summary(&self, cell: usize, shift: f64, exponent: i32, n: u64) -> Option<Summary> {
        if self.overflowed[cell] {
            return None;
        }
        let [s1, s2] = self.sums[cell];
        let s1 = s1 as f64 * pow2(exponent - FRACTION_BITS);
        let s2 = s2 as f64 * pow2(2 * exponent - FRACTION_BITS);
        let [min, max] = self.range[cell];
        Some(Summary::of_sums(min, max, shift, s1, s2, n))
    }
}

/// The moment sums of consecutive cells, borrowed from a [`MomentSums`] (cells numbered
/// from the first), so that workers add to disjoint cells of one set.
#[derive(Debug)]
pub struct MomentsMut<'a> {
    sums: &'a mut [[i128; 2]],
    range: &'a mut [[f64; 2]],
    overflowed: &'a mut [bool],
}

impl<'a> MomentsMut<'a> {
    /// The first `cells` cells and the rest.
    pub fn split_at(self, cells: usize) -> (MomentsMut<'a>, MomentsMut<'a>) {
        let (sums, more_sums) = self.sums.split_at_mut(cells);
        let (range, more_range) = self.range.split_at_mut(cells);
        let (overflowed, more_overflowed) = self.overflowed.split_at_mut(cells);
        (
            MomentsMut { sums, range, overflowed },
            MomentsMut { sums: more_sums, range: more_range, overflowed: more_overflowed },
        )
    }

    /// Add `values` of `cell`, whose sums are shifted by `shift` and kept at scale
    /// exponent `exponent` ([`scale_exponent`] of the cell's typical |x − shift|).
    pub fn add(&mut self, cell: usize, values: &[f64], shift: f64, exponent: i32) {
        self.add_part(cell, values, shift, exponent, Part { ways: &mut [[0.0; WAYS]; 2], at: 0, last: true });
    }

    /// Add `values` of `cell` as [`Self::add`] adds a longer run of which they are a
    /// part (see [`Part`]): the sums are those of [`Self::add`] with the whole run.
    pub fn add_part(&mut self, cell: usize, values: &[f64], shift: f64, exponent: i32, part: Part<'_>) {
        let Part { ways, at, last } = part;
        add_to_ways(values, at, shift, ways, &mut self.range[cell]);
        if !last {
            return;
        }
        let sums = ways.map(|ways| 0.0 + ways.iter().sum::<f64>());
        *ways = [[0.0; WAYS]; 2];
        let lsb = [exponent - FRACTION_BITS, 2 * exponent - FRACTION_BITS];
        for k in 0..2 {
            match fixed(sums[k], lsb[k]).and_then(|s| self.sums[cell][k].checked_add(s)) {
                Some(s) => self.sums[cell][k] = s,
                None => self.overflowed[cell] = true,
            }
        }
    }
}

/// Where some values of a cell fall in the run of values its moment sums are added from
/// in one f64 sum (those of a batch, see [`crate::reduce::staged::Staged`]), when the
/// run is counted in parts: the run's f64 sums so far, which `ways` carries from part to
/// part (all zero before the first), the values of the run before these (`at`), and
/// whether these are its last, after which its sums are added in fixed point.
#[derive(Debug)]
pub struct Part<'a> {
    /// The interleaved sums (Σ d and Σ d² per way) of the run's values before these.
    pub ways: &'a mut Ways,
    /// Values of the run before these.
    pub at: usize,
    /// Whether these end the run.
    pub last: bool,
}

/// The interleaved f64 sums of a run of a cell's values (Σ d and Σ d² per way of
/// [`add_moments`]), carried from part to part of the run.
pub type Ways = [[f64; WAYS]; 2];

impl Summary {
    /// The summary of `n` values between `min` and `max` with Σ(x − shift) = `s1` and
    /// Σ(x − shift)² = `s2`.
    fn of_sums(min: f64, max: f64, shift: f64, s1: f64, s2: f64, n: u64) -> Summary {
        let nf = n as f64;
        Summary {
            min,
            max,
            mean: shift + s1 / nf,
            std: if n > 1 { ((s2 - s1 * s1 / nf) / (nf - 1.0)).max(0.0).sqrt() } else { f64::NAN },
        }
    }

    /// The summary of sorted `values`, shifted by their mean (two passes, in the sorted
    /// order, which does not depend on how the values were found).
    pub fn of_sorted(values: &[f64]) -> Summary {
        let n = values.len() as u64;
        let (Some(&min), Some(&max)) = (values.first(), values.last()) else {
            return Summary { min: f64::NAN, max: f64::NAN, mean: f64::NAN, std: f64::NAN };
        };
        let shift = values.iter().sum::<f64>() / n as f64;
        let mut sums = [0.0; 2];
        add_moments(values, shift, &mut sums, &mut [min, max]);
        Summary::of_sums(min, max, shift, sums[0], sums[1], n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The fixed-point sums give the same bits however the values are split and merged,
    /// and agree with a direct two-pass computation to about f64 rounding.
    #[test]
    fn moment_sums_are_the_same_in_any_order_and_accurate() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let values: Vec<f64> = (0..10_000).map(|_| 3.0e6 + 2.0e5 * rng.random::<f64>()).collect();
        let (shift, exponent) = (3.1e6, scale_exponent(2.0e5));
        let mut whole = MomentSums::new(1);
        for chunk in values.chunks(1000) {
            whole.as_mut().add(0, chunk, shift, exponent);
        }
        // Other splits, added to two accumulators and merged in the other order.
        let (mut a, mut b) = (MomentSums::new(1), MomentSums::new(1));
        for (i, chunk) in values.chunks(1000).enumerate().rev() {
            if i % 2 == 0 { a.as_mut().add(0, chunk, shift, exponent) } else { b.as_mut().add(0, chunk, shift, exponent) }
        }
        b.merge(&a);
        assert_eq!(b, whole);
        let got = whole.summary(0, shift, exponent, values.len() as u64).unwrap();
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let direct = Summary::of_sorted(&sorted);
        assert_eq!((got.min, got.max), (direct.min, direct.max));
        assert!((got.mean - direct.mean).abs() <= 1e-15 * direct.mean.abs() * 4.0, "{got:?} {direct:?}");
        assert!((got.std - direct.std).abs() <= 1e-12 * direct.std, "{got:?} {direct:?}");
        let uniform_std = 2.0e5 / 12f64.sqrt();
        assert!((direct.std - uniform_std).abs() < 0.02 * uniform_std);
    }

    /// A run added in parts of any lengths, its f64 sums carried from part to part, gives
    /// the bits of the run added at once (and so does its range).
    #[test]
    fn a_run_added_in_parts_is_the_run_added_whole() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let values: Vec<f64> = (0..1000).map(|_| 3.0e6 + 2.0e5 * rng.random::<f64>()).collect();
        let (shift, exponent) = (3.1e6, scale_exponent(2.0e5));
        let mut whole = MomentSums::new(1);
        whole.as_mut().add(0, &values, shift, exponent);
        for cuts in [vec![0, 1000], vec![0, 3, 8, 17, 500, 1000], vec![0, 999, 1000], vec![0, 0, 7, 7, 1000]] {
            let (mut parts, mut ways) = (MomentSums::new(1), Ways::default());
            for (i, w) in cuts.windows(2).enumerate() {
                let part = Part { ways: &mut ways, at: w[0], last: i + 2 == cuts.len() };
                parts.as_mut().add_part(0, &values[w[0]..w[1]], shift, exponent, part);
            }
            assert_eq!(parts, whole, "cut at {cuts:?}");
            assert_eq!(ways, Ways::default(), "the last part leaves nothing carried");
        }
    }

    /// A value far beyond the cell's scale overflows the fixed point: the cell has no
    /// summary instead of a wrong one, in itself and in what it is merged into.
    #[test]
    fn an_overflow_is_reported_not_wrapped() {
        let mut m = MomentSums::new(2);
        m.as_mut().add(0, &[1.0, 2.0], 1.5, scale_exponent(0.5));
        m.as_mut().add(1, &[1.0, 1.0e30], 1.5, scale_exponent(0.5));
        assert!(m.summary(0, 1.5, scale_exponent(0.5), 2).is_some());
        assert!(m.summary(1, 1.5, scale_exponent(0.5), 2).is_none());
        let mut total = MomentSums::new(2);
        total.merge(&m);
        assert!(total.summary(1, 1.5, scale_exponent(0.5), 2).is_none());
    }

    #[test]
    fn scale_exponent_bounds_the_value() {
        for x in [1.0e-9, 0.3, 1.0, 1.5, 2.0, 7.0e6, -4.0] {
            let e = scale_exponent(x);
            assert!(x.abs() < pow2(e) && x.abs() >= pow2(e - 1), "{x} {e}");
        }
        assert_eq!(scale_exponent(1e-300), -480);
        assert_eq!(scale_exponent(1e300), 480);
    }
}
