//! What to do when a wind profile does not cover the altitudes flown.
//!
//! Measured profiles often stop short: a radiosonde may burst near 10 km while the
//! vehicle reaches maximum dynamic pressure above 12 km. Silently clamping the last value
//! would invent wind, so the default is to refuse, and any other treatment must be asked
//! for by name:
//!
//! - [`Coverage::Error`] (default, `coverage = "error"`): an [`Error::Input`] naming the
//!   profile, the altitudes it covers and the altitudes missing.
//! - [`Coverage::Hold`] (`coverage = "hold"`): below the first point the first value holds,
//!   above the last point the last value holds (vector components, so the direction too).
//! - [`Coverage::Taper`] (`coverage = { taper = { length_m = 1000.0 } }`): beyond the last
//!   point every component ramps linearly to zero over `length_m` and is zero after; the
//!   same mirrored below the first point. The ramp keeps the wind continuous (no step the
//!   model would see as a gust) while adding no wind that was not measured.
//!
//! A policy extends the profile only where the flight needs it, by adding rows at the
//! ends; inside the measured range nothing changes.

use crate::error::{Error, Result};
use crate::table::linear::LinearTable;

use crate::propagate::PlaneWind;

use super::profile::{Components, Profile};

/// The policy for altitudes flown outside a profile's range.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Coverage {
    /// Refuse a profile that does not cover the flight.
    #[default]
    Error,
    /// Hold the end values.
    Hold,
    /// Ramp linearly to zero over `length_m` beyond the ends, zero after.
    Taper {
        /// Length of the ramp, m (> 0).
        length_m: f64,
    },
}

impl Coverage {
    /// Check the policy's numbers; `key` names it in messages.
    pub fn validate(&self, key: &str) -> Result<()> {
        match *self {
            Coverage::Taper { length_m } if !(length_m.is_finite() && length_m > 0.0) => Err(Error::Input(format!(
                "{key}: taper length_m = {length_m} must be a positive number of metres"
            ))),
            _ => Ok(()),
        }
    }

    /// The policy as spelt on the command line (`--coverage`) and in provenance:
    /// `error`, `hold` or `taper:LENGTH_M`.
    pub fn cli_name(&self) -> String {
        match self {
            Coverage::Error => "error".into(),
            Coverage::Hold => "hold".into(),
            Coverage::Taper { length_m } => format!("taper:{length_m}"),
        }
    }

    /// The profile extended by this policy to cover `[lo_m, hi_m]`.
    pub fn apply_to_profile(&self, profile: &Profile, lo_m: f64, hi_m: f64) -> Result<Profile> {
        let columns = match &profile.components {
            Components::InPlane { w_mps } => vec![w_mps.clone()],
            Components::Horizontal { east_mps, north_mps } => vec![east_mps.clone(), north_mps.clone()],
        };
        let table = self.extend(LinearTable::new(profile.altitude_m.clone(), columns), lo_m, hi_m, &profile.source)?;
        let mut columns = table.columns.into_iter();
        let mut next = || columns.next().unwrap_or_default();
        let components = match profile.components {
            Components::InPlane { .. } => Components::InPlane { w_mps: next() },
            Components::Horizontal { .. } => Components::Horizontal { east_mps: next(), north_mps: next() },
        };
        Ok(Profile { altitude_m: table.x, components, source: profile.source.clone() })
    }

    /// The plane wind extended by this policy to cover `[lo_m, hi_m]`.
    pub fn apply_to_plane_wind(&self, wind: &PlaneWind, lo_m: f64, hi_m: f64) -> Result<PlaneWind> {
        Ok(PlaneWind { table: self.extend(wind.table.clone(), lo_m, hi_m, &wind.source)?, source: wind.source.clone() })
    }

    /// Add rows at the ends of `table` so that it covers `[lo_m, hi_m]`.
    fn extend(&self, table: LinearTable, lo_m: f64, hi_m: f64, source: &str) -> Result<LinearTable> {
        if !(lo_m.is_finite() && hi_m.is_finite() && lo_m <= hi_m) {
            return Err(Error::Input(format!(
                "altitude range flown {lo_m}-{hi_m} m is not an interval of finite altitudes"
            )));
        }
        let (a, b) = table.range();
        let below = lo_m < a;
        let above = hi_m > b;
        if !below && !above {
            return Ok(table);
        }
        let first: Vec<f64> = table.columns.iter().map(|c| c[0]).collect();
        let last: Vec<f64> = table.columns.iter().map(|c| c[c.len() - 1]).collect();
        let zeros = vec![0.0; table.columns.len()];
        // Rows to add below (in increasing altitude) and above.
        let (low_rows, high_rows): (Vec<(f64, &[f64])>, Vec<(f64, &[f64])>) = match *self {
            Coverage::Error => {
                let mut missing = Vec::new();
                if below {
                    missing.push(format!("below {a} m (down to {lo_m} m)"));
                }
                if above {
                    missing.push(format!("above {b} m (up to {hi_m} m)"));
                }
                return Err(Error::Input(format!(
                    "wind profile {source} covers {a}-{b} m but the flight goes through {lo_m}-{hi_m} m: it has no wind {}. \
                     Extend the profile, shorten the analysis window, or choose a coverage policy \
                     (coverage = \"hold\" or coverage = {{ taper = {{ length_m = 1000.0 }} }})",
                    missing.join(" and ")
                )));
            }
            Coverage::Hold => (
                if below { vec![(lo_m, &first[..])] } else { vec![] },
                if above { vec![(hi_m, &last[..])] } else { vec![] },
            ),
            Coverage::Taper { length_m } => {
                let mut low = Vec::new();
                let mut high = Vec::new();
                if below {
                    if lo_m < a - length_m {
                        low.push((lo_m, &zeros[..]));
                    }
                    low.push((a - length_m, &zeros[..]));
                }
                if above {
                    high.push((b + length_m, &zeros[..]));
                    if hi_m > b + length_m {
                        high.push((hi_m, &zeros[..]));
                    }
                }
                (low, high)
            }
        };
        let n = table.x.len() + low_rows.len() + high_rows.len();
        let mut x = Vec::with_capacity(n);
        let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(n); table.columns.len()];
        let mut push = |h: f64, values: &mut dyn Iterator<Item = f64>| {
            x.push(h);
            for (c, v) in columns.iter_mut().zip(values) {
                c.push(v);
            }
        };
        for (h, values) in &low_rows {
            push(*h, &mut values.iter().copied());
        }
        for (i, &h) in table.x.iter().enumerate() {
            push(h, &mut table.columns.iter().map(|c| c[i]));
        }
        for (h, values) in &high_rows {
            push(*h, &mut values.iter().copied());
        }
        Ok(LinearTable::new(x, columns))
    }
}

/// The command-line spelling: `error`, `hold` or `taper:LENGTH_M` (e.g. `taper:2000`).
impl std::str::FromStr for Coverage {
    type Err = Error;

    fn from_str(s: &str) -> Result<Coverage> {
        let coverage = match s.split_once(':') {
            None if s == "error" => Coverage::Error,
            None if s == "hold" => Coverage::Hold,
            Some(("taper", length)) => Coverage::Taper {
                length_m: length.parse().map_err(|_| {
                    Error::Input(format!("--coverage {s}: `{length}` is not a length in metres (e.g. taper:2000)"))
                })?,
            },
            _ => {
                return Err(Error::Input(format!(
                    "--coverage {s}: choose error, hold or taper:LENGTH_M (e.g. taper:2000)"
                )));
            }
        };
        coverage.validate(&format!("--coverage {s}"))?;
        Ok(coverage)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Plane;
    use crate::wind::plane::{check_covers, project};

    fn profile() -> Profile {
        Profile {
            altitude_m: vec![1000.0, 2000.0],
            components: Components::Horizontal { east_mps: vec![4.0, 10.0], north_mps: vec![-2.0, 6.0] },
            source: "sonde.csv".into(),
        }
    }

    #[test]
    fn error_names_the_profile_and_missing_altitudes() {
        let e = Coverage::Error.apply_to_profile(&profile(), 0.0, 3000.0).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, Error::Input(_)));
        assert!(msg.contains("sonde.csv") && msg.contains("below 1000 m (down to 0 m)"), "{msg}");
        assert!(msg.contains("above 2000 m (up to 3000 m)"), "{msg}");
        // Inside the range nothing changes, whatever the policy.
        assert_eq!(Coverage::Error.apply_to_profile(&profile(), 1200.0, 2000.0).unwrap(), profile());
    }

    #[test]
    fn hold_extends_with_end_values() {
        let w = project(&profile(), &[Plane::Pitch, Plane::Yaw], 90.0).unwrap();
        let held = Coverage::Hold.apply_to_plane_wind(&w, 0.0, 5000.0).unwrap();
        check_covers(&held, (0.0, 0.0), (5000.0, 1.0)).unwrap();
        assert_eq!(held.table.x, vec![0.0, 1000.0, 2000.0, 5000.0]);
        for col in 0..2 {
            let (first, last) = (w.table.columns[col][0], w.table.columns[col][1]);
            assert_eq!(held.table.eval(col, 0.0), first);
            assert!((held.table.eval(col, 4000.0) - last).abs() < 1e-12);
        }
    }

    #[test]
    fn taper_ramps_to_zero_over_its_length() {
        let c = Coverage::Taper { length_m: 500.0 };
        let p = c.apply_to_profile(&profile(), 0.0, 4000.0).unwrap();
        assert_eq!(p.altitude_m, vec![0.0, 500.0, 1000.0, 2000.0, 2500.0, 4000.0]);
        let w = project(&p, &[Plane::Yaw], 0.0).unwrap();
        // Flying north the yaw component is u: 10 at 2000 m, 5 half-way up the ramp, 0 after.
        assert_eq!(w.table.eval(0, 2250.0), 5.0);
        assert_eq!(w.table.eval(0, 2500.0), 0.0);
        assert_eq!(w.table.eval(0, 3000.0), 0.0);
        assert_eq!(w.table.eval(0, 750.0), 2.0);
        assert_eq!(w.table.eval(0, 100.0), 0.0);
        // A flight that ends inside the ramp still gets the whole ramp.
        let short = c.apply_to_profile(&profile(), 1000.0, 2100.0).unwrap();
        assert_eq!(short.altitude_m, vec![1000.0, 2000.0, 2500.0]);
        assert!(Coverage::Taper { length_m: 0.0 }.validate("winds.coverage").is_err());
    }

    #[test]
    fn command_line_spelling() {
        for c in [Coverage::Error, Coverage::Hold, Coverage::Taper { length_m: 1500.5 }] {
            assert_eq!(c.cli_name().parse::<Coverage>().unwrap(), c);
        }
        assert!("taper:-3".parse::<Coverage>().unwrap_err().to_string().contains("length_m = -3"));
        assert!("taper:x".parse::<Coverage>().unwrap_err().to_string().contains("`x` is not a length"));
        assert!("clamp".parse::<Coverage>().unwrap_err().to_string().contains("choose error, hold or taper"));
    }

    #[test]
    fn toml_spelling() {
        #[derive(serde::Deserialize)]
        struct T {
            coverage: Coverage,
        }
        let t: T = toml::from_str("coverage = \"hold\"").unwrap();
        assert_eq!(t.coverage, Coverage::Hold);
        let t: T = toml::from_str("coverage = { taper = { length_m = 800.0 } }").unwrap();
        assert_eq!(t.coverage, Coverage::Taper { length_m: 800.0 });
        assert!(toml::from_str::<T>("coverage = { taper = { lenght_m = 800.0 } }").is_err());
    }
}
