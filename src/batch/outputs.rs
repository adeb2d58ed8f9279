//! The run's outputs: per-wind peaks, design loads and envelopes, as long-form Parquet.

use std::path::Path;

use super::envelope::levels;
use super::run::{BlockOutcome, Engine, EnvelopeData, RunResult};
use super::spec::RunSpec;
use crate::accuracy::AccuracyCheck;
use crate::error::Result;
use crate::io::{Column, Provenance, write_parquet, write_parquet_batches};
use crate::reduce::{lower_bound_index, min_n_for_bound, percentile_sorted, sort_total, upper_bound_index};

/// Column name of a percentile: 0.99865 → `p99_865`.
pub fn percentile_name(q: f64) -> String {
    let text = format!("{:.6}", q * 100.0);
    let text = text.trim_end_matches('0').trim_end_matches('.');
    format!("p{}", text.replace('.', "_"))
}

/// "max" or "min", the two extremes every statistic is given for.
const EXTREMES: [&str; 2] = ["max", "min"];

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
    pub extreme: &'static str,
    /// Winds that count (failed winds excluded).
    pub winds: u64,
    /// Per percentile: value, one-sided bound at the run's confidence (upper for `max`,
    /// lower for `min`; `None` where N is too small), and the N a bound needs.
    pub percentiles: Vec<(f64, Option<f64>, u64)>,
}

/// Design loads: percentiles of each wind's peak, exact from sorting all N peaks, with
/// distribution-free order-statistic bounds. For `min`, percentile q is read at 1 − q.
pub fn design_loads(engine: &Engine, result: &RunResult) -> Vec<DesignLoad> {
    use rayon::prelude::*;
    let p = engine.propagator.p;
    let mut out = Vec::with_capacity(2 * p);
    let conf = engine.settings.confidence;
    // Every output's maxima and minima (failed winds' NaN left out), gathered in one pass
    // over the peaks (wind-major, megabytes per output), then sorted side by side.
    let winds: usize = result.outcomes.iter().map(|b| b.sources.len()).sum();
    let mut sorted = vec![Vec::with_capacity(winds); 2 * p];
    for peaks in result.outcomes.iter().flat_map(|b| b.peaks.chunks(p)) {
        for (j, peak) in peaks.iter().enumerate() {
            for (x, v) in [peak.max, peak.min].into_iter().enumerate() {
                if !v.is_nan() {
                    sorted[2 * j + x].push(v);
                }
            }
        }
    }
    sorted.par_iter_mut().for_each(|v| sort_total(v));
    for (j, o) in engine.setup.model.outputs.iter().enumerate() {
        for (x, &extreme) in EXTREMES.iter().enumerate() {
            let v = &sorted[2 * j + x];
            let n = v.len();
            let percentiles = engine
                .settings
                .percentiles
                .iter()
                .map(|&q| {
                    let need = min_n_for_bound(q, conf);
                    if n == 0 {
                        return (f64::NAN, None, need);
                    }
                    if x == 0 {
                        (percentile_sorted(v, q), upper_bound_index(n, q, conf).map(|i| v[i]), need)
                    } else {
                        (percentile_sorted(v, 1.0 - q), lower_bound_index(n, 1.0 - q, conf).map(|i| v[i]), need)
                    }
                })
                .collect();
            out.push(DesignLoad {
                quantity: o.quantity.clone(),
                station_m: o.station_m,
                unit: o.unit.clone(),
                extreme,
                winds: n as u64,
                percentiles,
            });
        }
    }
    out
}

/// Provenance shared by the run's files.
pub fn provenance(engine: &Engine, command: &str, accuracy: &AccuracyCheck) -> Provenance {
    let setup = engine.setup;
    let mut prov = RunSpec::of(engine).provenance(command, &setup.text);
    prov.push("method", setup.method.name());
    prov.push("propagator", engine.propagator.report.to_json());
    prov.push("accuracy_check", accuracy.to_json());
    prov.push("percentiles", format!("{:?}", engine.settings.percentiles));
    prov.push("confidence", engine.settings.confidence);
    prov.push("envelope_window_s", engine.settings.envelope_steps as f64 * setup.grid.step_s);
    prov
}

/// `peaks.parquet`: one row per wind and output.
pub fn write_peaks(path: &Path, engine: &Engine, result: &RunResult, prov: &Provenance) -> Result<()> {
    write_parquet_batches(path, result.outcomes.iter().map(|outcome| peak_columns(engine, outcome)), prov)
}

/// The rows of `peaks.parquet` for one block: per wind, one row per output.
fn peak_columns(engine: &Engine, outcome: &BlockOutcome) -> Vec<Column> {
    let outputs = &engine.setup.model.outputs;
    let p = outputs.len();
    let grid = &engine.setup.grid;
    let first = engine.blocks.range(outcome.block).start;
    let winds = outcome.sources.len();
    // Per wind: its failure, if any (failures are sorted by index).
    let mut failure: Vec<Option<&str>> = vec![None; winds];
    for (index, reason) in &outcome.failures {
        failure[(index - first) as usize] = Some(reason);
    }
    let rows = || (0..winds).flat_map(move |w| (0..p).map(move |j| (w, j)));
    let ok = |w: usize| failure[w].is_none();
    let peak = |w: usize, j: usize| &outcome.peaks[w * p + j];
    let value =
        |f: &dyn Fn(usize, usize) -> f64| -> Vec<Option<f64>> { rows().map(|(w, j)| ok(w).then(|| f(w, j))).collect() };
    vec![
        Column::u64("wind_index", "", rows().map(|(w, _)| first + w as u64).collect()),
        Column::utf8_from("source", rows().map(|(w, _)| engine.ensemble.source_label(outcome.sources[w] as usize))),
        Column::utf8_from("status", rows().map(|(w, _)| if ok(w) { "ok" } else { "failed" })),
        Column::utf8_opt_from("failure", rows().map(|(w, _)| failure[w])),
        Column::utf8_from("quantity", rows().map(|(_, j)| outputs[j].quantity.as_str())),
        Column::f64_opt("station_m", "m", rows().map(|(_, j)| outputs[j].station_m).collect()),
        Column::utf8_from("unit", rows().map(|(_, j)| outputs[j].unit.as_str())),
        Column::f64_opt("max", "see column `unit`", value(&|w, j| peak(w, j).max)),
        Column::f64_opt("max_time_s", "s", value(&|w, j| grid.time(peak(w, j).max_step))),
        Column::f64_opt("min", "see column `unit`", value(&|w, j| peak(w, j).min)),
        Column::f64_opt("min_time_s", "s", value(&|w, j| grid.time(peak(w, j).min_step))),
    ]
}

/// Columns shared by the statistics files: which output and extreme a row is about.
struct RowKeys {
    quantity: Vec<String>,
    station: Vec<Option<f64>>,
    unit: Vec<String>,
    extreme: Vec<String>,
}

impl RowKeys {
    fn new() -> RowKeys {
        RowKeys { quantity: Vec::new(), station: Vec::new(), unit: Vec::new(), extreme: Vec::new() }
    }
    fn push(&mut self, o: &crate::vehicle::OutputSpec, extreme: &str) {
        self.quantity.push(o.quantity.clone());
        self.station.push(o.station_m);
        self.unit.push(o.unit.clone());
        self.extreme.push(extreme.to_string());
    }
    fn columns(self) -> Vec<Column> {
        vec![
            Column::utf8("quantity", self.quantity),
            Column::f64_opt("station_m", "m", self.station),
            Column::utf8("unit", self.unit),
            Column::utf8("extreme", self.extreme),
        ]
    }
}

/// `design_loads.parquet`: one row per output and extreme.
pub fn write_design_loads(path: &Path, engine: &Engine, loads: &[DesignLoad], prov: &Provenance) -> Result<()> {
    let mut keys = RowKeys::new();
    let mut winds = Vec::new();
    let qs = &engine.settings.percentiles;
    let mut values = vec![Vec::new(); qs.len()];
    let mut bounds = vec![Vec::new(); qs.len()];
    let mut needs = vec![Vec::new(); qs.len()];
    let outputs = &engine.setup.model.outputs;
    for (i, d) in loads.iter().enumerate() {
        keys.push(&outputs[i / 2], d.extreme);
        winds.push(d.winds);
        for (k, &(v, b, n)) in d.percentiles.iter().enumerate() {
            values[k].push(v);
            bounds[k].push(b);
            needs[k].push(n);
        }
    }
    let mut columns = keys.columns();
    columns.push(Column::u64("n_winds", "", winds));
    let unit = "see column `unit`";
    for (k, &q) in qs.iter().enumerate() {
        let name = percentile_name(q);
        columns.push(Column::f64(&name, unit, std::mem::take(&mut values[k])));
        columns.push(Column::f64_opt(&format!("{name}_bound"), unit, std::mem::take(&mut bounds[k])));
        columns.push(Column::u64(&format!("{name}_bound_min_n"), "", std::mem::take(&mut needs[k])));
    }
    write_parquet(path, columns, prov)
}

/// `envelopes.parquet`: one row per envelope output, window and extreme.
pub fn write_envelopes(path: &Path, engine: &Engine, result: &RunResult, prov: &Provenance) -> Result<()> {
    let grid = &engine.setup.grid;
    let steps = engine.settings.envelope_steps;
    let n: u64 = result.outcomes.iter().map(|b| b.sources.len() as u64 - b.failures.len() as u64).sum();
    let qs = &engine.settings.percentiles;
    let mut keys = RowKeys::new();
    let (mut start, mut end, mut winds) = (Vec::new(), Vec::new(), Vec::new());
    let (mut min, mut max, mut mean, mut std, mut rank_error) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut pct = vec![Vec::new(); qs.len()];
    for (e, &j) in engine.settings.envelope_outputs.iter().enumerate() {
        for w in 0..engine.windows {
            for (x, &extreme) in EXTREMES.iter().enumerate() {
                let cell = (w * engine.settings.envelope_outputs.len() + e) * 2 + x;
                keys.push(&engine.setup.model.outputs[j], extreme);
                start.push(grid.time(w * steps));
                end.push(grid.time(((w + 1) * steps).min(grid.steps)));
                winds.push(n);
                let (mut s1, mut s2) = (0.0, 0.0);
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for b in &result.outcomes {
                    s1 += b.sums[cell][0];
                    s2 += b.sums[cell][1];
                    lo = lo.min(b.range[cell][0]);
                    hi = hi.max(b.range[cell][1]);
                }
                let nf = n as f64;
                let (shift, worst) = match &result.envelope {
                    EnvelopeData::Exact(_) => (0.0, 0u64),
                    EnvelopeData::Sketch { layout, .. } => (layout.shift[cell], 0u64),
                };
                min.push(lo);
                max.push(hi);
                mean.push(shift + s1 / nf);
                std.push(if n > 1 { ((s2 - s1 * s1 / nf) / (nf - 1.0)).max(0.0).sqrt() } else { f64::NAN });
                let mut worst = worst;
                let levels = levels(qs, x == 1);
                let quantiles = match &result.envelope {
                    EnvelopeData::Exact(values) => {
                        levels.iter().map(|&q| (percentile_sorted(&values[cell], q), 0)).collect()
                    }
                    EnvelopeData::Sketch { layout, counts } => layout.quantiles(cell, counts, n, [lo, hi], &levels),
                };
                for (k, (v, bound)) in quantiles.into_iter().enumerate() {
                    // `levels` sorts: for minima the highest percentile comes first.
                    let column = if x == 1 { qs.len() - 1 - k } else { k };
                    worst = worst.max(bound);
                    pct[column].push(v);
                }
                rank_error.push(worst as f64 / nf);
            }
        }
    }
    let unit = "see column `unit`";
    let mut columns = keys.columns();
    columns.extend([
        Column::f64("window_start_s", "s", start),
        Column::f64("window_end_s", "s", end),
        Column::u64("n_winds", "", winds),
        Column::f64("min", unit, min),
        Column::f64("max", unit, max),
        Column::f64("mean", unit, mean),
        Column::f64("std", unit, std),
    ]);
    for (k, &q) in qs.iter().enumerate() {
        columns.push(Column::f64(&percentile_name(q), unit, std::mem::take(&mut pct[k])));
    }
    columns.push(Column::f64("rank_error", "fraction of n_winds", rank_error));
    write_parquet(path, columns, prov)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_names() {
        assert_eq!(percentile_name(0.5), "p50");
        assert_eq!(percentile_name(0.99865), "p99_865");
        assert_eq!(percentile_name(0.999), "p99_9");
        assert_eq!(percentile_name(0.9), "p90");
    }
}
