//! Design loads: percentiles of the distribution of per-wind peaks over the ensemble,
//! exact from sorting all N peaks, each with its distribution-free one-sided confidence
//! bound from order statistics (upper for the maxima, lower for the minima).

use std::ops::Range;

use crate::error::Result;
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

/// Most bytes of peak values [`design_loads`] gathers at a time: with many winds, a few
/// outputs at a time, but one at least (ten million winds are 160 MB an output). On the
/// two-plane flexible vehicle at 100,000 winds every output's peaks (246 MB) would come on
/// top of the envelope state while the outputs are written.
pub const GATHER_BYTES: u64 = 128 << 20;

/// Design loads of every output, its maxima then its minima, at `percentiles` with bounds
/// at `confidence`, over `winds` winds. `gather(outputs, values)` puts every good wind's
/// maximum of output j of `outputs` into `values[2 · (j − outputs.start)]` and its minimum
/// into the next (a failed wind's are NaN and left out); it is asked for as many outputs
/// at a time as [`GATHER_BYTES`] holds. For `min`, percentile q is read at 1 − q.
pub fn design_loads(
    outputs: &[OutputSpec],
    winds: usize,
    mut gather: impl FnMut(Range<usize>, &mut [Vec<f64>]) -> Result<()>,
    percentiles: &[f64],
    confidence: f64,
) -> Result<Vec<DesignLoad>> {
    use rayon::prelude::*;
    let p = outputs.len();
    let mut out = Vec::with_capacity(2 * p);
    let per_pass = (GATHER_BYTES as usize / (16 * winds).max(1)).clamp(1, p.max(1));
    let mut sorted = vec![Vec::with_capacity(winds); 2 * per_pass];
    for first in (0..p).step_by(per_pass) {
        let range = first..(first + per_pass).min(p);
        let sorted = &mut sorted[..2 * range.len()];
        sorted.iter_mut().for_each(Vec::clear);
        gather(range.clone(), sorted)?;
        sorted.par_iter_mut().for_each(|v| sort_total(v));
        for (o, sorted) in outputs[range].iter().zip(sorted.chunks_exact(2)) {
            out.extend(Extreme::BOTH.into_iter().zip(sorted).map(|(extreme, v)| design_load(o, extreme, v, percentiles, confidence)));
        }
    }
    Ok(out)
}

/// The design loads of output `o`'s `extreme` from its sorted values `v`.
fn design_load(o: &OutputSpec, extreme: Extreme, v: &[f64], percentiles: &[f64], confidence: f64) -> DesignLoad {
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
    DesignLoad {
        quantity: o.quantity.clone(),
        station_m: o.station_m,
        unit: o.unit.clone(),
        extreme,
        winds: n as u64,
        percentiles: per_percentile,
    }
}
