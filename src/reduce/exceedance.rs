//! Exceedance of allowables: per output and overall, how many winds have a negative margin
//! (see [`crate::allowables`]), as a fraction of the good winds with its Clopper–Pearson
//! interval.
//!
//! The Clopper–Pearson ("exact") interval of a binomial proportion from `x` successes in
//! `n` trials is the set of `p` that a one-sided binomial test at level `α/2` on either side
//! does not reject: the upper end solves `P(Bin(n, p) ≤ x) = α/2`, the lower end
//! `P(Bin(n, p) ≥ x) = α/2` — the `1 − α/2` and `α/2` quantiles of the beta distributions
//! `Beta(x + 1, n − x)` and `Beta(x, n − x + 1)`. Each end is found here by bisection in
//! `p` on the binomial distribution function, summed from the saddle-point terms that
//! [`crate::reduce::confidence`] already computes, so no incomplete-beta function is
//! needed. The one-sided upper bound at `γ` solves `P(Bin(n, p) ≤ x) = 1 − γ`: with no
//! exceedance in 1,705 winds, 0.00135 at 90 % — the sample size that bounds P99.865.

use super::confidence::binomial_pmf;
use crate::vehicle::OutputSpec;

/// `P(Bin(n, s) ≤ x)`, summed from the term at `x` outward along the shorter tail, each
/// term from the one before by the ratio of successive terms: the terms fall off
/// geometrically away from the mean, so a few standard deviations' worth are summed, not
/// `x` of them.
pub fn binomial_cdf(n: u64, x: u64, s: f64) -> f64 {
    if x >= n || s <= 0.0 {
        return 1.0;
    }
    if s >= 1.0 {
        return 0.0;
    }
    let t = 1.0 - s;
    if (x as f64) < n as f64 * s {
        // Below the mean the terms grow with k: sum from x down.
        let (mut k, mut term) = (x, binomial_pmf(n, x, s));
        let mut sum = term;
        while k > 0 && term > sum * 1e-17 {
            term *= k as f64 / (n - k + 1) as f64 * t / s;
            k -= 1;
            sum += term;
        }
        sum.min(1.0)
    } else {
        // At or above the mean: one minus the upper tail, summed from x + 1 up.
        let (mut k, mut term) = (x + 1, binomial_pmf(n, x + 1, s));
        let mut sum = term;
        while k < n && term > sum * 1e-17 {
            term *= (n - k) as f64 / (k + 1) as f64 * s / t;
            k += 1;
            sum += term;
        }
        (1.0 - sum).max(0.0)
    }
}

/// The `p` in (0, 1) where the decreasing `f(p)` crosses `target`, by bisection to the
/// last bit: the end of the bracket on the side `upper` says (rounded outward, so an
/// interval's ends are never inside the exact ones).
fn crossing(f: impl Fn(f64) -> f64, target: f64, upper: bool) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            return if upper { hi } else { lo };
        }
        if f(mid) > target { lo = mid } else { hi = mid }
    }
}

/// Upper end `p` with `P(Bin(n, p) ≤ x) = tail`; 1 when `x = n`.
fn upper_end(x: u64, n: u64, tail: f64) -> f64 {
    if x >= n { 1.0 } else { crossing(|p| binomial_cdf(n, x, p), tail, true) }
}

/// Lower end `p` with `P(Bin(n, p) ≥ x) = tail`; 0 when `x = 0`.
fn lower_end(x: u64, n: u64, tail: f64) -> f64 {
    if x == 0 { 0.0 } else { crossing(|p| binomial_cdf(n, x - 1, p), 1.0 - tail, false) }
}

/// Two-sided Clopper–Pearson interval at confidence `gamma` of a proportion of `x` in `n`
/// (each side misses with probability at most `(1 − gamma)/2`); `[0, 1]` when `n = 0`.
///
/// # Panics
/// If `gamma` is outside (0, 1) or `x > n`.
pub fn clopper_pearson(x: u64, n: u64, gamma: f64) -> (f64, f64) {
    check(x, n, gamma);
    if n == 0 {
        return (0.0, 1.0);
    }
    let tail = 0.5 * (1.0 - gamma);
    (lower_end(x, n, tail), upper_end(x, n, tail))
}

/// One-sided Clopper–Pearson upper bound at confidence `gamma` of a proportion of `x` in
/// `n`; 1 when `n = 0`.
///
/// # Panics
/// If `gamma` is outside (0, 1) or `x > n`.
pub fn clopper_pearson_upper(x: u64, n: u64, gamma: f64) -> f64 {
    check(x, n, gamma);
    if n == 0 { 1.0 } else { upper_end(x, n, 1.0 - gamma) }
}

fn check(x: u64, n: u64, gamma: f64) {
    assert!(gamma > 0.0 && gamma < 1.0, "confidence level {gamma} is outside (0, 1)");
    assert!(x <= n, "{x} successes in {n} trials");
}

/// The exceedance of one output's allowable, or of any allowable (`output` `None`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Exceedance {
    /// The output (its index among the model's outputs), `None` for the overall row.
    #[serde(skip)]
    pub output: Option<usize>,
    /// Quantity; [`crate::schema::ANY_ALLOWABLE`] for the overall row.
    pub quantity: String,
    /// Station, m (none for vehicle-level quantities and the overall row).
    pub station_m: Option<f64>,
    /// Unit of the quantity (empty for the overall row).
    pub unit: String,
    /// Good winds counted (failed winds excluded).
    pub winds: u64,
    /// Winds with a negative margin.
    pub exceeding: u64,
    /// `exceeding / winds` (NaN without winds).
    pub fraction: f64,
    /// Two-sided Clopper–Pearson interval of the fraction at the run's confidence.
    pub interval: (f64, f64),
    /// One-sided Clopper–Pearson upper bound of the fraction at the run's confidence.
    pub upper_bound: f64,
    /// Smallest margin over the winds (NaN without winds).
    pub min_margin: f64,
}

/// Counts of negative margins, added wind by wind.
#[derive(Debug, Clone)]
pub struct ExceedanceCounts {
    /// Per output: winds counted, winds exceeding, smallest margin.
    per_output: Vec<(u64, u64, f64)>,
    /// The same over the winds, any output exceeding.
    any: (u64, u64, f64),
}

impl ExceedanceCounts {
    /// Nothing counted, for `p` outputs.
    pub fn new(p: usize) -> ExceedanceCounts {
        ExceedanceCounts { per_output: vec![(0, 0, f64::INFINITY); p], any: (0, 0, f64::INFINITY) }
    }

    /// Count one good wind: `margins[j]` of output `j`, `None` where it has no allowable.
    pub fn add_wind(&mut self, margins: impl IntoIterator<Item = Option<f64>>) {
        let mut smallest = f64::INFINITY;
        for (count, margin) in self.per_output.iter_mut().zip(margins) {
            if let Some(m) = margin {
                count.0 += 1;
                count.1 += u64::from(m < 0.0);
                count.2 = count.2.min(m);
                smallest = smallest.min(m);
            }
        }
        self.any.0 += 1;
        self.any.1 += u64::from(smallest < 0.0);
        self.any.2 = self.any.2.min(smallest);
    }

    /// The rows: one per output with an allowable (`has[j]`), in output order, then the
    /// overall one; intervals and bounds at `confidence`.
    pub fn finish(&self, outputs: &[OutputSpec], has: &[bool], confidence: f64) -> Vec<Exceedance> {
        let row = |output: Option<usize>, (winds, exceeding, min): (u64, u64, f64)| {
            let spec = output.map(|j| &outputs[j]);
            Exceedance {
                output,
                quantity: spec.map_or(crate::schema::ANY_ALLOWABLE.to_string(), |o| o.quantity.clone()),
                station_m: spec.and_then(|o| o.station_m),
                unit: spec.map_or(String::new(), |o| o.unit.clone()),
                winds,
                exceeding,
                fraction: if winds == 0 { f64::NAN } else { exceeding as f64 / winds as f64 },
                interval: clopper_pearson(exceeding, winds, confidence),
                upper_bound: clopper_pearson_upper(exceeding, winds, confidence),
                min_margin: if winds == 0 { f64::NAN } else { min },
            }
        };
        let mut rows: Vec<Exceedance> =
            (0..outputs.len()).filter(|&j| has[j]).map(|j| row(Some(j), self.per_output[j])).collect();
        rows.push(row(None, self.any));
        rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol, "{a} vs {b}");
    }

    #[test]
    fn cdf_matches_direct_sums() {
        for (n, s) in [(20u64, 0.3), (50, 0.01), (7, 0.9)] {
            let mut direct = 0.0;
            for x in 0..n {
                direct += binomial_pmf(n, x, s);
                close(binomial_cdf(n, x, s), direct, 1e-13);
            }
            assert_eq!(binomial_cdf(n, n, s), 1.0);
        }
        // A large n near the mean: the normal approximation to a few parts in a thousand.
        let n = 1_000_000u64;
        close(binomial_cdf(n, 500_000, 0.5), 0.5 + 0.5 * binomial_pmf(n, 500_000, 0.5), 1e-9);
    }

    #[test]
    fn known_intervals() {
        // No exceedance in 1,705 winds: the P99.865 sample size at 90 %, 1 − 0.1^(1/1705).
        let u = clopper_pearson_upper(0, 1705, 0.9);
        close(u, 1.0 - 0.1f64.powf(1.0 / 1705.0), 1e-15);
        close(u, 0.00135, 1e-6);
        // 5 in 20 at 95 %: [0.08657147, 0.49104587] (R's binom.test).
        let (lo, hi) = clopper_pearson(5, 20, 0.95);
        close(lo, 0.08657147, 1e-8);
        close(hi, 0.49104587, 1e-8);
        // The ends in closed form: x = 0 and x = n.
        let (lo, hi) = clopper_pearson(0, 10, 0.9);
        assert_eq!(lo, 0.0);
        close(hi, 1.0 - 0.05f64.powf(0.1), 1e-15);
        let (lo, hi) = clopper_pearson(10, 10, 0.9);
        close(lo, 0.05f64.powf(0.1), 1e-15);
        assert_eq!(hi, 1.0);
        assert_eq!(clopper_pearson(0, 0, 0.9), (0.0, 1.0));
    }

    #[test]
    fn intervals_mirror_and_nest() {
        for (x, n) in [(1u64, 7u64), (3, 100), (40, 1000), (999, 1000)] {
            let (lo, hi) = clopper_pearson(x, n, 0.9);
            let (mlo, mhi) = clopper_pearson(n - x, n, 0.9);
            close(lo, 1.0 - mhi, 1e-12);
            close(hi, 1.0 - mlo, 1e-12);
            // The one-sided bound at γ is the two-sided upper end at 2γ − 1.
            close(clopper_pearson_upper(x, n, 0.9), clopper_pearson(x, n, 0.8).1, 1e-12);
            let p = x as f64 / n as f64;
            assert!(lo < p && p < hi, "{x}/{n}: [{lo}, {hi}]");
        }
        // Half of a million: about p ± 1.645·√(p(1 − p)/n).
        let (lo, hi) = clopper_pearson(500_000, 1_000_000, 0.9);
        close(lo, 0.5 - 1.6449 * 0.0005, 2e-6);
        close(hi, 0.5 + 1.6449 * 0.0005, 2e-6);
    }

    #[test]
    fn counts_per_output_and_overall() {
        let outputs: Vec<OutputSpec> = ["a", "b", "c"]
            .iter()
            .map(|q| OutputSpec { quantity: q.to_string(), unit: "N*m".into(), station_m: Some(1.0) })
            .collect();
        let mut counts = ExceedanceCounts::new(3);
        // c has no allowable; wind 2 exceeds on a and b, wind 3 on b only.
        for margins in [[0.5, 0.0, f64::NAN], [-0.1, -0.2, 0.0], [0.3, -0.05, 0.0]] {
            counts.add_wind([Some(margins[0]), Some(margins[1]), None]);
        }
        let rows = counts.finish(&outputs, &[true, true, false], 0.9);
        assert_eq!(rows.len(), 3);
        assert_eq!((rows[0].quantity.as_str(), rows[0].exceeding, rows[0].winds), ("a", 1, 3));
        assert_eq!((rows[1].quantity.as_str(), rows[1].exceeding), ("b", 2));
        assert_eq!((rows[2].output, rows[2].exceeding, rows[2].winds), (None, 2, 3));
        assert_eq!(rows[1].min_margin, -0.2);
        assert_eq!(rows[2].min_margin, -0.2);
        close(rows[1].fraction, 2.0 / 3.0, 1e-15);
        assert_eq!(rows[1].interval, clopper_pearson(2, 3, 0.9));
    }
}
