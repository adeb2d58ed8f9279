//! `windload report`: a run's outputs as one self-contained HTML page to look at.
//!
//! The page is read from the run directory alone (`design_loads.parquet`,
//! `envelopes.parquet`, and `exceedance.parquet` when the run had allowables), so it can be
//! made long after the run, on another machine, from the files an analyst was sent. It
//! needs no network and no other file: the style is inline, the charts are inline SVG
//! ([`crate::plot`]), there is no script. See [`html`] for what it shows and why.
//!
//! `peaks.parquet` is not read: the page shows statistics the run already wrote, and the
//! peaks of a large run (100,000 winds × 154 outputs) would cost more to read than the rest
//! of the report together.

mod html;

use std::path::{Path, PathBuf};

use crate::check::load::{Output, RowKey, parse_meta, parse_percentiles, row_keys};
use crate::check::parquet::Table;
use crate::error::{Error, Result};
use crate::schema::{DESIGN_LOADS_FILE, ENVELOPES_FILE, EXCEEDANCE_FILE, bound_min_n_name, bound_name, column, percentile_name};

/// Default number of stations per quantity whose envelopes are drawn.
pub const DEFAULT_STATIONS: usize = 8;

/// One percentile of a design load: the estimate, its one-sided confidence bound (`None`
/// when the run had too few winds for one) and the winds a bound needs.
#[derive(Debug, Clone, PartialEq)]
struct Percentile {
    value: f64,
    bound: Option<f64>,
    bound_min_n: u64,
}

/// A row of `design_loads.parquet`.
#[derive(Debug, Clone)]
struct DesignRow {
    key: RowKey,
    n_winds: u64,
    /// In the order of the run's percentiles.
    percentiles: Vec<Percentile>,
}

/// A row of `envelopes.parquet`: one output, window and extreme.
#[derive(Debug, Clone)]
struct EnvelopeRow {
    key: RowKey,
    min: f64,
    max: f64,
    /// In the order of the run's percentiles.
    percentiles: Vec<f64>,
}

/// A row of `exceedance.parquet`.
#[derive(Debug, Clone)]
struct ExceedanceRow {
    output: Output,
    unit: String,
    n_winds: u64,
    exceeding: u64,
    fraction: f64,
    interval: (f64, f64),
    upper_bound: f64,
    min_margin: f64,
}

/// A run's outputs as the report shows them.
#[derive(Debug, Clone)]
pub struct RunOutputs {
    /// The run directory, as given.
    pub dir: PathBuf,
    /// `windload.KEY` of the design loads, sorted by key.
    provenance: Vec<(String, String)>,
    percentiles: Vec<f64>,
    confidence: f64,
    winds: u64,
    design: Vec<DesignRow>,
    envelopes: Vec<EnvelopeRow>,
    /// `None` for a run without allowables.
    exceedance: Option<Vec<ExceedanceRow>>,
}

/// Provenance keys that must agree between the files for them to be one run's.
const SAME_RUN_KEYS: [&str; 4] = ["config_sha256", "seed", "winds", "percentiles"];

impl RunOutputs {
    /// Read the run directory `dir`: its design loads and envelopes, and its exceedance
    /// when it has one; refused (as bad input) when a file is missing, not a windload
    /// output, or from another run than the design loads.
    pub fn read(dir: &Path) -> Result<RunOutputs> {
        if !dir.is_dir() {
            return Err(Error::Input(format!(
                "{}: no such run directory (give the --out directory of `windload run` or `windload merge`)",
                dir.display()
            )));
        }
        let design = Table::read(&dir.join(DESIGN_LOADS_FILE))?;
        if design.meta("engine")? != "windload" {
            return Err(Error::in_file(&design.path, None, "`windload.engine` is not windload"));
        }
        let envelopes = Table::read(&dir.join(ENVELOPES_FILE))?;
        let exceedance_path = dir.join(EXCEEDANCE_FILE);
        let exceedance = exceedance_path.exists().then(|| Table::read(&exceedance_path)).transpose()?;
        for other in std::iter::once(&envelopes).chain(&exceedance) {
            for key in SAME_RUN_KEYS {
                let (ours, theirs) = (design.meta(key)?, other.meta(key)?);
                if ours != theirs {
                    return Err(Error::Input(format!(
                        "{} and {} are not from one run: `windload.{key}` is {ours:?} in one and {theirs:?} in the \
                         other; report on a directory that one run or merge wrote",
                        design.path.display(),
                        other.path.display()
                    )));
                }
            }
        }
        let percentiles = parse_percentiles(&design)?;
        let outputs = RunOutputs {
            dir: dir.to_path_buf(),
            provenance: design.provenance().into_iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
            confidence: parse_meta(&design, "confidence")?,
            winds: parse_meta(&design, "winds")?,
            design: design_rows(&design, &percentiles)?,
            envelopes: envelope_rows(&envelopes, &percentiles)?,
            exceedance: exceedance.as_ref().map(exceedance_rows).transpose()?,
            percentiles,
        };
        Ok(outputs)
    }

    /// The value of provenance key `windload.KEY`, if the run recorded it.
    fn meta(&self, key: &str) -> Option<&str> {
        self.provenance.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
}

fn design_rows(table: &Table, percentiles: &[f64]) -> Result<Vec<DesignRow>> {
    let keys = row_keys(table, false)?;
    let n_winds = table.required(column::N_WINDS, table.u64(column::N_WINDS)?)?;
    let mut columns = Vec::new();
    for &q in percentiles {
        let (value, bound, need) = (percentile_name(q), bound_name(q), bound_min_n_name(q));
        columns.push((
            table.required(&value, table.f64(&value)?)?,
            table.f64(&bound)?,
            table.required(&need, table.u64(&need)?)?,
        ));
    }
    Ok(keys
        .into_iter()
        .enumerate()
        .map(|(i, key)| DesignRow {
            key,
            n_winds: n_winds[i],
            percentiles: columns
                .iter()
                .map(|(v, b, n)| Percentile { value: v[i], bound: b[i], bound_min_n: n[i] })
                .collect(),
        })
        .collect())
}

fn envelope_rows(table: &Table, percentiles: &[f64]) -> Result<Vec<EnvelopeRow>> {
    let keys = row_keys(table, true)?;
    let min = table.required(column::MIN, table.f64(column::MIN)?)?;
    let max = table.required(column::MAX, table.f64(column::MAX)?)?;
    let columns = percentiles
        .iter()
        .map(|&q| {
            let name = percentile_name(q);
            table.required(&name, table.f64(&name)?)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(keys
        .into_iter()
        .enumerate()
        .map(|(i, key)| EnvelopeRow { key, min: min[i], max: max[i], percentiles: columns.iter().map(|c| c[i]).collect() })
        .collect())
}

fn exceedance_rows(table: &Table) -> Result<Vec<ExceedanceRow>> {
    let quantity = table.required(column::QUANTITY, table.str(column::QUANTITY)?)?;
    let station = table.f64(column::STATION_M)?;
    let unit = table.required(column::UNIT, table.str(column::UNIT)?)?;
    let n_winds = table.required(column::N_WINDS, table.u64(column::N_WINDS)?)?;
    let exceeding = table.required(column::EXCEEDING, table.u64(column::EXCEEDING)?)?;
    let f = |name: &str| table.required(name, table.f64(name)?);
    let (fraction, lower, upper) = (f(column::FRACTION)?, f(column::FRACTION_LOWER)?, f(column::FRACTION_UPPER)?);
    let (upper_bound, min_margin) = (f(column::FRACTION_UPPER_BOUND)?, f(column::MIN_MARGIN)?);
    Ok((0..quantity.len())
        .map(|i| ExceedanceRow {
            output: Output::new(quantity[i], station[i]),
            unit: unit[i].to_string(),
            n_winds: n_winds[i],
            exceeding: exceeding[i],
            fraction: fraction[i],
            interval: (lower[i], upper[i]),
            upper_bound: upper_bound[i],
            min_margin: min_margin[i],
        })
        .collect())
}

/// What [`write_report`] wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Written {
    /// The page's size.
    pub bytes: u64,
    /// Rows of the design-load table (outputs × extremes).
    pub design_rows: usize,
    /// Charts on the page.
    pub charts: usize,
    /// Envelope outputs drawn, and in the run.
    pub envelopes_drawn: usize,
    pub envelope_outputs: usize,
}

/// Read the run in `dir` and write its report to `out`, drawing the envelopes of at most
/// `stations` stations per quantity (the most loaded; every vehicle-level output is drawn).
pub fn write_report(dir: &Path, out: &Path, stations: usize) -> Result<Written> {
    if out.is_dir() {
        return Err(Error::Input(format!("--out {} is a directory: name the HTML file to write", out.display())));
    }
    let run = RunOutputs::read(dir)?;
    let page = html::page(&run, stations);
    crate::io::write_atomic(out, page.html.as_bytes())?;
    Ok(Written {
        bytes: page.html.len() as u64,
        design_rows: run.design.len(),
        charts: page.charts,
        envelopes_drawn: page.envelopes_drawn,
        envelope_outputs: page.envelope_outputs,
    })
}
