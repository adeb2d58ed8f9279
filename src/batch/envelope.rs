//! Envelopes over time: statistics across the ensemble of each wind's maximum and minimum
//! inside each time window, per output ("cell" = output × window × {max, min}).
//!
//! Memory must not grow with N × windows, so values are not stored. Instead:
//!
//! - **Pilot.** The first [`PILOT_WINDS`] winds (by index) are simulated first and their
//!   cell values kept. If the ensemble is no larger, every statistic is exact from them.
//! - **Exact tails.** A percentile whose rank lies within [`TAIL_MAX`] values of the
//!   sample's end (P99.865 of maxima for N up to about 370,000; for minima the lower tail)
//!   is exact: each cell keeps its largest (maxima) or smallest (minima) values in a heap.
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
//! - **Determinism.** Counts are integers and heaps keep the same multiset of values
//!   whatever the order of pushes and merges, so both merge the same in any order.
//!   Mean and standard deviation come from sums of `x − shift` and `(x − shift)²`
//!   (shift = the pilot mean, for accuracy) per block in wind order, merged in block order.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::reduce::percentile_sorted;

/// Winds in the pilot.
pub const PILOT_WINDS: u64 = 2048;
/// Bins per percentile inside a bracket.
pub const BINS: usize = 128;
/// Largest tail (values from the sample's end) kept exactly per cell.
pub const TAIL_MAX: u64 = 512;

/// Levels (probabilities) whose quantiles a cell needs: q for maxima, 1 − q for minima.
pub fn levels(percentiles: &[f64], is_min: bool) -> Vec<f64> {
    let mut l: Vec<f64> = percentiles.iter().map(|&q| if is_min { 1.0 - q } else { q }).collect();
    l.sort_by(f64::total_cmp);
    l
}

/// Values the tail heap needs to hold level q exactly in a sample of n: the order
/// statistics around rank q(n−1), counted from the cell's own end.
fn tail_size(q: f64, n: u64, is_min: bool) -> u64 {
    let rank = q * (n as f64 - 1.0);
    let from_end = if is_min { rank.ceil() } else { (n as f64 - 1.0) - rank.floor() };
    from_end as u64 + 1
}

/// Where each cell counts its values, fixed from the pilot for an ensemble of `winds`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CellLayout {
    /// Ensemble size the layout was made for.
    pub winds: u64,
    /// Bracket edges per cell: `edges[cell]` is `[lo_0, hi_0, lo_1, hi_1, ...]`, increasing.
    pub edges: Vec<Vec<f64>>,
    /// Bins of each bracket per cell.
    pub bins: Vec<Vec<usize>>,
    /// Exact tail size per cell (0: none).
    pub tail: Vec<usize>,
    /// Shift of each cell's moment sums (the pilot mean).
    pub shift: Vec<f64>,
    /// Offset of each cell's counters in the flat count array.
    pub offsets: Vec<usize>,
    /// Total counters.
    pub counters: usize,
}

impl CellLayout {
    /// Layout from the pilot values of every cell (`pilot[cell]`, sorted in place); odd
    /// cells are minima.
    pub fn from_pilot(pilot: &mut [Vec<f64>], percentiles: &[f64], winds: u64) -> CellLayout {
        let mut layout = CellLayout {
            winds,
            edges: Vec::with_capacity(pilot.len()),
            bins: Vec::with_capacity(pilot.len()),
            tail: Vec::with_capacity(pilot.len()),
            shift: Vec::with_capacity(pilot.len()),
            offsets: Vec::with_capacity(pilot.len()),
            counters: 0,
        };
        for (cell, values) in pilot.iter_mut().enumerate() {
            values.sort_by(f64::total_cmp);
            let is_min = cell % 2 == 1;
            let n = values.len() as f64;
            layout.shift.push(values.iter().sum::<f64>() / n);
            let mut tail = 0;
            // Intervals in probability, joined where they overlap.
            let mut intervals: Vec<(f64, f64, usize)> = Vec::new();
            for q in levels(percentiles, is_min) {
                let k = tail_size(q, winds, is_min);
                if k <= TAIL_MAX {
                    tail = tail.max(k as usize);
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
            let mut edges: Vec<f64> = Vec::with_capacity(2 * intervals.len());
            let mut bins = Vec::with_capacity(intervals.len());
            for (a, b, k) in intervals {
                let lo = percentile_sorted(values, a.max(0.0));
                let hi = percentile_sorted(values, b.min(1.0));
                let lo = edges.last().map_or(lo, |&prev| lo.max(prev));
                edges.push(lo);
                edges.push(hi.max(lo));
                bins.push(BINS * k);
            }
            layout.offsets.push(layout.counters);
            layout.counters += edges.len() / 2 + 1 + bins.iter().sum::<usize>();
            layout.edges.push(edges);
            layout.bins.push(bins);
            layout.tail.push(tail);
        }
        layout
    }

    /// Empty counters and heaps for this layout.
    pub fn empty(&self) -> EnvelopeCounts {
        EnvelopeCounts {
            counts: vec![0; self.counters],
            tails: self.tail.iter().map(|&k| Tail::with_capacity(k)).collect(),
        }
    }

    /// Count `v` in `cell`: `counts` holds, per cell, one counter per gap (below the first
    /// bracket, between brackets, above the last) and then the bins of each bracket.
    #[inline]
    pub fn push(&self, cell: usize, v: f64, acc: &mut EnvelopeCounts) {
        let k = self.tail[cell];
        if k > 0 {
            acc.tails[cell].push(v, k, cell % 2 == 1);
        }
        let edges = &self.edges[cell];
        let base = self.offsets[cell];
        let brackets = edges.len() / 2;
        let mut first_bin = base + brackets + 1;
        let mut gap = 0;
        for b in 0..brackets {
            let (lo, hi) = (edges[2 * b], edges[2 * b + 1]);
            if v < lo {
                break;
            }
            let nbins = self.bins[cell][b];
            if v <= hi {
                let bin = if hi > lo { (((v - lo) / (hi - lo)) * nbins as f64) as usize } else { 0 };
                acc.counts[first_bin + bin.min(nbins - 1)] += 1;
                return;
            }
            first_bin += nbins;
            gap = b + 1;
        }
        acc.counts[base + gap] += 1;
    }

    /// The q-quantile of `cell` (numpy's rank convention) over `n` values, and the bound
    /// on its rank error (a number of values; 0 where exact).
    pub fn quantile(&self, cell: usize, acc: &EnvelopeCounts, n: u64, q: f64) -> (f64, u64) {
        let is_min = cell % 2 == 1;
        if tail_size(q, n, is_min) <= acc.tails[cell].len() as u64 {
            return (acc.tails[cell].quantile(q, n, is_min), 0);
        }
        let edges = &self.edges[cell];
        let base = self.offsets[cell];
        let brackets = edges.len() / 2;
        let rank = q * (n as f64 - 1.0);
        let mut below = 0u64;
        let mut bin_base = base + brackets + 1;
        for b in 0..=brackets {
            let gap = acc.counts[base + b] as u64;
            if rank < (below + gap) as f64 {
                // Inside a gap: the nearest edge, off by at most the gap's count.
                let value = if b == 0 { edges.first().copied().unwrap_or(f64::NAN) } else { edges[2 * b - 1] };
                return (value, gap);
            }
            below += gap;
            if b == brackets {
                break;
            }
            let (lo, hi) = (edges[2 * b], edges[2 * b + 1]);
            let nbins = self.bins[cell][b];
            let width = (hi - lo) / nbins as f64;
            for j in 0..nbins {
                let c = acc.counts[bin_base + j] as u64;
                if c > 0 && rank < (below + c) as f64 {
                    let inside = ((rank - below as f64 + 0.5) / c as f64).min(1.0);
                    let bound = if width > 0.0 { c } else { 0 };
                    return (lo + (j as f64 + inside) * width, bound);
                }
                below += c;
            }
            bin_base += nbins;
        }
        (f64::NAN, n)
    }
}

/// A cell's most extreme values: largest for maxima, smallest for minima.
#[derive(Debug, Clone, Default)]
pub struct Tail {
    /// Min-heap of the largest values (maxima cells).
    top: BinaryHeap<Reverse<Ordered>>,
    /// Max-heap of the smallest values (minima cells).
    bottom: BinaryHeap<Ordered>,
}

/// `f64` ordered by `total_cmp`, for heaps.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ordered(f64);
impl Eq for Ordered {}
impl PartialOrd for Ordered {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Ordered {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

impl Tail {
    fn with_capacity(k: usize) -> Tail {
        Tail { top: BinaryHeap::with_capacity(k), bottom: BinaryHeap::with_capacity(k) }
    }

    fn len(&self) -> usize {
        self.top.len() + self.bottom.len()
    }

    #[inline]
    fn push(&mut self, v: f64, k: usize, is_min: bool) {
        if is_min {
            if self.bottom.len() < k {
                self.bottom.push(Ordered(v));
            } else if v < self.bottom.peek().expect("full heap").0 {
                self.bottom.pop();
                self.bottom.push(Ordered(v));
            }
        } else if self.top.len() < k {
            self.top.push(Reverse(Ordered(v)));
        } else if v > self.top.peek().expect("full heap").0 .0 {
            self.top.pop();
            self.top.push(Reverse(Ordered(v)));
        }
    }

    fn merge(&mut self, other: &Tail, k: usize, is_min: bool) {
        for v in other.values() {
            self.push(v, k, is_min);
        }
    }

    fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.top.iter().map(|r| r.0 .0).chain(self.bottom.iter().map(|o| o.0))
    }

    /// The q-quantile of the full sample of n values from its kept end.
    fn quantile(&self, q: f64, n: u64, is_min: bool) -> f64 {
        let mut v: Vec<f64> = self.values().collect();
        v.sort_by(f64::total_cmp);
        let rank = q * (n as f64 - 1.0);
        // Index of rank `r` of the full sample inside the kept values.
        let at = |r: usize| if is_min { v[r] } else { v[r + v.len() - n as usize] };
        let lo = rank.floor() as usize;
        let f = rank - lo as f64;
        if lo + 1 >= n as usize || f == 0.0 { at(lo) } else { at(lo) + f * (at(lo + 1) - at(lo)) }
    }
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
            a.merge(b, layout.tail[cell], cell % 2 == 1);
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
