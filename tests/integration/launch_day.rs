//! Launch-day assessment end to end: `prepare` then `assess` of a calm profile (GO, exit 0)
//! and a strong one (NO-GO, exit 1) against allowables far from both; assess's peaks equal
//! `simulate`'s history bit for bit, for a sounding in every layout; every refusal of the
//! cache (a damaged byte, a cut file, another magic, format or engine version, a changed
//! config or vehicle table) exits 2 naming its reason; and a config without allowables cannot be prepared.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::archives::{IGRA, csv_sounding};
use crate::common::{edited_default_config, expect_refused, f64_column, jet_gust_csv, read_parquet, s, str_column, windload, with_copied_tables};
use crate::hostile::SOUNDING;

/// Moment allowable at every station, N·m: far above the calm profile's moments (about
/// 1e5 N·m), far below the 75 m/s jet's (above 3e7 N·m at mid-body).
const M_ALLOW_NM: f64 = 1e7;

/// The default vehicle with a constant moment allowable and a q·α limit no wind reaches.
fn config_with_allowables(dir: &Path, name: &str) -> PathBuf {
    let allowables = format!(
        "flight_azimuth_deg = 72.0\n\n[vehicle.allowables]\nmoment_rows = [{{ station_m = 0.0, M_allow_Nm = {M_ALLOW_NM:e} }}, \
         {{ station_m = 120.0, M_allow_Nm = {M_ALLOW_NM:e} }}]\nlimits = [{{ quantity = \"q_alpha\", unit = \"Pa*rad\", max_abs = 1e9 }}]\n"
    );
    edited_default_config(dir, name, &[("flight_azimuth_deg = 72.0", &allowables)])
}

/// A cache and its config, prepared once for the tests that only read them.
struct Prepared {
    dir: PathBuf,
    config: PathBuf,
    cache: PathBuf,
}

fn prepare(dir: &Path) -> Prepared {
    std::fs::create_dir_all(dir).unwrap();
    let config = config_with_allowables(dir, "v.toml");
    let cache = dir.join("vehicle.cache");
    let out = windload(&["prepare", s(&config), "--out", s(&cache)]);
    assert!(out.status.success(), "prepare: {}", String::from_utf8_lossy(&out.stderr));
    Prepared { dir: dir.to_path_buf(), config, cache }
}

fn shared() -> &'static Prepared {
    static SHARED: OnceLock<Prepared> = OnceLock::new();
    SHARED.get_or_init(|| prepare(&Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("launch_day_{}", std::process::id()))))
}

/// `assess --json` of `wind` (written into the shared folder as `name`): exit code and
/// the JSON object.
fn assess_json(name: &str, wind: &str, extra: &[&str]) -> (i32, serde_json::Value) {
    let p = shared();
    let file = p.dir.join(name);
    std::fs::write(&file, wind).unwrap();
    let mut args = vec!["assess", s(&p.cache), "--wind", s(&file), "--json"];
    args.extend_from_slice(extra);
    let out = windload(&args);
    let code = out.status.code().unwrap();
    assert!(code == 0 || code == 1, "assess {name}: exit {code}: {}", String::from_utf8_lossy(&out.stderr));
    (code, serde_json::from_slice(&out.stdout).expect("assess --json prints one JSON object"))
}

/// Per output of `simulate`'s history of `wind` (quantity and station in the model's
/// order): the largest and smallest value and the first time of each.
fn simulate_peaks(name: &str, extra: &[&str]) -> Vec<(String, Option<f64>, [f64; 4])> {
    let p = shared();
    let out = p.dir.join(format!("{name}.parquet"));
    let wind = p.dir.join(name);
    let mut args = vec!["simulate", s(&p.config), "--wind", s(&wind), "--out", s(&out)];
    args.extend_from_slice(extra);
    let run = windload(&args);
    assert!(run.status.success(), "simulate {name}: {}", String::from_utf8_lossy(&run.stderr));
    let (_, batch) = read_parquet(&out);
    let (time, quantity) = (f64_column(&batch, "time_s"), str_column(&batch, "quantity"));
    let (station, value) = (f64_column(&batch, "station_m"), f64_column(&batch, "value"));
    let mut peaks: Vec<(String, Option<f64>, [f64; 4])> = Vec::new();
    for r in 0..value.len() {
        let (v, t) = (value[r].unwrap(), time[r].unwrap());
        match peaks.last_mut() {
            Some((q, x, e)) if *q == quantity[r] && *x == station[r] => {
                if v > e[0] {
                    (e[0], e[1]) = (v, t);
                }
                if v < e[2] {
                    (e[2], e[3]) = (v, t);
                }
            }
            _ => peaks.push((quantity[r].clone(), station[r], [v, t, v, t])),
        }
    }
    peaks
}

/// Assess's outputs equal simulate's extremes bit for bit, with their times.
fn assert_agrees_with_simulate(name: &str, json: &serde_json::Value, extra: &[&str]) {
    let sim = simulate_peaks(name, extra);
    let outputs = json["outputs"].as_array().unwrap();
    assert_eq!(outputs.len(), sim.len(), "{name}: one row per output");
    for (o, (q, x, [max, max_t, min, min_t])) in outputs.iter().zip(&sim) {
        assert_eq!((o["quantity"].as_str().unwrap(), o["station_m"].as_f64()), (q.as_str(), *x), "{name}: output order");
        let got = ["max", "max_time_s", "min", "min_time_s"].map(|k| o[k].as_f64().unwrap().to_bits());
        assert_eq!(got, [max, max_t, min, min_t].map(|v| v.to_bits()), "{name}: {q} {x:?}");
    }
}

/// A profile CSV of no wind at all.
const CALM: &str = "altitude_m,wind_mps\n0,0\n70000,0\n";

#[test]
fn a_calm_profile_is_go_and_a_strong_one_no_go() {
    let (code, calm) = assess_json("calm.csv", CALM, &[]);
    assert_eq!((code, calm["verdict"].as_str()), (0, Some("GO")), "{calm}");
    assert_eq!(calm["exceeding"], 0);
    let (code, strong) = assess_json("strong.csv", &jet_gust_csv(75.0), &[]);
    assert_eq!((code, strong["verdict"].as_str()), (1, Some("NO-GO")), "{strong}");
    assert!(strong["exceeding"].as_u64().unwrap() > 0);
    // Every margin is the allowable over the larger extreme, less one; the verdict is the
    // sign of the smallest.
    let mut smallest = f64::INFINITY;
    for o in strong["outputs"].as_array().unwrap() {
        let peak = o["max"].as_f64().unwrap().abs().max(o["min"].as_f64().unwrap().abs());
        assert_eq!(o["peak_abs"].as_f64().unwrap(), peak);
        match o["quantity"].as_str().unwrap() {
            "bending_moment" => {
                assert_eq!(o["allowable"].as_f64(), Some(M_ALLOW_NM));
                let margin = o["margin"].as_f64().unwrap();
                assert_eq!(margin, M_ALLOW_NM / peak - 1.0);
                assert_eq!(o["exceeds"].as_bool(), Some(margin < 0.0));
                smallest = smallest.min(margin);
            }
            "q_alpha" => assert!(o["margin"].as_f64().unwrap() > 0.0),
            _ => assert!(o["allowable"].is_null() && o["margin"].is_null()),
        }
    }
    assert_eq!(strong["min_margin"].as_f64(), Some(smallest));
    assert!(smallest < -0.5, "the 75 m/s jet is far above the allowable: {smallest}");
    assert_eq!(strong["engine_version"].as_str(), Some(env!("CARGO_PKG_VERSION")));
    // The table says the same as the JSON.
    let p = shared();
    let out = windload(&["assess", s(&p.cache), "--wind", s(&p.dir.join("strong.csv"))]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(text.contains("NO-GO: ") && text.contains("EXCEEDS"), "{text}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("error: NO-GO"));
}

#[test]
fn assess_agrees_with_simulate_for_every_layout() {
    let layouts = [
        ("profile.csv", jet_gust_csv(40.0), "profile CSV"),
        ("text_list.txt", SOUNDING.to_string(), "University of Wyoming TEXT:LIST sounding"),
        ("uwyo.csv", csv_sounding("wind speed_m/s"), "University of Wyoming CSV sounding"),
        ("igra.txt", IGRA.to_string(), "IGRA 2 station file"),
    ];
    for (name, text, layout) in layouts {
        let (_, json) = assess_json(name, &text, &[]);
        assert_eq!(json["layout"].as_str(), Some(layout), "{name}");
        assert_agrees_with_simulate(name, &json, &[]);
    }
    // An IGRA 2 station file: the latest sounding unless one is named.
    let (_, latest) = assess_json("igra.txt", IGRA, &[]);
    assert_eq!(latest["sounding"].as_str(), Some("USM00072210_1996-07-04_00z"));
    let pick = ["--sounding", "USM00072210_1995-12-15_00z"];
    let (_, picked) = assess_json("igra.txt", IGRA, &pick);
    assert_eq!(picked["sounding"].as_str(), Some(pick[1]));
    assert_ne!(picked["outputs"], latest["outputs"]);
    assert_agrees_with_simulate("igra.txt", &picked, &pick);
    let p = shared();
    let igra = p.dir.join("igra.txt");
    expect_refused(
        &["assess", s(&p.cache), "--wind", s(&igra), "--sounding", "USM00072210_2001-01-01_00z"],
        &[],
        &["has no usable sounding `USM00072210_2001-01-01_00z`", "USM00072210_1996-07-04_00z"],
    );
}

#[test]
fn a_damaged_or_foreign_cache_is_refused_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let p = prepare(dir.path());
    let bytes = std::fs::read(&p.cache).unwrap();
    let wind = dir.path().join("calm.csv");
    std::fs::write(&wind, CALM).unwrap();
    let edited = dir.path().join("edited.cache");
    let refuse = |bytes: &[u8], fragment: &str| {
        std::fs::write(&edited, bytes).unwrap();
        expect_refused(&["assess", s(&edited), "--wind", s(&wind)], &[], &[fragment, "run windload prepare again"]);
    };
    // A byte of the payload changed.
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 0x40;
    refuse(&flipped, "the checksum does not match");
    // The checksum itself changed.
    let mut last = bytes.clone();
    *last.last_mut().unwrap() ^= 1;
    refuse(&last, "the checksum does not match");
    // Cut short, in the payload and in the header.
    refuse(&bytes[..bytes.len() / 2], "the file is truncated");
    refuse(&bytes[..40], "the file is truncated");
    refuse(&bytes[..4], "the file is truncated");
    // Not a cache at all, or one of another layout.
    let mut magic = bytes.clone();
    magic[0] = b'W';
    refuse(&magic, "not a windload vehicle cache");
    refuse(b"altitude_m,wind_mps\n0,0\n", "not a windload vehicle cache");
    let mut format = bytes.clone();
    format[16] = 9;
    refuse(&format, "format version 9, but this windload reads format version 1");
    // Made by another engine version: the version in the header edited.
    let version = env!("CARGO_PKG_VERSION").as_bytes();
    let key = bytes.windows(14).position(|w| w == b"engine_version").unwrap();
    let at = key + 14 + 8;
    assert_eq!(&bytes[at..at + version.len()], version);
    let mut other = bytes.clone();
    other[at..at + version.len()].copy_from_slice(&vec![b'9'; version.len()]);
    refuse(&other, &format!("version {}, but this is windload {}", "9".repeat(version.len()), env!("CARGO_PKG_VERSION")));

    // The config changed since: refused, whether found at its recorded path or given.
    let assess = |extra: &[&str]| {
        let mut args = vec!["assess", s(&p.cache), "--wind", s(&wind)];
        args.extend_from_slice(extra);
        windload(&args)
    };
    assert_eq!(assess(&[]).status.code(), Some(0));
    let text = std::fs::read_to_string(&p.config).unwrap();
    std::fs::write(&p.config, format!("{text}\n# edited\n")).unwrap();
    expect_refused(&["assess", s(&p.cache), "--wind", s(&wind)], &[], &["has changed since the cache was made", "run windload prepare again"]);
    std::fs::write(&p.config, &text).unwrap();
    assert_eq!(assess(&[]).status.code(), Some(0), "the same text again is the same config");
    let other_config = dir.path().join("other.toml");
    std::fs::write(&other_config, text.replace("tolerance = 1e-4", "tolerance = 1e-5")).unwrap();
    expect_refused(
        &["assess", s(&p.cache), "--wind", s(&wind), "--config", s(&other_config)],
        &[],
        &["other.toml has changed since the cache was made"],
    );
    assert_eq!(assess(&["--config", s(&p.config)]).status.code(), Some(0));
    // Moved away, the recorded config is not checked; the cache still answers.
    std::fs::rename(&p.config, dir.path().join("moved.toml")).unwrap();
    assert_eq!(assess(&[]).status.code(), Some(0));
}

#[test]
fn a_config_without_allowables_is_not_prepared() {
    let dir = tempfile::tempdir().unwrap();
    let config = edited_default_config(dir.path(), "plain.toml", &[]);
    let cache = dir.path().join("vehicle.cache");
    expect_refused(&["prepare", s(&config), "--out", s(&cache)], &[&cache], &["has no [vehicle.allowables]", "GO or NO-GO"]);
}

/// A config's hash covers its text, not the tables it names: a cache whose vehicle table
/// changed since (same config text) is refused naming the table, and answers again once
/// the table is as it was.
#[test]
fn a_changed_vehicle_table_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_with_allowables(dir.path(), "v.toml");
    let stations = with_copied_tables(dir.path(), &config);
    let cache = dir.path().join("vehicle.cache");
    let out = windload(&["prepare", s(&config), "--out", s(&cache)]);
    assert!(out.status.success(), "prepare: {}", String::from_utf8_lossy(&out.stderr));
    let wind = dir.path().join("calm.csv");
    std::fs::write(&wind, CALM).unwrap();
    let assess = || windload(&["assess", s(&cache), "--wind", s(&wind)]).status.code();
    assert_eq!(assess(), Some(0));
    let original = std::fs::read_to_string(&stations).unwrap();
    std::fs::write(&stations, format!("{original}\n")).unwrap();
    expect_refused(
        &["assess", s(&cache), "--wind", s(&wind)],
        &[],
        &["stations.csv (vehicle.stations) has changed since the cache was made", "run windload prepare again"],
    );
    std::fs::write(&stations, original).unwrap();
    assert_eq!(assess(), Some(0), "the same bytes again are the same table");
}
