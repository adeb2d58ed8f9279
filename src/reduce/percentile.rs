//! Percentiles of a sorted sample, as numpy computes them by default.

/// `np.percentile(x, 100·p)` of sorted `x`: linear interpolation between the order
/// statistics around rank `p·(N−1)`.
pub fn percentile_sorted(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    let rank = p * (n - 1) as f64;
    let lo = rank.floor() as usize;
    if lo + 1 >= n {
        return sorted[n - 1];
    }
    let f = rank - lo as f64;
    sorted[lo] + f * (sorted[lo + 1] - sorted[lo])
}
