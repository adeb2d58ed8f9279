//! Every run checks itself: the propagator against the reference integrator on one wind.
//!
//! The propagator's construction is error-controlled, but the tolerance it is built to is
//! a local one, and an explicit subinterval schedule has no control at all. So `simulate`
//! (on its own wind) and `run`, shards and merge (on the most severe wind of a scan of the
//! ensemble, [`crate::batch::run::Engine::check_wind`]) solve the continuous model with the
//! reference integrator and measure the largest difference of every output, relative to
//! that output's peak (as `windload validate` does), twice:
//!
//! - against the solution for the wind as the propagator holds it (linear in time between
//!   output times): the propagator's own error, which its construction controls. Above
//!   `[validate] tolerance` the command stops before it runs anything, unless the user
//!   accepts it (`--allow-inaccurate`, recorded);
//! - against the solution for the profile as given (linear in altitude between its
//!   points): the whole difference, which adds the error of holding the wind between
//!   output times. That part depends on the wind's small-scale structure and the output
//!   step (it falls as h²), not on the propagator; above the tolerance it is a warning.
//!
//! Both go into the provenance of every output file.

use std::time::Instant;

use crate::config::Setup;
use crate::propagate::{PlaneWind, Propagator};
use crate::reference::{self, Tolerance};
use crate::validate::compare;

/// Tolerance of the reference solution in the check: far inside any output tolerance
/// (differences are measured to 1e-4 of a peak), and cheaper than `validate`'s.
const CHECK_TOLERANCE: Tolerance = Tolerance { rtol: 1e-9, atol: 1e-12 };

/// Whether a command goes on with the propagator it checked.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Within the tolerance, or above it as the user allowed: go on, recording the check.
    Accepted(AccuracyCheck),
    /// Above the tolerance: nothing is run or written (exit code 1), for the reason given.
    Refused(String),
}

/// The measured accuracy of a propagator on one wind.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AccuracyCheck {
    /// The wind checked, e.g. `wind 1234 (winds.sources[2] stochastic)`.
    pub wind: String,
    /// The propagator's method.
    pub method: String,
    /// The output with the largest difference.
    pub quantity: String,
    /// Its station, m, if any.
    pub station_m: Option<f64>,
    /// The largest difference over the window from the solution for the held wind,
    /// relative to that output's peak: the propagator's own error.
    pub error: f64,
    /// The output with the largest difference from the solution for the profile as given.
    pub profile_quantity: String,
    /// Its station, m, if any.
    pub profile_station_m: Option<f64>,
    /// The largest difference from the solution for the profile as given (the propagator's
    /// error plus that of holding the wind linearly between output times).
    pub profile_error: f64,
    /// `[validate] tolerance`.
    pub tolerance: f64,
    /// Seconds the check took (choosing its wind, the reference solutions, the comparison);
    /// not in the provenance, so that reruns write the same files.
    #[serde(skip)]
    pub cost_s: f64,
    /// Whether the outputs were written above the tolerance because the user allowed it.
    pub allowed_above_tolerance: bool,
}

impl AccuracyCheck {
    /// Compare `propagator` with the reference integrator on `wind`.
    pub fn measure(setup: &Setup, propagator: &Propagator, wind: &PlaneWind, label: String) -> AccuracyCheck {
        let start = Instant::now();
        let (model, grid, z0) = (&setup.model, &setup.grid, &setup.z0);
        let mut samples = vec![0.0; propagator.times() * propagator.m];
        propagator.sample_wind(wind, &mut samples);
        let values = propagator.response(wind);
        let method = propagator.report.method;
        // The two solutions are independent: side by side.
        let (held, profile) = rayon::join(
            || reference::solve_held(model, grid, z0, &samples, CHECK_TOLERANCE),
            || reference::solve(model, grid, z0, wind, CHECK_TOLERANCE),
        );
        let (held, profile) = (compare(setup, method, &values, &held), compare(setup, method, &values, &profile));
        // The worst output; a difference that is not a number (a response that is not
        // finite) is the worst there is.
        let worst = |report: &crate::validate::MethodReport| {
            report
                .outputs
                .iter()
                .max_by(|a, b| a.history.is_nan().cmp(&b.history.is_nan()).then(a.history.total_cmp(&b.history)))
                .cloned()
                .expect("a model has outputs")
        };
        let (own, whole) = (worst(&held), worst(&profile));
        AccuracyCheck {
            wind: label,
            method: method.name().to_string(),
            quantity: own.quantity,
            station_m: own.station_m,
            error: own.history,
            profile_quantity: whole.quantity,
            profile_station_m: whole.station_m,
            profile_error: whole.history,
            tolerance: setup.tolerance,
            cost_s: start.elapsed().as_secs_f64(),
            allowed_above_tolerance: false,
        }
    }

    /// Whether the difference is within the tolerance.
    pub fn passed(&self) -> bool {
        self.error <= self.tolerance
    }

    /// The output with the propagator's largest error, as a reader would name it.
    fn output(&self) -> String {
        output_name(&self.quantity, self.station_m)
    }

    /// The check as a verdict: accepted within the tolerance, or above it when the user
    /// allows it (then marked); else refused, naming the output, the error and the fix.
    pub fn verdict(mut self, setup: &Setup, allow: bool) -> Verdict {
        if self.passed() {
            return Verdict::Accepted(self);
        }
        if allow {
            self.allowed_above_tolerance = true;
            return Verdict::Accepted(self);
        }
        let fix = if setup.explicit_method() {
            "remove the [propagator] table (method \"auto\" builds to the tolerance) or shorten propagator.subinterval_s"
        } else {
            "check the model's tables near the time of the difference (`windload validate` shows every output)"
        };
        Verdict::Refused(format!(
            "{}: accuracy check on {}: {} differs from the reference integrator by {:.2e} of its peak, above \
             validate.tolerance = {:.1e}; nothing was run or written. To fix: {fix}; --allow-inaccurate writes \
             anyway and records it in the outputs",
            setup.source.display(),
            self.wind,
            self.output(),
            self.error,
            self.tolerance
        ))
    }

    /// What a user should read on stderr, if anything: always for an explicitly chosen
    /// method (the estimated error of the user's choice), and when above the tolerance.
    pub fn warning(&self, setup: &Setup) -> Option<String> {
        let measured = format!(
            "{:.2e} of the peak of {} against the reference integrator on {} (tolerance {:.1e})",
            self.error,
            self.output(),
            self.wind,
            self.tolerance
        );
        let mut lines = Vec::new();
        if self.allowed_above_tolerance {
            lines.push(format!("warning: accuracy check failed, written anyway (--allow-inaccurate): {measured}"));
        } else if setup.explicit_method() {
            lines.push(format!(
                "warning: propagator method \"{}\" on {} subintervals chosen in [propagator]: error {measured}",
                self.method,
                setup.schedule.lengths.len()
            ));
        }
        if self.profile_error > self.tolerance {
            lines.push(format!(
                "warning: holding the wind linearly between output times of {} s differs from the profile as given \
                 by {:.2e} of the peak of {} on {} (tolerance {:.1e}): the profile has structure finer than the \
                 output step; a smaller analysis.output_step_s reduces it (as its square)",
                setup.grid.step_s,
                self.profile_error,
                output_name(&self.profile_quantity, self.profile_station_m),
                self.wind,
                self.tolerance
            ));
        }
        (!lines.is_empty()).then(|| lines.join("\n"))
    }

    /// One line for a run's summary.
    pub fn summary(&self) -> String {
        format!(
            "accuracy check ({:.2} s) on {}: method {} within {:.2e} of the reference integrator ({}), tolerance \
             {:.1e}{}; with the wind as given, not held between output times: {:.2e} ({})",
            self.cost_s,
            self.wind,
            self.method,
            self.error,
            self.output(),
            self.tolerance,
            if self.allowed_above_tolerance { ", ABOVE the tolerance, written as allowed" } else { "" },
            self.profile_error,
            output_name(&self.profile_quantity, self.profile_station_m),
        )
    }

    /// The provenance entry (JSON).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("the check serialises")
    }
}

/// An output as a reader would name it: `bending_moment at 60 m`.
fn output_name(quantity: &str, station_m: Option<f64>) -> String {
    match station_m {
        Some(x) => format!("{quantity} at {x} m"),
        None => quantity.to_string(),
    }
}
