//! The paired bootstrap of percentile differences: the same resample of wind indices drawn
//! for both runs, the difference `percentile(c*) − percentile(b*)` recomputed for each, and
//! their spread taken as the standard error of the difference (see the module documentation
//! of [`crate::check`] for why a standard error and not the resamples' own quantiles).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::reduce::percentile::lerp;
use crate::reduce::percentile_sorted;

/// Resamples per comparison: the standard error they estimate is good to about
/// `1/√(2B)`, 1.6 %.
pub const RESAMPLES: usize = 2000;

/// The bootstrap's master seed: fixed, so that a comparison is reproducible; resample `b`
/// is ChaCha8 on stream `b`, so the resamples can be drawn in parallel in any order.
pub const BOOTSTRAP_SEED: u64 = 0x7769_6e64_6c6f_6164;

/// One output's peaks in both runs, paired by wind, with the percentile levels wanted.
pub(super) struct Paired {
    base: Ranked,
    cand: Ranked,
    /// The percentile levels, in `[0, 1]`.
    levels: Vec<f64>,
    /// For each level: the indices into `queries` of its two neighbouring positions (the
    /// upper `None` at the top) and the fraction between them.
    neighbours: Vec<(usize, Option<usize>, f64)>,
    /// The ascending, distinct positions in a sorted resample that the levels need.
    queries: Vec<usize>,
}

/// One run's values sorted, and which pair each sorted value came from.
struct Ranked {
    sorted: Vec<f64>,
    pair: Vec<u32>,
}

impl Ranked {
    fn new(values: &[f64]) -> Ranked {
        let mut pair: Vec<u32> = (0..values.len() as u32).collect();
        pair.sort_by(|&a, &b| values[a as usize].total_cmp(&values[b as usize]));
        Ranked { sorted: pair.iter().map(|&i| values[i as usize]).collect(), pair }
    }

    /// The values at `queries` (ascending positions) of the resample that holds pair `i`
    /// `counts[i]` times, sorted: a walk up the sorted values adding their counts.
    fn resampled(&self, counts: &[u32], queries: &[usize], out: &mut Vec<f64>) {
        out.clear();
        let (mut k, mut covered) = (0, counts[self.pair[0] as usize] as usize);
        for &q in queries {
            while covered <= q {
                k += 1;
                covered += counts[self.pair[k] as usize] as usize;
            }
            out.push(self.sorted[k]);
        }
    }
}

impl Paired {
    /// `base[i]` and `cand[i]` are one wind's peaks (at least one pair); `levels` in `[0, 1]`.
    pub(super) fn new(base: &[f64], cand: &[f64], levels: &[f64]) -> Paired {
        assert!(!base.is_empty() && base.len() == cand.len(), "pairs of peaks");
        let n = base.len();
        let mut queries: Vec<usize> = Vec::new();
        let neighbours: Vec<(usize, Option<usize>, f64)> = levels
            .iter()
            .map(|&l| {
                let r = l * (n - 1) as f64;
                let lo = r.floor() as usize;
                queries.push(lo);
                let hi = (lo + 1 < n).then_some(lo + 1);
                queries.extend(hi);
                (lo, hi, r - lo as f64)
            })
            .collect();
        queries.sort_unstable();
        queries.dedup();
        let at = |p: usize| queries.binary_search(&p).expect("a queried position");
        let neighbours = neighbours.iter().map(|&(lo, hi, t)| (at(lo), hi.map(at), t)).collect();
        Paired { base: Ranked::new(base), cand: Ranked::new(cand), levels: levels.to_vec(), neighbours, queries }
    }

    fn len(&self) -> usize {
        self.base.sorted.len()
    }

    /// The differences `percentile(cand) − percentile(base)` of the whole sample, per level.
    fn differences(&self) -> Vec<f64> {
        self.levels
            .iter().map(|&l| percentile_sorted(&self.cand.sorted, l) - percentile_sorted(&self.base.sorted, l)).collect()
    }

    /// The differences of one resample, appended to `out`.
    fn resampled_differences(&self, counts: &[u32], scratch: &mut [Vec<f64>; 2], out: &mut Vec<f64>) {
        let [b, c] = scratch;
        self.base.resampled(counts, &self.queries, b);
        self.cand.resampled(counts, &self.queries, c);
        let value = |v: &[f64], &(lo, hi, t): &(usize, Option<usize>, f64)| hi.map_or(v[lo], |hi| lerp(v[lo], v[hi], t));
        out.extend(self.neighbours.iter().map(|l| value(c, l) - value(b, l)));
    }
}

/// A difference of percentiles and its standard error: the bootstrap's for design loads,
/// the asymptotic one of [`super::quantile_pairs`] for envelope cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PairedDifference {
    /// `percentile(cand) − percentile(base)` of the paired sample.
    pub(super) difference: f64,
    /// Its standard error (bootstrap: the standard deviation of the resamples' differences).
    pub(super) standard_error: f64,
}

/// Every series' differences at its levels, with their standard errors from `resamples`
/// paired resamples. Resample `b` draws, for each distinct number of pairs, that many pair
/// indices with replacement from stream `b`, and every series of that size uses that draw:
/// a wind fails as a whole, so the series of a comparison hold the same winds, and one
/// draw resamples them all alike.
pub(super) fn bootstrap(series: &[Paired], resamples: usize) -> Vec<Vec<PairedDifference>> {
    let mut sizes: Vec<usize> = series.iter().map(Paired::len).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let per_resample: Vec<Vec<f64>> = (0..resamples as u64)
        .into_par_iter()
        .map(|b| {
            let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
            rng.set_stream(b);
            let counts: Vec<Vec<u32>> = sizes
                .iter()
                .map(|&n| {
                    let mut c = vec![0u32; n];
                    for _ in 0..n {
                        c[rng.random_range(0..n)] += 1;
                    }
                    c
                })
                .collect();
            let mut scratch = [Vec::new(), Vec::new()];
            let mut out = Vec::new();
            for s in series {
                let size = sizes.binary_search(&s.len()).expect("a drawn size");
                s.resampled_differences(&counts[size], &mut scratch, &mut out);
            }
            out
        })
        .collect();
    let mut offset = 0;
    series
        .iter()
        .map(|s| {
            let whole = s.differences();
            let row = whole
                .iter()
                .enumerate()
                .map(|(k, &difference)| {
                    let d = |r: &Vec<f64>| r[offset + k];
                    let mean = per_resample.iter().map(d).sum::<f64>() / resamples as f64;
                    let var = per_resample.iter().map(|r| (d(r) - mean).powi(2)).sum::<f64>() / (resamples - 1).max(1) as f64;
                    PairedDifference { difference, standard_error: var.sqrt() }
                })
                .collect();
            offset += whole.len();
            row
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Exp};

    fn sample(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
        let e = Exp::new(1.0).unwrap();
        (0..n).map(|_| e.sample(rng)).collect()
    }

    #[test]
    fn a_resample_of_counts_one_is_the_sample() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (b, c) = (sample(&mut rng, 101), sample(&mut rng, 101));
        let levels = [0.0, 0.5, 0.9, 0.99, 1.0];
        let p = Paired::new(&b, &c, &levels);
        let mut out = Vec::new();
        p.resampled_differences(&vec![1; 101], &mut [Vec::new(), Vec::new()], &mut out);
        assert_eq!(out, p.differences());
    }

    #[test]
    fn identical_runs_differ_by_exactly_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let b = sample(&mut rng, 500);
        let levels = vec![0.5, 0.99865];
        let r = bootstrap(&[Paired::new(&b, &b, &levels)], 200);
        assert!(r[0].iter().all(|x| x.difference == 0.0 && x.standard_error == 0.0), "{r:?}");
    }

    #[test]
    fn a_shift_has_no_spread_and_noise_has_the_unpaired_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 2000;
        let b = sample(&mut rng, n);
        let shifted: Vec<f64> = b.iter().map(|x| x + 0.25).collect();
        let other = sample(&mut rng, n);
        let levels = vec![0.5, 0.9];
        let series = [Paired::new(&b, &shifted, &levels), Paired::new(&b, &other, &levels)];
        let r = bootstrap(&series, 1000);
        // Every resample of a shift differs by the shift (to rounding).
        for x in &r[0] {
            assert!((x.difference - 0.25).abs() < 1e-12 && x.standard_error < 1e-12, "{x:?}");
        }
        // Independent pairs: the standard error of the difference is √2 times a median's
        // asymptotic one, √(q(1 − q)/n)/f(ξ_q) with f the exponential density, 1 − q at ξ_q.
        for (x, q) in r[1].iter().zip([0.5, 0.9]) {
            let one = (q * (1.0 - q) / n as f64).sqrt() / (1.0 - q);
            let ratio = x.standard_error / (2f64.sqrt() * one);
            assert!((0.85..1.15).contains(&ratio), "level {q}: {x:?}, ratio {ratio}");
        }
    }
}
