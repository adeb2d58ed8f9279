//! A cell's exact tail: its most extreme values, kept whole, so that the percentiles near
//! the sample's end are exact.

use crate::prefetch::{Hint, prefetch};
use crate::reduce::percentile::lerp;
use crate::schema::Extreme;

/// A cell's most extreme values (largest for maxima, smallest for minima), kept exactly:
/// candidates beyond the current threshold are appended, and when a quarter more than the
/// tail size is reached ([`room`]) the buffer is cut back to the tail size by selection.
/// Amortised O(1) per push.
/// The k most extreme values kept ([`Self::most_extreme`]) do not depend on the order of
/// pushes or merges, nor on how the pushes of several workers interleave: the threshold is
/// the least extreme of k values pushed, so a value among the k most extreme of all is at
/// or beyond it whenever it comes, and a cut keeps it.
#[derive(Debug, Clone)]
pub struct Tail {
    extreme: Extreme,
    /// Candidates are values at or beyond it: with no values yet, the floor (see
    /// [`CellLayout::tail_floor`]).
    threshold: f64,
    pub(super) values: Vec<f64>,
}

impl Tail {
    /// A tail that keeps values at or above `floor` (maxima), or below it (minima).
    pub(super) fn new(extreme: Extreme, floor: f64) -> Tail {
        // Candidates are values at or beyond the threshold.
        let threshold = match extreme {
            Extreme::Min => floor.next_down(),
            Extreme::Max => floor,
        };
        Tail { extreme, threshold, values: Vec::new() }
    }

    /// Whether `v` is at or beyond the threshold (a candidate for the tail).
    #[inline]
    fn beyond(&self, v: f64) -> bool {
        match self.extreme {
            Extreme::Min => v <= self.threshold,
            Extreme::Max => v >= self.threshold,
        }
    }

    #[inline]
    fn push(&mut self, v: f64, k: usize) {
        if self.beyond(v) {
            self.keep(v, k);
        }
    }

    /// Keep a candidate `v`, cutting back to `k` values when [`room`] is full. The room
    /// is made at once: grown by doubling, the buffer would end up to twice that, in every
    /// cell.
    #[inline]
    fn keep(&mut self, v: f64, k: usize) {
        if self.values.capacity() == 0 {
            self.values.reserve_exact(room(k));
        }
        self.values.push(v);
        if self.values.len() >= room(k) {
            self.cut(k);
        }
    }

    /// Ask for the line where the next kept value most likely goes (that of the last
    /// kept), owned for writing: the tails of all cells lie apart in memory, and a visit
    /// of a few dozen values keeps one or two, each of which would wait for its line.
    pub(super) fn ask_for_next(&self) {
        if let Some(last) = self.values.last() {
            prefetch(std::slice::from_ref(last), Hint::Write);
        }
    }

    /// Push every value. Once the tail is full few values pass its threshold, so runs of
    /// values are first checked all at once (a count of comparisons, which vectorises) and
    /// skipped when none does.
    pub(super) fn push_all(&mut self, values: &[f64], k: usize) {
        const RUN: usize = 32;
        for run in values.chunks(RUN) {
            match self.extreme {
                Extreme::Min => self.push_run(run, k, |v, t| v <= t),
                Extreme::Max => self.push_run(run, k, |v, t| v >= t),
            }
        }
    }

    /// [`Self::push`] for each of `run`, with the side of the threshold known (`beyond`)
    /// and the threshold read again only after a value is kept (a cut may move it).
    #[inline(always)]
    fn push_run(&mut self, run: &[f64], k: usize, beyond: impl Fn(f64, f64) -> bool) {
        let mut t = self.threshold;
        if run.iter().map(|&v| beyond(v, t) as u32).sum::<u32>() == 0 {
            return;
        }
        for &v in run {
            if beyond(v, t) {
                self.keep(v, k);
                t = self.threshold;
            }
        }
    }

    /// Keep the k most extreme values; the threshold becomes the least extreme kept. A
    /// tail of no values (every percentile of a large ensemble is counted in brackets)
    /// keeps none.
    fn cut(&mut self, k: usize) {
        if k == 0 {
            self.values.clear();
            return;
        }
        if self.values.len() > k {
            let order = extreme_first(self.extreme);
            self.values.select_nth_unstable_by(k - 1, order);
            self.values.truncate(k);
        }
        if self.values.len() == k {
            let order = extreme_first(self.extreme);
            self.threshold = *self.values.iter().max_by(|a, b| order(a, b)).expect("k values");
        }
    }

    /// The `k` most extreme kept values, most extreme first: all a tail of size `k` needs.
    pub fn most_extreme(&self, k: usize) -> Vec<f64> {
        let mut tail = self.clone();
        tail.cut(k);
        tail.values.sort_unstable_by(extreme_first(self.extreme));
        tail.values
    }

    /// Add `values` given most extreme first (a saved partial's, see [`Self::most_extreme`])
    /// to a tail of size `k`: the first that is not beyond the threshold ends it, since
    /// the rest are less extreme still and the threshold only rises.
    pub fn merge_most_extreme_first(&mut self, values: impl IntoIterator<Item = f64>, k: usize) {
        for v in values {
            if !self.beyond(v) {
                break;
            }
            self.push(v, k);
        }
    }

    /// The q-quantile of the full sample of n values, from its kept end.
    pub(super) fn quantile(&self, q: f64, n: u64, k: usize) -> f64 {
        // Ascending: the most extreme first is already so for minima.
        let mut kept = self.most_extreme(k);
        if self.extreme == Extreme::Max {
            kept.reverse();
        }
        // Rank r of the full ascending sample: the smallest values for minima, the
        // largest (the last `len` ranks) for maxima.
        let skipped = match self.extreme {
            Extreme::Min => 0,
            Extreme::Max => n as usize - kept.len(),
        };
        let at = |r: usize| kept[r - skipped];
        let rank = q * (n as f64 - 1.0);
        let lo = rank.floor() as usize;
        let f = rank - lo as f64;
        if lo + 1 >= n as usize || f == 0.0 { at(lo) } else { lerp(at(lo), at(lo + 1), f) }
    }
}

/// Values a tail of size `k` holds before it is cut back to `k`: a quarter more. Every
/// cell has a tail (on the two-plane flexible vehicle at 100,000 winds, 85,120 tails of
/// 136 values), so the room is most of a tail's memory: twice k took 185 MB there, this
/// 116 MB. Only values beyond the threshold are kept, and each cut raises it to the k-th
/// most extreme value so far, so a cell sees some hundreds of candidates in a whole run
/// and a cut every k/4 of them is no measurable time (the reduction's thread time on that
/// run was 88.0 s against 95.1 s with twice k, within the machine's drift).
fn room(k: usize) -> usize {
    k + (k / 4).max(1)
}

/// Ordering with the kept end first: ascending for minima, descending for maxima.
fn extreme_first(extreme: Extreme) -> impl Fn(&f64, &f64) -> std::cmp::Ordering + Copy {
    move |a: &f64, b: &f64| match extreme {
        Extreme::Min => a.total_cmp(b),
        Extreme::Max => b.total_cmp(a),
    }
}
