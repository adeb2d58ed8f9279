//! Convergence order of the propagators on the time-varying reference vehicle.
//!
//! The error is the largest difference over all outputs and times, relative to each
//! output's peak, against the reference integrator. The wind is linear in altitude, so the
//! wind the propagator holds linearly between output times is exactly the one the
//! reference integrates, and only the approximation of the subintervals is measured (a
//! gust sampled every 25 m adds a floor of about 2e-5 from its kinks between output
//! times). The order is the slope of a least-squares line through (log τ, log error) over
//! a decade of τ.

use crate::common::reference_vehicle;
use windload::wind::{plane_wind, Coverage, Profile, SpeedLimit};
use windload::reference::{solve, Tolerance};
use windload::validate::compare;

fn slope(points: &[(f64, f64)]) -> f64 {
    let xs: Vec<f64> = points.iter().map(|p| p.0.ln()).collect();
    let ys: Vec<f64> = points.iter().map(|p| p.1.ln()).collect();
    let (mx, my) = (xs.iter().sum::<f64>() / xs.len() as f64, ys.iter().sum::<f64>() / ys.len() as f64);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

/// (τ, error) for a method over the given subinterval lengths.
fn errors(method_body: &str, taus: &[f64]) -> Vec<(f64, f64)> {
    let mut reference = None;
    taus.iter()
        .map(|&tau| {
            let dir = tempfile::tempdir().unwrap();
            let setup = reference_vehicle(dir.path(), &format!("{method_body}\nsubinterval_s = {tau}"));
            let profile = Profile::parse_in_plane_csv(
                std::path::Path::new("linear.csv"),
                "altitude_m,wind_mps\n0,0\n70000,140\n",
                SpeedLimit::default(),
            )
            .unwrap();
            let wind = plane_wind(&setup.model, &setup.grid, &profile, Coverage::Error, SpeedLimit::default()).unwrap();
            let r = reference
                .get_or_insert_with(|| solve(&setup.model, &setup.grid, &setup.z0, &wind, Tolerance::default()));
            let values = setup.propagator(setup.method).unwrap().response(&wind);
            let err = compare(&setup, setup.method, &values, r).worst();
            println!("{method_body:<32} tau {tau:>4} s  error {err:.3e}");
            (tau, err)
        })
        .collect()
}

const DECADE: [f64; 4] = [0.2, 0.5, 1.0, 2.0];

#[test]
fn first_approximation_is_second_order() {
    let s = slope(&errors("method = \"mean\"", &DECADE));
    println!("mean: slope {s:.3}");
    assert!((1.8..=2.2).contains(&s), "first approximation slope {s}");
}

#[test]
fn second_approximation_converges_as_its_series_order() {
    // Eq. 22 as printed keeps ψ to s²: its local error is O(τ³) like the mean's, so its
    // global order is 2 too; each further term of the series adds one order.
    let measured: Vec<(usize, f64)> = [2usize, 3, 4]
        .iter()
        .map(|&order| {
            let s = slope(&errors(&format!("method = \"second\"\nseries_order = {order}"), &DECADE));
            println!("second, series order {order}: slope {s:.3}");
            (order, s)
        })
        .collect();
    for (order, s) in measured {
        let expected = order as f64;
        assert!(s > expected - 0.5 && s < expected + 0.5, "series order {order}: slope {s}");
    }
}

#[test]
fn magnus_step_is_fourth_order() {
    let s = slope(&errors("method = \"magnus4\"", &DECADE));
    println!("magnus4: slope {s:.3}");
    assert!((3.5..=4.5).contains(&s), "magnus slope {s}");
}
