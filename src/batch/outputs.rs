//! The run's outputs: per-wind peaks (with their margins, given allowables), design loads,
//! envelopes and the exceedance of the allowables, written as long-form Parquet (the
//! statistics themselves are [`crate::reduce`]'s).

use std::path::Path;

use super::run::{BlockOutcome, Engine, RunResult};
use super::spec::RunSpec;
use crate::accuracy::AccuracyCheck;
use crate::error::{Error, Result};
use crate::io::{Column, Provenance, write_parquet, write_parquet_batches};
use crate::reduce::envelope::cell_index;
use crate::reduce::{DesignLoad, Exceedance, ExceedanceCounts};
use crate::schema::{
    Extreme, FRACTION_OF_WINDS, MARGIN_UNIT, RANK_ERROR_UNIT, STATUS_FAILED, STATUS_OK, UNIT_OF_ROW, bound_min_n_name,
    bound_name, column, percentile_name, window_peak_name,
};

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
    prov.push("winds_extended", engine.extended_winds());
    if let Some(allowables) = &setup.allowables {
        prov.push("allowables", &allowables.provenance);
    }
    prov
}

/// Bytes of a Parquet file besides its rows, at most: the footer and schema, and the
/// provenance, which holds the config's text.
fn file_overhead_bytes(engine: &Engine) -> u64 {
    (64 << 10) + engine.setup.text.len() as u64
}

/// An upper bound of the bytes of the output files, from their row counts and the
/// widths of their columns written plain (8 bytes a number, a 4-byte length and the bytes
/// of a text, a byte of nulls a nullable column); Parquet's dictionaries and Snappy only
/// shrink them. A failed wind's reason is not known before the run and counted empty.
pub fn bytes_bound(engine: &Engine) -> u64 {
    let outputs = &engine.setup.model.outputs;
    let text = |s: &str| 4 + s.len() as u64;
    let widest = |of: &dyn Fn(&crate::vehicle::OutputSpec) -> u64| outputs.iter().map(of).max().unwrap_or(0);
    // quantity, station_m, unit, extreme.
    let keys = widest(&|o| text(&o.quantity)) + 9 + widest(&|o| text(&o.unit)) + text("max");
    let ensemble = &engine.ensemble;
    let source = (0..ensemble.source_count()).map(|s| text(ensemble.source_label(s))).max().unwrap_or(4);
    // wind_index, source, status, failure, quantity, station_m, unit, max, max_time_s, min,
    // min_time_s, and with allowables margin.
    let allowables = engine.setup.allowables.is_some();
    let peak_row = 8 + source + text(STATUS_FAILED) + 5 + keys - text("max") + 4 * 9 + if allowables { 9 } else { 0 };
    let qs = engine.settings.percentiles.len() as u64;
    // The keys, n_winds, and per percentile its value, bound and bound_min_n.
    let design_row = keys + 8 + qs * 25;
    // The keys, window_start_s, window_end_s, n_winds, min, max, mean, std, the
    // percentiles, rank_error.
    let envelope_row = keys + 8 * (8 + qs);
    let p = outputs.len() as u64;
    // With allowables, `exceedance.parquet`: per output and overall, the keys, n_winds,
    // exceeding, four fractions and min_margin.
    let exceedance = if allowables { (p + 1) * (keys + 8 * 7) + file_overhead_bytes(engine) } else { 0 };
    // With window peaks, per wind and window: wind_index, window_start_s, window_end_s, and
    // per envelope output and extreme an f32 and a byte of nulls.
    let window_peaks = if engine.settings.window_peaks {
        let row = 24 + 10 * engine.settings.envelope_outputs.len() as u64;
        row.saturating_mul(engine.windows as u64).saturating_mul(engine.blocks.winds) + file_overhead_bytes(engine)
    } else {
        0
    };
    peak_row
        .saturating_mul(engine.blocks.winds)
        .saturating_mul(p)
        .saturating_add(design_row * 2 * p)
        .saturating_add(envelope_row.saturating_mul(engine.cells() as u64))
        .saturating_add(3 * file_overhead_bytes(engine))
        .saturating_add(exceedance)
        .saturating_add(window_peaks)
}

/// `peaks.parquet`: one row per wind and output.
pub fn write_peaks(path: &Path, engine: &Engine, result: &RunResult, prov: &Provenance) -> Result<()> {
    write_parquet_batches(path, result.outcomes.iter().map(|outcome| peak_columns(engine, outcome)), prov)
}

/// The rows of `peaks.parquet` for one block: per wind, one row per output.
fn peak_columns(engine: &Engine, outcome: &BlockOutcome) -> Result<Vec<Column>> {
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
    let peaks = outcome.peaks.wind_major(p)?;
    let peak = |w: usize, j: usize| &peaks[w * p + j];
    let value =
        |f: &dyn Fn(usize, usize) -> f64| -> Vec<Option<f64>> { rows().map(|(w, j)| ok(w).then(|| f(w, j))).collect() };
    let mut columns = vec![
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
        Column::f64_opt(column::MAX_TIME_S, "s", value(&|w, j| grid.time(peak(w, j).max_step as usize))),
        Column::f64_opt(column::MIN, UNIT_OF_ROW, value(&|w, j| peak(w, j).min)),
        Column::f64_opt(column::MIN_TIME_S, "s", value(&|w, j| grid.time(peak(w, j).min_step as usize))),
    ];
    if let Some(allowables) = &engine.setup.allowables {
        let margins = rows().map(|(w, j)| if ok(w) { allowables.margin(j, peak(w, j), grid) } else { None }).collect();
        columns.push(Column::f64_opt(column::MARGIN, MARGIN_UNIT, margins));
    }
    Ok(columns)
}

/// `window_peaks.parquet`: one row per wind and envelope window, in wind then window order,
/// with each envelope output's window maximum and minimum (f32, null for a failed wind) in
/// a column of its own ([`window_peak_name`]), whose field metadata carries its unit. Wide
/// rather than long: the keys of a long table (a row per wind and cell) would repeat for
/// every value and be larger than the values themselves. Written block by block, from
/// what the kernel gave, so its bytes do not depend on threads or scheduling.
pub fn write_window_peaks(path: &Path, engine: &Engine, result: &RunResult, prov: &Provenance) -> Result<()> {
    write_parquet_batches(path, result.outcomes.iter().map(|outcome| Ok(window_peak_columns(engine, outcome))), prov)
}

/// The rows of `window_peaks.parquet` for one block.
fn window_peak_columns(engine: &Engine, outcome: &BlockOutcome) -> Vec<Column> {
    let (grid, steps, windows) = (&engine.setup.grid, engine.settings.envelope_steps, engine.windows);
    let envelope_outputs = &engine.settings.envelope_outputs;
    let (cells, first, winds) = (engine.cells(), engine.blocks.range(outcome.block).start, outcome.sources.len());
    let rows = || (0..winds).flat_map(move |w| (0..windows).map(move |window| (w, window)));
    let mut columns = vec![
        Column::u64(column::WIND_INDEX, "", rows().map(|(w, _)| first + w as u64).collect()),
        Column::f64(column::WINDOW_START_S, "s", rows().map(|(_, window)| grid.time(window * steps)).collect()),
        Column::f64(
            column::WINDOW_END_S,
            "s",
            rows().map(|(_, window)| grid.time(((window + 1) * steps).min(grid.steps))).collect(),
        ),
    ];
    for (e, &j) in envelope_outputs.iter().enumerate() {
        let output = &engine.setup.model.outputs[j];
        for extreme in Extreme::BOTH {
            let values = rows()
                .map(|(w, window)| {
                    let v = outcome.window_peaks[w * cells + cell_index(window, e, envelope_outputs.len(), extreme)];
                    (!v.is_nan()).then_some(v)
                })
                .collect();
            let name = window_peak_name(&output.quantity, output.station_m, extreme);
            columns.push(Column::f32_opt(&name, &output.unit, values));
        }
    }
    columns
}

/// The exceedance of the allowables over a finished run's good winds, per output with an
/// allowable and overall, at the run's confidence; none without allowables.
pub fn exceedance(engine: &Engine, result: &RunResult) -> Result<Vec<Exceedance>> {
    let Some(allowables) = &engine.setup.allowables else { return Ok(Vec::new()) };
    let (p, grid) = (engine.setup.model.p(), &engine.setup.grid);
    let mut counts = ExceedanceCounts::new(p);
    // A failed wind's peaks are NaN.
    for outcome in &result.outcomes {
        for wind in outcome.peaks.wind_major(p)?.chunks_exact(p).filter(|w| !w[0].max.is_nan()) {
            counts.add_wind((0..p).map(|j| allowables.margin(j, &wind[j], grid)));
        }
    }
    Ok(counts.finish(&engine.setup.model.outputs, &allowables.has(), engine.settings.confidence))
}

/// `exceedance.parquet`: one row per output with an allowable, then the overall row.
pub fn write_exceedance(path: &Path, rows: &[Exceedance], prov: &Provenance) -> Result<()> {
    let f = |g: &dyn Fn(&Exceedance) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
    let columns = vec![
        Column::utf8_from(column::QUANTITY, rows.iter().map(|r| r.quantity.as_str())),
        Column::f64_opt(column::STATION_M, "m", rows.iter().map(|r| r.station_m).collect()),
        Column::utf8_from(column::UNIT, rows.iter().map(|r| r.unit.as_str())),
        Column::u64(column::N_WINDS, "", rows.iter().map(|r| r.winds).collect()),
        Column::u64(column::EXCEEDING, "", rows.iter().map(|r| r.exceeding).collect()),
        Column::f64(column::FRACTION, FRACTION_OF_WINDS, f(&|r| r.fraction)),
        Column::f64(column::FRACTION_LOWER, FRACTION_OF_WINDS, f(&|r| r.interval.0)),
        Column::f64(column::FRACTION_UPPER, FRACTION_OF_WINDS, f(&|r| r.interval.1)),
        Column::f64(column::FRACTION_UPPER_BOUND, FRACTION_OF_WINDS, f(&|r| r.upper_bound)),
        Column::f64(column::MIN_MARGIN, MARGIN_UNIT, f(&|r| r.min_margin)),
    ];
    write_parquet(path, columns, prov)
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
                let summary = result.envelope.summary(cell, n).ok_or_else(|| {
                    Error::Computation(format!(
                        "the mean and standard deviation of {} ({:?}) in window {w} exceed the \
                         fixed point their sums are kept in: a value there is some 10^10 times the \
                         pilot's spread; check the model's outputs",
                        engine.setup.model.outputs[j].quantity, extreme
                    ))
                })?;
                min.push(summary.min);
                max.push(summary.max);
                mean.push(summary.mean);
                std.push(summary.std);
                let (values, worst) = result.envelope.percentiles(cell, qs, n, [summary.min, summary.max]);
                for (percentile_column, v) in pct.iter_mut().zip(values) {
                    percentile_column.push(v);
                }
                rank_error.push(worst as f64 / n as f64);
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
