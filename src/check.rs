//! `windload check`: is a change in the loads real, or Monte Carlo noise?
//!
//! # Comparing two runs (`--baseline DIR --candidate DIR`)
//!
//! Every percentile of every design load (`design_loads.parquet`) and of every envelope cell
//! (`envelopes.parquet`) is compared. A difference is **changed** only when both hold:
//!
//! * it is beyond the noise: the two runs' two-sided confidence intervals of the statistic,
//!   each at its own run's `windload.confidence` γ corrected for the number of statistics
//!   (see *Multiplicity*), do not overlap;
//! * it is beyond the tolerance: `|candidate − baseline| > rtol·|baseline|`.
//!
//! A difference beyond the noise but within the tolerance is `within_tolerance`; one whose
//! intervals overlap is `within_noise`. Each row carries its **separation**, the gap between
//! the values over the interval half-widths facing each other,
//! `(c − b) / ((b_upper − b) + (c − c_lower))` when `c ≥ b` (mirrored otherwise): it exceeds
//! 1 exactly when the intervals are disjoint, and the report is sorted by it.
//!
//! **Design loads** are recomputed from `peaks.parquet`, which holds every wind's peak, so
//! their intervals are exact and distribution-free: the sorted peaks of the winds that did
//! not fail, the percentile by [`percentile_sorted`] (and checked against the value in
//! `design_loads.parquet`, so that the files are known to come from one run), and the
//! interval `[X_(lo), X_(hi)]` of [`interval_indices`], each side a one-sided bound at
//! `(1 + γ)/2`. For a `min` row percentile q is the lower tail, level 1 − q, as in the run.
//! A side that N winds cannot bound (too few winds for that tail) is open, which makes the
//! row `within_noise` on that side.
//!
//! **Envelopes** keep no per-wind values, only each cell's `min`, percentiles and `max`.
//! The interval is found in ranks the same way — the order-statistic indices `lo`, `hi` at
//! the cell's `n_winds`, as levels `lo/(N − 1)` and `hi/(N − 1)` (numpy's linear convention),
//! widened by the cell's `rank_error` when the run counted the envelope by sketch — and
//! mapped to values with the cell's own points of its quantile function
//! `(0, min), (q_k, p_k), (1, max)`: each side's width in level times the **steeper** of
//! the two chords adjacent to the percentile. Plain interpolation through the points is
//! not conservative: where the quantile function is convex (the upper tail of maxima) the
//! chord toward the centre is flatter than the function next to the percentile, and two
//! seeds of one config were judged different by 11 % at P90. For a quantile function
//! that is convex or concave around the percentile the steeper chord bounds its slope on
//! both sides, so the interval is conservative; where it has an inflection it is an
//! approximation. The envelope verdicts are therefore a screen; the design loads carry the
//! exact test. `min`, `max`, `mean` and `std` are not compared.
//!
//! **Multiplicity.** Under no change, two independent γ = 0.9 intervals of a roughly
//! normal estimate are disjoint with probability about 2 %, per statistic. A comparison
//! covers thousands of statistics (190 design-load percentiles and 42,000 envelope
//! percentiles for the default config), so at the run's γ itself noise alone is called a
//! change somewhere nearly every time: two seeds of one config at 2000 winds differed by
//! 12 % in sixteen P90 envelope cells, beyond their intervals and `--rtol`. The intervals
//! are therefore Bonferroni-corrected within each file: with `m` statistics compared in
//! it, each interval is at confidence `1 − (1 − γ)/m`, so a false change anywhere in the
//! file has probability below about `1 − γ`. The price: a tail that the run cannot bound at
//! that confidence (P99.865 from a few thousand winds) stays open, and only a change in
//! the percentiles the run resolves is detected. The confidences used are in the report.
//!
//! **Comparability.** Two runs are compared only when they share the engine's major
//! version (for 0.x versions, the minor too, as semver has it), the percentiles, the
//! quantities and their units, the stations of each quantity, the columns of
//! `design_loads.parquet`, and the envelope cells (quantities, stations, time windows).
//! Otherwise the check stops with one message naming the first difference (exit 2). The
//! configs and seeds may differ: that is what is being checked.
//!
//! # Convergence of one run (`--convergence DIR`)
//!
//! The winds are split in two halves, A and B, by a hash of `wind_index` (the top bit of
//! its SplitMix64 mix, [`half_of`]). The obvious splits are biased: sources are contiguous
//! ranges of indices, so first versus second half puts different sources in each half; and
//! sources cycle through their members, so even versus odd does too — the design sweep's
//! member `j` has direction `j % n_directions`, and with the four default directions the
//! even indices get every head wind and the odd ones every tail wind, which are the
//! ensemble's largest loads of opposite sign. A hash is deterministic and unrelated to any
//! such period. The design-load percentiles of each half are recomputed with their
//! order-statistic intervals, and the halves agree when every pair of intervals overlaps.
//! Unlike a comparison there is no tolerance to absorb the few pairs that noise alone puts
//! beyond their intervals (about 2 % each at γ = 0.9), so the halves' intervals are
//! Bonferroni-corrected over the `m` statistics reported: each is at confidence
//! `1 − (1 − γ)/m`, and a disagreement anywhere has probability below about `1 − γ` when the
//! halves come from one distribution. The price is that a tail the half cannot bound at that
//! confidence stays open and cannot disagree; the report shows each half's interval.
//!
//! The winds needed for a relative precision ε are an **estimate**: the interval's
//! half-width in ranks is about `z·√(q(1 − q)N)`, so in value it is about
//! `z·√(q(1 − q)/N)·ξ'(q)`, shrinking as `1/√N` while the quantile density `ξ'(q)` stays
//! what it is. With `h` the half-width of the full run's interval,
//! `N_needed ≈ N·(h / (ε·|value|))²`. It is an extrapolation from the run's own tail (and
//! for a tail the run barely reaches, from a few order statistics); it is `null` where the
//! run's interval is open or the value is zero.

use std::collections::{BTreeSet, HashMap};
use std::fmt::Write as _;
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::{Array, Float64Array, RecordBatch, StringArray, UInt64Array};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::reduce::{interval_indices, percentile_sorted};
use crate::schema::percentile_name;

/// A Parquet file read whole: schema metadata, column names and record batches.
struct Table {
    path: PathBuf,
    metadata: arrow_schema::Metadata,
    columns: Vec<String>,
    batches: Vec<RecordBatch>,
}

impl Table {
    fn read(path: &Path) -> Result<Table> {
        let file = File::open(path).map_err(|e| Error::Input(format!("cannot read {}: {e}", path.display())))?;
        let unreadable = |e: parquet::errors::ParquetError| Error::in_file(path, None, format!("not a readable Parquet file: {e}"));
        let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(unreadable)?;
        let schema = builder.schema().clone();
        let batches = builder
            .build()
            .map_err(unreadable)?
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|e| Error::in_file(path, None, format!("cannot decode: {e}")))?;
        Ok(Table {
            path: path.to_path_buf(),
            metadata: schema.metadata().clone(),
            columns: schema.fields().iter().map(|f| f.name().clone()).collect(),
            batches,
        })
    }

    /// Provenance value `windload.KEY`.
    fn meta(&self, key: &str) -> Result<&str> {
        self.metadata
            .get(&format!("windload.{key}"))
            .map(String::as_str)
            .ok_or_else(|| Error::in_file(&self.path, None, format!("no `windload.{key}` in the schema metadata: not a windload run output")))
    }

    fn arrays<'a, T: Array + 'static>(&'a self, name: &str, kind: &str) -> Result<Vec<&'a T>> {
        self.batches
            .iter()
            .map(|b| {
                let column = b
                    .column_by_name(name)
                    .ok_or_else(|| Error::in_file(&self.path, None, format!("no column `{name}`")))?;
                column
                    .as_any()
                    .downcast_ref::<T>()
                    .ok_or_else(|| Error::in_file(&self.path, None, format!("column `{name}` is {}, not {kind}", column.data_type())))
            })
            .collect()
    }

    fn f64(&self, name: &str) -> Result<Vec<Option<f64>>> {
        Ok(self.arrays::<Float64Array>(name, "float64")?.into_iter().flat_map(|a| a.iter()).collect())
    }

    fn u64(&self, name: &str) -> Result<Vec<Option<u64>>> {
        Ok(self.arrays::<UInt64Array>(name, "uint64")?.into_iter().flat_map(|a| a.iter()).collect())
    }

    fn str(&self, name: &str) -> Result<Vec<Option<&str>>> {
        Ok(self.arrays::<StringArray>(name, "utf8")?.into_iter().flat_map(|a| a.iter()).collect())
    }

    /// A column that must have no nulls, for the keys of a row.
    fn required<T>(&self, name: &str, values: Vec<Option<T>>) -> Result<Vec<T>> {
        values
            .into_iter()
            .enumerate()
            .map(|(i, v)| v.ok_or_else(|| Error::in_file(&self.path, None, format!("column `{name}` is null in row {i}"))))
            .collect()
    }
}

/// An output of the vehicle: quantity and station (`None` for vehicle-level quantities).
/// The station is compared by its bits: both runs read it from a table, not computed.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
struct Output {
    quantity: String,
    station_bits: Option<u64>,
}

impl Output {
    fn new(quantity: &str, station: Option<f64>) -> Output {
        Output { quantity: quantity.to_string(), station_bits: station.map(f64::to_bits) }
    }
    fn station(&self) -> Option<f64> {
        self.station_bits.map(f64::from_bits)
    }
    fn describe(&self) -> String {
        match self.station() {
            Some(s) => format!("{} at {s} m", self.quantity),
            None => self.quantity.clone(),
        }
    }
}

/// One row of `design_loads.parquet` or `envelopes.parquet`: which output and extreme,
/// and for envelopes which window.
#[derive(Debug, Clone)]
struct RowKey {
    output: Output,
    unit: String,
    extreme: String,
    /// `None` for design loads (the peak over the whole flight).
    window: Option<(f64, f64)>,
}

impl RowKey {
    fn id(&self) -> (Output, String, Option<(u64, u64)>) {
        (self.output.clone(), self.extreme.clone(), self.window.map(|(a, b)| (a.to_bits(), b.to_bits())))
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
struct EnvelopeCell {
    key: RowKey,
    n_winds: u64,
    rank_error: f64,
    /// `(level, value)` ascending in level: `(0, min)`, the percentile columns, `(1, max)`.
    points: Vec<(f64, f64)>,
}

/// One run directory, read.
struct Run {
    dir: PathBuf,
    version: String,
    percentiles: Vec<f64>,
    confidence: f64,
    winds: u64,
    design_columns: Vec<String>,
    /// Rows of `design_loads.parquet`, with their percentile values.
    design: Vec<(RowKey, Vec<f64>)>,
    peaks: HashMap<Output, Peaks>,
    envelopes: Vec<EnvelopeCell>,
}

fn parse_meta<T: std::str::FromStr>(table: &Table, key: &str) -> Result<T> {
    let text = table.meta(key)?;
    text.parse().map_err(|_| Error::in_file(&table.path, None, format!("`windload.{key}` = {text:?} is not a number")))
}

/// `windload.percentiles`, written as a Rust list such as `[0.5, 0.99865]`.
fn parse_percentiles(table: &Table) -> Result<Vec<f64>> {
    let text = table.meta("percentiles")?;
    let bad = || Error::in_file(&table.path, None, format!("`windload.percentiles` = {text:?} is not a list of fractions in (0, 1)"));
    let inner = text.trim().strip_prefix('[').and_then(|t| t.strip_suffix(']')).ok_or_else(bad)?;
    let levels: Vec<f64> = inner.split(',').map(|s| s.trim().parse::<f64>()).collect::<std::result::Result<_, _>>().map_err(|_| bad())?;
    if levels.is_empty() || levels.iter().any(|&q| !(q > 0.0 && q < 1.0)) {
        return Err(bad());
    }
    Ok(levels)
}

/// The level of percentile `q` on an extreme's own tail: `q` for `max`, `1 − q` for `min`.
fn level(extreme: &str, q: f64) -> f64 {
    if extreme == "min" { 1.0 - q } else { q }
}

fn row_keys(table: &Table, with_window: bool) -> Result<Vec<RowKey>> {
    let quantity = table.required("quantity", table.str("quantity")?)?;
    let unit = table.required("unit", table.str("unit")?)?;
    let extreme = table.required("extreme", table.str("extreme")?)?;
    let station = table.f64("station_m")?;
    let windows = if with_window {
        let start = table.required("window_start_s", table.f64("window_start_s")?)?;
        let end = table.required("window_end_s", table.f64("window_end_s")?)?;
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
            if *x != "max" && *x != "min" {
                return Err(Error::in_file(&table.path, None, format!("row {i}: extreme {x:?} is neither \"max\" nor \"min\"")));
            }
            Ok(RowKey { output: Output::new(q, s), unit: u.to_string(), extreme: x.to_string(), window })
        })
        .collect()
}

impl Run {
    fn read(dir: &Path) -> Result<Run> {
        if !dir.is_dir() {
            return Err(Error::Input(format!("{}: no such run directory", dir.display())));
        }
        let design = Table::read(&dir.join("design_loads.parquet"))?;
        let peaks = Table::read(&dir.join("peaks.parquet"))?;
        let envelopes = Table::read(&dir.join("envelopes.parquet"))?;
        if design.meta("engine")? != "windload" {
            return Err(Error::in_file(&design.path, None, "`windload.engine` is not windload"));
        }
        let percentiles = parse_percentiles(&design)?;
        let names: Vec<String> = percentiles.iter().map(|&q| percentile_name(q)).collect();

        let keys = row_keys(&design, false)?;
        let values = names.iter().map(|n| design.required(n, design.f64(n)?)).collect::<Result<Vec<_>>>()?;
        let design_rows = keys.into_iter().enumerate().map(|(i, k)| (k, values.iter().map(|v| v[i]).collect())).collect();

        let mut by_output: HashMap<Output, Peaks> = HashMap::new();
        let (index, status) = (peaks.required("wind_index", peaks.u64("wind_index")?)?, peaks.required("status", peaks.str("status")?)?);
        let quantity = peaks.required("quantity", peaks.str("quantity")?)?;
        let (station, max, min) = (peaks.f64("station_m")?, peaks.f64("max")?, peaks.f64("min")?);
        for i in 0..index.len() {
            let (Some(hi), Some(lo)) = (max[i], min[i]) else { continue };
            if status[i] != "ok" {
                continue;
            }
            let p = by_output.entry(Output::new(quantity[i], station[i])).or_default();
            p.wind_index.push(index[i]);
            p.max.push(hi);
            p.min.push(lo);
        }

        let env_keys = row_keys(&envelopes, true)?;
        let n_winds = envelopes.required("n_winds", envelopes.u64("n_winds")?)?;
        let rank_error = envelopes.required("rank_error", envelopes.f64("rank_error")?)?;
        let (env_min, env_max) =
            (envelopes.required("min", envelopes.f64("min")?)?, envelopes.required("max", envelopes.f64("max")?)?);
        let env_pct = names.iter().map(|n| envelopes.required(n, envelopes.f64(n)?)).collect::<Result<Vec<_>>>()?;
        let cells = env_keys
            .into_iter()
            .enumerate()
            .map(|(i, key)| {
                let mut points = vec![(0.0, env_min[i]), (1.0, env_max[i])];
                points.extend(percentiles.iter().zip(&env_pct).map(|(&q, v)| (level(&key.extreme, q), v[i])));
                points.sort_by(|a, b| a.0.total_cmp(&b.0));
                EnvelopeCell { key, n_winds: n_winds[i], rank_error: rank_error[i], points }
            })
            .collect();

        let run = Run {
            dir: dir.to_path_buf(),
            version: design.meta("engine_version")?.to_string(),
            confidence: parse_meta(&design, "confidence")?,
            winds: parse_meta(&design, "winds")?,
            percentiles,
            design_columns: design.columns.clone(),
            design: design_rows,
            peaks: by_output,
            envelopes: cells,
        };
        if !(run.confidence > 0.0 && run.confidence < 1.0) {
            return Err(Error::in_file(&design.path, None, format!("`windload.confidence` = {} is not in (0, 1)", run.confidence)));
        }
        run.check_design_against_peaks(&design.path)?;
        Ok(run)
    }

    /// The sorted peaks of `key`'s output and extreme, restricted to the winds `keep` admits.
    fn sorted_peaks(&self, key: &RowKey, keep: impl Fn(u64) -> bool) -> Result<Vec<f64>> {
        let peaks = self.peaks.get(&key.output).ok_or_else(|| {
            Error::Input(format!("{}: no peaks for {}", self.dir.join("peaks.parquet").display(), key.output.describe()))
        })?;
        let values = if key.extreme == "max" { &peaks.max } else { &peaks.min };
        let mut v: Vec<f64> = values.iter().zip(&peaks.wind_index).filter(|(_, i)| keep(**i)).map(|(v, _)| *v).collect();
        v.sort_by(f64::total_cmp);
        Ok(v)
    }

    /// The design loads must be the percentiles of the peaks beside them; otherwise the
    /// intervals computed from the peaks would not be about the values compared.
    fn check_design_against_peaks(&self, path: &Path) -> Result<()> {
        for (key, values) in &self.design {
            let sorted = self.sorted_peaks(key, |_| true)?;
            for (&q, &stored) in self.percentiles.iter().zip(values) {
                let recomputed = if sorted.is_empty() { f64::NAN } else { percentile_sorted(&sorted, level(&key.extreme, q)) };
                let same = (recomputed.is_nan() && stored.is_nan()) || (recomputed - stored).abs() <= 1e-12 * stored.abs();
                if !same {
                    return Err(Error::in_file(
                        path,
                        None,
                        format!(
                            "{} of {} {} is {stored} but peaks.parquet gives {recomputed}: the files are not from one run",
                            percentile_name(q),
                            key.output.describe(),
                            key.extreme
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// [`interval_indices`] remembered by (N, level, confidence): a comparison asks for a few
/// distinct ones tens of thousands of times, and each costs a sum of about `N·level`
/// binomial terms.
#[derive(Default)]
struct Intervals(HashMap<(usize, u64, u64), (Option<usize>, Option<usize>)>);

impl Intervals {
    fn get(&mut self, n: usize, level: f64, confidence: f64) -> (Option<usize>, Option<usize>) {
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
    fn order_statistics(sorted: &[f64], level: f64, confidence: f64, cache: &mut Intervals) -> Estimate {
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
    fn envelope(cell: &EnvelopeCell, level: f64, value: f64, confidence: f64, cache: &mut Intervals) -> Estimate {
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

    /// Half-width of the interval, the mean of the two sides.
    fn half_width(&self) -> f64 {
        0.5 * (self.upper - self.lower)
    }
}

/// Value at `level` of the piecewise-linear curve through `points` (ascending levels from 0 to 1).
fn interpolate(points: &[(f64, f64)], level: f64) -> f64 {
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
fn separation(a: &Estimate, b: &Estimate) -> f64 {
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

/// What a compared statistic is judged to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Beyond the noise and beyond the tolerance.
    Changed,
    /// Beyond the noise, within the tolerance.
    WithinTolerance,
    /// The intervals overlap.
    WithinNoise,
}

impl Verdict {
    fn name(self) -> &'static str {
        match self {
            Verdict::Changed => "changed",
            Verdict::WithinTolerance => "within_tolerance",
            Verdict::WithinNoise => "within_noise",
        }
    }
}

/// One statistic of one output compared between the runs.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    /// `design_loads` or `envelopes`.
    pub file: &'static str,
    /// Quantity.
    pub quantity: String,
    /// Station, m (`null` for vehicle-level quantities).
    pub station_m: Option<f64>,
    /// Unit.
    pub unit: String,
    /// `max` or `min`.
    pub extreme: String,
    /// Envelope window start, s (`null` for design loads: the peak over the flight).
    pub window_start_s: Option<f64>,
    /// Envelope window end, s.
    pub window_end_s: Option<f64>,
    /// Percentile column, e.g. `p99_865`.
    pub statistic: String,
    /// Baseline value and interval.
    pub baseline: Estimate,
    /// Candidate value and interval.
    pub candidate: Estimate,
    /// candidate / baseline.
    pub ratio: f64,
    /// |candidate − baseline| / |baseline|.
    pub relative_difference: f64,
    /// See [`separation`]: above 1 when the intervals are disjoint.
    pub separation: f64,
    /// The judgement.
    pub verdict: Verdict,
}

/// Counts of the verdicts.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Counts {
    /// Statistics compared.
    pub compared: usize,
    /// Judged changed.
    pub changed: usize,
    /// Beyond the noise, within the tolerance.
    pub within_tolerance: usize,
    /// Within the noise.
    pub within_noise: usize,
}

/// Per-interval confidences, `[baseline, candidate]`, of each file's statistics.
#[derive(Debug, Clone, Serialize)]
pub struct Confidences {
    /// Of the design loads.
    pub design_loads: [f64; 2],
    /// Of the envelope percentiles.
    pub envelopes: [f64; 2],
}

/// Confidence `gamma` Bonferroni-corrected for a family of `m` statistics.
fn corrected(gamma: f64, m: usize) -> f64 {
    1.0 - (1.0 - gamma) / m.max(1) as f64
}

/// The result of comparing two runs.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Baseline directory.
    pub baseline: PathBuf,
    /// Candidate directory.
    pub candidate: PathBuf,
    /// Relative tolerance.
    pub rtol: f64,
    /// Winds of each run (`windload.winds`).
    pub baseline_winds: u64,
    /// Winds of the candidate.
    pub candidate_winds: u64,
    /// Confidence of the baseline's intervals.
    pub baseline_confidence: f64,
    /// Confidence of the candidate's intervals.
    pub candidate_confidence: f64,
    /// The Bonferroni-corrected confidence of each interval, per file.
    pub interval_confidence: Confidences,
    /// `stable` or `changed`.
    pub verdict: &'static str,
    /// Verdict counts over all statistics.
    pub counts: Counts,
    /// Verdict counts of the design loads alone.
    pub design_load_counts: Counts,
    /// The most significant differences, by separation, most first.
    pub rows: Vec<Difference>,
}

/// The engine's major version: the first number, and the second too for 0.x (semver).
fn major(version: &str) -> String {
    let mut parts = version.split('.');
    match (parts.next(), parts.next()) {
        (Some("0"), Some(minor)) => format!("0.{minor}"),
        (Some(m), _) => m.to_string(),
        _ => version.to_string(),
    }
}

/// "A, B only in the baseline; C only in the candidate", leaving out an empty side.
fn only_in(baseline: &BTreeSet<String>, candidate: &BTreeSet<String>) -> String {
    let side = |items: &BTreeSet<String>, run: &str| {
        (!items.is_empty()).then(|| format!("{} only in the {run}", items.iter().cloned().collect::<Vec<_>>().join(", ")))
    };
    [side(baseline, "baseline"), side(candidate, "candidate")].into_iter().flatten().collect::<Vec<_>>().join("; ")
}

/// The first reason the runs cannot be compared, if any.
fn incompatibility(base: &Run, cand: &Run) -> Option<String> {
    if major(&base.version) != major(&cand.version) {
        return Some(format!("engine versions {} and {} differ in the major version", base.version, cand.version));
    }
    if base.percentiles != cand.percentiles {
        return Some(format!("percentiles differ: {:?} and {:?}", base.percentiles, cand.percentiles));
    }
    let units = |r: &Run| r.design.iter().map(|(k, _)| (k.output.quantity.clone(), k.unit.clone())).collect::<BTreeSet<_>>();
    let (bu, cu) = (units(base), units(cand));
    let quantities = |s: &BTreeSet<(String, String)>| s.iter().map(|(q, _)| q.clone()).collect::<BTreeSet<_>>();
    let (bq, cq) = (quantities(&bu), quantities(&cu));
    if bq != cq {
        let only = |a: &BTreeSet<String>, b: &BTreeSet<String>| a.difference(b).cloned().collect::<BTreeSet<_>>();
        return Some(format!("quantities differ: {}", only_in(&only(&bq, &cq), &only(&cq, &bq))));
    }
    if let Some((q, u)) = bu.difference(&cu).next() {
        let other = cu.iter().find(|(c, _)| c == q).map_or("?", |(_, u)| u.as_str());
        return Some(format!("the unit of {q} differs: {u} and {other}"));
    }
    let stations = |r: &Run, q: &str| {
        r.design.iter().filter(|(k, _)| k.output.quantity == q).filter_map(|(k, _)| k.output.station_bits).collect::<BTreeSet<_>>()
    };
    for q in &bq {
        let (bs, cs) = (stations(base, q), stations(cand, q));
        if bs != cs {
            let show = |a: &BTreeSet<u64>, b: &BTreeSet<u64>| {
                a.difference(b).map(|s| format!("{} m", f64::from_bits(*s))).collect::<BTreeSet<_>>()
            };
            return Some(format!("stations of {q} differ: {}", only_in(&show(&bs, &cs), &show(&cs, &bs))));
        }
    }
    if base.design_columns != cand.design_columns {
        return Some(format!(
            "design_loads.parquet columns differ: [{}] and [{}]",
            base.design_columns.join(", "),
            cand.design_columns.join(", ")
        ));
    }
    let cells = |r: &Run| r.envelopes.iter().map(|c| c.key.id()).collect::<BTreeSet<_>>();
    let (be, ce) = (cells(base), cells(cand));
    if be != ce {
        let describe = |id: &(Output, String, Option<(u64, u64)>)| {
            let (a, b) = id.2.map_or((f64::NAN, f64::NAN), |(a, b)| (f64::from_bits(a), f64::from_bits(b)));
            format!("{} {} {a}-{b} s", id.0.describe(), id.1)
        };
        let example = be.symmetric_difference(&ce).next().map(describe).unwrap_or_default();
        return Some(format!(
            "envelope cells differ ({} and {} cells; e.g. {example} is in one only): the envelope quantities, stations or windows changed",
            be.len(),
            ce.len()
        ));
    }
    None
}

/// A [`Difference`] from the two estimates.
fn judge(file: &'static str, key: &RowKey, statistic: String, b: Estimate, c: Estimate, rtol: f64) -> Difference {
    let separation = separation(&b, &c);
    let relative_difference = if b.value == c.value { 0.0 } else { (c.value - b.value).abs() / b.value.abs() };
    let verdict = if separation <= 1.0 {
        Verdict::WithinNoise
    } else if relative_difference > rtol {
        Verdict::Changed
    } else {
        Verdict::WithinTolerance
    };
    Difference {
        file,
        quantity: key.output.quantity.clone(),
        station_m: key.output.station(),
        unit: key.unit.clone(),
        extreme: key.extreme.clone(),
        window_start_s: key.window.map(|w| w.0),
        window_end_s: key.window.map(|w| w.1),
        statistic,
        baseline: b,
        candidate: c,
        ratio: c.value / b.value,
        relative_difference,
        separation,
        verdict,
    }
}

fn count(rows: &[Difference]) -> Counts {
    let mut c = Counts { compared: rows.len(), ..Counts::default() };
    for r in rows {
        match r.verdict {
            Verdict::Changed => c.changed += 1,
            Verdict::WithinTolerance => c.within_tolerance += 1,
            Verdict::WithinNoise => c.within_noise += 1,
        }
    }
    c
}

/// Compare the design loads and envelopes of two run directories; `top` rows are kept.
///
/// # Errors
/// [`Error::Input`] when a file is missing or unreadable, or the runs are not comparable.
pub fn compare(baseline: &Path, candidate: &Path, rtol: f64, top: usize) -> Result<Comparison> {
    if !(rtol >= 0.0 && rtol.is_finite()) {
        return Err(Error::Input(format!("--rtol {rtol}: a relative tolerance must be zero or positive")));
    }
    let base = Run::read(baseline)?;
    let cand = Run::read(candidate)?;
    if let Some(reason) = incompatibility(&base, &cand) {
        return Err(Error::Input(format!(
            "{} and {} are not comparable: {reason}",
            baseline.display(),
            candidate.display()
        )));
    }
    let names: Vec<String> = base.percentiles.iter().map(|&q| percentile_name(q)).collect();
    let mut rows = Vec::new();
    let mut cache = Intervals::default();
    let design_family = base.design.len() * names.len();
    let envelope_family = base.envelopes.len() * names.len();
    let (bd, cd) = (corrected(base.confidence, design_family), corrected(cand.confidence, design_family));
    let (be, ce) = (corrected(base.confidence, envelope_family), corrected(cand.confidence, envelope_family));
    let cand_design: HashMap<_, _> = cand.design.iter().map(|(k, _)| (k.id(), k)).collect();
    for (key, _) in &base.design {
        let ckey = cand_design[&key.id()];
        let (bs, cs) = (base.sorted_peaks(key, |_| true)?, cand.sorted_peaks(ckey, |_| true)?);
        for (&q, name) in base.percentiles.iter().zip(&names) {
            let l = level(&key.extreme, q);
            let b = Estimate::order_statistics(&bs, l, bd, &mut cache);
            let c = Estimate::order_statistics(&cs, l, cd, &mut cache);
            rows.push(judge("design_loads", key, name.clone(), b, c, rtol));
        }
    }
    let design_load_counts = count(&rows);
    let cand_cells: HashMap<_, _> = cand.envelopes.iter().map(|c| (c.key.id(), c)).collect();
    for bc in &base.envelopes {
        let cc = cand_cells[&bc.key.id()];
        for (&q, name) in base.percentiles.iter().zip(&names) {
            let l = level(&bc.key.extreme, q);
            let value = |cell: &EnvelopeCell| interpolate(&cell.points, l);
            let b = Estimate::envelope(bc, l, value(bc), be, &mut cache);
            let c = Estimate::envelope(cc, l, value(cc), ce, &mut cache);
            rows.push(judge("envelopes", &bc.key, name.clone(), b, c, rtol));
        }
    }
    let counts = count(&rows);
    // Changed first, then by separation; ties (open intervals) by the relative difference.
    rows.sort_by(|a, b| {
        (b.verdict == Verdict::Changed)
            .cmp(&(a.verdict == Verdict::Changed))
            .then(b.separation.total_cmp(&a.separation))
            .then(b.relative_difference.total_cmp(&a.relative_difference))
    });
    rows.truncate(top);
    Ok(Comparison {
        baseline: baseline.to_path_buf(),
        candidate: candidate.to_path_buf(),
        rtol,
        baseline_winds: base.winds,
        candidate_winds: cand.winds,
        baseline_confidence: base.confidence,
        candidate_confidence: cand.confidence,
        interval_confidence: Confidences { design_loads: [bd, cd], envelopes: [be, ce] },
        verdict: if counts.changed > 0 { "changed" } else { "stable" },
        counts,
        design_load_counts,
        rows,
    })
}

fn station_text(s: Option<f64>) -> String {
    s.map_or("-".to_string(), |s| format!("{s}"))
}

fn interval_text(e: &Estimate) -> String {
    let end = |v: f64| if v.is_finite() { format!("{v:.4e}") } else { "open".to_string() };
    format!("[{}, {}]", end(e.lower), end(e.upper))
}

impl Comparison {
    /// The report as a text table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let c = &self.counts;
        let _ = writeln!(
            s,
            "check: {} ({} winds, confidence {}) vs {} ({} winds, confidence {}), rtol {}",
            self.baseline.display(),
            self.baseline_winds,
            self.baseline_confidence,
            self.candidate.display(),
            self.candidate_winds,
            self.candidate_confidence,
            self.rtol
        );
        let _ = writeln!(
            s,
            "intervals at confidence {:.6} (design loads) and {:.8} (envelopes), corrected for the number of statistics",
            self.interval_confidence.design_loads[0], self.interval_confidence.envelopes[0]
        );
        let _ = writeln!(
            s,
            "{} statistics: {} changed, {} beyond the noise within the tolerance, {} within the noise (design loads: {} changed of {})",
            c.compared, c.changed, c.within_tolerance, c.within_noise, self.design_load_counts.changed, self.design_load_counts.compared
        );
        let _ = writeln!(
            s,
            "{:<16} {:>9} {:>13} {:>4} {:>9} {:>11} {:>11} {:>7} {:>6}  {:<16} {}",
            "quantity", "station_m", "window_s", "ext", "stat", "baseline", "candidate", "ratio", "sep", "verdict", "intervals"
        );
        for r in &self.rows {
            let window = match (r.window_start_s, r.window_end_s) {
                (Some(a), Some(b)) => format!("{a}-{b}"),
                _ => "peak".to_string(),
            };
            let _ = writeln!(
                s,
                "{:<16} {:>9} {:>13} {:>4} {:>9} {:>11.4e} {:>11.4e} {:>7.4} {:>6.2}  {:<16} {} {}",
                r.quantity,
                station_text(r.station_m),
                window,
                r.extreme,
                r.statistic,
                r.baseline.value,
                r.candidate.value,
                r.ratio,
                r.separation,
                r.verdict.name(),
                interval_text(&r.baseline),
                interval_text(&r.candidate)
            );
        }
        let _ = writeln!(s, "verdict: {}", self.verdict);
        s
    }
}

/// One design-load percentile of a run and of its two halves.
#[derive(Debug, Clone, Serialize)]
pub struct HalfAgreement {
    /// Quantity.
    pub quantity: String,
    /// Station, m.
    pub station_m: Option<f64>,
    /// Unit.
    pub unit: String,
    /// `max` or `min`.
    pub extreme: String,
    /// Percentile column.
    pub statistic: String,
    /// The whole run.
    pub all: Estimate,
    /// The winds of half A ([`half_of`] false).
    pub half_a: Estimate,
    /// The winds of half B.
    pub half_b: Estimate,
    /// Of the halves' intervals (above 1: disjoint).
    pub separation: f64,
    /// The halves' intervals overlap.
    pub agree: bool,
    /// The whole run's interval half-width over |value|.
    pub relative_half_width: f64,
    /// Estimated winds for the requested precision (see the module documentation);
    /// `null` where the interval is open or the value zero.
    pub needed_winds_estimate: Option<u64>,
}

/// The convergence report of one run.
#[derive(Debug, Clone, Serialize)]
pub struct Convergence {
    /// Run directory.
    pub run: PathBuf,
    /// Winds in the run (`windload.winds`).
    pub winds: u64,
    /// Confidence of the whole run's intervals (the run's), which the needed winds refer to.
    pub confidence: f64,
    /// Confidence of each half's intervals, Bonferroni-corrected over the statistics.
    pub half_confidence: f64,
    /// Requested relative precision.
    pub precision: f64,
    /// Every pair of halves agrees.
    pub agree: bool,
    /// Statistics whose halves disagree.
    pub disagreeing: usize,
    /// The largest needed-winds estimate over all statistics (`null` if none).
    pub needed_winds_estimate: Option<u64>,
    /// Per design load and percentile.
    pub rows: Vec<HalfAgreement>,
}

/// Which half of the split a wind belongs to: the top bit of SplitMix64's finaliser of its
/// index, a fixed pseudo-random assignment that no ordering of sources or members follows.
pub fn half_of(wind_index: u64) -> bool {
    let mut z = wind_index.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    (z ^ (z >> 31)) >> 63 == 1
}

/// Split the run's winds in two halves by [`half_of`] and compare the halves' design loads.
///
/// # Errors
/// [`Error::Input`] when a file is missing or unreadable or `precision` is not positive.
pub fn convergence(dir: &Path, precision: f64) -> Result<Convergence> {
    if !(precision > 0.0 && precision.is_finite()) {
        return Err(Error::Input(format!("--precision {precision}: a relative precision must be positive")));
    }
    let run = Run::read(dir)?;
    let mut rows = Vec::new();
    let mut cache = Intervals::default();
    let half_confidence = corrected(run.confidence, run.design.len() * run.percentiles.len());
    for (key, _) in &run.design {
        let all = run.sorted_peaks(key, |_| true)?;
        let half_a = run.sorted_peaks(key, |i| !half_of(i))?;
        let half_b = run.sorted_peaks(key, half_of)?;
        for &q in &run.percentiles {
            let l = level(&key.extreme, q);
            let a = Estimate::order_statistics(&all, l, run.confidence, &mut cache);
            let a_half = Estimate::order_statistics(&half_a, l, half_confidence, &mut cache);
            let b_half = Estimate::order_statistics(&half_b, l, half_confidence, &mut cache);
            let separation = separation(&a_half, &b_half);
            let relative_half_width = a.half_width() / a.value.abs();
            let needed = (relative_half_width.is_finite())
                .then(|| (all.len() as f64 * (relative_half_width / precision).powi(2)).ceil() as u64);
            rows.push(HalfAgreement {
                quantity: key.output.quantity.clone(),
                station_m: key.output.station(),
                unit: key.unit.clone(),
                extreme: key.extreme.clone(),
                statistic: percentile_name(q),
                all: a,
                half_a: a_half,
                half_b: b_half,
                separation,
                agree: separation <= 1.0,
                relative_half_width,
                needed_winds_estimate: needed,
            });
        }
    }
    let disagreeing = rows.iter().filter(|r| !r.agree).count();
    Ok(Convergence {
        run: dir.to_path_buf(),
        winds: run.winds,
        confidence: run.confidence,
        half_confidence,
        precision,
        agree: disagreeing == 0,
        disagreeing,
        needed_winds_estimate: rows.iter().filter_map(|r| r.needed_winds_estimate).max(),
        rows,
    })
}

impl Convergence {
    /// The report as a text table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "check --convergence: {} ({} winds in halves A and B by a hash of the wind index; confidence {}, halves {:.6}), precision {}",
            self.run.display(),
            self.winds,
            self.confidence,
            self.half_confidence,
            self.precision
        );
        let _ = writeln!(
            s,
            "{:<16} {:>9} {:>4} {:>9} {:>11} {:>11} {:>11} {:>6} {:>9} {:>14}",
            "quantity", "station_m", "ext", "stat", "all", "half A", "half B", "sep", "rel_hw", "N_needed (est)"
        );
        for r in &self.rows {
            let _ = writeln!(
                s,
                "{:<16} {:>9} {:>4} {:>9} {:>11.4e} {:>11.4e} {:>11.4e} {:>6.2} {:>9.2e} {:>14}",
                r.quantity,
                station_text(r.station_m),
                r.extreme,
                r.statistic,
                r.all.value,
                r.half_a.value,
                r.half_b.value,
                r.separation,
                r.relative_half_width,
                r.needed_winds_estimate.map_or("-".to_string(), |n| n.to_string())
            );
        }
        let needed = self.needed_winds_estimate.map_or("-".to_string(), |n| n.to_string());
        let _ = writeln!(
            s,
            "halves {}: {} of {} statistics disagree; estimated winds for precision {} everywhere: {needed}",
            if self.agree { "agree" } else { "disagree" },
            self.disagreeing,
            self.rows.len(),
            self.precision
        );
        s
    }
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

    #[test]
    fn major_versions() {
        assert_eq!(major("0.1.0"), "0.1");
        assert_eq!(major("0.2.3"), "0.2");
        assert_eq!(major("1.4.0"), "1");
    }

    #[test]
    fn halves_are_balanced_and_not_periodic() {
        let b: Vec<bool> = (0..10_000u64).map(half_of).collect();
        let share = b.iter().filter(|&&x| x).count();
        assert!((4800..=5200).contains(&share), "{share} of 10000 in half B");
        // Every residue of a period a source might cycle with is split too.
        for period in [2usize, 4, 9] {
            for r in 0..period {
                let class: Vec<bool> = b.iter().skip(r).step_by(period).copied().collect();
                let share = class.iter().filter(|&&x| x).count() as f64 / class.len() as f64;
                assert!((0.4..=0.6).contains(&share), "period {period} residue {r}: {share}");
            }
        }
    }
}
