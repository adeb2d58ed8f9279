//! Wind profiles in and out of windload: `windload winds import` brings radiosonde
//! soundings (a University of Wyoming sounding, an IGRA 2 station file, a directory of
//! them) into a wind_db, and `windload winds export` writes an ensemble's profiles and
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

use std::io::Read as _;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::config::Setup;
use crate::error::{Error, Result};
use crate::io::{write_parquet, Column, Provenance};
use crate::vehicle::Plane;
use crate::wind::{
    is_igra, is_uwyo_csv, parse_igra, parse_text_list, parse_uwyo_csv, Components, Date, DbEntry, Ensemble, IgraSkipped,
    Member, Profile, Selection, SpeedLimit, UwyoReport, WindDb,
};

/// Members generated per parallel batch: enough to keep every thread busy, few enough that
/// only one batch of profiles is held at a time (the columns hold the rest).
const BATCH: u64 = 256;

/// The sounding formats `winds import` reads, told apart by their content.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SoundingFormat {
    /// A NOAA IGRA 2 station file: many soundings, `#` header lines.
    Igra2,
    /// The University of Wyoming's current service: CSV, units in the column names.
    UwyoCsv,
    /// The University of Wyoming's legacy `TEXT:LIST` table (knots).
    UwyoTextList,
}

impl SoundingFormat {
    /// The format of `text`: IGRA 2 by its first header line, the current Wyoming CSV by a
    /// `wind speed` column in its header, `TEXT:LIST` otherwise (whose reader says what a
    /// file that is none of them lacks).
    pub fn detect(text: &str) -> SoundingFormat {
        if is_igra(text) {
            SoundingFormat::Igra2
        } else if is_uwyo_csv(text) {
            SoundingFormat::UwyoCsv
        } else {
            SoundingFormat::UwyoTextList
        }
    }

    /// The format in words.
    pub fn name(self) -> &'static str {
        match self {
            SoundingFormat::Igra2 => "IGRA 2 station file",
            SoundingFormat::UwyoCsv => "University of Wyoming CSV sounding",
            SoundingFormat::UwyoTextList => "University of Wyoming TEXT:LIST sounding",
        }
    }
}

/// How `winds import` names and selects what it adds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImportOptions {
    /// Id of a one-sounding file (default: its file name without the extension).
    pub id: Option<String>,
    /// Site of a Wyoming sounding; of an IGRA 2 sounding, instead of its station id.
    pub site: String,
    /// Date of a Wyoming sounding (default: a CSV's own `time`).
    pub date: String,
    /// The IGRA 2 soundings to import.
    pub selection: Selection,
    /// The fastest horizontal wind a sounding may hold.
    pub limit: SpeedLimit,
}

/// What one input gave: a file, or a file inside a zip archive.
#[derive(Debug, Clone, PartialEq)]
pub struct FileImport {
    /// The file (a zip archive's member as `MEMBER in ARCHIVE`).
    pub name: PathBuf,
    /// Its format.
    pub format: SoundingFormat,
    /// What was added.
    pub outcome: Imported,
}

/// What an input added.
#[derive(Debug, Clone, PartialEq)]
pub enum Imported {
    /// A Wyoming sounding: one profile.
    One {
        /// Its index row.
        entry: DbEntry,
        /// Its rows: read, used, skipped.
        report: UwyoReport,
    },
    /// An IGRA 2 station file: a profile per selected sounding that has one.
    Station {
        /// Soundings in the file.
        soundings: usize,
        /// Soundings selected.
        selected: usize,
        /// Profiles added.
        added: usize,
        /// Levels skipped without wind, and without height, over the profiles added.
        levels_skipped: (usize, usize),
        /// Selected soundings not added, with the reason.
        skipped: Vec<IgraSkipped>,
    },
}

impl std::fmt::Display for FileImport {
    /// The one summary line of the input.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}: ", self.name.display(), self.format.name())?;
        match &self.outcome {
            Imported::One { entry, report } => write!(f, "{report}; added as id {}", entry.id),
            Imported::Station { soundings, selected, added, levels_skipped, skipped } => write!(
                f,
                "{soundings} soundings, {selected} selected, {added} added as profiles ({} levels skipped without \
                 wind, {} without height), {} skipped",
                levels_skipped.0,
                levels_skipped.1,
                skipped.len()
            ),
        }
    }
}

/// Largest file read out of a zip archive: the largest IGRA 2 station files hold a few
/// hundred MB of text; a member announcing more is not read into memory.
const MAX_MEMBER_BYTES: u64 = 2 << 30;

/// One text to import.
struct Input {
    /// Its name in messages and sources: the file, or `MEMBER in ARCHIVE`.
    name: PathBuf,
    /// Its own file name without the extension: a one-sounding file's default id.
    stem: String,
    text: String,
}

/// The stem of a file name, `72210_2016-05-20_00z` of `72210_2016-05-20_00z.txt`.
fn stem_of(name: &Path) -> String {
    name.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default()
}

/// The texts of the input file `path`: itself, or the files of a zip archive.
fn input_texts(path: &Path) -> Result<Vec<Input>> {
    let cannot = |e: std::io::Error| Error::reading(format_args!("{}: cannot read the sounding", path.display()), e);
    crate::io::check_regular_file(path).map_err(cannot)?;
    let bytes = std::fs::read(path).map_err(cannot)?;
    if !bytes.starts_with(b"PK\x03\x04") {
        let text = String::from_utf8(bytes)
            .map_err(|_| Error::in_file(path, None, "not text (nor a zip archive): a sounding is ASCII text"))?;
        return Ok(vec![Input { name: path.to_path_buf(), stem: stem_of(path), text }]);
    }
    let bad_zip = |e: zip::result::ZipError| Error::in_file(path, None, format!("not a readable zip archive: {e}"));
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(bad_zip)?;
    let mut texts = Vec::new();
    for i in 0..archive.len() {
        let mut member = archive.by_index(i).map_err(bad_zip)?;
        if member.is_dir() {
            continue;
        }
        let name = PathBuf::from(format!("{} in {}", member.name(), path.display()));
        if member.size() > MAX_MEMBER_BYTES {
            return Err(Error::in_file(
                &name,
                None,
                format!("{} bytes unpacked, more than the {MAX_MEMBER_BYTES} read from an archive; unzip it first", member.size()),
            ));
        }
        // One byte past the limit tells a member whose header understates its size.
        let mut text = String::new();
        std::io::Read::take(&mut member, MAX_MEMBER_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(|e| Error::reading(format_args!("{}: cannot unpack it as text", name.display()), e))?;
        if text.len() as u64 > MAX_MEMBER_BYTES {
            return Err(Error::in_file(&name, None, format!("more than {MAX_MEMBER_BYTES} bytes unpacked; unzip it first")));
        }
        texts.push(Input { name, stem: stem_of(Path::new(member.name())), text });
    }
    if texts.is_empty() {
        return Err(Error::in_file(path, None, "the zip archive holds no files"));
    }
    Ok(texts)
}

/// The files of the directory `dir`, by name (hidden files and subdirectories left out).
fn directory_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::reading(format_args!("{}: cannot list it", dir.display()), e))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::reading(format_args!("{}: cannot list it", dir.display()), e))?;
        let hidden = entry.file_name().to_string_lossy().starts_with('.');
        if !hidden && entry.file_type().is_ok_and(|t| t.is_file()) {
            files.push(entry.path());
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(Error::Input(format!("{}: the directory has no files to import", dir.display())));
    }
    Ok(files)
}

/// The index row of a Wyoming sounding.
fn one_entry(input: &Input, format: SoundingFormat, opts: &ImportOptions, date: String, hour: Option<u8>) -> DbEntry {
    let id = opts.id.clone().unwrap_or_else(|| input.stem.clone());
    DbEntry {
        file: PathBuf::from(format!("{id}.csv")),
        source: format!("{} ({})", input.name.display(), format.name()),
        site: opts.site.clone(),
        month: Date::parse_prefix(&date).map(|d| d.month),
        date,
        hour,
        notes: String::new(),
        id,
    }
}

/// One input's profiles and what they were.
fn import_text(input: &Input, opts: &ImportOptions) -> Result<(FileImport, Vec<(DbEntry, Profile)>)> {
    let (name, text) = (input.name.as_path(), input.text.as_str());
    let format = SoundingFormat::detect(text);
    let (outcome, items) = match format {
        SoundingFormat::Igra2 => {
            if opts.id.is_some() {
                return Err(Error::Input(format!(
                    "--id: {} is an IGRA 2 station file, whose profiles are named STATION_DATE_HHz; leave out --id",
                    name.display()
                )));
            }
            let file = parse_igra(name, text, &opts.selection, opts.limit)?;
            let mut levels_skipped = (0, 0);
            let items: Vec<(DbEntry, Profile)> = file
                .profiles
                .into_iter()
                .map(|p| {
                    let hour = p.id.hour.map_or("99".into(), |h| format!("{h:02}"));
                    let id = format!("{}_{}_{hour}z", p.id.station, p.id.date);
                    let r = &p.report;
                    levels_skipped.0 += r.skipped_no_wind_lines.len();
                    levels_skipped.1 += r.skipped_no_height_lines.len();
                    let entry = DbEntry {
                        file: PathBuf::from(format!("{}/{id}.csv", p.id.station)),
                        source: format!("{} (IGRA 2 station file, sounding on line {})", name.display(), p.id.line),
                        site: if opts.site.is_empty() { p.id.station.clone() } else { opts.site.clone() },
                        date: p.id.date.to_string(),
                        hour: p.id.hour,
                        month: Some(p.id.date.month),
                        notes: format!(
                            "{} of {} levels used, {} skipped without wind, {} without height",
                            r.rows_used,
                            r.rows_read,
                            r.skipped_no_wind_lines.len(),
                            r.skipped_no_height_lines.len()
                        ),
                        id,
                    };
                    (entry, p.profile)
                })
                .collect();
            let outcome = Imported::Station {
                soundings: file.soundings,
                selected: file.selected,
                added: items.len(),
                levels_skipped,
                skipped: file.skipped,
            };
            (outcome, items)
        }
        SoundingFormat::UwyoCsv => {
            let s = parse_uwyo_csv(name, text, opts.limit)?;
            let date = if opts.date.is_empty() { s.date.map(|d| d.to_string()).unwrap_or_default() } else { opts.date.clone() };
            let hour = if opts.date.is_empty() { s.hour } else { None };
            let entry = one_entry(input, format, opts, date, hour);
            (Imported::One { entry: entry.clone(), report: s.report }, vec![(entry, s.profile)])
        }
        SoundingFormat::UwyoTextList => {
            let (profile, report) = parse_text_list(name, text, opts.limit)?;
            let entry = one_entry(input, format, opts, opts.date.clone(), None);
            (Imported::One { entry: entry.clone(), report }, vec![(entry, profile)])
        }
    };
    Ok((FileImport { name: name.to_path_buf(), format, outcome }, items))
}

/// Import `input` into the wind_db at `db_dir` (created when it has no index): a
/// Wyoming sounding (`TEXT:LIST` or CSV) as one profile, `<id>.csv`; an IGRA 2 station
/// file, plain or zipped, as a profile per selected sounding, `<station>/<id>.csv`; or
/// every file of a directory so. Everything is read and checked before anything is
/// written, so a refusal (exit 2) leaves the database as it was.
pub fn import_soundings(input: &Path, db_dir: &Path, opts: &ImportOptions) -> Result<Vec<FileImport>> {
    let files = if input.is_dir() {
        if opts.id.is_some() || !opts.date.is_empty() {
            return Err(Error::Input(format!(
                "{} is a directory: each of its files is named by its file name and dated by its content; \
                 leave out --id and --date",
                input.display()
            )));
        }
        directory_files(input)?
    } else {
        vec![input.to_path_buf()]
    };
    let mut texts = Vec::new();
    for file in &files {
        texts.extend(input_texts(file)?);
    }
    if texts.len() > 1 && opts.id.is_some() {
        return Err(Error::Input(format!(
            "--id: {} holds {} files, each named by its file name; leave out --id",
            input.display(),
            texts.len()
        )));
    }
    let mut reports = Vec::new();
    let mut items = Vec::new();
    for input in &texts {
        let (report, profiles) = import_text(input, opts)?;
        reports.push(report);
        items.extend(profiles);
    }
    if opts.selection != Selection::default() && !reports.iter().any(|r| r.format == SoundingFormat::Igra2) {
        return Err(Error::Input(format!(
            "--from, --to and --hours select the soundings of IGRA 2 station files, and {} holds none; leave them out",
            input.display()
        )));
    }
    WindDb::open_or_create(db_dir)?.add_all(items)?;
    Ok(reports)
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
