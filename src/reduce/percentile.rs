//! Percentiles of a sorted sample by numpy's default ("linear") method.
//!
//! Design loads are percentiles of the per-wind peaks; the convention is numpy's so that a
//! result can be checked against `np.percentile(x, 100 * p)` on the same peaks.

/// The `p`-quantile (`0 ≤ p ≤ 1`, a fraction, not a percent) of an ascending sample,
/// as numpy's default `np.percentile(x, 100 * p)`.
///
/// The 0-based rank is `r = p·(N−1)`, `lo = ⌊r⌋`, `t = r − lo`, and the value is the linear
/// interpolation between the order statistics `x[lo]` and `x[lo+1]` (`x[lo]` alone when
/// `lo = N−1`, which covers `p = 1` and `N = 1`). The interpolation is numpy's `_lerp`,
/// see [`lerp`], so results agree to the last bit where the rank rounds the same way.
///
/// # Panics
/// If `sorted` is empty or `p` is outside `[0, 1]` (NaN included). `sorted` must be
/// ascending; that is not checked.
pub fn percentile_sorted(sorted: &[f64], p: f64) -> f64 {
    assert!(!sorted.is_empty(), "percentile of an empty sample");
    assert!((0.0..=1.0).contains(&p), "percentile level {p} is outside [0, 1]");
    let r = p * (sorted.len() - 1) as f64;
    // r ≤ N−1 exactly when p ≤ 1, so lo is a valid index.
    let lo = r.floor() as usize;
    match sorted.get(lo + 1) {
        Some(&hi) => lerp(sorted[lo], hi, r - lo as f64),
        None => sorted[lo],
    }
}

/// `a + t·(b − a)` as numpy's `_lerp` computes it: from `b` downward when `t ≥ 0.5`, which
/// returns exactly `b` at `t = 1` and keeps the result monotone in `t`.
pub(crate) fn lerp(a: f64, b: f64, t: f64) -> f64 {
    let d = b - a;
    if t >= 0.5 { b - d * (1.0 - t) } else { a + d * t }
}

/// Sort in [`f64::total_cmp`]'s order, as integers: that order is the integer order of
/// each value's bits with the others than the sign flipped for negative values (the same
/// map undoes it), and integers sort about twice as fast as through the comparison.
pub fn sort_total(values: &mut [f64]) {
    let key = |bits: u64| bits ^ ((((bits as i64) >> 63) as u64) >> 1);
    let mut keys: Vec<i64> = values.iter().map(|v| key(v.to_bits()) as i64).collect();
    keys.sort_unstable();
    for (v, k) in values.iter_mut().zip(keys) {
        *v = f64::from_bits(key(k as u64));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Expected values are np.percentile(x, 100 * p) worked by hand.
    #[test]
    fn matches_numpy_linear() {
        let x = [1.0, 2.0, 3.0, 4.0];
        let cases = [(0.0, 1.0), (0.25, 1.75), (0.5, 2.5), (0.9, 3.7), (1.0, 4.0)];
        for (p, want) in cases {
            let got = percentile_sorted(&x, p);
            assert!((got - want).abs() < 1e-12, "p = {p}: {got} != {want}");
        }
        // Unequal gaps: N = 5, p = 0.3 → r = 1.2 → 10 + 0.2·(30 − 10) = 14.
        let y = [0.0, 10.0, 30.0, 31.0, 100.0];
        assert!((percentile_sorted(&y, 0.3) - 14.0).abs() < 1e-12);
        // r = 3.6 → 31 + 0.6·69 = 72.4.
        assert!((percentile_sorted(&y, 0.9) - 72.4).abs() < 1e-12);
    }

    #[test]
    fn ends_and_single_value() {
        let x = [-3.0, 5.0, 8.0];
        assert_eq!(percentile_sorted(&x, 1.0), 8.0);
        assert_eq!(percentile_sorted(&x, 0.0), -3.0);
        assert_eq!(percentile_sorted(&[7.5], 0.0), 7.5);
        assert_eq!(percentile_sorted(&[7.5], 0.99865), 7.5);
        assert_eq!(percentile_sorted(&[7.5], 1.0), 7.5);
    }

    #[test]
    fn ties_give_the_tied_value() {
        let x = [1.0, 2.0, 2.0, 2.0, 9.0];
        assert_eq!(percentile_sorted(&x, 0.4), 2.0);
        assert_eq!(percentile_sorted(&x, 0.6), 2.0);
    }

    #[test]
    #[should_panic(expected = "outside [0, 1]")]
    fn level_above_one_panics() {
        percentile_sorted(&[1.0, 2.0], 1.5);
    }

    #[test]
    fn integer_sort_is_total_cmp_order() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let normal = Normal::new(0.0, 1e3).unwrap();
        let mut values: Vec<f64> = (0..5000).map(|_| normal.sample(&mut rng)).collect();
        values.extend([0.0, -0.0, f64::MIN_POSITIVE / 4.0, -f64::MIN_POSITIVE / 4.0, f64::INFINITY, -f64::INFINITY]);
        values.extend([1.5, 1.5, -2.0, -2.0]);
        let mut expected = values.clone();
        expected.sort_by(f64::total_cmp);
        sort_total(&mut values);
        assert_eq!(
            values.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            expected.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
}
