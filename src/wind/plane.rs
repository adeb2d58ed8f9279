//! What the model sees of a wind profile: its projection onto the model's wind inputs,
//! made to cover the altitudes flown.
//!
//! This is where a wind source meets the propagator: [`plane_wind`] turns a [`Profile`]
//! into the [`PlaneWind`] that the propagator and the reference solution take, so that
//! they need nothing from this module.

use crate::error::{Error, Result};
use crate::propagate::{Grid, PlaneWind};
use crate::table::linear::LinearTable;
use crate::vehicle::{LtvModel, Plane};

use super::{Coverage, Profile};

/// Project a profile onto the model's wind inputs and make it cover the altitudes flown
/// over `grid`: a profile that falls short is an error under [`Coverage::Error`] (naming
/// the missing altitudes and when they are flown), or is extended by the policy.
pub fn plane_wind(model: &LtvModel, grid: &Grid, profile: &Profile, coverage: Coverage) -> Result<PlaneWind> {
    check_plausible(profile)?;
    let wind = project(profile, &model.inputs, model.flight_azimuth_deg)?;
    let (lo, hi) = model.altitude.extremes(0, grid.start_s, grid.end_s());
    match (check_covers(&wind, lo, hi), coverage) {
        (Ok(()), _) => Ok(wind),
        (Err(e), Coverage::Error) => Err(e),
        (Err(_), policy) => policy.apply_to_plane_wind(&wind, lo.0, hi.0),
    }
}

/// Strongest horizontal wind accepted, m/s: above the strongest jet-stream winds measured
/// (about 110 m/s) with room to spare. A faster wind is a unit or data error (knots read as
/// m/s, a missing-value code), and a profile of 1e300 m/s would give loads of 1e306 N·m.
pub const MAX_WIND_SPEED_MPS: f64 = 150.0;

/// Refuse a profile with a horizontal speed above [`MAX_WIND_SPEED_MPS`] (or not finite),
/// naming the profile, the altitude and the speed.
pub fn check_plausible(profile: &Profile) -> Result<()> {
    let speed = |i: usize| match &profile.components {
        super::Components::InPlane { w_mps } => w_mps[i].abs(),
        super::Components::Horizontal { east_mps, north_mps } => east_mps[i].hypot(north_mps[i]),
    };
    match (0..profile.altitude_m.len()).find(|&i| !(speed(i) <= MAX_WIND_SPEED_MPS)) {
        None => Ok(()),
        Some(i) => Err(Error::Input(format!(
            "wind profile {}: a horizontal wind of {:.4e} m/s at {} m, above the {MAX_WIND_SPEED_MPS} m/s of the \
             strongest winds measured: check the units (knots or m/s) and missing-value codes",
            profile.source,
            speed(i),
            profile.altitude_m[i]
        ))),
    }
}

/// Project a profile onto the given planes (one per model input), for a flight azimuth in
/// degrees clockwise from north; no check of the altitudes it covers.
pub fn project(profile: &Profile, planes: &[Plane], azimuth_deg: f64) -> Result<PlaneWind> {
    let columns = planes.iter().map(|&p| profile.plane_component(p, azimuth_deg)).collect::<Result<Vec<_>>>()?;
    Ok(PlaneWind { table: LinearTable::new(profile.altitude_m.clone(), columns), source: profile.source.clone() })
}

/// Check that `wind` covers the altitudes flown, `lo` and `hi` being the lowest and
/// highest `(altitude m, time s)`; say which altitudes are missing and when they are flown.
pub(super) fn check_covers(wind: &PlaneWind, lo: (f64, f64), hi: (f64, f64)) -> Result<()> {
    let (a, b) = wind.table.range();
    let (lo_alt, lo_t) = lo;
    let (hi_alt, hi_t) = hi;
    if lo_alt < a || hi_alt > b {
        let mut missing = Vec::new();
        if lo_alt < a {
            missing.push(format!("below {a} m (the flight is at {lo_alt:.1} m at t = {lo_t} s)"));
        }
        if hi_alt > b {
            missing.push(format!("above {b} m (the flight reaches {hi_alt:.1} m at t = {hi_t} s)"));
        }
        return Err(Error::Input(format!(
            "wind profile {} covers {a}-{b} m but the analysis window flies through {lo_alt:.1}-{hi_alt:.1} m; \
             it has no wind {}. Extend the profile, shorten the analysis window, or choose a coverage policy",
            wind.source,
            missing.join(" and ")
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn coverage_error_names_altitudes() {
        let p = Profile::parse_in_plane_csv(Path::new("w.csv"), "altitude_m,wind_mps\n0,1\n1000,2\n").unwrap();
        let w = project(&p, &[Plane::Pitch], 0.0).unwrap();
        let e = check_covers(&w, (10.0, 1.0), (2000.0, 30.0)).unwrap_err().to_string();
        assert!(e.contains("above 1000 m") && e.contains("2000.0 m"), "{e}");
        assert!(check_covers(&w, (0.0, 1.0), (1000.0, 2.0)).is_ok());
    }
}
