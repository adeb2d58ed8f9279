//! Constant-coefficient cases with closed-form answers (to 1e-10 relative).
//!
//! With A and B constant every method is exact for a wind linear between output times
//! (first-order hold), so step and ramp winds must match their closed forms to round-off.
//! A sinusoidal wind is checked twice: against the closed-form response to its
//! piecewise-linear interpolant (exact, built by superposing ramp responses), and against
//! the continuous sinusoid's closed form, which the first-order hold meets to O(h²).

use crate::common::{self, constant_model, relative_error};
use windload::propagate::Method;
use windload::wind::{plane_wind, Coverage, SpeedLimit};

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
    // The subinterval methods on 0.5 s subintervals; `auto` chooses its own sub-steps.
    let body = match method {
        Method::Auto => "method = \"auto\"".to_string(),
        _ => format!("method = \"{}\"\nsubinterval_s = 0.5", method.name()),
    };
    let setup = constant_model(dir.path(), &sys.a, &sys.b, WINDOW, &body);
    let prop = setup.propagator(method).unwrap();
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
        SpeedLimit::default(),
    )
    .unwrap();
    let wind = plane_wind(&setup.model, &setup.grid, &profile, Coverage::Error, SpeedLimit::default()).unwrap();
    let values = setup.propagator(Method::Mean).unwrap().response(&wind);
    let exact: Vec<f64> = times().iter().map(|&t| (sys.ramp)(t)).collect();
    let e = relative_error(&values, &exact);
    assert!(e < 1e-10, "ramp through the profile: {e:e}");
}

/// A lightly damped oscillator near 5 Hz (ζ = 0.01) whose frequency zigzags between 4.5 and
/// 5.5 Hz through table rows 0.5 s apart, driven by the wind as a force, written as a
/// state-space config in `dir` with `extra` appended (a `[propagator]` table, `[winds]`).
/// Altitude is 100 m/s · t, so the 1-cosine gust of 50 m at 300 m is a 0.5 s pulse at 3 s;
/// the profile has a point at every output time's altitude (1 m apart), so the wind held
/// linearly between output times is the exact one and only the propagator is measured.
fn stiff_oscillator(dir: &std::path::Path, extra: &str) -> std::path::PathBuf {
    let zeta = 0.01;
    let mut csv = String::from("t_s,matrix,row,col,value\n");
    for row in 0..=20 {
        let t = row as f64 * 0.5;
        let omega = 2.0 * std::f64::consts::PI * if row % 2 == 0 { 4.5 } else { 5.5 };
        for (entry, value) in [("A,0,1", 1.0), ("A,1,0", -omega * omega), ("A,1,1", -2.0 * zeta * omega), ("B,1,0", 40.0)] {
            csv += &format!("{t},{entry},{value}\n");
        }
        csv += &format!("{t},C,0,0,1\n{t},C,1,1,1\n");
    }
    std::fs::write(dir.join("matrices.csv"), csv).unwrap();
    std::fs::write(dir.join("trajectory.csv"), "t_s,altitude_m\n0,0\n10,1000\n").unwrap();
    let mut gust = String::from("altitude_m,wind_mps\n");
    for i in 0..=1000 {
        let h = i as f64;
        let w = if (275.0..=325.0).contains(&h) { 5.0 * (1.0 - (2.0 * std::f64::consts::PI * (h - 275.0) / 50.0).cos()) } else { 0.0 };
        gust += &format!("{h},{w}\n");
    }
    std::fs::write(dir.join("gust.csv"), gust).unwrap();
    let toml = format!(
        "[vehicle]\nmodel = \"state_space\"\nmatrices = \"matrices.csv\"\ntrajectory = \"trajectory.csv\"\n\
         flight_azimuth_deg = 0.0\nstates = [{{ name = \"q\", unit = \"m\" }}, {{ name = \"q_dot\", unit = \"m/s\" }}]\n\
         inputs = [\"pitch\"]\noutputs = [{{ quantity = \"displacement\", unit = \"m\" }}, {{ quantity = \"rate\", unit = \"m/s\" }}]\n\n\
         [analysis]\nstart_s = 1.0\nend_s = 9.0\noutput_step_s = 0.01\n\n{extra}\n"
    );
    let path = dir.join("oscillator.toml");
    std::fs::write(&path, toml).unwrap();
    path
}

/// The oscillator's largest difference from the reference integrator, relative to each
/// output's peak, with `propagator` as its `[propagator]` table (empty: the defaults).
fn oscillator_error(propagator: &str) -> windload::Result<f64> {
    use windload::config::{ConfigSource, Setup};
    let dir = tempfile::tempdir().unwrap();
    let setup = Setup::load(ConfigSource::File(stiff_oscillator(dir.path(), propagator))).unwrap();
    let profile = windload::wind::Profile::read_csv(&dir.path().join("gust.csv"), SpeedLimit::default()).unwrap();
    let wind = plane_wind(&setup.model, &setup.grid, &profile, Coverage::Error, SpeedLimit::default()).unwrap();
    let reference =
        windload::reference::solve(&setup.model, &setup.grid, &setup.z0, &wind, windload::reference::Tolerance::default());
    let values = setup.propagator(setup.method)?.response(&wind);
    Ok(windload::validate::compare(&setup, setup.method, &values, &reference).worst())
}

#[test]
fn a_stiff_oscillator_through_half_second_rows_is_accurate_at_the_defaults() {
    let auto = oscillator_error("").unwrap();
    println!("5 Hz oscillator at the defaults: {auto:.3e}");
    assert!(auto < 1e-5, "defaults: {auto:e} of the peak (tolerance 1e-4)");
    // The fourth-order Magnus expansion over 0.5 s subintervals is far outside its reach
    // here (ω τ ≈ 16): refused as not finite, or far off.
    match oscillator_error("[propagator]\nmethod = \"magnus4\"\nsubinterval_s = 0.5") {
        Ok(e) => assert!(e > 1e-2, "magnus4 on 0.5 s: {e:e}"),
        Err(e) => assert!(e.to_string().contains("not finite"), "{e}"),
    }
}

/// Every run checks itself: a deliberately coarse explicit schedule fails the accuracy
/// check before anything is written (exit 1, naming the output, the error and the fix);
/// `--allow-inaccurate` writes and records it; the defaults pass and record the check.
#[test]
fn the_run_self_check_fails_a_coarse_explicit_schedule() {
    let dir = tempfile::tempdir().unwrap();
    let winds = "[winds]\nseed = 1\n\n[[winds.sources]]\nkind = \"file\"\npaths = [\"gust.csv\"]\n";
    let coarse = stiff_oscillator(dir.path(), &format!("[propagator]\nmethod = \"mean\"\nsubinterval_s = 0.5\n\n{winds}"));
    let (coarse, gust) = (coarse.to_str().unwrap(), dir.path().join("gust.csv"));
    let out = dir.path().join("out");
    let history = dir.path().join("history.parquet");
    for args in [
        vec!["run", coarse, "--out", out.to_str().unwrap()],
        vec!["simulate", coarse, "--wind", gust.to_str().unwrap(), "--out", history.to_str().unwrap()],
    ] {
        let result = common::windload(&args);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(1), "{args:?}: {stderr}");
        for fragment in ["accuracy check", "validate.tolerance", "remove the [propagator] table", "of its peak"] {
            assert!(stderr.contains(fragment), "`{fragment}` missing: {stderr}");
        }
        assert!(!out.exists() && !history.exists(), "nothing is written");
    }
    let allowed = common::windload(&["run", coarse, "--out", out.to_str().unwrap(), "--allow-inaccurate", "--json"]);
    assert_eq!(allowed.status.code(), Some(0), "{}", String::from_utf8_lossy(&allowed.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&allowed.stdout).unwrap();
    assert_eq!(summary["accuracy_check"]["allowed_above_tolerance"], true, "{summary}");
    assert!(summary["accuracy_check"]["error"].as_f64().unwrap() > 1e-4);
    let (schema, _) = common::read_parquet(&out.join("design_loads.parquet"));
    let recorded = &schema.metadata()["windload.accuracy_check"];
    assert!(recorded.contains("\"allowed_above_tolerance\":true"), "{recorded}");

    let fine = stiff_oscillator(dir.path(), winds);
    let out = dir.path().join("out_auto");
    let result = common::windload(&["run", fine.to_str().unwrap(), "--out", out.to_str().unwrap(), "--json"]);
    assert_eq!(result.status.code(), Some(0), "{}", String::from_utf8_lossy(&result.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    let check = &summary["accuracy_check"];
    assert!(check["error"].as_f64().unwrap() < 1e-5 && check["method"] == "auto", "{check}");
    assert_eq!(check["wind"], "wind 0 (winds.sources[0] file)");
}
