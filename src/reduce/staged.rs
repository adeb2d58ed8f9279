//! The stage between the propagation kernel and the statistics: a worker's window
//! extremes of several lane groups, written by the kernel group by group and read back
//! cell by cell, so that each cell's statistics are visited once per batch of winds.

use crate::propagate::LANES;

/// Most lane groups staged before their values are counted.
const STAGED_GROUPS: usize = 64;
/// Most bytes of window extremes a stage holds: with many cells (a flexible vehicle's
/// stations in two planes and their resultants) fewer groups are staged, so the stage
/// does not grow with the model beyond this. Fewer winds per visit of a cell cost time
/// (each visit of its bins costs about the same however few values it brings): on W2,
/// 96 MiB (6 groups) took 1.8 ms of reduction per wind, 384 MiB (35 groups) 1.1 ms.
const STAGE_BYTES: usize = 384 << 20;
/// Cells whose staged values are gathered together into one cache-sized tile.
const TILE_CELLS: usize = 32;

/// Window extremes of up to [`STAGED_GROUPS`] lane groups (fewer for many cells), written
/// there by the kernel (`[group][cell][lane]`), and counted cell by cell:
/// counting visits each cell's counters once per batch of winds instead of once per wind
/// (the counters of all cells are far larger than a core's cache). The values are
/// gathered into cell-major rows [`TILE_CELLS`] cells at a time, so the gather reads a
/// few long runs per group instead of one short run per cell and page.
pub struct Staged {
    cells: usize,
    /// Groups it holds: [`STAGED_GROUPS`], or fewer to stay within [`STAGE_BYTES`].
    capacity: usize,
    groups: Vec<f64>,
    ok: Vec<[bool; LANES]>,
    tile: Vec<f64>,
}

impl Staged {
    /// An empty stage for `cells` cells, with room for at least `min_groups` groups.
    pub fn new(cells: usize, min_groups: usize) -> Staged {
        let capacity = Self::capacity(cells, min_groups);
        Staged {
            cells,
            capacity,
            groups: vec![0.0; capacity * cells * LANES],
            ok: Vec::with_capacity(capacity),
            tile: vec![0.0; TILE_CELLS * capacity * LANES],
        }
    }

    /// Groups a stage for `cells` cells holds, with room for at least `min_groups`.
    fn capacity(cells: usize, min_groups: usize) -> usize {
        let group_bytes = (cells * LANES * std::mem::size_of::<f64>()).max(1);
        (STAGE_BYTES / group_bytes).clamp(min_groups, STAGED_GROUPS.max(min_groups))
    }

    /// Bytes of a stage [`Self::new`] makes: its groups and its tile.
    pub fn bytes(cells: usize, min_groups: usize) -> u64 {
        let capacity = Self::capacity(cells, min_groups);
        ((cells + TILE_CELLS) * capacity * LANES * std::mem::size_of::<f64>()) as u64
    }

    /// Whether `groups` more groups fit beside those staged.
    pub fn has_room(&self, groups: usize) -> bool {
        self.ok.len() + groups <= self.capacity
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

    /// Call `each(cell, values)` for every cell of `cells` with its staged good values in
    /// wind order (the same values however the cells are asked for).
    pub fn read(&mut self, cells: std::ops::Range<usize>, mut each: impl FnMut(usize, &[f64])) {
        let block = self.cells * LANES;
        let winds: usize = self.ok.iter().map(|ok| ok.iter().filter(|&&ok| ok).count()).sum();
        for first in cells.clone().step_by(TILE_CELLS) {
            let tile_cells = TILE_CELLS.min(cells.end - first);
            let mut at = 0;
            for (g, ok) in self.ok.iter().enumerate() {
                let lanes = &self.groups[g * block + first * LANES..g * block + (first + tile_cells) * LANES];
                let good = ok.iter().filter(|&&ok| ok).count();
                for (c, lanes) in lanes.chunks_exact(LANES).enumerate() {
                    let row = &mut self.tile[c * winds + at..c * winds + at + good];
                    if good == LANES {
                        row.copy_from_slice(lanes);
                    } else {
                        for (slot, (&v, _)) in row.iter_mut().zip(lanes.iter().zip(ok).filter(|(_, ok)| **ok)) {
                            *slot = v;
                        }
                    }
                }
                at += good;
            }
            for c in 0..tile_cells {
                each(first + c, &self.tile[c * winds..(c + 1) * winds]);
            }
        }
    }

    /// Empty the stage.
    pub fn clear(&mut self) {
        self.ok.clear();
    }
}
