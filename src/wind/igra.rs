//! Import of NOAA's Integrated Global Radiosonde Archive, version 2 (IGRA 2): one text
//! file per station holding all its soundings, one after another.
//!
//! Each sounding is a header line followed by its level lines, both fixed-width (columns
//! counted from 1, as the archive's own format description counts them):
//!
//! ```text
//! #USM00072210 2016 05 20 00 2315   52 ncdc-gts ncdc-gts  275392  -822903
//! 21 -9999 101100B   13B  242B-9999 -9999   160    93
//! 10 -9999 100000   108   230B-9999    15   165   206
//! ```
//!
//! | field | columns | meaning |
//! | --- | --- | --- |
//! | `#` | 1 | a header line |
//! | station | 2-12 | the IGRA station id (country, network, WMO number) |
//! | year, month, day | 14-17, 19-20, 22-23 | the nominal date (UTC) |
//! | hour | 25-26 | the nominal hour (UTC), `99` when not known |
//! | levels | 33-36 | the number of level lines that follow |
//! | geopotential height | 17-21 of a level line | m |
//! | wind direction | 41-45 | degrees the wind blows from |
//! | wind speed | 47-51 | tenths of m/s |
//!
//! A value of `-9999` is missing and `-8888` was removed by the archive's quality control;
//! a flag letter may stand just after a height (column 22), which is not read. A level
//! without height, direction or speed is skipped and counted in its profile's
//! [`UwyoReport`] (the report the Wyoming importers give; its line numbers are the
//! station file's). Heights are geopotential metres, as in every sounding windload reads.
//!
//! A sounding becomes one profile, `u = −S sin(dir)`, `v = −S cos(dir)`, through
//! [`Profile::from_speed_direction`] like every importer. A sounding with fewer than two
//! usable levels, with heights that do not increase, or with the station, date and hour of
//! an earlier one is skipped with its reason in [`IgraFile::skipped`]: a decades-long
//! archive always has such soundings, and one of them must not stop the rest. What is not
//! the format (a header or level line of the wrong length, a non-number where a number
//! stands, fewer level lines than the header announces, a direction outside 0-360°) is an
//! error naming the line. [`Selection`] keeps soundings by date range and nominal hour.

use std::collections::HashMap;
use std::path::Path;

use crate::error::{Error, Result};
use crate::table::read::At;

use super::date::Date;
use super::plausible::SpeedLimit;
use super::profile::Profile;
use super::uwyo::{Levels, UwyoReport};

/// Characters of a header line up to the end of its level count (columns 1-36).
const HEADER_LEN: usize = 36;
/// Characters of a level line up to the end of its wind speed (columns 1-51).
const LEVEL_LEN: usize = 51;
/// Codes of a missing value and of a value removed by quality control.
const MISSING: [i32; 2] = [-9999, -8888];

/// Which soundings of a station file to import: every bound given must hold.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Selection {
    /// First day, inclusive.
    pub from: Option<Date>,
    /// Last day, inclusive.
    pub to: Option<Date>,
    /// Nominal hours (UTC) to keep; a sounding of unknown hour is then not kept.
    pub hours: Option<Vec<u8>>,
}

impl Selection {
    /// Whether a sounding of `date` at nominal `hour` is kept.
    pub fn keeps(&self, date: Date, hour: Option<u8>) -> bool {
        self.from.is_none_or(|f| date >= f)
            && self.to.is_none_or(|t| date <= t)
            && self.hours.as_ref().is_none_or(|hs| hour.is_some_and(|h| hs.contains(&h)))
    }
}

/// When and where a sounding was made, from its header line.
#[derive(Debug, Clone, PartialEq)]
pub struct SoundingId {
    /// The IGRA station id.
    pub station: String,
    /// The nominal date.
    pub date: Date,
    /// The nominal hour (UTC), `None` when the archive does not know it.
    pub hour: Option<u8>,
    /// The header's line in the station file.
    pub line: u64,
}

impl SoundingId {
    /// `USM00072210 2016-05-20 00Z` (`99Z` for an unknown hour).
    pub fn label(&self) -> String {
        format!("{} {} {}Z", self.station, self.date, self.hour.map_or("99".into(), |h| format!("{h:02}")))
    }
}

/// A sounding imported as a profile.
#[derive(Debug, Clone, PartialEq)]
pub struct IgraProfile {
    /// Its station, date and hour.
    pub id: SoundingId,
    /// The wind.
    pub profile: Profile,
    /// Its levels: read, used, skipped.
    pub report: UwyoReport,
}

/// A sounding not imported, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct IgraSkipped {
    /// Its station, date and hour.
    pub id: SoundingId,
    /// Why, in words.
    pub reason: String,
}

/// What a station file gave.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IgraFile {
    /// Soundings in the file.
    pub soundings: usize,
    /// Soundings the selection kept.
    pub selected: usize,
    /// The selected soundings that became profiles, in file order.
    pub profiles: Vec<IgraProfile>,
    /// The selected soundings that did not, in file order.
    pub skipped: Vec<IgraSkipped>,
}

/// Whether `text` reads as an IGRA 2 station file: its first line is a header line
/// (`#`, a station id, a four-digit year).
pub fn is_igra(text: &str) -> bool {
    let first = text.lines().next().unwrap_or("").as_bytes();
    first.len() >= HEADER_LEN
        && first[0] == b'#'
        && first[1..12].iter().all(u8::is_ascii_alphanumeric)
        && first[13..17].iter().all(u8::is_ascii_digit)
}

/// The integer in the columns `from..=to` (counted from 1) of `line`, `None` when it is a
/// missing-value code.
fn value(path: &Path, line_no: u64, line: &str, (from, to): (usize, usize), name: &str) -> Result<Option<i32>> {
    let field = line[from - 1..to].trim();
    let v: i32 = field.parse().map_err(|_| {
        Error::in_file(path, Some(line_no), format!("{name} (columns {from}-{to}): `{field}` is not a whole number"))
    })?;
    Ok((!MISSING.contains(&v)).then_some(v))
}

/// Read the header on line `line_no`: the sounding's id and its number of levels.
fn header(path: &Path, line_no: u64, line: &str) -> Result<(SoundingId, usize)> {
    if line.len() < HEADER_LEN {
        return Err(Error::in_file(
            path,
            Some(line_no),
            format!("a header line has {} characters; IGRA 2's has at least {HEADER_LEN} (to the level count)", line.len()),
        ));
    }
    let number = |cols: (usize, usize), name: &str| -> Result<i32> {
        value(path, line_no, line, cols, name)?
            .ok_or_else(|| Error::in_file(path, Some(line_no), format!("{name} (columns {}-{}) is missing", cols.0, cols.1)))
    };
    let (year, month, day) = (number((14, 17), "YEAR")?, number((19, 20), "MONTH")?, number((22, 23), "DAY")?);
    let date = u16::try_from(year)
        .ok()
        .zip(u8::try_from(month).ok().zip(u8::try_from(day).ok()))
        .and_then(|(y, (m, d))| Date::new(y, m, d))
        .ok_or_else(|| Error::in_file(path, Some(line_no), format!("{year:04}-{month:02}-{day:02} is not a date")))?;
    let hour = match number((25, 26), "HOUR")? {
        99 => None,
        h @ 0..=23 => Some(h as u8),
        h => return Err(Error::in_file(path, Some(line_no), format!("HOUR (columns 25-26) {h}: an hour is 0-23, or 99 unknown"))),
    };
    let levels = usize::try_from(number((33, 36), "NUMLEV")?)
        .map_err(|_| Error::in_file(path, Some(line_no), "NUMLEV (columns 33-36) is negative"))?;
    Ok((SoundingId { station: line[1..12].trim().to_string(), date, hour, line: line_no }, levels))
}

/// The levels of one sounding, checked: its profile, or why it is skipped.
fn sounding(
    path: &Path,
    id: &SoundingId,
    first_line: u64,
    lines: &[&str],
    limit: SpeedLimit,
) -> Result<std::result::Result<IgraProfile, String>> {
    let mut levels = Levels::new(lines.len());
    for (k, line) in lines.iter().enumerate() {
        let line_no = first_line + k as u64;
        if line.len() < LEVEL_LEN {
            return Err(Error::in_file(
                path,
                Some(line_no),
                format!("a level line has {} characters; IGRA 2's has at least {LEVEL_LEN} (to the wind speed)", line.len()),
            ));
        }
        let height = value(path, line_no, line, (17, 21), "GPH")?;
        let dir = value(path, line_no, line, (41, 45), "WDIR")?;
        let speed = value(path, line_no, line, (47, 51), "WSPD")?;
        let bad = || {
            let (d, s) = (dir.unwrap_or_default(), speed.unwrap_or_default());
            let message = format!("WDIR {d} deg, WSPD {s} (tenths of m/s): the direction must be in [0, 360] and the speed ≥ 0");
            Error::in_file(path, Some(line_no), message)
        };
        let level = [height.map(f64::from), dir.map(f64::from), speed.map(|s| f64::from(s) / 10.0)];
        levels.push(path, (At::Line(line_no), line_no), level, limit, bad)?;
    }
    let altitude_m = levels.altitude_m();
    let line_of = |i: usize| match levels.at[i] {
        At::Line(l) | At::Row(l) => l,
    };
    if altitude_m.len() < 2 {
        return Ok(Err(format!(
            "{} of its {} levels have height and wind; a profile needs at least two",
            altitude_m.len(),
            lines.len()
        )));
    }
    if let Some(i) = (1..altitude_m.len()).find(|&i| altitude_m[i] <= altitude_m[i - 1]) {
        return Ok(Err(format!(
            "its heights do not increase: {} m on line {} after {} m on line {}",
            altitude_m[i],
            line_of(i),
            altitude_m[i - 1],
            line_of(i - 1)
        )));
    }
    let source = format!("{} (IGRA 2 sounding {}, line {})", path.display(), id.label(), id.line);
    let (profile, report) = levels.into_profile(source);
    Ok(Ok(IgraProfile { id: id.clone(), profile, report }))
}

/// Read an IGRA 2 station file, refusing a wind above `limit`.
pub fn read_igra(path: &Path, select: &Selection, limit: SpeedLimit) -> Result<IgraFile> {
    let text = crate::io::read_input_text(path)
        .map_err(|e| Error::reading(format_args!("{}: cannot read the IGRA 2 station file", path.display()), e))?;
    parse_igra(path, &text, select, limit)
}

/// Parse an IGRA 2 station file (`path` is for messages and the profiles' sources),
/// keeping the soundings `select` keeps and refusing a wind above `limit`.
pub fn parse_igra(path: &Path, text: &str, select: &Selection, limit: SpeedLimit) -> Result<IgraFile> {
    let lines: Vec<&str> = text.lines().collect();
    if let Some(n) = lines.iter().position(|l| !l.is_ascii()) {
        return Err(Error::in_file(path, Some(n as u64 + 1), "non-ASCII text: an IGRA 2 station file is plain ASCII"));
    }
    let mut file = IgraFile::default();
    let mut first_of: HashMap<(String, Date, Option<u8>), u64> = HashMap::new();
    let mut i = 0;
    while i < lines.len() {
        let line_no = i as u64 + 1;
        if lines[i].trim().is_empty() {
            i += 1;
            continue;
        }
        if !lines[i].starts_with('#') {
            return Err(Error::in_file(path, Some(line_no), "expected a sounding's header line, starting with `#`"));
        }
        let (id, n) = header(path, line_no, lines[i])?;
        let body = &lines[i + 1..(i + 1 + n).min(lines.len())];
        if let Some(k) = body.iter().position(|l| l.starts_with('#')).or((body.len() < n).then_some(body.len())) {
            return Err(Error::in_file(
                path,
                Some(line_no),
                format!("the header announces {n} levels, but only {k} level lines follow; the file may be cut off"),
            ));
        }
        file.soundings += 1;
        i += 1 + n;
        if !select.keeps(id.date, id.hour) {
            continue;
        }
        file.selected += 1;
        let key = (id.station.clone(), id.date, id.hour);
        if let Some(&first) = first_of.get(&key) {
            let reason = format!("the sounding on line {first} has the same station, date and hour");
            file.skipped.push(IgraSkipped { id, reason });
            continue;
        }
        first_of.insert(key, line_no);
        match sounding(path, &id, line_no + 1, body, limit)? {
            Ok(profile) => file.profiles.push(profile),
            Err(reason) => file.skipped.push(IgraSkipped { id, reason }),
        }
    }
    if file.soundings == 0 {
        return Err(Error::in_file(path, None, "no soundings: an IGRA 2 station file has header lines starting with `#`"));
    }
    Ok(file)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::Components;

    /// A header line in the archive's columns.
    fn header_line(station: &str, date: (u16, u8, u8), hour: u8, levels: usize) -> String {
        format!("#{station:<11} {:04} {:02} {:02} {hour:02} 2315 {levels:>4} ncdc-gts ncdc-gts  275392  -822903", date.0, date.1, date.2)
    }

    /// A level line: pressure (Pa), height (m), direction (deg), speed (tenths of m/s).
    fn level_line(press: i32, gph: i32, wdir: i32, wspd: i32) -> String {
        format!("10 -9999 {press:>6} {gph:>5}   242B-9999 -9999 {wdir:>5} {wspd:>5}")
    }

    #[test]
    fn level_lines_are_in_the_archive_columns() {
        let l = level_line(100000, 108, 165, 206);
        assert_eq!((l.len(), &l[9..15], &l[16..21], &l[40..45], &l[46..51]), (51, "100000", "  108", "  165", "  206"));
        let h = header_line("USM00072210", (2016, 5, 20), 0, 52);
        assert_eq!((&h[1..12], &h[13..17], &h[24..26], &h[32..36]), ("USM00072210", "2016", "00", "  52"));
    }

    fn file() -> String {
        [
            header_line("USM00072210", (2016, 5, 20), 0, 4),
            level_line(101100, 13, -9999, -9999),
            level_line(100000, 108, 165, 206),
            level_line(92500, -8888, 180, 100),
            level_line(85000, 1500, 270, 155),
            header_line("USM00072210", (2016, 5, 20), 12, 2),
            level_line(100000, 110, 90, 50),
            level_line(85000, -9999, 90, 50),
            header_line("USM00072210", (2016, 12, 1), 12, 2),
            level_line(100000, 110, 0, 0),
            level_line(85000, 1490, 360, 12),
        ]
        .join("\n")
    }

    #[test]
    fn soundings_become_profiles_with_hand_computed_winds() {
        let f = parse_igra(Path::new("x-data.txt"), &file(), &Selection::default(), SpeedLimit::default()).unwrap();
        assert_eq!((f.soundings, f.selected, f.profiles.len()), (3, 3, 2));
        let p = &f.profiles[0];
        assert_eq!(p.id.label(), "USM00072210 2016-05-20 00Z");
        assert_eq!((p.report.rows_read, p.report.rows_used), (4, 2));
        assert_eq!((p.report.skipped_no_wind_lines.clone(), p.report.skipped_no_height_lines.clone()), (vec![2], vec![4]));
        assert_eq!(p.profile.altitude_m, [108.0, 1500.0]);
        let Components::Horizontal { east_mps, north_mps } = &p.profile.components else { panic!("horizontal expected") };
        // By hand: 20.6 m/s from 165°: u = −20.6 sin 165° = −20.6 × 0.25881904510252074 = −5.331672329111927,
        // v = −20.6 cos 165° = 20.6 × 0.9659258262890683 = 19.898072021554807.
        // 15.5 m/s from 270° (a westerly): u = 15.5, v = 0.
        let expect = [(-5.331672329111927, 19.898072021554807), (15.5, 0.0)];
        for (k, (u, v)) in expect.into_iter().enumerate() {
            assert!((east_mps[k] - u).abs() < 1e-9 && (north_mps[k] - v).abs() < 1e-9, "{k}: {} {}", east_mps[k], north_mps[k]);
        }
        assert_eq!(f.skipped.len(), 1);
        assert_eq!(f.skipped[0].id.label(), "USM00072210 2016-05-20 12Z");
        assert!(f.skipped[0].reason.contains("1 of its 2 levels have height and wind"), "{}", f.skipped[0].reason);
        let Components::Horizontal { east_mps, north_mps } = &f.profiles[1].profile.components else { panic!() };
        // 1.2 m/s from 360° (north): toward the south.
        assert!(east_mps[1].abs() < 1e-9 && (north_mps[1] + 1.2).abs() < 1e-9);
    }

    #[test]
    fn selects_by_date_and_hour() {
        let d = |m, day| Date::new(2016, m, day);
        let by = |s: Selection| {
            let f = parse_igra(Path::new("x"), &file(), &s, SpeedLimit::default()).unwrap();
            (f.selected, f.profiles.iter().map(|p| p.id.label()).collect::<Vec<_>>())
        };
        assert_eq!(by(Selection { hours: Some(vec![12]), ..Selection::default() }).0, 2);
        let (n, ids) = by(Selection { from: d(6, 1), to: d(12, 31), hours: Some(vec![0, 12]) });
        assert_eq!((n, ids), (1, vec!["USM00072210 2016-12-01 12Z".to_string()]));
        assert_eq!(by(Selection { to: d(5, 19), ..Selection::default() }).0, 0);
    }

    #[test]
    fn skips_repeats_and_falling_heights_and_refuses_what_is_not_the_format() {
        let repeat = [header_line("A1", (2000, 1, 1), 0, 2), level_line(100000, 100, 90, 10), level_line(90000, 50, 90, 10)];
        let twice = [&repeat[..], &repeat[..]].concat().join("\n");
        let f = parse_igra(Path::new("x"), &twice, &Selection::default(), SpeedLimit::default()).unwrap();
        assert_eq!(f.skipped.len(), 2);
        assert!(f.skipped[0].reason.contains("do not increase: 50 m on line 3 after 100 m on line 2"), "{:?}", f.skipped);
        assert!(f.skipped[1].reason.contains("the sounding on line 1 has the same station"), "{:?}", f.skipped);
        let err = |text: &str| parse_igra(Path::new("x"), text, &Selection::default(), SpeedLimit::default()).unwrap_err().to_string();
        let short = [header_line("A1", (2000, 1, 1), 0, 3), level_line(100000, 100, 90, 10)].join("\n");
        assert!(err(&short).contains("line 1: the header announces 3 levels, but only 1 level lines follow"));
        let bad = [header_line("A1", (2000, 1, 1), 0, 1), level_line(100000, 100, 400, 10)].join("\n");
        assert!(err(&bad).contains("line 2: WDIR 400 deg"));
        let bad = [header_line("A1", (2000, 2, 30), 0, 1), level_line(100000, 100, 40, 10)].join("\n");
        assert!(err(&bad).contains("2000-02-30 is not a date"));
        let bad = [header_line("A1", (2000, 1, 1), 0, 1), level_line(100000, 100, 40, 10).replace("   40", "  4x0")].join("\n");
        assert!(err(&bad).contains("line 2: WDIR (columns 41-45): `4x0` is not a whole number"), "{}", err(&bad));
        assert!(err("").contains("no soundings"));
    }

    /// A level faster than the limit refuses the whole file, naming its line: 200 m/s
    /// (2000 tenths) at the default 150 m/s, and a raised limit lets it through.
    #[test]
    fn a_wind_above_the_limit_is_refused_on_its_line() {
        let text = [header_line("A1", (2000, 1, 1), 0, 2), level_line(100000, 100, 90, 10), level_line(90000, 900, 90, 2000)]
            .join("\n");
        let e = parse_igra(Path::new("x"), &text, &Selection::default(), SpeedLimit::default()).unwrap_err();
        assert!(matches!(e, Error::Input(_)));
        assert!(e.to_string().starts_with("x, line 3: a horizontal wind of 2.0000e2 m/s at 900 m"), "{e}");
        let raised = SpeedLimit::new(250.0, "--max-speed-mps").unwrap();
        assert_eq!(parse_igra(Path::new("x"), &text, &Selection::default(), raised).unwrap().profiles.len(), 1);
    }
}
