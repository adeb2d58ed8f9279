//! Counting a cell's values into its bins: a comparison of every value with the bracket
//! ends sorts most of them into the gaps without a search, and only the values inside a
//! bracket are searched for their bin, several searches side by side.

use multiversion::multiversion;

use super::CellLayout;

/// How many cells ahead [`CellLayout::count_cell`] brings a cell's bins into cache.
const WARM_AHEAD: usize = 2;

impl CellLayout {
    /// Count `values` of `cell` into its `counts` (its counters, numbered from its first):
    /// those in the gaps at once; the bins of those inside a bracket are put in `found`
    /// (emptied first), for the caller to hold back (see [`super::PendingBins`]).
    pub(super) fn count_cell(&self, cell: usize, values: &[f64], counts: &mut [u32], found: &mut Vec<u16>) {
        self.warm(cell + WARM_AHEAD);
        let (e0, e1) = (self.first_edge[cell] as usize, self.first_edge[cell + 1] as usize);
        let brackets = &self.brackets[self.first_bracket[cell] as usize..self.first_bracket[cell + 1] as usize];
        found.clear();
        count_bins(&self.edges[e0..e1], &self.edge_counter[e0..e1], brackets, values, counts, found);
    }

    /// Read the edges of `cell` in order, for a later [`Self::count_cell`]. They are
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
}

/// Values whose searches [`count_bins`] interleaves.
const SEARCH_LANES: usize = 16;
/// Values [`count_bins`] sorts into gaps and brackets at a time.
const SEARCH_CHUNK: usize = 1024;
/// Values [`count_bins`] compares with the bracket ends side by side.
const CLASSIFY_LANES: usize = 8;

/// Count `values` into one cell's spacings and bins (`edges`, `edge_counter` and
/// `brackets` of [`CellLayout`], numbered inside the cell): the gaps' counts are added to
/// the cell's `counts` (numbered from its first counter, as are the bins), the bin of each
/// value inside a bracket is pushed to `bins` for the caller to add. Compiled for AVX-512, AVX2 and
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
        let last = next - first - 1;
        let bin = (((v - edges[g]) / (edges[g + 1] - edges[g])) * (last + 1) as f64) as u32;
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
    counts[0] += values.len() as u32 - above(0);
    for (b, &[_, end]) in brackets.iter().enumerate() {
        counts[edge_counter[end as usize] as usize - base] += above(2 * b + 1) - above(2 * b + 2);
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
}
