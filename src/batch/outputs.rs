//! The run's outputs: per-wind peaks, design loads and envelopes, as long-form Parquet.

use std::path::Path;

use super::run::{BlockOutcome, Engine, EnvelopeData, RunResult};
use crate::accuracy::AccuracyCheck;
use crate::error::Result;
use crate::io::{Column, Provenance, write_parquet, write_parquet_batches};
use crate::reduce::envelope::{cell_index, levels};
use crate::reduce::{lower_bound_index, min_n_for_bound, percentile_sorted, sort_total, upper_bound_index};
use crate::schema::{
    Extreme, RANK_ERROR_UNIT, STATUS_FAILED, STATUS_OK, UNIT_OF_ROW, bound_min_n_name, bound_name, column,
    percentile_name,
};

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
        for (x, extreme) in Extreme::BOTH.into_iter().enumerate() {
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
                    let level = extreme.level(q);
                    let bound = match extreme {
                        Extreme::Max => upper_bound_index(n, level, conf),
                        Extreme::Min => lower_bound_index(n, level, conf),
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
                percentiles,
            });
        }
    }
    out
}

/// Provenance shared by the run's files.
pub fn provenance(engine: &Engine, command: &str, accuracy: &AccuracyCheck) -> Provenance {
    let setup = engine.setup;
    let mut prov = Provenance::new(command, &setup.sha256, &setup.text);
    prov.push("seed", engine.ensemble.seed());
    prov.push("winds", engine.blocks.winds);
    prov.push("block_size", engine.blocks.block_size);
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
        Column::u64(column::WIND_INDEX, "", rows().map(|(w, _)| first + w as u64).collect()),
        Column::utf8_from(
            column::SOURCE,
            rows().map(|(w, _)| engine.ensemble.source_label(outcome.sources[w] as usize)),
        ),
        Column::utf8_from(column::STATUS, rows().map(|(w, _)| if ok(w) { STATUS_OK } else { STATUS_FAILED })),
        Column::utf8_opt_from(column::FAILURE, rows().map(|(w, _)| failure[w])),
        Column::utf8_from(column::QUANTITY, rows().map(|(_, j)| outputs[j].quantity.as_str())),
        Column::f64_opt(column::STATION_M, "m", rows().map(|(_, j)| outputs[j].station_m).collect()),
        Column::utf8_from(column::UNIT, rows().map(|(_, j)| outputs[j].unit.as_str())),
        Column::f64_opt(column::MAX, UNIT_OF_ROW, value(&|w, j| peak(w, j).max)),
        Column::f64_opt(column::MAX_TIME_S, "s", value(&|w, j| grid.time(peak(w, j).max_step))),
        Column::f64_opt(column::MIN, UNIT_OF_ROW, value(&|w, j| peak(w, j).min)),
        Column::f64_opt(column::MIN_TIME_S, "s", value(&|w, j| grid.time(peak(w, j).min_step))),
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
    fn push(&mut self, o: &crate::vehicle::OutputSpec, extreme: Extreme) {
        self.quantity.push(o.quantity.clone());
        self.station.push(o.station_m);
        self.unit.push(o.unit.clone());
        self.extreme.push(extreme.name().to_string());
    }
    fn columns(self) -> Vec<Column> {
        vec![
            Column::utf8(column::QUANTITY, self.quantity),
            Column::f64_opt(column::STATION_M, "m", self.station),
            Column::utf8(column::UNIT, self.unit),
            Column::utf8(column::EXTREME, self.extreme),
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
    columns.push(Column::u64(column::N_WINDS, "", winds));
    for (k, &q) in qs.iter().enumerate() {
        columns.push(Column::f64(&percentile_name(q), UNIT_OF_ROW, std::mem::take(&mut values[k])));
        columns.push(Column::f64_opt(&bound_name(q), UNIT_OF_ROW, std::mem::take(&mut bounds[k])));
        columns.push(Column::u64(&bound_min_n_name(q), "", std::mem::take(&mut needs[k])));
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
            for extreme in Extreme::BOTH {
                let cell = cell_index(w, e, engine.settings.envelope_outputs.len(), extreme);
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
                let levels = levels(qs, extreme);
                let quantiles = match &result.envelope {
                    EnvelopeData::Exact(values) => {
                        levels.iter().map(|&q| (percentile_sorted(&values[cell], q), 0)).collect()
                    }
                    EnvelopeData::Sketch { layout, counts } => layout.quantiles(cell, counts, n, [lo, hi], &levels),
                };
                for (k, (v, bound)) in quantiles.into_iter().enumerate() {
                    // `levels` sorts: for minima the highest percentile comes first.
                    let column = if extreme == Extreme::Min { qs.len() - 1 - k } else { k };
                    worst = worst.max(bound);
                    pct[column].push(v);
                }
                rank_error.push(worst as f64 / nf);
            }
        }
    }
    let mut columns = keys.columns();
    columns.extend([
        Column::f64(column::WINDOW_START_S, "s", start),
        Column::f64(column::WINDOW_END_S, "s", end),
        Column::u64(column::N_WINDS, "", winds),
        Column::f64(column::MIN, UNIT_OF_ROW, min),
        Column::f64(column::MAX, UNIT_OF_ROW, max),
        Column::f64(column::MEAN, UNIT_OF_ROW, mean),
        Column::f64(column::STD, UNIT_OF_ROW, std),
    ]);
    for (k, &q) in qs.iter().enumerate() {
        columns.push(Column::f64(&percentile_name(q), UNIT_OF_ROW, std::mem::take(&mut pct[k])));
    }
    columns.push(Column::f64(column::RANK_ERROR, RANK_ERROR_UNIT, rank_error));
    write_parquet(path, columns, prov)
}
