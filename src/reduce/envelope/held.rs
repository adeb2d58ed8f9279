//! What a cell holds back between visits: the counts of its gaps, values inside its
//! brackets not yet searched for their bins, and bins found but not yet counted, so that
//! its edges and its counters (kilobytes each) come from memory once for many values
//! instead of at every visit.

use super::counters::{add, add_one};
use super::{CellLayout, PILOT_WINDS, SUB_BINS};
use crate::prefetch::{Hint, prefetch};

/// Bins a cell holds before they are added to its counters: 512 bytes per cell. Bins come
/// from a search of up to [`VALUES_PER_CELL`] values at a time, so a cell's counters come
/// from memory once for every two or so searches. Twice as many make the reduction 3-4 %
/// faster on the two-plane flexible vehicle (85,120 cells) for 44 MB more than its 1 GiB
/// leaves.
const BINS_PER_CELL: usize = 256;

/// Values inside a cell's brackets it holds before they are searched for their bins:
/// 1 kB per cell. A search needs the cell's edges from memory (3.4 kB a cell on the
/// two-plane flexible vehicle), paid once for 64 to 128 values however few a visit
/// brings, so that a visit needs only the cache lines of the cell's gaps, tail and moment
/// sums and a stage can be as small as the kernel's run of lane groups.
pub(super) const VALUES_PER_CELL: usize = 128;

// A cell's bins are numbered in 16 bits: it has at most two edges per pilot value (one
// more for a repeated value) and the infinite ones, each starting at most SUB_BINS bins.
const _: () = assert!((2 * PILOT_WINDS as usize + 2) * SUB_BINS <= u16::MAX as usize + 1);

/// Values and bins of counted values not yet added to the counters, per cell, kept from
/// stage to stage. The counts of a cell's gaps (most of its values fall in them) are kept
/// apart from its counters, all cells' side by side, so that a visit adds to a few bytes
/// in a run the hardware prefetcher follows instead of to lines scattered over its
/// counters; they are added to the counters with the rest. Values inside a cell's
/// brackets wait, as they came, until the next visit's would not fit beside them
/// ([`VALUES_PER_CELL`]); they are then searched, and their bins, 2-byte numbers written
/// in order, wait until [`BINS_PER_CELL`] of them are held. Counts are integer sums, the
/// same whenever they are added; every reader of the counters must see them after
/// [`super::CellsMut::add_held`].
#[derive(Debug, Clone, Default)]
pub struct Pending {
    /// The counts of every cell's gaps ([`CellLayout::gaps_of`]).
    gaps: Vec<u32>,
    /// `BINS_PER_CELL` slots per cell.
    bins: Vec<u16>,
    /// Bins held per cell.
    bins_len: Vec<u32>,
    /// `VALUES_PER_CELL` slots per cell.
    values: Vec<f64>,
    /// Values held per cell.
    values_len: Vec<u32>,
}

impl Pending {
    /// Nothing held, for the cells of `layout`.
    pub fn new(layout: &CellLayout) -> Pending {
        let cells = layout.tail.len();
        Pending {
            gaps: vec![0; layout.gaps()],
            bins: vec![0; cells * BINS_PER_CELL],
            bins_len: vec![0; cells],
            values: vec![0.0; cells * VALUES_PER_CELL],
            values_len: vec![0; cells],
        }
    }

    /// Every cell's held counts, values and bins, borrowed.
    pub(super) fn as_mut(&mut self) -> Held<'_> {
        Held {
            first_gap: 0,
            gaps: &mut self.gaps,
            bins: &mut self.bins,
            bins_len: &mut self.bins_len,
            values: &mut self.values,
            values_len: &mut self.values_len,
        }
    }
}

/// The held counts, values and bins of consecutive cells, borrowed from a [`Pending`]
/// (cells numbered from the first); each cell's counters are given with it, numbered from
/// its first.
#[derive(Debug)]
pub(super) struct Held<'a> {
    /// The number of the first cell's first gap ([`CellLayout::gaps_of`]).
    first_gap: usize,
    gaps: &'a mut [u32],
    bins: &'a mut [u16],
    bins_len: &'a mut [u32],
    values: &'a mut [f64],
    values_len: &'a mut [u32],
}

/// One count for each of `bins` (numbered from the cell's first counter) in the cell's
/// counters, their low bits `counts` and their `wraps`.
fn add_bins(counts: &mut [u16], wraps: &mut Vec<u16>, bins: &[u16]) {
    for &b in bins {
        add_one(counts, wraps, b);
    }
}

impl<'a> Held<'a> {
    /// The first `cells` cells and the rest, whose first gap is `gap`.
    pub(super) fn split_at(self, cells: usize, gap: usize) -> (Held<'a>, Held<'a>) {
        let (gaps, more_gaps) = self.gaps.split_at_mut(gap - self.first_gap);
        let (bins, more_bins) = self.bins.split_at_mut(cells * BINS_PER_CELL);
        let (bins_len, more_bins_len) = self.bins_len.split_at_mut(cells);
        let (values, more_values) = self.values.split_at_mut(cells * VALUES_PER_CELL);
        let (values_len, more_values_len) = self.values_len.split_at_mut(cells);
        (
            Held { first_gap: self.first_gap, gaps, bins, bins_len, values, values_len },
            Held {
                first_gap: gap,
                gaps: more_gaps,
                bins: more_bins,
                bins_len: more_bins_len,
                values: more_values,
                values_len: more_values_len,
            },
        )
    }

    /// The counts of `gaps` (numbered as in [`CellLayout::gaps_of`]).
    pub(super) fn gaps(&mut self, gaps: std::ops::Range<usize>) -> &mut [u32] {
        &mut self.gaps[gaps.start - self.first_gap..gaps.end - self.first_gap]
    }

    /// Whether the values held for `cell` must be searched before a visit of `values`
    /// more (none of which may be inside a bracket, or all).
    pub(super) fn must_search(&self, cell: usize, values: usize) -> bool {
        self.values_len[cell] > 0 && self.searches(cell, values)
    }

    /// Whether a visit of `values` values to `cell` searches: those held, or its own,
    /// which would not fit.
    pub(super) fn searches(&self, cell: usize, values: usize) -> bool {
        self.values_len[cell] as usize + values > VALUES_PER_CELL
    }

    /// The values held for `cell`.
    pub(super) fn values(&self, cell: usize) -> &[f64] {
        let at = cell * VALUES_PER_CELL;
        &self.values[at..at + self.values_len[cell] as usize]
    }

    /// Forget the values held for `cell` (once their bins are held).
    pub(super) fn clear_values(&mut self, cell: usize) {
        self.values_len[cell] = 0;
    }

    /// Room after the values held for `cell` for `values` more, if it has it, with the
    /// counts of its `gaps` (as [`Self::gaps`] gives them).
    pub(super) fn value_room(&mut self, cell: usize, values: usize, gaps: std::ops::Range<usize>) -> Option<(&mut [f64], &mut [u32])> {
        let at = cell * VALUES_PER_CELL + self.values_len[cell] as usize;
        let fits = !self.searches(cell, values);
        fits.then(|| (&mut self.values[at..at + values], &mut self.gaps[gaps.start - self.first_gap..gaps.end - self.first_gap]))
    }

    /// The first `n` values of the room [`Self::value_room`] gave `cell` are held.
    pub(super) fn values_added(&mut self, cell: usize, n: usize) {
        self.values_len[cell] += n as u32;
    }

    /// Hold the bins `found` for `cell`, first adding those held to its counters (`counts`
    /// and `wraps`) when there is no room (and adding the found ones at once when they
    /// alone would not fit).
    pub(super) fn hold(&mut self, cell: usize, found: &[u16], counts: &mut [u16], wraps: &mut Vec<u16>) {
        if self.bins_len[cell] as usize + found.len() > BINS_PER_CELL {
            self.add(cell, counts, wraps);
        }
        if found.len() > BINS_PER_CELL {
            add_bins(counts, wraps, found);
            return;
        }
        let len = self.bins_len[cell] as usize;
        let at = cell * BINS_PER_CELL + len;
        self.bins[at..at + found.len()].copy_from_slice(found);
        self.bins_len[cell] = (len + found.len()) as u32;
    }

    /// Ask for the line where the next values of `cell` go, owned for writing, and the
    /// one where its next bins go when a visit of `values` values searches.
    pub(super) fn ask_for(&self, cell: usize, values: usize) {
        let at = cell * VALUES_PER_CELL + self.values_len[cell] as usize;
        if let Some(slot) = self.values.get(at..at + 1) {
            prefetch(slot, Hint::Write);
        }
        if self.searches(cell, values) {
            let at = cell * BINS_PER_CELL + self.bins_len[cell] as usize;
            if let Some(slot) = self.bins.get(at..at + 1) {
                prefetch(slot, Hint::Write);
            }
        }
    }

    /// Ask for the values held for `cell` into the cache `hint` names, for a search.
    pub(super) fn warm_values(&self, cell: usize, hint: Hint) {
        prefetch(self.values(cell), hint);
    }

    /// Add the bins held for `cell` to its counters (`counts` and `wraps`).
    pub(super) fn add(&mut self, cell: usize, counts: &mut [u16], wraps: &mut Vec<u16>) {
        let at = cell * BINS_PER_CELL;
        add_bins(counts, wraps, &self.bins[at..at + self.bins_len[cell] as usize]);
        self.bins_len[cell] = 0;
    }

    /// Add the counts of the gaps of `cell` of `layout` to its counters (`counts` and
    /// `wraps`).
    pub(super) fn add_gaps(&mut self, layout: &CellLayout, cell: usize, counts: &mut [u16], wraps: &mut Vec<u16>) {
        let gaps = self.gaps(layout.gaps_of(cell));
        for (gap, counter) in gaps.iter_mut().zip(layout.gap_counters(cell)) {
            add(counts, wraps, counter, std::mem::take(gap));
        }
    }
}
