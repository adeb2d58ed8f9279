//! Distribution-free confidence bounds on quantiles from order statistics.
//!
//! For a sample of `N` independent values from a continuous distribution with `p`-quantile
//! `ξ_p`, the number of values below `ξ_p` is `Bin(N, p)`, so for the `k`-th smallest value
//! `X_(k)` (1-based) `P(X_(k) ≥ ξ_p) = P(Bin(N, p) ≤ k − 1)`. The one-sided upper
//! `γ`-confidence bound of `ξ_p` is `X_(k)` with the smallest `k` for which that probability
//! is at least `γ` (Hanson and Beard, NASA/TP-2010-216447). Counted from the top, it is the
//! `r`-th largest value, `r = N − k + 1`, with the largest `r` such that
//! `P(Bin(N, 1 − p) ≤ r − 1) ≤ 1 − γ`. Mirrored, the lower bound of a small quantile `ξ_q`
//! (envelope minima) is the `r`-th smallest with the largest `r` such that
//! `P(Bin(N, q) ≤ r − 1) ≤ 1 − γ`. Both need only the lower tail of a binomial with a small
//! success probability, summed term by term; each term is computed to full relative
//! precision by Loader's saddle-point form, so `N` up to 10^7 and beyond is fine.

use std::f64::consts::PI;

/// 0-based index into the ascending sample (size `n`) of the upper `gamma`-confidence
/// bound of the `p`-quantile; `None` when even the maximum is not a bound (`n` too small,
/// see [`min_n_for_bound`]).
///
/// # Panics
/// If `p` or `gamma` is outside `(0, 1)`.
pub fn upper_bound_index(n: usize, p: f64, gamma: f64) -> Option<usize> {
    check_levels(p, gamma);
    let r = tail_rank(n as u64, 1.0 - p, 1.0 - gamma) as usize;
    (r > 0).then(|| n - r)
}

/// 0-based index into the ascending sample (size `n`) of the lower `gamma`-confidence
/// bound of the `q`-quantile (`q` small, e.g. 0.00135 for envelope minima); `None` when even
/// the minimum is not a bound.
///
/// # Panics
/// If `q` or `gamma` is outside `(0, 1)`.
pub fn lower_bound_index(n: usize, q: f64, gamma: f64) -> Option<usize> {
    check_levels(q, gamma);
    let r = tail_rank(n as u64, q, 1.0 - gamma) as usize;
    (r > 0).then(|| r - 1)
}

/// 0-based indices into the ascending sample (size `n`) of the two-sided
/// `gamma`-confidence interval `[X_(lo), X_(hi)]` of the `p`-quantile, for any `p` in
/// `(0, 1)`; `None` for a side that even the sample's extreme cannot bound (the interval is
/// open there).
///
/// Each side is a one-sided bound at `(1 + gamma)/2`, so the interval misses `ξ_p` with
/// probability at most `1 − gamma`. The upper side is [`upper_bound_index`]. The lower side
/// is [`lower_bound_index`] for every `p`, not only small ones: `P(X_(k) ≤ ξ_p) =
/// P(Bin(N, p) ≥ k)`, which is at least the side's level exactly when
/// `P(Bin(N, p) ≤ k − 1)` is at most one minus it — the rule `lower_bound_index` applies.
/// For a large `p` that sums about `N·p` binomial terms, still cheap for the ensembles
/// compared here.
///
/// # Panics
/// If `p` or `gamma` is outside `(0, 1)`.
pub fn interval_indices(n: usize, p: f64, gamma: f64) -> (Option<usize>, Option<usize>) {
    let side = 0.5 * (1.0 + gamma);
    (lower_bound_index(n, p, side), upper_bound_index(n, p, side))
}

/// Smallest sample size `N` for which the sample maximum is an upper `gamma`-confidence
/// bound of the `p`-quantile: `1 − p^N ≥ γ`, i.e. `N ≥ ln(1 − γ) / ln p`.
/// (1705 for `p` = 0.99865 at `γ` = 0.90, 2218 at 0.95, 230 for `p` = 0.99 at 0.90.)
///
/// # Panics
/// If `p` or `gamma` is outside `(0, 1)`.
pub fn min_n_for_bound(p: f64, gamma: f64) -> u64 {
    check_levels(p, gamma);
    let covered = |n: u64| 1.0 - p.powf(n as f64) >= gamma;
    // The closed form, then a step either way in case the logarithms rounded across an integer.
    let mut n = ((1.0 - gamma).ln() / p.ln()).ceil().max(1.0) as u64;
    while !covered(n) {
        n += 1;
    }
    while n > 1 && covered(n - 1) {
        n -= 1;
    }
    n
}

/// Smallest sample size `N` for which the `r`-th largest value (`r ≥ 1`) is an upper
/// `gamma`-confidence bound of the `p`-quantile. `r = 1` is [`min_n_for_bound`].
///
/// # Panics
/// If `p` or `gamma` is outside `(0, 1)` or `r` is 0.
pub fn min_n_for_rank(p: f64, gamma: f64, r: u64) -> u64 {
    assert!(r >= 1, "rank from the top is 1-based, got 0");
    let enough = |n: u64| tail_rank(n, 1.0 - p, 1.0 - gamma) >= r;
    // `tail_rank` does not decrease with N: bracket by doubling, then bisect.
    let mut lo = min_n_for_bound(p, gamma).max(r);
    if enough(lo) {
        return lo;
    }
    let mut hi = lo * 2;
    while !enough(hi) {
        lo = hi;
        hi *= 2;
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if enough(mid) { hi = mid } else { lo = mid }
    }
    hi
}

fn check_levels(p: f64, gamma: f64) {
    assert!(p > 0.0 && p < 1.0, "quantile level {p} is outside (0, 1)");
    assert!(gamma > 0.0 && gamma < 1.0, "confidence level {gamma} is outside (0, 1)");
}

/// Largest `r` in `0..=n` with `P(Bin(n, s) ≤ r − 1) ≤ alpha` (0 when `P(Bin = 0) > alpha`).
fn tail_rank(n: u64, s: f64, alpha: f64) -> u64 {
    let mut cdf = 0.0;
    for m in 0..n {
        cdf += binomial_pmf(n, m, s);
        if cdf > alpha {
            return m;
        }
    }
    n
}

/// `P(Bin(n, s) = k)` to full relative precision (Loader, "Fast and accurate computation of
/// binomial probabilities", 2000; the method of R's `dbinom`).
pub(crate) fn binomial_pmf(n: u64, k: u64, s: f64) -> f64 {
    let t = 1.0 - s;
    if k == 0 {
        return (n as f64 * (-s).ln_1p()).exp();
    }
    if k == n {
        return (n as f64 * s.ln()).exp();
    }
    let (n, k) = (n as f64, k as f64);
    let lc = stirling_error(n) - stirling_error(k) - stirling_error(n - k)
        - deviance(k, n * s)
        - deviance(n - k, n * t);
    let lf = (2.0 * PI).ln() + k.ln() + (-k / n).ln_1p();
    (lc - 0.5 * lf).exp()
}

/// `ln(n!) − [(n + ½)ln n − n + ½ln(2π)]`, the error of Stirling's formula, for whole `n ≥ 1`.
fn stirling_error(n: f64) -> f64 {
    if n <= 15.0 {
        let ln_fact: f64 = (2..=n as u64).map(|i| (i as f64).ln()).sum();
        return ln_fact - (n + 0.5) * n.ln() + n - 0.5 * (2.0 * PI).ln();
    }
    // The asymptotic series 1/(12n) − 1/(360n³) + 1/(1260n⁵) − 1/(1680n⁷) + 1/(1188n⁹).
    const S: [f64; 5] = [1.0 / 12.0, 1.0 / 360.0, 1.0 / 1260.0, 1.0 / 1680.0, 1.0 / 1188.0];
    let nn = n * n;
    let terms = if n > 500.0 { 2 } else if n > 80.0 { 3 } else if n > 35.0 { 4 } else { 5 };
    S[..terms].iter().rev().fold(0.0, |acc, &c| c - acc / nn) / n
}

/// `x·ln(x/np) + np − x`, by its series when `x ≈ np` where the direct form cancels.
fn deviance(x: f64, np: f64) -> f64 {
    if (x - np).abs() < 0.1 * (x + np) {
        let v = (x - np) / (x + np);
        let mut s = (x - np) * v;
        let mut ej = 2.0 * x * v;
        let v2 = v * v;
        for j in 1..1000 {
            ej *= v2;
            let s1 = s + ej / (2 * j + 1) as f64;
            if s1 == s {
                return s1;
            }
            s = s1;
        }
        return s;
    }
    x * (x / np).ln() + np - x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Smallest N at which the r-th largest value is a bound, by brute force over N.
    fn brute_min_n(p: f64, gamma: f64, r: u64) -> u64 {
        (1..).find(|&n| upper_bound_index(n as usize, p, gamma).is_some_and(|i| n - i as u64 >= r)).unwrap()
    }

    #[test]
    fn method_sample_sizes() {
        // (p, γ, N for r = 1, N for r = 2)
        let table = [(0.99, 0.90, 230, 388), (0.99865, 0.90, 1705, 2880), (0.99865, 0.95, 2218, 3513)];
        for (p, gamma, n1, n2) in table {
            assert_eq!(min_n_for_bound(p, gamma), n1, "p {p} γ {gamma}");
            assert_eq!(min_n_for_rank(p, gamma, 1), n1, "p {p} γ {gamma}");
            assert_eq!(min_n_for_rank(p, gamma, 2), n2, "p {p} γ {gamma}");
            // The index function agrees at the threshold and one below it.
            assert_eq!(upper_bound_index(n1 as usize, p, gamma), Some(n1 as usize - 1));
            assert_eq!(upper_bound_index(n1 as usize - 1, p, gamma), None);
            assert_eq!(upper_bound_index(n2 as usize, p, gamma), Some(n2 as usize - 2));
            assert_eq!(upper_bound_index(n2 as usize - 1, p, gamma), Some(n2 as usize - 2));
        }
        assert_eq!(min_n_for_rank(0.99, 0.90, 3), brute_min_n(0.99, 0.90, 3));
    }

    #[test]
    fn small_cases_by_hand() {
        // N = 10, median, 90 %: P(Bin(10, ½) ≤ 6) = 0.828, ≤ 7: 0.9453 → k = 8 → index 7.
        assert_eq!(upper_bound_index(10, 0.5, 0.9), Some(7));
        // Mirrored, the lower bound of the median is the 3rd smallest.
        assert_eq!(lower_bound_index(10, 0.5, 0.9), Some(2));
        // 1 − 0.9⁵ = 0.41 < 0.5: no bound; 1 − 0.9⁷ = 0.522: the maximum.
        assert_eq!(upper_bound_index(5, 0.9, 0.5), None);
        assert_eq!(upper_bound_index(7, 0.9, 0.5), Some(6));
        // Lower bound of the 0.1-quantile from 7 values at 50 %: the minimum.
        assert_eq!(lower_bound_index(7, 0.1, 0.5), Some(0));
        assert_eq!(lower_bound_index(5, 0.1, 0.5), None);
    }

    #[test]
    fn two_sided_intervals() {
        // N = 10, median, 90 % two-sided: each side at 95 %. P(Bin(10, ½) ≤ 7) = 0.9453 <
        // 0.95, ≤ 8: 0.9893 → upper k = 9 (index 8); the lower side mirrors it (index 1).
        assert_eq!(interval_indices(10, 0.5, 0.9), (Some(1), Some(8)));
        // A high quantile from few values: the lower side exists, the upper does not.
        let (lo, hi) = interval_indices(100, 0.99, 0.9);
        assert_eq!(hi, None);
        // Lower side of ξ_0.99 from 100 values at 95 %: the largest k with
        // P(Bin(100, 0.99) ≤ k − 1) ≤ 0.05; P(≤ 96) = 0.0184, P(≤ 97) = 0.0794 → k = 97.
        assert_eq!(lo, Some(96));
        // Mirror symmetry for every N and level: lo(p) + hi(1 − p) = N − 1.
        for n in [50usize, 137, 1000] {
            for p in [0.1, 0.3, 0.5] {
                let (lo_p, hi_p) = interval_indices(n, p, 0.8);
                let (lo_m, hi_m) = interval_indices(n, 1.0 - p, 0.8);
                assert_eq!(lo_p.unwrap() + hi_m.unwrap(), n - 1, "n {n} p {p}");
                assert_eq!(hi_p.unwrap() + lo_m.unwrap(), n - 1, "n {n} p {p}");
            }
        }
    }

    #[test]
    fn bound_rank_grows_like_the_normal_approximation() {
        // N = 10^6, p = 0.99865, γ = 0.9: the count above ξ_p is ≈ Poisson(1350); the bound
        // is near the (1350 − 1.2816·√1350 ≈ 1303)-th largest.
        let n = 1_000_000;
        let r = n - upper_bound_index(n, 0.99865, 0.9).unwrap();
        assert!((1295..=1310).contains(&r), "rank from top {r}");
    }

    #[test]
    fn pmf_exact_small_and_consistent_large() {
        assert!((binomial_pmf(10, 3, 0.5) - 120.0 / 1024.0).abs() < 1e-15);
        assert!((binomial_pmf(20, 1, 0.01) - 20.0 * 0.01 * 0.99f64.powi(19)).abs() < 1e-16);
        // Ratio of successive terms, (n − k)/(k + 1)·s/(1 − s), at N = 10^7.
        let (n, s) = (10_000_000u64, 0.3);
        for k in [2_990_000u64, 2_999_000, 3_000_000, 3_004_000, 3_010_000] {
            let ratio = binomial_pmf(n, k + 1, s) / binomial_pmf(n, k, s);
            let want = (n - k) as f64 / (k + 1) as f64 * s / (1.0 - s);
            assert!(((ratio - want) / want).abs() < 1e-10, "k {k}: {ratio} vs {want}");
        }
        // The terms sum to one.
        let total: f64 = (0..=100_000u64).map(|k| binomial_pmf(100_000, k, 0.00135)).sum();
        assert!((total - 1.0).abs() < 1e-12, "{total}");
    }
}
