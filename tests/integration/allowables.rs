//! Allowables and margins: margins in `peaks.parquet` and the exceedance in
//! `exceedance.parquet` and the summary against counts made by hand from the peaks of the
//! same run without allowables, a merge that writes the same, allowables by time and by
//! Mach against hand interpolation, the resultant moment of a two-plane model, and bad
//! allowables refused.

use std::path::{Path, PathBuf};

use crate::common::{
    edited_default_config, expect_refused, f64_column, jet_gust_csv, read_parquet, str_column, two_plane_config, u64_column,
    windload,
};
use windload::config::{ConfigSource, Setup};
use windload::propagate::Peak;
use windload::reduce::{clopper_pearson, clopper_pearson_upper};

const WINDS: &str = "600";

fn ok(args: &[&str]) -> std::process::Output {
    let out = windload(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The default config (blocks of 256 winds) with `allowables` as its `[vehicle.allowables]`
/// body (none when empty).
fn config(dir: &Path, name: &str, allowables: &str) -> PathBuf {
    let mut edits = vec![("block_size = 1024", "block_size = 256".to_string())];
    if !allowables.is_empty() {
        edits.push(("flight_azimuth_deg = 72.0", format!("flight_azimuth_deg = 72.0\n\n[vehicle.allowables]\n{allowables}\n")));
    }
    let edits: Vec<(&str, &str)> = edits.iter().map(|(a, b)| (*a, b.as_str())).collect();
    edited_default_config(dir, name, &edits)
}

/// A value between the `k`-th and `k + 1`-th largest of `v` (sorted decreasing) for the
/// first `k ≥ want` where the two differ: exactly `k` values lie above it.
fn between_ranks(v: &[f64], want: usize) -> (f64, usize) {
    let k = (want..v.len()).find(|&k| v[k - 1] > v[k]).unwrap();
    (0.5 * (v[k - 1] + v[k]), k)
}

#[test]
fn margins_and_exceedance_count_the_winds_above_the_allowables() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain");
    ok(&["run", s(&config(dir.path(), "plain.toml", "")), "--out", s(&plain), "--winds", WINDS]);
    // Without allowables: no margin column, no exceedance file.
    let (schema0, peaks0) = read_parquet(&plain.join("peaks.parquet"));
    assert!(schema0.field_with_name("margin").is_err());
    assert!(!plain.join("exceedance.parquet").exists());

    // Allowables chosen from the peaks: 5 winds above the moment allowable at 60 m, 3 above
    // the q_alpha limit, every other station far from its allowable.
    let (quantity, station) = (str_column(&peaks0, "quantity"), f64_column(&peaks0, "station_m"));
    let (max, min) = (f64_column(&peaks0, "max"), f64_column(&peaks0, "min"));
    let wind = u64_column(&peaks0, "wind_index");
    let size = |r: usize| max[r].unwrap().abs().max(min[r].unwrap().abs());
    let rows_of = |q: &str, x: Option<f64>| -> Vec<usize> {
        (0..quantity.len()).filter(|&r| quantity[r] == q && station[r] == x).collect()
    };
    let sorted = |rows: &[usize]| {
        let mut v: Vec<f64> = rows.iter().map(|&r| size(r)).collect();
        v.sort_by(|a, b| b.total_cmp(a));
        v
    };
    let (m60, k60) = between_ranks(&sorted(&rows_of("bending_moment", Some(60.0))), 5);
    let (qa, kq) = between_ranks(&sorted(&rows_of("q_alpha", None)), 3);
    let stations = [5.0, 15.0, 25.0, 35.0, 43.0, 50.0, 60.0, 68.0, 78.0, 88.0, 98.0, 106.0];
    let allowable = |x: f64| if x == 60.0 { m60 } else { 1e12 };
    let rows: Vec<String> =
        stations.iter().map(|&x| format!("{{ station_m = {x}, M_allow_Nm = {:e} }}", allowable(x))).collect();
    let body = format!(
        "moment_rows = [{}]\nlimits = [{{ quantity = \"q_alpha\", unit = \"Pa*rad\", max_abs = {qa:e} }}]",
        rows.join(", ")
    );
    let with = dir.path().join("with");
    let config = config(dir.path(), "with.toml", &body);
    let summary = ok(&["run", s(&config), "--out", s(&with), "--winds", WINDS, "--json"]);

    // The peaks are the same; the margins are the allowable over each extreme, the worse.
    let (schema, peaks) = read_parquet(&with.join("peaks.parquet"));
    assert_eq!(f64_column(&peaks, "max"), max);
    assert_eq!(f64_column(&peaks, "min"), min);
    assert_eq!(schema.field_with_name("margin").unwrap().metadata().get("unit").map(String::as_str), Some("1"));
    let margin = f64_column(&peaks, "margin");
    let winds: u64 = WINDS.parse().unwrap();
    let mut exceeding_winds = std::collections::BTreeSet::new();
    let mut min_margin = f64::INFINITY;
    for r in 0..quantity.len() {
        let a = match (quantity[r].as_str(), station[r]) {
            ("bending_moment", Some(x)) => allowable(x),
            ("q_alpha", None) => qa,
            _ => {
                assert_eq!(margin[r], None, "row {r}: {} has no allowable", quantity[r]);
                continue;
            }
        };
        let (hi, lo) = (max[r].unwrap(), min[r].unwrap());
        let want = (a / hi.abs() - 1.0).min(a / lo.abs() - 1.0);
        assert_eq!(margin[r], Some(want), "row {r}");
        if want < 0.0 {
            exceeding_winds.insert(wind[r]);
        }
        min_margin = min_margin.min(want);
    }

    // exceedance.parquet: q_alpha, the 12 stations, then the overall row.
    let (eschema, ex) = read_parquet(&with.join("exceedance.parquet"));
    let meta = eschema.metadata();
    assert_eq!(meta.get("windload.winds").map(String::as_str), Some(WINDS));
    assert_eq!(meta.get("windload.seed").map(String::as_str), Some("20261213"));
    assert!(meta.contains_key("windload.config_sha256") && meta.contains_key("windload.engine_version"));
    assert!(meta.get("windload.config_toml").unwrap().contains("[vehicle.allowables]"));
    let prov: serde_json::Value = serde_json::from_str(meta.get("windload.allowables").unwrap()).unwrap();
    assert_eq!((prov["moment_by"].as_str(), prov["outputs"].as_u64()), (Some("station"), Some(13)));
    let (eq, es, n, x) =
        (str_column(&ex, "quantity"), f64_column(&ex, "station_m"), u64_column(&ex, "n_winds"), u64_column(&ex, "exceeding"));
    assert_eq!(eq.len(), 14);
    assert_eq!((eq[0].as_str(), es[0]), ("q_alpha", None));
    assert_eq!(eq[13], "any_allowable");
    let overall = exceeding_winds.len() as u64;
    assert!(overall >= k60.max(kq) as u64 && overall <= (k60 + kq) as u64);
    for r in 0..14 {
        let want = match (eq[r].as_str(), es[r]) {
            ("q_alpha", _) => kq as u64,
            ("bending_moment", Some(60.0)) => k60 as u64,
            ("bending_moment", _) => 0,
            _ => overall,
        };
        assert_eq!((n[r], x[r]), (winds, want), "row {r}: {} {:?}", eq[r], es[r]);
        let (lo, hi) = clopper_pearson(want, winds, 0.9);
        assert_eq!(f64_column(&ex, "fraction")[r], Some(want as f64 / winds as f64));
        assert_eq!(f64_column(&ex, "fraction_lower")[r], Some(lo));
        assert_eq!(f64_column(&ex, "fraction_upper")[r], Some(hi));
        assert_eq!(f64_column(&ex, "fraction_upper_bound")[r], Some(clopper_pearson_upper(want, winds, 0.9)));
    }
    assert_eq!(f64_column(&ex, "min_margin")[13], Some(min_margin));

    // The summary says the same.
    let doc: serde_json::Value = serde_json::from_slice(&summary.stdout).unwrap();
    assert_eq!(doc["exceedance"]["confidence"], 0.9);
    let rows = doc["exceedance"]["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 14);
    assert_eq!(rows[13]["exceeding"], overall);
    assert_eq!(rows[13]["quantity"], "any_allowable");

    // A merge of shards writes the same files.
    let plan = dir.path().join("plan");
    ok(&["plan", s(&config), "--shards", "2", "--out", s(&plan), "--winds", WINDS]);
    for k in ["0", "1"] {
        ok(&["run", "--plan", s(&plan), "--shard", k, "--threads", "1"]);
    }
    ok(&["merge", s(&plan)]);
    for f in ["peaks.parquet", "exceedance.parquet", "design_loads.parquet"] {
        assert!(std::fs::read(plan.join("out").join(f)).unwrap() == std::fs::read(with.join(f)).unwrap(), "{f} differs");
    }

    // Run again without allowables into the same directory: the stale file goes.
    ok(&["run", s(&dir.path().join("plain.toml")), "--out", s(&with), "--winds", WINDS, "--force"]);
    assert!(!with.join("exceedance.parquet").exists());
}

/// Linear interpolation in `xs, ys` at `x`, for the hand computations.
fn lerp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let i = xs.partition_point(|&v| v <= x).clamp(1, xs.len() - 1) - 1;
    ys[i] + (x - xs[i]) / (xs[i + 1] - xs[i]) * (ys[i + 1] - ys[i])
}

fn load(path: &Path) -> Setup {
    Setup::load(ConfigSource::File(path.to_path_buf())).unwrap()
}

/// Index of the bending moment output at station `x`.
fn moment_at(setup: &Setup, quantity: &str, x: f64) -> usize {
    setup.model.outputs.iter().position(|o| o.quantity == quantity && o.station_m == Some(x)).unwrap()
}

#[test]
fn allowables_by_time_and_by_mach_are_linear_between_rows() {
    let dir = tempfile::tempdir().unwrap();
    // By time, from a CSV table: 5 m: 2e7 at 0 s to 1e7 at 200 s; 106 m: 4e6 throughout.
    std::fs::write(
        dir.path().join("allow.csv"),
        "# allowables\nstation_m,time_s,M_allow_Nm\n5,0,2e7\n5,200,1e7\n106,0,4e6\n106,200,4e6\n",
    )
    .unwrap();
    let path = config(dir.path(), "time.toml", &format!("moment_table = \"{}\"", dir.path().join("allow.csv").display()));
    let setup = load(&path);
    let a = setup.allowables.as_ref().unwrap();
    assert_eq!(a.moment_by, Some("time_s"));
    // The table's content is in the provenance, by its SHA-256.
    use sha2::Digest;
    let sha = windload::config::hex(&sha2::Sha256::digest(std::fs::read(dir.path().join("allow.csv")).unwrap()));
    let prov: serde_json::Value = serde_json::from_str(&a.provenance).unwrap();
    assert_eq!(prov["moment_table_sha256"], sha.as_str());
    assert_eq!(prov["moment_by"], "time_s");
    let j = moment_at(&setup, "bending_moment", 60.0);
    let w = (60.0 - 5.0) / 101.0;
    for t in [10.0, 77.7, 150.0] {
        let want = (1.0 - w) * lerp(&[0.0, 200.0], &[2e7, 1e7], t) + w * 4e6;
        let got = a.per_output[j].as_ref().unwrap().at(t);
        assert!((got - want).abs() <= 1e-9 * want, "t {t}: {got} vs {want}");
    }
    // The margin is the allowable at each extreme's time over it, the worse of the two.
    let peak = Peak { max: 3e6, max_step: 0, min: -2e6, min_step: 14_000 };
    let (a0, a1) = (a.per_output[j].as_ref().unwrap().at(10.0), a.per_output[j].as_ref().unwrap().at(150.0));
    assert_eq!(a.margin(j, &peak, &setup.grid), Some((a0 / 3e6 - 1.0).min(a1 / 2e6 - 1.0)));
    assert_eq!(a.margin(moment_at(&setup, "bending_moment", 5.0) - 1, &peak, &setup.grid), None);

    // By Mach, inline: Mach read along the trajectory from the coefficient table.
    let body = "moment_rows = [{ station_m = 5.0, mach = 0.0, M_allow_Nm = 1e7 }, { station_m = 5.0, mach = 7.0, M_allow_Nm = 3e7 }, \
                { station_m = 106.0, mach = 0.0, M_allow_Nm = 1e7 }, { station_m = 106.0, mach = 7.0, M_allow_Nm = 3e7 }]";
    let setup = load(&config(dir.path(), "mach.toml", body));
    let a = setup.allowables.as_ref().unwrap();
    assert_eq!(a.moment_by, Some("mach"));
    let coefficients = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/saturn_v_rigid/coefficients.csv")).unwrap();
    let (mut t, mut mach) = (Vec::new(), Vec::new());
    for line in coefficients.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        t.push(f[0]);
        mach.push(f[4]);
    }
    let j = moment_at(&setup, "bending_moment", 43.0);
    for time in [10.0, 63.0, 149.5] {
        let want = lerp(&[0.0, 7.0], &[1e7, 3e7], lerp(&t, &mach, time));
        let got = a.per_output[j].as_ref().unwrap().at(time);
        assert!((got - want).abs() <= 1e-9 * want, "t {time}: {got} vs {want}");
    }
}

#[test]
fn a_two_plane_vehicle_is_held_to_its_resultant_moment() {
    let dir = tempfile::tempdir().unwrap();
    let rows = "moment_rows = [{ station_m = 7.0, M_allow_Nm = 1e7 }, { station_m = 105.0, M_allow_Nm = 2e7 }]";
    let setup = load(&two_plane_config(dir.path(), rows));
    let a = setup.allowables.as_ref().unwrap();
    for (o, allowable) in setup.model.outputs.iter().zip(&a.per_output) {
        assert_eq!(allowable.is_some(), o.quantity == "bending_moment", "{} {:?}", o.quantity, o.station_m);
    }
    let j = moment_at(&setup, "bending_moment", 57.0);
    let want = 1e7 + (57.0 - 7.0) / 98.0 * 1e7;
    assert!((a.per_output[j].as_ref().unwrap().at(50.0) - want).abs() <= 1e-9 * want);
}

#[test]
fn bad_allowables_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let wind = dir.path().join("wind.csv");
    std::fs::write(&wind, jet_gust_csv(75.0)).unwrap();
    let out = dir.path().join("out.parquet");
    let refused = |config: &Path, fragments: &[&str]| {
        expect_refused(&["simulate", s(config), "--wind", s(&wind), "--out", s(&out)], &[&out], fragments);
    };
    let both_ends = "{ station_m = 5.0, M_allow_Nm = 1e7 }, { station_m = 106.0, M_allow_Nm = 1e7 }";
    let table = dir.path().join("bad.csv");
    std::fs::write(&table, "station_m,M_allow_Nm\n5,1e7\n106,-1\n").unwrap();
    let cases: Vec<(String, Vec<String>)> = vec![
        (format!("moment_table = \"{}\"", table.display()), vec![s(&table).into(), "line 3".into(), "M_allow_Nm = -1".into()]),
        (
            "moment_rows = [{ station_m = 15.0, M_allow_Nm = 1e7 }, { station_m = 106.0, M_allow_Nm = 1e7 }]".into(),
            vec!["vehicle.allowables".into(), "station_m = 5".into(), "outside the allowables' stations 15 to 106".into()],
        ),
        (format!("moment_row = [{both_ends}]"), vec!["unknown field `moment_row`".into()]),
        (
            format!("moment_rows = [{both_ends}]\nlimits = [{{ quantity = \"q_alpha\", unit = \"Pa\", max_abs = 1e3 }}]"),
            vec!["vehicle.allowables.limits[0].unit = \"Pa\"".into(), "Pa*rad".into()],
        ),
        (
            "moment_rows = [{ station_m = 5.0, time_s = 20.0, M_allow_Nm = 1e7 }, { station_m = 5.0, time_s = 150.0, M_allow_Nm = 1e7 }]"
                .into(),
            vec!["moment_rows[0]".into(), "cover time_s 20 to 150".into(), "analysis window 10 to 150 s".into()],
        ),
        (
            format!("moment_table = \"{}\"\nmoment_rows = [{both_ends}]", table.display()),
            vec!["both moment_table and moment_rows".into()],
        ),
        (
            format!("moment_quantity = \"angle_of_attack\"\nmoment_rows = [{both_ends}]"),
            vec!["`angle_of_attack` is in rad".into(), "N*m".into()],
        ),
        (
            "moment_rows = [{ station_m = 5.0, M_allow_Nm = 1e7 }, { station_m = 5.0, M_allow_Nm = 2e7 }]".into(),
            vec!["moment_rows[1]".into(), "station_m = 5 repeats".into()],
        ),
        ("".into(), vec!["vehicle.allowables is empty".into()]),
    ];
    for (i, (body, fragments)) in cases.iter().enumerate() {
        let mut text = std::fs::read_to_string(config(dir.path(), "bad.toml", "x = 1")).unwrap();
        text = text.replace("[vehicle.allowables]\nx = 1", &format!("[vehicle.allowables]\n{body}"));
        let path = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let fragments: Vec<&str> = fragments.iter().map(String::as_str).collect();
        refused(&path, &fragments);
    }
    // A two-plane model's moment allowable is for the resultant, not one plane's component.
    let path = two_plane_config(dir.path(), &format!("moment_quantity = \"bending_moment_pitch\"\nmoment_rows = [{both_ends}]"));
    refused(&path, &["component of the resultant `bending_moment`", "moment_quantity = \"bending_moment\""]);
}
