//! Import of a University of Wyoming sounding as the current service serves it: CSV with
//! the unit of each column in its name, after an underscore.
//!
//! ```text
//! time,longitude,latitude,pressure_hPa,geopotential height_m,temperature_C,...,wind direction_degree,wind speed_m/s
//! 2024-01-15 00:00:00,-82.4,27.7,1016.0,10,21.4,...,,
//! 2024-01-15 00:00:00,-82.4,27.7,1000.0,146,19.8,...,165,7.2
//! ```
//!
//! It replaced the `TEXT:LIST` page (speeds in knots) and gives speeds in m/s: a reader
//! that kept assuming knots would read every wind 1.94 times too low. So the unit is read
//! from the header, never assumed: `geopotential height` must be in `m`, `wind direction`
//! in degrees (`degree`, `deg`), and `wind speed` in `m/s` or in knots (`knot`, `kt`), each
//! converted accordingly (one knot is 1852/3600 m/s). A speed column whose unit is anything
//! else, or missing, is refused naming the column: a file whose units cannot be told is
//! not read at all. Other columns are not read. Fields may be blank where a level has no
//! wind or no height: such rows are skipped and counted in the [`UwyoReport`], as the
//! `TEXT:LIST` importer does. The file is one sounding (heights must increase); its `time`
//! column, when present, gives the date and hour of the index.

use std::path::Path;

use crate::error::{Error, Result};
use crate::table::read::{check_increasing, header_text, Table};

use super::date::Date;
use super::plausible::SpeedLimit;
use super::profile::Profile;
use super::uwyo::{Levels, UwyoReport, MPS_PER_KNOT};

/// A current-service sounding.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvSounding {
    /// The wind.
    pub profile: Profile,
    /// Its rows: read, used, skipped.
    pub report: UwyoReport,
    /// The date of its first row's `time`, when it has one.
    pub date: Option<Date>,
    /// The hour (UTC) of its first row's `time`, when it has one.
    pub hour: Option<u8>,
}

/// Whether `text` reads as current-service CSV: its header names a `wind speed` column.
pub fn is_uwyo_csv(text: &str) -> bool {
    text.lines().find(|l| !l.trim().is_empty() && !l.starts_with('#')).is_some_and(|header| {
        header.split(',').any(|h| h.trim().starts_with("wind speed"))
    })
}

/// Read a current-service CSV sounding, refusing a wind above `limit`.
pub fn read_uwyo_csv(path: &Path, limit: SpeedLimit) -> Result<CsvSounding> {
    let text = crate::io::read_input_text(path)
        .map_err(|e| Error::reading(format_args!("{}: cannot read the sounding", path.display()), e))?;
    parse_uwyo_csv(path, &text, limit)
}

/// The column named `name_unit` for `name`, with its factor to SI from `units` (the units
/// it may be written in, each with its factor).
fn column<'t>(table: &'t Table, name: &str, units: &[(&str, f64)]) -> Result<(&'t str, f64)> {
    let mut found = table.headers.iter().filter(|h| h.split_once('_').map_or(h.as_str(), |(n, _)| n) == name);
    let (Some(header), None) = (found.next(), found.next()) else {
        let what = if table.has_column(name) || table.headers.iter().any(|h| h.starts_with(name)) {
            format!("more than one `{name}` column")
        } else {
            format!("no `{name}_<unit>` column")
        };
        return Err(Error::in_file(&table.path, None, format!("{what} ({})", header_text(&table.headers))));
    };
    let known = units.iter().map(|(u, _)| format!("`{name}_{u}`")).collect::<Vec<_>>().join(" or ");
    let Some((_, unit)) = header.split_once('_') else {
        return Err(Error::in_file(&table.path, None, format!("column `{header}` has no unit: write it {known}")));
    };
    let factor = units.iter().find(|(u, _)| *u == unit).map(|&(_, f)| f).ok_or_else(|| {
        Error::in_file(
            &table.path,
            None,
            format!("column `{header}`: the unit `{unit}` cannot be told; windload reads {known}"),
        )
    })?;
    Ok((header, factor))
}

/// The date and hour of a `time` field, `2024-01-15 00:00:00` or `2024-01-15T00:00:00Z`.
fn date_hour(time: &str) -> (Option<Date>, Option<u8>) {
    let b = time.as_bytes();
    let hour = (b.len() >= 13 && matches!(b[10], b' ' | b'T') && b[11..13].iter().all(u8::is_ascii_digit))
        .then(|| (b[11] - b'0') * 10 + (b[12] - b'0'))
        .filter(|&h| h < 24);
    (Date::parse_prefix(time), hour)
}

/// Parse a current-service CSV sounding (`path` is for messages and the profile's source),
/// refusing a wind above `limit`.
pub fn parse_uwyo_csv(path: &Path, text: &str, limit: SpeedLimit) -> Result<CsvSounding> {
    let table = Table::parse_csv(path, text)?;
    let (height_col, _) = column(&table, "geopotential height", &[("m", 1.0)])?;
    let (dir_col, _) = column(&table, "wind direction", &[("degree", 1.0), ("deg", 1.0)])?;
    let (speed_col, to_mps) =
        column(&table, "wind speed", &[("m/s", 1.0), ("knot", MPS_PER_KNOT), ("kt", MPS_PER_KNOT)])?;
    let fields = [table.text_column(height_col)?, table.text_column(dir_col)?, table.text_column(speed_col)?];
    let mut levels = Levels::new(table.len());
    for row in 0..table.len() {
        let mut values = [None; 3];
        for (v, (column, name)) in values.iter_mut().zip(fields.iter().zip([height_col, dir_col, speed_col])) {
            let f = column[row];
            if !f.is_empty() {
                let x = f.parse::<f64>().ok().filter(|x| x.is_finite());
                *v = Some(x.ok_or_else(|| table.error(row, format!("column `{name}`: `{f}` is not a number")))?);
            }
        }
        let line = match table.at(row) {
            crate::table::read::At::Line(l) | crate::table::read::At::Row(l) => l,
        };
        let [h, d, s] = values;
        let bad = || {
            let (d, s) = (d.unwrap_or_default(), s.unwrap_or_default());
            table.error(row, format!("`{dir_col}` {d}, `{speed_col}` {s}: the direction must be in [0, 360] and the speed ≥ 0"))
        };
        levels.push(path, (table.at(row), line), [h, d, s.map(|s| s * to_mps)], limit, bad)?;
    }
    let altitude_m = levels.altitude_m();
    if altitude_m.len() < 2 {
        return Err(Error::in_file(
            path,
            None,
            format!("the sounding has {} rows with height and wind; a profile needs at least two", altitude_m.len()),
        ));
    }
    check_increasing(path, height_col, altitude_m, |i| levels.at[i])?;
    let (date, hour) = if table.has_column("time") { date_hour(table.text_column("time")?[0]) } else { (None, None) };
    let source = format!("{} (University of Wyoming CSV)", path.display());
    let (profile, report) = levels.into_profile(source);
    Ok(CsvSounding { profile, report, date, hour })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::Components;

    const HEADER: &str = "time,longitude,latitude,pressure_hPa,geopotential height_m,temperature_C,\
        dew point temperature_C,ice point temperature_C,relative humidity_%,humidity wrt ice_%,mixing ratio_g/kg,\
        wind direction_degree,wind speed_m/s";

    fn sounding(speed_header: &str) -> String {
        let header = HEADER.replace("wind speed_m/s", speed_header);
        format!(
            "{header}\n\
             2024-01-15 12:00:00,-82.4,27.7,1016.0,10,21.4,18.0,,80,,13.0,,\n\
             2024-01-15 12:00:00,-82.4,27.7,1000.0,146,19.8,17.1,,84,,12.4,165,20.6\n\
             2024-01-15 12:00:00,-82.4,27.7,925.0,,17.0,15.0,,88,,11.5,180,10\n\
             2024-01-15 12:00:00,-82.4,27.7,850.0,1497,15.1,10.0,,71,,9.1,270,15.5\n"
        )
    }

    #[test]
    fn winds_in_m_per_s_equal_the_hand_computed_values() {
        let s = parse_uwyo_csv(Path::new("s.csv"), &sounding("wind speed_m/s"), SpeedLimit::default()).unwrap();
        assert_eq!((s.date, s.hour), (Date::new(2024, 1, 15), Some(12)));
        assert_eq!((s.report.rows_read, s.report.rows_used), (4, 2));
        assert_eq!((s.report.skipped_no_wind_lines.clone(), s.report.skipped_no_height_lines.clone()), (vec![2], vec![4]));
        assert_eq!(s.profile.altitude_m, [146.0, 1497.0]);
        let Components::Horizontal { east_mps, north_mps } = &s.profile.components else { panic!("horizontal expected") };
        // By hand: 20.6 m/s from 165°: u = −20.6 × 0.25881904510252074, v = 20.6 × 0.9659258262890683;
        // 15.5 m/s from 270°: u = 15.5, v = 0.
        let expect = [(-5.331672329111927, 19.898072021554807), (15.5, 0.0)];
        for (k, (u, v)) in expect.into_iter().enumerate() {
            assert!((east_mps[k] - u).abs() < 1e-9 && (north_mps[k] - v).abs() < 1e-9, "{k}: {} {}", east_mps[k], north_mps[k]);
        }
    }

    #[test]
    fn the_speed_unit_comes_from_the_header() {
        let knots = parse_uwyo_csv(Path::new("s.csv"), &sounding("wind speed_knot"), SpeedLimit::default()).unwrap();
        let Components::Horizontal { east_mps, .. } = &knots.profile.components else { panic!() };
        // 15.5 knots from the west: 15.5 × 1852/3600 = 7.973888... m/s toward the east.
        assert!((east_mps[1] - 15.5 * 1852.0 / 3600.0).abs() < 1e-12);
        for header in ["wind speed_km/h", "wind speed"] {
            let e = parse_uwyo_csv(Path::new("s.csv"), &sounding(header), SpeedLimit::default()).unwrap_err().to_string();
            assert!(e.contains(&format!("column `{header}`")) && e.contains("`wind speed_m/s` or"), "{e}");
        }
        let e = parse_uwyo_csv(Path::new("s.csv"), &sounding("wind_speed_m/s"), SpeedLimit::default()).unwrap_err().to_string();
        assert!(e.contains("no `wind speed_<unit>` column"), "{e}");
        assert!(is_uwyo_csv(&sounding("wind speed_m/s")) && !is_uwyo_csv("altitude_m,u_mps,v_mps\n"));
    }

    /// A speed above the limit is refused naming its line, whatever the unit it is in:
    /// 200 m/s, and 400 knots (206 m/s).
    #[test]
    fn a_wind_above_the_limit_is_refused_on_its_line() {
        for (header, speed) in [("wind speed_m/s", "200"), ("wind speed_knot", "400"), ("wind speed_m/s", "1e300")] {
            let text = sounding(header).replace(",270,15.5", &format!(",270,{speed}"));
            let e = parse_uwyo_csv(Path::new("s.csv"), &text, SpeedLimit::default()).unwrap_err();
            assert!(matches!(e, Error::Input(_)));
            assert!(e.to_string().starts_with("s.csv, line 5: a horizontal wind of"), "{header} {speed}: {e}");
        }
    }
}
