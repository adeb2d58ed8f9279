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

/// `$body` with the constant `$e` set to `$len` where that is a usual number of bracket
/// ends (brackets of up to six levels), for which the classifications are compiled with
/// their counts in registers; `$other` for any other number.
macro_rules! by_usual_ends {
    ($len:expr, $e:ident => $body:expr, _ => $other:expr) => {
        match $len {
            2 => { const $e: usize = 2; $body }
            4 => { const $e: usize = 4; $body }
            6 => { const $e: usize = 6; $body }
            8 => { const $e: usize = 8; $body }
            10 => { const $e: usize = 10; $body }
            12 => { const $e: usize = 12; $body }
            _ => $other,
        }
    };
}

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
    #[cfg(target_arch = "x86_64")]
    {
        use multiversion::target::target_cfg_f;
        if target_cfg_f!(all(target_feature = "avx2", not(target_feature = "avx512f"))) {
            // SAFETY: this version of the function is compiled for, and chosen only on,
            // processors with AVX2.
            let done = unsafe { avx2::classify(ends, values, gaps, inside) };
            if let Some(n) = done {
                return n;
            }
        }
    }
    // The usual numbers of ends with their counts in registers; any other number with
    // them in memory.
    by_usual_ends!(ends.len(), E => classify_in_registers::<E>(ends, values, gaps, inside), _ => {
        at_or_above.clear();
        at_or_above.resize(ends.len(), [0; CLASSIFY_LANES]);
        let n = classify_chunk(ends, values, at_or_above, inside);
        add_gaps(at_or_above, values.len(), gaps);
        n
    })
}

/// Add to `gaps` the values of a classification of `values` values that fall in each
/// gap, from how many lie at or above each bracket end (`at_or_above`, per lane): those
/// below the first bracket, and after each bracket up to the next one.
#[inline(always)]
fn add_gaps(at_or_above: &[[u32; CLASSIFY_LANES]], values: usize, gaps: &mut [u32]) {
    add_gaps_from(|j| at_or_above.get(j).map_or(0, |lanes| lanes.iter().sum::<u32>()), values, gaps);
}

/// [`add_gaps`] from `above(j)`, how many of the values lie at or above end j (0 past
/// the last end).
#[inline(always)]
fn add_gaps_from(above: impl Fn(usize) -> u32, values: usize, gaps: &mut [u32]) {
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

/// [`classify_values`] written with AVX2 instructions. Left to the compiler, the counts
/// per end, as 32-bit lanes beside comparisons of 64-bit values, came out as a shuffle for
/// every comparison; here each count is a vector of four 64-bit lanes from which a
/// comparison's mask (all ones where true) is subtracted, and a value's place (inside a
/// bracket or not) is the parity of its comparisons, an exclusive or of their masks.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    /// Values compared side by side: one vector.
    const LANES: usize = 4;

    /// [`super::classify_values`] for the usual numbers of ends; `None` for any other.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[target_feature(enable = "avx2,avx")]
    pub(super) unsafe fn classify(ends: &[f64], values: &[f64], gaps: &mut [u32], inside: &mut [f64]) -> Option<usize> {
        by_usual_ends!(ends.len(), E => Some(classify_ends::<E>(ends, values, gaps, inside)), _ => None)
    }

    /// [`classify`] with `E` ends, whose counts stay in registers over `values`.
    #[target_feature(enable = "avx2,avx")]
    #[inline]
    fn classify_ends<const E: usize>(ends: &[f64], values: &[f64], gaps: &mut [u32], inside: &mut [f64]) -> usize {
        let ends: [__m256d; E] = std::array::from_fn(|j| _mm256_set1_pd(ends[j]));
        // Minus the number of values at or above each end, per lane.
        let mut at_or_above = [_mm256_setzero_si256(); E];
        let mut n = 0;
        let mut compare = |v: __m256d, lanes: &[f64], n: usize| -> usize {
            let mut odd = _mm256_setzero_si256();
            for (e, count) in ends.iter().zip(&mut at_or_above) {
                let ge = _mm256_castpd_si256(_mm256_cmp_pd::<_CMP_GE_OQ>(v, *e));
                *count = _mm256_add_epi64(*count, ge);
                odd = _mm256_xor_si256(odd, ge);
            }
            let odd = _mm256_movemask_pd(_mm256_castsi256_pd(odd)) as usize;
            let mut n = n;
            for (l, &value) in lanes.iter().enumerate() {
                inside[n] = value;
                n += (odd >> l) & 1;
            }
            n
        };
        let mut groups = values.chunks_exact(LANES);
        for group in &mut groups {
            // SAFETY: `group` holds `LANES` values.
            let v = unsafe { _mm256_loadu_pd(group.as_ptr()) };
            n = compare(v, group, n);
        }
        // The rest padded with −∞, which is below every end and counted nowhere.
        let rest = groups.remainder();
        if !rest.is_empty() {
            let mut padded = [f64::NEG_INFINITY; LANES];
            padded[..rest.len()].copy_from_slice(rest);
            // SAFETY: `padded` holds `LANES` values.
            n = compare(unsafe { _mm256_loadu_pd(padded.as_ptr()) }, rest, n);
        }
        let mut above = [0u32; E];
        for (count, above) in at_or_above.iter().zip(&mut above) {
            let mut lanes = [0i64; LANES];
            // SAFETY: `lanes` holds four 64-bit values.
            unsafe { _mm256_storeu_si256(lanes.as_mut_ptr().cast(), *count) };
            *above = lanes.iter().sum::<i64>().unsigned_abs() as u32;
        }
        super::add_gaps_from(|j| above.get(j).copied().unwrap_or(0), values.len(), gaps);
        n
    }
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

    /// The AVX2 classification, where the processor has it, gives the general loop's
    /// values inside and gap counts for every number of ends it takes (2 to 12, with ties
    /// between ends), on chunks of every length up to 70 (remainders of every size) of
    /// seeded normal values that include the ends themselves and ±∞.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_classification_matches_the_general_loop() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("skipped: this processor has no AVX2");
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let normal = Normal::new(0.0, 1.0).unwrap();
        for e in (2..=12).step_by(2) {
            let mut ends: Vec<f64> = (0..e).map(|_| normal.sample(&mut rng)).collect();
            ends.sort_by(f64::total_cmp);
            ends[e / 2] = ends[e / 2 - 1];
            for len in 1..=70 {
                let mut chunk: Vec<f64> = (0..len).map(|_| normal.sample(&mut rng)).collect();
                for (v, &end) in chunk.iter_mut().step_by(5).zip(ends.iter().chain(&[f64::INFINITY, f64::NEG_INFINITY])) {
                    *v = end;
                }
                let (mut fast, mut general) = (vec![0u32; e / 2 + 1], vec![0u32; e / 2 + 1]);
                let (mut fast_inside, mut general_inside) = (vec![0.0; len], vec![0.0; len]);
                // SAFETY: the processor has AVX2 (checked above).
                let n = unsafe { avx2::classify(&ends, &chunk, &mut fast, &mut fast_inside) }.expect("an even number of ends up to 12");
                let mut at_or_above = vec![[0u32; CLASSIFY_LANES]; e];
                assert_eq!(n, classify_chunk(&ends, &chunk, &mut at_or_above, &mut general_inside), "{e} ends, {len} values");
                add_gaps(&at_or_above, len, &mut general);
                assert_eq!(fast, general, "{e} ends, {len} values");
                assert_eq!(fast_inside[..n], general_inside[..n], "{e} ends, {len} values");
            }
        }
    }
}
