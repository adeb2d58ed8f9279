//! The paired difference of two sample quantiles with its asymptotic standard error, for
//! the envelope cells: too many (42,000 statistics of 8,400 cells for the default config)
//! for the design loads' bootstrap, whose 2,000 resamples of 3,000 winds per cell would
//! take minutes, while this takes two sorts and a pass per cell.
//!
//! A sample quantile is asymptotically the mean of its influence function: with `F` the
//! distribution, `f` its density and `ξ` the quantile at level `p`,
//! `ξ̂ − ξ ≈ −(1/n)·Σ (1{Xᵢ ≤ ξ} − p)/f(ξ)`. The difference of the two runs' quantiles is
//! then the mean of the pairs' differences of influence,
//! `ψᵢ = sᵦ·(1{bᵢ ≤ ξ̂ᵦ} − p̂ᵦ) − s꜀·(1{cᵢ ≤ ξ̂꜀} − p̂꜀)` with `s = 1/f`, and its variance
//! `Σψᵢ²/n²`. Expanded, that is
//! `[p(1−p)·sᵦ² + p(1−p)·s꜀² − 2·(P(b ≤ ξᵦ, c ≤ ξ꜀) − p²)·sᵦ·s꜀]/n`: the joint exceedance of
//! the pairs carries their correlation, which is what cancels the common Monte Carlo
//! noise. Computed as `Σψᵢ²` with the empirical `p̂` (the fraction at or below the sample
//! quantile), identical runs give `ψᵢ = 0` for every pair: an exact zero with a zero
//! standard error, as the bootstrap gives.
//!
//! The quantile density `s = 1/f` is the slope of the sample quantile function over the
//! Hall–Sheather bandwidth (`h = n^(−1/3)·z^(2/3)·(1.5·φ(x)²/(2x² + 1))^(1/3)` in level,
//! `x = Φ⁻¹(p)`, `z` = 1.96; at least one rank each side), cut at levels 0 and 1: the
//! order-statistic spacing estimator of Siddiqui and Bloch–Gastwirth. In a tail that the
//! run barely reaches (P99.865 from 3,000 winds, four winds beyond it) the slope rests on
//! a few order statistics and the interval is an approximation, as the bootstrap's is.
//!
//! **The rank window.** The linearisation assumes smooth distributions, and an ensemble of
//! several sources is not: in a tail, winds of a source the change does not reach (the
//! design sweep, when the stochastic jet is edited) interleave with winds it moves, and the
//! difference of the quantiles rests on whichever wind sits at the quantile's rank. There
//! the spacings of both runs come from the same unchanged winds, the slopes agree, and the
//! standard error is zero however much the quantile moved: on the default vehicle, 155 of
//! 9,100 envelope statistics of a jet 5 % faster had a zero-wide interval around a non-zero
//! difference, carried by one wind. So the interval must also hold the difference of the two
//! sorted samples `c₍ᵣ₎ − b₍ᵣ₎` at every rank `r` of the order-statistic interval of the
//! quantile at the same confidence (the ranks where the quantile may lie): the standard error
//! is at least `max |c₍ᵣ₎ − b₍ᵣ₎ − D| / z` over them. Identical runs still give zero, a shift
//! or a change every wind shares gives about what the linearisation does, and a difference
//! that one wind carries is not taken for a change.

use crate::reduce::percentile_sorted;

use super::bootstrap::PairedDifference;
use super::intervals::{Intervals, normal_quantile};

/// Level half-width of the Hall–Sheather bandwidth at level `p` for `n` values, at least
/// one rank.
fn bandwidth(n: usize, p: f64) -> f64 {
    let x = normal_quantile(p.clamp(1e-12, 1.0 - 1e-12));
    let density = (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let z: f64 = 1.96;
    let h = (n as f64).powf(-1.0 / 3.0) * z.powf(2.0 / 3.0) * (1.5 * density * density / (2.0 * x * x + 1.0)).cbrt();
    h.max(1.0 / (n - 1) as f64)
}

/// Slope of the sample quantile function of `sorted` around level `p`: `1/f`.
fn quantile_slope(sorted: &[f64], p: f64) -> f64 {
    let h = bandwidth(sorted.len(), p);
    let (lo, hi) = ((p - h).max(0.0), (p + h).min(1.0));
    (percentile_sorted(sorted, hi) - percentile_sorted(sorted, lo)) / (hi - lo)
}

/// Pairs of values, `(base[i], cand[i])`, with each run's values sorted.
struct Pairs<'a> {
    base: &'a [f64],
    cand: &'a [f64],
    sorted: [Vec<f64>; 2],
}

impl<'a> Pairs<'a> {
    fn new(base: &'a [f64], cand: &'a [f64]) -> Pairs<'a> {
        assert_eq!(base.len(), cand.len(), "pairs of values");
        let sorted = |v: &[f64]| {
            let mut s = v.to_vec();
            s.sort_by(f64::total_cmp);
            s
        };
        Pairs { base, cand, sorted: [sorted(base), sorted(cand)] }
    }
}

/// The differences `percentile(cand) − percentile(base)` at each of `levels` (in (0, 1))
/// of the pairs `(base[i], cand[i])`, with standard errors for two-sided intervals at
/// `confidence`: the asymptotic one, widened to the rank window (see the module
/// documentation); with fewer than two pairs the standard error is infinite.
pub(super) fn paired_quantile_differences(
    base: &[f64],
    cand: &[f64],
    levels: &[f64],
    confidence: f64,
    cache: &mut Intervals,
) -> Vec<PairedDifference> {
    let pairs = Pairs::new(base, cand);
    let mut differences = by_influence(&pairs, levels);
    let n = base.len();
    if n < 2 {
        return differences;
    }
    let [sb, sc] = &pairs.sorted;
    let z = normal_quantile(0.5 + 0.5 * confidence);
    for (d, &l) in differences.iter_mut().zip(levels) {
        let (lo, hi) = cache.get(n, l, confidence);
        let (lo, hi) = (lo.unwrap_or(0), hi.unwrap_or(n - 1));
        let spread = (lo..=hi).map(|r| (sc[r] - sb[r] - d.difference).abs()).fold(0.0, f64::max);
        // A hair wider than `spread / z`, so that `z·se` rounded still reaches the farthest.
        d.standard_error = d.standard_error.max(spread / z * (1.0 + 1e-12));
    }
    differences
}

/// The differences of `pairs` at `levels` with the asymptotic standard errors alone.
fn by_influence(pairs: &Pairs, levels: &[f64]) -> Vec<PairedDifference> {
    let (base, cand, [sb, sc]) = (pairs.base, pairs.cand, &pairs.sorted);
    let n = base.len();
    if n < 2 {
        let difference = if n == 1 { cand[0] - base[0] } else { f64::NAN };
        return levels.iter().map(|_| PairedDifference { difference, standard_error: f64::INFINITY }).collect();
    }
    levels
        .iter()
        .map(|&l| {
            let (qb, qc) = (percentile_sorted(sb, l), percentile_sorted(sc, l));
            let (slope_b, slope_c) = (quantile_slope(sb, l), quantile_slope(sc, l));
            let below = |v: &[f64], q: f64| v.iter().filter(|&&x| x <= q).count() as f64 / n as f64;
            let (pb, pc) = (below(base, qb), below(cand, qc));
            let indicator = |x: f64, q: f64| if x <= q { 1.0 } else { 0.0 };
            let sum_sq: f64 = base
                .iter()
                .zip(cand)
                .map(|(&b, &c)| {
                    let psi = slope_b * (indicator(b, qb) - pb) - slope_c * (indicator(c, qc) - pc);
                    psi * psi
                })
                .sum();
            PairedDifference { difference: qc - qb, standard_error: sum_sq.sqrt() / n as f64 }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::bootstrap::{Paired, bootstrap};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Exp, StandardNormal};

    /// `n` pairs of standard normals with correlation `rho`.
    fn correlated(rng: &mut ChaCha8Rng, n: usize, rho: f64) -> (Vec<f64>, Vec<f64>) {
        (0..n)
            .map(|_| {
                let (x, y): (f64, f64) = (StandardNormal.sample(rng), StandardNormal.sample(rng));
                (x, rho * x + (1.0 - rho * rho).sqrt() * y)
            })
            .unzip()
    }

    #[test]
    fn identical_runs_differ_by_exactly_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (b, _) = correlated(&mut rng, 1000, 0.0);
        for d in paired_quantile_differences(&b, &b, &[0.1, 0.5, 0.9, 0.99865], 0.9999, &mut Intervals::default()) {
            assert_eq!((d.difference, d.standard_error), (0.0, 0.0));
        }
    }

    #[test]
    fn a_shift_has_no_spread() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (b, _) = correlated(&mut rng, 1000, 0.0);
        let shifted: Vec<f64> = b.iter().map(|x| x + 0.25).collect();
        for d in paired_quantile_differences(&b, &shifted, &[0.5, 0.9, 0.99], 0.9999, &mut Intervals::default()) {
            assert!((d.difference - 0.25).abs() < 1e-12 && d.standard_error < 1e-9, "{d:?}");
        }
    }

    /// Both runs of one distribution (standard normal), correlated 0.9 pair by pair: the
    /// true difference is zero at every level, and the intervals `D ± 1.96·se` hold it
    /// about 95 % of the time.
    #[test]
    fn the_intervals_of_correlated_pairs_cover_at_their_confidence() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let levels = [0.5, 0.9, 0.99];
        let mut misses = [0usize; 3];
        let replications = 400;
        for _ in 0..replications {
            let (b, c) = correlated(&mut rng, 2000, 0.9);
            for (k, d) in by_influence(&Pairs::new(&b, &c), &levels).iter().enumerate() {
                misses[k] += (d.difference.abs() > 1.96 * d.standard_error) as usize;
            }
        }
        for (k, m) in misses.iter().enumerate() {
            let rate = *m as f64 / replications as f64;
            assert!((0.02..0.10).contains(&rate), "level {}: {rate} of the intervals miss zero", levels[k]);
        }
    }

    /// The rank window: a tail of unchanged winds with one moved among them has a zero
    /// asymptotic standard error but an interval that holds zero; a change every wind shares
    /// is still told from zero.
    #[test]
    fn a_difference_one_wind_carries_is_not_a_change() {
        let n = 2000;
        let b: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut c = b.clone();
        // The wind at the P99.865 quantile's rank (1996.3 of 0..1999) moves halfway up.
        c[1997] = 1997.5;
        let (levels, confidence) = ([0.99865], 0.9999);
        assert_eq!(by_influence(&Pairs::new(&b, &c), &levels)[0].standard_error, 0.0);
        let d = paired_quantile_differences(&b, &c, &levels, confidence, &mut Intervals::default())[0];
        let z = normal_quantile(0.5 + 0.5 * confidence);
        assert!(d.difference > 0.0 && d.difference - z * d.standard_error <= 0.0, "{d:?}");
        let scaled: Vec<f64> = b.iter().map(|x| 1.05 * x + 1.0).collect();
        let d = paired_quantile_differences(&b, &scaled, &levels, confidence, &mut Intervals::default())[0];
        assert!(d.difference - z * d.standard_error > 0.0, "{d:?}");
    }

    /// The asymptotic standard error agrees with the paired bootstrap's on pairs of
    /// skewed, partly dependent values, the envelope cells' kind.
    #[test]
    fn the_standard_error_is_the_bootstraps() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let e = Exp::new(1.0).unwrap();
        let n = 3000;
        let b: Vec<f64> = (0..n).map(|_| e.sample(&mut rng)).collect();
        let c: Vec<f64> = b.iter().map(|&x| 1.05 * x + 0.3 * e.sample(&mut rng)).collect();
        let levels = [0.5, 0.9, 0.99];
        let boot = bootstrap(&[Paired::new(&b, &c, &levels)], 1000);
        for ((a, s), l) in by_influence(&Pairs::new(&b, &c), &levels).iter().zip(&boot[0]).zip(levels) {
            assert_eq!(a.difference, s.difference);
            let ratio = a.standard_error / s.standard_error;
            assert!((0.8..1.25).contains(&ratio), "level {l}: asymptotic {a:?}, bootstrap {s:?}");
        }
    }
}
