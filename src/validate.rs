//! `windload validate`: the propagators against the reference integrator.
//!
//! For each output the difference is measured relative to that output's peak over the
//! window, `max_k |u_k − u_ref,k| / max_k |u_ref,k|`, which stays meaningful where an
//! output crosses zero; the peak itself is compared too, `| max|u| − max|u_ref| | / max|u_ref|`.

use crate::config::Setup;
use crate::error::Result;
use crate::propagate::{Method, PlaneWind};
use crate::reference::{self, Tolerance};

/// Differences of one output for one method.
#[derive(Debug, Clone, serde::Serialize)]
pub struct OutputError {
    /// Quantity name.
    pub quantity: String,
    /// Station, m, if any.
    pub station_m: Option<f64>,
    /// Largest difference over the window, relative to the reference peak.
    pub history: f64,
    /// Difference of the peak |value|, relative to the reference peak.
    pub peak: f64,
}

/// One method's comparison with the reference.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MethodReport {
    /// Method name.
    pub method: &'static str,
    /// Per output (empty when the method could not be built).
    pub outputs: Vec<OutputError>,
    /// Why the method could not be built for this model, if it could not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unavailable: Option<String>,
}

impl MethodReport {
    /// Largest history difference over all outputs.
    pub fn worst(&self) -> f64 {
        if self.unavailable.is_some() {
            return f64::INFINITY;
        }
        self.outputs.iter().map(|o| o.history).fold(0.0, f64::max)
    }
}

/// Compare `values` ((K+1)×p) with the reference solution `reference`.
pub fn compare(setup: &Setup, method: Method, values: &[f64], reference: &[f64]) -> MethodReport {
    let p = setup.model.p();
    let times = setup.grid.steps + 1;
    let outputs = setup
        .model
        .outputs
        .iter()
        .enumerate()
        .map(|(j, o)| {
            let mut diff: f64 = 0.0;
            let mut peak: f64 = 0.0;
            let mut peak_ref: f64 = 0.0;
            for k in 0..times {
                let (u, r) = (values[k * p + j], reference[k * p + j]);
                diff = diff.max((u - r).abs());
                peak = peak.max(u.abs());
                peak_ref = peak_ref.max(r.abs());
            }
            let scale = if peak_ref > 0.0 { peak_ref } else { 1.0 };
            OutputError {
                quantity: o.quantity.clone(),
                station_m: o.station_m,
                history: diff / scale,
                peak: (peak - peak_ref).abs() / scale,
            }
        })
        .collect();
    MethodReport { method: method.name(), outputs, unavailable: None }
}

/// Reference solution and every method (the subinterval methods on the setup's
/// schedule); the configured method first. The configured method must build (its error is
/// the command's); another that cannot be built for this model (subintervals too long for
/// its stiffness) is reported as unavailable, with the reason.
pub fn validate(setup: &Setup, wind: &PlaneWind) -> Result<(Vec<f64>, Vec<MethodReport>)> {
    let configured = setup.propagator(setup.method)?;
    let reference = reference::solve(&setup.model, &setup.grid, &setup.z0, wind, Tolerance::default());
    let mut reports = vec![compare(setup, setup.method, &configured.response(wind), &reference)];
    for method in Method::ALL.into_iter().filter(|&m| m != setup.method) {
        reports.push(match setup.propagator(method) {
            Ok(propagator) => compare(setup, method, &propagator.response(wind), &reference),
            Err(e) => MethodReport { method: method.name(), outputs: Vec::new(), unavailable: Some(e.to_string()) },
        });
    }
    Ok((reference, reports))
}
