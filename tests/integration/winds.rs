//! `windload winds import`, `winds export` and `simulate --wind-index` end to end: a
//! radiosonde sounding into a wind_db and through the vehicle under a stated coverage
//! policy, exports that do not depend on the thread count and match the ensemble's members
//! generated alone, and bad input refused with exit code 2 and nothing written.

use std::path::{Path, PathBuf};

use crate::common::{
    copy_default_vehicle, default_config, edited_default_config, expect_refused, f64_column, read_parquet, run_ok, s, str_column,
    u64_column, windload,
};
use windload::config::{ConfigSource, Setup};
use windload::vehicle::Plane;
use windload::wind::{Components, SpeedLimit, WindDb};

/// The University of Wyoming sample sounding, when the shared samples are present.
fn uwyo_sample() -> Option<PathBuf> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/wind_samples/uwyo_text_list_sample.txt");
    if path.exists() {
        Some(path)
    } else {
        println!("skipped: the UWyo sample {} is absent", path.display());
        None
    }
}



/// The values of output `quantity` (a vehicle-level one) over time.
fn history(path: &Path, quantity: &str) -> Vec<f64> {
    let (_, batch) = read_parquet(path);
    let q = str_column(&batch, "quantity");
    f64_column(&batch, "value").into_iter().zip(q).filter(|(_, q)| q == quantity).map(|(v, _)| v.unwrap()).collect()
}

fn metadata(path: &Path, key: &str) -> String {
    let (schema, _) = read_parquet(path);
    schema.metadata().get(&format!("windload.{key}")).unwrap_or_else(|| panic!("no {key} in {}", path.display())).clone()
}

/// The sample (345-10,058 m) is flown from t = 18 s (359 m) to about t = 100 s: a window of
/// 20-40 s stays inside it, 10-40 s starts below it (103 m at 10 s) and 20-150 s ends above it.
#[test]
fn sounding_imported_and_simulated_under_a_stated_coverage_policy() {
    let Some(sample) = uwyo_sample() else { return };
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("db");
    let import = ["winds", "import", s(&sample), "--db", s(&db), "--id", "sample", "--site", "72210"];
    let report = run_ok(&import);
    assert!(report.contains("31 rows read, 30 used, 1 skipped without wind, 0 skipped without height"), "{report}");
    assert!(report.contains("skipped without wind: lines 5") && report.contains("altitudes 345-10058 m"), "{report}");
    let opened = WindDb::open(&db).unwrap();
    assert_eq!(opened.ids(), ["sample"]);
    assert!(opened.entry("sample").unwrap().source.contains("uwyo_text_list_sample.txt"));
    assert_eq!(opened.entry("sample").unwrap().site, "72210");
    let profile = opened.get("sample", SpeedLimit::default()).unwrap();
    assert_eq!((profile.altitude_m.len(), profile.altitude_range()), (30, (345.0, 10058.0)));
    // The same id again: refused, the database unchanged.
    let index = std::fs::read_to_string(db.join("index.csv")).unwrap();
    expect_refused(&import, &[], &["id `sample` is already in the index"]);
    assert_eq!(std::fs::read_to_string(db.join("index.csv")).unwrap(), index);

    let wind = db.join("sample.csv");
    let config = |name: &str, start: &str, end: &str| {
        edited_default_config(dir.path(), name, &[("start_s = 10.0", start), ("end_s = 150.0", end)])
    };
    let inside = config("inside.toml", "start_s = 20.0", "end_s = 40.0");
    let out = dir.path().join("inside.parquet");
    run_ok(&["simulate", s(&inside), "--wind", s(&wind), "--coverage", "error", "--out", s(&out)]);
    assert_eq!(metadata(&out, "wind_source"), wind.display().to_string());
    assert_eq!(metadata(&out, "coverage"), "error");

    let long = config("long.toml", "start_s = 20.0", "end_s = 150.0");
    let refused = dir.path().join("refused.parquet");
    let args = ["simulate", s(&long), "--wind", s(&wind), "--coverage", "error", "--out", s(&refused)];
    expect_refused(&args, &[&refused], &["covers 345-10058 m", "above 10058 m", "t = 150 s"]);
    let early = config("early.toml", "start_s = 10.0", "end_s = 40.0");
    let args = ["simulate", s(&early), "--wind", s(&wind), "--coverage", "error", "--out", s(&refused)];
    expect_refused(&args, &[&refused], &["below 345 m", "t = 10 s"]);

    // Hold: at 150 s (60.7 km) the model sees the pitch component of the top point.
    let held = dir.path().join("held.parquet");
    run_ok(&["simulate", s(&long), "--wind", s(&wind), "--coverage", "hold", "--out", s(&held)]);
    let top = *profile.plane_component(Plane::Pitch, 72.0).unwrap().last().unwrap();
    let w = history(&held, "wind");
    assert!((w[w.len() - 1] - top).abs() < 1e-12 && top.abs() > 1.0, "{} vs {top}", w[w.len() - 1]);
    // No --coverage: the config's winds.coverage (a 2 km taper), so no wind at 60.7 km.
    let tapered = dir.path().join("tapered.parquet");
    let simulated = windload(&["simulate", s(&long), "--wind", s(&wind), "--out", s(&tapered)]);
    let stderr = String::from_utf8_lossy(&simulated.stderr);
    assert!(simulated.status.success(), "{stderr}");
    assert!(stderr.contains("covers 345-10058 m; coverage taper:2000 invents its wind above 10058 m (up to 60682.9 m)"), "{stderr}");
    assert_eq!(metadata(&tapered, "coverage"), "taper:2000");
    assert_eq!(*history(&tapered, "wind").last().unwrap(), 0.0);
}

/// A 100-wind version of the default ensemble with every kind of source: the 68-wind
/// design sweep (0-67), 20 measured (68-87), the stochastic rest (88-98) and one in-plane
/// file profile (99).
fn small_ensemble(dir: &Path, name: &str, seed: &str) -> PathBuf {
    let jet = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/winds/jet_gust_75mps.csv");
    let file_source = format!("[[winds.sources]]\nkind = \"file\"\npaths = [\"{}\"]\n\n[run]\n", jet.display());
    edited_default_config(
        dir,
        name,
        &[
            ("seed = 20261213", seed),
            ("weight = 0.2", "count = 20"),
            ("winds = 10000", "winds = 100"),
            ("[run]\n", &file_source),
        ],
    )
}

/// `winds export` of `config` into `dir/winds.parquet` with `threads`; the two files.
fn export(config: &Path, dir: &Path, threads: &str) -> (PathBuf, PathBuf) {
    std::fs::create_dir_all(dir).unwrap();
    let out = dir.join("winds.parquet");
    let stdout = run_ok(&["winds", "export", s(config), "--out", s(&out), "--threads", threads]);
    assert!(stdout.contains("100 of 100 winds"), "{stdout}");
    (out, dir.join("winds_parameters.parquet"))
}

#[test]
fn export_is_independent_of_threads_and_matches_members_generated_alone() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_ensemble(dir.path(), "small.toml", "seed = 7");
    let (one, one_params) = export(&config, &dir.path().join("t1"), "1");
    let (two, two_params) = export(&config, &dir.path().join("t2"), "2");
    assert!(std::fs::read(&one).unwrap() == std::fs::read(&two).unwrap(), "profiles differ between 1 and 2 threads");
    assert!(std::fs::read(&one_params).unwrap() == std::fs::read(&two_params).unwrap(), "parameters differ");

    let (schema, batch) = read_parquet(&one);
    let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
    assert_eq!(names, ["wind_index", "source", "altitude_m", "east_mps", "north_mps", "pitch_plane_mps", "yaw_plane_mps"]);
    let unit = |c: &str| schema.field_with_name(c).unwrap().metadata().get("unit").cloned();
    assert_eq!((unit("altitude_m").as_deref(), unit("pitch_plane_mps").as_deref()), (Some("m"), Some("m/s")));
    assert!(schema.field_with_name("east_mps").unwrap().is_nullable());
    assert!(!schema.field_with_name("pitch_plane_mps").unwrap().is_nullable());
    let setup = Setup::load(ConfigSource::File(config.clone())).unwrap();
    assert_eq!(metadata(&one, "config_sha256"), setup.sha256);
    assert_eq!((metadata(&one, "seed"), metadata(&one, "count")), ("7".to_string(), "100".to_string()));

    let index = u64_column(&batch, "wind_index");
    assert!(index.windows(2).all(|w| w[0] <= w[1]) && index[0] == 0 && index[index.len() - 1] == 99);
    let source = str_column(&batch, "source");
    let [altitude, east, north, pitch, yaw] =
        ["altitude_m", "east_mps", "north_mps", "pitch_plane_mps", "yaw_plane_mps"].map(|c| f64_column(&batch, c));
    let (_, params) = read_parquet(&one_params);
    let p_index = u64_column(&params, "wind_index");
    let p_name = str_column(&params, "parameter");
    let p_value = f64_column(&params, "value");
    let ensemble = setup.ensemble(None, None).unwrap();
    for k in [0u64, 67, 68, 87, 88, 98, 99] {
        let member = ensemble.member(k).unwrap();
        let rows: Vec<usize> = (0..index.len()).filter(|&r| index[r] == k).collect();
        let p = &member.profile;
        assert_eq!(rows.len(), p.altitude_m.len(), "member {k}");
        assert!(rows.iter().all(|&r| source[r] == ensemble.source_label(member.source)));
        let got = |c: &[Option<f64>]| rows.iter().map(|&r| c[r]).collect::<Vec<_>>();
        assert_eq!(got(&altitude), p.altitude_m.iter().copied().map(Some).collect::<Vec<_>>());
        let expect_pitch: Vec<Option<f64>> = p.plane_component(Plane::Pitch, 72.0).unwrap().into_iter().map(Some).collect();
        assert_eq!(got(&pitch), expect_pitch, "member {k}");
        match &p.components {
            Components::Horizontal { east_mps, north_mps } => {
                assert_eq!(got(&east), east_mps.iter().copied().map(Some).collect::<Vec<_>>());
                assert_eq!(got(&north), north_mps.iter().copied().map(Some).collect::<Vec<_>>());
                let expect_yaw: Vec<Option<f64>> =
                    p.plane_component(Plane::Yaw, 72.0).unwrap().into_iter().map(Some).collect();
                assert_eq!(got(&yaw), expect_yaw);
            }
            Components::InPlane { .. } => {
                assert_eq!(k, 99);
                assert!(got(&east).iter().chain(&got(&north)).chain(&got(&yaw)).all(Option::is_none));
            }
        }
        let drawn: Vec<(String, f64)> =
            (0..p_index.len()).filter(|&r| p_index[r] == k).map(|r| (p_name[r].clone(), p_value[r].unwrap())).collect();
        assert_eq!(drawn, member.parameters, "parameters of member {k}");
    }

    // Another seed: other measured and stochastic winds, the same design sweep.
    let other = small_ensemble(dir.path(), "other.toml", "seed = 8");
    let (reseeded, _) = export(&other, &dir.path().join("t3"), "2");
    let (_, batch3) = read_parquet(&reseeded);
    let pitch3 = f64_column(&batch3, "pitch_plane_mps");
    let index3 = u64_column(&batch3, "wind_index");
    let member_pitch = |idx: &[u64], col: &[Option<f64>], k: u64| -> Vec<Option<f64>> {
        (0..idx.len()).filter(|&r| idx[r] == k).map(|r| col[r]).collect()
    };
    assert_eq!(member_pitch(&index, &pitch, 5), member_pitch(&index3, &pitch3, 5));
    for k in [70, 95] {
        let (a, b) = (member_pitch(&index, &pitch, k), member_pitch(&index3, &pitch3, k));
        assert!(a.iter().zip(&b).filter(|(x, y)| x != y).count() > a.len() / 2, "member {k} barely changed");
    }
}

/// Member K simulated by index is member K's profile simulated from a file, bit for bit,
/// and the run records the index and the seed.
#[test]
fn simulate_by_index_equals_simulate_of_the_member_profile() {
    let dir = tempfile::tempdir().unwrap();
    let config = default_config();
    let setup = Setup::load(ConfigSource::File(config.clone())).unwrap();
    let k = 100; // a measured profile: it stops at 30 km, so the config's taper applies
    let member = setup.ensemble(None, None).unwrap().member(k).unwrap();
    let wind = dir.path().join("member.csv");
    member.profile.write_csv(&wind).unwrap();
    let by_index = dir.path().join("by_index.parquet");
    let by_file = dir.path().join("by_file.parquet");
    run_ok(&["simulate", s(&config), "--wind-index", "100", "--out", s(&by_index)]);
    run_ok(&["simulate", s(&config), "--wind", s(&wind), "--out", s(&by_file)]);
    let (_, a) = read_parquet(&by_index);
    let (_, b) = read_parquet(&by_file);
    assert!(history(&by_index, "q_alpha").iter().any(|v| v.abs() > 1.0), "the member's wind loads the vehicle");
    assert!(f64_column(&a, "value") == f64_column(&b, "value"));
    assert_eq!(metadata(&by_index, "wind_index"), k.to_string());
    assert_eq!(metadata(&by_index, "seed"), "20261213");
    assert!(metadata(&by_index, "wind_source").contains("member 100"));
    assert_eq!(metadata(&by_index, "coverage"), "taper:2000");
    assert!(metadata(&by_file, "wind_source").contains("member.csv"));
}

/// Bad profile files for `simulate --wind`: the message names the file, the line and the value.
#[test]
fn bad_profile_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let config = default_config();
    let out = dir.path().join("out.parquet");
    let cases: [(&str, &[&str]); 7] = [
        ("altitude_m,u_mps,v_mps\n0,1,2\n1000,3\n", &["line 3", "2 fields where the header has 3"]),
        ("altitude_m,u_mps,v_mps\n0,1,2\n1000,3x,4\n", &["line 3", "column `u_mps`: `3x` is not a number"]),
        ("altitude_m,wind_kts\n0,1\n1000,2\n", &["is not a wind profile layout (the header has: altitude_m, wind_kts)"]),
        ("altitude_m,u_mps,v_mps,temp_c\n0,1,2,3\n1000,3,4,5\n", &["unknown column `temp_c`"]),
        ("altitude_m,speed_mps,direction_deg\n0,1,90\n1000,NaN,90\n", &["line 3", "speed_mps", "NaN"]),
        ("altitude_m,u_mps,v_mps\n0,1,1\n5000,1,1\n4000,1,1\n", &["line 4", "`altitude_m` decreases"]),
        ("", &["the file is empty"]),
    ];
    for (i, (text, fragments)) in cases.iter().enumerate() {
        let wind = dir.path().join(format!("wind_{i}.csv"));
        std::fs::write(&wind, text).unwrap();
        let mut expected = vec![s(&wind)];
        expected.extend_from_slice(fragments);
        expect_refused(&["simulate", s(&config), "--wind", s(&wind), "--out", s(&out)], &[&out], &expected);
    }
}

/// Bad choices of wind, ensemble member, coverage, count, threads and wind_db entries.
#[test]
fn bad_arguments_and_ensembles_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let config = default_config();
    let wind = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/winds/jet_gust_75mps.csv");
    let out = dir.path().join("out.parquet");
    let params = dir.path().join("out_parameters.parquet");
    let simulate = |extra: &[&str], fragments: &[&str]| {
        let mut args = vec!["simulate", s(&config), "--out", s(&out)];
        args.extend_from_slice(extra);
        expect_refused(&args, &[&out], fragments);
    };
    simulate(&["--wind", s(&wind), "--wind-index", "3"], &["'--wind <WIND>' cannot be used with '--wind-index"]);
    simulate(&["--wind-index", "10000"], &["wind index 10000 is outside the ensemble of 10000 winds (indices 0 to 9999)"]);
    simulate(&["--wind", s(&wind), "--coverage", "clamp"], &["choose error, hold or taper:LENGTH_M"]);
    simulate(&["--wind", s(&wind), "--coverage", "taper:0"], &["taper length_m = 0"]);
    let no_winds = dir.path().join("no_winds.toml");
    let text = std::fs::read_to_string(edited_default_config(dir.path(), "full.toml", &[])).unwrap();
    std::fs::write(&no_winds, &text[..text.find("[winds]").unwrap()]).unwrap();
    expect_refused(&["simulate", s(&no_winds), "--wind-index", "0", "--out", s(&out)], &[&out], &["no [winds] section"]);

    let export = |config: &Path, extra: &[&str], fragments: &[&str]| {
        let mut args = vec!["winds", "export", s(config), "--out", s(&out)];
        args.extend_from_slice(extra);
        expect_refused(&args, &[&out, &params], fragments);
    };
    export(&config, &["--count", "0"], &["--count 0", "from 1 to 10000"]);
    export(&config, &["--count", "10001"], &["--count 10001", "has 10000 winds"]);
    export(&config, &["--threads", "0"], &["--threads 0"]);
    export(&no_winds, &[], &["no [winds] section"]);

    // `ids` naming a profile the wind_db does not have.
    let missing =
        edited_default_config(dir.path(), "missing.toml", &[("weight = 0.2", "weight = 0.2\nids = [\"example_winter_1\", \"no_such_profile\"]")]);
    let fragments = ["missing.toml", "winds.sources[1]", "no profile with id `no_such_profile`", "example_winter_1"];
    export(&missing, &[], &fragments);
    expect_refused(&["simulate", s(&missing), "--wind-index", "0", "--out", s(&out)], &[&out], &fragments);

    // A file that is not a sounding: no database is started.
    let db = dir.path().join("db");
    expect_refused(
        &["winds", "import", s(&wind), "--db", s(&db), "--id", "x"],
        &[&db],
        &["jet_gust_75mps.csv", "not a University of Wyoming TEXT:LIST sounding"],
    );
}

/// `simulate --wind` reads every profile layout, and one wind written in each gives the
/// same pitch-plane wind.
#[test]
fn every_profile_layout_is_simulated() {
    let dir = tempfile::tempdir().unwrap();
    let config = default_config();
    // One wind in the three layouts: 20 m/s from 252° (the flight azimuth, 72°, plus 180°)
    // is a 20 m/s tailwind, so the pitch-plane (headwind) component is −20 m/s.
    let (east, north) = windload::wind::east_north_from(20.0, 252.0);
    let files = [
        ("east_north.csv", format!("altitude_m,u_mps,v_mps\n0,{east},{north}\n80000,{east},{north}\n")),
        ("speed_direction.csv", "altitude_m,speed_mps,direction_deg\n0,20,252\n80000,20,252\n".to_string()),
        ("in_plane.csv", "altitude_m,wind_mps\n0,-20\n80000,-20\n".to_string()),
    ];
    for (name, text) in files {
        let wind = dir.path().join(name);
        std::fs::write(&wind, text).unwrap();
        let out = dir.path().join(format!("{name}.parquet"));
        run_ok(&["simulate", s(&config), "--wind", s(&wind), "--out", s(&out)]);
        let w = history(&out, "wind");
        assert!(w.iter().all(|v| (v + 20.0).abs() < 1e-9), "{name}: {:?}", &w[..3]);
    }
}

/// The default config tapers a profile that stops short (here at 20 km; the window climbs
/// to 60.7 km): `simulate` says so on stderr, naming the profile, the altitudes invented
/// and when they are flown, and records it in the output; a run of the default ensemble
/// warns of each wind_db profile (0-30 km) and counts the winds so extended in its summary
/// and its outputs' provenance.
#[test]
fn the_default_configs_taper_of_a_short_profile_is_warned_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let config = copy_default_vehicle(dir.path(), Some(&Path::new(env!("CARGO_MANIFEST_DIR")).join("wind_db")));
    let short = dir.path().join("short.csv");
    std::fs::write(&short, "altitude_m,wind_mps\n0,5\n20000,5\n").unwrap();
    let out = dir.path().join("short.parquet");
    let simulated = windload(&["simulate", s(&config), "--wind", s(&short), "--out", s(&out)]);
    let stderr = String::from_utf8_lossy(&simulated.stderr);
    assert!(simulated.status.success(), "{stderr}");
    let warning = format!(
        "warning: wind profile {} covers 0-20000 m; coverage taper:2000 invents its wind above 20000 m (up to 60682.9 m), \
         flown from t = ",
        short.display()
    );
    assert!(stderr.contains(&warning) && stderr.contains(" s to t = 150.00 s"), "{stderr}");
    // The time given (to 0.01 s) is when the trajectory climbs through 20 km.
    let setup = Setup::load(ConfigSource::File(config.clone())).unwrap();
    let from_s: f64 = stderr.split(&warning).nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let (before, after) = (setup.model.altitude_at(from_s - 0.005), setup.model.altitude_at(from_s + 0.005));
    assert!(before <= 20_000.0 && after >= 20_000.0, "{from_s} s: {before}-{after} m");
    assert!(metadata(&out, "coverage_invented").contains("above 20000 m"));
    // A profile that covers the window: no warning.
    let covered = windload(&["simulate", s(&config), "--wind", s(&dir.path().join("wind.csv")), "--out", s(&out)]);
    assert!(covered.status.success() && !String::from_utf8_lossy(&covered.stderr).contains("warning: wind profile"));

    // 100 winds: 68 design, 6 measured (one per wind_db profile), 26 stochastic.
    let run_dir = dir.path().join("run");
    let run = windload(&["run", s(&config), "--winds", "100", "--out", s(&run_dir), "--json"]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let warnings: Vec<&str> = stderr.lines().filter(|l| l.starts_with("warning: wind profile")).collect();
    assert_eq!(warnings.len(), 6, "{stderr}");
    assert!(warnings.iter().all(|w| w.contains("winds.sources[1] measured") && w.contains("covers 0-30000 m")
        && w.contains("above 30000 m (up to 60682.9 m)") && w.ends_with("(1 winds of the ensemble)")), "{stderr}");
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["extended"], 6);
    for file in ["peaks.parquet", "design_loads.parquet", "envelopes.parquet"] {
        assert_eq!(metadata(&run_dir.join(file), "winds_extended"), "6");
    }
}
