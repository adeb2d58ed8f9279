//! Launch-day assessment: the vehicle built once into a file (`windload prepare`), and a
//! fresh sounding judged against the allowables from that file in a fraction of a second
//! (`windload assess`).
//!
//! Building the propagator is what takes the time of a one-wind simulation (seconds to
//! tens of seconds); a wind through it takes milliseconds. So the cache keeps the built
//! propagator and everything else a sounding needs to become its loads and margins: the
//! flight path the wind is seen through (the planes of the inputs, the flight azimuth, the
//! reference altitude versus time), the coverage policy and speed limit of `[winds]`, the
//! outputs and the validated allowables. A sounding is then read, projected and extended
//! exactly as `simulate --wind` does it, run through the same propagator (the same bits:
//! the coefficients are stored as they are), and each output's largest and smallest value
//! judged by [`Allowables::margin`] as a run judges a wind.
//!
//! The verdict is GO when every output with an allowable has a margin of at least zero,
//! NO-GO otherwise. A config without allowables is refused when the cache is made: such a
//! cache could give loads but never a verdict.

pub mod cache;

use std::path::PathBuf;

use crate::accuracy::{AccuracyCheck, Verdict};
use crate::allowables::Allowables;
use crate::batch::run::Engine;
use crate::config::Setup;
use crate::error::{Error, Result};
use crate::io::Provenance;
use crate::propagate::{Peak, Propagator};
use crate::table::linear::LinearTable;
use crate::vehicle::{OutputSpec, Plane};
use crate::wind::{Coverage, Extension, FlightPath, Profile, SpeedLimit, plane_wind_along};

/// The vehicle as a launch-day cache holds it: everything [`assess`] needs, nothing it
/// would have to read from the config's tables again.
#[derive(Debug, Clone)]
pub struct PreparedVehicle {
    /// Where the config was when the cache was made (absolute), to see whether it changed.
    pub config_path: PathBuf,
    /// SHA-256 of the config's text, hex.
    pub config_sha256: String,
    /// What made the cache: engine and version, the config's hash and text, the method,
    /// the propagator's construction and accuracy check, the check's ensemble.
    pub provenance: Provenance,
    /// The built propagator.
    pub propagator: Propagator,
    /// The outputs, in the propagator's order.
    pub outputs: Vec<OutputSpec>,
    /// The plane of each wind input.
    pub inputs: Vec<Plane>,
    /// Flight azimuth, degrees clockwise from north.
    pub flight_azimuth_deg: f64,
    /// Reference-trajectory altitude: one column, m, versus time, s.
    pub altitude: LinearTable,
    /// `[winds].coverage` (`error` without `[winds]`).
    pub coverage: Coverage,
    /// `[winds].max_speed_mps`.
    pub limit: SpeedLimit,
    /// The validated allowables.
    pub allowables: Allowables,
}

impl PreparedVehicle {
    /// The flight path the winds are seen through.
    pub fn flight_path(&self) -> FlightPath<'_> {
        FlightPath { inputs: &self.inputs, flight_azimuth_deg: self.flight_azimuth_deg, altitude: &self.altitude }
    }
}

/// The run engine of `setup` for launch day and the accuracy check of its propagator, on
/// the most severe wind of the config's ensemble as `run` checks it (`allow`: accept it
/// above the tolerance). Refused without allowables or `[winds]`.
pub fn checked_engine<'a>(setup: &'a Setup, pool: &rayon::ThreadPool, allow: bool) -> Result<(Engine<'a>, Verdict)> {
    let config = setup.source.display();
    if setup.allowables.is_none() {
        return Err(Error::Input(format!(
            "{config}: the config has no [vehicle.allowables]: a launch-day cache judges a sounding against \
             allowables and cannot give GO or NO-GO without them; add them, or use `windload simulate --wind`"
        )));
    }
    if setup.raw.winds.is_none() {
        return Err(Error::Input(format!(
            "{config}: the config has no [winds]: prepare checks the propagator against the reference integrator on \
             the most severe wind of the config's ensemble, as run does, and takes the coverage policy and speed \
             limit from it; add a [winds] section"
        )));
    }
    let engine = pool.install(|| Engine::new(setup, None, None))?;
    let verdict = pool.install(|| engine.check_accuracy(pool, allow))?;
    Ok((engine, verdict))
}

/// The vehicle of a [`checked_engine`] whose check was accepted, as the cache keeps it.
pub fn prepared(engine: Engine, accuracy: &AccuracyCheck) -> PreparedVehicle {
    let setup = engine.setup;
    let allowables = setup.allowables.clone().expect("checked_engine refuses a config without allowables");
    let config_path = match &setup.source {
        crate::config::ConfigSource::File(p) => std::fs::canonicalize(p).unwrap_or_else(|_| p.clone()),
    };
    let mut provenance = Provenance::new("prepare", &setup.sha256, &setup.text);
    provenance.push("tables_sha256", &setup.tables_sha256);
    provenance.push("config_path", config_path.display());
    provenance.push("seed", engine.ensemble.seed());
    provenance.push("winds", engine.ensemble.len());
    provenance.push("method", setup.method.name());
    provenance.push("propagator", engine.propagator.report.to_json());
    provenance.push("accuracy_check", accuracy.to_json());
    provenance.push("allowables", &allowables.provenance);
    provenance.push("tables", serde_json::to_string(&setup.tables).expect("table hashes serialise"));
    PreparedVehicle {
        config_path,
        config_sha256: setup.sha256.clone(),
        provenance,
        outputs: setup.model.outputs.clone(),
        inputs: setup.model.inputs.clone(),
        flight_azimuth_deg: setup.model.flight_azimuth_deg,
        altitude: setup.model.altitude.clone(),
        coverage: engine.ensemble.coverage(),
        limit: engine.ensemble.speed_limit(),
        allowables,
        propagator: engine.propagator,
    }
}

/// One output's loads for the sounding, and its margin.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputLoad {
    /// The output.
    pub output: OutputSpec,
    /// Its largest and smallest value over the window, with their output steps.
    pub peak: Peak,
    /// Time of the largest value, s.
    pub max_time_s: f64,
    /// Time of the smallest value, s.
    pub min_time_s: f64,
    /// The allowable at the instant that governs the margin (the extreme with the smaller
    /// margin), in the output's unit; `None` without one.
    pub allowable: Option<f64>,
    /// `allowable / |peak| − 1` at the governing extreme (`+∞` for no load); `None`
    /// without an allowable.
    pub margin: Option<f64>,
}

impl OutputLoad {
    /// The larger magnitude of the two extremes.
    pub fn peak_abs(&self) -> f64 {
        self.peak.max.abs().max(self.peak.min.abs())
    }
}

/// What a sounding gives: per output its loads and margin, and the verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Assessment {
    /// Where the wind came from.
    pub wind: String,
    /// What the coverage policy invented above or below the profile, if anything.
    pub extension: Option<String>,
    /// Per output, in the model's order.
    pub loads: Vec<OutputLoad>,
}

impl Assessment {
    /// The output with the smallest margin, if any output has an allowable.
    pub fn governing(&self) -> Option<&OutputLoad> {
        self.loads.iter().filter(|l| l.margin.is_some()).min_by(|a, b| a.margin.unwrap().total_cmp(&b.margin.unwrap()))
    }

    /// GO: no margin below zero.
    pub fn go(&self) -> bool {
        self.governing().is_none_or(|l| l.margin.is_some_and(|m| m >= 0.0))
    }

    /// Outputs whose margin is below zero.
    pub fn exceeding(&self) -> usize {
        self.loads.iter().filter(|l| l.margin.is_some_and(|m| m < 0.0)).count()
    }
}

/// The largest and smallest value of every output in a (K+1)×p history, the first on
/// ties, as the lane kernel finds them; in one pass over the history, time by time.
fn peaks_of(values: &[f64], p: usize) -> Vec<Peak> {
    let mut peaks: Vec<Peak> = values[..p].iter().map(|&v| Peak { max: v, max_step: 0, min: v, min_step: 0 }).collect();
    for (k, row) in values.chunks_exact(p).enumerate().skip(1) {
        for (peak, &v) in peaks.iter_mut().zip(row) {
            if v > peak.max {
                (peak.max, peak.max_step) = (v, k as u32);
            }
            if v < peak.min {
                (peak.min, peak.min_step) = (v, k as u32);
            }
        }
    }
    peaks
}

/// Judge `profile` with the prepared vehicle: projected and extended as `simulate` does
/// (`coverage` and `limit` replace the cache's when given), run through the cached
/// propagator, each output's extremes judged against its allowable.
pub fn assess(vehicle: &PreparedVehicle, profile: &Profile, coverage: Option<Coverage>, limit: Option<SpeedLimit>) -> Result<Assessment> {
    let (coverage, limit) = (coverage.unwrap_or(vehicle.coverage), limit.unwrap_or(vehicle.limit));
    let propagator = &vehicle.propagator;
    let grid = propagator.grid;
    let plane = plane_wind_along(vehicle.flight_path(), &grid, profile, coverage, limit)?;
    let extension = Extension::along(&vehicle.altitude, &grid, &profile.source, profile.altitude_range(), coverage);
    let values = propagator.response(&plane);
    let p = propagator.p;
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::Computation(format!(
            "the response to {} is not finite at t = {} s ({}): no verdict",
            profile.source,
            grid.time(k / p),
            vehicle.outputs[k % p].quantity
        )));
    }
    let loads = peaks_of(&values, p)
        .into_iter()
        .enumerate()
        .map(|(j, peak)| {
            let judged = vehicle.allowables.judged(j, &peak, &grid);
            OutputLoad {
                output: vehicle.outputs[j].clone(),
                peak,
                max_time_s: grid.time(peak.max_step as usize),
                min_time_s: grid.time(peak.min_step as usize),
                allowable: judged.map(|(allowable, _)| allowable),
                margin: judged.map(|(_, margin)| margin),
            }
        })
        .collect();
    Ok(Assessment { wind: profile.source.clone(), extension: extension.map(|e| e.to_string()), loads })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Extremes of one output of a 2-output history, the first on ties.
    #[test]
    fn peaks_are_the_first_extremes() {
        // Output 1: 0, 5, 5, -2, -2.
        let values = [9.0, 0.0, 1.0, 5.0, 2.0, 5.0, 3.0, -2.0, 4.0, -2.0];
        let peaks = peaks_of(&values, 2);
        assert_eq!(peaks[1], Peak { max: 5.0, max_step: 1, min: -2.0, min_step: 3 });
        assert_eq!(peaks[0], Peak { max: 9.0, max_step: 0, min: 1.0, min_step: 1 });
    }
}
