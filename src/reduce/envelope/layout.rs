//! Where each cell counts its values: the edges, brackets, exact-tail sizes and floors
//! fixed from the pilot (the module documentation of [`super`] explains the choices),
//! laid out in flat arrays shared read-only by every worker.

use super::pilot::{PilotValues, SEGMENT_CELLS};
use super::tails::Tail;
use super::{BIG_ATOM, EnvelopeCounts, bin_share, SUB_BINS, cell_extreme, levels, tail_max, tail_size};
use crate::reduce::moments::{MomentSums, scale_exponent};
use crate::reduce::percentile::sort_total;
use crate::resources::return_free_memory;
use crate::schema::Extreme;

/// Most brackets a cell is cut into when atoms are taken out: the most for which
/// [`super::counting`] keeps its counts per bracket end in registers.
const MAX_BRACKETS: usize = 6;

/// Where each cell counts its values, fixed from the pilot for an ensemble of `winds`.
/// Flat arrays, so that pushing touches few cache lines.
///
/// Cell c's edges are `edges[first_edge[c] .. first_edge[c + 1]]`, strictly increasing
/// from −∞ to +∞, and its counters `first_counter[c] .. first_counter[c + 1]`. Each edge
/// but the last starts a spacing `[edges[g], edges[g + 1])` whose values are counted from
/// counter `edge_counter[g]` (numbered from the cell's first) up to the next edge's: in one
/// bin (the gaps below, between and above the brackets, and atoms) or, inside a bracket,
/// in 1 to [`SUB_BINS`] equal bins ([`bins_of_spacing`]). The last edge's counter is the
/// cell's end. With the
/// infinite edges every value has a spacing, so pushing needs no branch on its value.
/// The cell's brackets, `brackets[first_bracket[c] .. first_bracket[c + 1]]`, are its
/// first and last edge (numbered inside the cell): values from the last edge on are in
/// the gap after the bracket. A bracket may be a single edge (none of its values inside:
/// it only ends the gap before it), as around a big atom taken out of a bracket.
#[derive(Debug, Clone, PartialEq)]
pub struct CellLayout {
    /// Ensemble size the layout was made for.
    pub winds: u64,
    /// Edges of all cells.
    pub edges: Vec<f64>,
    /// First edge of each cell, and the end (`cells + 1` entries).
    pub first_edge: Vec<u32>,
    /// First counter of the spacing each edge starts, numbered from its cell's first
    /// counter: a cell's counters number in 16 bits (see [`Self::from_pilot_passes`]), and
    /// edges are the most numerous entries of a layout (36.5 million on the two-plane
    /// flexible vehicle at 100,000 winds, where 32 bits each took 73 MB more).
    pub edge_counter: Vec<u16>,
    /// First counter of each cell, and the end (`cells + 1` entries).
    pub first_counter: Vec<u32>,
    /// First and last edge of every bracket, numbered from its cell's first edge.
    pub brackets: Vec<[u32; 2]>,
    /// First bracket of each cell, and the end (`cells + 1` entries).
    pub first_bracket: Vec<u32>,
    /// Exact tail size per cell (0: none).
    pub tail: Vec<u32>,
    /// Per cell, the edge (numbered inside the cell) of the tail's floor: maxima keep
    /// values at or above it (the −∞ edge: all), minima values below it (+∞: all).
    pub tail_floor: Vec<u32>,
    /// Shift of each cell's moment sums (the pilot mean).
    pub shift: Vec<f64>,
    /// Scale exponent of each cell's moment sums ([`scale_exponent`] of the pilot's
    /// largest |x − shift|; see [`crate::reduce::moments::MomentSums`]).
    pub moment_exponent: Vec<i32>,
    /// Each bracket's first and last edge's value, two per bracket in the order of
    /// `brackets`: taken from the fields above by [`Self::index_bracket_ends`], so that
    /// classifying a cell's values reads one run of a cache line or two, where its ends
    /// are kilobytes apart among its edges.
    pub bracket_ends: Vec<f64>,
}

/// One cell's layout before it is laid out with the others: shift, tail size, and its
/// finite edges with the number of bins of the spacing each starts, and its brackets
/// (first and last of those edges).
struct CellPlan {
    shift: f64,
    /// The pilot's largest |x − shift|, or |shift| where every pilot value is the same
    /// (0 where that is 0 too).
    scale: f64,
    tail: u32,
    tail_floor: u32,
    edges: Vec<(f64, u32)>,
    brackets: Vec<[u32; 2]>,
}

/// Pilot values on each side over which [`bins_of_spacing`] measures the typical spacing.
const NEIGHBOURS: usize = 8;

/// Bins for the spacing that the sorted pilot's value `i` starts, up to the next larger
/// value: as many as its expected share of the sample needs for each bin to hold about
/// `share` of it, from 1 to [`SUB_BINS`].
///
/// The share of the sample between two neighbouring pilot values is the density there
/// times the spacing's width. The density is read from the typical spacing nearby: the
/// mean spacing over [`NEIGHBOURS`] pilot values below, and over as many above, whichever
/// is narrower (the denser side), so that a spacing beside a spike of nearly equal values
/// is judged by the spike. A spacing k times the typical one holds about k/P of the sample
/// (P pilot values). Uniform bins would need [`SUB_BINS`] per spacing everywhere, because
/// the share of one spacing is random (exponential, mean 1/P) and wide ones would
/// otherwise exceed the rank error; measured against its neighbours, a spacing gets many
/// bins only where it is wide, and about two on average.
fn bins_of_spacing(values: &[f64], i: usize, share: f64) -> u32 {
    let n = values.len();
    let v = values[i];
    let next = values[i..].partition_point(|&x| x <= v) + i;
    if next >= n {
        return 1;
    }
    let width = values[next] - v;
    let below = i.min(NEIGHBOURS);
    let above = (n - 1 - next).min(NEIGHBOURS);
    let mean = |from: usize, to: usize, steps: usize| (values[to] - values[from]) / steps as f64;
    let typical = match (below, above) {
        (0, 0) => return SUB_BINS as u32,
        (0, _) => mean(next, next + above, above),
        (_, 0) => mean(i - below, i, below),
        _ => mean(i - below, i, below).min(mean(next, next + above, above)),
    };
    // A zero typical spacing (ties all around), or a zero share, makes it infinite or NaN:
    // the most bins.
    let bins = (width / typical / n as f64 / share).ceil();
    if bins.is_finite() { (bins as u32).clamp(1, SUB_BINS as u32) } else { SUB_BINS as u32 }
}

impl CellLayout {
    /// Layout from the pilot values of every cell; each cell of the extreme
    /// [`cell_extreme`] says.
    pub fn from_pilot(pilot: impl Into<PilotValues>, percentiles: &[f64], winds: u64) -> CellLayout {
        let pilot = pilot.into();
        let cells = pilot.cells().end;
        Self::from_pilot_passes(std::iter::once(pilot), percentiles, winds, cells)
    }

    /// Layout from the pilot values of consecutive ranges of cells, from the first, taken
    /// from `passes` one after the other (see [`super::pilot::passes`]), so that a pass is
    /// laid out and freed before the next is made; `cells` in all.
    pub fn from_pilot_passes(
        passes: impl IntoIterator<Item = PilotValues>,
        percentiles: &[f64],
        winds: u64,
        cells: usize,
    ) -> CellLayout {
        use rayon::prelude::*;
        // Each cell's brackets on its own (in parallel: sorting the pilot is most of it),
        // its values gathered into a worker's scratch row, then laid out one after the
        // other, a pilot segment of cells at a time, each segment freed (and given back to
        // the system) once laid out: the pilot's values are the largest data a run holds,
        // and the layout is not held beside them.
        let mut layout = CellLayout {
            winds,
            edges: Vec::new(),
            first_edge: Vec::new(),
            edge_counter: Vec::new(),
            first_counter: Vec::new(),
            brackets: Vec::new(),
            first_bracket: Vec::new(),
            tail: Vec::new(),
            tail_floor: Vec::new(),
            shift: Vec::new(),
            moment_exponent: Vec::new(),
            bracket_ends: Vec::new(),
        };
        let mut scales = Vec::new();
        let mut counter = 0u32;
        let tail_max = tail_max(cells);
        for mut pilot in passes {
            let cells = pilot.cells();
            assert_eq!(cells.start, layout.tail.len(), "passes hold consecutive cells from the first");
            for first in cells.clone().step_by(SEGMENT_CELLS) {
                let plans: Vec<CellPlan> = (first..(first + SEGMENT_CELLS).min(cells.end))
                    .into_par_iter()
                    .map_init(Vec::new, |values, cell| {
                        pilot.gather(cell, values);
                        Self::cell_plan(values, percentiles, winds, tail_max, cell_extreme(cell))
                    })
                    .collect();
                pilot.free_before(first + SEGMENT_CELLS);
                return_free_memory();
                for plan in plans {
                    layout.shift.push(plan.shift);
                    scales.push(plan.scale);
                    layout.tail.push(plan.tail);
                    layout.tail_floor.push(plan.tail_floor);
                    layout.first_edge.push(layout.edges.len() as u32);
                    layout.first_bracket.push(layout.brackets.len() as u32);
                    // Edges are numbered after the −∞ one.
                    layout.brackets.extend(plan.brackets.iter().map(|&[a, b]| [a + 1, b + 1]));
                    layout.first_counter.push(counter);
                    let mut cell_counter = 0u32;
                    let gap_below = std::iter::once((f64::NEG_INFINITY, 1));
                    for (edge, bins) in gap_below.chain(plan.edges) {
                        layout.edges.push(edge);
                        layout.edge_counter.push(cell_counter as u16);
                        cell_counter += bins;
                    }
                    layout.edges.push(f64::INFINITY);
                    layout.edge_counter.push(u16::try_from(cell_counter).expect("a cell's counters number in 16 bits"));
                    counter += cell_counter;
                }
            }
        }
        // A cell whose pilot values are all zero takes the largest scale of any cell: its
        // later values, if any, are then kept to 2^−60 of that.
        let widest = scales.iter().copied().fold(0.0, f64::max);
        let fallback = if widest > 0.0 { widest } else { 1.0 };
        layout.moment_exponent = scales.iter().map(|&s| scale_exponent(if s > 0.0 { s } else { fallback })).collect();
        layout.first_edge.push(layout.edges.len() as u32);
        layout.first_bracket.push(layout.brackets.len() as u32);
        layout.first_counter.push(counter);
        layout.index_bracket_ends();
        layout
    }

    /// One cell's layout from its pilot values (sorted in place), keeping tails of up to
    /// `tail_max` values exactly.
    fn cell_plan(values: &mut [f64], percentiles: &[f64], winds: u64, tail_max: u64, extreme: Extreme) -> CellPlan {
        sort_total(values);
        let n = values.len();
        let shift = values.iter().sum::<f64>() / n as f64;
        let mut tail = 0;
        // Intervals in probability, joined where they overlap.
        let mut intervals: Vec<(f64, f64)> = Vec::new();
        for q in levels(percentiles, extreme) {
            let k = tail_size(q, winds, extreme);
            if k <= tail_max {
                tail = tail.max(k as u32);
                continue;
            }
            let half = 4.0 * (q * (1.0 - q) / n as f64).sqrt() + 2.0 / n as f64;
            let (a, b) = (q - half, q + half);
            match intervals.last_mut() {
                Some(last) if a <= last.1 => last.1 = b,
                _ => intervals.push((a, b)),
            }
        }
        let mut edges: Vec<(f64, u32)> = Vec::new();
        let mut brackets = Vec::new();
        let last = (n - 1) as f64;
        let held = |v: f64| values.partition_point(|&x| x <= v) - values.partition_point(|&x| x < v);
        // Each big atom taken out of a bracket adds one.
        let mut splits = MAX_BRACKETS.saturating_sub(intervals.len());
        let share = bin_share(winds);
        for (a, b) in intervals {
            let mut start = edges.len();
            let from = (a.max(0.0) * last).floor() as usize;
            let to = (b.min(1.0) * last).ceil() as usize;
            for (i, &v) in values.iter().enumerate().take(to + 1).skip(from) {
                let bins = bins_of_spacing(values, i, share);
                match edges.last_mut() {
                    Some(e) if v < e.0 => {}
                    // A repeated pilot value: the spacing it starts holds it alone.
                    Some(e) if v == e.0 => {
                        e.1 = 1;
                        let atom = edges.len() - 1;
                        edges.push((v.next_up(), bins));
                        // A big one ends its bracket, which goes on after it.
                        if atom >= start && splits > 0 && held(v) >= BIG_ATOM {
                            brackets.push([start as u32, atom as u32]);
                            start = atom + 1;
                            splits -= 1;
                        }
                    }
                    _ => edges.push((v, bins)),
                }
            }
            // The spacing after a bracket is a gap.
            if edges.len() > start {
                edges.last_mut().expect("a new edge").1 = 1;
                brackets.push([start as u32, (edges.len() - 1) as u32]);
            }
        }
        let tail_floor = Self::tail_floor(values, &edges, tail, winds, extreme);
        let spread = values.first().zip(values.last()).map_or(0.0, |(lo, hi)| (lo - shift).abs().max((hi - shift).abs()));
        let scale = if spread > 0.0 { spread } else if shift.is_finite() { shift.abs() } else { 0.0 };
        CellPlan { shift, scale, tail, tail_floor, edges, brackets }
    }

    /// The floor of a tail of `k` values in an ensemble of `winds` (see the module's
    /// doc), from the sorted pilot `values` and the cell's finite `edges`: the edge
    /// nearest the chosen pilot value on the side that keeps more (numbered with the
    /// infinite edges, as in [`CellLayout`]).
    fn tail_floor(values: &[f64], edges: &[(f64, u32)], k: u32, winds: u64, extreme: Extreme) -> u32 {
        let n = values.len();
        let all = match extreme {
            Extreme::Min => edges.len() as u32 + 1,
            Extreme::Max => 0,
        };
        // Pilot values expected beyond the tail's least extreme value.
        let expected = n as f64 * k as f64 / winds as f64;
        let beyond = (4.0 * expected).ceil() as usize + 16;
        if k == 0 || beyond >= n {
            return all;
        }
        match extreme {
            Extreme::Min => {
                // The first edge above the pilot's `beyond`-th smallest value.
                let v = values[beyond - 1];
                edges.partition_point(|e| e.0 <= v) as u32 + 1
            }
            Extreme::Max => {
                // The last edge at or below its `beyond`-th largest.
                let v = values[n - beyond];
                edges.partition_point(|e| e.0 <= v) as u32
            }
        }
    }

    /// Number of counters.
    pub fn counters(&self) -> usize {
        self.first_counter.last().map_or(0, |&c| c as usize)
    }

    /// Empty counters and tails for this layout.
    pub fn empty(&self) -> EnvelopeCounts {
        EnvelopeCounts {
            counts: vec![0; self.counters()],
            wraps: vec![Vec::new(); self.tail.len()],
            tails: self.empty_tails(),
            moments: MomentSums::new(self.tail.len()),
        }
    }

    /// Empty tails for this layout.
    pub fn empty_tails(&self) -> Vec<Tail> {
        (0..self.tail.len()).map(|cell| Tail::new(cell_extreme(cell), self.floor_value(cell))).collect()
    }

    /// Every edge's counter numbered from the layout's first counter (as a saved layout
    /// stores them).
    pub fn edge_counters_from_first(&self) -> impl Iterator<Item = u32> + '_ {
        let cells = self.first_edge.windows(2).zip(&self.first_counter);
        let from_first = |(e, &c0): (&[u32], &u32)| {
            self.edge_counter[e[0] as usize..e[1] as usize].iter().map(move |&c| c0 + c as u32)
        };
        cells.flat_map(from_first)
    }

    /// Set every edge's counter from `counters` numbered from the layout's first (see
    /// [`Self::edge_counters_from_first`]), one per edge, each cell's within 16 bits of
    /// its first edge's.
    pub fn set_edge_counters_from_first(&mut self, counters: &[u32]) {
        // A cell's first counter is its first edge's; the end is the last edge's.
        let first = |&e: &u32| counters.get(e as usize).or(counters.last()).copied().unwrap_or(0);
        self.first_counter = self.first_edge.iter().map(first).collect();
        let cells = self.first_edge.windows(2).zip(&self.first_counter);
        let from_cell = |(e, &c0): (&[u32], &u32)| counters[e[0] as usize..e[1] as usize].iter().map(move |&c| (c - c0) as u16);
        self.edge_counter = cells.flat_map(from_cell).collect();
    }

    /// The cell's counters: from its first, from which its bins are numbered, to its end.
    pub(super) fn counters_of(&self, cell: usize) -> std::ops::Range<usize> {
        self.first_counter[cell] as usize..self.first_counter[cell + 1] as usize
    }

    /// The value of the tail floor of `cell`.
    fn floor_value(&self, cell: usize) -> f64 {
        self.edges[(self.first_edge[cell] + self.tail_floor[cell]) as usize]
    }
}
