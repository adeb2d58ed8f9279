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
//! | `date` | no | date and time of the measurement, e.g. `2016-05-20T00Z` |
//! | `notes` | no | free text |
//!
//! Each profile file is in one of the CSV layouts of [`Profile::read_csv`]
//! (`altitude_m,u_mps,v_mps`, `altitude_m,speed_mps,direction_deg` or
//! `altitude_m,wind_mps`), detected by its header. Opening a database checks the index
//! (columns, unique ids, files present); profiles are read by [`WindDb::get`].
//! [`WindDb::add`] writes a profile as `altitude_m,u_mps,v_mps` and appends its index row,
//! which is how imported soundings enter a database.

use std::collections::HashMap;
use std::io::Write as _;
use std::path::{Component, Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::outdir::{Writers, remove_temporaries};
use crate::table::read::Table;

use super::plausible::SpeedLimit;
use super::profile::Profile;

/// Name of the index file inside a wind_db directory.
pub const INDEX_FILE: &str = "index.csv";

const REQUIRED: [&str; 3] = ["id", "file", "source"];
const OPTIONAL: [&str; 3] = ["site", "date", "notes"];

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
    /// Date and time of the measurement (may be empty).
    pub date: String,
    /// Free text (may be empty).
    pub notes: String,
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
        let mut db = WindDb { dir: dir.to_path_buf(), entries: Vec::new(), by_id: HashMap::new() };
        let mut lines = HashMap::new();
        for row in 0..table.len() {
            let entry = DbEntry {
                id: id[row].to_string(),
                file: PathBuf::from(file[row]),
                source: source[row].to_string(),
                site: site[row].to_string(),
                date: date[row].to_string(),
                notes: notes[row].to_string(),
            };
            let bad = |msg: String| table.error(row, msg);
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
        let index = self.dir.join(INDEX_FILE);
        let bad = |msg: String| Error::Input(format!("cannot add to wind_db {}: {msg}", self.dir.display()));
        check_id(&entry.id).map_err(bad)?;
        check_relative(&entry.file).map_err(bad)?;
        if entry.source.is_empty() {
            return Err(bad(format!("id `{}` needs a non-empty source", entry.id)));
        }
        if self.by_id.contains_key(&entry.id) {
            return Err(bad(format!("id `{}` is already in the index; choose another id", entry.id)));
        }
        let path = self.dir.join(&entry.file);
        if path.exists() {
            return Err(bad(format!("{} already exists; choose another file name", path.display())));
        }
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::writing(parent, e))?;
        }
        // An import killed while writing left its temporary files; a live one's stay.
        remove_temporaries(&self.dir, Writers::Dead);
        profile.write_csv(&path)?;
        let mut row = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
        let fields = [&entry.id, &entry.file.display().to_string(), &entry.source, &entry.site, &entry.date, &entry.notes];
        row.write_record(fields).map_err(|e| Error::writing(&index, e))?;
        let row = row.into_inner().map_err(|e| Error::writing(&index, e.into_error()))?;
        let mut text = Vec::new();
        if index.exists() {
            // The row is written with every column; an index with other columns (a
            // hand-written one) is left as it is rather than rewritten.
            let old = std::fs::read_to_string(&index).map_err(|e| Error::writing(&index, e))?;
            let table = Table::parse_csv(&index, &old)?;
            if table.headers != [&REQUIRED[..], &OPTIONAL[..]].concat() {
                return Err(bad(format!(
                    "its index has other columns ({}); adding needs the full header {},{}",
                    crate::table::read::header_text(&table.headers),
                    REQUIRED.join(","),
                    OPTIONAL.join(",")
                )));
            }
            if !old.is_empty() && !old.ends_with('\n') {
                text.push(b'\n');
            }
        } else {
            text.extend_from_slice(format!("{},{}\n", REQUIRED.join(","), OPTIONAL.join(",")).as_bytes());
        }
        text.extend_from_slice(&row);
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&index)
            .and_then(|mut f| f.write_all(&text))
            .map_err(|e| Error::writing(&index, e))?;
        self.push(entry);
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
