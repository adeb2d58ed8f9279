//! Counting a cell's values into its bins in two steps: a comparison of every value with
//! the bracket ends sorts most of them into the gaps without a search, and only the values
//! inside a bracket are searched for their bin, several searches side by side. The first
//! step needs a few cache lines of the cell (its bracket ends and gap counters), the second
//! its edges (kilobytes), so the caller may hold the values inside back and search them
//! later, many at a time (see [`super::Pending`]).

use multiversion::multiversion;

use super::CellLayout;
use crate::prefetch::{Hint, prefetch};

/// What counting one cell needs besides its values and counters, kept by a worker from
/// cell to cell, so that counting a cell allocates nothing and clears nothing: a cell is
/// visited once per stage, for as few as 64 values, and each visit's fixed cost is paid
/// for every cell of the model.
#[derive(Debug, Default)]
pub struct CountScratch {
    /// The bins [`CellLayout::search_cell`] found.
    pub(super) found: Vec<u16>,
    /// Values inside a bracket, for a search at once (only the first ones written by a
    /// classification are read).
    pub(super) inside: Vec<f64>,
    /// Values at or above each bracket end, per lane of [`classify`].
    at_or_above: Vec<[u32; CLASSIFY_LANES]>,
}

impl CellLayout {
    /// Take the bracket ends of every cell from its edges ([`Self::bracket_ends`]), as
    /// [`Self::classify_cell`] reads them.
    pub fn index_bracket_ends(&mut self) {
        self.bracket_ends.clear();
        for cell in 0..self.tail.len() {
            let e0 = self.first_edge[cell] as usize;
            let brackets = &self.brackets[self.first_bracket[cell] as usize..self.first_bracket[cell + 1] as usize];
            self.bracket_ends.extend(brackets.iter().flat_map(|&[s, e]| [self.edges[e0 + s as usize], self.edges[e0 + e as usize]]));
        }
    }

    /// The gaps of `cell`, numbered over all cells: the one below its first bracket, then
    /// the one after each (one more than its brackets; see [`super::Pending`], which
    /// counts them apart from the counters).
    pub(super) fn gaps_of(&self, cell: usize) -> std::ops::Range<usize> {
        self.first_bracket[cell] as usize + cell..self.first_bracket[cell + 1] as usize + cell + 1
    }

    /// Number of gaps of all cells.
    pub(super) fn gaps(&self) -> usize {
        self.brackets.len() + self.tail.len()
    }

    /// The counters of the gaps of `cell` (numbered from its first), in the order of
    /// [`Self::gaps_of`].
    pub(super) fn gap_counters(&self, cell: usize) -> impl Iterator<Item = usize> + '_ {
        let e0 = self.first_edge[cell] as usize;
        let brackets = &self.brackets[self.first_bracket[cell] as usize..self.first_bracket[cell + 1] as usize];
        std::iter::once(e0).chain(brackets.iter().map(move |&[_, end]| e0 + end as usize)).map(|e| self.edge_counter[e] as usize)
    }

    /// Classify `values` of `cell`: those in its gaps are added to its `gaps` (in the
    /// order of [`Self::gaps_of`]), those inside a bracket are written to the first places
    /// of `inside` (as long as `values`), in order. Returns how many are inside.
    pub(super) fn classify_cell(
        &self,
        cell: usize,
        values: &[f64],
        gaps: &mut [u32],
        inside: &mut [f64],
        scratch: &mut CountScratch,
    ) -> usize {
        let (b0, b1) = (self.first_bracket[cell] as usize, self.first_bracket[cell + 1] as usize);
        classify_values(&self.bracket_ends[2 * b0..2 * b1], values, gaps, inside, &mut scratch.at_or_above)
    }

    /// The bins of `values` of `cell`, each inside one of its brackets (numbered from its
    /// first counter), put in `found` (emptied first).
    pub(super) fn search_cell(&self, cell: usize, values: &[f64], found: &mut Vec<u16>) {
        let (e0, e1) = (self.first_edge[cell] as usize, self.first_edge[cell + 1] as usize);
        search_bins(&self.edges[e0..e1], &self.edge_counter[e0..e1], values, found);
    }

    /// Ask for the edges of `cell` into the cache `hint` names, for a later
    /// [`Self::search_cell`]: kilobytes per cell, not in cache (a stage visits tens of
    /// thousands of cells), whose lines the steps of the searches would each wait for;
    /// asked for ahead, they arrive while the cells before are counted.
    pub(super) fn warm_edges(&self, cell: usize, hint: Hint) {
        if cell < self.tail.len() {
            let (e0, e1) = (self.first_edge[cell] as usize, self.first_edge[cell + 1] as usize);
            prefetch(&self.edges[e0..e1], hint);
            prefetch(&self.edge_counter[e0..e1], hint);
        }
    }
}

/// Values whose searches [`search_bins`] interleaves.
const SEARCH_LANES: usize = 16;
/// Values [`classify_values`] compares with the bracket ends side by side.
const CLASSIFY_LANES: usize = 8;

/// Count `values` of one cell that fall in its gaps into its `gaps` (the one below the
/// first bracket first), from how many values lie at or above each bracket end (`ends[2b]`
/// is bracket b's first edge, `ends[2b + 1]` its last, from which on values are in the gap
/// after it), and write those inside a bracket (an odd number of ends at or below them), gathered
/// without branches, to `inside` from its start. Returns how many are inside. Compiled for
/// AVX-512, AVX2 and baseline x86-64 and chosen at run time, like the propagation kernel:
/// all of it is comparisons and counting, which the wide vectors do several values at a
/// time.
#[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2+avx"))]
fn classify_values(
    ends: &[f64],
    values: &[f64],
    gaps: &mut [u32],
    inside: &mut [f64],
    at_or_above: &mut Vec<[u32; CLASSIFY_LANES]>,
) -> usize {
    // The usual numbers of ends (brackets of up to six levels) with their counts in
    // registers; any other number with them in memory.
    match ends.len() {
        2 => classify_in_registers::<2>(ends, values, gaps, inside),
        4 => classify_in_registers::<4>(ends, values, gaps, inside),
        6 => classify_in_registers::<6>(ends, values, gaps, inside),
        8 => classify_in_registers::<8>(ends, values, gaps, inside),
        10 => classify_in_registers::<10>(ends, values, gaps, inside),
        12 => classify_in_registers::<12>(ends, values, gaps, inside),
        _ => {
            at_or_above.clear();
            at_or_above.resize(ends.len(), [0; CLASSIFY_LANES]);
            let n = classify_chunk(ends, values, at_or_above, inside);
            add_gaps(at_or_above, values.len(), gaps);
            n
        }
    }
}

/// Add to `gaps` the values of a classification of `values` values that fall in each
/// gap, from how many lie at or above each bracket end (`at_or_above`, per lane): those
/// below the first bracket, and after each bracket up to the next one.
#[inline(always)]
fn add_gaps(at_or_above: &[[u32; CLASSIFY_LANES]], values: usize, gaps: &mut [u32]) {
    let above = |j: usize| at_or_above.get(j).map_or(0, |lanes| lanes.iter().sum::<u32>());
    gaps[0] += values as u32 - above(0);
    for (b, gap) in gaps[1..].iter_mut().enumerate() {
        *gap += above(2 * b + 1) - above(2 * b + 2);
    }
}

/// The bin of each of `values`, each inside a bracket of one cell (`edges` and
/// `edge_counter` of [`CellLayout`], numbered inside the cell), put in `found` (emptied
/// first), [`SEARCH_LANES`] searches at a time: the steps of one search depend on each
/// other, those of different values do not. Compiled like [`classify_values`].
#[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2+avx"))]
fn search_bins(edges: &[f64], edge_counter: &[u16], values: &[f64], found: &mut Vec<u16>) {
    // The spacing of v (−∞ ≤ v < +∞), and its bin: (v − lo)/(hi − lo) is NaN or 0 in the
    // infinite gaps, which the cast takes to bin 0; single-bin spacings clamp to it.
    let counter = |v: f64, at: usize| {
        let g = at.saturating_sub(1);
        let (first, next) = (edge_counter[g] as u32, edge_counter[g + 1] as u32);
        let last = next - first - 1;
        let bin = (((v - edges[g]) / (edges[g + 1] - edges[g])) * (last + 1) as f64) as u32;
        (first + std::hint::select_unpredictable(bin < last, bin, last)) as u16
    };
    found.clear();
    found.reserve(values.len());
    let mut groups = values.chunks_exact(SEARCH_LANES);
    for group in &mut groups {
        let v: &[f64; SEARCH_LANES] = group.try_into().expect("SEARCH_LANES values");
        for (&v, at) in v.iter().zip(edges_at_or_below_lanes(edges, v)) {
            found.push(counter(v, at));
        }
    }
    // The rest in one search, padded with copies that are not counted.
    let rest = groups.remainder();
    if let Some(&pad) = rest.first() {
        let mut v = [pad; SEARCH_LANES];
        v[..rest.len()].copy_from_slice(rest);
        for (&v, at) in rest.iter().zip(edges_at_or_below_lanes(edges, &v)) {
            found.push(counter(v, at));
        }
    }
}

/// [`classify_chunk`] and [`add_gaps`] with a number of ends known when compiled: the
/// counts per end are a local array, which the compiler keeps in registers over the chunk
/// (those of a vector would be loaded and stored for every [`CLASSIFY_LANES`] values).
#[inline(always)]
fn classify_in_registers<const E: usize>(ends: &[f64], chunk: &[f64], gaps: &mut [u32], inside: &mut [f64]) -> usize {
    let ends: &[f64; E] = ends.try_into().expect("E ends");
    let mut counts = [[0u32; CLASSIFY_LANES]; E];
    let n = classify_chunk(ends, chunk, &mut counts, inside);
    add_gaps(&counts, chunk.len(), gaps);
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

/// Compare the first `lanes` of `v` with the bracket `ends` of [`classify_values`]: count them
/// at or above each end into `at_or_above`, and append those inside a bracket (an odd
/// number of ends at or below) to `inside` from `n`, without branches. Returns the new
/// length of `inside`. A function, not a closure: a closure of [`classify_values`] was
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
    /// the same values inside brackets, in the same order, and the same counts per gap
    /// (8 bracket ends, seeded normal values, a chunk with a remainder; values equal to
    /// an end are at or above it).
    #[test]
    fn classifying_in_registers_matches_the_general_loop() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let ends = [-1.5, -1.0, -0.2, 0.1, 0.1, 0.7, 1.2, 2.0];
        let mut chunk: Vec<f64> = (0..1021).map(|_| Normal::new(0.0, 1.0).unwrap().sample(&mut rng)).collect();
        chunk[..ends.len()].copy_from_slice(&ends);
        let (mut fast, mut general) = ([0u32; 5], [0u32; 5]);
        let (mut fast_inside, mut general_inside) = (vec![0.0; chunk.len()], vec![0.0; chunk.len()]);
        let n = classify_in_registers::<8>(&ends, &chunk, &mut fast, &mut fast_inside);
        let mut at_or_above = vec![[0u32; CLASSIFY_LANES]; ends.len()];
        assert_eq!(n, classify_chunk(&ends, &chunk, &mut at_or_above, &mut general_inside));
        add_gaps(&at_or_above, chunk.len(), &mut general);
        assert_eq!(fast, general);
        assert_eq!(fast_inside[..n], general_inside[..n]);
        let expected = chunk.iter().filter(|&&v| ends.iter().filter(|&&e| v >= e).count() % 2 == 1).count();
        assert!(n == expected && n > 100, "{n} values inside, {expected} expected");
        assert_eq!(fast.iter().sum::<u32>() as usize + n, chunk.len(), "every value in a gap or inside");
        let in_gap = |lo: f64, hi: f64| chunk.iter().filter(|&&v| lo <= v && v < hi).count() as u32;
        assert_eq!(fast[0], in_gap(f64::NEG_INFINITY, ends[0]));
        assert_eq!(fast[1], in_gap(ends[1], ends[2]));
        assert_eq!(fast[2], 0, "no value between two equal ends");
        assert_eq!(fast[4], in_gap(ends[7], f64::INFINITY));
    }
}
