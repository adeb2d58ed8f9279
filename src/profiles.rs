//! Wind profiles in and out of windload: `windload winds import` brings a radiosonde
//! sounding into a wind_db, and `windload winds export` writes an ensemble's profiles and
//! drawn parameters to Parquet, so that the winds behind a set of loads can be plotted and
//! checked without re-implementing the generators.
//!
//! # Export schema
//!
//! `--out FILE.parquet` holds the profiles in long form, one row per (wind, altitude),
//! ordered by `wind_index` then altitude:
//!
//! | column | type | unit | meaning |
//! | --- | --- | --- | --- |
//! | `wind_index` | uint64 | | member of the ensemble |
//! | `source` | utf8 | | its source, e.g. `winds.sources[1] measured` |
//! | `altitude_m` | float64 | m | the profile's own altitudes |
//! | `east_mps`, `north_mps` | float64, null for in-plane profiles | m/s | air velocity toward the east and the north |
//! | `pitch_plane_mps` | float64 | m/s | what a pitch-plane model input sees at the vehicle's flight azimuth (headwind positive) |
//! | `yaw_plane_mps` | float64, null for in-plane profiles | m/s | the yaw-plane component (toward the right of the flight positive) |
//!
//! Generated profiles are on the ensemble's altitude grid (plus the points their features
//! need); measured and file profiles keep their own altitudes. The profiles are exported as
//! generated: the coverage policy, applied by the engine for the altitudes a flight needs,
//! is recorded in the provenance, not applied here.
//!
//! The drawn or swept parameters go to `<stem>_parameters.parquet` beside it, in long form
//! `wind_index, source, parameter, value`, with the unit in each parameter's name
//! (`_m`, `_mps`, `_deg`; `_number` counts from 0).
//!
//! Members are generated in parallel but written in index order, and nothing that depends
//! on the thread count or the clock is written: the same config and count give the same
//! bytes.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::config::Setup;
use crate::error::{Error, Result};
use crate::io::{write_parquet, Column, Provenance};
use crate::vehicle::Plane;
use crate::wind::{read_text_list, Components, DbEntry, Ensemble, Member, SpeedLimit, UwyoReport, WindDb};

/// Members generated per parallel batch: enough to keep every thread busy, few enough that
/// only one batch of profiles is held at a time (the columns hold the rest).
const BATCH: u64 = 256;

/// Import the sounding `file` into the wind_db at `db_dir` (created when it has no index)
/// as `id`, stored as `<id>.csv`. Refuses an id already in the index, and a sounding with a
/// wind above `limit`.
pub fn import_sounding(
    file: &Path,
    db_dir: &Path,
    id: &str,
    site: &str,
    date: &str,
    limit: SpeedLimit,
) -> Result<(DbEntry, UwyoReport)> {
    let (profile, report) = read_text_list(file, limit)?;
    let mut db = WindDb::open_or_create(db_dir)?;
    let entry = DbEntry {
        id: id.to_string(),
        file: PathBuf::from(format!("{id}.csv")),
        source: format!("{} (University of Wyoming TEXT:LIST sounding)", file.display()),
        site: site.to_string(),
        date: date.to_string(),
        notes: String::new(),
    };
    db.add(entry.clone(), &profile)?;
    Ok((entry, report))
}

/// Where `winds export --out FILE` writes the parameters: `<stem>_parameters.parquet`
/// in the same folder.
pub fn parameters_path(out: &Path) -> PathBuf {
    let stem = out.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    out.with_file_name(format!("{stem}_parameters.parquet"))
}

/// What an export wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportSummary {
    /// Members written (0 to `members − 1`).
    pub members: u64,
    /// Profile rows.
    pub profile_rows: usize,
    /// Parameter rows.
    pub parameter_rows: usize,
    /// The parameters file.
    pub parameters_path: PathBuf,
}

/// The export's columns, filled member by member in index order.
#[derive(Default)]
struct Rows {
    index: Vec<u64>,
    source: Vec<String>,
    altitude_m: Vec<f64>,
    east_mps: Vec<Option<f64>>,
    north_mps: Vec<Option<f64>>,
    pitch_mps: Vec<f64>,
    yaw_mps: Vec<Option<f64>>,
    p_index: Vec<u64>,
    p_source: Vec<String>,
    p_name: Vec<String>,
    p_value: Vec<f64>,
}

impl Rows {
    fn push(&mut self, ensemble: &Ensemble, azimuth_deg: f64, member: Member) -> Result<()> {
        let label = ensemble.source_label(member.source);
        let p = &member.profile;
        let pitch = p.plane_component(Plane::Pitch, azimuth_deg)?;
        let n = p.altitude_m.len();
        self.index.extend(std::iter::repeat_n(member.index, n));
        self.source.extend(std::iter::repeat_n(label.to_string(), n));
        self.altitude_m.extend_from_slice(&p.altitude_m);
        self.pitch_mps.extend(pitch);
        match &p.components {
            Components::Horizontal { east_mps, north_mps } => {
                self.east_mps.extend(east_mps.iter().copied().map(Some));
                self.north_mps.extend(north_mps.iter().copied().map(Some));
                self.yaw_mps.extend(p.plane_component(Plane::Yaw, azimuth_deg)?.into_iter().map(Some));
            }
            Components::InPlane { .. } => {
                for c in [&mut self.east_mps, &mut self.north_mps, &mut self.yaw_mps] {
                    c.extend(std::iter::repeat_n(None, n));
                }
            }
        }
        for (name, value) in member.parameters {
            self.p_index.push(member.index);
            self.p_source.push(label.to_string());
            self.p_name.push(name);
            self.p_value.push(value);
        }
        Ok(())
    }
}

/// Write members `0..count` of `ensemble` (the ensemble of `setup`'s config) to `out` and
/// its parameters file, generating them on `pool`.
pub fn export_ensemble(
    setup: &Setup,
    ensemble: &Ensemble,
    count: u64,
    pool: &rayon::ThreadPool,
    out: &Path,
) -> Result<ExportSummary> {
    if count == 0 || count > ensemble.len() {
        return Err(Error::Input(format!(
            "--count {count}: the ensemble of {} has {} winds; give a count from 1 to {}",
            setup.source.display(),
            ensemble.len(),
            ensemble.len()
        )));
    }
    let azimuth = setup.model.flight_azimuth_deg;
    let mut rows = Rows::default();
    let mut start = 0;
    while start < count {
        let end = (start + BATCH).min(count);
        let members = pool.install(|| (start..end).into_par_iter().map(|i| ensemble.member(i)).collect::<Result<Vec<_>>>())?;
        for m in members {
            rows.push(ensemble, azimuth, m)?;
        }
        start = end;
    }
    let mut prov = Provenance::new("winds export", &setup.sha256, &setup.text);
    prov.push("seed", ensemble.seed());
    prov.push("count", count);
    prov.push("ensemble_size", ensemble.len());
    prov.push("flight_azimuth_deg", azimuth);
    prov.push("coverage", ensemble.coverage().cli_name());
    let params_path = parameters_path(out);
    let summary = ExportSummary {
        members: count,
        profile_rows: rows.index.len(),
        parameter_rows: rows.p_index.len(),
        parameters_path: params_path.clone(),
    };
    let mut params_prov = prov.clone();
    params_prov.push("table", "parameters");
    prov.push("table", "profiles");
    prov.push("parameters_file", params_path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default());
    write_parquet(
        out,
        vec![
            Column::u64("wind_index", "", rows.index),
            Column::utf8("source", rows.source),
            Column::f64("altitude_m", "m", rows.altitude_m),
            Column::f64_opt("east_mps", "m/s", rows.east_mps),
            Column::f64_opt("north_mps", "m/s", rows.north_mps),
            Column::f64("pitch_plane_mps", "m/s", rows.pitch_mps),
            Column::f64_opt("yaw_plane_mps", "m/s", rows.yaw_mps),
        ],
        &prov,
    )?;
    write_parquet(
        &params_path,
        vec![
            Column::u64("wind_index", "", rows.p_index),
            Column::utf8("source", rows.p_source),
            Column::utf8("parameter", rows.p_name),
            Column::f64("value", "in the parameter's name (_m, _mps, _deg; _number counts from 0)", rows.p_value),
        ],
        &params_prov,
    )?;
    Ok(summary)
}
