//! `windload validate`: the propagators against the reference integrator.
//!
//! For each output the difference is measured relative to that output's peak over the
//! window, `max_k |u_k − u_ref,k| / max_k |u_ref,k|`, which stays meaningful where an
//! output crosses zero; the peak itself is compared too, `| max|u| − max|u_ref| | / max|u_ref|`.

use crate::config::Setup;
use crate::propagate::Method;
use crate::reference::{self, Tolerance};
use crate::simulate::response;
use crate::wind::PlaneWind;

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
    /// Per output.
    pub outputs: Vec<OutputError>,
}

impl MethodReport {
    /// Largest history difference over all outputs.
    pub fn worst(&self) -> f64 {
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
    MethodReport { method: method.name(), outputs }
}

/// Reference solution and every method on the setup's schedule; the configured method first.
pub fn validate(setup: &Setup, wind: &PlaneWind) -> (Vec<f64>, Vec<MethodReport>) {
    let reference = reference::solve(&setup.model, &setup.grid, &setup.z0, wind, Tolerance::default());
    let mut methods = vec![setup.method];
    methods.extend(Method::ALL.iter().copied().filter(|&m| m != setup.method));
    let reports = methods
        .into_iter()
        .map(|m| compare(setup, m, &response(&setup.propagator(m), wind), &reference))
        .collect();
    (reference, reports)
}
