//! Structural allowables and the margins of each wind's peaks against them.
//!
//! `[vehicle.allowables]` gives the allowable bending moment by station (a table or inline
//! rows of `station_m, M_allow_Nm`, optionally also by `time_s` or `mach`, linear between
//! rows in station and in time or Mach) and limits on other outputs (`max_abs` of a
//! quantity, in the output's unit). For a two-plane model the moment allowable applies to
//! the resultant moment (`[vehicle] resultants`), never to one plane's component: the
//! structure carries the resultant.
//!
//! A wind's margin on an output is `allowable / |peak| − 1`, negative where the wind
//! exceeds. For an allowable that varies over the flight the honest margin is the minimum
//! over the flight of `allowable(t) / |u(t)| − 1`; a run keeps each output's largest and
//! smallest value and their times only, so the margin here is the smaller of that ratio at
//! those two instants. It is exact for an allowable constant in time, and for one that
//! varies it can only be optimistic (each instant is a point of the flight, so the true
//! minimum is no larger): the winds it calls exceeding do exceed.

use std::path::PathBuf;
use std::sync::Arc;

use serde::Deserialize;

use crate::config::ConfigSource;
use crate::error::{Error, Result};
use crate::io::bytes::{Decoder, Encoder, Truncated};
use crate::propagate::{Grid, Peak};
use crate::table::linear::{LinearTable, weighed};
use crate::vehicle::LtvModel;

/// Unit of the moment allowables (`M_allow_Nm`), which the moment outputs must have.
pub const MOMENT_UNIT: &str = "N*m";
/// The quantity the moment allowables apply to when `moment_quantity` names none.
pub const DEFAULT_MOMENT_QUANTITY: &str = "bending_moment";

/// `[vehicle.allowables]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAllowables {
    /// Table of moment allowables (CSV or Parquet): `station_m, M_allow_Nm`, and optionally
    /// `time_s` or `mach`.
    pub moment_table: Option<PathBuf>,
    /// The same rows inline (exclusive with `moment_table`).
    pub moment_rows: Option<Vec<RawMomentRow>>,
    /// The station quantity the moment allowables apply to (default `bending_moment`).
    pub moment_quantity: Option<String>,
    /// Limits on other outputs.
    #[serde(default)]
    pub limits: Vec<RawLimit>,
}

/// One inline row of moment allowables.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMomentRow {
    /// Station, m from the nose.
    pub station_m: f64,
    /// Allowable bending moment, N·m.
    #[serde(rename = "M_allow_Nm")]
    pub m_allow_nm: f64,
    /// Flight time of the row, s (all rows or none).
    pub time_s: Option<f64>,
    /// Mach number of the row (all rows or none; exclusive with `time_s`).
    pub mach: Option<f64>,
}

/// One limit on an output quantity: `|u| ≤ max_abs` at every station of it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLimit {
    /// The output quantity.
    pub quantity: String,
    /// Its unit, as the model names it (a check that `max_abs` is in the unit meant).
    pub unit: String,
    /// The largest magnitude allowed, in `unit`.
    pub max_abs: f64,
}

/// What an allowable varies with besides station.
#[derive(Debug, Clone)]
enum By {
    /// Nothing: one value per station.
    Station,
    /// Flight time, s.
    Time,
    /// Mach number, read along the reference trajectory (one column versus time).
    Mach(Arc<LinearTable>),
}

impl By {
    fn name(&self) -> &'static str {
        match self {
            By::Station => "station",
            By::Time => "time_s",
            By::Mach(_) => "mach",
        }
    }
}

/// The allowable of one output over the flight: linear between the two table stations
/// around it, each linear in its variable.
#[derive(Debug, Clone)]
pub struct Allowable {
    by: By,
    below: LinearTable,
    above: LinearTable,
    weight: f64,
}

impl Allowable {
    /// The allowable at flight time `t_s`.
    pub fn at(&self, t_s: f64) -> f64 {
        let v = match &self.by {
            By::Station => 0.0,
            By::Time => t_s,
            By::Mach(mach) => mach.eval(0, t_s),
        };
        weighed(self.below.eval(0, v), self.above.eval(0, v), self.weight)
    }

    /// An allowable constant over the flight.
    fn constant(value: f64) -> Allowable {
        let table = LinearTable::new(vec![0.0], vec![vec![value]]);
        Allowable { by: By::Station, below: table.clone(), above: table, weight: 0.0 }
    }
}

/// The validated allowables: per output of the model, its allowable, if any.
#[derive(Debug, Clone)]
pub struct Allowables {
    /// Per output (the model's order), its allowable.
    pub per_output: Vec<Option<Allowable>>,
    /// What the moment allowables vary with: `station`, `time_s` or `mach` (none without).
    pub moment_by: Option<&'static str>,
    /// What the outputs' provenance records of them, as JSON: the config's text holds the
    /// inline rows and limits but not a table's content, so a table's SHA-256 is kept.
    pub provenance: String,
}

impl Allowables {
    /// Whether each output has an allowable.
    pub fn has(&self) -> Vec<bool> {
        self.per_output.iter().map(Option::is_some).collect()
    }

    /// Margin of output `j`'s peak (a good wind's): the smaller of
    /// `allowable(t) / |u| − 1` at the time of its largest and of its smallest value
    /// (`+∞` for a peak of zero); `None` without an allowable.
    pub fn margin(&self, j: usize, peak: &Peak, grid: &Grid) -> Option<f64> {
        self.judged(j, peak, grid).map(|(_, margin)| margin)
    }

    /// The allowable at the extreme that governs [`Self::margin`] (the one with the smaller
    /// margin, the largest value on a tie), and the margin; `None` without an allowable.
    pub fn judged(&self, j: usize, peak: &Peak, grid: &Grid) -> Option<(f64, f64)> {
        let allowable = self.per_output[j].as_ref()?;
        let at = |value: f64, step: u32| {
            let a = allowable.at(grid.time(step as usize));
            (a, a / value.abs() - 1.0)
        };
        let (at_max, at_min) = (at(peak.max, peak.max_step), at(peak.min, peak.min_step));
        Some(if at_min.1 < at_max.1 { at_min } else { at_max })
    }
}

/// A stored table of one column (an allowable's curve, the Mach number versus time).
fn load_curve(d: &mut Decoder) -> Result<Option<LinearTable>, Truncated> {
    Ok(LinearTable::load(d)?.filter(|t| t.columns.len() == 1))
}

impl Allowables {
    /// Append the allowables' bytes to `e` ([`crate::io::bytes`]), for the vehicle cache:
    /// each output's curves as validated, so that the cache judges a wind as the config
    /// did without the tables it was read from.
    pub fn store(&self, e: &mut Encoder) {
        e.str(self.moment_by.unwrap_or(""));
        e.str(&self.provenance);
        e.seq(&self.per_output, |e, a| {
            e.bool(a.is_some());
            let Some(a) = a else { return };
            e.str(a.by.name());
            if let By::Mach(mach) = &a.by {
                mach.store(e);
            }
            a.below.store(e);
            a.above.store(e);
            e.f64(a.weight);
        });
    }

    /// The allowables [`Self::store`] wrote, or `None` for bytes that are not such.
    pub fn load(d: &mut Decoder) -> Result<Option<Allowables>, Truncated> {
        let name = |n: &str| ["station", "time_s", "mach"].into_iter().find(|&k| k == n);
        let moment_by = d.str()?;
        let moment_by = if moment_by.is_empty() { None } else { name(&moment_by) };
        let provenance = d.str()?;
        let mut sound = true;
        let per_output = d.seq(|d| {
            if !d.bool()? {
                return Ok(None);
            }
            let by = match name(&d.str()?) {
                Some("station") => Some(By::Station),
                Some("time_s") => Some(By::Time),
                Some(_) => load_curve(d)?.map(|t| By::Mach(Arc::new(t))),
                None => None,
            };
            let (below, above, weight) = (load_curve(d)?, load_curve(d)?, d.f64()?);
            match (by, below, above) {
                (Some(by), Some(below), Some(above)) => Ok(Some(Allowable { by, below, above, weight })),
                _ => {
                    sound = false;
                    Ok(None)
                }
            }
        })?;
        Ok(sound.then_some(Allowables { per_output, moment_by, provenance }))
    }
}

/// The moment rows, from a table or inline: station, allowable, variable (0 without one).
struct Rows {
    values: Vec<[f64; 3]>,
    /// `time_s` or `mach`, if the rows have one.
    by: Option<&'static str>,
    /// An error about row `i`, naming where it is.
    err: Box<dyn Fn(usize, String) -> Error>,
}

/// Validate `raw` against the model and the analysis window, once, when the config is
/// read. `mach` reads the Mach number of the reference trajectory versus time, asked for
/// only when the allowables are tabulated by Mach.
pub fn validate(
    raw: &RawAllowables,
    source: &ConfigSource,
    model: &LtvModel,
    grid: &Grid,
    mach: impl FnOnce() -> Result<LinearTable>,
) -> Result<Allowables> {
    let config = source.display();
    let err = |msg: String| Error::Input(format!("{config}: vehicle.allowables{msg}"));
    let mut per_output: Vec<Option<Allowable>> = vec![None; model.p()];
    let quantities = || {
        let mut known: Vec<&str> = Vec::new();
        for o in &model.outputs {
            if !known.contains(&o.quantity.as_str()) {
                known.push(&o.quantity);
            }
        }
        known.join(", ")
    };
    let rows = match (&raw.moment_table, &raw.moment_rows) {
        (Some(_), Some(_)) => {
            return Err(err(" has both moment_table and moment_rows: give the allowables one way".into()));
        }
        (None, None) if raw.limits.is_empty() => {
            return Err(err(" is empty: give moment_table, moment_rows or limits, or leave the table out".into()));
        }
        (Some(path), None) => Some(table_rows(source, path)?),
        (None, Some(rows)) => Some(inline_rows(&config, rows)?),
        (None, None) => None,
    };
    let quantity = raw.moment_quantity.as_deref().unwrap_or(DEFAULT_MOMENT_QUANTITY);
    let mut moment_by = None;
    if let Some(rows) = rows {
        let by = match rows.by {
            None => By::Station,
            Some("time_s") => By::Time,
            Some(_) => By::Mach(Arc::new(mach()?)),
        };
        let stations = station_curves(&rows)?;
        check_coverage(&rows, &stations, &by, grid)?;
        let targets: Vec<usize> = (0..model.p()).filter(|&j| model.outputs[j].quantity == quantity).collect();
        if targets.is_empty() {
            return Err(err(format!(
                ".moment_quantity = \"{quantity}\" is not an output quantity of the model ({}): name the bending \
                 moment the allowables are for",
                quantities()
            )));
        }
        let p_linear = model.p_linear();
        if let Some((i, _)) = model.resultants.iter().enumerate().find(|(_, c)| c.contains(&targets[0])) {
            return Err(err(format!(
                ".moment_quantity = \"{quantity}\" is a component of the resultant `{}`: the structure carries the \
                 resultant moment, so set moment_quantity = \"{}\"",
                model.outputs[p_linear + i].quantity,
                model.outputs[p_linear + i].quantity
            )));
        }
        let (first, last) = (stations[0].0, stations[stations.len() - 1].0);
        for &j in &targets {
            let o = &model.outputs[j];
            if o.unit != MOMENT_UNIT {
                return Err(err(format!(
                    ": `{quantity}` is in {} but M_allow_Nm is in {MOMENT_UNIT}: give the moment outputs in {MOMENT_UNIT}",
                    o.unit
                )));
            }
            let Some(x) = o.station_m else {
                return Err(err(format!(": `{quantity}` has an output without a station; moment allowables are by station")));
            };
            if x < first || x > last {
                return Err(err(format!(
                    ": `{quantity}` has an output at station_m = {x}, outside the allowables' stations {first} to \
                     {last} m: add rows that cover it"
                )));
            }
            let i = stations.partition_point(|(s, _)| *s <= x) - 1;
            let (below, above, weight) = if stations[i].0 == x {
                (&stations[i].1, &stations[i].1, 0.0)
            } else {
                (&stations[i].1, &stations[i + 1].1, (x - stations[i].0) / (stations[i + 1].0 - stations[i].0))
            };
            per_output[j] = Some(Allowable { by: by.clone(), below: below.clone(), above: above.clone(), weight });
        }
        moment_by = Some(by.name());
    }
    for (i, limit) in raw.limits.iter().enumerate() {
        let key = format!(".limits[{i}]");
        let (q, unit, max_abs) = (&limit.quantity, &limit.unit, limit.max_abs);
        if !(max_abs > 0.0 && max_abs.is_finite()) {
            return Err(err(format!("{key}.max_abs = {max_abs}: a limit is a positive, finite magnitude in {unit}")));
        }
        let targets: Vec<usize> = (0..model.p()).filter(|&j| &model.outputs[j].quantity == q).collect();
        let Some(&j0) = targets.first() else {
            return Err(err(format!("{key}.quantity = \"{q}\" is not an output quantity of the model ({})", quantities())));
        };
        if &model.outputs[j0].unit != unit {
            return Err(err(format!(
                "{key}.unit = \"{unit}\": `{q}` is in {}; give max_abs in that unit and say so",
                model.outputs[j0].unit
            )));
        }
        if let Some(&j) = targets.iter().find(|&&j| per_output[j].is_some()) {
            let other = if moment_by.is_some() && model.outputs[j].quantity == quantity {
                "the moment allowables".to_string()
            } else {
                "an earlier limit".to_string()
            };
            return Err(err(format!("{key}.quantity = \"{q}\" already has an allowable from {other}: give it one")));
        }
        for j in targets {
            per_output[j] = Some(Allowable::constant(max_abs));
        }
    }
    let table_sha256 = match &raw.moment_table {
        Some(path) => {
            let full = source.base_dir().join(path);
            let sha256 = crate::config::file_sha256(&full);
            Some(sha256.map_err(|e| Error::reading(format_args!("cannot read {}", full.display()), e))?)
        }
        None => None,
    };
    let provenance = serde_json::json!({
        "moment_quantity": moment_by.map(|_| quantity),
        "moment_by": moment_by,
        "moment_table": raw.moment_table,
        "moment_table_sha256": table_sha256,
        "outputs": per_output.iter().filter(|a| a.is_some()).count(),
    })
    .to_string();
    Ok(Allowables { per_output, moment_by, provenance })
}

/// The rows of `moment_table`, every value finite (the table reader checks), with its
/// lines for messages.
fn table_rows(source: &ConfigSource, path: &std::path::Path) -> Result<Rows> {
    let table = source.read_table("vehicle.allowables.moment_table", path)?;
    table.require_columns(&["station_m", "M_allow_Nm"], &["time_s", "mach"])?;
    let by = match (table.has_column("time_s"), table.has_column("mach")) {
        (true, true) => {
            return Err(Error::in_file(&table.path, None, "has both `time_s` and `mach`: tabulate by one of them"));
        }
        (true, false) => Some("time_s"),
        (false, true) => Some("mach"),
        (false, false) => None,
    };
    let stations = table.numeric_column("station_m")?;
    let allow = table.numeric_column("M_allow_Nm")?;
    let var = match by {
        Some(name) => table.numeric_column(name)?,
        None => vec![0.0; stations.len()],
    };
    let values = (0..stations.len()).map(|i| [stations[i], allow[i], var[i]]).collect();
    Ok(Rows { values, by, err: Box::new(move |i: usize, msg: String| table.error(i, msg)) })
}

/// The inline `moment_rows`: every row with the same columns, every value finite.
fn inline_rows(config: &str, rows: &[RawMomentRow]) -> Result<Rows> {
    let config = config.to_string();
    let err = move |i: usize, msg: String| Error::Input(format!("{config}: vehicle.allowables.moment_rows[{i}]: {msg}"));
    let Some(first) = rows.first() else {
        return Err(err(0, "there are no rows: give at least one { station_m, M_allow_Nm }".into()));
    };
    let by = match (first.time_s.is_some(), first.mach.is_some()) {
        (true, true) => return Err(err(0, "has both time_s and mach: tabulate by one of them".into())),
        (true, false) => Some("time_s"),
        (false, true) => Some("mach"),
        (false, false) => None,
    };
    let mut values = Vec::with_capacity(rows.len());
    for (i, r) in rows.iter().enumerate() {
        let var = match (by, r.time_s, r.mach) {
            (None, None, None) => 0.0,
            (Some("time_s"), Some(t), None) => t,
            (Some("mach"), None, Some(m)) => m,
            _ => {
                return Err(err(
                    i,
                    format!("has other columns than moment_rows[0] ({}): give every row the same", by.unwrap_or("no time_s or mach")),
                ));
            }
        };
        for (name, v) in [("station_m", r.station_m), ("M_allow_Nm", r.m_allow_nm), (by.unwrap_or("station_m"), var)] {
            if !v.is_finite() {
                return Err(err(i, format!("{name} = {v}: give a finite number")));
            }
        }
        values.push([r.station_m, r.m_allow_nm, var]);
    }
    Ok(Rows { values, by, err: Box::new(err) })
}

/// The rows grouped by station: stations increasing, and per station the allowable versus
/// the rows' variable (increasing), each allowable positive.
fn station_curves(rows: &Rows) -> Result<Vec<(f64, LinearTable)>> {
    let mut curves: Vec<(f64, Vec<f64>, Vec<f64>)> = Vec::new();
    for (i, &[station, allow, var]) in rows.values.iter().enumerate() {
        if allow <= 0.0 {
            return Err((rows.err)(i, format!("M_allow_Nm = {allow}: an allowable is a positive moment, N*m")));
        }
        match curves.last_mut() {
            Some((s, xs, ys)) if *s == station => {
                let Some(name) = rows.by else {
                    return Err((rows.err)(
                        i,
                        format!("station_m = {station} repeats: without a time_s or mach column a station has one row"),
                    ));
                };
                let previous = xs[xs.len() - 1];
                if var <= previous {
                    return Err((rows.err)(
                        i,
                        format!("{name} = {var} after {previous} at station_m = {station}: list a station's rows by {name}, increasing"),
                    ));
                }
                xs.push(var);
                ys.push(allow);
            }
            Some((s, _, _)) if station < *s => {
                return Err((rows.err)(
                    i,
                    format!("station_m = {station} after {s}: list the rows by station, increasing"),
                ));
            }
            _ => curves.push((station, vec![var], vec![allow])),
        }
    }
    Ok(curves.into_iter().map(|(s, xs, ys)| (s, LinearTable::new(xs, vec![ys]))).collect())
}

/// Every station's rows must cover the flight's times (or Mach numbers) in the analysis
/// window: an allowable is not extrapolated.
fn check_coverage(rows: &Rows, stations: &[(f64, LinearTable)], by: &By, grid: &Grid) -> Result<()> {
    let (a, b) = (grid.start_s, grid.end_s());
    let (lo, hi, what) = match by {
        By::Station => return Ok(()),
        By::Time => (a, b, format!("the analysis window {a} to {b} s")),
        By::Mach(mach) => {
            let ((lo, _), (hi, _)) = mach.extremes(0, a, b);
            (lo, hi, format!("the Mach numbers flown in the analysis window, {lo} to {hi}"))
        }
    };
    let name = rows.by.unwrap_or("station_m");
    // The first row of each station, for the message.
    let mut first_row = 0;
    for (station, curve) in stations {
        let (x0, x1) = curve.range();
        if x0 > lo || x1 < hi {
            return Err((rows.err)(
                first_row,
                format!("the rows of station_m = {station} cover {name} {x0} to {x1}, not {what}: add rows that cover it"),
            ));
        }
        first_row += curve.x.len();
    }
    Ok(())
}

/// The Mach number versus time of a vehicle table with columns `t_s` and `mach` (`key`
/// names the table in the message when it has none).
pub fn mach_column(table: &crate::table::read::Table, key: &str) -> Result<LinearTable> {
    if !table.has_column("mach") {
        return Err(Error::in_file(
            &table.path,
            None,
            format!(
                "{key} has no `mach` column, but vehicle.allowables is tabulated by mach: add the column, or \
                 tabulate the allowables by time_s"
            ),
        ));
    }
    Ok(LinearTable::new(table.numeric_column("t_s")?, vec![table.numeric_column("mach")?]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn margins_take_the_worse_extreme_at_its_time() {
        // 100 at t = 0 falling to 50 at t = 10 s.
        let curve = LinearTable::new(vec![0.0, 10.0], vec![vec![100.0, 50.0]]);
        let a = Allowables {
            per_output: vec![Some(Allowable { by: By::Time, below: curve.clone(), above: curve, weight: 0.0 }), None],
            moment_by: Some("time_s"),
            provenance: String::new(),
        };
        let grid = Grid::new(0.0, 10.0, 1.0).unwrap();
        // Max 40 at t = 2 (allowable 90: margin 1.25); min −40 at t = 8 (60: margin 0.5).
        let peak = Peak { max: 40.0, max_step: 2, min: -40.0, min_step: 8 };
        assert_eq!(a.margin(0, &peak, &grid), Some(0.5));
        assert_eq!(a.margin(1, &peak, &grid), None);
        // Zero peaks: infinite margin, never an exceedance.
        let zero = Peak { max: 0.0, max_step: 0, min: 0.0, min_step: 0 };
        assert_eq!(a.margin(0, &zero, &grid), Some(f64::INFINITY));
        assert_eq!(Allowable::constant(3.0).at(123.0), 3.0);
        // Stored and loaded, the allowables give the same margins.
        let mut e = Encoder::default();
        a.store(&mut e);
        let back = Allowables::load(&mut Decoder::new(&e.bytes)).unwrap().unwrap();
        assert_eq!((back.margin(0, &peak, &grid), back.margin(1, &peak, &grid)), (Some(0.5), None));
        assert_eq!(back.moment_by, Some("time_s"));
    }
}
