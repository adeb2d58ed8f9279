//! Reading a run directory: its provenance, the rows of its design loads and envelopes,
//! and every good wind's peaks, checked to be the files of one run.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::parquet::Table;
use crate::error::{Error, Result};
use crate::reduce::percentile_sorted;
use crate::schema::{
    DESIGN_LOADS_FILE, ENVELOPES_FILE, Extreme, PEAKS_FILE, STATUS_OK, WINDOW_PEAKS_FILE, column, percentile_name,
    window_peak_name,
};

/// An output of the vehicle: quantity and station (`None` for vehicle-level quantities).
/// The station is compared by its bits: both runs read it from a table, not computed.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(crate) struct Output {
    pub(crate) quantity: String,
    pub(crate) station_bits: Option<u64>,
}

impl Output {
    pub(crate) fn new(quantity: &str, station: Option<f64>) -> Output {
        Output { quantity: quantity.to_string(), station_bits: station.map(f64::to_bits) }
    }
    pub(crate) fn station(&self) -> Option<f64> {
        self.station_bits.map(f64::from_bits)
    }
    pub(crate) fn describe(&self) -> String {
        match self.station() {
            Some(s) => format!("{} at {s} m", self.quantity),
            None => self.quantity.clone(),
        }
    }
}

/// One row of `design_loads.parquet` or `envelopes.parquet`: which output and extreme,
/// and for envelopes which window.
#[derive(Debug, Clone)]
pub(crate) struct RowKey {
    pub(crate) output: Output,
    pub(crate) unit: String,
    pub(crate) extreme: Extreme,
    /// `None` for design loads (the peak over the whole flight).
    pub(crate) window: Option<(f64, f64)>,
}

impl RowKey {
    pub(crate) fn id(&self) -> (Output, Extreme, Option<(u64, u64)>) {
        (self.output.clone(), self.extreme, self.window.map(|(a, b)| (a.to_bits(), b.to_bits())))
    }
}

/// Per-wind peaks of one output, of the winds that did not fail.
#[derive(Default)]
struct Peaks {
    wind_index: Vec<u64>,
    max: Vec<f64>,
    min: Vec<f64>,
}

/// An envelope cell: its points of the quantile function and what it was counted from.
pub(super) struct EnvelopeCell {
    pub(super) key: RowKey,
    pub(super) n_winds: u64,
    pub(super) rank_error: f64,
    /// `(level, value)` ascending in level: `(0, min)`, the percentile columns, `(1, max)`.
    pub(super) points: Vec<(f64, f64)>,
}

/// One run directory, read.
pub(super) struct Run {
    dir: PathBuf,
    pub(super) version: String,
    /// `windload.seed`, as written; `None` in files that do not record it.
    pub(super) seed: Option<String>,
    /// The source label of each wind (`peaks.parquet`'s `source`), ascending in wind index:
    /// the identities of the ensemble's members, which pairing requires to be the same.
    pub(super) members: Vec<(u64, String)>,
    pub(super) percentiles: Vec<f64>,
    pub(super) confidence: f64,
    pub(super) winds: u64,
    pub(super) design_columns: Vec<String>,
    /// Rows of `design_loads.parquet`, with their percentile values.
    pub(super) design: Vec<(RowKey, Vec<f64>)>,
    peaks: HashMap<Output, Peaks>,
    pub(super) envelopes: Vec<EnvelopeCell>,
    /// With `window_peaks.parquet`: per envelope cell (in the order of `envelopes`), every
    /// wind's value in wind-index order, NaN for a failed wind.
    pub(super) window_peaks: Option<Vec<Vec<f32>>>,
}

pub(crate) fn parse_meta<T: std::str::FromStr>(table: &Table, key: &str) -> Result<T> {
    let text = table.meta(key)?;
    text.parse().map_err(|_| Error::in_file(&table.path, None, format!("`windload.{key}` = {text:?} is not a number")))
}

/// `windload.percentiles`, written as a Rust list such as `[0.5, 0.99865]`.
pub(crate) fn parse_percentiles(table: &Table) -> Result<Vec<f64>> {
    let text = table.meta("percentiles")?;
    let bad = || Error::in_file(&table.path, None, format!("`windload.percentiles` = {text:?} is not a list of fractions in (0, 1)"));
    let inner = text.trim().strip_prefix('[').and_then(|t| t.strip_suffix(']')).ok_or_else(bad)?;
    let levels: Vec<f64> = inner.split(',').map(|s| s.trim().parse::<f64>()).collect::<std::result::Result<_, _>>().map_err(|_| bad())?;
    if levels.is_empty() || levels.iter().any(|&q| !(q > 0.0 && q < 1.0)) {
        return Err(bad());
    }
    Ok(levels)
}

pub(crate) fn row_keys(table: &Table, with_window: bool) -> Result<Vec<RowKey>> {
    let quantity = table.required(column::QUANTITY, table.str(column::QUANTITY)?)?;
    let unit = table.required(column::UNIT, table.str(column::UNIT)?)?;
    let extreme = table.required(column::EXTREME, table.str(column::EXTREME)?)?;
    let station = table.f64(column::STATION_M)?;
    let windows = if with_window {
        let start = table.required(column::WINDOW_START_S, table.f64(column::WINDOW_START_S)?)?;
        let end = table.required(column::WINDOW_END_S, table.f64(column::WINDOW_END_S)?)?;
        start.into_iter().zip(end).map(Some).collect()
    } else {
        vec![None; quantity.len()]
    };
    quantity
        .iter()
        .zip(&unit)
        .zip(&extreme)
        .zip(station)
        .zip(windows)
        .enumerate()
        .map(|(i, ((((q, u), x), s), window))| {
            let [max, min] = Extreme::BOTH.map(Extreme::name);
            let extreme = Extreme::parse(x).ok_or_else(|| {
                Error::in_file(&table.path, None, format!("row {i}: extreme {x:?} is neither {max:?} nor {min:?}"))
            })?;
            Ok(RowKey { output: Output::new(q, s), unit: u.to_string(), extreme, window })
        })
        .collect()
}

/// Every wind's value of each of `cells` from `window_peaks.parquet` (`table`), in
/// wind-index order. The file must hold one row per wind and window in that order (as
/// the run writes it) and agree with the cells' minimum, maximum and number of good winds,
/// so that it is known to be the run's.
fn read_window_peaks(table: &Table, cells: &[EnvelopeCell], winds: u64) -> Result<Vec<Vec<f32>>> {
    let bad = |what: String| Error::in_file(&table.path, None, what);
    let mut windows: Vec<u64> = Vec::new();
    for c in cells {
        let start = c.key.window.expect("an envelope cell has a window").0.to_bits();
        if !windows.contains(&start) {
            windows.push(start);
        }
    }
    let index = table.required(column::WIND_INDEX, table.u64(column::WIND_INDEX)?)?;
    let start = table.required(column::WINDOW_START_S, table.f64(column::WINDOW_START_S)?)?;
    let w = windows.len();
    if index.len() as u64 != winds * w as u64 {
        return Err(bad(format!("{} rows, not one per wind and window ({winds} × {w})", index.len())));
    }
    let out_of_order = (0..index.len()).find(|&r| index[r] != (r / w) as u64 || start[r].to_bits() != windows[r % w]);
    if let Some(r) = out_of_order {
        return Err(bad(format!(
            "row {r} (wind {}, window from {} s) is out of order: the rows must be per wind, then per window of envelopes.parquet",
            index[r], start[r]
        )));
    }
    let mut columns: HashMap<String, Vec<Option<f32>>> = HashMap::new();
    cells
        .iter()
        .map(|c| {
            let name = window_peak_name(&c.key.output.quantity, c.key.output.station(), c.key.extreme);
            if !columns.contains_key(&name) {
                let values = table.f32(&name)?;
                columns.insert(name.clone(), values);
            }
            let window = windows.iter().position(|&s| s == c.key.window.expect("a window").0.to_bits()).expect("listed");
            let values: Vec<f32> = columns[&name].iter().skip(window).step_by(w).map(|v| v.unwrap_or(f32::NAN)).collect();
            let good: Vec<f32> = values.iter().copied().filter(|v| !v.is_nan()).collect();
            let (min, max) = good.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
            let (cell_min, cell_max) = (c.points[0].1 as f32, c.points[c.points.len() - 1].1 as f32);
            if good.len() as u64 != c.n_winds || min != cell_min || max != cell_max {
                return Err(bad(format!(
                    "column `{name}` in the window from {} s has {} good winds from {min} to {max}, but envelopes.parquet has {} from {cell_min} to {cell_max}: the files are not from one run",
                    f64::from_bits(windows[window]),
                    good.len(),
                    c.n_winds
                )));
            }
            Ok(values)
        })
        .collect()
}

impl Run {
    pub(super) fn read(dir: &Path) -> Result<Run> {
        if !dir.is_dir() {
            return Err(Error::Input(format!("{}: no such run directory", dir.display())));
        }
        let design = Table::read(&dir.join(DESIGN_LOADS_FILE))?;
        let peaks = Table::read(&dir.join(PEAKS_FILE))?;
        let envelopes = Table::read(&dir.join(ENVELOPES_FILE))?;
        if design.meta("engine")? != "windload" {
            return Err(Error::in_file(&design.path, None, "`windload.engine` is not windload"));
        }
        let percentiles = parse_percentiles(&design)?;
        let names: Vec<String> = percentiles.iter().map(|&q| percentile_name(q)).collect();

        let keys = row_keys(&design, false)?;
        let values = names.iter().map(|n| design.required(n, design.f64(n)?)).collect::<Result<Vec<_>>>()?;
        let design_rows = keys.into_iter().enumerate().map(|(i, k)| (k, values.iter().map(|v| v[i]).collect())).collect();

        let mut by_output: HashMap<Output, Peaks> = HashMap::new();
        let index = peaks.required(column::WIND_INDEX, peaks.u64(column::WIND_INDEX)?)?;
        let status = peaks.required(column::STATUS, peaks.str(column::STATUS)?)?;
        let quantity = peaks.required(column::QUANTITY, peaks.str(column::QUANTITY)?)?;
        let source = peaks.required(column::SOURCE, peaks.str(column::SOURCE)?)?;
        let (station, max, min) = (peaks.f64(column::STATION_M)?, peaks.f64(column::MAX)?, peaks.f64(column::MIN)?);
        let mut members = std::collections::BTreeMap::new();
        for i in 0..index.len() {
            // A wind's rows are contiguous: its label is taken once.
            if i == 0 || index[i] != index[i - 1] {
                members.entry(index[i]).or_insert_with(|| source[i].to_string());
            }
            let (Some(hi), Some(lo)) = (max[i], min[i]) else { continue };
            if status[i] != STATUS_OK {
                continue;
            }
            let p = by_output.entry(Output::new(quantity[i], station[i])).or_default();
            p.wind_index.push(index[i]);
            p.max.push(hi);
            p.min.push(lo);
        }

        let env_keys = row_keys(&envelopes, true)?;
        let n_winds = envelopes.required(column::N_WINDS, envelopes.u64(column::N_WINDS)?)?;
        let rank_error = envelopes.required(column::RANK_ERROR, envelopes.f64(column::RANK_ERROR)?)?;
        let env_min = envelopes.required(column::MIN, envelopes.f64(column::MIN)?)?;
        let env_max = envelopes.required(column::MAX, envelopes.f64(column::MAX)?)?;
        let env_pct = names.iter().map(|n| envelopes.required(n, envelopes.f64(n)?)).collect::<Result<Vec<_>>>()?;
        let cells: Vec<EnvelopeCell> = env_keys
            .into_iter()
            .enumerate()
            .map(|(i, key)| {
                let mut points = vec![(0.0, env_min[i]), (1.0, env_max[i])];
                points.extend(percentiles.iter().zip(&env_pct).map(|(&q, v)| (key.extreme.level(q), v[i])));
                points.sort_by(|a, b| a.0.total_cmp(&b.0));
                EnvelopeCell { key, n_winds: n_winds[i], rank_error: rank_error[i], points }
            })
            .collect();

        let window_peaks_path = dir.join(WINDOW_PEAKS_FILE);
        let winds: u64 = parse_meta(&design, "winds")?;
        let window_peaks = if window_peaks_path.exists() {
            let table = Table::read(&window_peaks_path)?;
            if table.meta("config_sha256")? != design.meta("config_sha256")? || table.meta("seed").ok() != design.meta("seed").ok() {
                return Err(Error::in_file(
                    &table.path,
                    None,
                    format!("its config or seed is not that of {DESIGN_LOADS_FILE}: the files are not from one run"),
                ));
            }
            Some(read_window_peaks(&table, &cells, winds)?)
        } else {
            None
        };

        let run = Run {
            dir: dir.to_path_buf(),
            version: design.meta("engine_version")?.to_string(),
            seed: design.meta("seed").ok().map(str::to_string),
            members: members.into_iter().collect(),
            confidence: parse_meta(&design, "confidence")?,
            winds,
            percentiles,
            design_columns: design.columns.clone(),
            design: design_rows,
            peaks: by_output,
            envelopes: cells,
            window_peaks,
        };
        if !(run.confidence > 0.0 && run.confidence < 1.0) {
            return Err(Error::in_file(&design.path, None, format!("`windload.confidence` = {} is not in (0, 1)", run.confidence)));
        }
        run.check_design_against_peaks(&design.path)?;
        Ok(run)
    }

    /// `(wind_index, peak)` of `key`'s output and extreme, of the winds that did not fail.
    fn peaks_of(&self, key: &RowKey) -> Result<impl Iterator<Item = (u64, f64)> + '_> {
        let peaks = self.peaks.get(&key.output).ok_or_else(|| {
            Error::Input(format!("{}: no peaks for {}", self.dir.join(PEAKS_FILE).display(), key.output.describe()))
        })?;
        let values = match key.extreme {
            Extreme::Max => &peaks.max,
            Extreme::Min => &peaks.min,
        };
        Ok(peaks.wind_index.iter().copied().zip(values.iter().copied()))
    }

    /// The sorted peaks of `key`'s output and extreme, restricted to the winds `keep` admits.
    pub(super) fn sorted_peaks(&self, key: &RowKey, keep: impl Fn(u64) -> bool) -> Result<Vec<f64>> {
        let mut v: Vec<f64> = self.peaks_of(key)?.filter(|(i, _)| keep(*i)).map(|(_, v)| v).collect();
        v.sort_by(f64::total_cmp);
        Ok(v)
    }

    /// `key`'s peaks in this run and in `other`, of the winds good in both, paired by wind
    /// index (in this run's order).
    pub(super) fn paired_peaks(&self, other: &Run, key: &RowKey) -> Result<(Vec<f64>, Vec<f64>)> {
        let theirs: HashMap<u64, f64> = other.peaks_of(key)?.collect();
        Ok(self.peaks_of(key)?.filter_map(|(i, v)| theirs.get(&i).map(|&c| (v, c))).unzip())
    }

    /// The design loads must be the percentiles of the peaks beside them; otherwise the
    /// intervals computed from the peaks would not be about the values compared.
    fn check_design_against_peaks(&self, path: &Path) -> Result<()> {
        for (key, values) in &self.design {
            let sorted = self.sorted_peaks(key, |_| true)?;
            for (&q, &stored) in self.percentiles.iter().zip(values) {
                let recomputed = if sorted.is_empty() { f64::NAN } else { percentile_sorted(&sorted, key.extreme.level(q)) };
                let same = (recomputed.is_nan() && stored.is_nan()) || (recomputed - stored).abs() <= 1e-12 * stored.abs();
                if !same {
                    return Err(Error::in_file(
                        path,
                        None,
                        format!(
                            "{} of {} {} is {stored} but peaks.parquet gives {recomputed}: the files are not from one run",
                            percentile_name(q),
                            key.output.describe(),
                            key.extreme.name()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}
