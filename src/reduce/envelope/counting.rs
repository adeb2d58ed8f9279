//! Counting a cell's values into its bins: a comparison of every value with the bracket
//! ends sorts most of them into the gaps without a search, and only the values inside a
//! bracket are searched for their bin, several searches side by side.

use multiversion::multiversion;

use super::CellLayout;
use super::counters::add;
use crate::prefetch::{Hint, prefetch};

/// How many cells ahead [`CellLayout::count_cell`] asks for a cell's edges: into the
/// second-level cache four cells ahead, and from there into the first two ahead. A cell's
/// edges are some 70 cache lines on the two-plane flexible vehicle, more than the first
/// level's misses in flight: asked for into it from memory two cells ahead alone, they
/// took 5 % more of the reduction (its thread time against the propagation's, 0.66
/// against 0.63, three runs of each at 20,000 winds, alternating; a block of 331 values
/// counted into each of 40,000 such cells, 80-97 against 90-96 ms).
const WARM_L2_AHEAD: usize = 4;
const WARM_L1_AHEAD: usize = 2;

/// What counting one cell needs besides its values and counters, kept by a worker from
/// cell to cell, so that counting a cell allocates nothing and clears nothing: a cell is
/// visited once per stage, for as few as 64 values, and each visit's fixed cost is paid
/// for every cell of the model.
#[derive(Debug, Default)]
pub struct CountScratch {
    /// The bins [`CellLayout::count_cell`] found for values inside a bracket.
    pub(super) found: Vec<u16>,
    /// Values inside a bracket, gathered for their searches (only the first ones written
    /// by a count are read).
    inside: Vec<f64>,
    /// The bracket ends of [`count_bins`].
    ends: Vec<f64>,
    /// Values at or above each bracket end, per lane of [`classify`].
    at_or_above: Vec<[u32; CLASSIFY_LANES]>,
}

impl CellLayout {
    /// Count `values` of `cell` into its counters (their low bits `counts`, numbered from
    /// its first, and its `wraps`): those in the gaps at once; the bins of those inside a
    /// bracket are put in `scratch.found` (emptied first), for the caller to hold back
    /// (see [`super::PendingBins`]).
    pub(super) fn count_cell(
        &self,
        cell: usize,
        values: &[f64],
        counts: &mut [u16],
        wraps: &mut Vec<u16>,
        scratch: &mut CountScratch,
    ) {
        self.warm(cell + WARM_L2_AHEAD, Hint::L2);
        self.warm(cell + WARM_L1_AHEAD, Hint::L1);
        let (e0, e1) = (self.first_edge[cell] as usize, self.first_edge[cell + 1] as usize);
        let brackets = &self.brackets[self.first_bracket[cell] as usize..self.first_bracket[cell + 1] as usize];
        count_bins(&self.edges[e0..e1], &self.edge_counter[e0..e1], brackets, values, counts, wraps, scratch);
    }

    /// Ask for the edges and brackets of `cell` into the cache `hint` names, for a later
    /// [`Self::count_cell`]. They are kilobytes per cell and a stage visits tens of
    /// thousands of cells, so they are not in cache; asked for ahead, they arrive while
    /// the cells before are counted (the steps of the searches would each wait for memory).
    fn warm(&self, cell: usize, hint: Hint) {
        if cell >= self.tail.len() {
            return;
        }
        let (e0, e1) = (self.first_edge[cell] as usize, self.first_edge[cell + 1] as usize);
        prefetch(&self.edges[e0..e1], hint);
        prefetch(&self.edge_counter[e0..e1], hint);
        prefetch(&self.brackets[self.first_bracket[cell] as usize..self.first_bracket[cell + 1] as usize], hint);
    }

    /// The counters of `cell` that [`Self::count_cell`] adds to for its gaps (numbered
    /// from the layout's first), whose edges are in cache after [`Self::warm`]: the
    /// caller asks for them ahead (a counter read before the first write of its page
    /// would map the shared zero page, and the write then costs every CPU a TLB flush;
    /// a prefetch maps nothing).
    pub(super) fn gap_counters(&self, cell: usize) -> impl Iterator<Item = usize> + '_ {
        let (e0, c0) = (self.first_edge[cell] as usize, self.first_counter[cell] as usize);
        let brackets = &self.brackets[self.first_bracket[cell] as usize..self.first_bracket[cell + 1] as usize];
        std::iter::once(e0)
            .chain(brackets.iter().map(move |&[_, end]| e0 + end as usize))
            .map(move |e| c0 + self.edge_counter[e] as usize)
    }
}

/// Values whose searches [`count_bins`] interleaves.
const SEARCH_LANES: usize = 16;
/// Values [`count_bins`] compares with the bracket ends side by side.
const CLASSIFY_LANES: usize = 8;

/// Count `values` into one cell's spacings and bins (`edges`, `edge_counter` and
/// `brackets` of [`CellLayout`], numbered inside the cell): the gaps' counts are added to
/// the cell's counters (their low bits `counts`, numbered from its first counter as are
/// the bins, and its `wraps`), the bin of each value inside a bracket is put in
/// `scratch.found` for the caller to add. Compiled for AVX-512, AVX2 and baseline x86-64
/// and chosen at run time, like the propagation kernel: all of it is comparisons and
/// counting, which the wide vectors do several values at a time.
#[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2+avx"))]
fn count_bins(
    edges: &[f64],
    edge_counter: &[u16],
    brackets: &[[u32; 2]],
    values: &[f64],
    counts: &mut [u16],
    wraps: &mut Vec<u16>,
    scratch: &mut CountScratch,
) {
    let CountScratch { found: bins, inside, ends, at_or_above } = scratch;
    // The spacing of v (−∞ ≤ v < +∞), and its bin: (v − lo)/(hi − lo) is NaN or 0 in the
    // infinite gaps, which the cast takes to bin 0; single-bin spacings clamp to it.
    let counter = |v: f64, at: usize| {
        let g = at.saturating_sub(1);
        let (first, next) = (edge_counter[g] as u32, edge_counter[g + 1] as u32);
        let last = next - first - 1;
        let bin = (((v - edges[g]) / (edges[g + 1] - edges[g])) * (last + 1) as f64) as u32;
        (first + std::hint::select_unpredictable(bin < last, bin, last)) as u16
    };
    // Most values fall in the gaps around the brackets. Those are counted from how many
    // values lie at or above each bracket end: ends[2b] is bracket b's first edge,
    // ends[2b + 1] its last (from which on values are in the gap after it). A value is
    // inside a bracket when an odd number of ends lie at or below it; only those values,
    // gathered without branches, are searched, [`SEARCH_LANES`] at a time (the steps of
    // one search depend on each other, those of different values do not).
    ends.clear();
    ends.extend(brackets.iter().flat_map(|&[s, e]| [edges[s as usize], edges[e as usize]]));
    at_or_above.clear();
    at_or_above.resize(ends.len(), [0; CLASSIFY_LANES]);
    if inside.len() < values.len() {
        inside.resize(values.len(), 0.0);
    }
    // The usual numbers of ends (brackets of up to six levels) with their counts in
    // registers; any other number with them in memory.
    let n = match ends.len() {
        2 => classify_in_registers::<2>(ends, values, at_or_above, inside),
        4 => classify_in_registers::<4>(ends, values, at_or_above, inside),
        6 => classify_in_registers::<6>(ends, values, at_or_above, inside),
        8 => classify_in_registers::<8>(ends, values, at_or_above, inside),
        10 => classify_in_registers::<10>(ends, values, at_or_above, inside),
        12 => classify_in_registers::<12>(ends, values, at_or_above, inside),
        _ => classify_chunk(ends, values, at_or_above, inside),
    };
    bins.clear();
    bins.reserve(n);
    let mut groups = inside[..n].chunks_exact(SEARCH_LANES);
    for group in &mut groups {
        let v: &[f64; SEARCH_LANES] = group.try_into().expect("SEARCH_LANES values");
        for (&v, at) in v.iter().zip(edges_at_or_below_lanes(edges, v)) {
            bins.push(counter(v, at));
        }
    }
    // The rest in one search, padded with copies that are not counted.
    let rest = groups.remainder();
    if let Some(&pad) = rest.first() {
        let mut v = [pad; SEARCH_LANES];
        v[..rest.len()].copy_from_slice(rest);
        for (&v, at) in rest.iter().zip(edges_at_or_below_lanes(edges, &v)) {
            bins.push(counter(v, at));
        }
    }
    // The gaps: below the first bracket, and after each bracket up to the next one.
    let above = |j: usize| at_or_above.get(j).map_or(0, |lanes| lanes.iter().sum::<u32>());
    add(counts, wraps, 0, values.len() as u32 - above(0));
    for (b, &[_, end]) in brackets.iter().enumerate() {
        add(counts, wraps, edge_counter[end as usize] as usize, above(2 * b + 1) - above(2 * b + 2));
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
    inside: &mut [f64],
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

/// Classify `chunk` against the bracket `ends`, [`CLASSIFY_LANES`] values at a time (see
/// [`classify`]). Returns how many are inside a bracket: the first ones of `inside` (at
/// least as long as `chunk`).
#[inline(always)]
fn classify_chunk(
    ends: &[f64],
    chunk: &[f64],
    at_or_above: &mut [[u32; CLASSIFY_LANES]],
    inside: &mut [f64],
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
    inside: &mut [f64],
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
#[inline(always)]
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// The classification with its counts in registers gives what the general one gives:
    /// the same values inside brackets, in the same order, and the same counts per end
    /// (8 bracket ends, seeded normal values, a chunk with a remainder; values equal to
    /// an end are at or above it).
    #[test]
    fn classifying_in_registers_matches_the_general_loop() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let ends = [-1.5, -1.0, -0.2, 0.1, 0.1, 0.7, 1.2, 2.0];
        let mut chunk: Vec<f64> = (0..1021).map(|_| Normal::new(0.0, 1.0).unwrap().sample(&mut rng)).collect();
        chunk[..ends.len()].copy_from_slice(&ends);
        let (mut fast, mut general) = ([[0u32; CLASSIFY_LANES]; 8], [[0u32; CLASSIFY_LANES]; 8]);
        let (mut fast_inside, mut general_inside) = (vec![0.0; chunk.len()], vec![0.0; chunk.len()]);
        let n = classify_in_registers::<8>(&ends, &chunk, &mut fast, &mut fast_inside);
        assert_eq!(n, classify_chunk(&ends, &chunk, &mut general, &mut general_inside));
        assert_eq!(fast, general);
        assert_eq!(fast_inside[..n], general_inside[..n]);
        let expected = chunk.iter().filter(|&&v| ends.iter().filter(|&&e| v >= e).count() % 2 == 1).count();
        assert!(n == expected && n > 100, "{n} values inside, {expected} expected");
        let above_first: u32 = fast[0].iter().sum();
        assert_eq!(above_first as usize, chunk.iter().filter(|&&v| v >= ends[0]).count());
    }
}
