//! The two-sided confidence interval of each statistic compared: exact order statistics
//! for the design loads (every peak is kept), and for the envelopes the same interval in
//! ranks mapped through the cell's points of its quantile function; and the separation of
//! two intervals, which says whether they overlap.

use std::collections::HashMap;

use serde::Serialize;

use super::bootstrap::PairedDifference;
use super::load::EnvelopeCell;
use crate::reduce::{interval_indices, percentile_sorted};
use crate::wind::standard_normal_cdf;

/// [`interval_indices`] remembered by (N, level, confidence): a comparison asks for a few
/// distinct ones tens of thousands of times, and each costs a sum of about `N·level`
/// binomial terms.
#[derive(Default)]
pub(super) struct Intervals(HashMap<(usize, u64, u64), (Option<usize>, Option<usize>)>);

impl Intervals {
    pub(super) fn get(&mut self, n: usize, level: f64, confidence: f64) -> (Option<usize>, Option<usize>) {
        *self.0.entry((n, level.to_bits(), confidence.to_bits())).or_insert_with(|| interval_indices(n, level, confidence))
    }
}

/// A statistic with its two-sided confidence interval (an open side is ±∞, `null` in JSON).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Estimate {
    /// The statistic.
    pub value: f64,
    /// Lower end of the interval.
    pub lower: f64,
    /// Upper end of the interval.
    pub upper: f64,
}

impl Estimate {
    /// The percentile at `level` of an ascending sample with its order-statistic interval.
    pub(super) fn order_statistics(sorted: &[f64], level: f64, confidence: f64, cache: &mut Intervals) -> Estimate {
        if sorted.is_empty() {
            return Estimate { value: f64::NAN, lower: f64::NEG_INFINITY, upper: f64::INFINITY };
        }
        let (lo, hi) = cache.get(sorted.len(), level, confidence);
        Estimate {
            value: percentile_sorted(sorted, level),
            lower: lo.map_or(f64::NEG_INFINITY, |i| sorted[i]),
            upper: hi.map_or(f64::INFINITY, |i| sorted[i]),
        }
    }

    /// An envelope percentile: the order-statistic interval in ranks, mapped through the
    /// cell's points (see the module documentation).
    pub(super) fn envelope(cell: &EnvelopeCell, level: f64, value: f64, confidence: f64, cache: &mut Intervals) -> Estimate {
        let n = cell.n_winds as usize;
        if n < 2 {
            return Estimate { value, lower: f64::NEG_INFINITY, upper: f64::INFINITY };
        }
        let (lo, hi) = cache.get(n, level, confidence);
        let slope = steeper_chord(&cell.points, level);
        let rank_level = |i: usize| i as f64 / (n - 1) as f64;
        Estimate {
            value,
            lower: lo.map_or(f64::NEG_INFINITY, |i| value - slope * ((level - rank_level(i)).max(0.0) + cell.rank_error)),
            upper: hi.map_or(f64::INFINITY, |i| value + slope * ((rank_level(i) - level).max(0.0) + cell.rank_error)),
        }
    }

    /// A paired difference with its two-sided normal interval at `confidence`:
    /// `d ± z·se`, zero-wide when every resample gave the same difference.
    pub(super) fn paired(b: PairedDifference, confidence: f64) -> Estimate {
        let half_width = normal_quantile(0.5 + 0.5 * confidence) * b.standard_error;
        Estimate { value: b.difference, lower: b.difference - half_width, upper: b.difference + half_width }
    }

    /// Half-width of the interval, the mean of the two sides.
    pub(super) fn half_width(&self) -> f64 {
        0.5 * (self.upper - self.lower)
    }
}

/// Value at `level` of the piecewise-linear curve through `points` (ascending levels from 0 to 1).
pub(super) fn interpolate(points: &[(f64, f64)], level: f64) -> f64 {
    let k = points.partition_point(|p| p.0 < level).clamp(1, points.len() - 1);
    let ((l0, v0), (l1, v1)) = (points[k - 1], points[k]);
    if l1 == l0 { v1 } else { v0 + (v1 - v0) * (level - l0) / (l1 - l0) }
}

/// The larger slope (value per level) of the two chords of `points` that meet at `level`,
/// one of the points' levels.
fn steeper_chord(points: &[(f64, f64)], level: f64) -> f64 {
    let k = points.partition_point(|p| p.0 < level).clamp(1, points.len() - 2);
    let chord = |a: (f64, f64), b: (f64, f64)| if b.0 > a.0 { (b.1 - a.1) / (b.0 - a.0) } else { 0.0 };
    chord(points[k - 1], points[k]).max(chord(points[k], points[k + 1]))
}

/// Gap between two estimates over their half-widths facing each other: above 1 exactly
/// when the intervals are disjoint; 0 when an interval is open toward the other.
pub(super) fn separation(a: &Estimate, b: &Estimate) -> f64 {
    let (low, high) = if b.value >= a.value { (a, b) } else { (b, a) };
    let gap = high.value - low.value;
    let room = (low.upper - low.value) + (high.value - high.lower);
    if gap == 0.0 || room.is_infinite() {
        0.0
    } else if room == 0.0 {
        f64::INFINITY
    } else {
        gap / room
    }
}

/// The standard normal quantile of `p` in (0, 1), by bisection of
/// [`standard_normal_cdf`] (whose error, 1.5e-7, is 6e-4 of the smallest tail a
/// Bonferroni-corrected comparison of a few hundred statistics asks for).
pub(super) fn normal_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (-40.0, 40.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if standard_normal_cdf(mid) < p { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

/// Confidence `gamma` Bonferroni-corrected for a family of `m` statistics.
pub(super) fn corrected(gamma: f64, m: usize) -> f64 {
    1.0 - (1.0 - gamma) / m.max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separation_is_above_one_exactly_when_disjoint() {
        let e = |value, lower, upper| Estimate { value, lower, upper };
        // Touching intervals: gap 2 over room 1 + 1.
        assert_eq!(separation(&e(1.0, 0.0, 2.0), &e(3.0, 2.0, 4.0)), 1.0);
        assert!(separation(&e(1.0, 0.0, 1.9), &e(3.0, 2.0, 4.0)) > 1.0);
        assert!(separation(&e(3.0, 2.0, 4.0), &e(1.0, 0.0, 2.1)) < 1.0);
        // An interval open toward the other never separates.
        assert_eq!(separation(&e(1.0, 0.0, f64::INFINITY), &e(9.0, 8.5, 9.5)), 0.0);
        assert_eq!(separation(&e(1.0, 0.0, 2.0), &e(1.0, 0.5, 1.5)), 0.0);
    }

    #[test]
    fn normal_quantiles() {
        assert!(normal_quantile(0.5).abs() < 1e-6);
        assert!((normal_quantile(0.95) - 1.644_854).abs() < 1e-5);
        assert!((normal_quantile(0.975) - 1.959_964).abs() < 1e-5);
        // The two-sided z of γ = 0.9 corrected over 190 statistics.
        assert!((normal_quantile(1.0 - 0.05 / 190.0) - 3.466).abs() < 2e-3);
    }

    #[test]
    fn interpolation_through_levels() {
        let points = [(0.0, -1.0), (0.5, 1.0), (0.9, 3.0), (1.0, 10.0)];
        assert_eq!(interpolate(&points, 0.0), -1.0);
        assert_eq!(interpolate(&points, 0.25), 0.0);
        assert!((interpolate(&points, 0.95) - 6.5).abs() < 1e-12);
        assert_eq!(interpolate(&points, 1.0), 10.0);
    }

    #[test]
    fn the_steeper_chord() {
        let points = [(0.0, -1.0), (0.5, 1.0), (0.9, 3.0), (1.0, 10.0)];
        // At 0.9: chords of slope 5 (from 0.5) and 70 (to 1).
        assert!((steeper_chord(&points, 0.9) - 70.0).abs() < 1e-9);
        assert!((steeper_chord(&points, 0.5) - 5.0).abs() < 1e-9);
    }
}
