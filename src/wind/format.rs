//! Wind profile files: the CSV layouts windload reads and writes.
//!
//! A profile file is a CSV table (header row, `#` comment lines) in one of three layouts,
//! told apart by the header. Columns may come in any order; any other column is refused,
//! so a misspelt header cannot be silently ignored.
//!
//! | layout | columns | meaning |
//! | --- | --- | --- |
//! | east/north | `altitude_m,u_mps,v_mps` | air velocity toward the east (u) and the north (v), m/s |
//! | speed/direction | `altitude_m,speed_mps,direction_deg` | speed ≥ 0 and the meteorological direction the wind blows *from*, degrees clockwise from north in [0, 360]: from 270° blows toward the east (u > 0) |
//! | in-plane | `altitude_m,wind_mps` | a scalar pitch-plane (headwind) profile, as in the paper's Figure 2 |
//!
//! Altitudes must be strictly increasing and there must be at least two rows: between rows
//! the wind is linear in altitude, and a single row defines no such function. Every value
//! must be a finite number; an error names the file, the line, the column and the value. A
//! horizontal speed above the limit ([`SpeedLimit`], default 150 m/s) is refused, naming
//! the line too.
//!
//! Speed/direction files are converted on read to east/north components,
//! `u = −S sin(dir)`, `v = −S cos(dir)`, the same convention as radiosonde archives.
//! Profiles are written as east/north (or in-plane) CSV with every number in Rust's
//! shortest round-trip form, so writing and reading back gives the same `f64`s.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::table::read::{check_increasing, Table};

use super::plausible::SpeedLimit;
use super::profile::{Components, Profile};

/// The CSV layouts of a profile file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// `altitude_m,u_mps,v_mps`.
    EastNorth,
    /// `altitude_m,speed_mps,direction_deg` (direction the wind blows from).
    SpeedDirection,
    /// `altitude_m,wind_mps` (pitch-plane scalar).
    InPlane,
}

impl Layout {
    /// The columns of the layout, altitude first.
    pub fn columns(self) -> &'static [&'static str] {
        match self {
            Layout::EastNorth => &["altitude_m", "u_mps", "v_mps"],
            Layout::SpeedDirection => &["altitude_m", "speed_mps", "direction_deg"],
            Layout::InPlane => &["altitude_m", "wind_mps"],
        }
    }

    /// The layout a header belongs to: the first layout with a wind column in the header.
    fn detect(path: &Path, headers: &[String]) -> Result<Layout> {
        [Layout::EastNorth, Layout::SpeedDirection, Layout::InPlane]
            .into_iter()
            .find(|l| l.columns()[1..].iter().any(|c| headers.iter().any(|h| h == c)))
            .ok_or_else(|| {
                Error::in_file(
                    path,
                    None,
                    format!(
                        "the header is not a wind profile layout ({}); use one of `altitude_m,u_mps,v_mps`, \
                         `altitude_m,speed_mps,direction_deg` (direction the wind blows from) or `altitude_m,wind_mps`",
                        crate::table::read::header_text(headers)
                    ),
                )
            })
    }
}

/// East and north components (m/s) of a wind of speed `speed_mps` blowing from
/// `from_deg` (degrees clockwise from north).
pub fn east_north_from(speed_mps: f64, from_deg: f64) -> (f64, f64) {
    let (s, c) = from_deg.to_radians().sin_cos();
    (-speed_mps * s, -speed_mps * c)
}

impl Profile {
    /// Read a profile file in any of the three layouts (see the module documentation),
    /// refusing a horizontal wind above `limit`.
    pub fn read_csv(path: &Path, limit: SpeedLimit) -> Result<Profile> {
        Profile::parse_csv(path, &read_text(path)?, limit)
    }

    /// Parse profile CSV text in any layout (`path` is for messages and the source).
    pub fn parse_csv(path: &Path, text: &str, limit: SpeedLimit) -> Result<Profile> {
        parse(path, text, None, limit)
    }

    /// Read a scalar in-plane profile: CSV with columns `altitude_m,wind_mps`.
    pub fn read_in_plane_csv(path: &Path, limit: SpeedLimit) -> Result<Profile> {
        Profile::parse_in_plane_csv(path, &read_text(path)?, limit)
    }

    /// Parse a scalar in-plane profile from CSV text (`path` is for messages).
    pub fn parse_in_plane_csv(path: &Path, text: &str, limit: SpeedLimit) -> Result<Profile> {
        parse(path, text, Some(Layout::InPlane), limit)
    }

    /// A horizontal profile from speeds (m/s) and directions the wind blows from
    /// (degrees clockwise from north) at each altitude.
    pub fn from_speed_direction(altitude_m: Vec<f64>, speed_mps: &[f64], from_deg: &[f64], source: String) -> Profile {
        let (east_mps, north_mps) =
            speed_mps.iter().zip(from_deg).map(|(&s, &d)| east_north_from(s, d)).unzip();
        Profile { altitude_m, components: Components::Horizontal { east_mps, north_mps }, source }
    }

    /// The profile as CSV text: `altitude_m,u_mps,v_mps` for a horizontal profile,
    /// `altitude_m,wind_mps` for an in-plane one, with the source as a comment line.
    pub fn to_csv(&self) -> String {
        let mut out = String::new();
        // A source with line breaks would end the comment; keep it on one line.
        let source = self.source.replace(['\n', '\r'], " ");
        let _ = writeln!(out, "# source: {source}");
        match &self.components {
            Components::Horizontal { east_mps, north_mps } => {
                out.push_str("altitude_m,u_mps,v_mps\n");
                for ((h, u), v) in self.altitude_m.iter().zip(east_mps).zip(north_mps) {
                    let _ = writeln!(out, "{h},{u},{v}");
                }
            }
            Components::InPlane { w_mps } => {
                out.push_str("altitude_m,wind_mps\n");
                for (h, w) in self.altitude_m.iter().zip(w_mps) {
                    let _ = writeln!(out, "{h},{w}");
                }
            }
        }
        out
    }

    /// Write the profile as CSV (see [`Profile::to_csv`]).
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        crate::io::write_atomic(path, self.to_csv().as_bytes())
    }
}

fn read_text(path: &Path) -> Result<String> {
    crate::io::read_input_text(path)
        .map_err(|e| Error::reading(format_args!("{}: cannot read the wind file", path.display()), e))
}

/// Parse a profile; `expected` forces a layout (the header must then be exactly it).
fn parse(path: &Path, text: &str, expected: Option<Layout>, limit: SpeedLimit) -> Result<Profile> {
    let table = Table::parse_csv(path, text)?;
    let layout = match expected {
        Some(l) => l,
        None => Layout::detect(path, &table.headers)?,
    };
    table.require_columns(layout.columns(), &[])?;
    if table.len() < 2 {
        return Err(table.error(
            0,
            "a wind profile needs at least two rows (the wind is linear between rows); add the altitudes around this one",
        ));
    }
    let altitude_m = table.numeric_column("altitude_m")?;
    check_increasing(path, "altitude_m", &altitude_m, |i| table.at(i))?;
    let source = path.display().to_string();
    let profile = match layout {
        Layout::InPlane => {
            Profile { altitude_m, components: Components::InPlane { w_mps: table.numeric_column("wind_mps")? }, source }
        }
        Layout::EastNorth => Profile {
            altitude_m,
            components: Components::Horizontal {
                east_mps: table.numeric_column("u_mps")?,
                north_mps: table.numeric_column("v_mps")?,
            },
            source,
        },
        Layout::SpeedDirection => {
            let speed = table.numeric_column("speed_mps")?;
            let dir = table.numeric_column("direction_deg")?;
            for (row, (&s, &d)) in speed.iter().zip(&dir).enumerate() {
                if s < 0.0 {
                    return Err(table.error(
                        row,
                        format!("column `speed_mps`: {s} is negative; a speed is ≥ 0 (the direction gives the sense)"),
                    ));
                }
                if !(0.0..=360.0).contains(&d) {
                    return Err(table.error(
                        row,
                        format!("column `direction_deg`: {d} is outside [0, 360] degrees clockwise from north"),
                    ));
                }
            }
            Profile::from_speed_direction(altitude_m, &speed, &dir, source)
        }
    };
    for (row, &h) in profile.altitude_m.iter().enumerate() {
        let speed_mps = match &profile.components {
            Components::InPlane { w_mps } => w_mps[row].abs(),
            Components::Horizontal { east_mps, north_mps } => east_mps[row].hypot(north_mps[row]),
        };
        limit.check_level(path, table.at(row), h, speed_mps)?;
    }
    Ok(profile)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Plane;

    fn p() -> &'static Path {
        Path::new("w.csv")
    }

    #[test]
    fn picks_the_layout_by_header() {
        let uv = Profile::parse_csv(p(), "v_mps,altitude_m,u_mps\n1,0,2\n3,100,4\n", SpeedLimit::default()).unwrap();
        assert_eq!(uv.components, Components::Horizontal { east_mps: vec![2.0, 4.0], north_mps: vec![1.0, 3.0] });
        let scalar = Profile::parse_csv(p(), "altitude_m,wind_mps\n0,1\n10,2\n", SpeedLimit::default()).unwrap();
        assert_eq!(scalar.components, Components::InPlane { w_mps: vec![1.0, 2.0] });
        // From the west at 10 m/s: toward the east. From the north: toward the south.
        let sd = Profile::parse_csv(p(), "altitude_m,speed_mps,direction_deg\n0,10,270\n10,10,0\n", SpeedLimit::default()).unwrap();
        let Components::Horizontal { east_mps, north_mps } = &sd.components else { panic!("horizontal expected") };
        assert!((east_mps[0] - 10.0).abs() < 1e-12 && north_mps[0].abs() < 1e-12);
        assert!(east_mps[1].abs() < 1e-12 && (north_mps[1] + 10.0).abs() < 1e-12);
        // Flying east into a wind from the east (090°) is a 10 m/s headwind.
        let head = Profile::parse_csv(p(), "altitude_m,speed_mps,direction_deg\n0,10,90\n10,10,90\n", SpeedLimit::default()).unwrap();
        assert!((head.plane_component(Plane::Pitch, 90.0).unwrap()[0] - 10.0).abs() < 1e-12);
    }

    #[test]
    fn refuses_bad_files_with_lines() {
        let err = |text: &str| Profile::parse_csv(p(), text, SpeedLimit::default()).unwrap_err().to_string();
        let e = err("altitude_m,u_mps,v_mps,temp_c\n0,1,1,5\n1,1,1,5\n");
        assert!(e.contains("unknown column `temp_c`"), "{e}");
        let e = err("altitude_m,u_mps,v_mps\n0,1,1\n10,NaN,1\n");
        assert!(e.contains("line 3") && e.contains("NaN"), "{e}");
        let e = err("altitude_m,u_mps,v_mps\n0,1,1\n# c\n10,1,1\n5,1,1\n");
        assert!(e.contains("line 5") && e.contains("decreases"), "{e}");
        assert!(err("").contains("empty"));
        assert!(err("altitude_m,wind_mps\n").contains("no data rows"));
        assert!(err("altitude_m,wind_mps\n0,1\n").contains("at least two rows"));
        let e = err("altitude_m,speed_mps,direction_deg\n0,1,90\n10,1,400\n");
        assert!(e.contains("line 3") && e.contains("400"), "{e}");
        let e = err("altitude_m,speed\n0,1\n1,2\n");
        assert!(e.contains("not a wind profile layout"), "{e}");
        let e = Profile::parse_in_plane_csv(p(), "altitude_m,u_mps,v_mps\n0,1,1\n1,1,1\n", SpeedLimit::default()).unwrap_err().to_string();
        assert!(e.contains("missing column `wind_mps`"), "{e}");
    }

    /// Every layout refuses a wind above the limit, naming the file and the line: the
    /// speed itself, the east/north resultant, and the in-plane wind's size.
    #[test]
    fn winds_above_the_limit_are_refused_with_their_line() {
        let limit = SpeedLimit::new(100.0, "test").unwrap();
        let err = |text: &str| Profile::parse_csv(p(), text, limit).unwrap_err().to_string();
        let e = err("altitude_m,speed_mps,direction_deg\n0,10,90\n# c\n10,101,90\n");
        assert!(e.starts_with("w.csv, line 4: a horizontal wind of 1.0100e2 m/s at 10 m"), "{e}");
        let e = err("altitude_m,u_mps,v_mps\n0,60,80.5\n10,1,1\n");
        assert!(e.starts_with("w.csv, line 2:") && e.contains("above the 100 m/s limit"), "{e}");
        let e = err("altitude_m,wind_mps\n0,1\n10,-1e300\n");
        assert!(e.starts_with("w.csv, line 3: a horizontal wind of 1.0000e300 m/s"), "{e}");
        assert!(Profile::parse_csv(p(), "altitude_m,u_mps,v_mps\n0,60,80\n10,1,1\n", limit).is_ok());
    }

    #[test]
    fn write_then_read_is_exact() {
        let profile = Profile::from_speed_direction(
            vec![0.0, 123.456, 1e4 / 3.0],
            &[1.0 / 3.0, 17.2, 0.1],
            &[10.0, 200.5, 359.9],
            "line one\nline two".into(),
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.csv");
        profile.write_csv(&path).unwrap();
        let back = Profile::read_csv(&path, SpeedLimit::default()).unwrap();
        assert_eq!(back.altitude_m, profile.altitude_m);
        assert_eq!(back.components, profile.components);
        assert!(std::fs::read_to_string(&path).unwrap().starts_with("# source: line one line two\n"));
    }
}
