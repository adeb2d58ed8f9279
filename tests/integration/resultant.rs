//! Resultants of a two-plane vehicle (`vehicle.resultants`): √(pitch² + yaw²) formed at
//! every output step, with peaks, envelopes and validation like any output, the same bits
//! on every path, and every mismatch in the declaration refused.
//!
//! The vehicle is two damped oscillators, one per plane (ω = 3 rad/s, ζ = 0.3), each
//! driven by its plane's wind, with bending moments at two stations per plane (pitch and
//! yaw listed in different orders), displacements without a station (each one state
//! alone, which the kernel reads without forming a combination) and the two wind inputs
//! themselves (the wind alone).

use std::path::{Path, PathBuf};

use crate::common::{self, expect_refused, f64_column, read_parquet, s, str_column, u64_column, windload};
use windload::config::{ConfigSource, Setup};

/// One linear output: `(quantity, unit, station_m, C row, D row)`.
type Output = (&'static str, &'static str, Option<f64>, [f64; 4], [f64; 2]);

/// `vehicle.outputs` of the test vehicle.
const OUTPUTS: [Output; 8] = [
    ("bending_moment_pitch", "N*m", Some(10.0), [2.0e5, 1.0e4, 0.0, 0.0], [50.0, 0.0]),
    ("bending_moment_yaw", "N*m", Some(20.0), [0.0, 0.0, 1.5e5, 2.0e4], [0.0, 0.0]),
    ("bending_moment_pitch", "N*m", Some(20.0), [1.5e5, 2.0e4, 0.0, 0.0], [0.0, 0.0]),
    ("bending_moment_yaw", "N*m", Some(10.0), [0.0, 0.0, 2.0e5, 1.0e4], [0.0, 50.0]),
    ("displacement_pitch", "m", None, [1.0, 0.0, 0.0, 0.0], [0.0, 0.0]),
    ("displacement_yaw", "m", None, [0.0, 0.0, 1.0, 0.0], [0.0, 0.0]),
    ("wind_pitch", "m/s", None, [0.0; 4], [1.0, 0.0]),
    ("wind_yaw", "m/s", None, [0.0; 4], [0.0, 1.0]),
];

/// The resultants declared; their outputs follow the eight linear ones in this order.
const RESULTANTS: &str = "resultants = [\n\
    { quantity = \"bending_moment\", of = [\"bending_moment_pitch\", \"bending_moment_yaw\"] },\n\
    { quantity = \"displacement\", of = [\"displacement_pitch\", \"displacement_yaw\"] },\n\
    { quantity = \"wind_speed\", of = [\"wind_pitch\", \"wind_yaw\"] },\n]";

/// `vehicle.outputs` as TOML.
fn outputs_toml() -> String {
    let line = |&(q, u, s, _, _): &Output| match s {
        Some(x) => format!("  {{ quantity = \"{q}\", unit = \"{u}\", station_m = {x:.1} }},\n"),
        None => format!("  {{ quantity = \"{q}\", unit = \"{u}\" }},\n"),
    };
    format!("outputs = [\n{}]", OUTPUTS.iter().map(line).collect::<String>())
}

/// A wind from the east/north components `(u, v)` at altitude h, every 25 m from 0 to 3 km.
fn profile_csv(wind: impl Fn(f64) -> (f64, f64)) -> String {
    let mut s = String::from("altitude_m,u_mps,v_mps\n");
    for i in 0..=120 {
        let h = i as f64 * 25.0;
        let (u, v) = wind(h);
        s += &format!("{h},{u},{v}\n");
    }
    s
}

/// A 1-cosine bump of `amplitude` over `[from, from + length]` m.
fn bump(h: f64, from: f64, length: f64, amplitude: f64) -> f64 {
    if (from..=from + length).contains(&h) {
        0.5 * amplitude * (1.0 - (2.0 * std::f64::consts::PI * (h - from) / length).cos())
    } else {
        0.0
    }
}

/// The test vehicle in `dir` (flying north at 100 m/s, so the yaw wind is u and the pitch
/// wind −v), its config with `outputs` and `resultants` as given, and a wind file: a
/// 10 m/s eastward bump at 300-700 m (yaw, t = 3-7 s) and an 8 m/s southward one at
/// 1100-1500 m (pitch, t = 11-15 s), so the planes peak seconds apart. The config's
/// ensemble is 40 stochastic winds (blowing from any direction) and that wind file.
fn vehicle(dir: &Path, outputs: &str, resultants: &str) -> PathBuf {
    let mut csv = String::from("t_s,matrix,row,col,value\n");
    for t in [0.0, 1000.0] {
        for plane in 0..2 {
            let (q, qd) = (2 * plane, 2 * plane + 1);
            csv += &format!("{t},A,{q},{qd},1\n{t},A,{qd},{q},-9\n{t},A,{qd},{qd},-1.8\n{t},B,{qd},{plane},1\n");
        }
        for (j, (_, _, _, c, d)) in OUTPUTS.iter().enumerate() {
            for (i, v) in c.iter().enumerate().filter(|(_, v)| **v != 0.0) {
                csv += &format!("{t},C,{j},{i},{v}\n");
            }
            for (i, v) in d.iter().enumerate().filter(|(_, v)| **v != 0.0) {
                csv += &format!("{t},D,{j},{i},{v}\n");
            }
        }
    }
    std::fs::write(dir.join("matrices.csv"), csv).unwrap();
    std::fs::write(dir.join("trajectory.csv"), "t_s,altitude_m\n0,0\n1000,100000\n").unwrap();
    let wind = profile_csv(|h| (bump(h, 300.0, 400.0, 10.0), -bump(h, 1100.0, 400.0, 8.0)));
    std::fs::write(dir.join("wind.csv"), wind).unwrap();
    let toml = format!(
        "[vehicle]\nmodel = \"state_space\"\nmatrices = \"matrices.csv\"\ntrajectory = \"trajectory.csv\"\n\
         flight_azimuth_deg = 0.0\n\
         states = [{{ name = \"q_pitch\", unit = \"m\" }}, {{ name = \"q_pitch_dot\", unit = \"m/s\" }}, \
         {{ name = \"q_yaw\", unit = \"m\" }}, {{ name = \"q_yaw_dot\", unit = \"m/s\" }}]\n\
         inputs = [\"pitch\", \"yaw\"]\n{outputs}\n{resultants}\n\n\
         [analysis]\nstart_s = 0.0\nend_s = 20.0\noutput_step_s = 0.01\n\n\
         [propagator]\nmethod = \"magnus4\"\nsubinterval_s = 0.5\n\n\
         [winds]\nseed = 11\ngrid_top_m = 3000.0\n\n\
         [[winds.sources]]\nkind = \"stochastic\"\ncount = 40\n\
         direction_from_deg = {{ dist = \"uniform\", min = 0.0, max = 360.0 }}\n\
         jet = {{ peak_speed_mps = {{ dist = \"uniform\", min = 5.0, max = 30.0 }}, \
         peak_altitude_m = {{ dist = \"uniform\", min = 600.0, max = 1400.0 }}, \
         thickness_m = {{ dist = \"fixed\", value = 600.0 }} }}\n\
         gust = {{ amplitude_mps = {{ dist = \"uniform\", min = 2.0, max = 8.0 }}, \
         length_m = {{ dist = \"uniform\", min = 60.0, max = 200.0 }}, \
         altitude_m = {{ dist = \"uniform\", min = 300.0, max = 1700.0 }} }}\n\
         turbulence = {{ sigma_mps = 1.0 }}\n\n\
         [[winds.sources]]\nkind = \"file\"\npaths = [\"wind.csv\"]\n\n\
         [run]\nblock_size = 16\nenvelope_window_s = 0.5\n"
    );
    let path = dir.join("two_plane.toml");
    std::fs::write(&path, toml).unwrap();
    path
}


/// The rows of a long-form output (quantity, station) from a history or peaks table.
fn rows_of(q: &[String], st: &[Option<f64>], quantity: &str, station: Option<f64>) -> Vec<usize> {
    (0..q.len()).filter(|&i| q[i] == quantity && st[i] == station).collect()
}

/// Largest |value|.
fn peak_abs(values: &[f64]) -> f64 {
    values.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

#[test]
fn simulate_forms_the_resultant_at_every_step_and_its_peak_is_not_the_resultant_of_peaks() {
    let dir = tempfile::tempdir().unwrap();
    let config = vehicle(dir.path(), &outputs_toml(), RESULTANTS);
    let history = dir.path().join("history.parquet");
    let result = windload(&["simulate", s(&config), "--wind", s(&dir.path().join("wind.csv")), "--out", s(&history)]);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    let (_, h) = read_parquet(&history);
    let (q, st, unit, value) =
        (str_column(&h, "quantity"), f64_column(&h, "station_m"), str_column(&h, "unit"), f64_column(&h, "value"));
    let times = 2001;
    // The outputs in order: the linear ones, then the derived ones in the order of their
    // first component's outputs, in the components' unit.
    let order: Vec<(String, Option<f64>, String)> =
        (0..q.len()).step_by(times).map(|i| (q[i].clone(), st[i], unit[i].clone())).collect();
    let mut expected: Vec<(String, Option<f64>, String)> =
        OUTPUTS.iter().map(|(q, u, s, _, _)| (q.to_string(), *s, u.to_string())).collect();
    for (q, s, u) in [
        ("bending_moment", Some(10.0), "N*m"),
        ("bending_moment", Some(20.0), "N*m"),
        ("displacement", None, "m"),
        ("wind_speed", None, "m/s"),
    ] {
        expected.push((q.to_string(), s, u.to_string()));
    }
    assert_eq!(order, expected);
    let series = |quantity: &str, station: Option<f64>| -> Vec<f64> {
        rows_of(&q, &st, quantity, station).into_iter().map(|i| value[i].unwrap()).collect()
    };
    for (pitch, yaw, resultant, station) in [
        ("bending_moment_pitch", "bending_moment_yaw", "bending_moment", Some(10.0)),
        ("bending_moment_pitch", "bending_moment_yaw", "bending_moment", Some(20.0)),
        ("displacement_pitch", "displacement_yaw", "displacement", None),
        ("wind_pitch", "wind_yaw", "wind_speed", None),
    ] {
        let (p, y, r) = (series(pitch, station), series(yaw, station), series(resultant, station));
        assert_eq!(r.len(), times);
        // (a) the resultant at every step, bit for bit.
        for k in 0..times {
            assert_eq!(r[k].to_bits(), (p[k] * p[k] + y[k] * y[k]).sqrt().to_bits(), "{resultant} {station:?} step {k}");
        }
        // (b) the planes peak seconds apart, so the resultant's peak is well below the
        // resultant of the component peaks (and at least the larger component peak).
        let (pp, py, pr) = (peak_abs(&p), peak_abs(&y), peak_abs(&r));
        assert!(pp > 0.0 && py > 0.0, "{resultant}: both planes respond");
        assert!(pr >= pp.max(py), "{resultant} {station:?}: {pr} below a component peak");
        assert!(pr < 0.9 * pp.hypot(py), "{resultant} {station:?}: peak {pr}, resultant of the peaks {}", pp.hypot(py));
    }
    // The wind inputs' resultant is the profile's horizontal speed: at t = 5 s (500 m) the
    // eastward bump at its crest, 10 m/s.
    assert!((series("wind_speed", None)[500] - 10.0).abs() < 1e-12);
}

#[test]
fn the_lane_kernel_gives_the_single_wind_peaks_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let config = vehicle(dir.path(), &outputs_toml(), RESULTANTS);
    let out = dir.path().join("out");
    let result = windload(&["run", s(&config), "--out", s(&out), "--threads", "2"]);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    let (_, peaks) = read_parquet(&out.join("peaks.parquet"));
    let (wi, q, st) = (u64_column(&peaks, "wind_index"), str_column(&peaks, "quantity"), f64_column(&peaks, "station_m"));
    let [max, tmax, min, tmin] = ["max", "max_time_s", "min", "min_time_s"].map(|c| f64_column(&peaks, c));

    // The single-wind path (`simulate`'s) for every member.
    let setup = Setup::load(ConfigSource::File(config.clone())).unwrap();
    let ensemble = setup.ensemble(None, None).unwrap();
    assert_eq!(ensemble.len(), 41);
    let prop = setup.propagator(setup.method).unwrap();
    let p = setup.model.p();
    assert_eq!(p, 12);
    let mut resultant_max = f64::NEG_INFINITY;
    for k in 0..41u64 {
        let member = ensemble.member(k).unwrap();
        let wind = windload::wind::plane_wind(&setup.model, &setup.grid, &member.profile, ensemble.coverage(), ensemble.speed_limit()).unwrap();
        let values = prop.response(&wind);
        for (j, o) in setup.model.outputs.iter().enumerate() {
            let series: Vec<f64> = values.iter().skip(j).step_by(p).copied().collect();
            // First step of the largest and of the smallest value.
            let top = (0..series.len()).fold(0, |b, i| if series[i] > series[b] { i } else { b });
            let bottom = (0..series.len()).fold(0, |b, i| if series[i] < series[b] { i } else { b });
            let r = (0..wi.len())
                .find(|&r| wi[r] == k && q[r] == o.quantity && st[r] == o.station_m)
                .expect("a peaks row per wind and output");
            let what = format!("wind {k} {} {:?}", o.quantity, o.station_m);
            assert_eq!(max[r].unwrap().to_bits(), series[top].to_bits(), "max of {what}");
            assert_eq!(min[r].unwrap().to_bits(), series[bottom].to_bits(), "min of {what}");
            assert_eq!(tmax[r].unwrap(), setup.grid.time(top), "time of the max of {what}");
            assert_eq!(tmin[r].unwrap(), setup.grid.time(bottom), "time of the min of {what}");
            if o.quantity == "bending_moment" && o.station_m == Some(10.0) {
                resultant_max = resultant_max.max(series[top]);
            }
        }
    }
    // The resultant has envelopes and design loads like any output: its largest window
    // maximum over the ensemble is the largest peak.
    let (_, env) = read_parquet(&out.join("envelopes.parquet"));
    let (eq, es, ex, emax) =
        (str_column(&env, "quantity"), f64_column(&env, "station_m"), str_column(&env, "extreme"), f64_column(&env, "max"));
    let cells: Vec<usize> = rows_of(&eq, &es, "bending_moment", Some(10.0)).into_iter().filter(|&i| ex[i] == "max").collect();
    assert_eq!(cells.len(), 40, "one row per 0.5 s window");
    assert_eq!(cells.iter().map(|&i| emax[i].unwrap()).fold(f64::NEG_INFINITY, f64::max), resultant_max);
    let (_, loads) = read_parquet(&out.join("design_loads.parquet"));
    let (lq, ls) = (str_column(&loads, "quantity"), f64_column(&loads, "station_m"));
    assert_eq!(rows_of(&lq, &ls, "bending_moment", Some(20.0)).len(), 2, "a max and a min row");
}

#[test]
fn validate_compares_the_resultants_with_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let config = vehicle(dir.path(), &outputs_toml(), RESULTANTS);
    let result = windload(&["validate", s(&config), "--wind", s(&dir.path().join("wind.csv")), "--json"]);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    let outputs = doc["methods"][0]["outputs"].as_array().unwrap();
    assert_eq!(outputs.len(), 12);
    let derived: Vec<(&str, f64)> =
        outputs[8..].iter().map(|o| (o["quantity"].as_str().unwrap(), o["history"].as_f64().unwrap())).collect();
    let names: Vec<&str> = derived.iter().map(|d| d.0).collect();
    assert_eq!(names, ["bending_moment", "bending_moment", "displacement", "wind_speed"]);
    for (quantity, history) in derived {
        assert!(history < 1e-6, "{quantity}: {history}");
    }
}

/// Expect the config with `outputs` and `resultants` refused by `simulate`, naming the
/// config file and every fragment.
fn refused(outputs: &str, resultants: &str, fragments: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let config = vehicle(dir.path(), outputs, resultants);
    let out = dir.path().join("out.parquet");
    let mut all = vec!["two_plane.toml"];
    all.extend_from_slice(fragments);
    expect_refused(&["simulate", s(&config), "--wind", s(&dir.path().join("wind.csv")), "--out", s(&out)], &[&out], &all);
}

#[test]
fn every_mismatch_in_the_resultants_is_refused() {
    let full = outputs_toml();
    let pair = |a: &str, b: &str| format!("resultants = [{{ quantity = \"bending_moment\", of = [\"{a}\", \"{b}\"] }}]");
    // An unknown component quantity.
    refused(
        &full,
        &pair("bending_moment_pitch", "bending_moment_yow"),
        &["vehicle.resultants[0].of[1] = \"bending_moment_yow\"", "not a quantity of vehicle.outputs"],
    );
    // A station without its partner, either way round.
    let no_yaw_at_20 = full.replace(
        "  { quantity = \"bending_moment_yaw\", unit = \"N*m\", station_m = 20.0 },\n",
        "  { quantity = \"bending_moment_other\", unit = \"N*m\", station_m = 20.0 },\n",
    );
    refused(
        &no_yaw_at_20,
        RESULTANTS,
        &["vehicle.resultants[0].of", "`bending_moment_pitch` has an output at station_m = 20", "`bending_moment_yaw` has none"],
    );
    let no_pitch_at_20 = full.replace(
        "  { quantity = \"bending_moment_pitch\", unit = \"N*m\", station_m = 20.0 },\n",
        "  { quantity = \"bending_moment_other\", unit = \"N*m\", station_m = 20.0 },\n",
    );
    refused(
        &no_pitch_at_20,
        RESULTANTS,
        &["vehicle.resultants[0].of", "`bending_moment_yaw` has an output at station_m = 20", "`bending_moment_pitch` has none"],
    );
    // Units that differ.
    let kilo = full.replace(
        "{ quantity = \"bending_moment_yaw\", unit = \"N*m\", station_m = 10.0 }",
        "{ quantity = \"bending_moment_yaw\", unit = \"kN*m\", station_m = 10.0 }",
    );
    refused(&kilo, RESULTANTS, &["vehicle.resultants[0].of", "at station_m = 10 is in N*m but `bending_moment_yaw` in kN*m"]);
    // A name that is already an output, or an earlier resultant's.
    refused(
        &full,
        "resultants = [{ quantity = \"wind_pitch\", of = [\"bending_moment_pitch\", \"bending_moment_yaw\"] }]",
        &["vehicle.resultants[0].quantity = \"wind_pitch\"", "already an output quantity"],
    );
    refused(
        &full,
        "resultants = [{ quantity = \"r\", of = [\"wind_pitch\", \"wind_yaw\"] }, \
         { quantity = \"r\", of = [\"displacement_pitch\", \"displacement_yaw\"] }]",
        &["vehicle.resultants[1].quantity = \"r\"", "already an output quantity"],
    );
    // The same output used twice: in two resultants, within one, or listed twice.
    refused(
        &full,
        "resultants = [{ quantity = \"r1\", of = [\"wind_pitch\", \"wind_yaw\"] }, \
         { quantity = \"r2\", of = [\"wind_yaw\", \"wind_pitch\"] }]",
        &["vehicle.resultants[1].of", "`wind_yaw` without a station is already a component of vehicle.resultants[0]"],
    );
    refused(
        &full,
        &pair("wind_pitch", "wind_pitch"),
        &["vehicle.resultants[0].of = [\"wind_pitch\", \"wind_pitch\"]", "the same quantity twice"],
    );
    let twice = full.replace("outputs = [\n", "outputs = [\n  { quantity = \"wind_yaw\", unit = \"m/s\" },\n");
    refused(
        &twice,
        &pair("wind_pitch", "wind_yaw"),
        &["vehicle.resultants[0].of", "`wind_yaw` is listed 2 times without a station"],
    );
    // Not two components.
    refused(
        &full,
        "resultants = [{ quantity = \"r\", of = [\"wind_pitch\", \"wind_yaw\", \"displacement_yaw\"] }]",
        &["vehicle.resultants[0].of = [\"wind_pitch\", \"wind_yaw\", \"displacement_yaw\"]", "exactly two"],
    );
}

#[test]
fn the_rigid_body_model_has_no_resultants_key() {
    let dir = tempfile::tempdir().unwrap();
    let config = common::edited_default_config(
        dir.path(),
        "rigid.toml",
        &[("flight_azimuth_deg = 72.0", "flight_azimuth_deg = 72.0\nresultants = []")],
    );
    let out = dir.path().join("out.parquet");
    std::fs::write(dir.path().join("wind.csv"), common::jet_gust_csv(75.0)).unwrap();
    expect_refused(
        &["simulate", s(&config), "--wind", s(&dir.path().join("wind.csv")), "--out", s(&out)],
        &[&out],
        &["rigid.toml", "unknown field `resultants`"],
    );
}
