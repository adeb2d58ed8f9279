//! Bins found but not yet counted: held back per cell so that a cell's counters come from
//! memory once for thousands of values instead of once per block.

use super::counters::add_one;
use super::{PILOT_WINDS, SUB_BINS};
use crate::prefetch::{Hint, prefetch};

/// Bins a cell holds before they are added to its counters (see [`PendingBins`]): 1 kB
/// per cell. On the two-plane flexible vehicle (85,120 cells, 20,000 winds, two threads
/// under load) 1,024 took 70 MB more for no faster reduction (1.35-1.37 ms of thread time
/// per wind against 1.26-1.33 with 512), and 256 was slower (1.38-1.41).
const PENDING_PER_CELL: usize = 512;

// A cell's bins are numbered in 16 bits: it has at most two edges per pilot value (one
// more for a repeated value) and the infinite ones, each starting at most SUB_BINS bins.
const _: () = assert!((2 * PILOT_WINDS as usize + 2) * SUB_BINS <= u16::MAX as usize + 1);

/// Bins of counted values not yet added to the counters, per cell, kept from block to
/// block. A block brings each cell's counters (kilobytes per cell, megabytes in all) from
/// memory for a few hundred increments; held back instead as 2-byte bin numbers written
/// in order, a cell's bins are added when it holds [`PENDING_PER_CELL`] of them, so its
/// counters come from memory several times less often. Counts are integer sums, the same
/// whenever they are added; every reader of the counters must see them after
/// [`super::CellsMut::add_held`].
#[derive(Debug, Clone)]
pub struct PendingBins {
    /// `PENDING_PER_CELL` slots per cell.
    held: Vec<u16>,
    /// Bins held per cell.
    len: Vec<u32>,
}

impl PendingBins {
    /// Nothing held, for `cells` cells.
    pub fn new(cells: usize) -> PendingBins {
        PendingBins { held: vec![0; cells * PENDING_PER_CELL], len: vec![0; cells] }
    }

    /// Every cell's held bins, borrowed.
    pub(super) fn as_mut(&mut self) -> HeldBins<'_> {
        HeldBins { held: &mut self.held, len: &mut self.len }
    }
}

/// The held bins of consecutive cells, borrowed from a [`PendingBins`] (cells numbered
/// from the first); each cell's counters are given with it, numbered from its first.
#[derive(Debug)]
pub(super) struct HeldBins<'a> {
    held: &'a mut [u16],
    len: &'a mut [u32],
}

/// One count for each of `bins` (numbered from the cell's first counter) in the cell's
/// counters, their low bits `counts` and their `wraps`.
fn add_bins(counts: &mut [u16], wraps: &mut Vec<u16>, bins: &[u16]) {
    for &b in bins {
        add_one(counts, wraps, b);
    }
}

impl<'a> HeldBins<'a> {
    /// The first `cells` cells and the rest.
    pub(super) fn split_at(self, cells: usize) -> (HeldBins<'a>, HeldBins<'a>) {
        let (held, more_held) = self.held.split_at_mut(cells * PENDING_PER_CELL);
        let (len, more_len) = self.len.split_at_mut(cells);
        (HeldBins { held, len }, HeldBins { held: more_held, len: more_len })
    }

    /// Hold the bins `found` for `cell`, first adding those held to its counters (`counts`
    /// and `wraps`) when there is no room (and adding the found ones at once when they
    /// alone would not fit).
    pub(super) fn hold(&mut self, cell: usize, found: &[u16], counts: &mut [u16], wraps: &mut Vec<u16>) {
        if self.len[cell] as usize + found.len() > PENDING_PER_CELL {
            self.add(cell, counts, wraps);
        }
        if found.len() > PENDING_PER_CELL {
            add_bins(counts, wraps, found);
            return;
        }
        let len = self.len[cell] as usize;
        let at = cell * PENDING_PER_CELL + len;
        self.held[at..at + found.len()].copy_from_slice(found);
        self.len[cell] = (len + found.len()) as u32;
    }

    /// Ask for the line where the next bins of `cell` go, owned for writing.
    pub(super) fn ask_for(&self, cell: usize) {
        let at = cell * PENDING_PER_CELL + self.len[cell] as usize;
        if let Some(slot) = self.held.get(at..at + 1) {
            prefetch(slot, Hint::Write);
        }
    }

    /// Add the bins held for `cell` to its counters (`counts` and `wraps`).
    pub(super) fn add(&mut self, cell: usize, counts: &mut [u16], wraps: &mut Vec<u16>) {
        let at = cell * PENDING_PER_CELL;
        add_bins(counts, wraps, &self.held[at..at + self.len[cell] as usize]);
        self.len[cell] = 0;
    }
}
