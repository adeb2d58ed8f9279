//! Import of University of Wyoming radiosonde soundings in the `TEXT:LIST` layout.
//!
//! The layout is a fixed-width table between dashed separator lines:
//!
//! ```text
//! -----------------------------------------------------------------------------
//!    PRES   HGHT   TEMP   DWPT   RELH   MIXR   DRCT   SKNT   THTA   THTE   THTV
//!     hPa     m      C      C      %    g/kg    deg   knot     K      K      K
//! -----------------------------------------------------------------------------
//!  1000.0     -7
//!   959.0    345   22.2   19.0     82  14.64    160     18  298.9  341.8  301.5
//! ```
//!
//! Fields are right-aligned under their header names and may be blank (the first row
//! above has no wind), so columns are located by the header's character positions, not by
//! splitting on spaces: column *i* spans the characters after the end of header name *i−1*
//! up to the end of name *i*. Only `HGHT` (m, geopotential height), `DRCT` (degrees, the
//! direction the wind blows from) and `SKNT` (knots) are used; their units are checked on
//! the units line. One knot is exactly 1852/3600 m/s. A row with a blank height, direction
//! or speed is skipped and counted in the [`UwyoReport`]; any other non-number is an error
//! naming the line, and so is a speed above the limit ([`SpeedLimit`]). The table ends at
//! a blank line, a dashed line or a text line (such as `</PRE>` or `Station information`),
//! and a file with a second sounding is refused, so one
//! file is one profile. The profile is converted to east/north components,
//! `u = −S sin(dir)`, `v = −S cos(dir)`, and can be written with [`Profile::write_csv`].
//! A sounding rarely reaches the altitudes of maximum dynamic pressure: the report gives
//! its altitude range, and [`crate::wind::Coverage`] says what is done above it.

use std::fmt;
use std::path::Path;

use crate::error::{Error, Result};
use crate::table::read::{check_increasing, At};

use super::plausible::SpeedLimit;
use super::profile::Profile;

/// Metres per second in one knot (exact: one nautical mile is 1852 m).
pub const MPS_PER_KNOT: f64 = 1852.0 / 3600.0;

/// What the importer did with a sounding's rows.
#[derive(Debug, Clone, PartialEq)]
pub struct UwyoReport {
    /// Data rows in the table.
    pub rows_read: usize,
    /// Rows that became profile points.
    pub rows_used: usize,
    /// Line numbers of rows skipped because the direction or speed is blank.
    pub skipped_no_wind_lines: Vec<u64>,
    /// Line numbers of rows skipped because the height is blank (but the wind is not).
    pub skipped_no_height_lines: Vec<u64>,
    /// Lowest and highest altitude of the profile, m.
    pub altitude_range_m: (f64, f64),
}

/// The levels of a sounding that become its profile, with its report: the one place a
/// sounding reader's level is judged, so that every archive format skips, counts and
/// refuses the same levels. A level without a direction or speed, or without a height, is
/// skipped and counted; one with a direction outside [0, 360], a negative speed or a speed
/// above the limit is refused.
pub(crate) struct Levels {
    altitude_m: Vec<f64>,
    speed_mps: Vec<f64>,
    from_deg: Vec<f64>,
    /// Where each kept level came from.
    pub(crate) at: Vec<At>,
    report: UwyoReport,
}

impl Levels {
    /// No levels yet, of a sounding with `rows_read` level rows.
    pub(crate) fn new(rows_read: usize) -> Levels {
        let report = UwyoReport {
            rows_read,
            rows_used: 0,
            skipped_no_wind_lines: Vec::new(),
            skipped_no_height_lines: Vec::new(),
            altitude_range_m: (f64::NAN, f64::NAN),
        };
        Levels { altitude_m: Vec::new(), speed_mps: Vec::new(), from_deg: Vec::new(), at: Vec::new(), report }
    }

    /// The level on `line` of `path` (at `at` in messages): its height (m), the direction
    /// the wind blows from (deg) and its speed (m/s), each `None` where the row has none.
    /// `bad` is the reader's message for a direction or speed out of range, in the file's
    /// own columns and units.
    pub(crate) fn push(
        &mut self,
        path: &Path,
        (at, line): (At, u64),
        [height_m, from_deg, speed_mps]: [Option<f64>; 3],
        limit: SpeedLimit,
        bad: impl FnOnce() -> Error,
    ) -> Result<()> {
        match (height_m, from_deg, speed_mps) {
            (_, None, _) | (_, _, None) => self.report.skipped_no_wind_lines.push(line),
            (None, _, _) => self.report.skipped_no_height_lines.push(line),
            (Some(h), Some(d), Some(s)) => {
                if !(0.0..=360.0).contains(&d) || s < 0.0 {
                    return Err(bad());
                }
                limit.check_level(path, at, h, s)?;
                self.altitude_m.push(h);
                self.from_deg.push(d);
                self.speed_mps.push(s);
                self.at.push(at);
            }
        }
        Ok(())
    }

    /// The heights kept, m.
    pub(crate) fn altitude_m(&self) -> &[f64] {
        &self.altitude_m
    }

    /// The profile of the kept levels (at least one), named `source`, and the report.
    pub(crate) fn into_profile(self, source: String) -> (Profile, UwyoReport) {
        let Levels { altitude_m, speed_mps, from_deg, mut report, .. } = self;
        report.rows_used = altitude_m.len();
        report.altitude_range_m = (altitude_m[0], altitude_m[altitude_m.len() - 1]);
        (Profile::from_speed_direction(altitude_m, &speed_mps, &from_deg, source), report)
    }
}

impl fmt::Display for UwyoReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} rows read, {} used, {} skipped without wind, {} skipped without height; altitudes {}-{} m",
            self.rows_read,
            self.rows_used,
            self.skipped_no_wind_lines.len(),
            self.skipped_no_height_lines.len(),
            self.altitude_range_m.0,
            self.altitude_range_m.1
        )
    }
}

/// Read a `TEXT:LIST` sounding file, refusing a wind above `limit`.
pub fn read_text_list(path: &Path, limit: SpeedLimit) -> Result<(Profile, UwyoReport)> {
    let text = crate::io::read_input_text(path)
        .map_err(|e| Error::reading(format_args!("{}: cannot read the sounding", path.display()), e))?;
    parse_text_list(path, &text, limit)
}

/// A dashed separator line, possibly after HTML tags (`<PRE>-----`).
fn is_separator(line: &str) -> bool {
    let t = line.trim();
    let t = t.rsplit('>').next().unwrap_or(t);
    t.len() >= 10 && t.bytes().all(|b| b == b'-')
}

/// Byte spans of the columns named on a header line: (name, start, end).
fn column_spans(header: &str) -> Vec<(&str, usize, usize)> {
    let mut spans = Vec::new();
    let mut prev_end = 0;
    let bytes = header.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b' ' {
            i += 1;
            continue;
        }
        let start = i;
        while i < bytes.len() && bytes[i] != b' ' {
            i += 1;
        }
        spans.push((&header[start..i], prev_end, i));
        prev_end = i;
    }
    spans
}

/// The trimmed text of a line in the byte span `[start, end)` (short lines give blanks).
fn field(line: &str, start: usize, end: usize) -> &str {
    let end = end.min(line.len());
    if start >= end { "" } else { line[start..end].trim() }
}

/// Whether `text` reads as a `TEXT:LIST` sounding: some line is its header, with `PRES`
/// and `HGHT`.
pub fn is_text_list(text: &str) -> bool {
    text.lines().any(is_header)
}

fn is_header(line: &str) -> bool {
    let names: Vec<&str> = line.split_whitespace().collect();
    names.contains(&"PRES") && names.contains(&"HGHT")
}

/// A file cut short (a download broken off) ends inside its last data row, without a
/// final newline, before the header's last column ends: its last values would be read
/// wrong (a speed `9` for `90`). A complete row with no newline after it, as the service
/// may serve, is accepted. `rows` start at line `first` (0-based).
fn check_last_row_complete(path: &Path, text: &str, rows: &[&str], first: usize, spans: &[(&str, usize, usize)]) -> Result<()> {
    let (Some(last), Some(&(_, _, width))) = (rows.last(), spans.last()) else { return Ok(()) };
    if text.ends_with('\n') || first + rows.len() != text.lines().count() || last.len() >= width {
        return Ok(());
    }
    let cut = spans.iter().find(|&&(_, _, end)| last.len() < end).map_or("", |s| s.0);
    Err(Error::in_file(
        path,
        Some((first + rows.len()) as u64),
        format!(
            "the file ends inside this row, in column {cut} ({} of the header's {width} characters, no final \
             newline): it looks cut off; download the sounding again",
            last.len()
        ),
    ))
}

/// Parse a `TEXT:LIST` sounding (`path` is for messages and the profile's source).
pub fn parse_text_list(path: &Path, text: &str, limit: SpeedLimit) -> Result<(Profile, UwyoReport)> {
    let lines: Vec<&str> = text.lines().collect();
    if let Some(n) = lines.iter().position(|l| !l.is_ascii()) {
        return Err(Error::in_file(path, Some(n as u64 + 1), "non-ASCII text: a TEXT:LIST table is plain ASCII"));
    }
    let header_at = lines.iter().position(|l| is_header(l)).ok_or_else(|| {
        Error::in_file(path, None, "no header line with PRES and HGHT: this is not a University of Wyoming TEXT:LIST sounding")
    })?;
    let header = lines[header_at];
    let spans = column_spans(header);
    let span_of = |name: &str| spans.iter().find(|s| s.0 == name).map(|&(_, a, b)| (a, b));
    let units_line = lines.get(header_at + 1).copied().unwrap_or("");
    let mut cols = [(0, 0); 3];
    for (slot, (name, unit)) in cols.iter_mut().zip([("HGHT", "m"), ("DRCT", "deg"), ("SKNT", "knot")]) {
        let (a, b) = span_of(name).ok_or_else(|| {
            Error::in_file(path, Some(header_at as u64 + 1), format!("the header has no {name} column (it has {})", header.trim()))
        })?;
        let found = field(units_line, a, b);
        if found != unit {
            return Err(Error::in_file(
                path,
                Some(header_at as u64 + 2),
                format!("column {name} has unit `{found}`; the importer reads {name} in `{unit}`"),
            ));
        }
        *slot = (a, b);
    }
    if !lines.get(header_at + 2).is_some_and(|l| is_separator(l)) {
        return Err(Error::in_file(path, Some(header_at as u64 + 3), "expected a dashed line after the units line"));
    }
    let body = header_at + 3;
    let end = lines[body..]
        .iter()
        .position(|l| {
            let t = l.trim_start();
            t.is_empty() || is_separator(l) || t.starts_with('<') || t.starts_with(|c: char| c.is_ascii_alphabetic())
        })
        .map_or(lines.len(), |k| body + k);
    if let Some(k) = lines[end..].iter().position(|l| is_header(l)) {
        return Err(Error::in_file(
            path,
            Some((end + k) as u64 + 1),
            format!(
                "a second sounding starts here (the first is on lines {}-{}); put one sounding in each file",
                header_at + 1,
                end
            ),
        ));
    }
    check_last_row_complete(path, text, &lines[body..end], body, &spans)?;
    let mut levels = Levels::new(end - body);
    for (k, line) in lines[body..end].iter().enumerate() {
        let line_no = (body + k) as u64 + 1;
        let mut values = [None; 3];
        for (v, (&(a, b), name)) in values.iter_mut().zip(cols.iter().zip(["HGHT", "DRCT", "SKNT"])) {
            let f = field(line, a, b);
            if !f.is_empty() {
                let x: f64 = f.parse().ok().filter(|x: &f64| x.is_finite()).ok_or_else(|| {
                    Error::in_file(path, Some(line_no), format!("column {name}: `{f}` is not a number"))
                })?;
                *v = Some(x);
            }
        }
        let [h, d, s] = values;
        let bad = || {
            let (d, s) = (d.unwrap_or_default(), s.unwrap_or_default());
            let message = format!("wind DRCT {d} deg, SKNT {s} knot: the direction must be in [0, 360] and the speed ≥ 0");
            Error::in_file(path, Some(line_no), message)
        };
        levels.push(path, (At::Line(line_no), line_no), [h, d, s.map(|s| s * MPS_PER_KNOT)], limit, bad)?;
    }
    let altitude_m = levels.altitude_m();
    if altitude_m.len() < 2 {
        return Err(Error::in_file(
            path,
            None,
            format!("the sounding has {} rows with height and wind; a profile needs at least two", altitude_m.len()),
        ));
    }
    check_increasing(path, "HGHT", altitude_m, |i| levels.at[i])?;
    Ok(levels.into_profile(format!("{} (UWyo TEXT:LIST)", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::Components;

    const SAMPLE: &str = "../shared/wind_samples/uwyo_text_list_sample.txt";

    #[test]
    fn reproduces_the_sample_sounding() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(SAMPLE);
        if !path.exists() {
            println!("skipped: the UWyo sample {} is absent", path.display());
            return;
        }
        let (profile, report) = read_text_list(&path, SpeedLimit::default()).unwrap();
        assert_eq!(report.rows_read, 31);
        assert_eq!(report.rows_used, 30);
        assert_eq!(report.skipped_no_wind_lines, vec![5]); // 1000.0 hPa, -7 m: no wind
        assert!(report.skipped_no_height_lines.is_empty());
        assert_eq!(report.altitude_range_m, (345.0, 10058.0));
        let Components::Horizontal { east_mps, north_mps } = &profile.components else { panic!("horizontal expected") };
        // Worked by hand: S = SKNT·1852/3600, u = −S sin(DRCT), v = −S cos(DRCT).
        // 345 m, 160°, 18 kt: S = 9.26 m/s, u = −9.26·0.342020 = −3.167107, v = 9.26·0.939693 = 8.701554.
        // 5670 m, 225°, 36 kt: S = 18.52 m/s, u = v = 18.52/√2 = 13.095618.
        // 10058 m, 250°, 70 kt: S = 36.011111 m/s, u = 36.011111·0.939693 = 33.839375, v = 36.011111·0.342020 = 12.316525.
        let expect = [(345.0, -3.1671065271956937, 8.70155366847751), (5670.0, 13.095617587574859, 13.095617587574862), (10058.0, 33.83937537741255, 12.316525383538798)];
        for (h, u, v) in expect {
            let i = profile.altitude_m.iter().position(|&a| a == h).unwrap();
            assert!((east_mps[i] - u).abs() < 1e-9 && (north_mps[i] - v).abs() < 1e-9, "{h} m: {} {}", east_mps[i], north_mps[i]);
        }
        assert_eq!(profile.altitude_m[..3], [345.0, 610.0, 671.0]);
    }

    const HEAD: &str = "\
<H2>00000 Test</H2><PRE>-----------------------------------------------------------------------------
   PRES   HGHT   TEMP   DWPT   RELH   MIXR   DRCT   SKNT   THTA   THTE   THTV
    hPa     m      C      C      %    g/kg    deg   knot     K      K      K 
-----------------------------------------------------------------------------
";

    /// A data row with each field right-aligned in the sample's 7-character columns.
    fn row(fields: &[&str]) -> String {
        fields.iter().map(|f| format!("{f:>7}")).collect::<String>() + "\n"
    }

    #[test]
    fn blank_fields_are_found_by_position() {
        // Line 6 has a speed but no direction; line 8 has no height.
        let text = [
            HEAD.to_string(),
            row(&["959.0", "345", "22.2", "19.0", "82", "14.64", "160", "18", "298.9", "341.8", "301.5"]),
            row(&["931.3", "610", "20.2", "17.5", "84", "13.66", "", "40", "299.4"]),
            row(&["925.0", "671", "", "", "", "", "180", "10"]),
            row(&["900.0", "", "", "", "", "", "180", "10"]),
            "</PRE><H3>Station information and sounding indices</H3>\n".into(),
        ]
        .concat();
        let (p, r) = parse_text_list(Path::new("s.txt"), &text, SpeedLimit::default()).unwrap();
        assert_eq!(p.altitude_m, vec![345.0, 671.0]);
        assert_eq!((r.rows_read, r.rows_used), (4, 2));
        assert_eq!(r.skipped_no_wind_lines, vec![6]);
        assert_eq!(r.skipped_no_height_lines, vec![8]);
        let Components::Horizontal { north_mps, .. } = &p.components else { panic!() };
        assert!((north_mps[1] - 10.0 * MPS_PER_KNOT).abs() < 1e-12); // from the south: toward the north
    }

    #[test]
    fn refuses_bad_soundings() {
        let err = |t: &str| parse_text_list(Path::new("s.txt"), t, SpeedLimit::default()).unwrap_err().to_string();
        let wind_row = |h: &str, d: &str| row(&["959.0", h, "", "", "", "", d, "18"]);
        let e = err(&[HEAD.into(), wind_row("345", "1x0"), wind_row("610", "160")].concat());
        assert!(e.contains("line 5") && e.contains("DRCT") && e.contains("1x0"), "{e}");
        let e = err(&[HEAD.into(), wind_row("345", "160"), wind_row("300", "160")].concat());
        assert!(e.contains("line 6") && e.contains("decreases"), "{e}");
        let e = err(&[HEAD.into(), wind_row("345", "160"), "\n".into(), HEAD.into()].concat());
        assert!(e.contains("second sounding"), "{e}");
        let e = err(&[HEAD.into(), wind_row("345", "400"), wind_row("610", "160")].concat());
        assert!(e.contains("line 5") && e.contains("400"), "{e}");
        assert!(err("hello\n").contains("not a University of Wyoming"));
        // 300 knots is 154 m/s, above the limit: refused on its line.
        let e = err(&[HEAD.into(), wind_row("345", "160"), row(&["959.0", "610", "", "", "", "", "160", "300"])].concat());
        assert!(e.contains("s.txt, line 6: a horizontal wind of 1.5433e2 m/s at 610 m"), "{e}");
        let e = err(&HEAD.replace("   knot", "    m/s"));
        assert!(e.contains("unit `m/s`"), "{e}");
    }
}
