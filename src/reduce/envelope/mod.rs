//! Envelopes over time: statistics across the ensemble of each wind's maximum and minimum
//! inside each time window, per output ("cell" = output × window × {max, min}).
//!
//! Memory must not grow with N × windows, so values are not stored. Instead:
//!
//! - **Pilot.** [`PILOT_WINDS`] winds spread evenly over the ensemble's indices are
//!   simulated first and their cell values kept. If the ensemble is no larger, all of it is
//!   the pilot and every statistic is exact.
//! - **Exact tails.** A percentile whose rank lies within [`tail_max`] values of the
//!   sample's end (512, fewer in a layout of many cells; with 512, P99.865 of maxima for N
//!   up to about 370,000; for minima the lower tail) is exact: each cell keeps its largest
//!   (maxima) or smallest (minima) values. Only values beyond a floor are candidates: a
//!   pilot value (one of the cell's edges) with four times the pilot values beyond it that
//!   the tail needs, and 16 more, so that many times the tail's values lie beyond it (a
//!   shard keeps a few dozen values per cell instead of the whole tail size). Whether
//!   enough did is known from the counters (the floor is an edge); a level the values
//!   beyond the floor do not reach, which no realistic pilot leaves, is read from the bins
//!   like the others, with its rank error.
//! - **Brackets.** For the other percentiles q (for minima the lower tail 1 − q), the
//!   pilot gives a bracket around the q-quantile, wide enough (±(4σ + 2/P) in probability,
//!   σ = √(q(1−q)/P)) that the true quantile falls inside it. Overlapping brackets are
//!   joined. The pilot values inside a bracket are its edges, and each spacing between two
//!   of them is cut into equal bins, as many (1 to [`SUB_BINS`]) as its width against the
//!   neighbouring spacings says it needs for each bin to hold about [`bin_share`] of the
//!   sample. Bins therefore follow the distribution wherever the density is, also in a
//!   narrow spike of nearly equal values, and a cell needs about two counters per pilot
//!   value in its brackets. A value the pilot holds more than once (an atom,
//!   such as an exactly zero response) gets a bin of its own. The main pass counts values
//!   per bin and per gap below, between and above the brackets. An atom holding at least
//!   [`BIG_ATOM`] pilot values (in windows that most winds leave unloaded, the zero
//!   response of every wind that is calm there) is taken out of its bracket, which ends at
//!   it and goes on after it: its values are then counted like a gap's, from the
//!   comparisons with the bracket ends, instead of searched one by one.
//! - **Query.** The percentile at numpy's rank r = q(N−1) is read from the cumulative
//!   counts and placed inside its bin (clipped to the cell's min and max) by rank. The
//!   true order statistic lies in the same bin, so the rank error is at most that bin's
//!   count, which is reported with every row (`rank_error`, as a fraction of N; zero where
//!   exact, and where every value of the bin is the same number). Tests against exact
//!   sorting keep it below 0.001 at N = 20,000.
//! - **Determinism.** Counts are integers and tails keep the same multiset of values
//!   whatever the order of pushes and merges, so both merge the same in any order.
//!   Mean and standard deviation come from sums of `x − shift` and `(x − shift)²`
//!   (shift = the pilot mean, for accuracy) held in fixed point at a scale the pilot
//!   gives ([`MomentSums`]): integers too, so they merge the same in any order, in 48
//!   bytes per cell whatever the number of winds.

mod counters;
mod counting;
mod held;
mod layout;
mod pilot;
mod quantiles;
mod shards;
mod tails;

pub use counters::add_low;
pub use counting::CountScratch;
pub use held::Pending;
pub use layout::CellLayout;
pub use pilot::{PilotChunk, PilotValues, passes as pilot_passes};
pub use shards::{CellsMut, CountShards};
pub use tails::Tail;

use std::sync::Arc;

use crate::reduce::moments::{MomentSums, Summary};
use crate::reduce::percentile_sorted;
use crate::schema::Extreme;

/// Winds in the pilot.
pub const PILOT_WINDS: u64 = 2048;
/// Most bins per spacing between two consecutive pilot values inside a bracket.
pub const SUB_BINS: usize = 8;
/// The rank error each quantile read from the bins is held to, as a share of the sample.
const RANK_ERROR_SHARE: f64 = 0.001;

/// The share of an ensemble of `winds` that a bin inside a bracket is cut to hold. At
/// most 0.4 of [`RANK_ERROR_SHARE`], a margin for the error of the density read from the
/// pilot's spacings (see `layout::bins_of_spacing`). A bin's count varies by about √λ
/// around its expected count λ, which matters in small ensembles and over the hundreds of
/// thousands of quantiles a large model reads: the share is cut further where needed, so
/// that λ, five standard deviations and the one value the quantile itself is stay within
/// the rank error (λ + 5√λ + 1 ≤ 0.001·N; three were exceeded once in 33,600 reads of the
/// default config at N = 20,000).
pub(super) fn bin_share(winds: u64) -> f64 {
    let allowed = RANK_ERROR_SHARE * winds as f64 - 1.0;
    if allowed <= 0.0 {
        return 0.0;
    }
    // λ + 5√λ = allowed, solved for √λ.
    let root = (-5.0 + (25.0 + 4.0 * allowed).sqrt()) / 2.0;
    (root * root / winds as f64).min(0.4 * RANK_ERROR_SHARE)
}
/// Largest tail (values from the sample's end) kept exactly per cell.
pub const TAIL_MAX: u64 = 512;
/// Most bytes the exact tails of all cells may take together: a tail value costs
/// [`TAIL_VALUE_BYTES`].
const TAIL_BYTES: u64 = 128 << 20;
/// Bytes a cell holds per value of its exact tail: an f64, and the quarter more room a
/// tail keeps before it is cut back (`tails::room`).
const TAIL_VALUE_BYTES: u64 = 10;

/// Largest tail kept exactly per cell in a layout of `cells` cells: [`TAIL_MAX`], fewer
/// where the tails of every cell would pass [`TAIL_BYTES`]. On the flexible two-plane
/// vehicle (85,120 cells) this is 157 values, so P99.865 is exact up to about 116,000
/// winds; with 512 a run of 50,000 winds kept P99 exact too, in 436 MB of tails, and
/// peaked at 1,254 MiB against 1,000 at 100,000 winds. A level beyond it is bracketed,
/// with its rank error.
pub fn tail_max(cells: usize) -> u64 {
    (TAIL_BYTES / (cells.max(1) as u64 * TAIL_VALUE_BYTES)).clamp(1, TAIL_MAX)
}
/// Pilot values an atom must hold to be taken out of its bracket: it saves a search for
/// each of its values, and costs two more bracket ends to compare every value with.
pub const BIG_ATOM: usize = PILOT_WINDS as usize / 16;

/// The extreme `cell` holds. Cells are numbered `(window · E + envelope output) · 2 +
/// {0 max, 1 min}` ([`cell_index`]), the order in which the propagation kernel writes
/// each window's extremes.
pub fn cell_extreme(cell: usize) -> Extreme {
    if cell % 2 == 0 { Extreme::Max } else { Extreme::Min }
}

/// The cell of `extreme` of envelope output `output` (of `outputs`) in `window`.
pub fn cell_index(window: usize, output: usize, outputs: usize, extreme: Extreme) -> usize {
    let side = match extreme {
        Extreme::Max => 0,
        Extreme::Min => 1,
    };
    (window * outputs + output) * 2 + side
}

/// Levels (probabilities) whose quantiles a cell of `extreme` needs, increasing: q for
/// maxima, 1 − q for minima.
pub fn levels(percentiles: &[f64], extreme: Extreme) -> Vec<f64> {
    let mut l: Vec<f64> = percentiles.iter().map(|&q| extreme.level(q)).collect();
    l.sort_by(f64::total_cmp);
    l
}

/// Values a tail must hold for level q to be exact in a sample of n: the order
/// statistics around rank q(n−1), counted from the cell's own end.
fn tail_size(q: f64, n: u64, extreme: Extreme) -> u64 {
    let rank = q * (n as f64 - 1.0);
    let from_end = match extreme {
        Extreme::Min => rank.ceil(),
        Extreme::Max => (n as f64 - 1.0) - rank.floor(),
    };
    from_end as u64 + 1
}

/// Counters, tails and moment sums of some winds, mergeable in any order.
#[derive(Debug, Clone)]
pub struct EnvelopeCounts {
    /// Flat counters, cell after cell as the [`CellLayout`] numbers them, their low 16
    /// bits: a counter's true count adds 65,536 for each time its cell's `wraps` hold it
    /// ([`Self::cell_counts`]).
    pub counts: Vec<u16>,
    /// Per cell, its counters (numbered from its first) that wrapped past the low bits,
    /// one entry per wrap, sorted.
    pub wraps: Vec<Vec<u16>>,
    /// Exact tails per cell.
    pub tails: Vec<Tail>,
    /// Moment sums and ranges per cell.
    pub moments: MomentSums,
}

impl EnvelopeCounts {
    /// Add `other`'s counts and tails, side by side on the current pool.
    pub fn merge(&mut self, other: &EnvelopeCounts, layout: &CellLayout) {
        use rayon::prelude::*;
        self.merge_counters(other, layout);
        self.tails.par_iter_mut().zip(&other.tails).enumerate().for_each(|(cell, (a, b))| {
            a.push_all(&b.values, layout.tail[cell] as usize);
        });
        self.moments.merge(&other.moments);
    }
}

/// Envelope values of a run: every value (small ensembles) or the sketch.
pub enum EnvelopeData {
    /// Every cell's values, sorted.
    Exact(Vec<Vec<f64>>),
    /// Brackets and counts.
    Sketch {
        /// Where values were counted.
        layout: Arc<CellLayout>,
        /// The counts and exact tails of every wind.
        counts: EnvelopeCounts,
    },
}

impl EnvelopeData {
    /// The smallest, largest, mean and standard deviation of `cell`'s `n` values; `None`
    /// where its moment sums overflowed (see [`MomentSums`]).
    pub fn summary(&self, cell: usize, n: u64) -> Option<Summary> {
        match self {
            EnvelopeData::Exact(values) => Some(Summary::of_sorted(&values[cell])),
            EnvelopeData::Sketch { layout, counts } => {
                counts.moments.summary(cell, layout.shift[cell], layout.moment_exponent[cell], n)
            }
        }
    }

    /// The `percentiles` (increasing) of `cell`, in their order, over its `n` values whose
    /// smallest and largest are `range`, and the largest bound on their rank errors (a
    /// number of values; 0 where exact). For a minima cell percentile q is read at 1 − q.
    pub fn percentiles(&self, cell: usize, percentiles: &[f64], n: u64, range: [f64; 2]) -> (Vec<f64>, u64) {
        let extreme = cell_extreme(cell);
        let levels = levels(percentiles, extreme);
        let quantiles: Vec<(f64, u64)> = match self {
            EnvelopeData::Exact(values) => levels.iter().map(|&q| (percentile_sorted(&values[cell], q), 0)).collect(),
            EnvelopeData::Sketch { layout, counts } => layout.quantiles(cell, counts, n, range, &levels),
        };
        let worst = quantiles.iter().fold(0, |worst, &(_, bound)| worst.max(bound));
        let mut values: Vec<f64> = quantiles.into_iter().map(|(v, _)| v).collect();
        // `levels` sorts: for minima the highest percentile comes first.
        if extreme == Extreme::Min {
            values.reverse();
        }
        (values, worst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, LogNormal, Normal};

    /// The exact tails of all cells stay within their bytes: few cells keep tails of up to
    /// 512 values; W2's 85,120 cells 157, so P99.865 at 100,000 winds (136 values) stays
    /// exact and P99 at 50,000 winds (501) is bracketed.
    #[test]
    fn exact_tails_of_all_cells_stay_within_their_bytes() {
        assert_eq!(tail_max(8_400), TAIL_MAX);
        assert_eq!(tail_max(85_120), 157);
        assert_eq!(tail_size(0.99865, 100_000, Extreme::Max), 136);
        assert_eq!(tail_size(0.99, 50_000, Extreme::Max), 501);
        for cells in [0, 1, 1_000, 85_120, 1 << 20, 1 << 30] {
            let k = tail_max(cells);
            assert!((1..=TAIL_MAX).contains(&k), "{cells} cells: {k}");
            assert!(k == 1 || k * cells as u64 * TAIL_VALUE_BYTES <= TAIL_BYTES, "{cells} cells: {k}");
        }
    }

    /// Rank of `v` among sorted `x` (positions of values ≤ v and < v bracket it).
    fn rank_error(sorted: &[f64], v: f64, rank: f64) -> f64 {
        let below = sorted.partition_point(|&x| x < v) as f64;
        let at_or_below = sorted.partition_point(|&x| x <= v) as f64;
        if rank < below {
            below - rank
        } else if rank > at_or_below {
            rank - at_or_below
        } else {
            0.0
        }
    }

    /// Checks every level of a max and a min cell against sorting: the reported bound
    /// never understates the true rank error, and for `continuous` samples both stay
    /// within 0.001·N.
    fn check(name: &str, values: Vec<f64>, continuous: bool) {
        let n = values.len() as u64;
        let percentiles = [0.5, 0.9, 0.95, 0.99, 0.99865];
        // One "max" cell and one "min" cell over the same values.
        let pilot = values[..PILOT_WINDS as usize].to_vec();
        let layout = CellLayout::from_pilot(vec![pilot.clone(), pilot], &percentiles, n);
        // Bins are cut where the pilot's spacings say they are needed: about two counters
        // per edge where the density is smooth (eight everywhere would be uniform bins).
        if continuous {
            let per_edge = layout.counters() as f64 / layout.edges.len() as f64;
            assert!(per_edge < 3.0, "{name}: {per_edge:.2} counters per edge");
        }
        // Pushed in blocks of 1000 and 64 into two accumulators (as two shards of a plan
        // would, each holding values and bins back across blocks), then merged.
        let mut groups = [layout.empty(), layout.empty()];
        let mut pending = [Pending::new(&layout), Pending::new(&layout)];
        {
            let mut cells: Vec<CellsMut> =
                groups.iter_mut().zip(&mut pending).map(|(acc, pending)| CellsMut::new(acc, pending)).collect();
            let mut scratch = CountScratch::default();
            let (large, small) = values.split_at(values.len() / 2);
            let blocks = large.chunks(1000).chain(small.chunks(64));
            for (b, block) in blocks.enumerate() {
                cells[b % 2].count(&layout, 0, block, &mut scratch);
                cells[b % 2].count(&layout, 1, block, &mut scratch);
            }
            for c in &mut cells {
                c.add_held(&layout);
            }
        }
        let [mut acc, odd] = groups;
        acc.merge(&odd, &layout);
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let range = [sorted[0], sorted[sorted.len() - 1]];
        for (cell, extreme) in [(0, Extreme::Max), (1, Extreme::Min)] {
            let levels = levels(&percentiles, extreme);
            let quantiles = layout.quantiles(cell, &acc, n, range, &levels);
            for (&q, &(v, bound)) in levels.iter().zip(&quantiles) {
                let rank = q * (n as f64 - 1.0);
                let err = rank_error(&sorted, v, rank);
                let exact = percentile_sorted(&sorted, q);
                if bound == 0 {
                    assert_eq!(v, exact, "{name} q={q}: an exact tail differs from sorting");
                }
                assert!(err <= bound as f64 + 1.0, "{name} q={q}: error {err} above bound {bound}");
                if continuous {
                    assert!(
                        err <= 0.001 * n as f64,
                        "{name} q={q}: rank error {err} of {n} (estimate {v}, exact {exact})"
                    );
                    assert!((bound as f64) <= 0.001 * n as f64, "{name} q={q}: bound {bound} of {n}");
                }
            }
        }
    }

    #[test]
    fn rank_error_within_a_thousandth_against_sorting() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 20_000;
        let normal = Normal::new(3e7, 4e6).unwrap();
        check("normal", (0..n).map(|_| normal.sample(&mut rng)).collect(), true);
        let skewed = LogNormal::new(0.0, 0.8).unwrap();
        check("lognormal", (0..n).map(|_| skewed.sample(&mut rng)).collect(), true);
        let bimodal: Vec<f64> =
            (0..n).map(|i| if i % 3 == 0 { normal.sample(&mut rng) } else { -normal.sample(&mut rng) }).collect();
        check("bimodal", bimodal, true);
        // Heavy ties (a few distinct values): bins are wide in rank, and the bound says so.
        check("ties", (0..n).map(|_| (normal.sample(&mut rng) / 1e6).round()).collect(), false);
        let heavy = LogNormal::new(0.0, 2.0).unwrap();
        check("heavy tail", (0..n).map(|_| heavy.sample(&mut rng)).collect(), true);
        // A narrow spike of nearly equal values holding 8 % of the sample at the median,
        // as in windows where many winds barely load the vehicle: bins follow the pilot
        // into the spike.
        let spike: Vec<f64> = (0..n)
            .map(|i| if i % 25 < 2 { normal.sample(&mut rng) * 1e-9 } else { normal.sample(&mut rng) - 3e7 })
            .collect();
        check("spike", spike, true);
        // An atom: a quarter of the values exactly zero. Its own bin makes the quantiles
        // inside it exact.
        let atom: Vec<f64> = (0..n).map(|i| if i % 4 == 1 { 0.0 } else { normal.sample(&mut rng) - 3e7 }).collect();
        check("atom", atom, true);
    }

    /// Counters past 16 bits: 140,000 values each in the gap below the brackets, in a bin
    /// of the median's bracket and in an atom's bin there (each half of them wrapping in
    /// each of two accumulators, and carrying once more when the halves merge) give the
    /// true counts of a plain sum of accumulators that never wrap, in either merge order,
    /// and quantiles within their bounds against sorting.
    #[test]
    fn counters_past_sixteen_bits_keep_their_true_counts() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let normal = Normal::new(0.0, 1.0).unwrap();
        // 2 % zeros: an atom with a bin of its own (fewer than BIG_ATOM pilot values).
        let mut values: Vec<f64> =
            (0..100_000).map(|i| if i % 100 < 2 { 0.0 } else { normal.sample(&mut rng) }).collect();
        let pilot = values[..PILOT_WINDS as usize].to_vec();
        let mut sorted_pilot = pilot.clone();
        sorted_pilot.sort_by(f64::total_cmp);
        // Below the zeros, inside the median's bracket.
        let inside = (sorted_pilot[960] + sorted_pilot[961]) / 2.0;
        for _ in 0..140_000 {
            values.extend([-1e3, inside, 0.0]);
        }
        let n = values.len() as u64;
        let layout = CellLayout::from_pilot(vec![pilot], &[0.5, 0.9], n);
        let mut scratch = CountScratch::default();
        // The gap's values are not searched, the others are (counted through the held bins;
        // a visit of more values than a cell holds back is searched at once).
        for (v, searched) in [(-1e3, 0), (inside, 200), (0.0, 200)] {
            CellsMut::new(&mut layout.empty(), &mut Pending::new(&layout)).count(&layout, 0, &[v; 200], &mut scratch);
            assert_eq!(scratch.found.len(), searched, "{v}");
        }
        let counted = |values: &[f64]| {
            let (mut acc, mut pending) = (layout.empty(), Pending::new(&layout));
            let mut cells = CellsMut::new(&mut acc, &mut pending);
            for block in values.chunks(10_000) {
                cells.count(&layout, 0, block, &mut CountScratch::default());
            }
            cells.add_held(&layout);
            acc
        };
        // Parts of 40,000 values: no counter of one reaches 65,536.
        let mut plain = vec![0u64; layout.counters()];
        for part in values.chunks(40_000) {
            let acc = counted(part);
            assert!(acc.wraps[0].is_empty());
            for (sum, c) in plain.iter_mut().zip(acc.cell_counts(&layout, 0)) {
                *sum += c;
            }
        }
        let (even, odd): (Vec<f64>, Vec<f64>) = values.chunks(2).map(|p| (p[0], p[1])).unzip();
        let halves = [counted(&even), counted(&odd)];
        assert!(halves.iter().all(|h| h.wraps[0].len() == 3), "each half wraps three counters once");
        let mut merged = halves[0].clone();
        merged.merge(&halves[1], &layout);
        let mut other_way = halves[1].clone();
        other_way.merge(&halves[0], &layout);
        assert_eq!(merged.cell_counts(&layout, 0), plain);
        assert_eq!((&merged.counts, &merged.wraps), (&other_way.counts, &other_way.wraps));
        assert_eq!(merged.wraps[0].len(), 6, "three counters of 140,000 values or more wrap twice");
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let range = [sorted[0], sorted[sorted.len() - 1]];
        for (&q, &(v, bound)) in [0.5, 0.9].iter().zip(&layout.quantiles(0, &merged, n, range, &[0.5, 0.9])) {
            let err = rank_error(&sorted, v, q * (n as f64 - 1.0));
            assert!(err <= bound as f64 + 1.0, "q={q}: error {err} above bound {bound}");
        }
    }

    /// Where every percentile of a cell is counted in brackets its tail keeps no values,
    /// and pushing, merging and saving such a tail (as a checkpoint does) keep none.
    #[test]
    fn a_tail_of_no_values_keeps_none() {
        for extreme in [Extreme::Max, Extreme::Min] {
            let mut tail = tails::Tail::new(extreme, 0.0);
            tail.push_all(&[3.0, -2.0, 0.0, 7.5, -9.0], 0);
            assert!(tail.values.is_empty(), "{extreme:?}: {:?}", tail.values);
            tail.merge_most_extreme_first([8.0, -8.0], 0);
            assert_eq!(tail.most_extreme(0), Vec::<f64>::new(), "{extreme:?}");
        }
    }

    /// A pilot unlike the rest of the ensemble (its values far above all others) puts a
    /// maxima tail's floor so high that fewer values than P99 needs lie beyond it: P99 is
    /// then read from the bins, with a rank error bound that holds, while P99.865, which
    /// the values beyond the floor reach, stays exact, and so do the minima's tails.
    #[test]
    fn tails_short_of_their_floor_fall_back_to_the_bins() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (high, low) = (Normal::new(10.0, 1.0).unwrap(), Normal::new(0.0, 1.0).unwrap());
        let n = 20_000u64;
        let values: Vec<f64> =
            (0..n).map(|i| if i < PILOT_WINDS { high.sample(&mut rng) } else { low.sample(&mut rng) }).collect();
        let percentiles = [0.5, 0.9, 0.95, 0.99, 0.99865];
        let pilot = values[..PILOT_WINDS as usize].to_vec();
        let layout = CellLayout::from_pilot(vec![pilot.clone(), pilot], &percentiles, n);
        let (mut acc, mut pending) = (layout.empty(), Pending::new(&layout));
        let mut cells = CellsMut::new(&mut acc, &mut pending);
        cells.count(&layout, 0, &values, &mut CountScratch::default());
        cells.count(&layout, 1, &values, &mut CountScratch::default());
        cells.add_held(&layout);
        let beyond = layout.beyond_floor(0, &acc.cell_counts(&layout, 0));
        assert!(beyond < 201, "the maxima floor leaves P99's 201 values short");
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let range = [sorted[0], sorted[sorted.len() - 1]];
        for (cell, extreme) in [(0, Extreme::Max), (1, Extreme::Min)] {
            let is_min = extreme == Extreme::Min;
            let levels = levels(&percentiles, extreme);
            for (&q, &(v, bound)) in levels.iter().zip(&layout.quantiles(cell, &acc, n, range, &levels)) {
                let err = rank_error(&sorted, v, q * (n as f64 - 1.0));
                assert!(err <= bound as f64 + 1.0, "q={q}: error {err} above bound {bound}");
                let exact = percentile_sorted(&sorted, q);
                // The tail levels: P99 and P99.865 (for minima, their mirrors near 0).
                let tail_level = if is_min { q < 0.02 } else { q > 0.98 };
                if !is_min && q == 0.99 {
                    assert!(bound > 0, "P99 of maxima cannot be exact here");
                } else if tail_level {
                    assert_eq!((v, bound), (exact, 0), "q={q} (min: {is_min}) is exact");
                }
            }
        }
    }

    /// A big atom at the median (the zero response of the three fifths of the winds that
    /// are calm in a window) is taken out of its bracket: its values are counted without
    /// a search, and the median is exact. An atom below [`BIG_ATOM`] stays in its bracket.
    #[test]
    fn big_atoms_are_counted_without_a_search() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let sample = |zeros_in_100: usize, n: usize, rng: &mut ChaCha8Rng| -> Vec<f64> {
            (0..n).map(|i| if i % 100 < zeros_in_100 { 0.0 } else { normal.sample(rng) }).collect()
        };
        let n = 10_000;
        let values = sample(60, n, &mut rng);
        let layout = CellLayout::from_pilot(vec![values[..PILOT_WINDS as usize].to_vec()], &[0.5, 0.9], n as u64);
        let (mut acc, mut pending, mut scratch) = (layout.empty(), Pending::new(&layout), CountScratch::default());
        let mut cells = CellsMut::new(&mut acc, &mut pending);
        cells.count(&layout, 0, &[0.0; 1000], &mut scratch);
        assert!(scratch.found.is_empty(), "{} zeros searched", scratch.found.len());
        cells.count(&layout, 0, &values, &mut scratch);
        cells.add_held(&layout);
        let quantiles = layout.quantiles(0, &acc, (n + 1000) as u64, [-5.0, 5.0], &[0.5]);
        assert_eq!(quantiles, vec![(0.0, 0)]);
        // Two zeros in a hundred: 42 of the pilot's values, fewer than BIG_ATOM.
        let small = sample(2, n, &mut rng);
        let pilot = &small[..PILOT_WINDS as usize];
        assert!(pilot.iter().filter(|&&v| v == 0.0).count() < BIG_ATOM);
        let layout = CellLayout::from_pilot(vec![pilot.to_vec()], &[0.5, 0.9], n as u64);
        CellsMut::new(&mut layout.empty(), &mut Pending::new(&layout)).count(&layout, 0, &[0.0; 1000], &mut scratch);
        assert_eq!(scratch.found.len(), 1000, "a small atom's values are searched");
    }

    /// The bins' share: the margin below the rank error in large ensembles, and in smaller
    /// ones the share whose count with five standard deviations and the quantile's own
    /// value just meets it; none (the most bins) where even one value exceeds it.
    #[test]
    fn bins_are_cut_finer_in_small_ensembles() {
        assert_eq!(bin_share(100_000), 0.0004);
        assert_eq!(bin_share(1_000_000), 0.0004);
        for n in [2_000u64, 3_000, 10_000, 20_000] {
            let lambda = bin_share(n) * n as f64;
            assert!((lambda + 5.0 * lambda.sqrt() + 1.0 - 0.001 * n as f64).abs() < 1e-9, "N = {n}: λ = {lambda}");
        }
        assert!(bin_share(20_000) < 0.0004 && bin_share(3_000) < bin_share(20_000));
        assert_eq!(bin_share(1_000), 0.0);
    }

    /// A layout made from the pilot in passes, each holding the next range of cells, is
    /// the layout made from the whole pilot at once (its edges, counters, tails and moment
    /// scales: a cell whose pilot values are all zero takes the widest scale of every pass).
    #[test]
    fn a_pilot_in_passes_gives_the_layout_of_the_whole() {
        use pilot::{PilotChunk, SEGMENT_CELLS};
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let (cells, winds) = (2 * SEGMENT_CELLS + 5, 300);
        // Cell c of wind w, the last cells all zero; lanes of 4, as the kernel lays them out.
        let value = |c: usize, rng: &mut ChaCha8Rng| if c + 3 < cells { (c % 7) as f64 * normal.sample(rng) } else { 0.0 };
        let values: Vec<Vec<f64>> = (0..cells).map(|c| (0..winds).map(|_| value(c, &mut rng)).collect()).collect();
        let whole = CellLayout::from_pilot(values.clone(), &[0.5, 0.9, 0.99865], 50_000);
        let pass = |range: std::ops::Range<usize>| {
            let mut chunk = PilotChunk::new(range.clone(), winds);
            for w in (0..winds).step_by(4) {
                let lane = |c: usize, l: usize| values[c].get(w + l).copied().unwrap_or(0.0);
                let lanes: Vec<f64> = (0..cells).flat_map(|c| (0..4).map(move |l| lane(c, l))).collect();
                chunk.push_group(&lanes, 4, &vec![true; (winds - w).min(4)]);
            }
            PilotValues::from_chunks(range, vec![chunk])
        };
        let passes = [0..SEGMENT_CELLS, SEGMENT_CELLS..cells].map(pass);
        assert_eq!(CellLayout::from_pilot_passes(passes, &[0.5, 0.9, 0.99865], 50_000, cells), whole);
    }

    #[test]
    fn constant_cells_are_exact() {
        let pilot = vec![vec![0.0; PILOT_WINDS as usize]; 2];
        let layout = CellLayout::from_pilot(pilot, &[0.5, 0.9], 5000);
        let mut acc = layout.empty();
        let mut pending = Pending::new(&layout);
        let mut cells = CellsMut::new(&mut acc, &mut pending);
        cells.count(&layout, 0, &[0.0; 5000], &mut CountScratch::default());
        cells.add_held(&layout);
        assert_eq!(layout.quantiles(0, &acc, 5000, [0.0, 0.0], &[0.5, 0.9]), vec![(0.0, 0); 2]);
    }
}
