//! The pilot's values of every cell, held as the workers produce them.
//!
//! The pilot's values are the largest data of a run (on a flexible vehicle in two planes,
//! 85,120 cells × 2,048 winds × 8 bytes: 1.4 GB), so they are written once, where it is produced, and
//! never copied whole: each worker fills one chunk of consecutive pilot winds, cell-major, and
//! the layout gathers one cell's values at a time from the chunks into a scratch row. A
//! chunk is held in segments of [`SEGMENT_CELLS`] cells, and the layout frees each segment
//! once its cells are laid out, so that the layout grows as the pilot shrinks instead of
//! on top of it. Where even that is too much ([`PASS_BYTES`]), the pilot winds are
//! simulated in passes, each keeping the values of the next range of cells only.

/// Most bytes of pilot values a pass keeps. Each pass simulates the pilot's winds again
/// (on the two-plane flexible vehicle about 1 s on two threads, against a run of about
/// 100 s at 100,000 winds; its 1.4 GB of pilot values take three passes), and the values
/// of fewer cells keep the pilot's phase of the run below its main pass in memory (the
/// layout grows beside the pass's values).
pub const PASS_BYTES: usize = 512 << 20;

/// The consecutive cell ranges whose pilot values a pass of `winds` pilot winds keeps,
/// each within [`PASS_BYTES`] (but at least a segment) and a whole number of
/// [`SEGMENT_CELLS`].
pub fn passes(cells: usize, winds: usize) -> Vec<std::ops::Range<usize>> {
    let segment_bytes = (SEGMENT_CELLS * winds * std::mem::size_of::<f64>()).max(1);
    let per_pass = (PASS_BYTES / segment_bytes).max(1) * SEGMENT_CELLS;
    (0..cells).step_by(per_pass).map(|first| first..(first + per_pass).min(cells)).collect()
}

/// Cells of a pilot segment: 8 MB of a chunk of 1,024 winds.
pub const SEGMENT_CELLS: usize = 1024;

/// The values of a range of cells for one run of consecutive pilot winds.
#[derive(Debug, Clone)]
pub struct PilotChunk {
    /// Winds in the chunk.
    winds: usize,
    /// The first cell it holds.
    first: usize,
    /// Whether each wind is good (a failed wind's values are left out).
    good: Vec<bool>,
    /// Segment k holds cells from `first + k · SEGMENT_CELLS` (`at`): `[(cell − at) · winds +
    /// i]` is its cell `cell` of the chunk's wind `i`. Emptied as the layout is made.
    segments: Vec<Vec<f64>>,
}

impl PilotChunk {
    /// Room for `winds` winds of the cells `cells`.
    pub fn new(cells: std::ops::Range<usize>, winds: usize) -> PilotChunk {
        let segment = |at: usize| vec![0.0; (cells.end - at).min(SEGMENT_CELLS) * winds];
        let segments = cells.clone().step_by(SEGMENT_CELLS).map(segment).collect();
        PilotChunk { winds, first: cells.start, good: Vec::with_capacity(winds), segments }
    }

    fn cells(&self) -> usize {
        self.segments.iter().map(|s| s.len()).sum::<usize>() / self.winds.max(1)
    }

    /// Add the next lane group: `lanes[cell · lanes_len + lane]` (the kernel's layout of one
    /// group's window extremes, every cell), of which the first `ok.len()` lanes are winds
    /// of the chunk.
    pub fn push_group(&mut self, lanes: &[f64], lanes_len: usize, ok: &[bool]) {
        let (at, winds) = (self.good.len(), ok.len());
        assert!(at + winds <= self.winds, "a pilot chunk holds {} winds", self.winds);
        let rows = self.segments.iter_mut().flat_map(|s| s.chunks_exact_mut(self.winds));
        for (row, group) in rows.zip(lanes.chunks_exact(lanes_len).skip(self.first)) {
            row[at..at + winds].copy_from_slice(&group[..winds]);
        }
        self.good.extend_from_slice(ok);
    }
}

/// The pilot's values of a range of cells, in chunks of consecutive winds (in wind order).
#[derive(Debug, Clone)]
pub struct PilotValues {
    cells: std::ops::Range<usize>,
    chunks: Vec<PilotChunk>,
}

impl PilotValues {
    /// The pilot of the cells `cells` from its chunks, in wind order.
    pub fn from_chunks(cells: std::ops::Range<usize>, chunks: Vec<PilotChunk>) -> PilotValues {
        let holds = |c: &PilotChunk| c.winds == 0 || (c.first == cells.start && c.cells() == cells.len());
        assert!(chunks.iter().all(holds), "every chunk holds the pilot's cells");
        PilotValues { cells, chunks }
    }

    /// The cells it holds.
    pub fn cells(&self) -> std::ops::Range<usize> {
        self.cells.clone()
    }

    /// Cell `cell`'s good values in wind order, into `out` (emptied first).
    pub fn gather(&self, cell: usize, out: &mut Vec<f64>) {
        out.clear();
        let from_first = cell - self.cells.start;
        let (segment, at) = (from_first / SEGMENT_CELLS, from_first % SEGMENT_CELLS);
        for chunk in &self.chunks {
            let values = &chunk.segments[segment];
            assert!(!values.is_empty() || chunk.winds == 0, "cell {cell} of the pilot is freed");
            let row = &values[at * chunk.winds..(at + 1) * chunk.winds];
            out.extend(row.iter().zip(&chunk.good).filter(|(_, good)| **good).map(|(&v, _)| v));
        }
    }

    /// Free the values of the cells before `cell` that fill whole segments.
    pub fn free_before(&mut self, cell: usize) {
        let whole = cell.saturating_sub(self.cells.start) / SEGMENT_CELLS;
        for chunk in &mut self.chunks {
            chunk.segments.iter_mut().take(whole).for_each(|s| *s = Vec::new());
        }
    }
}

/// One good value per wind for each cell (`pilot[cell][wind]`, every cell the same length).
impl From<Vec<Vec<f64>>> for PilotValues {
    fn from(pilot: Vec<Vec<f64>>) -> PilotValues {
        let winds = pilot.first().map_or(0, Vec::len);
        assert!(pilot.iter().all(|v| v.len() == winds), "every cell has a value of every wind");
        let mut chunk = PilotChunk::new(0..pilot.len(), winds);
        for (row, values) in chunk.segments.iter_mut().flat_map(|s| s.chunks_exact_mut(winds.max(1))).zip(&pilot) {
            row.copy_from_slice(values);
        }
        chunk.good = vec![true; winds];
        PilotValues::from_chunks(0..pilot.len(), vec![chunk])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_gather_their_good_values_in_wind_order_across_chunks() {
        // Two cells; lanes of 4; chunk one holds winds 0-4 (wind 2 failed), chunk two 5-6.
        let group = |first: f64| -> Vec<f64> { (0..2).flat_map(|c| (0..4).map(move |l| first + l as f64 + 100.0 * c as f64)).collect() };
        let mut one = PilotChunk::new(0..2, 5);
        one.push_group(&group(0.0), 4, &[true, true, false, true]);
        one.push_group(&group(4.0), 4, &[true]);
        let mut two = PilotChunk::new(0..2, 2);
        two.push_group(&group(5.0), 4, &[true, true]);
        let pilot = PilotValues::from_chunks(0..2, vec![one, two]);
        let mut out = Vec::new();
        pilot.gather(0, &mut out);
        assert_eq!(out, [0.0, 1.0, 3.0, 4.0, 5.0, 6.0]);
        pilot.gather(1, &mut out);
        assert_eq!(out, [100.0, 101.0, 103.0, 104.0, 105.0, 106.0]);
        let same: PilotValues = vec![vec![1.0, 2.0], vec![3.0, 4.0]].into();
        same.gather(1, &mut out);
        assert_eq!(out, [3.0, 4.0]);
    }

    /// Passes cover the cells one after the other, in whole segments within
    /// [`PASS_BYTES`] (one segment at least), and a pilot of a later range of cells
    /// gathers its own cells' values from the kernel's rows of every cell.
    #[test]
    fn passes_cover_the_cells_in_ranges_of_whole_segments() {
        let per_pass = PASS_BYTES / (SEGMENT_CELLS * 2048 * 8) * SEGMENT_CELLS;
        let ranges = passes(85_424, 2048);
        assert_eq!(ranges.len(), 85_424usize.div_ceil(per_pass));
        assert!(ranges.windows(2).all(|w| w[0].end == w[1].start && w[0].len() == per_pass));
        assert_eq!((ranges[0].start, ranges[ranges.len() - 1].end), (0, 85_424));
        let one = passes(10, 1 << 30);
        assert!(one.len() == 1 && one[0] == (0..10), "one pass of one segment at least: {one:?}");
        // Cells 1-2 of 3, lanes of 2: the chunk keeps rows 1 and 2.
        let mut chunk = PilotChunk::new(1..3, 2);
        chunk.push_group(&[0.0, 1.0, 10.0, 11.0, 20.0, 21.0], 2, &[true, true]);
        let pilot = PilotValues::from_chunks(1..3, vec![chunk]);
        let mut out = Vec::new();
        pilot.gather(2, &mut out);
        assert_eq!(out, [20.0, 21.0]);
        pilot.gather(1, &mut out);
        assert_eq!(out, [10.0, 11.0]);
    }

    #[test]
    fn cells_past_a_freed_segment_keep_their_values() {
        let cells = SEGMENT_CELLS + 6;
        let value = |cell: usize, wind: usize| (cell * 10 + wind) as f64;
        let mut pilot: PilotValues = (0..cells).map(|c| (0..3).map(|w| value(c, w)).collect()).collect::<Vec<Vec<f64>>>().into();
        let mut out = Vec::new();
        for cell in [0, SEGMENT_CELLS - 1, SEGMENT_CELLS, cells - 1] {
            pilot.gather(cell, &mut out);
            assert_eq!(out, [value(cell, 0), value(cell, 1), value(cell, 2)]);
        }
        pilot.free_before(SEGMENT_CELLS + 3);
        assert!(pilot.chunks[0].segments[0].is_empty(), "the first segment's cells are all before");
        pilot.gather(SEGMENT_CELLS + 1, &mut out);
        assert_eq!(out, [value(SEGMENT_CELLS + 1, 0), value(SEGMENT_CELLS + 1, 1), value(SEGMENT_CELLS + 1, 2)]);
    }
}
