//! Constant-coefficient cases with closed-form answers (to 1e-10 relative).
//!
//! With A and B constant every method is exact for a wind linear between output times
//! (first-order hold), so step and ramp winds must match their closed forms to round-off.
//! A sinusoidal wind is checked twice: against the closed-form response to its
//! piecewise-linear interpolant (exact, built by superposing ramp responses), and against
//! the continuous sinusoid's closed form, which the first-order hold meets to O(h²).

mod common;

use common::{constant_model, relative_error};
use windload::propagate::Method;

/// One test system: matrices and the closed-form step and ramp responses of state 0.
struct System {
    name: &'static str,
    a: Vec<Vec<f64>>,
    b: Vec<f64>,
    step: Box<dyn Fn(f64) -> f64>,
    ramp: Box<dyn Fn(f64) -> f64>,
}

fn systems() -> Vec<System> {
    let (a, bd) = (0.7, 1.3);
    let (w, bo) = (2.0, 0.5);
    let (zeta, wn, bz): (f64, f64, f64) = (0.2, 3.0, 2.0);
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    vec![
        System {
            name: "scalar decay",
            a: vec![vec![-a]],
            b: vec![bd],
            step: Box::new(move |t| bd / a * (1.0 - (-a * t).exp())),
            ramp: Box::new(move |t| bd / a * (t - (1.0 - (-a * t).exp()) / a)),
        },
        System {
            name: "undamped oscillator",
            a: vec![vec![0.0, 1.0], vec![-w * w, 0.0]],
            b: vec![0.0, bo],
            step: Box::new(move |t| bo / (w * w) * (1.0 - (w * t).cos())),
            ramp: Box::new(move |t| bo / (w * w) * (t - (w * t).sin() / w)),
        },
        System {
            name: "damped oscillator",
            a: vec![vec![0.0, 1.0], vec![-wn * wn, -2.0 * zeta * wn]],
            b: vec![0.0, bz],
            step: Box::new(move |t| {
                let e = (-zeta * wn * t).exp();
                bz / (wn * wn) * (1.0 - e * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin()))
            }),
            ramp: Box::new(move |t| {
                let e = (-zeta * wn * t).exp();
                bz / (wn * wn)
                    * (t - 2.0 * zeta / wn
                        + e * (2.0 * zeta / wn * (wd * t).cos() + (2.0 * zeta * zeta - 1.0) / wd * (wd * t).sin()))
            }),
        },
    ]
}

const WINDOW: (f64, f64, f64) = (0.0, 10.0, 0.01);

/// State 0 of the propagated response to samples `w` (one per output time).
fn propagate(sys: &System, method: Method, w: &[f64]) -> Vec<f64> {
    let dir = tempfile::tempdir().unwrap();
    let body = format!("method = \"{}\"\nsubinterval_s = 0.5", method.name());
    let setup = constant_model(dir.path(), &sys.a, &sys.b, WINDOW, &body);
    let prop = setup.propagator(method);
    let mut out = vec![0.0; prop.times() * prop.p];
    prop.run(w, &mut out);
    out.iter().step_by(prop.p).copied().collect()
}

fn times() -> Vec<f64> {
    (0..=1000).map(|k| k as f64 * WINDOW.2).collect()
}

#[test]
fn step_and_ramp_winds_match_closed_forms() {
    for sys in systems() {
        for method in Method::ALL {
            let t = times();
            let step = propagate(&sys, method, &vec![1.0; t.len()]);
            let exact: Vec<f64> = t.iter().map(|&t| (sys.step)(t)).collect();
            let e = relative_error(&step, &exact);
            assert!(e < 1e-10, "{} {}: step error {e:e}", sys.name, method.name());
            let ramp = propagate(&sys, method, &t);
            let exact: Vec<f64> = t.iter().map(|&t| (sys.ramp)(t)).collect();
            let e = relative_error(&ramp, &exact);
            assert!(e < 1e-10, "{} {}: ramp error {e:e}", sys.name, method.name());
        }
    }
}

#[test]
fn sinusoidal_wind_matches_its_interpolant_exactly() {
    let omega = 1.7;
    let t = times();
    let h = WINDOW.2;
    let w: Vec<f64> = t.iter().map(|&t| (omega * t).sin()).collect();
    // The interpolant is w0 + Σ_j Δslope_j · ramp(t − t_j): superpose closed-form ramps.
    let slopes: Vec<f64> = w.windows(2).map(|p| (p[1] - p[0]) / h).collect();
    for sys in systems() {
        let exact: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(k, &tk)| {
                let mut y = w[0] * (sys.step)(tk);
                for j in 0..k {
                    let change = if j == 0 { slopes[0] } else { slopes[j] - slopes[j - 1] };
                    y += change * (sys.ramp)(tk - t[j]);
                }
                y
            })
            .collect();
        for method in Method::ALL {
            let e = relative_error(&propagate(&sys, method, &w), &exact);
            assert!(e < 1e-10, "{} {}: sinusoid error {e:e}", sys.name, method.name());
        }
    }
}

#[test]
fn sinusoidal_wind_converges_to_the_continuous_closed_form() {
    // Scalar decay driven by sin(Ωt): z = b/(a²+Ω²)(a sin Ωt − Ω cos Ωt + Ω e^{−at}).
    let (a, b, omega) = (0.7, 1.3, 1.7);
    let sys = &systems()[0];
    let t = times();
    let w: Vec<f64> = t.iter().map(|&t| (omega * t).sin()).collect();
    let exact: Vec<f64> = t
        .iter()
        .map(|&t| b / (a * a + omega * omega) * (a * (omega * t).sin() - omega * (omega * t).cos() + omega * (-a * t).exp()))
        .collect();
    let e = relative_error(&propagate(sys, Method::Mean, &w), &exact);
    // First-order hold of a sinusoid: error about (Ωh)²/12 ≈ 2.4e-5 of the amplitude.
    assert!(e < 5e-5 && e > 1e-7, "continuous sinusoid error {e:e}");
}

#[test]
fn ramp_through_the_profile_path() {
    // Altitude = 100 m/s · t and wind = 0.01 s⁻¹ · altitude: the model sees w = t.
    let sys = &systems()[0];
    let dir = tempfile::tempdir().unwrap();
    let setup = constant_model(dir.path(), &sys.a, &sys.b, WINDOW, "method = \"mean\"\nsubinterval_s = 1.0");
    let profile = windload::wind::Profile::parse_in_plane_csv(
        std::path::Path::new("ramp.csv"),
        "altitude_m,wind_mps\n0,0\n2000,20\n",
    )
    .unwrap();
    let wind = windload::simulate::plane_wind(&setup, &profile, windload::wind::Coverage::Error).unwrap();
    let values = windload::simulate::response(&setup.propagator(Method::Mean), &wind);
    let exact: Vec<f64> = times().iter().map(|&t| (sys.ramp)(t)).collect();
    let e = relative_error(&values, &exact);
    assert!(e < 1e-10, "ramp through the profile: {e:e}");
}
