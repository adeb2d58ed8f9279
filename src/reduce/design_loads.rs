//! Design loads: percentiles of the distribution of per-wind peaks over the ensemble,
//! exact from sorting all N peaks, each with its distribution-free one-sided confidence
//! bound from order statistics (upper for the maxima, lower for the minima).

use crate::propagate::Peak;
use crate::reduce::{lower_bound_index, min_n_for_bound, percentile_sorted, sort_total, upper_bound_index};
use crate::schema::Extreme;
use crate::vehicle::OutputSpec;

/// Design loads of one output and extreme.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DesignLoad {
    /// Quantity.
    pub quantity: String,
    /// Station, m.
    pub station_m: Option<f64>,
    /// Unit.
    pub unit: String,
    /// `max` (upper tail of the peak maxima) or `min` (lower tail of the peak minima).
    pub extreme: Extreme,
    /// Winds that count (failed winds excluded).
    pub winds: u64,
    /// Per percentile: value, one-sided bound at the run's confidence (upper for `max`,
    /// lower for `min`; `None` where N is too small), and the N a bound needs.
    pub percentiles: Vec<(f64, Option<f64>, u64)>,
}

/// Design loads of every output, its maxima then its minima, at `percentiles` with bounds
/// at `confidence`. `blocks` holds every wind's peaks, block by block, wind-major (one per
/// output); a failed wind's are NaN and left out. For `min`, percentile q is read at 1 − q.
pub fn design_loads<'a>(
    outputs: &[OutputSpec],
    blocks: impl Iterator<Item = &'a [Peak]> + Clone,
    percentiles: &[f64],
    confidence: f64,
) -> Vec<DesignLoad> {
    use rayon::prelude::*;
    let p = outputs.len();
    let mut out = Vec::with_capacity(2 * p);
    // Every output's maxima and minima (failed winds' NaN left out), gathered in one pass
    // over the peaks (wind-major, megabytes per output), then sorted side by side.
    let winds: usize = blocks.clone().map(|b| b.len() / p).sum();
    let mut sorted = vec![Vec::with_capacity(winds); 2 * p];
    for peaks in blocks.flat_map(|b| b.chunks(p)) {
        for (j, peak) in peaks.iter().enumerate() {
            for (x, v) in [peak.max, peak.min].into_iter().enumerate() {
                if !v.is_nan() {
                    sorted[2 * j + x].push(v);
                }
            }
        }
    }
    sorted.par_iter_mut().for_each(|v| sort_total(v));
    for (j, o) in outputs.iter().enumerate() {
        for (x, extreme) in Extreme::BOTH.into_iter().enumerate() {
            let v = &sorted[2 * j + x];
            let n = v.len();
            let per_percentile = percentiles
                .iter()
                .map(|&q| {
                    let need = min_n_for_bound(q, confidence);
                    if n == 0 {
                        return (f64::NAN, None, need);
                    }
                    let level = extreme.level(q);
                    let bound = match extreme {
                        Extreme::Max => upper_bound_index(n, level, confidence),
                        Extreme::Min => lower_bound_index(n, level, confidence),
                    };
                    (percentile_sorted(v, level), bound.map(|i| v[i]), need)
                })
                .collect();
            out.push(DesignLoad {
                quantity: o.quantity.clone(),
                station_m: o.station_m,
                unit: o.unit.clone(),
                extreme,
                winds: n as u64,
                percentiles: per_percentile,
            });
        }
    }
    out
}
