//! Counters in 16 bits: each holds the low 16 bits of its count, and its cell keeps a
//! list of the counters that wrapped past 65,535, one entry per wrap. A counter's true
//! count is its low bits plus 65,536 for each time its number is in the list.
//!
//! A bin holds about 0.0004 of the sample and a gap or an atom up to all of it, so 16
//! bits alone would overflow past 65,535 winds (160 million for a bin), and 32 bits
//! take twice the memory (the counters are a third of a large run's envelope state). Wraps are rare (a
//! counter wraps once per 65,536 values it counts), so the list costs a branch not taken
//! per count and a few entries per cell. A counter is in the list its true count divided
//! by 65,536 times, whatever the order of the values and the merges; kept sorted, the
//! list itself does not depend on that order either.

use std::ops::Range;

use super::{CellLayout, EnvelopeCounts};

/// Add `k` to the low bits `low` of a counter; returns how many times they wrapped.
#[inline(always)]
pub fn add_low(low: &mut u16, k: u32) -> u32 {
    let (sum, carry) = low.overflowing_add(k as u16);
    *low = sum;
    (k >> 16) + carry as u32
}

/// Count `k` more values in counter `at` of a cell (numbered from its first): into its
/// `low` bits, and the wraps into the cell's `wraps`.
#[inline(always)]
pub(super) fn add(low: &mut [u16], wraps: &mut Vec<u16>, at: usize, k: u32) {
    let wrapped = add_low(&mut low[at], k);
    if wrapped != 0 {
        wrap(wraps, at as u16, wrapped);
    }
}

/// Count one more value in counter `at` of a cell, as [`add`] does.
#[inline(always)]
pub(super) fn add_one(low: &mut [u16], wraps: &mut Vec<u16>, at: u16) {
    let c = &mut low[at as usize];
    *c = c.wrapping_add(1);
    if *c == 0 {
        wrap(wraps, at, 1);
    }
}

/// Note `times` wraps of `counter` in a cell's sorted `wraps`.
#[cold]
#[inline(never)]
fn wrap(wraps: &mut Vec<u16>, counter: u16, times: u32) {
    let at = wraps.partition_point(|&w| w <= counter);
    wraps.splice(at..at, std::iter::repeat_n(counter, times as usize));
}

/// True counts of counters whose low bits are `low`, with the wraps `wraps` (numbered
/// from the first of `low`).
fn widen(low: &[u16], wraps: &[u16]) -> Vec<u64> {
    let mut counts: Vec<u64> = low.iter().map(|&c| c as u64).collect();
    for &w in wraps {
        counts[w as usize] += 1 << 16;
    }
    counts
}

impl EnvelopeCounts {
    /// The true counts of `cell`'s counters, numbered from its first, as every reader
    /// takes them.
    pub fn cell_counts(&self, layout: &CellLayout, cell: usize) -> Vec<u64> {
        widen(&self.counts[layout.counters_of(cell)], &self.wraps[cell])
    }

    /// Call `each` with the number (from the layout's first) and true count of every
    /// counter in `counters` that holds a count, in increasing order.
    pub fn each_counted(&self, layout: &CellLayout, counters: Range<usize>, mut each: impl FnMut(usize, u64)) {
        // The wrapped counters in the range, by number from the first: usually none.
        let first = layout.first_counter.partition_point(|&c| c as usize <= counters.start).saturating_sub(1);
        let last = layout.first_counter.partition_point(|&c| (c as usize) < counters.end).min(self.wraps.len());
        let wrapped: Vec<usize> = (first..last)
            .flat_map(|cell| self.wraps[cell].iter().map(move |&w| layout.first_counter[cell] as usize + w as usize))
            .filter(|w| counters.contains(w))
            .collect();
        let mut wrapped = wrapped.into_iter().peekable();
        let start = counters.start;
        for (i, &c) in self.counts[counters].iter().enumerate() {
            let at = start + i;
            if c == 0 && wrapped.peek() != Some(&at) {
                continue;
            }
            let mut count = c as u64;
            while wrapped.next_if_eq(&at).is_some() {
                count += 1 << 16;
            }
            each(at, count);
        }
    }

    /// Note wraps `carried` past the low bits of counters numbered from the layout's
    /// first (one entry per wrap, in any order), each in its cell's list.
    pub fn add_wraps(&mut self, layout: &CellLayout, carried: impl IntoIterator<Item = usize>) {
        for at in carried {
            let cell = layout.first_counter.partition_point(|&c| c as usize <= at) - 1;
            wrap(&mut self.wraps[cell], (at - layout.first_counter[cell] as usize) as u16, 1);
        }
    }

    /// Add `other`'s counters, in ranges of cells side by side on the current pool (a
    /// carry goes to the list of the cell it is in). Nothing to add where `other` has no
    /// counters (see [`crate::batch::run::RunState::without_counters`]).
    pub(super) fn merge_counters(&mut self, other: &EnvelopeCounts, layout: &CellLayout) {
        use rayon::prelude::*;
        /// Cells per range: a few hundred thousand counters.
        const CELLS: usize = 256;
        if other.counts.is_empty() {
            return;
        }
        assert_eq!(self.counts.len(), other.counts.len(), "counters of one layout");
        let cells = self.wraps.len();
        let mut ranges = Vec::with_capacity(cells.div_ceil(CELLS));
        let (mut low, mut wraps) = (self.counts.as_mut_slice(), self.wraps.as_mut_slice());
        for start in (0..cells).step_by(CELLS) {
            let end = (start + CELLS).min(cells);
            let counters = layout.first_counter[start] as usize..layout.first_counter[end] as usize;
            let (these, more) = std::mem::take(&mut low).split_at_mut(counters.len());
            let (these_wraps, more_wraps) = std::mem::take(&mut wraps).split_at_mut(end - start);
            ranges.push((start..end, these, these_wraps));
            (low, wraps) = (more, more_wraps);
        }
        ranges.into_par_iter().for_each(|(cells, low, wraps)| {
            let offset = layout.first_counter[cells.start] as usize;
            for (cell, wraps) in cells.zip(wraps) {
                let counters = layout.counters_of(cell);
                let low = &mut low[counters.start - offset..counters.end - offset];
                for (at, &k) in other.counts[counters].iter().enumerate() {
                    add(low, wraps, at, k as u32);
                }
                for &w in &other.wraps[cell] {
                    wrap(wraps, w, 1);
                }
            }
        });
    }
}
