//! Bins found but not yet counted: held back per cell so that a cell's counters come from
//! memory once for thousands of values instead of once per block.

use super::{CellLayout, EnvelopeCounts, PILOT_WINDS, SUB_BINS};

/// Bins a cell holds before they are added to its counters (see [`PendingBins`]).
const PENDING_PER_CELL: usize = 1024;

// A cell's bins are numbered in 16 bits: it has at most two edges per pilot value (one
// more for a repeated value) and the infinite ones, each starting at most SUB_BINS bins.
const _: () = assert!((2 * PILOT_WINDS as usize + 2) * SUB_BINS <= u16::MAX as usize + 1);

/// Bins of counted values not yet added to the counters, per cell, kept by one worker
/// from block to block. A block brings each cell's counters (kilobytes per cell,
/// megabytes in all) from memory for a few hundred increments; held back instead as
/// 2-byte bin numbers written in order, a cell's bins are added when it holds
/// [`PENDING_PER_CELL`] of them, so its counters come from memory several times less
/// often. Counts are integer sums, the same whenever they are added; every reader of the
/// counters must see them after [`PendingBins::add_all`].
#[derive(Debug, Clone)]
pub struct PendingBins {
    /// `PENDING_PER_CELL` slots per cell.
    held: Vec<u16>,
    /// Bins held per cell.
    len: Vec<u32>,
    /// The bins [`count_bins`] found in the values of one push.
    pub(super) found: Vec<u16>,
}

/// One count for each of `bins` (numbered from the cell's counter `first`).
fn add_bins(counts: &mut [u32], first: usize, bins: &[u16]) {
    for &b in bins {
        counts[first + b as usize] += 1;
    }
}

impl PendingBins {
    /// Nothing held, for `cells` cells.
    pub fn new(cells: usize) -> PendingBins {
        PendingBins { held: vec![0; cells * PENDING_PER_CELL], len: vec![0; cells], found: Vec::new() }
    }

    /// Hold the bins just found for `cell`, first adding those held when there is no room
    /// (and adding the found ones at once when they alone would not fit).
    pub(super) fn hold(&mut self, layout: &CellLayout, cell: usize, counts: &mut [u32]) {
        let found = self.found.len();
        if self.len[cell] as usize + found > PENDING_PER_CELL {
            self.add(layout, cell, counts);
        }
        if found > PENDING_PER_CELL {
            add_bins(counts, layout.first_counter(cell), &self.found);
            return;
        }
        let len = self.len[cell] as usize;
        let at = cell * PENDING_PER_CELL + len;
        self.held[at..at + found].copy_from_slice(&self.found);
        self.len[cell] = (len + found) as u32;
    }

    /// Add the bins held for `cell` to its counters.
    fn add(&mut self, layout: &CellLayout, cell: usize, counts: &mut [u32]) {
        let at = cell * PENDING_PER_CELL;
        add_bins(counts, layout.first_counter(cell), &self.held[at..at + self.len[cell] as usize]);
        self.len[cell] = 0;
    }

    /// Add every held bin to the counters of `acc`.
    pub fn add_all(&mut self, layout: &CellLayout, acc: &mut EnvelopeCounts) {
        for cell in 0..self.len.len() {
            self.add(layout, cell, &mut acc.counts);
        }
    }
}
