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

use super::{Coverage, Ensemble, Profile, SpeedLimit};

/// Project a profile onto the model's wind inputs and make it cover the altitudes flown
/// over `grid`: a profile with a wind above `limit` is refused, and one that falls short is
/// an error under [`Coverage::Error`] (naming the missing altitudes and when they are
/// flown), or is extended by the policy.
pub fn plane_wind(
    model: &LtvModel,
    grid: &Grid,
    profile: &Profile,
    coverage: Coverage,
    limit: SpeedLimit,
) -> Result<PlaneWind> {
    plane_wind_along(FlightPath::of(model), grid, profile, coverage, limit)
}

/// What of a vehicle a profile is seen through: the plane of each wind input, the flight
/// azimuth and the reference altitude versus time. A model has it, and so does the vehicle
/// cache of `windload prepare`, which keeps the built propagator but no model.
#[derive(Debug, Clone, Copy)]
pub struct FlightPath<'a> {
    /// The plane of each wind input.
    pub inputs: &'a [Plane],
    /// Flight azimuth, degrees clockwise from north.
    pub flight_azimuth_deg: f64,
    /// Reference-trajectory altitude: one column, m, versus time, s.
    pub altitude: &'a LinearTable,
}

impl<'a> FlightPath<'a> {
    /// The flight path of `model`.
    pub fn of(model: &'a LtvModel) -> FlightPath<'a> {
        FlightPath { inputs: &model.inputs, flight_azimuth_deg: model.flight_azimuth_deg, altitude: &model.altitude }
    }
}

/// [`plane_wind`] for a vehicle known by its [`FlightPath`].
pub fn plane_wind_along(
    path: FlightPath,
    grid: &Grid,
    profile: &Profile,
    coverage: Coverage,
    limit: SpeedLimit,
) -> Result<PlaneWind> {
    limit.check_profile(profile)?;
    let wind = project(profile, path.inputs, path.flight_azimuth_deg)?;
    let (lo, hi) = path.altitude.extremes(0, grid.start_s, grid.end_s());
    match (check_covers(&wind, lo, hi), coverage) {
        (Ok(()), _) => Ok(wind),
        (Err(e), Coverage::Error) => Err(e),
        (Err(_), policy) => policy.apply_to_plane_wind(&wind, lo.0, hi.0),
    }
}

/// Altitudes flown beyond one end of a profile, which a coverage policy invents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InventedBand {
    /// The profile's end (its highest or lowest altitude), m.
    pub end_m: f64,
    /// The farthest altitude flown beyond it, m.
    pub farthest_m: f64,
    /// First and last time the flight is beyond the end inside the analysis window, s.
    pub flown_s: (f64, f64),
}

/// What a coverage policy invents for a profile that does not cover the altitudes flown
/// over the analysis window: its range, and the bands beyond its ends (above first).
#[derive(Debug, Clone, PartialEq)]
pub struct Extension {
    /// The profile: its source, or the wind source it comes from.
    pub profile: String,
    /// Lowest and highest altitude of the profile, m.
    pub covered_m: (f64, f64),
    /// The policy that invents the wind (never [`Coverage::Error`]).
    pub coverage: Coverage,
    /// Above the profile's top, where flown.
    pub above: Option<InventedBand>,
    /// Below the profile's bottom, where flown.
    pub below: Option<InventedBand>,
}

impl Extension {
    /// The extension of a profile named `profile` covering `covered_m` under `coverage`,
    /// or `None` when the profile covers the altitudes flown over `grid` or the policy is
    /// [`Coverage::Error`] (which refuses the profile instead).
    pub fn of(model: &LtvModel, grid: &Grid, profile: &str, covered_m: (f64, f64), coverage: Coverage) -> Option<Extension> {
        Extension::along(&model.altitude, grid, profile, covered_m, coverage)
    }

    /// [`Extension::of`] for a flight known by its altitude versus time.
    pub fn along(
        altitude: &LinearTable,
        grid: &Grid,
        profile: &str,
        covered_m: (f64, f64),
        coverage: Coverage,
    ) -> Option<Extension> {
        let (t0, t1) = (grid.start_s, grid.end_s());
        let ((lo_m, _), (hi_m, _)) = altitude.extremes(0, t0, t1);
        let (a, b) = covered_m;
        let band = |end_m: f64, farthest_m: f64, beyond: &dyn Fn(f64) -> bool| InventedBand {
            end_m,
            farthest_m,
            flown_s: times_where(altitude, t0, t1, beyond),
        };
        let above = (hi_m > b).then(|| band(b, hi_m, &|h| h > b));
        let below = (lo_m < a).then(|| band(a, lo_m, &|h| h < a));
        (coverage != Coverage::Error && (above.is_some() || below.is_some())).then(|| Extension {
            profile: profile.to_string(),
            covered_m,
            coverage,
            above,
            below,
        })
    }
}

impl std::fmt::Display for Extension {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (a, b) = self.covered_m;
        write!(f, "wind profile {} covers {a}-{b} m; coverage {} invents its wind", self.profile, self.coverage.cli_name())?;
        let bands = [("above", "up", self.above), ("below", "down", self.below)];
        for (k, (side, way, band)) in bands.iter().filter_map(|&(s, w, b)| b.map(|b| (s, w, b))).enumerate() {
            let (from, to) = band.flown_s;
            let and = if k > 0 { " and" } else { "" };
            write!(
                f,
                "{and} {side} {} m ({way} to {:.1} m), flown from t = {from:.2} s to t = {to:.2} s",
                band.end_m, band.farthest_m
            )?;
        }
        Ok(())
    }
}

/// What the ensemble's coverage policy invents over the analysis window: each profile its
/// members are built on that falls short of the altitudes flown, with the number of
/// members built on it (all of which are extended alike).
pub fn ensemble_extensions(ensemble: &Ensemble, model: &LtvModel, grid: &Grid) -> Vec<(Extension, u64)> {
    ensemble
        .base_profiles()
        .into_iter()
        .filter_map(|p| Extension::of(model, grid, &p.name, p.covered_m, ensemble.coverage()).map(|e| (e, p.winds)))
        .collect()
}

/// First and last time in `[t0, t1]` at which the altitude (column 0 of `altitude`, linear
/// between rows) satisfies `beyond`, a test against one level: found on each linear piece
/// at its ends and, where it crosses the level, at the crossing found by bisection.
fn times_where(altitude: &LinearTable, t0: f64, t1: f64, beyond: &dyn Fn(f64) -> bool) -> (f64, f64) {
    let mut knots = vec![t0];
    knots.extend(altitude.x.iter().copied().filter(|&t| t > t0 && t < t1));
    knots.push(t1);
    let at = |t: f64| beyond(altitude.eval(0, t));
    // The time in [a, b] where `at` changes, `at(a) != at(b)`, to a microsecond.
    let crossing = |mut a: f64, mut b: f64| {
        let inside_at_a = at(a);
        while b - a > 1e-6 {
            let m = 0.5 * (a + b);
            if at(m) == inside_at_a { a = m } else { b = m }
        }
        if inside_at_a { a } else { b }
    };
    let (mut first, mut last) = (f64::NAN, f64::NAN);
    for piece in knots.windows(2) {
        let (a, b) = (piece[0], piece[1]);
        let (in_a, in_b) = (at(a), at(b));
        let (from, to) = match (in_a, in_b) {
            (true, true) => (a, b),
            (true, false) => (a, crossing(a, b)),
            (false, true) => (crossing(a, b), b),
            (false, false) => continue,
        };
        if first.is_nan() {
            first = from;
        }
        last = to;
    }
    (first, last)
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

    /// The times beyond a level on a climb then a descent: found at the crossings, to a
    /// microsecond, and at the window's ends.
    #[test]
    fn times_beyond_a_level_are_found_at_the_crossings() {
        let altitude = LinearTable::new(vec![0.0, 10.0, 20.0], vec![vec![0.0, 1000.0, 500.0]]);
        let (first, last) = times_where(&altitude, 0.0, 20.0, &|h| h > 600.0);
        assert!((first - 6.0).abs() < 1e-6 && (last - 18.0).abs() < 1e-6, "{first} {last}");
        assert_eq!(times_where(&altitude, 0.0, 20.0, &|h| h < 600.0), (0.0, 20.0));
        assert!(times_where(&altitude, 0.0, 5.0, &|h| h > 600.0).0.is_nan());
    }

    #[test]
    fn coverage_error_names_altitudes() {
        let p = Profile::parse_in_plane_csv(Path::new("w.csv"), "altitude_m,wind_mps\n0,1\n1000,2\n", SpeedLimit::default()).unwrap();
        let w = project(&p, &[Plane::Pitch], 0.0).unwrap();
        let e = check_covers(&w, (10.0, 1.0), (2000.0, 30.0)).unwrap_err().to_string();
        assert!(e.contains("above 1000 m") && e.contains("2000.0 m"), "{e}");
        assert!(check_covers(&w, (0.0, 1.0), (1000.0, 2.0)).is_ok());
    }
}
