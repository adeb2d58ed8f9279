//! `windload check`: runs of small ensembles judged stable, changed, not comparable, and
//! one run's convergence; and seeded runs of the default config paired with a baseline of
//! the same seed, for the power the paired comparison has. The runs are shared by the
//! tests (each takes a few seconds).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::common::{self, edited_default_config, expect_refused, windload};
use serde_json::Value;

const WINDS: &str = "3000";

/// The design sweep of the default config, cut so that every wind is stochastic and the
/// gust edit below reaches all of them.
const SWEEP: &str = "[[winds.sources]]\nkind = \"design_sweep\"                # peaks 8-16 km every 0.5 km × head, tail, cross: 68 winds\ndirections = [\"head\", \"tail\", \"cross_right\", \"cross_left\"]\n\n";

/// The measured source of the default config as `edited_default_config` writes it.
fn measured_source() -> String {
    let db = Path::new(env!("CARGO_MANIFEST_DIR")).join("wind_db");
    format!(
        "[[winds.sources]]\nkind = \"measured\"                    # a fifth of what the design sweep leaves\nwind_db = \"{}\"\nweight = 0.2\nscale = {{ dist = \"uniform\", min = 0.8, max = 1.2 }}\nturbulence = {{ sigma_mps = 1.0 }}\n\n",
        db.display()
    )
}

/// The stochastic jet, made weak (5-10 m/s) so that the gusts drive the loads.
const JET: (&str, &str) = (
    "peak_speed_mps = { dist = \"normal\", mean = 45.0, std_dev = 15.0, min = 5.0, max = 110.0 }",
    "peak_speed_mps = { dist = \"uniform\", min = 5.0, max = 10.0 }",
);

/// A gust-driven, stochastic-only ensemble: the default config with `extra` edits.
fn gust_driven(dir: &Path, name: &str, extra: &[(&str, &str)]) -> PathBuf {
    let measured = measured_source();
    let mut edits = vec![(SWEEP, ""), (measured.as_str(), ""), JET];
    edits.extend_from_slice(extra);
    edited_default_config(dir, name, &edits)
}

/// The stochastic source's gust amplitude, and the same raised by 20 % (mean, spread and limits).
const GUST: &str = "amplitude_mps = { dist = \"normal\", mean = 9.0, std_dev = 2.0, min = 3.0, max = 15.0 }";
const GUST_PLUS_20: &str = "amplitude_mps = { dist = \"normal\", mean = 10.8, std_dev = 2.4, min = 3.6, max = 18.0 }";

struct Runs {
    _dir: tempfile::TempDir,
    root: PathBuf,
}

/// Run `config` into `root/name` and return the directory.
fn run(root: &Path, config: &Path, name: &str, winds: &str, seed: &str) -> PathBuf {
    let out = root.join(name);
    let result = windload(&["run", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--winds", winds, "--seed", seed]);
    assert!(result.status.success(), "run {name}: {}", String::from_utf8_lossy(&result.stderr));
    out
}

/// The shared temporary directory with its configs.
fn runs() -> &'static Runs {
    static RUNS: OnceLock<Runs> = OnceLock::new();
    RUNS.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().to_path_buf();
        gust_driven(&root, "base.toml", &[]);
        gust_driven(&root, "gust.toml", &[(GUST, GUST_PLUS_20)]);
        Runs { _dir: dir, root }
    })
}

/// A run made once per test binary, whichever test asks first.
fn shared(cell: &'static OnceLock<PathBuf>, config: &str, name: &str, seed: &str) -> &'static Path {
    cell.get_or_init(|| {
        let r = runs();
        run(&r.root, &r.root.join(config), name, WINDS, seed)
    })
}

fn baseline() -> &'static Path {
    static CELL: OnceLock<PathBuf> = OnceLock::new();
    shared(&CELL, "base.toml", "baseline", "1")
}

fn other_seed() -> &'static Path {
    static CELL: OnceLock<PathBuf> = OnceLock::new();
    shared(&CELL, "base.toml", "other_seed", "2")
}

fn stronger_gusts() -> &'static Path {
    static CELL: OnceLock<PathBuf> = OnceLock::new();
    shared(&CELL, "gust.toml", "gust", "2")
}

/// `windload check --baseline A --candidate B --json ARGS`: exit code and the document.
fn check_json(a: &Path, b: &Path, args: &[&str]) -> (Option<i32>, Value) {
    let mut all = vec!["check", "--baseline", a.to_str().unwrap(), "--candidate", b.to_str().unwrap(), "--json"];
    all.extend_from_slice(args);
    let result = windload(&all);
    let doc = serde_json::from_slice(&result.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&result.stderr)));
    (result.status.code(), doc)
}

fn separations(doc: &Value) -> Vec<f64> {
    doc["rows"].as_array().unwrap().iter().map(|r| r["separation"].as_f64().unwrap_or(f64::INFINITY)).collect()
}

#[test]
fn another_seed_is_stable() {
    let (code, doc) = check_json(baseline(), other_seed(), &["--top", "50"]);
    assert_eq!(code, Some(0), "{doc:#}");
    assert_eq!(doc["verdict"], "stable");
    // Another seed cannot be paired: wind K is another draw.
    assert_eq!(doc["mode"], "unpaired");
    assert!(doc["mode_reason"].as_str().unwrap().contains("the seeds differ (1 and 2)"), "{}", doc["mode_reason"]);
    assert!(doc["bootstrap"].is_null());
    assert_eq!(doc["counts"]["changed"], 0);
    // Every design load and envelope percentile was compared: 19 outputs × 2 extremes × 5.
    assert_eq!(doc["design_load_counts"]["compared"], 190);
    assert!(doc["counts"]["compared"].as_u64().unwrap() > 190);
    // The seeds differ, so the values do; the rows are the most significant first.
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 50);
    assert!(rows.iter().any(|r| r["ratio"].as_f64().unwrap() != 1.0));
    let s = separations(&doc);
    assert!(s.windows(2).all(|w| w[0] >= w[1]), "{s:?}");
    // The same run against itself is stable with every difference zero.
    let (code, same) = check_json(baseline(), baseline(), &[]);
    assert_eq!(code, Some(0));
    assert_eq!(same["mode"], "paired");
    assert!(same["rows"].as_array().unwrap().iter().all(|r| r["relative_difference"] == 0.0 && r["verdict"] == "within_noise"));
}

#[test]
fn stronger_gusts_change_the_bending_moment() {
    let (code, doc) = check_json(baseline(), stronger_gusts(), &["--top", "1000000"]);
    assert_eq!(code, Some(1), "{:#}", doc["counts"]);
    assert_eq!(doc["verdict"], "changed");
    let changed: Vec<&Value> = doc["rows"].as_array().unwrap().iter().filter(|r| r["verdict"] == "changed").collect();
    assert_eq!(changed.len() as u64, doc["counts"]["changed"].as_u64().unwrap());
    // Stronger gusts raise the loads: every changed statistic moves outward, beyond both
    // the tolerance and the intervals.
    for r in &changed {
        let (b, c) = (r["baseline"]["value"].as_f64().unwrap(), r["candidate"]["value"].as_f64().unwrap());
        let outward = if r["extreme"] == "max" { c > b } else { c < b };
        assert!(outward, "{r:#}");
        assert!(r["relative_difference"].as_f64().unwrap() > 0.02 && r["separation"].as_f64().unwrap() > 1.0);
    }
    // The design bending moment changed at several stations.
    let stations: std::collections::BTreeSet<u64> = changed
        .iter()
        .filter(|r| r["file"] == "design_loads" && r["quantity"] == "bending_moment")
        .map(|r| r["station_m"].as_f64().unwrap() as u64)
        .collect();
    assert!(stations.len() >= 3, "bending-moment stations changed: {stations:?}");
    // Changed rows come first in the report.
    let first_other = doc["rows"].as_array().unwrap().iter().position(|r| r["verdict"] != "changed").unwrap();
    assert_eq!(first_other, changed.len());
}

#[test]
fn a_dropped_station_is_not_comparable() {
    let r = runs();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/saturn_v_rigid");
    let table = std::fs::read_to_string(root.join("stations.csv")).unwrap();
    let kept: Vec<&str> = table.lines().filter(|l| l.split(',').nth(1) != Some("43")).collect();
    assert!(kept.len() < table.lines().count(), "the station table has station 43");
    let stations = r.root.join("stations_without_43.csv");
    std::fs::write(&stations, kept.join("\n") + "\n").unwrap();
    let from = format!("stations = \"{}\"", root.join("stations.csv").display());
    let to = format!("stations = \"{}\"", stations.display());
    let config = gust_driven(&r.root, "stations.toml", &[(&from, &to)]);
    let fewer = run(&r.root, &config, "fewer_stations", "100", "1");
    let (a, b) = (baseline().to_str().unwrap(), fewer.to_str().unwrap());
    expect_refused(
        &["check", "--baseline", a, "--candidate", b],
        &[],
        &["not comparable", "stations of bending_moment differ: 43 m only in the baseline"],
    );
}

#[test]
fn a_missing_directory_is_named() {
    let missing = runs().root.join("no_such_run");
    let m = missing.to_str().unwrap();
    expect_refused(&["check", "--baseline", m, "--candidate", m], &[], &[m, "no such run directory"]);
    expect_refused(&["check", "--convergence", m], &[], &[m]);
    // A directory without the run's files names the file.
    let empty = runs().root.join("empty_run");
    std::fs::create_dir_all(&empty).unwrap();
    let e = empty.to_str().unwrap();
    expect_refused(&["check", "--convergence", e], &[], &[&format!("{e}/design_loads.parquet")]);
}

#[test]
fn convergence_of_a_run() {
    let dir = baseline().to_str().unwrap();
    let report = |precision: &str| {
        let result = windload(&["check", "--convergence", dir, "--precision", precision, "--json"]);
        let doc: Value = serde_json::from_slice(&result.stdout).unwrap();
        (result.status.code(), doc)
    };
    let (code, doc) = report("0.01");
    assert_eq!(code, Some(0), "{doc:#}");
    assert_eq!(doc["agree"], true);
    assert_eq!(doc["winds"], 3000);
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 190);
    let needed = |rows: &[Value], s: &str| -> u64 {
        let r = rows
            .iter()
            .find(|r| r["quantity"] == "bending_moment" && r["station_m"] == 60.0 && r["extreme"] == "max" && r["statistic"] == s)
            .unwrap_or_else(|| panic!("no {s} row"));
        r["needed_winds_estimate"].as_u64().unwrap()
    };
    // More winds than the run's are needed exactly where its interval is wider than asked.
    for r in rows.iter().filter(|r| r["needed_winds_estimate"].is_u64()) {
        let wider = r["relative_half_width"].as_f64().unwrap() > 0.01;
        assert_eq!(r["needed_winds_estimate"].as_u64().unwrap() > 3000, wider, "{r:#}");
    }
    // Half the precision needs four times the winds (the 1/√N law the estimate rests on).
    let tail = needed(rows, "p99");
    let (_, coarse) = report("0.02");
    let coarse_tail = needed(coarse["rows"].as_array().unwrap(), "p99");
    assert!((coarse_tail as f64 * 4.0 - tail as f64).abs() <= 4.0, "{coarse_tail} vs {tail}");
    // The text report labels the estimate.
    let text = windload(&["check", "--convergence", dir]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("N_needed (est)"));
}

/// The default config with the jet's mean peak speed `mean_mps` instead of 45 m/s.
fn jet_speed(dir: &Path, name: &str, mean_mps: &str) -> PathBuf {
    let to = format!("mean = {mean_mps}, std_dev = 15.0, min = 5.0, max = 110.0");
    edited_default_config(dir, name, &[("mean = 45.0, std_dev = 15.0, min = 5.0, max = 110.0", &to)])
}

/// A run of the default config, 3000 winds, seed 1 (the committed baseline's settings),
/// made once per test binary.
fn default_run(cell: &'static OnceLock<PathBuf>, name: &str, config: impl FnOnce(&Path) -> PathBuf) -> &'static Path {
    cell.get_or_init(|| {
        let r = runs();
        let config = config(&r.root);
        run(&r.root, &config, name, WINDS, "1")
    })
}

fn default_baseline() -> &'static Path {
    static CELL: OnceLock<PathBuf> = OnceLock::new();
    default_run(&CELL, "default_seed_1", |_| common::default_config())
}

/// The jet's mean peak speed +5 % (45 → 47.25 m/s), seed 1.
fn jet_plus_5() -> &'static Path {
    static CELL: OnceLock<PathBuf> = OnceLock::new();
    default_run(&CELL, "jet_plus_5", |root| jet_speed(root, "jet_plus_5.toml", "47.25"))
}

/// The design-load rows of a report.
fn design_rows(doc: &Value) -> Vec<&Value> {
    doc["rows"].as_array().unwrap().iter().filter(|r| r["file"] == "design_loads").collect()
}

/// Whether a paired row's interval of the difference excludes zero.
fn excludes_zero(r: &Value) -> bool {
    let d = &r["difference"];
    d["lower"].as_f64().unwrap() > 0.0 || d["upper"].as_f64().unwrap() < 0.0
}

#[test]
fn paired_runs_detect_a_faster_jet() {
    let (base, faster) = (default_baseline(), jet_plus_5());
    let (code, doc) = check_json(base, faster, &["--top", "1000000"]);
    assert_eq!(code, Some(1), "{:#}", doc["counts"]);
    assert_eq!(doc["mode"], "paired");
    assert!(doc["mode_reason"].as_str().unwrap().contains("the same seed (1), 3000 winds"), "{}", doc["mode_reason"]);
    assert_eq!(doc["bootstrap"]["resamples"], 2000);
    let rows = design_rows(&doc);
    assert_eq!(rows.len(), 190);
    // Every design load has a difference with a closed interval and a minimum detectable
    // change, which is the interval's half-width relative to the baseline.
    assert_eq!(doc["open_design_loads"], 0);
    for r in &rows {
        let (d, b) = (&r["difference"], r["baseline"]["value"].as_f64().unwrap());
        let half_width = 0.5 * (d["upper"].as_f64().unwrap() - d["lower"].as_f64().unwrap());
        let mdc = r["minimum_detectable_change"].as_f64().unwrap();
        assert!((mdc - half_width / b.abs()).abs() <= 1e-9 * mdc.max(1e-300), "{r:#}");
    }
    // A faster jet raises the loads: each changed design load moves outward, by more than
    // the tolerance with its whole interval, in the bending moment at several stations.
    let changed: Vec<&&Value> = rows.iter().filter(|r| r["verdict"] == "changed").collect();
    assert!(changed.len() >= 10, "{} design loads changed", changed.len());
    for r in &changed {
        let (d, b) = (&r["difference"], r["baseline"]["value"].as_f64().unwrap().abs());
        let outward = if r["extreme"] == "max" { d["lower"].as_f64().unwrap() > 0.02 * b } else { d["upper"].as_f64().unwrap() < -0.02 * b };
        assert!(outward, "{r:#}");
        assert!(r["relative_difference"].as_f64().unwrap() > r["minimum_detectable_change"].as_f64().unwrap());
    }
    let stations: std::collections::BTreeSet<u64> =
        changed.iter().filter(|r| r["quantity"] == "bending_moment").map(|r| r["station_m"].as_f64().unwrap() as u64).collect();
    assert!(stations.len() >= 5, "bending-moment stations changed: {stations:?}");
    // The same two runs compared --unpaired: every interval overlaps, as the report's power
    // says (the minimum detectable changes are several times the change).
    let (code, unpaired) = check_json(base, faster, &["--unpaired", "--top", "0"]);
    assert_eq!(code, Some(0), "{:#}", unpaired["counts"]);
    assert_eq!(unpaired["mode"], "unpaired");
    assert!(unpaired["mode_reason"].as_str().unwrap().contains("--unpaired"));
    assert!(unpaired["largest_minimum_detectable_change"].as_f64().unwrap() > 0.1);
    assert!(unpaired["open_design_loads"].as_u64().unwrap() > 0);
}

#[test]
fn paired_runs_detect_small_changes_where_they_are() {
    let r = runs();
    let base = default_baseline();
    // The jet's mean peak speed +2 %: detected, within the default tolerance, changed at 0.005.
    let faster = run(&r.root, &jet_speed(&r.root, "jet_plus_2.toml", "45.9"), "jet_plus_2", WINDS, "1");
    let (code, doc) = check_json(base, &faster, &["--top", "1000000"]);
    assert_eq!(code, Some(0), "{:#}", doc["counts"]);
    let rows = design_rows(&doc);
    let detected = rows.iter().filter(|r| excludes_zero(r)).count();
    assert!(detected >= 10, "{detected} design loads detected");
    assert_eq!(doc["design_load_counts"]["within_tolerance"].as_u64().unwrap(), detected as u64);
    assert_eq!(doc["counts"]["changed"], 0);
    let (code, strict) = check_json(base, &faster, &["--rtol", "0.005", "--top", "0"]);
    assert_eq!(code, Some(1));
    assert!(strict["design_load_counts"]["changed"].as_u64().unwrap() > 0, "{:#}", strict["design_load_counts"]);

    // One station's M_gamma column +3 %: detected at that station and nowhere else, where
    // the peaks are the baseline's and the difference exactly zero.
    let vehicle = r.root.join("m_gamma");
    let config = common::copy_default_vehicle(&vehicle, Some(&Path::new(env!("CARGO_MANIFEST_DIR")).join("wind_db")));
    common::scale_station_m_gamma(&vehicle, "60", 1.03);
    let stiffer = run(&r.root, &config, "m_gamma_60", WINDS, "1");
    let (code, doc) = check_json(base, &stiffer, &["--top", "1000000"]);
    assert_eq!(code, Some(0), "{:#}", doc["counts"]);
    assert_eq!(doc["mode"], "paired");
    for r in design_rows(&doc) {
        let at_60 = r["quantity"] == "bending_moment" && r["station_m"] == 60.0;
        if at_60 {
            assert!(excludes_zero(r), "{r:#}");
        } else {
            let d = &r["difference"];
            assert!(d["value"] == 0.0 && d["lower"] == 0.0 && d["upper"] == 0.0 && r["verdict"] == "within_noise", "{r:#}");
        }
    }
}

/// The recipe of the README's CI section: the committed baseline (default config, 3000
/// winds, seed 1) against a fresh run with the same seed, paired: an identical rerun is
/// stable with every difference zero, and a +5 % jet speed is caught with the loads listed.
#[test]
fn the_committed_baseline_catches_a_faster_jet() {
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("ci/baseline");
    let (code, doc) = check_json(&committed, default_baseline(), &["--top", "1000000"]);
    assert_eq!(code, Some(0), "{:#}", doc["rows"][0]);
    assert_eq!((doc["mode"].as_str(), doc["baseline_winds"].as_u64()), (Some("paired"), Some(3000)));
    for r in design_rows(&doc) {
        let d = &r["difference"];
        assert!(d["value"] == 0.0 && d["lower"] == 0.0 && d["upper"] == 0.0, "{r:#}");
    }
    assert_eq!(doc["largest_minimum_detectable_change"], 0.0);
    let dir = committed.to_str().unwrap();
    let result = windload(&["check", "--baseline", dir, "--candidate", jet_plus_5().to_str().unwrap(), "--top", "40"]);
    assert_eq!(result.status.code(), Some(1));
    let report = String::from_utf8_lossy(&result.stdout);
    assert!(report.contains("mode: paired (the same seed (1)"), "{report}");
    // The changed loads are listed first with their estimated change and its interval.
    let first = report.lines().skip_while(|l| !l.starts_with("quantity")).nth(1).unwrap();
    assert!(first.contains(" changed ") && first.contains("difference [") && first.contains("+"), "{report}");
    assert!(String::from_utf8_lossy(&result.stderr).contains("(paired comparison)"));
}

/// A reseed compared --unpaired (the test of each run's own intervals) stays stable.
#[test]
fn the_committed_baseline_is_stable_against_another_seed_unpaired() {
    let r = runs();
    let candidate = run(&r.root, &common::default_config(), "ci_candidate", "3000", "2");
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("ci/baseline");
    let (code, doc) = check_json(&committed, &candidate, &["--unpaired"]);
    assert_eq!(code, Some(0), "{:#}", doc["rows"]);
    assert_eq!(doc["verdict"], "stable");
    assert_eq!(doc["mode"], "unpaired");
    assert_eq!(doc["baseline_winds"], 3000);
}

/// Runs of one seed and size whose sources differ wind by wind are not paired.
#[test]
fn other_sources_are_not_paired() {
    let (code, doc) = check_json(baseline(), default_baseline(), &["--top", "0"]);
    assert_ne!(code, Some(2), "the runs are comparable");
    assert_eq!(doc["mode"], "unpaired");
    let why = doc["mode_reason"].as_str().unwrap();
    assert!(why.contains("wind 0 is from winds.sources[0] stochastic in the baseline but from winds.sources[0] design_sweep"), "{why}");
}
