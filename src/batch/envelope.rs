//! Envelopes over time: statistics across the ensemble of each wind's maximum and minimum
//! inside each time window, per output ("cell" = output × window × {max, min}).
//!
//! Memory must not grow with N × windows, so values are not stored. Instead:
//!
//! - **Pilot.** [`PILOT_WINDS`] winds spread evenly over the ensemble's indices are
//!   simulated first and their cell values kept. If the ensemble is no larger, all of it is
//!   the pilot and every statistic is exact.
//! - **Exact tails.** A percentile whose rank lies within [`TAIL_MAX`] values of the
//!   sample's end (P99.865 of maxima for N up to about 370,000; for minima the lower tail)
//!   is exact: each cell keeps its largest (maxima) or smallest (minima) values. Only
//!   values beyond a floor are candidates: a pilot value (one of the cell's edges) with
//!   four times the pilot values beyond it that the tail needs, and 16 more, so that many
//!   times the tail's values lie beyond it (a shard keeps a few dozen values per cell
//!   instead of the whole tail size). Whether enough did is known from the counters (the
//!   floor is an edge); a level the values beyond the floor do not reach, which no
//!   realistic pilot leaves, is read from the bins like the others, with its rank error.
//! - **Brackets.** For the other percentiles q (for minima the lower tail 1 − q), the
//!   pilot gives a bracket around the q-quantile, wide enough (±(4σ + 2/P) in probability,
//!   σ = √(q(1−q)/P)) that the true quantile falls inside it. Overlapping brackets are
//!   joined. The pilot values inside a bracket are its edges, and each spacing between two
//!   of them is cut into [`SUB_BINS`] equal bins. Bins therefore follow the distribution:
//!   each holds about 1/(P·[`SUB_BINS`]) of the sample wherever the density is, also in a
//!   narrow spike of nearly equal values. A value the pilot holds more than once (an atom,
//!   such as an exactly zero response) gets a bin of its own. The main pass counts values
//!   per bin and per gap below, between and above the brackets. An atom holding at least
//!   [`BIG_ATOM`] pilot values (in windows that most winds leave unloaded, the zero
//!   response of every wind that is calm there) is taken out of its bracket, which ends at
//!   it and goes on after it: its values are then counted like a gap's, from the
//!   comparisons with the bracket ends, instead of searched one by one.
//! - **Query.** The percentile at numpy's rank r = q(N−1) is read from the cumulative
//!   counts and placed inside its bin (clipped to the cell's min and max) by rank. The
//!   true order statistic lies in the same bin, so the rank error is at most that bin's
//!   count, which is reported with every row (`rank_error`, as a fraction of N; zero where
//!   exact, and where every value of the bin is the same number). Tests against exact
//!   sorting keep it below 0.001 at N = 20,000.
//! - **Determinism.** Counts are integers and tails keep the same multiset of values
//!   whatever the order of pushes and merges, so both merge the same in any order.
//!   Mean and standard deviation come from sums of `x − shift` and `(x − shift)²`
//!   (shift = the pilot mean, for accuracy) per block, added in an order fixed by each
//!   value's place in the block, and merged in block order.

use multiversion::multiversion;

use crate::reduce::percentile::{lerp, sort_total};

/// Winds in the pilot.
pub const PILOT_WINDS: u64 = 2048;
/// Bins per spacing between two consecutive pilot values inside a bracket.
pub const SUB_BINS: usize = 8;
/// Largest tail (values from the sample's end) kept exactly per cell.
pub const TAIL_MAX: u64 = 512;
/// Pilot values an atom must hold to be taken out of its bracket: it saves a search for
/// each of its values, and costs two more bracket ends to compare every value with.
pub const BIG_ATOM: usize = PILOT_WINDS as usize / 16;
/// Most brackets a cell is cut into when atoms are taken out: the most for which
/// [`count_bins`] keeps its counts per bracket end in registers.
const MAX_BRACKETS: usize = 6;
/// How many cells ahead [`CellLayout::push_all`] brings a cell's bins into cache.
const WARM_AHEAD: usize = 2;

/// Levels (probabilities) whose quantiles a cell needs: q for maxima, 1 − q for minima.
pub fn levels(percentiles: &[f64], is_min: bool) -> Vec<f64> {
    let mut l: Vec<f64> = percentiles.iter().map(|&q| if is_min { 1.0 - q } else { q }).collect();
    l.sort_by(f64::total_cmp);
    l
}

/// Values a tail must hold for level q to be exact in a sample of n: the order
/// statistics around rank q(n−1), counted from the cell's own end.
fn tail_size(q: f64, n: u64, is_min: bool) -> u64 {
    let rank = q * (n as f64 - 1.0);
    let from_end = if is_min { rank.ceil() } else { (n as f64 - 1.0) - rank.floor() };
    from_end as u64 + 1
}

/// Where each cell counts its values, fixed from the pilot for an ensemble of `winds`.
/// Flat arrays, so that pushing touches few cache lines.
///
/// Cell c's edges are `edges[first_edge[c] .. first_edge[c + 1]]`, strictly increasing
/// from −∞ to +∞. Each edge but the last starts a spacing `[edges[g], edges[g + 1])`
/// whose values are counted from `edge_counter[g]` up to the next edge's counter: in one
/// bin (the gaps below, between and above the brackets, and atoms) or in [`SUB_BINS`]
/// equal bins (inside a bracket). The last edge's counter is the cell's end. With the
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
    /// First counter of the spacing each edge starts.
    pub edge_counter: Vec<u32>,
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
}

/// One cell's layout before it is laid out with the others: shift, tail size, and its
/// finite edges with whether the spacing each starts is cut into bins, and its brackets
/// (first and last of those edges).
struct CellPlan {
    shift: f64,
    tail: u32,
    tail_floor: u32,
    edges: Vec<(f64, bool)>,
    brackets: Vec<[u32; 2]>,
}

impl CellLayout {
    /// Layout from the pilot values of every cell (`pilot[cell]`, sorted in place); odd
    /// cells are minima.
    pub fn from_pilot(pilot: &mut [Vec<f64>], percentiles: &[f64], winds: u64) -> CellLayout {
        use rayon::prelude::*;
        // Each cell's brackets on its own (in parallel: sorting the pilot is most of it),
        // then laid out one after the other.
        let plans: Vec<CellPlan> = pilot
            .par_iter_mut()
            .enumerate()
            .map(|(cell, values)| Self::cell_plan(values, percentiles, winds, cell % 2 == 1))
            .collect();
        let cells = plans.len();
        let mut layout = CellLayout {
            winds,
            edges: Vec::new(),
            first_edge: Vec::with_capacity(cells + 1),
            edge_counter: Vec::new(),
            brackets: Vec::new(),
            first_bracket: Vec::with_capacity(cells + 1),
            tail: Vec::with_capacity(cells),
            tail_floor: Vec::with_capacity(cells),
            shift: Vec::with_capacity(cells),
        };
        let mut counter = 0u32;
        for plan in plans {
            layout.shift.push(plan.shift);
            layout.tail.push(plan.tail);
            layout.tail_floor.push(plan.tail_floor);
            layout.first_edge.push(layout.edges.len() as u32);
            layout.first_bracket.push(layout.brackets.len() as u32);
            // Edges are numbered after the −∞ one.
            layout.brackets.extend(plan.brackets.iter().map(|&[a, b]| [a + 1, b + 1]));
            let gap_below = std::iter::once((f64::NEG_INFINITY, false));
            for (edge, binned) in gap_below.chain(plan.edges) {
                layout.edges.push(edge);
                layout.edge_counter.push(counter);
                counter += if binned { SUB_BINS as u32 } else { 1 };
            }
            layout.edges.push(f64::INFINITY);
            layout.edge_counter.push(counter);
        }
        layout.first_edge.push(layout.edges.len() as u32);
        layout.first_bracket.push(layout.brackets.len() as u32);
        layout
    }

    /// One cell's layout from its pilot values (sorted in place).
    fn cell_plan(values: &mut [f64], percentiles: &[f64], winds: u64, is_min: bool) -> CellPlan {
        sort_total(values);
        let n = values.len();
        let shift = values.iter().sum::<f64>() / n as f64;
        let mut tail = 0;
        // Intervals in probability, joined where they overlap.
        let mut intervals: Vec<(f64, f64)> = Vec::new();
        for q in levels(percentiles, is_min) {
            let k = tail_size(q, winds, is_min);
            if k <= TAIL_MAX {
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
        let mut edges: Vec<(f64, bool)> = Vec::new();
        let mut brackets = Vec::new();
        let last = (n - 1) as f64;
        let held = |v: f64| values.partition_point(|&x| x <= v) - values.partition_point(|&x| x < v);
        // Each big atom taken out of a bracket adds one.
        let mut splits = MAX_BRACKETS.saturating_sub(intervals.len());
        for (a, b) in intervals {
            let mut start = edges.len();
            let from = (a.max(0.0) * last).floor() as usize;
            let to = (b.min(1.0) * last).ceil() as usize;
            for &v in &values[from..=to] {
                match edges.last_mut() {
                    Some(e) if v < e.0 => {}
                    // A repeated pilot value: the spacing it starts holds it alone.
                    Some(e) if v == e.0 => {
                        e.1 = false;
                        let atom = edges.len() - 1;
                        edges.push((v.next_up(), true));
                        // A big one ends its bracket, which goes on after it.
                        if atom >= start && splits > 0 && held(v) >= BIG_ATOM {
                            brackets.push([start as u32, atom as u32]);
                            start = atom + 1;
                            splits -= 1;
                        }
                    }
                    _ => edges.push((v, true)),
                }
            }
            // The spacing after a bracket is a gap.
            if edges.len() > start {
                edges.last_mut().expect("a new edge").1 = false;
                brackets.push([start as u32, (edges.len() - 1) as u32]);
            }
        }
        let tail_floor = Self::tail_floor(values, &edges, tail, winds, is_min);
        CellPlan { shift, tail, tail_floor, edges, brackets }
    }

    /// The floor of a tail of `k` values in an ensemble of `winds` (see the module's
    /// doc), from the sorted pilot `values` and the cell's finite `edges`: the edge
    /// nearest the chosen pilot value on the side that keeps more (numbered with the
    /// infinite edges, as in [`CellLayout`]).
    fn tail_floor(values: &[f64], edges: &[(f64, bool)], k: u32, winds: u64, is_min: bool) -> u32 {
        let n = values.len();
        let all = if is_min { edges.len() as u32 + 1 } else { 0 };
        // Pilot values expected beyond the tail's least extreme value.
        let expected = n as f64 * k as f64 / winds as f64;
        let beyond = (4.0 * expected).ceil() as usize + 16;
        if k == 0 || beyond >= n {
            return all;
        }
        if is_min {
            // The first edge above the pilot's `beyond`-th smallest value.
            let v = values[beyond - 1];
            edges.partition_point(|e| e.0 <= v) as u32 + 1
        } else {
            // The last edge at or below its `beyond`-th largest.
            let v = values[n - beyond];
            edges.partition_point(|e| e.0 <= v) as u32
        }
    }

    /// Number of counters.
    pub fn counters(&self) -> usize {
        self.edge_counter.last().map_or(0, |&c| c as usize)
    }

    /// Empty counters and tails for this layout.
    pub fn empty(&self) -> EnvelopeCounts {
        EnvelopeCounts { counts: vec![0; self.counters()], tails: self.empty_tails() }
    }

    /// Empty tails for this layout.
    pub fn empty_tails(&self) -> Vec<Tail> {
        (0..self.tail.len()).map(|cell| Tail::new(cell % 2 == 1, self.floor_value(cell))).collect()
    }

    /// Count `values` of `cell`: each in its bin (held in `pending` until the cell has
    /// enough of them; see [`PendingBins`]), and in the cell's tail when it has one.
    pub fn push_all(&self, cell: usize, values: &[f64], acc: &mut EnvelopeCounts, pending: &mut PendingBins) {
        let k = self.tail[cell] as usize;
        if k > 0 {
            acc.tails[cell].push_all(values, k);
        }
        self.warm(cell + WARM_AHEAD);
        let (e0, e1) = (self.first_edge[cell] as usize, self.first_edge[cell + 1] as usize);
        let brackets = &self.brackets[self.first_bracket[cell] as usize..self.first_bracket[cell + 1] as usize];
        pending.found.clear();
        count_bins(
            &self.edges[e0..e1],
            &self.edge_counter[e0..e1],
            brackets,
            values,
            &mut acc.counts,
            &mut pending.found,
        );
        pending.hold(self, cell, &mut acc.counts);
    }

    /// The cell's first counter: bins are numbered from it (they fit 16 bits, see
    /// [`Self::from_pilot`]).
    fn first_counter(&self, cell: usize) -> usize {
        self.edge_counter[self.first_edge[cell] as usize] as usize
    }

    /// The value of the tail floor of `cell`.
    fn floor_value(&self, cell: usize) -> f64 {
        self.edges[(self.first_edge[cell] + self.tail_floor[cell]) as usize]
    }

    /// Values of `cell` beyond its tail floor (all of which its tail holds, up to its size),
    /// counted from the spacings on that side of the floor's edge.
    fn beyond_floor(&self, cell: usize, acc: &EnvelopeCounts) -> u64 {
        let (e0, e1) = (self.first_edge[cell] as usize, self.first_edge[cell + 1] as usize);
        let at = self.edge_counter[e0 + self.tail_floor[cell] as usize] as usize;
        let counters =
            if cell % 2 == 1 { self.edge_counter[e0] as usize..at } else { at..self.edge_counter[e1 - 1] as usize };
        acc.counts[counters].iter().map(|&c| c as u64).sum()
    }

    /// Read the edges of `cell` in order, for a later [`Self::push_all`]. They are
    /// kilobytes per cell and a block visits thousands of cells, so they are not in cache;
    /// these loads do not wait on each other (and the hardware prefetcher streams them),
    /// while the steps of the searches would each wait for memory. (The counters are not
    /// read ahead: a read before the first write of a fresh page maps the shared zero page,
    /// and the write then costs every CPU a TLB flush.)
    fn warm(&self, cell: usize) {
        if cell >= self.tail.len() {
            return;
        }
        let (e0, e1) = (self.first_edge[cell] as usize, self.first_edge[cell + 1] as usize);
        let counters = self.edge_counter[e0..e1].iter().step_by(16).fold(0u32, |a, &c| a ^ c);
        std::hint::black_box(counters as f64 + self.edges[e0..e1].iter().step_by(8).sum::<f64>());
    }

    /// The quantiles of `cell` at `levels` (increasing; numpy's rank convention) over `n`
    /// values whose smallest and largest are `range`, each with the bound on its rank
    /// error (a number of values; 0 where exact).
    pub fn quantiles(
        &self,
        cell: usize,
        acc: &EnvelopeCounts,
        n: u64,
        range: [f64; 2],
        levels: &[f64],
    ) -> Vec<(f64, u64)> {
        let is_min = cell % 2 == 1;
        let mut out = vec![(f64::NAN, n); levels.len()];
        let mut pending: Vec<(usize, f64)> = Vec::new();
        let exact = (self.tail[cell] as u64).min(self.beyond_floor(cell, acc));
        for (i, &q) in levels.iter().enumerate() {
            if tail_size(q, n, is_min) <= exact {
                out[i] = (acc.tails[cell].quantile(q, n, self.tail[cell] as usize), 0);
            } else {
                pending.push((i, q * (n as f64 - 1.0)));
            }
        }
        let mut pending = pending.into_iter().peekable();
        let (e0, e1) = (self.first_edge[cell] as usize, self.first_edge[cell + 1] as usize);
        let (edges, edge_counter) = (&self.edges[e0..e1], &self.edge_counter[e0..e1]);
        let mut below = 0u64;
        for g in 0..edges.len() - 1 {
            let Some(&(_, rank)) = pending.peek() else { break };
            let bins = edge_counter[g] as usize..edge_counter[g + 1] as usize;
            // A spacing below the next rank wanted is passed by its total alone.
            let total: u64 = acc.counts[bins.clone()].iter().map(|&c| c as u64).sum();
            if rank >= (below + total) as f64 {
                below += total;
                continue;
            }
            for (lo, hi, c) in spacing_bins(edges[g], edges[g + 1], &acc.counts[bins], range) {
                while let Some(&(i, rank)) = pending.peek() {
                    if rank >= (below + c) as f64 {
                        break;
                    }
                    let inside = ((rank - below as f64 + 0.5) / c as f64).min(1.0);
                    out[i] = if lo == hi { (lo, 0) } else { (lo + inside * (hi - lo), c) };
                    pending.next();
                }
                below += c;
            }
        }
        out
    }
}

/// The non-empty bins of the spacing `[bottom, top)` whose equal bins have `counts`, in
/// increasing order: the smallest and largest value each can hold (inside the cell's
/// `range`) and its count.
fn spacing_bins(bottom: f64, top: f64, counts: &[u32], range: [f64; 2]) -> impl Iterator<Item = (f64, f64, u64)> + '_ {
    let sub = counts.len();
    let at = move |j: usize| {
        if j == 0 {
            bottom
        } else if j == sub {
            top
        } else {
            bottom + j as f64 / sub as f64 * (top - bottom)
        }
    };
    counts.iter().enumerate().filter(|&(_, &c)| c > 0).map(move |(j, &c)| {
        // Half-open [lo, hi), clipped to the values the cell holds.
        (at(j).max(range[0]), at(j + 1).next_down().min(range[1]), c as u64)
    })
}

/// Values whose searches [`count_bins`] interleaves.
const SEARCH_LANES: usize = 16;
/// Values [`count_bins`] sorts into gaps and brackets at a time.
const SEARCH_CHUNK: usize = 1024;
/// Values [`count_bins`] compares with the bracket ends side by side.
const CLASSIFY_LANES: usize = 8;

/// Count `values` into one cell's spacings and bins (`edges`, `edge_counter` and
/// `brackets` of [`CellLayout`], numbered inside the cell): the gaps' counts are added to
/// `counts`, the bin of each value inside a bracket is pushed to `bins` (numbered from
/// the cell's first counter) for the caller to add. Compiled for AVX-512, AVX2 and
/// baseline x86-64 and chosen at run time, like the propagation kernel: all of it is
/// comparisons and counting, which the wide vectors do several values at a time.
#[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2+avx"))]
fn count_bins(
    edges: &[f64],
    edge_counter: &[u32],
    brackets: &[[u32; 2]],
    values: &[f64],
    counts: &mut [u32],
    bins: &mut Vec<u16>,
) {
    // The spacing of v (−∞ ≤ v < +∞), and its bin: (v − lo)/(hi − lo) is NaN or 0 in the
    // infinite gaps, which the cast takes to bin 0; single-bin spacings clamp to it.
    let base = edge_counter[0] as usize;
    let counter = |v: f64, at: usize| {
        let g = at.saturating_sub(1);
        let (first, next) = (edge_counter[g], edge_counter[g + 1]);
        let bin = (((v - edges[g]) / (edges[g + 1] - edges[g])) * SUB_BINS as f64) as u32;
        let last = next - first - 1;
        (first + std::hint::select_unpredictable(bin < last, bin, last)) as usize
    };
    // Most values fall in the gaps around the brackets. Those are counted from how many
    // values lie at or above each bracket end: ends[2b] is bracket b's first edge,
    // ends[2b + 1] its last (from which on values are in the gap after it). A value is
    // inside a bracket when an odd number of ends lie at or below it; only those values,
    // gathered without branches, are searched, [`SEARCH_LANES`] at a time (the steps of
    // one search depend on each other, those of different values do not).
    let ends: Vec<f64> = brackets.iter().flat_map(|&[s, e]| [edges[s as usize], edges[e as usize]]).collect();
    let mut at_or_above = vec![[0u32; CLASSIFY_LANES]; ends.len()];
    let mut inside = [0.0; SEARCH_CHUNK];
    for chunk in values.chunks(SEARCH_CHUNK) {
        // The usual numbers of ends (brackets of up to six levels) with their counts in
        // registers; any other number with them in memory.
        let n = match ends.len() {
            2 => classify_in_registers::<2>(&ends, chunk, &mut at_or_above, &mut inside),
            4 => classify_in_registers::<4>(&ends, chunk, &mut at_or_above, &mut inside),
            6 => classify_in_registers::<6>(&ends, chunk, &mut at_or_above, &mut inside),
            8 => classify_in_registers::<8>(&ends, chunk, &mut at_or_above, &mut inside),
            10 => classify_in_registers::<10>(&ends, chunk, &mut at_or_above, &mut inside),
            12 => classify_in_registers::<12>(&ends, chunk, &mut at_or_above, &mut inside),
            _ => classify_chunk(&ends, chunk, &mut at_or_above, &mut inside),
        };
        let mut groups = inside[..n].chunks_exact(SEARCH_LANES);
        for group in &mut groups {
            let v: &[f64; SEARCH_LANES] = group.try_into().expect("SEARCH_LANES values");
            for (&v, at) in v.iter().zip(edges_at_or_below_lanes(edges, v)) {
                bins.push((counter(v, at) - base) as u16);
            }
        }
        // The rest in one search, padded with copies that are not counted.
        let rest = groups.remainder();
        if let Some(&pad) = rest.first() {
            let mut v = [pad; SEARCH_LANES];
            v[..rest.len()].copy_from_slice(rest);
            for (&v, at) in rest.iter().zip(edges_at_or_below_lanes(edges, &v)) {
                bins.push((counter(v, at) - base) as u16);
            }
        }
    }
    // The gaps: below the first bracket, and after each bracket up to the next one.
    let above = |j: usize| at_or_above.get(j).map_or(0, |lanes| lanes.iter().sum::<u32>());
    counts[edge_counter[0] as usize] += values.len() as u32 - above(0);
    for (b, &[_, end]) in brackets.iter().enumerate() {
        counts[edge_counter[end as usize] as usize] += above(2 * b + 1) - above(2 * b + 2);
    }
}

/// [`classify_chunk`] with a number of ends known when compiled: the counts per end are
/// a local array, which the compiler keeps in registers over the chunk (those of a
/// vector would be loaded and stored for every [`CLASSIFY_LANES`] values), and added to
/// `at_or_above` at its end.
#[inline(always)]
fn classify_in_registers<const E: usize>(
    ends: &[f64],
    chunk: &[f64],
    at_or_above: &mut [[u32; CLASSIFY_LANES]],
    inside: &mut [f64; SEARCH_CHUNK],
) -> usize {
    let ends: &[f64; E] = ends.try_into().expect("E ends");
    let mut counts = [[0u32; CLASSIFY_LANES]; E];
    let n = classify_chunk(ends, chunk, &mut counts, inside);
    for (total, part) in at_or_above.iter_mut().zip(&counts) {
        for l in 0..CLASSIFY_LANES {
            total[l] += part[l];
        }
    }
    n
}

/// Classify `chunk` (at most [`SEARCH_CHUNK`] values) against the bracket `ends`,
/// [`CLASSIFY_LANES`] values at a time (see [`classify`]). Returns how many are inside a
/// bracket: the first ones of `inside`.
#[inline(always)]
fn classify_chunk(
    ends: &[f64],
    chunk: &[f64],
    at_or_above: &mut [[u32; CLASSIFY_LANES]],
    inside: &mut [f64; SEARCH_CHUNK],
) -> usize {
    let mut n = 0;
    let mut groups = chunk.chunks_exact(CLASSIFY_LANES);
    for group in &mut groups {
        n = classify(ends, at_or_above, group.try_into().expect("CLASSIFY_LANES values"), CLASSIFY_LANES, inside, n);
    }
    // The rest padded with −∞, which is below every bracket and counted nowhere.
    let rest = groups.remainder();
    if !rest.is_empty() {
        let mut v = [f64::NEG_INFINITY; CLASSIFY_LANES];
        v[..rest.len()].copy_from_slice(rest);
        n = classify(ends, at_or_above, &v, rest.len(), inside, n);
    }
    n
}

/// Compare the first `lanes` of `v` with the bracket `ends` of [`count_bins`]: count them
/// at or above each end into `at_or_above`, and append those inside a bracket (an odd
/// number of ends at or below) to `inside` from `n`, without branches. Returns the new
/// length of `inside`. A function, not a closure: a closure of [`count_bins`] was
/// compiled as a function of its own, called for every [`CLASSIFY_LANES`] values.
#[inline(always)]
fn classify(
    ends: &[f64],
    at_or_above: &mut [[u32; CLASSIFY_LANES]],
    v: &[f64; CLASSIFY_LANES],
    lanes: usize,
    inside: &mut [f64; SEARCH_CHUNK],
    mut n: usize,
) -> usize {
    let mut ends_below = [0u32; CLASSIFY_LANES];
    for (&e, above) in ends.iter().zip(at_or_above.iter_mut()) {
        for l in 0..CLASSIFY_LANES {
            let ge = (v[l] >= e) as u32;
            ends_below[l] += ge;
            above[l] += ge;
        }
    }
    for l in 0..lanes {
        inside[n] = v[l];
        n += (ends_below[l] & 1) as usize;
    }
    n
}

/// Number of `edges` (increasing) at or below each of `v`: binary searches without
/// branches on the data (they are random), side by side.
#[inline]
fn edges_at_or_below_lanes(edges: &[f64], v: &[f64; SEARCH_LANES]) -> [usize; SEARCH_LANES] {
    let mut base = [0usize; SEARCH_LANES];
    let mut size = edges.len();
    if size == 0 {
        return base;
    }
    while size > 1 {
        let half = size / 2;
        for (b, &v) in base.iter_mut().zip(v) {
            // A conditional move: a branch here would be mispredicted half the time.
            *b = std::hint::select_unpredictable(edges[*b + half] <= v, *b + half, *b);
        }
        size -= half;
    }
    for (b, &v) in base.iter_mut().zip(v) {
        *b += (edges[*b] <= v) as usize;
    }
    base
}

/// A cell's most extreme values (largest for maxima, smallest for minima), kept exactly:
/// candidates beyond the current threshold are appended, and when twice the tail size is
/// reached the buffer is cut back to the tail size by selection. Amortised O(1) per push,
/// and the kept multiset does not depend on the order of pushes or merges.
#[derive(Debug, Clone)]
pub struct Tail {
    is_min: bool,
    /// The threshold with no values yet: the floor (see [`CellLayout::tail_floor`]).
    start: f64,
    threshold: f64,
    values: Vec<f64>,
}

impl Tail {
    /// A tail that keeps values at or above `floor` (maxima), or below it (minima).
    fn new(is_min: bool, floor: f64) -> Tail {
        // Candidates are values at or beyond the threshold.
        let start = if is_min { floor.next_down() } else { floor };
        Tail { is_min, start, threshold: start, values: Vec::new() }
    }

    /// Whether `v` is at or beyond the threshold (a candidate for the tail).
    #[inline]
    fn beyond(&self, v: f64) -> bool {
        if self.is_min { v <= self.threshold } else { v >= self.threshold }
    }

    #[inline]
    fn push(&mut self, v: f64, k: usize) {
        if self.beyond(v) {
            self.keep(v, k);
        }
    }

    /// Keep a candidate `v`, cutting back to `k` values when twice as many are kept.
    #[inline]
    fn keep(&mut self, v: f64, k: usize) {
        self.values.push(v);
        if self.values.len() >= 2 * k {
            self.cut(k);
        }
    }

    /// Push every value. Once the tail is full few values pass its threshold, so runs of
    /// values are first checked all at once (a count of comparisons, which vectorises) and
    /// skipped when none does.
    fn push_all(&mut self, values: &[f64], k: usize) {
        const RUN: usize = 32;
        for run in values.chunks(RUN) {
            if self.is_min {
                self.push_run(run, k, |v, t| v <= t);
            } else {
                self.push_run(run, k, |v, t| v >= t);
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

    /// Keep the k most extreme values; the threshold becomes the least extreme kept.
    fn cut(&mut self, k: usize) {
        if self.values.len() > k {
            let order = extreme_first(self.is_min);
            self.values.select_nth_unstable_by(k - 1, order);
            self.values.truncate(k);
        }
        if self.values.len() == k {
            let order = extreme_first(self.is_min);
            self.threshold = *self.values.iter().max_by(|a, b| order(a, b)).expect("k values");
        }
    }

    fn clear(&mut self) {
        self.threshold = self.start;
        self.values.clear();
    }

    /// The `k` most extreme kept values, most extreme first: all a tail of size `k` needs.
    pub fn most_extreme(&self, k: usize) -> Vec<f64> {
        let mut tail = self.clone();
        tail.cut(k);
        tail.values.sort_unstable_by(extreme_first(self.is_min));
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
    fn quantile(&self, q: f64, n: u64, k: usize) -> f64 {
        // Ascending: the most extreme first is already so for minima.
        let mut kept = self.most_extreme(k);
        if !self.is_min {
            kept.reverse();
        }
        // Rank r of the full ascending sample: the smallest values for minima, the
        // largest (the last `len` ranks) for maxima.
        let skipped = if self.is_min { 0 } else { n as usize - kept.len() };
        let at = |r: usize| kept[r - skipped];
        let rank = q * (n as f64 - 1.0);
        let lo = rank.floor() as usize;
        let f = rank - lo as f64;
        if lo + 1 >= n as usize || f == 0.0 { at(lo) } else { lerp(at(lo), at(lo + 1), f) }
    }
}

/// Ordering with the kept end first: ascending for minima, descending for maxima.
fn extreme_first(is_min: bool) -> impl Fn(&f64, &f64) -> std::cmp::Ordering + Copy {
    move |a: &f64, b: &f64| {
        if is_min { a.total_cmp(b) } else { b.total_cmp(a) }
    }
}

/// Counters and tails of some winds, mergeable in any order.
#[derive(Debug, Clone)]
pub struct EnvelopeCounts {
    /// Flat counters (see [`CellLayout::push`]).
    pub counts: Vec<u32>,
    /// Exact tails per cell.
    pub tails: Vec<Tail>,
}

impl EnvelopeCounts {
    /// Back to no winds, keeping the allocations.
    pub fn clear(&mut self) {
        self.counts.fill(0);
        for tail in &mut self.tails {
            tail.clear();
        }
    }

    /// Add `other`'s counts and tails, in sections side by side on the current pool.
    pub fn merge(&mut self, other: &EnvelopeCounts, layout: &CellLayout) {
        use rayon::prelude::*;
        const SECTION: usize = 1 << 16;
        self.counts.par_chunks_mut(SECTION).zip(other.counts.par_chunks(SECTION)).for_each(|(a, b)| {
            for (a, b) in a.iter_mut().zip(b) {
                *a += b;
            }
        });
        self.tails.par_iter_mut().zip(&other.tails).enumerate().for_each(|(cell, (a, b))| {
            a.push_all(&b.values, layout.tail[cell] as usize);
        });
    }
}

/// Bins a cell holds before they are added to its counters (see [`PendingBins`]).
const PENDING_PER_CELL: usize = 2048;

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
    found: Vec<u16>,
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
    fn hold(&mut self, layout: &CellLayout, cell: usize, counts: &mut [u32]) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reduce::percentile_sorted;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, LogNormal, Normal};

    /// The classification with its counts in registers gives what the general one gives:
    /// the same values inside brackets, in the same order, and the same counts per end
    /// (8 bracket ends, seeded normal values, a chunk with a remainder; values equal to
    /// an end are at or above it).
    #[test]
    fn classifying_in_registers_matches_the_general_loop() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let ends = [-1.5, -1.0, -0.2, 0.1, 0.1, 0.7, 1.2, 2.0];
        let mut chunk: Vec<f64> =
            (0..SEARCH_CHUNK - 3).map(|_| Normal::new(0.0, 1.0).unwrap().sample(&mut rng)).collect();
        chunk[..ends.len()].copy_from_slice(&ends);
        let (mut fast, mut general) = ([[0u32; CLASSIFY_LANES]; 8], [[0u32; CLASSIFY_LANES]; 8]);
        let (mut fast_inside, mut general_inside) = ([0.0; SEARCH_CHUNK], [0.0; SEARCH_CHUNK]);
        let n = classify_in_registers::<8>(&ends, &chunk, &mut fast, &mut fast_inside);
        assert_eq!(n, classify_chunk(&ends, &chunk, &mut general, &mut general_inside));
        assert_eq!(fast, general);
        assert_eq!(fast_inside[..n], general_inside[..n]);
        let expected = chunk.iter().filter(|&&v| ends.iter().filter(|&&e| v >= e).count() % 2 == 1).count();
        assert!(n == expected && n > 100, "{n} values inside, {expected} expected");
        let above_first: u32 = fast[0].iter().sum();
        assert_eq!(above_first as usize, chunk.iter().filter(|&&v| v >= ends[0]).count());
    }

    /// Rank of `v` among sorted `x` (positions of values ≤ v and < v bracket it).
    fn rank_error(sorted: &[f64], v: f64, rank: f64) -> f64 {
        let below = sorted.partition_point(|&x| x < v) as f64;
        let at_or_below = sorted.partition_point(|&x| x <= v) as f64;
        if rank < below {
            below - rank
        } else if rank > at_or_below {
            rank - at_or_below
        } else {
            0.0
        }
    }

    /// Checks every level of a max and a min cell against sorting: the reported bound
    /// never understates the true rank error, and for `continuous` samples both stay
    /// within 0.001·N.
    fn check(name: &str, values: Vec<f64>, continuous: bool) {
        let n = values.len() as u64;
        let percentiles = [0.5, 0.9, 0.95, 0.99, 0.99865];
        // One "max" cell and one "min" cell over the same values.
        let pilot = values[..PILOT_WINDS as usize].to_vec();
        let layout = CellLayout::from_pilot(&mut [pilot.clone(), pilot], &percentiles, n);
        // Pushed in blocks of 1000 into two accumulators (as two workers would, each
        // holding bins back across blocks), then merged.
        let mut groups = [layout.empty(), layout.empty()];
        let mut pending = [PendingBins::new(2), PendingBins::new(2)];
        for (b, block) in values.chunks(1000).enumerate() {
            layout.push_all(0, block, &mut groups[b % 2], &mut pending[b % 2]);
            layout.push_all(1, block, &mut groups[b % 2], &mut pending[b % 2]);
        }
        for (acc, pending) in groups.iter_mut().zip(&mut pending) {
            pending.add_all(&layout, acc);
        }
        let [mut acc, odd] = groups;
        acc.merge(&odd, &layout);
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let range = [sorted[0], sorted[sorted.len() - 1]];
        for (cell, is_min) in [(0, false), (1, true)] {
            let levels = levels(&percentiles, is_min);
            let quantiles = layout.quantiles(cell, &acc, n, range, &levels);
            for (&q, &(v, bound)) in levels.iter().zip(&quantiles) {
                let rank = q * (n as f64 - 1.0);
                let err = rank_error(&sorted, v, rank);
                let exact = percentile_sorted(&sorted, q);
                if bound == 0 {
                    assert_eq!(v, exact, "{name} q={q}: an exact tail differs from sorting");
                }
                assert!(err <= bound as f64 + 1.0, "{name} q={q}: error {err} above bound {bound}");
                if continuous {
                    assert!(
                        err <= 0.001 * n as f64,
                        "{name} q={q}: rank error {err} of {n} (estimate {v}, exact {exact})"
                    );
                    assert!((bound as f64) <= 0.001 * n as f64, "{name} q={q}: bound {bound} of {n}");
                }
            }
        }
    }

    #[test]
    fn rank_error_within_a_thousandth_against_sorting() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 20_000;
        let normal = Normal::new(3e7, 4e6).unwrap();
        check("normal", (0..n).map(|_| normal.sample(&mut rng)).collect(), true);
        let skewed = LogNormal::new(0.0, 0.8).unwrap();
        check("lognormal", (0..n).map(|_| skewed.sample(&mut rng)).collect(), true);
        let bimodal: Vec<f64> =
            (0..n).map(|i| if i % 3 == 0 { normal.sample(&mut rng) } else { -normal.sample(&mut rng) }).collect();
        check("bimodal", bimodal, true);
        // Heavy ties (a few distinct values): bins are wide in rank, and the bound says so.
        check("ties", (0..n).map(|_| (normal.sample(&mut rng) / 1e6).round()).collect(), false);
        let heavy = LogNormal::new(0.0, 2.0).unwrap();
        check("heavy tail", (0..n).map(|_| heavy.sample(&mut rng)).collect(), true);
        // A narrow spike of nearly equal values holding 8 % of the sample at the median,
        // as in windows where many winds barely load the vehicle: bins follow the pilot
        // into the spike.
        let spike: Vec<f64> = (0..n)
            .map(|i| if i % 25 < 2 { normal.sample(&mut rng) * 1e-9 } else { normal.sample(&mut rng) - 3e7 })
            .collect();
        check("spike", spike, true);
        // An atom: a quarter of the values exactly zero. Its own bin makes the quantiles
        // inside it exact.
        let atom: Vec<f64> = (0..n).map(|i| if i % 4 == 1 { 0.0 } else { normal.sample(&mut rng) - 3e7 }).collect();
        check("atom", atom, true);
    }

    /// A pilot unlike the rest of the ensemble (its values far above all others) puts a
    /// maxima tail's floor so high that fewer values than P99 needs lie beyond it: P99 is
    /// then read from the bins, with a rank error bound that holds, while P99.865, which
    /// the values beyond the floor reach, stays exact, and so do the minima's tails.
    #[test]
    fn tails_short_of_their_floor_fall_back_to_the_bins() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (high, low) = (Normal::new(10.0, 1.0).unwrap(), Normal::new(0.0, 1.0).unwrap());
        let n = 20_000u64;
        let values: Vec<f64> =
            (0..n).map(|i| if i < PILOT_WINDS { high.sample(&mut rng) } else { low.sample(&mut rng) }).collect();
        let percentiles = [0.5, 0.9, 0.95, 0.99, 0.99865];
        let pilot = values[..PILOT_WINDS as usize].to_vec();
        let layout = CellLayout::from_pilot(&mut [pilot.clone(), pilot], &percentiles, n);
        let (mut acc, mut pending) = (layout.empty(), PendingBins::new(2));
        layout.push_all(0, &values, &mut acc, &mut pending);
        layout.push_all(1, &values, &mut acc, &mut pending);
        pending.add_all(&layout, &mut acc);
        assert!(layout.beyond_floor(0, &acc) < 201, "the maxima floor leaves P99's 201 values short");
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let range = [sorted[0], sorted[sorted.len() - 1]];
        for (cell, is_min) in [(0, false), (1, true)] {
            let levels = levels(&percentiles, is_min);
            for (&q, &(v, bound)) in levels.iter().zip(&layout.quantiles(cell, &acc, n, range, &levels)) {
                let err = rank_error(&sorted, v, q * (n as f64 - 1.0));
                assert!(err <= bound as f64 + 1.0, "q={q}: error {err} above bound {bound}");
                let exact = percentile_sorted(&sorted, q);
                // The tail levels: P99 and P99.865 (for minima, their mirrors near 0).
                let tail_level = if is_min { q < 0.02 } else { q > 0.98 };
                if !is_min && q == 0.99 {
                    assert!(bound > 0, "P99 of maxima cannot be exact here");
                } else if tail_level {
                    assert_eq!((v, bound), (exact, 0), "q={q} (min: {is_min}) is exact");
                }
            }
        }
    }

    /// A big atom at the median (the zero response of the three fifths of the winds that
    /// are calm in a window) is taken out of its bracket: its values are counted without
    /// a search, and the median is exact. An atom below [`BIG_ATOM`] stays in its bracket.
    #[test]
    fn big_atoms_are_counted_without_a_search() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let sample = |zeros_in_100: usize, n: usize, rng: &mut ChaCha8Rng| -> Vec<f64> {
            (0..n).map(|i| if i % 100 < zeros_in_100 { 0.0 } else { normal.sample(rng) }).collect()
        };
        let n = 10_000;
        let values = sample(60, n, &mut rng);
        let layout = CellLayout::from_pilot(&mut [values[..PILOT_WINDS as usize].to_vec()], &[0.5, 0.9], n as u64);
        let (mut acc, mut pending) = (layout.empty(), PendingBins::new(1));
        layout.push_all(0, &[0.0; 1000], &mut acc, &mut pending);
        assert!(pending.found.is_empty(), "{} zeros searched", pending.found.len());
        layout.push_all(0, &values, &mut acc, &mut pending);
        pending.add_all(&layout, &mut acc);
        let quantiles = layout.quantiles(0, &acc, (n + 1000) as u64, [-5.0, 5.0], &[0.5]);
        assert_eq!(quantiles, vec![(0.0, 0)]);
        // Two zeros in a hundred: 42 of the pilot's values, fewer than BIG_ATOM.
        let small = sample(2, n, &mut rng);
        let pilot = &small[..PILOT_WINDS as usize];
        assert!(pilot.iter().filter(|&&v| v == 0.0).count() < BIG_ATOM);
        let layout = CellLayout::from_pilot(&mut [pilot.to_vec()], &[0.5, 0.9], n as u64);
        layout.push_all(0, &[0.0; 1000], &mut layout.empty(), &mut pending);
        assert_eq!(pending.found.len(), 1000, "a small atom's values are searched");
    }

    #[test]
    fn constant_cells_are_exact() {
        let mut pilot = vec![vec![0.0; PILOT_WINDS as usize]; 2];
        let layout = CellLayout::from_pilot(&mut pilot, &[0.5, 0.9], 5000);
        let mut acc = layout.empty();
        let mut pending = PendingBins::new(2);
        layout.push_all(0, &[0.0; 5000], &mut acc, &mut pending);
        pending.add_all(&layout, &mut acc);
        assert_eq!(layout.quantiles(0, &acc, 5000, [0.0, 0.0], &[0.5, 0.9]), vec![(0.0, 0); 2]);
    }
}
