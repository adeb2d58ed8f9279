//! Envelopes over time: statistics across the ensemble of each wind's maximum and minimum
//! inside each time window, per output ("cell" = output × window × {max, min}).
//!
//! Memory must not grow with N × windows, so values are not stored. Instead:
//!
//! - **Pilot.** [`PILOT_WINDS`] winds spread evenly over the ensemble's indices are
//!   simulated first and their cell values kept. If the ensemble is no larger, all of it is
//!   the pilot and every statistic is exact.
//! - **Exact tails.** A percentile whose rank lies within [`TAIL_MAX`] values of the
//!   sample's end (P99.865 of maxima for N up to about 370,000; for minima the lower tail)
//!   is exact: each cell keeps its largest (maxima) or smallest (minima) values.
//! - **Brackets.** For the other percentiles q (for minima the lower tail 1 − q), the
//!   pilot gives a bracket of values around the q-quantile, wide enough (±(4σ + 2/P) in
//!   probability, σ = √(q(1−q)/P)) that the true quantile falls inside it. Overlapping
//!   brackets are joined. Each bracket is cut into [`BINS`] equal bins per percentile it
//!   holds, and the main pass counts values per bin and per gap between brackets.
//! - **Query.** The percentile at numpy's rank r = q(N−1) is read from the cumulative
//!   counts and placed inside its bin by rank. The true order statistic lies in the same
//!   bin, so the rank error is at most that bin's count, which is reported with every row
//!   (`rank_error`, as a fraction of N; zero where exact). Tests against exact sorting
//!   at N = 20,000 keep it below 0.001.
//! - **Determinism.** Counts are integers and tails keep the same multiset of values
//!   whatever the order of pushes and merges, so both merge the same in any order.
//!   Mean and standard deviation come from sums of `x − shift` and `(x − shift)²`
//!   (shift = the pilot mean, for accuracy) per block in wind order, merged in block order.

use crate::reduce::percentile_sorted;

/// Winds in the pilot.
pub const PILOT_WINDS: u64 = 2048;
/// Bins per percentile inside a bracket.
pub const BINS: usize = 512;
/// Largest tail (values from the sample's end) kept exactly per cell.
pub const TAIL_MAX: u64 = 512;

/// Levels (probabilities) whose quantiles a cell needs: q for maxima, 1 − q for minima.
pub fn levels(percentiles: &[f64], is_min: bool) -> Vec<f64> {
    let mut l: Vec<f64> = percentiles.iter().map(|&q| if is_min { 1.0 - q } else { q }).collect();
    l.sort_by(f64::total_cmp);
    l
}

/// Values a tail must hold for level q to be exact in a sample of n: the order
/// statistics around rank q(n−1), counted from the cell's own end.
fn tail_size(q: f64, n: u64, is_min: bool) -> u64 {
    let rank = q * (n as f64 - 1.0);
    let from_end = if is_min { rank.ceil() } else { (n as f64 - 1.0) - rank.floor() };
    from_end as u64 + 1
}

/// Where each cell counts its values, fixed from the pilot for an ensemble of `winds`.
/// Flat arrays, so that pushing touches few cache lines.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CellLayout {
    /// Ensemble size the layout was made for.
    pub winds: u64,
    /// Bracket edges of all cells, `[lo_0, hi_0, lo_1, hi_1, ...]` per cell, increasing.
    pub edges: Vec<f64>,
    /// Cell c's brackets are `edges[2·first_bracket[c] .. 2·first_bracket[c + 1]]`.
    pub first_bracket: Vec<u32>,
    /// Per bracket: its number of bins and the counter of its first bin.
    pub bracket_bins: Vec<(u32, u32)>,
    /// Per cell: the counter of its first gap (gaps: below, between and above brackets).
    pub first_gap: Vec<u32>,
    /// Exact tail size per cell (0: none).
    pub tail: Vec<u32>,
    /// Shift of each cell's moment sums (the pilot mean).
    pub shift: Vec<f64>,
    /// Total counters.
    pub counters: usize,
}

impl CellLayout {
    /// Layout from the pilot values of every cell (`pilot[cell]`, sorted in place); odd
    /// cells are minima.
    pub fn from_pilot(pilot: &mut [Vec<f64>], percentiles: &[f64], winds: u64) -> CellLayout {
        use rayon::prelude::*;
        // Each cell's brackets on its own (in parallel: sorting the pilot is most of it),
        // then laid out one after the other.
        let per_cell: Vec<(f64, u32, Vec<f64>, Vec<usize>)> = pilot
            .par_iter_mut()
            .enumerate()
            .map(|(cell, values)| Self::cell_brackets(values, percentiles, winds, cell % 2 == 1))
            .collect();
        let cells = per_cell.len();
        let mut layout = CellLayout {
            winds,
            edges: Vec::new(),
            first_bracket: Vec::with_capacity(cells + 1),
            bracket_bins: Vec::new(),
            first_gap: Vec::with_capacity(cells),
            tail: Vec::with_capacity(cells),
            shift: Vec::with_capacity(cells),
            counters: 0,
        };
        for (shift, tail, edges, bins) in per_cell {
            layout.shift.push(shift);
            layout.tail.push(tail);
            layout.first_bracket.push((layout.edges.len() / 2) as u32);
            layout.first_gap.push(layout.counters as u32);
            layout.counters += bins.len() + 1;
            layout.edges.extend(edges);
            for b in bins {
                layout.bracket_bins.push((b as u32, layout.counters as u32));
                layout.counters += b;
            }
        }
        layout.first_bracket.push((layout.edges.len() / 2) as u32);
        layout
    }

    /// One cell's moment shift, tail size, bracket edges and bins per bracket, from its
    /// pilot values (sorted in place).
    fn cell_brackets(values: &mut [f64], percentiles: &[f64], winds: u64, is_min: bool) -> (f64, u32, Vec<f64>, Vec<usize>) {
        values.sort_by(f64::total_cmp);
        let n = values.len() as f64;
        let shift = values.iter().sum::<f64>() / n;
        let mut tail = 0;
        // Intervals in probability, joined where they overlap.
        let mut intervals: Vec<(f64, f64, usize)> = Vec::new();
        for q in levels(percentiles, is_min) {
            let k = tail_size(q, winds, is_min);
            if k <= TAIL_MAX {
                tail = tail.max(k as u32);
                continue;
            }
            let half = 4.0 * (q * (1.0 - q) / n).sqrt() + 2.0 / n;
            let (a, b) = (q - half, q + half);
            match intervals.last_mut() {
                Some(last) if a <= last.1 => {
                    last.1 = b;
                    last.2 += 1;
                }
                _ => intervals.push((a, b, 1)),
            }
        }
        let mut edges = Vec::with_capacity(2 * intervals.len());
        let mut bins = Vec::with_capacity(intervals.len());
        let mut previous = f64::NEG_INFINITY;
        for (a, b, k) in intervals {
            let lo = percentile_sorted(values, a.max(0.0)).max(previous);
            let hi = percentile_sorted(values, b.min(1.0)).max(lo);
            previous = hi;
            edges.extend([lo, hi]);
            bins.push(BINS * k);
        }
        (shift, tail, edges, bins)
    }

    /// Empty counters and tails for this layout.
    pub fn empty(&self) -> EnvelopeCounts {
        EnvelopeCounts {
            counts: vec![0; self.counters],
            tails: (0..self.tail.len()).map(|cell| Tail::new(cell % 2 == 1)).collect(),
        }
    }

    /// Count `v` in `cell`: in the bin of the bracket holding it, or in the gap below,
    /// between or above the brackets; and in the cell's tail when it has one.
    #[inline]
    pub fn push(&self, cell: usize, v: f64, acc: &mut EnvelopeCounts) {
        let k = self.tail[cell] as usize;
        if k > 0 {
            acc.tails[cell].push(v, k);
        }
        let brackets = self.first_bracket[cell] as usize..self.first_bracket[cell + 1] as usize;
        let mut gap = 0;
        for b in brackets {
            let (lo, hi) = (self.edges[2 * b], self.edges[2 * b + 1]);
            if v < lo {
                break;
            }
            if v <= hi {
                let (bins, first) = self.bracket_bins[b];
                let bin = if hi > lo { (((v - lo) / (hi - lo)) * bins as f64) as usize } else { 0 };
                acc.counts[first as usize + bin.min(bins as usize - 1)] += 1;
                return;
            }
            gap += 1;
        }
        acc.counts[self.first_gap[cell] as usize + gap] += 1;
    }

    /// The q-quantile of `cell` (numpy's rank convention) over `n` values, and the bound
    /// on its rank error (a number of values; 0 where exact).
    pub fn quantile(&self, cell: usize, acc: &EnvelopeCounts, n: u64, q: f64) -> (f64, u64) {
        let is_min = cell % 2 == 1;
        if tail_size(q, n, is_min) <= self.tail[cell] as u64 {
            return (acc.tails[cell].quantile(q, n, self.tail[cell] as usize), 0);
        }
        let first = self.first_bracket[cell] as usize;
        let brackets = self.first_bracket[cell + 1] as usize - first;
        let gaps = self.first_gap[cell] as usize;
        let rank = q * (n as f64 - 1.0);
        let mut below = 0u64;
        for g in 0..=brackets {
            let gap = acc.counts[gaps + g] as u64;
            if rank < (below + gap) as f64 {
                // Inside a gap: the nearest edge, off by at most the gap's count.
                let at = if g == 0 { 2 * first } else { 2 * (first + g) - 1 };
                return (self.edges.get(at).copied().unwrap_or(f64::NAN), gap);
            }
            below += gap;
            if g == brackets {
                break;
            }
            let b = first + g;
            let (lo, hi) = (self.edges[2 * b], self.edges[2 * b + 1]);
            let (bins, first_bin) = self.bracket_bins[b];
            let width = (hi - lo) / bins as f64;
            for j in 0..bins as usize {
                let c = acc.counts[first_bin as usize + j] as u64;
                if c > 0 && rank < (below + c) as f64 {
                    let inside = ((rank - below as f64 + 0.5) / c as f64).min(1.0);
                    let bound = if width > 0.0 { c } else { 0 };
                    return (lo + (j as f64 + inside) * width, bound);
                }
                below += c;
            }
        }
        (f64::NAN, n)
    }
}

/// A cell's most extreme values (largest for maxima, smallest for minima), kept exactly:
/// candidates beyond the current threshold are appended, and when twice the tail size is
/// reached the buffer is cut back to the tail size by selection. Amortised O(1) per push,
/// and the kept multiset does not depend on the order of pushes or merges.
#[derive(Debug, Clone)]
pub struct Tail {
    is_min: bool,
    threshold: f64,
    values: Vec<f64>,
}

impl Tail {
    fn new(is_min: bool) -> Tail {
        let threshold = if is_min { f64::INFINITY } else { f64::NEG_INFINITY };
        Tail { is_min, threshold, values: Vec::new() }
    }

    #[inline]
    fn push(&mut self, v: f64, k: usize) {
        let beyond = if self.is_min { v <= self.threshold } else { v >= self.threshold };
        if beyond {
            self.values.push(v);
            if self.values.len() >= 2 * k {
                self.cut(k);
            }
        }
    }

    /// Keep the k most extreme values; the threshold becomes the least extreme kept.
    fn cut(&mut self, k: usize) {
        if self.values.len() > k {
            let order = extreme_first(self.is_min);
            self.values.select_nth_unstable_by(k - 1, order);
            self.values.truncate(k);
        }
        if self.values.len() == k {
            let order = extreme_first(self.is_min);
            self.threshold = *self.values.iter().max_by(|a, b| order(a, b)).expect("k values");
        }
    }

    /// A tail holding `values` (a saved partial), cut to `k`.
    pub fn from_values(is_min: bool, values: Vec<f64>, k: usize) -> Tail {
        let mut tail = Tail::new(is_min);
        for v in values {
            tail.push(v, k);
        }
        tail
    }

    /// The kept values (unordered).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    fn merge(&mut self, other: &Tail, k: usize) {
        for &v in &other.values {
            self.push(v, k);
        }
    }

    /// The q-quantile of the full sample of n values, from its kept end.
    fn quantile(&self, q: f64, n: u64, k: usize) -> f64 {
        let mut kept = self.values.clone();
        kept.sort_by(extreme_first(self.is_min));
        kept.truncate(k);
        kept.sort_by(f64::total_cmp);
        // Rank r of the full ascending sample: the smallest values for minima, the
        // largest (the last `len` ranks) for maxima.
        let skipped = if self.is_min { 0 } else { n as usize - kept.len() };
        let at = |r: usize| kept[r - skipped];
        let rank = q * (n as f64 - 1.0);
        let lo = rank.floor() as usize;
        let f = rank - lo as f64;
        if lo + 1 >= n as usize || f == 0.0 { at(lo) } else { at(lo) + f * (at(lo + 1) - at(lo)) }
    }
}

/// Ordering with the kept end first: ascending for minima, descending for maxima.
fn extreme_first(is_min: bool) -> impl Fn(&f64, &f64) -> std::cmp::Ordering + Copy {
    move |a: &f64, b: &f64| if is_min { a.total_cmp(b) } else { b.total_cmp(a) }
}

/// Counters and tails of some winds, mergeable in any order.
#[derive(Debug, Clone)]
pub struct EnvelopeCounts {
    /// Flat counters (see [`CellLayout::push`]).
    pub counts: Vec<u32>,
    /// Exact tails per cell.
    pub tails: Vec<Tail>,
}

impl EnvelopeCounts {
    /// Add `other`'s counts and tails.
    pub fn merge(&mut self, other: &EnvelopeCounts, layout: &CellLayout) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
        for (cell, (a, b)) in self.tails.iter_mut().zip(&other.tails).enumerate() {
            a.merge(b, layout.tail[cell] as usize);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, LogNormal, Normal};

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
        let layout = CellLayout::from_pilot(&mut [pilot.clone(), pilot], &percentiles, n);
        // Pushed in blocks of 1000, merged in two different groupings: identical results.
        let mut groups = [layout.empty(), layout.empty()];
        for (b, block) in values.chunks(1000).enumerate() {
            let mut acc = layout.empty();
            for &v in block {
                layout.push(0, v, &mut acc);
                layout.push(1, v, &mut acc);
            }
            groups[b % 2].merge(&acc, &layout);
        }
        let [mut acc, odd] = groups;
        acc.merge(&odd, &layout);
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        for (cell, is_min) in [(0, false), (1, true)] {
            for q in levels(&percentiles, is_min) {
                let (v, bound) = layout.quantile(cell, &acc, n, q);
                let rank = q * (n as f64 - 1.0);
                let err = rank_error(&sorted, v, rank);
                let exact = percentile_sorted(&sorted, q);
                if bound == 0 {
                    assert_eq!(v, exact, "{name} q={q}: an exact tail differs from sorting");
                }
                assert!(err <= bound as f64 + 1.0, "{name} q={q}: error {err} above bound {bound}");
                if continuous {
                    assert!(err <= 0.001 * n as f64, "{name} q={q}: rank error {err} of {n} (estimate {v}, exact {exact})");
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
    }

    #[test]
    fn constant_cells_are_exact() {
        let mut pilot = vec![vec![0.0; PILOT_WINDS as usize]; 2];
        let layout = CellLayout::from_pilot(&mut pilot, &[0.5, 0.9], 5000);
        let mut acc = layout.empty();
        for _ in 0..5000 {
            layout.push(0, 0.0, &mut acc);
        }
        for q in [0.5, 0.9] {
            assert_eq!(layout.quantile(0, &acc, 5000, q), (0.0, 0));
        }
    }
}
