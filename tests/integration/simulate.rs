//! `windload simulate` end to end: the Parquet history, its schema and provenance, and
//! its accuracy against the reference integrator with the default settings.

use crate::common::{self, default_config, edited_default_config, f64_column, jet_gust_csv, read_parquet, str_column, windload};
use windload::config::{ConfigSource, Setup};
use windload::reference::{solve, Tolerance};

#[test]
fn default_settings_match_the_reference_peaks_to_1e_4() {
    let dir = tempfile::tempdir().unwrap();
    let wind_path = dir.path().join("jet_gust.csv");
    std::fs::write(&wind_path, jet_gust_csv(75.0)).unwrap();
    let out = dir.path().join("history.parquet");
    let config = default_config();
    let result = windload(&[
        "simulate",
        config.to_str().unwrap(),
        "--wind",
        wind_path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));

    let (schema, batch) = read_parquet(&out);
    let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
    assert_eq!(names, ["time_s", "quantity", "station_m", "value", "unit"]);
    assert_eq!(schema.field(0).metadata().get("unit").map(String::as_str), Some("s"));
    assert_eq!(schema.field(2).metadata().get("unit").map(String::as_str), Some("m"));
    assert!(schema.field(2).is_nullable());
    let meta = schema.metadata();
    assert_eq!(meta.get("windload.engine_version").map(String::as_str), Some(env!("CARGO_PKG_VERSION")));
    let text = std::fs::read_to_string(&config).unwrap();
    assert_eq!(meta.get("windload.config_toml"), Some(&text));
    let setup = Setup::load(ConfigSource::File(config)).unwrap();
    assert_eq!(meta.get("windload.config_sha256"), Some(&setup.sha256));

    let quantity = str_column(&batch, "quantity");
    let station = f64_column(&batch, "station_m");
    let value = f64_column(&batch, "value");
    let unit = str_column(&batch, "unit");
    let times = setup.grid.steps + 1;
    assert_eq!(value.len(), times * setup.model.p());
    for q in ["pitch_rate", "pitch_angle", "drift_rate", "angle_of_attack", "control_angle", "q_alpha", "wind"] {
        assert!(quantity.iter().any(|x| x == q), "{q} missing");
    }

    let wind = common::jet_gust_wind(&setup, 75.0);
    let reference = solve(&setup.model, &setup.grid, &setup.z0, &wind, Tolerance::default());
    let p = setup.model.p();
    let mut checked = 0;
    for (j, o) in setup.model.outputs.iter().enumerate() {
        if o.quantity != "bending_moment" {
            continue;
        }
        let rows: Vec<usize> = (0..value.len()).filter(|&r| quantity[r] == o.quantity && station[r] == o.station_m).collect();
        assert_eq!(rows.len(), times);
        assert!(rows.iter().all(|&r| unit[r] == "N*m"));
        let peak = rows.iter().map(|&r| value[r].unwrap().abs()).fold(0.0, f64::max);
        let peak_ref = (0..times).map(|k| reference[k * p + j].abs()).fold(0.0, f64::max);
        let rel = (peak - peak_ref).abs() / peak_ref;
        println!("station {:>5} m: peak {peak:.6e} N*m, reference {peak_ref:.6e}, relative {rel:.2e}", o.station_m.unwrap());
        assert!(rel < 1e-4, "station {:?}: {rel:e}", o.station_m);
        checked += 1;
    }
    assert_eq!(checked, 12);
}

#[test]
fn validate_reports_every_method_and_fails_above_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let wind_path = dir.path().join("jet_gust.csv");
    std::fs::write(&wind_path, jet_gust_csv(75.0)).unwrap();
    let config = default_config();
    let ok = windload(&["validate", config.to_str().unwrap(), "--wind", wind_path.to_str().unwrap(), "--json"]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&ok.stdout).unwrap();
    let methods: Vec<&str> = doc["methods"].as_array().unwrap().iter().map(|m| m["method"].as_str().unwrap()).collect();
    assert_eq!(methods, ["auto", "mean", "second", "magnus4"]);

    // The paper's schedule (5 s to 60 s, then 2 s) with its first approximation errs by about
    // 1e-3 of the peak bending moment (docs/method.md): above 1e-4.
    let paper = edited_default_config(
        dir.path(),
        "paper.toml",
        &[(
            "[analysis]",
            "[propagator]\nmethod = \"mean\"\nsegments = [{ until_s = 60.0, subinterval_s = 5.0 }, { until_s = 150.0, subinterval_s = 2.0 }]\n\n[analysis]",
        )],
    );
    let out = windload(&["validate", paper.to_str().unwrap(), "--wind", wind_path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mean = &doc["methods"][0];
    assert_eq!(mean["method"], "mean");
    let worst_peak = mean["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| o["quantity"] == "bending_moment")
        .map(|o| o["peak"].as_f64().unwrap())
        .fold(0.0, f64::max);
    println!("paper's schedule, first approximation: worst bending-moment peak error {worst_peak:.3e}");
    assert!(worst_peak > 1e-4 && worst_peak < 5e-2, "{worst_peak}");
    let listed: Vec<&str> = doc["methods"].as_array().unwrap().iter().map(|m| m["method"].as_str().unwrap()).collect();
    assert_eq!(listed, ["mean", "auto", "second", "magnus4"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("above the tolerance"));
}
