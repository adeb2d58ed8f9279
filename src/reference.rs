//! A reference solution of the continuous model, for validation.
//!
//! Adaptive Dormand–Prince 5(4) on `dZ/dt = A(t)Z + B(t)W(h(t))` with the coefficients
//! evaluated at every stage (no subintervals, no frozen matrices, no hold on the wind).
//! The integration stops at every output time, every table row (kinks in the
//! coefficients and in h(t)) and every time the flight crosses an altitude of the wind
//! profile (kinks in the wind), so each leg is smooth and the tight tolerance is met.
//! Derived outputs (resultants) are formed from the linear ones at every output time, as
//! the propagators form them, so `validate` compares them too.

use nalgebra::DVector;

use crate::propagate::{Grid, PlaneWind};
use crate::vehicle::LtvModel;

/// Tolerances of the reference integration.
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    /// Relative tolerance per step.
    pub rtol: f64,
    /// Absolute tolerance per step, in state units.
    pub atol: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance { rtol: 1e-11, atol: 1e-14 }
    }
}

// Dormand–Prince 5(4) tableau.
const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
];
const B5: [f64; 7] = [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0];
const B4: [f64; 7] =
    [5179.0 / 57600.0, 0.0, 7571.0 / 16695.0, 393.0 / 640.0, -92097.0 / 339200.0, 187.0 / 2100.0, 1.0 / 40.0];

/// Times in `(a, b)` at which the piecewise-linear altitude `h(t)` crosses one of
/// `altitudes` (kinks of the wind seen in time).
fn wind_kinks(model: &LtvModel, altitudes: &[f64], a: f64, b: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut times: Vec<f64> = model.altitude.x.iter().copied().filter(|&t| t > a && t < b).collect();
    times.insert(0, a);
    times.push(b);
    for seg in times.windows(2) {
        let (t0, t1) = (seg[0], seg[1]);
        let (h0, h1) = (model.altitude_at(t0), model.altitude_at(t1));
        if h0 == h1 {
            continue;
        }
        let (lo, hi) = (h0.min(h1), h0.max(h1));
        for &alt in altitudes {
            if alt > lo && alt < hi {
                out.push(t0 + (alt - h0) / (h1 - h0) * (t1 - t0));
            }
        }
    }
    out
}

/// Solve the continuous model for one wind, `W(h(t))` with W linear in altitude between
/// the profile's points; outputs at the grid's times, (K+1)×p row-major.
pub fn solve(model: &LtvModel, grid: &Grid, z0: &[f64], wind: &PlaneWind, tol: Tolerance) -> Vec<f64> {
    let (t_start, t_end) = (grid.start_s, grid.end_s());
    let kinks = wind_kinks(model, &wind.table.x, t_start, t_end);
    integrate(model, grid, z0, kinks, |t, w| wind.eval_into(model.altitude_at(t), w), tol)
}

/// Solve the continuous model for the wind as the propagator holds it: `samples` at the
/// output times ((K+1)×m row-major), linear in time between them. Against this solution
/// the propagator's own error is measured, apart from the error of holding the wind.
pub fn solve_held(model: &LtvModel, grid: &Grid, z0: &[f64], samples: &[f64], tol: Tolerance) -> Vec<f64> {
    let m = model.m();
    let held = |t: f64, w: &mut [f64]| {
        let at = ((t - grid.start_s) / grid.step_s).clamp(0.0, grid.steps as f64);
        let k = (at.floor() as usize).min(grid.steps.saturating_sub(1));
        let f = (t - grid.time(k)) / grid.step_s;
        for (q, out) in w.iter_mut().enumerate() {
            let (lo, hi) = (samples[k * m + q], samples[(k + 1).min(grid.steps) * m + q]);
            *out = crate::table::linear::weighed(lo, hi, f);
        }
    };
    integrate(model, grid, z0, Vec::new(), held, tol)
}

/// The adaptive integration with the wind `wind_at(t, w)`, stopping at every output time,
/// table row and `kinks` (times where the wind has a kink).
fn integrate(
    model: &LtvModel,
    grid: &Grid,
    z0: &[f64],
    kinks: Vec<f64>,
    wind_at: impl Fn(f64, &mut [f64]),
    tol: Tolerance,
) -> Vec<f64> {
    let (n, m, p) = (model.n(), model.m(), model.p());
    let (t_start, t_end) = (grid.start_s, grid.end_s());
    let mut stops: Vec<(f64, Option<usize>)> = (0..=grid.steps).map(|k| (grid.time(k), Some(k))).collect();
    let extra = model.knots.iter().copied().filter(|&t| t > t_start && t < t_end);
    stops.extend(extra.chain(kinks).map(|t| (t, None)));
    stops.sort_by(|x, y| x.0.total_cmp(&y.0));

    let mut wbuf = vec![0.0; m];
    let mut rhs = |t: f64, z: &DVector<f64>| -> DVector<f64> {
        let (a, b) = model.eval_dynamics(t);
        wind_at(t, &mut wbuf);
        &a * z + &b * DVector::from_column_slice(&wbuf)
    };
    let mut out = vec![0.0; (grid.steps + 1) * p];
    let mut record = |k: usize, t: f64, z: &DVector<f64>| {
        let mats = model.eval(t);
        let mut w = vec![0.0; m];
        wind_at(t, &mut w);
        let u = &mats.c * z + &mats.d * DVector::from_column_slice(&w) + &mats.offset;
        let at = &mut out[k * p..(k + 1) * p];
        at[..u.len()].copy_from_slice(u.as_slice());
        model.complete_outputs(at);
    };

    let mut z = DVector::from_column_slice(z0);
    let mut t = t_start;
    let mut h = grid.step_s / 4.0;
    record(0, t, &z);
    let mut k = vec![DVector::zeros(n); 7];
    for &(stop, index) in &stops[1..] {
        if stop - t <= 1e-12 * stop.abs().max(1.0) {
            // A kink that coincides with an output time.
            if let Some(i) = index {
                record(i, stop, &z);
            }
            continue;
        }
        while t < stop {
            let last = h >= stop - t;
            let step = if last { stop - t } else { h };
            k[0] = rhs(t, &z);
            for s in 1..7 {
                let mut zs = z.clone();
                for (j, kj) in k.iter().enumerate().take(s) {
                    if A[s][j] != 0.0 {
                        zs.axpy(step * A[s][j], kj, 1.0);
                    }
                }
                k[s] = rhs(t + C[s] * step, &zs);
            }
            let mut z5 = z.clone();
            let mut err = DVector::zeros(n);
            for s in 0..7 {
                z5.axpy(step * B5[s], &k[s], 1.0);
                err.axpy(step * (B5[s] - B4[s]), &k[s], 1.0);
            }
            let ratio = (0..n)
                .map(|i| err[i].abs() / (tol.atol + tol.rtol * z[i].abs().max(z5[i].abs())))
                .fold(0.0, f64::max);
            if ratio <= 1.0 {
                t = if last { stop } else { t + step };
                z = z5;
            }
            let factor = if ratio == 0.0 { 5.0 } else { (0.9 * ratio.powf(-0.2)).clamp(0.2, 5.0) };
            if !(last && ratio <= 1.0) {
                h = step * factor;
            }
        }
        if let Some(i) = index {
            record(i, stop, &z);
        }
    }
    out
}
