//! One set of envelope counts shared by every worker of a run: the counters, tails, moment
//! sums and held bins of consecutive cells form a shard behind a lock, and a worker counts
//! its stage into the shards one after the other, taking those that are free first.
//!
//! Each worker with a copy of its own would hold the counters of every cell (on a large
//! model most of a run's memory) once more. Sharing one set changes no result: counts and
//! moment sums are integers and the tails keep the same values, whatever the order in
//! which the workers' values arrive (see [`super`]).

use std::ops::Range;
use std::sync::{Mutex, TryLockError};

use rayon::prelude::*;

use super::held::Held;
use super::{CellLayout, CountScratch, EnvelopeCounts, Pending, Tail};
use crate::prefetch::Hint;
use crate::reduce::moments::{MomentsMut, Part, Ways};

/// Shards a run's cells are cut into: many more than workers, so that a worker rarely
/// finds the next shard taken.
const SHARDS: usize = 128;

/// The counts of the consecutive cells `cells`, borrowed from an [`EnvelopeCounts`] with
/// the bins a [`Pending`] holds for them.
#[derive(Debug)]
pub struct CellsMut<'a> {
    cells: Range<usize>,
    /// The first cell's first counter: where `counts` starts.
    first_counter: usize,
    counts: &'a mut [u16],
    /// The cells' wraps (see [`EnvelopeCounts::wraps`]).
    wraps: &'a mut [Vec<u16>],
    tails: &'a mut [Tail],
    moments: MomentsMut<'a>,
    held: Held<'a>,
}

impl<'a> CellsMut<'a> {
    /// Every cell of `counts`, with the bins `pending` holds for them.
    pub fn new(counts: &'a mut EnvelopeCounts, pending: &'a mut Pending) -> CellsMut<'a> {
        CellsMut {
            cells: 0..counts.tails.len(),
            first_counter: 0,
            counts: &mut counts.counts,
            wraps: &mut counts.wraps,
            tails: &mut counts.tails,
            moments: counts.moments.as_mut(),
            held: pending.as_mut(),
        }
    }

    /// The cells before `cell` and the rest.
    fn split_at(self, layout: &CellLayout, cell: usize) -> (CellsMut<'a>, CellsMut<'a>) {
        let CellsMut { cells, first_counter, counts, wraps, tails, moments, held } = self;
        let at = cell - cells.start;
        let counter = layout.counters_of(cell).start;
        let (counts, more_counts) = counts.split_at_mut(counter - first_counter);
        let (wraps, more_wraps) = wraps.split_at_mut(at);
        let (tails, more_tails) = tails.split_at_mut(at);
        let (moments, more_moments) = moments.split_at(at);
        let (held, more_held) = held.split_at(at, layout.gaps_of(cell).start);
        (
            CellsMut { cells: cells.start..cell, first_counter, counts, wraps, tails, moments, held },
            CellsMut {
                cells: cell..cells.end,
                first_counter: counter,
                counts: more_counts,
                wraps: more_wraps,
                tails: more_tails,
                moments: more_moments,
                held: more_held,
            },
        )
    }

    /// The cells it holds.
    pub fn cells(&self) -> Range<usize> {
        self.cells.clone()
    }

    /// Count `values` of `cell` (one of [`Self::cells`]): into its moment sums, its tail
    /// when it has one, and its bins, held back in the cell's [`Pending`]. `scratch`
    /// is the caller's, kept from cell to cell.
    pub fn count(&mut self, layout: &CellLayout, cell: usize, values: &[f64], scratch: &mut CountScratch) {
        self.count_part(layout, cell, values, scratch, Part { ways: &mut Ways::default(), at: 0, last: true });
    }

    /// [`Self::count`] for values that are a `part` of the run the cell's moment sums add
    /// up at once (see [`Part`]).
    pub fn count_part(&mut self, layout: &CellLayout, cell: usize, values: &[f64], scratch: &mut CountScratch, part: Part<'_>) {
        let at = cell - self.cells.start;
        self.warm_ahead(layout, cell, values.len());
        self.moments.add_part(at, values, layout.shift[cell], layout.moment_exponent[cell], part);
        let k = layout.tail[cell] as usize;
        if k > 0 {
            self.tails[at].push_all(values, k);
        }
        let counts = cell_counts(self.counts, self.first_counter, layout, cell);
        let wraps = &mut self.wraps[at];
        if self.held.must_search(at, values.len()) {
            search_held(&mut self.held, layout, cell, at, counts, wraps, scratch);
        }
        let held = &mut self.held;
        let gaps = layout.gaps_of(cell);
        if let Some((room, gap_counts)) = held.value_room(at, values.len(), gaps.clone()) {
            let n = layout.classify_cell(cell, values, gap_counts, room, scratch);
            held.values_added(at, n);
        } else {
            // More values than a cell holds: those inside are searched at once.
            let mut inside = std::mem::take(&mut scratch.inside);
            inside.resize(inside.len().max(values.len()), 0.0);
            let n = layout.classify_cell(cell, values, held.gaps(gaps), &mut inside[..values.len()], scratch);
            layout.search_cell(cell, &inside[..n], &mut scratch.found);
            scratch.inside = inside;
            held.hold(at, &scratch.found, counts, wraps);
        }
    }

    /// Ask ahead for what the next cells' visits of `values` values read and write: the
    /// places where the held values, bins and tail values of the cell [`WARM_L1_AHEAD`]
    /// on go, and the edges and held values of the cells [`WARM_L1_AHEAD`] and
    /// [`WARM_L2_AHEAD`] on whose visit will search. The
    /// rest of what a visit reads (bracket ends, gaps' counts, tails, moment sums) lies in
    /// runs over the cells that the hardware prefetcher follows.
    fn warm_ahead(&self, layout: &CellLayout, cell: usize, values: usize) {
        let at = cell - self.cells.start;
        if cell + WARM_L1_AHEAD < self.cells.end {
            self.held.ask_for(at + WARM_L1_AHEAD, values);
            self.tails[at + WARM_L1_AHEAD].ask_for_next();
        }
        for (ahead, hint) in [(WARM_L2_AHEAD, Hint::L2), (WARM_L1_AHEAD, Hint::L1)] {
            if cell + ahead < self.cells.end && self.held.searches(at + ahead, values) {
                layout.warm_edges(cell + ahead, hint);
                self.held.warm_values(at + ahead, hint);
            }
        }
    }

    /// Add every held value and bin to the counters, as each reader of the counts needs.
    pub fn add_held(&mut self, layout: &CellLayout) {
        let mut scratch = CountScratch::default();
        for cell in self.cells() {
            let at = cell - self.cells.start;
            let counts = cell_counts(self.counts, self.first_counter, layout, cell);
            let wraps = &mut self.wraps[at];
            search_held(&mut self.held, layout, cell, at, counts, wraps, &mut scratch);
            self.held.add(at, counts, wraps);
            self.held.add_gaps(layout, cell, counts, wraps);
        }
    }
}

/// How many cells ahead [`CellsMut::count_part`] asks for a cell's bracket ends and gap
/// counters, and for the edges of a cell whose visit searches: into the second-level
/// cache four cells ahead, and from there into the first two ahead. A cell's edges are
/// some 70 cache lines on the two-plane flexible vehicle, more than the first level's
/// misses in flight: asked for into it from memory two cells ahead alone, they took 5 %
/// more of the reduction (its thread time against the propagation's, 0.66 against 0.63,
/// three runs of each at 20,000 winds, alternating).
const WARM_L2_AHEAD: usize = 4;
const WARM_L1_AHEAD: usize = 2;

/// Search the values `held` holds for `cell` (numbered `at` in it) and hold their bins,
/// adding to its counters (`counts` and `wraps`) when the bins it holds are full.
fn search_held(
    held: &mut Held<'_>,
    layout: &CellLayout,
    cell: usize,
    at: usize,
    counts: &mut [u16],
    wraps: &mut Vec<u16>,
    scratch: &mut CountScratch,
) {
    layout.search_cell(cell, held.values(at), &mut scratch.found);
    held.clear_values(at);
    held.hold(at, &scratch.found, counts, wraps);
}

/// The counters of `cell` in `counts`, a slice of the layout's counters from
/// `first_counter` on.
fn cell_counts<'c>(counts: &'c mut [u16], first_counter: usize, layout: &CellLayout, cell: usize) -> &'c mut [u16] {
    let counters = layout.counters_of(cell);
    &mut counts[counters.start - first_counter..counters.end - first_counter]
}

/// One [`EnvelopeCounts`] and its [`Pending`] cut into [`SHARDS`] shards of
/// consecutive cells, each behind its own lock, for the workers of a run to count into
/// side by side.
pub struct CountShards<'a> {
    shards: Vec<Mutex<CellsMut<'a>>>,
}

impl<'a> CountShards<'a> {
    /// `counts` of `layout`'s cells and the bins `pending` holds for them, in shards.
    pub fn new(layout: &CellLayout, counts: &'a mut EnvelopeCounts, pending: &'a mut Pending) -> CountShards<'a> {
        let cells = counts.tails.len();
        let shards = SHARDS.min(cells).max(1);
        let mut rest = CellsMut::new(counts, pending);
        let mut out = Vec::with_capacity(shards);
        for s in 1..shards {
            let (shard, more) = rest.split_at(layout, s * cells / shards);
            out.push(Mutex::new(shard));
            rest = more;
        }
        out.push(Mutex::new(rest));
        CountShards { shards: out }
    }

    /// Call `each` once with every shard, for worker `worker` of `workers`: from a shard
    /// of its own (spread over the shards by worker), taking the next shard that is free
    /// and coming back to the busy ones; it waits for a lock only when every shard it has
    /// left is busy.
    pub fn each(&self, worker: usize, workers: usize, mut each: impl FnMut(&mut CellsMut<'a>)) {
        let n = self.shards.len();
        let start = worker % workers.max(1) * n / workers.max(1);
        let mut left: Vec<usize> = (0..n).map(|i| (start + i) % n).collect();
        while !left.is_empty() {
            let before = left.len();
            left.retain(|&s| match self.shards[s].try_lock() {
                Ok(mut shard) => {
                    each(&mut shard);
                    false
                }
                Err(TryLockError::WouldBlock) => true,
                Err(TryLockError::Poisoned(_)) => panic!("a worker panicked while counting"),
            });
            if left.len() == before {
                let s = left.remove(0);
                each(&mut self.shards[s].lock().expect("no worker panicked while counting"));
            }
        }
    }

    /// Add every held bin to the counters, the shards side by side on the current pool;
    /// returns the time it took, summed over the shards, s.
    pub fn add_held(&mut self, layout: &CellLayout) -> f64 {
        self.shards
            .par_iter_mut()
            .map(|shard| {
                let start = std::time::Instant::now();
                shard.get_mut().expect("no worker panicked while counting").add_held(layout);
                start.elapsed().as_secs_f64()
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// Two workers counting blocks of winds into the shards at once, each from its own
    /// shard and in whatever order the locks allow, give the counts, tails and moment
    /// sums of one worker counting every block in order.
    #[test]
    fn two_workers_through_the_shards_count_what_one_does_alone() {
        let (cells, winds, block) = (300, 6_000, 150);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let values: Vec<Vec<f64>> = (0..cells)
            .map(|cell| {
                let normal = Normal::new(cell as f64, 1.0 + cell as f64 / 100.0).unwrap();
                (0..winds).map(|_| normal.sample(&mut rng)).collect()
            })
            .collect();
        let pilot: Vec<Vec<f64>> = values.iter().map(|v| v[..crate::reduce::envelope::PILOT_WINDS as usize].to_vec()).collect();
        let layout = CellLayout::from_pilot(pilot, &[0.5, 0.9, 0.99865], winds as u64);
        assert!(layout.tail.iter().all(|&k| k > 0), "every cell has a tail");
        let blocks: Vec<std::ops::Range<usize>> = (0..winds).step_by(block).map(|b| b..b + block).collect();

        let (mut alone, mut alone_pending) = (layout.empty(), Pending::new(&layout));
        let mut one = CellsMut::new(&mut alone, &mut alone_pending);
        let mut scratch = CountScratch::default();
        for b in &blocks {
            for (cell, v) in values.iter().enumerate() {
                one.count(&layout, cell, &v[b.clone()], &mut scratch);
            }
        }
        one.add_held(&layout);

        let (mut shared, mut shared_pending) = (layout.empty(), Pending::new(&layout));
        let mut shards = CountShards::new(&layout, &mut shared, &mut shared_pending);
        assert_eq!(shards.shards.len(), SHARDS);
        std::thread::scope(|scope| {
            for worker in 0..2 {
                let (shards, layout, values, blocks) = (&shards, &layout, &values, &blocks);
                scope.spawn(move || {
                    let mut scratch = CountScratch::default();
                    for b in blocks.iter().skip(worker).step_by(2) {
                        shards.each(worker, 2, |part| {
                            for cell in part.cells() {
                                part.count(layout, cell, &values[cell][b.clone()], &mut scratch);
                            }
                        });
                    }
                });
            }
        });
        shards.add_held(&layout);
        drop(shards);

        assert_eq!(shared.counts, alone.counts);
        assert_eq!(shared.wraps, alone.wraps);
        assert_eq!(shared.moments, alone.moments);
        for cell in 0..cells {
            let k = layout.tail[cell] as usize;
            assert_eq!(shared.tails[cell].most_extreme(k), alone.tails[cell].most_extreme(k), "cell {cell}");
        }
        let counted: u64 = (0..cells).map(|cell| shared.cell_counts(&layout, cell).iter().sum::<u64>()).sum();
        assert_eq!(counted, (cells * winds) as u64);
    }

    /// Values counted in visits small enough to be held back (searched later, many at a
    /// time, some left held until the end) give the counts and tails of the same values
    /// counted in visits too large to hold, whose values inside are searched at once.
    #[test]
    fn values_held_back_count_what_values_searched_at_once_do() {
        let (cells, winds) = (40, 5_000);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let values: Vec<Vec<f64>> = (0..cells)
            .map(|cell| {
                let normal = Normal::new(0.0, 1.0 + cell as f64).unwrap();
                (0..winds).map(|_| normal.sample(&mut rng)).collect()
            })
            .collect();
        let pilot: Vec<Vec<f64>> = values.iter().map(|v| v[..crate::reduce::envelope::PILOT_WINDS as usize].to_vec()).collect();
        let layout = CellLayout::from_pilot(pilot, &[0.5, 0.9, 0.99865], winds as u64);
        let count = |visit: usize| {
            let (mut acc, mut pending, mut scratch) = (layout.empty(), Pending::new(&layout), CountScratch::default());
            let mut all = CellsMut::new(&mut acc, &mut pending);
            for from in (0..winds).step_by(visit) {
                for (cell, v) in values.iter().enumerate() {
                    all.count(&layout, cell, &v[from..(from + visit).min(winds)], &mut scratch);
                }
            }
            all.add_held(&layout);
            acc
        };
        let at_once = count(super::super::held::VALUES_PER_CELL + 1);
        for visit in [48, 64, 100] {
            let held = count(visit);
            assert_eq!((&held.counts, &held.wraps), (&at_once.counts, &at_once.wraps), "visits of {visit}");
            for cell in 0..cells {
                let k = layout.tail[cell] as usize;
                assert_eq!(held.tails[cell].most_extreme(k), at_once.tails[cell].most_extreme(k), "cell {cell}");
            }
        }
        let counted: u64 = (0..cells).map(|cell| at_once.cell_counts(&layout, cell).iter().sum::<u64>()).sum();
        assert_eq!(counted, (cells * winds) as u64);
    }
}
