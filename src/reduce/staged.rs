//! The stage between the propagation kernel and the statistics: a worker's window
//! extremes of several lane groups, written by the kernel group by group and read back
//! cell by cell, so that each cell's statistics are visited once per stage of winds.

use crate::prefetch::{Hint, prefetch};
use crate::propagate::LANES;
use crate::reduce::moments::{Part, Ways};

/// Most lane groups in a batch.
const BATCH_GROUPS: usize = 64;
/// Most bytes of window extremes in a batch: with many cells (a flexible vehicle's
/// stations in two planes and their resultants) a batch has fewer groups. A batch is
/// the run of winds whose values each cell's moment sums add up in one f64 sum before
/// they are rounded to fixed point (see [`crate::reduce::moments::MomentSums`]), so it
/// fixes the bits of every mean and standard deviation, whatever the stage holds.
const BATCH_BYTES: usize = 384 << 20;
/// Most bytes of window extremes a stage holds, so that the stage does not grow with the
/// model beyond this; a batch larger than the stage is counted in parts, each cell's
/// f64 moment sums carried from part to part. A cell visited with fewer values costs
/// little more per value, because it holds the values inside its brackets back until
/// many can be searched at once (see [`crate::reduce::envelope::Pending`]): a visit needs
/// only the cell's gaps, tail and moment sums. On W2 (85,120 cells, whose lane group of
/// extremes is 10.9 MB, a batch of 36 groups) this is four groups, the kernel's run: the
/// two workers' stages take 87 MB, against 453 MB for twenty groups each, for a reduction
/// about a fifth slower (its thread time 0.86-0.89 of the propagation's against 0.73 at
/// 100,000 winds).
const STAGE_BYTES: usize = 48 << 20;
/// Cells whose staged values are gathered together into one cache-sized tile.
const TILE_CELLS: usize = 32;

/// Window extremes of up to a batch of lane groups (fewer for many cells), written
/// there by the kernel (`[group][cell][lane]`), and counted cell by cell:
/// counting visits each cell's counters once per stage of winds instead of once per wind
/// (the counters of all cells are far larger than a core's cache). The values are
/// gathered into cell-major rows [`TILE_CELLS`] cells at a time, so the gather reads a
/// few long runs per group instead of one short run per cell and page.
pub struct Staged {
    cells: usize,
    /// Groups it holds: a batch, or fewer to stay within [`STAGE_BYTES`].
    capacity: usize,
    /// Groups in a batch: at most [`BATCH_GROUPS`], fewer to stay within [`BATCH_BYTES`].
    batch: usize,
    /// Groups of the current batch counted before those staged.
    counted: usize,
    /// Good values of the current batch counted before those staged (the same for every
    /// cell: a wind is good in all of its cells or none).
    counted_values: usize,
    groups: Vec<f64>,
    ok: Vec<[bool; LANES]>,
    tile: Vec<f64>,
    /// Each cell's moment sums of the current batch's counted parts; empty where a
    /// batch fits the stage.
    ways: Vec<Ways>,
}

impl Staged {
    /// An empty stage for `cells` cells, with room for at least `min_groups` groups.
    pub fn new(cells: usize, min_groups: usize) -> Staged {
        let (capacity, batch) = Self::capacity(cells, min_groups);
        Self::sized(cells, capacity, batch)
    }

    /// An empty stage for `cells` cells that holds `capacity` groups of batches of `batch`.
    fn sized(cells: usize, capacity: usize, batch: usize) -> Staged {
        Staged {
            cells,
            capacity,
            batch,
            counted: 0,
            counted_values: 0,
            groups: vec![0.0; capacity * cells * LANES],
            ok: Vec::with_capacity(capacity),
            tile: vec![0.0; TILE_CELLS * capacity * LANES],
            ways: vec![Ways::default(); if batch > capacity { cells } else { 0 }],
        }
    }

    /// Groups a stage for `cells` cells holds, and groups in a batch, each at least
    /// `min_groups` (the groups the kernel runs at a time). The stage holds a whole number
    /// of `min_groups`: it is counted when the next run's groups do not fit, so room for
    /// fewer would never be filled.
    fn capacity(cells: usize, min_groups: usize) -> (usize, usize) {
        let group_bytes = (cells * LANES * std::mem::size_of::<f64>()).max(1);
        let groups = |bytes: usize| (bytes / group_bytes).clamp(min_groups, BATCH_GROUPS.max(min_groups));
        let batch = groups(BATCH_BYTES);
        let stage = groups(STAGE_BYTES).min(batch);
        (if stage < batch { stage / min_groups.max(1) * min_groups.max(1) } else { stage }, batch)
    }

    /// Bytes of a stage [`Self::new`] makes: its groups, its tile, and the moment sums it
    /// carries.
    pub fn bytes(cells: usize, min_groups: usize) -> u64 {
        let (capacity, batch) = Self::capacity(cells, min_groups);
        let carried = if batch > capacity { cells * std::mem::size_of::<Ways>() } else { 0 };
        ((cells + TILE_CELLS) * capacity * LANES * std::mem::size_of::<f64>() + carried) as u64
    }

    /// Whether the staged groups must be counted before `groups` more are staged, and if
    /// so whether they end a batch (`Some(true)`: `groups` more would not fit the batch)
    /// or only fill the stage (`Some(false)`).
    pub fn count_before(&self, groups: usize) -> Option<bool> {
        if self.counted + self.ok.len() + groups > self.batch {
            Some(true)
        } else if self.ok.len() + groups > self.capacity {
            Some(false)
        } else {
            None
        }
    }

    /// Room for the next `groups` groups (`cells[cell · LANES + lane]` each).
    pub fn room(&mut self, groups: usize) -> &mut [f64] {
        let block = self.cells * LANES;
        &mut self.groups[self.ok.len() * block..(self.ok.len() + groups) * block]
    }

    /// The groups last given [`Self::room`] are written; `ok[g][lane]`: whether the lane
    /// holds a good wind (only good winds are counted).
    pub fn filled(&mut self, ok: &[[bool; LANES]]) {
        self.ok.extend_from_slice(ok);
    }

    /// Whether no group is staged.
    pub fn is_empty(&self) -> bool {
        self.ok.is_empty()
    }

    /// Call `each(cell, values, part)` for every cell of `cells` with its staged good
    /// values in wind order (the same values however the cells are asked for), and where
    /// they fall in the batch: its last part when `last` (the caller starts the next batch
    /// after these: see [`Self::count_before`]).
    pub fn read(&mut self, cells: std::ops::Range<usize>, last: bool, mut each: impl FnMut(usize, &[f64], Part<'_>)) {
        assert!(last || !self.ways.is_empty(), "a batch that fits the stage is counted whole");
        let block = self.cells * LANES;
        let winds: usize = self.ok.iter().map(|ok| ok.iter().filter(|&&ok| ok).count()).sum();
        for first in cells.clone().step_by(TILE_CELLS) {
            let tile_cells = TILE_CELLS.min(cells.end - first);
            let run = |g: usize| g * block + first * LANES..g * block + (first + tile_cells) * LANES;
            let mut at = 0;
            for (g, ok) in self.ok.iter().enumerate() {
                // The next group's run is a page or so of its own, too short a stream for
                // the hardware prefetcher to find in time.
                if g + 1 < self.ok.len() {
                    prefetch(&self.groups[run(g + 1)], Hint::L1);
                }
                let lanes = &self.groups[run(g)];
                let good = ok.iter().filter(|&&ok| ok).count();
                for (c, lanes) in lanes.chunks_exact(LANES).enumerate() {
                    let row = &mut self.tile[c * winds + at..c * winds + at + good];
                    if let Ok(row) = <&mut [f64; LANES]>::try_from(&mut *row) {
                        *row = lanes.try_into().expect("LANES values");
                    } else {
                        for (slot, (&v, _)) in row.iter_mut().zip(lanes.iter().zip(ok).filter(|(_, ok)| **ok)) {
                            *slot = v;
                        }
                    }
                }
                at += good;
            }
            for c in 0..tile_cells {
                let cell = first + c;
                let mut whole = Ways::default();
                let ways = if self.ways.is_empty() { &mut whole } else { &mut self.ways[cell] };
                each(cell, &self.tile[c * winds..(c + 1) * winds], Part { ways, at: self.counted_values, last });
            }
        }
    }

    /// Empty the stage, after a [`Self::read`] of every cell with `last`.
    pub fn clear(&mut self, last: bool) {
        if last {
            (self.counted, self.counted_values) = (0, 0);
        } else {
            self.counted += self.ok.len();
            self.counted_values += self.ok.iter().map(|ok| ok.iter().filter(|&&ok| ok).count()).sum::<usize>();
        }
        self.ok.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reduce::moments::MomentSums;
    use rand::{RngExt, SeedableRng};

    /// Runs of 4 groups (the last of a block shorter) through a stage that holds part of a
    /// batch and one that holds it whole, with failed winds among them: each cell gets the
    /// same values in the same order, and the same moment sums to the bit.
    #[test]
    fn a_batch_counted_in_parts_gives_what_it_gives_whole() {
        let rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let (cells, batch) = (3, 20);
        let rounds: Vec<usize> = [4, 4, 4, 4, 4, 4, 4, 2].iter().copied().cycle().take(24).collect();
        let count = |capacity: usize| {
            let mut rng = rng.clone();
            let mut staged = Staged::sized(cells, capacity, batch);
            let (mut sums, mut seen) = (MomentSums::new(cells), vec![Vec::new(); cells]);
            let mut flush = |staged: &mut Staged, last: bool| {
                staged.read(0..cells, last, |cell, values, part| {
                    sums.as_mut().add_part(cell, values, 1.0, 2, part);
                    seen[cell].extend_from_slice(values);
                });
                staged.clear(last);
            };
            for (r, &groups) in rounds.iter().enumerate() {
                if let Some(last) = staged.count_before(groups) {
                    flush(&mut staged, last);
                }
                for v in staged.room(groups) {
                    *v = rng.random::<f64>();
                }
                let ok: Vec<[bool; LANES]> = (0..groups).map(|_| std::array::from_fn(|_| rng.random::<f64>() < 0.9)).collect();
                staged.filled(&ok);
                // A block of 8 runs ends its batch.
                if r % 8 == 7 {
                    flush(&mut staged, true);
                }
            }
            (sums, seen)
        };
        let whole = count(batch);
        for capacity in [4, 8, 12] {
            let parts = count(capacity);
            assert_eq!(parts.1, whole.1, "capacity {capacity}: the values");
            assert_eq!(parts.0, whole.0, "capacity {capacity}: the moment sums");
        }
        assert!(whole.1[0].len() > 300, "{} values a cell", whole.1[0].len());
    }
}
