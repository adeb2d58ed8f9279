//! `wind_db/`: a directory of measured wind profiles with an index.
//!
//! # Format
//!
//! ```text
//! wind_db/
//!   index.csv
//!   ksc_1969-07-16_12z.csv
//!   soundings/72210_2016-05-20_00z.csv
//! ```
//!
//! `index.csv` is a CSV table (header row, `#` comment lines) with one row per profile:
//!
//! | column | required | meaning |
//! | --- | --- | --- |
//! | `id` | yes | unique name of the profile: letters, digits, `.`, `_`, `-`, not starting with `.`, at most 100 characters |
//! | `file` | yes | the profile file, relative to the directory (no absolute paths, no `..`) |
//! | `source` | yes | where the data came from (archive, instrument, URL) — kept with every result |
//! | `site` | no | launch site or station |
//! | `date` | no | date of the measurement, `YYYY-MM-DD` first (e.g. `2016-05-20` or `2016-05-20T00Z`) |
//! | `hour` | no | nominal hour of the measurement, UTC, 0-23 |
//! | `month` | no | month of the measurement, 1-12 (when empty, the month of `date`) |
//! | `notes` | no | free text |
//!
//! Each profile file is in one of the CSV layouts of [`Profile::read_csv`]
//! (`altitude_m,u_mps,v_mps`, `altitude_m,speed_mps,direction_deg` or
//! `altitude_m,wind_mps`), detected by its header. Opening a database checks the index
//! (columns, unique ids, files present); profiles are read by [`WindDb::get`].
//! [`WindDb::add_all`] writes profiles as `altitude_m,u_mps,v_mps` and appends their index
//! rows in one write, which is how imported soundings enter a database: an archive of tens
//! of thousands of soundings goes in at the cost of writing its files, not of rereading the
//! index once per profile. [`WindDb::select`] picks profiles by site, month, hour and date range
//! ([`DbFilter`]), as a `measured` source and `windload availability` do.

use std::collections::HashMap;
use std::io::Write as _;
use std::path::{Component, Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::outdir::{Writers, remove_temporaries};
use crate::table::read::Table;

use super::date::Date;
use super::plausible::SpeedLimit;
use super::profile::Profile;

/// Name of the index file inside a wind_db directory.
pub const INDEX_FILE: &str = "index.csv";

const REQUIRED: [&str; 3] = ["id", "file", "source"];
const OPTIONAL: [&str; 5] = ["site", "date", "hour", "month", "notes"];

/// One row of `index.csv`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DbEntry {
    /// Unique id.
    pub id: String,
    /// Profile file, relative to the database directory.
    pub file: PathBuf,
    /// Where the data came from.
    pub source: String,
    /// Launch site or station (may be empty).
    pub site: String,
    /// Date of the measurement, `YYYY-MM-DD` first (may be empty).
    pub date: String,
    /// Nominal hour of the measurement, UTC.
    pub hour: Option<u8>,
    /// Month of the measurement, 1-12, as the index gives it.
    pub month: Option<u8>,
    /// Free text (may be empty).
    pub notes: String,
}

impl DbEntry {
    /// The month of the measurement: the `month` column, else that of the date.
    pub fn month_of(&self) -> Option<u8> {
        self.month.or_else(|| Date::parse_prefix(&self.date).map(|d| d.month))
    }

    /// The value of index column `name` as written.
    fn field(&self, name: &str) -> String {
        let number = |n: Option<u8>| n.map(|n| n.to_string()).unwrap_or_default();
        match name {
            "id" => self.id.clone(),
            "file" => self.file.display().to_string(),
            "source" => self.source.clone(),
            "site" => self.site.clone(),
            "date" => self.date.clone(),
            "hour" => number(self.hour),
            "month" => number(self.month),
            "notes" => self.notes.clone(),
            _ => String::new(),
        }
    }
}

/// Which profiles of a database to use: every condition given must hold.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DbFilter {
    /// The `site`, exactly.
    pub site: Option<String>,
    /// Months, 1-12 (of [`DbEntry::month_of`]).
    pub months: Option<Vec<u8>>,
    /// First day, inclusive (of the `date` column).
    pub from: Option<Date>,
    /// Last day, inclusive.
    pub to: Option<Date>,
    /// Nominal hours, UTC, 0-23 (of the `hour` column): the 00Z and 12Z soundings of a
    /// station sample different winds, and a launch window is a time of day.
    pub hours: Option<Vec<u8>>,
}

impl DbFilter {
    /// Whether `entry` passes; a profile without a month or date fails a condition on it.
    pub fn keeps(&self, entry: &DbEntry) -> bool {
        let date = Date::parse_prefix(&entry.date);
        self.site.as_ref().is_none_or(|s| *s == entry.site)
            && self.months.as_ref().is_none_or(|ms| entry.month_of().is_some_and(|m| ms.contains(&m)))
            && self.from.is_none_or(|f| date.is_some_and(|d| d >= f))
            && self.to.is_none_or(|t| date.is_some_and(|d| d <= t))
            && self.hours.as_ref().is_none_or(|hs| entry.hour.is_some_and(|h| hs.contains(&h)))
    }

    /// The selection in words, for messages and provenance (`""` when it keeps every
    /// profile).
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if let Some(s) = &self.site {
            parts.push(format!("site = {s:?}"));
        }
        if let Some(m) = &self.months {
            parts.push(format!("months = {m:?}"));
        }
        if let Some(h) = &self.hours {
            parts.push(format!("hours = {h:?}"));
        }
        if let Some(f) = &self.from {
            parts.push(format!("a date from {f}"));
        }
        if let Some(t) = &self.to {
            parts.push(format!("a date up to {t}"));
        }
        parts.join(", ")
    }
}

/// An opened wind_db directory.
#[derive(Debug, Clone)]
pub struct WindDb {
    dir: PathBuf,
    entries: Vec<DbEntry>,
    by_id: HashMap<String, usize>,
}

/// Longest id: its profile file (`<id>.csv`) stays well inside any file system's limit on a
/// name (255 bytes).
const MAX_ID_LEN: usize = 100;

/// An id is also a file name: letters, digits, `.`, `_`, `-`, not starting with `.` (which
/// would make `.`, `..` or a hidden file), and at most [`MAX_ID_LEN`] characters.
fn check_id(id: &str) -> std::result::Result<(), String> {
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')) {
        return Err(format!("id `{id}` must be non-empty and use only letters, digits, `.`, `_` and `-`"));
    }
    if id.starts_with('.') {
        return Err(format!("id `{id}` must not start with `.`; start it with a letter or digit"));
    }
    if id.len() > MAX_ID_LEN {
        return Err(format!("id `{}…` has {} characters; use at most {MAX_ID_LEN}", &id[..20], id.len()));
    }
    Ok(())
}

fn check_relative(file: &Path) -> std::result::Result<(), String> {
    if file.as_os_str().is_empty() || !file.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(format!(
            "file `{}` must be a path relative to the database directory, without `..`",
            file.display()
        ));
    }
    Ok(())
}

impl WindDb {
    /// Open a database: read and check its index.
    pub fn open(dir: &Path) -> Result<WindDb> {
        let index = dir.join(INDEX_FILE);
        let text = crate::io::read_input_text(&index).map_err(|e| {
            Error::reading(format_args!("{} is not a wind_db directory: cannot read {}", dir.display(), index.display()), e)
        })?;
        let table = Table::parse_csv(&index, &text)?;
        table.require_columns(&REQUIRED, &OPTIONAL)?;
        // An optional column the index leaves out reads as empty.
        let column =
            |name: &str| if table.has_column(name) { table.text_column(name) } else { Ok(vec![""; table.len()]) };
        let (id, file, source) = (column("id")?, column("file")?, column("source")?);
        let (site, date, notes) = (column("site")?, column("date")?, column("notes")?);
        let (hour, month) = (column("hour")?, column("month")?);
        let mut db = WindDb { dir: dir.to_path_buf(), entries: Vec::new(), by_id: HashMap::new() };
        let mut lines = HashMap::new();
        for row in 0..table.len() {
            let bad = |msg: String| table.error(row, msg);
            let number = |name: &str, text: &str, range: std::ops::RangeInclusive<u8>| match text {
                "" => Ok(None),
                t => t.parse().ok().filter(|n| range.contains(n)).map(Some).ok_or_else(|| {
                    bad(format!("{name} `{t}`: write a whole number from {} to {}, or leave it empty", range.start(), range.end()))
                }),
            };
            let entry = DbEntry {
                id: id[row].to_string(),
                file: PathBuf::from(file[row]),
                source: source[row].to_string(),
                site: site[row].to_string(),
                date: date[row].to_string(),
                hour: number("hour", hour[row], 0..=23)?,
                month: number("month", month[row], 1..=12)?,
                notes: notes[row].to_string(),
            };
            check_id(&entry.id).map_err(bad)?;
            check_relative(&entry.file).map_err(bad)?;
            if entry.source.is_empty() {
                return Err(bad(format!("id `{}` has an empty `source`; say where the data came from", entry.id)));
            }
            if let Some(first) = lines.insert(entry.id.clone(), table.at(row)) {
                return Err(bad(format!("id `{}` is already used on {first}; ids must be unique", entry.id)));
            }
            if !dir.join(&entry.file).is_file() {
                return Err(bad(format!("id `{}`: file {} does not exist", entry.id, dir.join(&entry.file).display())));
            }
            db.push(entry);
        }
        Ok(db)
    }

    /// Open a database, or start an empty one in `dir` when it has no index yet
    /// (the directory and index are written by the first [`WindDb::add`]).
    pub fn open_or_create(dir: &Path) -> Result<WindDb> {
        if dir.join(INDEX_FILE).exists() {
            WindDb::open(dir)
        } else {
            Ok(WindDb { dir: dir.to_path_buf(), entries: Vec::new(), by_id: HashMap::new() })
        }
    }

    fn push(&mut self, entry: DbEntry) {
        self.by_id.insert(entry.id.clone(), self.entries.len());
        self.entries.push(entry);
    }

    /// The database directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Ids in index order.
    pub fn ids(&self) -> Vec<&str> {
        self.entries.iter().map(|e| e.id.as_str()).collect()
    }

    /// Number of profiles.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the database has no profiles.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The index row of `id`.
    pub fn entry(&self, id: &str) -> Result<&DbEntry> {
        self.by_id.get(id).map(|&i| &self.entries[i]).ok_or_else(|| {
            let shown: Vec<&str> = self.ids().into_iter().take(5).collect();
            let more = if self.len() > shown.len() { ", ..." } else { "" };
            Error::Input(format!(
                "wind_db {} has no profile with id `{id}`; it has {} ids ({}{more})",
                self.dir.display(),
                self.len(),
                shown.join(", ")
            ))
        })
    }

    /// The ids of the profiles `filter` keeps, in index order.
    pub fn select(&self, filter: &DbFilter) -> Vec<&str> {
        self.entries.iter().filter(|e| filter.keeps(e)).map(|e| e.id.as_str()).collect()
    }

    /// Read the profile `id`, refusing a wind above `limit`; its source names the
    /// database, the id and the data's origin.
    pub fn get(&self, id: &str, limit: SpeedLimit) -> Result<Profile> {
        let entry = self.entry(id)?;
        let mut profile = Profile::read_csv(&self.dir.join(&entry.file), limit)?;
        profile.source = format!("wind_db {} id {id} ({})", self.dir.display(), entry.source);
        Ok(profile)
    }

    /// Add a profile: write it to `entry.file` (east/north or in-plane CSV) and append
    /// its row to the index. Refuses an id already present or a file that exists.
    pub fn add(&mut self, entry: DbEntry, profile: &Profile) -> Result<()> {
        self.add_all(vec![(entry, profile.clone())])
    }

    /// Add profiles: check every entry first (ids new and unique, files new and relative,
    /// a source each), so that a refusal adds nothing; then write the profile files and
    /// append all their rows to the index in one write. Rows are written in the index's
    /// own column order; an index without a column that an entry fills (an older one
    /// without `hour` or `month`) is refused, naming the column, rather than the value
    /// dropped.
    pub fn add_all(&mut self, items: Vec<(DbEntry, Profile)>) -> Result<()> {
        let index = self.dir.join(INDEX_FILE);
        let bad = |msg: String| Error::Input(format!("cannot add to wind_db {}: {msg}", self.dir.display()));
        let mut new_ids = HashMap::new();
        let mut new_files = HashMap::new();
        for (entry, _) in &items {
            check_id(&entry.id).map_err(bad)?;
            check_relative(&entry.file).map_err(bad)?;
            if entry.source.is_empty() {
                return Err(bad(format!("id `{}` needs a non-empty source", entry.id)));
            }
            if self.by_id.contains_key(&entry.id) || new_ids.insert(entry.id.as_str(), ()).is_some() {
                return Err(bad(format!("id `{}` is already in the index; choose another id", entry.id)));
            }
            let path = self.dir.join(&entry.file);
            if new_files.insert(path.clone(), ()).is_some() || path.exists() {
                return Err(bad(format!("{} already exists; choose another file name", path.display())));
            }
        }
        let (headers, mut text) = if index.exists() {
            let old = std::fs::read_to_string(&index).map_err(|e| Error::writing(&index, e))?;
            let table = Table::parse_csv(&index, &old)?;
            let newline = if !old.is_empty() && !old.ends_with('\n') { b"\n".to_vec() } else { Vec::new() };
            (table.headers, newline)
        } else {
            let headers: Vec<String> = REQUIRED.iter().chain(&OPTIONAL).map(|h| h.to_string()).collect();
            let line = format!("{}\n", headers.join(","));
            (headers, line.into_bytes())
        };
        for (entry, _) in &items {
            if let Some(name) = OPTIONAL.iter().find(|&&name| !headers.iter().any(|h| h == name) && !entry.field(name).is_empty()) {
                return Err(bad(format!(
                    "its index has no column `{name}`, which id `{}` fills; add `{name}` to the header line of {} \
                     (the columns are {},{})",
                    entry.id,
                    index.display(),
                    REQUIRED.join(","),
                    OPTIONAL.join(",")
                )));
            }
        }
        // An import killed while writing left its temporary files; a live one's stay.
        remove_temporaries(&self.dir, Writers::Dead);
        let mut made = std::collections::HashSet::new();
        let mut rows = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
        for (entry, profile) in &items {
            let path = self.dir.join(&entry.file);
            if let Some(parent) = path.parent().filter(|p| made.insert(p.to_path_buf())) {
                std::fs::create_dir_all(parent).map_err(|e| Error::writing(parent, e))?;
            }
            profile.write_csv(&path)?;
            rows.write_record(headers.iter().map(|h| entry.field(h))).map_err(|e| Error::writing(&index, e))?;
        }
        text.extend(rows.into_inner().map_err(|e| Error::writing(&index, e.into_error()))?);
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&index)
            .and_then(|mut f| f.write_all(&text))
            .map_err(|e| Error::writing(&index, e))?;
        for (entry, _) in items {
            self.push(entry);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::Components;

    fn write(dir: &Path, name: &str, text: &str) {
        std::fs::write(dir.join(name), text).unwrap();
    }

    #[test]
    fn opens_gets_and_names_missing_ids() {
        let d = tempfile::tempdir().unwrap();
        write(d.path(), "a.csv", "altitude_m,u_mps,v_mps\n0,1,2\n100,3,4\n");
        write(d.path(), "b.csv", "altitude_m,speed_mps,direction_deg\n0,10,270\n100,10,270\n");
        write(d.path(), INDEX_FILE, "# test db\nid,file,source,site\na,a.csv,\"hand made, 2024\",KSC\nb,b.csv,hand made,\n");
        let db = WindDb::open(d.path()).unwrap();
        assert_eq!(db.ids(), vec!["a", "b"]);
        assert_eq!(db.entry("a").unwrap().source, "hand made, 2024");
        let a = db.get("a", SpeedLimit::default()).unwrap();
        assert_eq!(a.components, Components::Horizontal { east_mps: vec![1.0, 3.0], north_mps: vec![2.0, 4.0] });
        assert!(a.source.contains("id a") && a.source.contains("hand made, 2024"));
        let e = db.get("c", SpeedLimit::default()).unwrap_err().to_string();
        assert!(e.contains("no profile with id `c`") && e.contains("2 ids") && e.contains(&d.path().display().to_string()), "{e}");
    }

    #[test]
    fn refuses_bad_indexes() {
        let d = tempfile::tempdir().unwrap();
        write(d.path(), "a.csv", "altitude_m,wind_mps\n0,1\n100,3\n");
        let err = |index: &str| {
            write(d.path(), INDEX_FILE, index);
            WindDb::open(d.path()).unwrap_err().to_string()
        };
        assert!(err("id,file,source\na,a.csv,x\na,a.csv,y\n").contains("line 3: id `a` is already used on line 2"));
        assert!(err("id,file,source\na,missing.csv,x\n").contains("does not exist"));
        assert!(err("id,file,source\na,../a.csv,x\n").contains("without `..`"));
        assert!(err("id,file,source\na b,a.csv,x\n").contains("id `a b`"));
        assert!(err("id,file\na,a.csv\n").contains("missing column `source`"));
        assert!(err("id,file,source,station\na,a.csv,x,y\n").contains("unknown column `station`"));
        assert!(WindDb::open(&d.path().join("nowhere")).unwrap_err().to_string().contains("not a wind_db"));
    }

    #[test]
    fn selects_by_site_month_and_date() {
        let d = tempfile::tempdir().unwrap();
        write(d.path(), "a.csv", "altitude_m,wind_mps\n0,1\n100,3\n");
        let index = "id,file,source,site,date,hour,month\n\
            dec,a.csv,x,KSC,1995-12-15,0,12\n\
            jan,a.csv,x,KSC,1996-01-10T12Z,12,\n\
            jul,a.csv,x,KSC,1996-07-04,0,7\n\
            far,a.csv,x,VAN,1996-01-20,,1\n\
            undated,a.csv,x,KSC,,,\n";
        write(d.path(), INDEX_FILE, index);
        let db = WindDb::open(d.path()).unwrap();
        let months = |m: &[u8]| DbFilter { months: Some(m.to_vec()), ..DbFilter::default() };
        assert_eq!(db.select(&months(&[12, 1, 2])), ["dec", "jan", "far"]);
        let ksc = DbFilter { site: Some("KSC".into()), from: Date::new(1996, 1, 1), ..months(&[12, 1, 2]) };
        assert_eq!(db.select(&ksc), ["jan"]);
        assert_eq!(db.select(&DbFilter { to: Date::new(1996, 1, 10), ..DbFilter::default() }), ["dec", "jan"]);
        // By hour: a profile without one is left out.
        let noon = DbFilter { hours: Some(vec![12]), ..DbFilter::default() };
        assert_eq!(db.select(&noon), ["jan"]);
        assert_eq!(db.select(&DbFilter { hours: Some(vec![0, 12]), ..DbFilter::default() }), ["dec", "jan", "jul"]);
        assert_eq!(
            DbFilter { site: Some("KSC".into()), from: Date::new(1996, 1, 1), ..noon }.describe(),
            "site = \"KSC\", hours = [12], a date from 1996-01-01"
        );
        assert_eq!(db.select(&DbFilter::default()).len(), 5);
        write(d.path(), INDEX_FILE, &index.replace(",0,7", ",0,13"));
        let e = WindDb::open(d.path()).unwrap_err().to_string();
        assert!(e.contains("line 4: month `13`: write a whole number from 1 to 12"), "{e}");
    }

    #[test]
    fn add_all_refuses_before_writing_anything() {
        let d = tempfile::tempdir().unwrap();
        let mut db = WindDb::open_or_create(d.path()).unwrap();
        let p = Profile::from_speed_direction(vec![0.0, 500.0], &[3.0, 7.5], &[90.0, 135.0], "sonde".into());
        let entry = |id: &str| DbEntry { id: id.into(), file: format!("s/{id}.csv").into(), source: "x".into(), ..DbEntry::default() };
        let e = db.add_all(vec![(entry("a"), p.clone()), (entry("a"), p.clone())]).unwrap_err().to_string();
        assert!(e.contains("id `a` is already in the index"), "{e}");
        assert!(!d.path().join("s").exists() && !d.path().join(INDEX_FILE).exists());
        // An index without `month`: an entry that fills it is refused, naming the column.
        write(d.path(), "z.csv", "altitude_m,wind_mps\n0,1\n100,3\n");
        write(d.path(), INDEX_FILE, "id,file,source,date\nz,z.csv,x,\n");
        let mut db = WindDb::open(d.path()).unwrap();
        let dated = DbEntry { date: "1996-01-10".into(), month: Some(1), ..entry("b") };
        let e = db.add(dated, &p).unwrap_err().to_string();
        assert!(e.contains("no column `month`, which id `b` fills"), "{e}");
        db.add(DbEntry { date: "1996-01-10".into(), ..entry("c") }, &p).unwrap();
        assert_eq!(std::fs::read_to_string(d.path().join(INDEX_FILE)).unwrap(), "id,file,source,date\nz,z.csv,x,\nc,s/c.csv,x,1996-01-10\n");
    }

    #[test]
    fn add_writes_profile_and_index() {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path().join("db");
        let mut db = WindDb::open_or_create(&dir).unwrap();
        let p = Profile::from_speed_direction(vec![0.0, 500.0], &[3.0, 7.5], &[90.0, 135.0], "sonde".into());
        let entry = |id: &str| DbEntry {
            id: id.into(),
            file: PathBuf::from(format!("s/{id}.csv")),
            source: "UWyo, station 72210".into(),
            ..DbEntry::default()
        };
        db.add(entry("one"), &p).unwrap();
        db.add(entry("two"), &p).unwrap();
        assert!(db.add(entry("two"), &p).unwrap_err().to_string().contains("already in the index"));
        let back = WindDb::open(&dir).unwrap();
        assert_eq!(back.ids(), vec!["one", "two"]);
        assert_eq!(back.entry("two").unwrap(), &entry("two"));
        assert_eq!(back.get("one", SpeedLimit::default()).unwrap().components, p.components);
    }
}
