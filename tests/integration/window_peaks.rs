//! `[run] window_peaks = true`: every wind's envelope-window extremes in
//! `window_peaks.parquet`, the same bytes whatever the threads or shards, and `check`
//! comparing the envelope cells wind by wind with them. Seeded runs of the default vehicle
//! with fewer cells (the bending moment and the angle of attack in 2 s windows: 1,820
//! cells) and 2,000 winds, shared by the tests.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde_json::Value;

use crate::common::{self, edited_default_config, s, windload};

const WINDS: &str = "2000";

/// The default config's `[run]` with fewer envelope cells and window peaks on.
const RUN_EDITS: [(&str, &str); 2] = [
    ("envelope_window_s = 0.5", "envelope_window_s = 2.0\nwindow_peaks = true"),
    (
        "envelope_quantities = [\"bending_moment\", \"angle_of_attack\", \"control_angle\", \"q_alpha\"]",
        "envelope_quantities = [\"bending_moment\", \"angle_of_attack\"]",
    ),
];

/// The jet's mean peak speed of the default config, and the same +5 % (45 → 47.25 m/s).
const JET: (&str, &str) =
    ("mean = 45.0, std_dev = 15.0, min = 5.0, max = 110.0", "mean = 47.25, std_dev = 15.0, min = 5.0, max = 110.0");

fn root() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().unwrap()).path()
}

fn config() -> &'static Path {
    static CELL: OnceLock<PathBuf> = OnceLock::new();
    CELL.get_or_init(|| edited_default_config(root(), "small.toml", &RUN_EDITS))
}

/// Run `config` into `root/name` with seed 1 and `args`, once per test binary.
fn run_once(cell: &'static OnceLock<PathBuf>, name: &str, config: impl FnOnce() -> PathBuf, args: &[&str]) -> &'static Path {
    cell.get_or_init(|| {
        let out = root().join(name);
        let config = config();
        let mut all = vec!["run", s(&config), "--out", s(&out), "--winds", WINDS, "--seed", "1"];
        all.extend_from_slice(args);
        let result = windload(&all);
        assert!(result.status.success(), "run {name}: {}", String::from_utf8_lossy(&result.stderr));
        out
    })
}

fn baseline() -> &'static Path {
    static CELL: OnceLock<PathBuf> = OnceLock::new();
    run_once(&CELL, "baseline", || config().to_path_buf(), &["--threads", "2"])
}

fn rerun() -> &'static Path {
    static CELL: OnceLock<PathBuf> = OnceLock::new();
    run_once(&CELL, "rerun", || config().to_path_buf(), &["--threads", "1"])
}

fn faster_jet() -> &'static Path {
    static CELL: OnceLock<PathBuf> = OnceLock::new();
    let edits = [RUN_EDITS[0], RUN_EDITS[1], JET];
    run_once(&CELL, "jet_plus_5", || edited_default_config(root(), "jet_plus_5.toml", &edits), &[])
}

/// `windload check --baseline A --candidate B --json --top 1000000 ARGS`: exit code and document.
fn check_json(a: &Path, b: &Path, args: &[&str]) -> (Option<i32>, Value) {
    let mut all = vec!["check", "--baseline", s(a), "--candidate", s(b), "--json", "--top", "1000000"];
    all.extend_from_slice(args);
    let result = windload(&all);
    let doc = serde_json::from_slice(&result.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&result.stderr)));
    (result.status.code(), doc)
}

fn envelope_rows(doc: &Value) -> Vec<&Value> {
    doc["rows"].as_array().unwrap().iter().filter(|r| r["file"] == "envelopes").collect()
}

fn zero_difference(r: &Value) -> bool {
    let d = &r["difference"];
    d["value"] == 0.0 && d["lower"] == 0.0 && d["upper"] == 0.0
}

fn excludes_zero(r: &Value) -> bool {
    let d = &r["difference"];
    d["lower"].as_f64().unwrap() > 0.0 || d["upper"].as_f64().unwrap() < 0.0
}

/// A copy of run `dir`'s files into `root/name`, without `window_peaks.parquet` unless
/// `window_peaks` names the run to take it from.
fn copy_run(dir: &Path, name: &str, window_peaks: Option<&Path>) -> PathBuf {
    let to = root().join(name);
    std::fs::create_dir_all(&to).unwrap();
    for f in ["peaks.parquet", "design_loads.parquet", "envelopes.parquet"] {
        std::fs::copy(dir.join(f), to.join(f)).unwrap();
    }
    if let Some(from) = window_peaks {
        std::fs::copy(from.join("window_peaks.parquet"), to.join("window_peaks.parquet")).unwrap();
    }
    to
}

#[test]
fn window_peaks_are_the_same_bytes_with_one_or_two_threads_and_in_shards() {
    let (a, b) = (baseline(), rerun());
    let bytes = |d: &Path| std::fs::read(d.join("window_peaks.parquet")).unwrap();
    assert!(bytes(a) == bytes(b), "window_peaks.parquet differs between --threads 2 and 1");
    // One row per wind and window (70 windows of 2 s over 10-150 s), a column per envelope
    // output and extreme with its unit, and the run's provenance.
    let (schema, batch) = common::read_parquet(&a.join("window_peaks.parquet"));
    assert_eq!(batch.num_rows(), 2000 * 70);
    let field = schema.field_with_name("bending_moment@60m_max").unwrap();
    assert_eq!(field.metadata()["unit"], "N*m");
    assert_eq!(field.data_type(), &arrow_schema::DataType::Float32);
    assert!(schema.field_with_name("angle_of_attack_min").is_ok());
    assert_eq!(schema.fields().len(), 3 + 2 * 13);
    let meta = schema.metadata();
    assert_eq!((meta["windload.seed"].as_str(), meta["windload.winds"].as_str()), ("1", WINDS));
    assert!(meta.contains_key("windload.config_sha256") && meta.contains_key("windload.engine_version"));
    // A plan of two shards, merged: the same file as the single run.
    let plan = root().join("plan");
    common::run_ok(&["plan", s(config()), "--shards", "2", "--out", s(&plan), "--winds", WINDS, "--seed", "1"]);
    for k in ["0", "1"] {
        common::run_ok(&["run", "--plan", s(&plan), "--shard", k, "--threads", "1"]);
    }
    common::run_ok(&["merge", s(&plan)]);
    assert!(bytes(&plan.join("out")) == bytes(a), "the merged window_peaks.parquet differs from the single run's");
}

#[test]
fn an_identical_rerun_has_zero_envelope_differences() {
    let (code, doc) = check_json(baseline(), rerun(), &[]);
    assert_eq!(code, Some(0), "{:#}", doc["counts"]);
    assert_eq!((doc["mode"].as_str(), doc["envelope_mode"].as_str()), (Some("paired"), Some("paired")));
    assert!(doc["envelope_mode_reason"].as_str().unwrap().contains("both runs have window_peaks.parquet"));
    let rows = envelope_rows(&doc);
    assert_eq!(rows.len(), 1820 * 5);
    for r in rows {
        // A percentile that is zero has no relative minimum detectable change.
        let mdc = &r["minimum_detectable_change"];
        let none_detectable = *mdc == 0.0 || (mdc.is_null() && r["baseline"]["value"] == 0.0);
        assert!(zero_difference(r) && r["verdict"] == "within_noise" && none_detectable, "{r:#}");
    }
    let text = windload(&["check", "--baseline", s(baseline()), "--candidate", s(rerun())]);
    let report = String::from_utf8_lossy(&text.stdout);
    assert!(report.contains("envelopes: paired (both runs have window_peaks.parquet"), "{report}");
}

#[test]
fn a_faster_jet_is_detected_in_the_envelope_cells_when_paired() {
    let (code, doc) = check_json(baseline(), faster_jet(), &[]);
    assert_eq!(code, Some(1), "{:#}", doc["counts"]);
    assert_eq!(doc["envelope_mode"], "paired");
    // Detected (the interval of the difference excludes zero) in hundreds of statistics,
    // each moved outward: a faster jet loads the vehicle more.
    let rows = envelope_rows(&doc);
    let detected: Vec<&&Value> = rows.iter().filter(|r| excludes_zero(r)).collect();
    assert!(detected.len() >= 100, "{} envelope statistics detected", detected.len());
    for r in &detected {
        let d = r["difference"]["value"].as_f64().unwrap();
        assert!(if r["extreme"] == "max" { d > 0.0 } else { d < 0.0 }, "{r:#}");
    }
    // A changed cell has its whole interval beyond the tolerance.
    for r in rows.iter().filter(|r| r["verdict"] == "changed") {
        let (d, b) = (&r["difference"], r["baseline"]["value"].as_f64().unwrap().abs());
        assert!(d["lower"].as_f64().unwrap() > 0.02 * b || d["upper"].as_f64().unwrap() < -0.02 * b, "{r:#}");
    }
    let (_, strict) = check_json(baseline(), faster_jet(), &["--rtol", "0.005"]);
    let changed = envelope_rows(&strict).iter().filter(|r| r["verdict"] == "changed").count();
    assert!(changed >= 50, "{changed} envelope statistics changed at --rtol 0.005");
    // The same runs unpaired: the envelope screen sees none of it.
    let (_, unpaired) = check_json(baseline(), faster_jet(), &["--unpaired"]);
    assert_eq!(unpaired["envelope_mode"], "unpaired");
    assert_eq!(unpaired["envelope_mode_reason"], "the runs are compared unpaired");
    assert!(envelope_rows(&unpaired).iter().all(|r| r["separation"].as_f64().unwrap() <= 1.0));
}

#[test]
fn one_stations_m_gamma_moves_only_that_stations_envelope_cells() {
    let vehicle = root().join("m_gamma");
    let db = Path::new(env!("CARGO_MANIFEST_DIR")).join("wind_db");
    let config = common::copy_default_vehicle(&vehicle, Some(&db));
    let mut text = std::fs::read_to_string(&config).unwrap();
    for (from, to) in RUN_EDITS {
        text = text.replacen(from, to, 1);
    }
    std::fs::write(&config, text).unwrap();
    common::scale_station_m_gamma(&vehicle, "60", 1.03);
    let out = root().join("m_gamma_60");
    common::run_ok(&["run", s(&config), "--out", s(&out), "--winds", WINDS, "--seed", "1"]);
    let (_, doc) = check_json(baseline(), &out, &[]);
    assert_eq!(doc["envelope_mode"], "paired");
    let mut detected = 0;
    for r in envelope_rows(&doc) {
        if r["quantity"] == "bending_moment" && r["station_m"] == 60.0 {
            detected += excludes_zero(r) as usize;
        } else {
            assert!(zero_difference(r) && r["verdict"] == "within_noise", "{r:#}");
        }
    }
    assert!(detected >= 50, "{detected} statistics of station 60 exclude zero");
}

#[test]
fn without_window_peaks_in_both_runs_the_envelopes_stay_unpaired() {
    let candidate = copy_run(rerun(), "rerun_without_window_peaks", None);
    let (code, doc) = check_json(baseline(), &candidate, &[]);
    assert_eq!(code, Some(0));
    assert_eq!((doc["mode"].as_str(), doc["envelope_mode"].as_str()), (Some("paired"), Some("unpaired")));
    let reason = doc["envelope_mode_reason"].as_str().unwrap();
    assert!(reason.contains("the candidate has no window_peaks.parquet") && reason.contains("window_peaks = true"), "{reason}");
    assert!(envelope_rows(&doc).iter().all(|r| r["difference"].is_null()));
    // Another run's window peaks beside a run's files are refused.
    let mixed = copy_run(baseline(), "mixed", Some(faster_jet()));
    let result = windload(&["check", "--baseline", s(baseline()), "--candidate", s(&mixed)]);
    assert_eq!(result.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&result.stderr).contains("the files are not from one run"));
}
