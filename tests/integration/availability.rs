//! `windload availability` on a small wind_db whose outcome is known by construction:
//! calm jets that stay inside a q_alpha limit and strong jets that break it, in known
//! months and at known sites; counts, fractions and Clopper–Pearson intervals against
//! hand-computed values, the per-profile table, the plot's structure, profiles that cannot
//! be run, a two-plane vehicle held to its resultant moment, and bad input refused.

use std::path::{Path, PathBuf};

use crate::common::{
    edited_default_config, expect_refused, f64_column, jet_gust_csv, read_parquet, s, str_column, two_plane_config,
    u64_column, windload,
};

/// The q_alpha limit, Pa·rad: twice the calm jets' largest peak (about 1,970 Pa·rad at
/// 16 m/s) and half the strong jets' smallest (about 7,390 at 80 m/s).
const LIMIT: f64 = 4000.0;

/// Calm jets (m/s at 12 km), each under [`LIMIT`].
const CALM: [f64; 3] = [8.0, 12.0, 16.0];
/// Strong jets, each over it.
const STRONG: [f64; 2] = [80.0, 95.0];

/// One profile of the test database: id, jet speed, site, date, month column.
type Row = (&'static str, f64, &'static str, &'static str, &'static str);

/// Six calm profiles in January, four strong ones in July (at another site), and in March
/// three calm (one dated only) and two strong.
const ROWS: [Row; 15] = [
    ("jan1", CALM[0], "KSC", "2019-01-03", "1"),
    ("jan2", CALM[1], "KSC", "2019-01-09", "1"),
    ("jan3", CALM[2], "KSC", "2020-01-04", "1"),
    ("jan4", CALM[0], "KSC", "2020-01-21", "1"),
    ("jan5", CALM[1], "KSC", "2021-01-12", "1"),
    ("jan6", CALM[2], "KSC", "2021-01-30", "1"),
    ("jul1", STRONG[0], "VAN", "2019-07-03", "7"),
    ("jul2", STRONG[1], "VAN", "2019-07-19", "7"),
    ("jul3", STRONG[0], "VAN", "2020-07-04", "7"),
    ("jul4", STRONG[1], "VAN", "2021-07-22", "7"),
    ("mar1", CALM[0], "KSC", "2019-03-02", "3"),
    ("mar2", CALM[1], "KSC", "2020-03-15", ""),
    ("mar3", CALM[2], "KSC", "2021-03-08", "3"),
    ("mar4", STRONG[0], "KSC", "2020-03-27", "3"),
    ("mar5", STRONG[1], "KSC", "2021-03-11", "3"),
];

/// The database of `rows` in `dir/db`, every profile a jet plus gust from 0 to 70 km.
fn database(dir: &Path, rows: &[Row]) -> PathBuf {
    let db = dir.join("db");
    std::fs::create_dir_all(&db).unwrap();
    let mut index = String::from("id,file,source,site,date,hour,month\n");
    for (id, jet, site, date, month) in rows {
        std::fs::write(db.join(format!("{id}.csv")), jet_gust_csv(*jet)).unwrap();
        index += &format!("{id},{id}.csv,made for the test,{site},{date},12,{month}\n");
    }
    std::fs::write(db.join("index.csv"), index).unwrap();
    db
}

/// The default vehicle with a q_alpha limit of `limit` (none when `None`).
fn config(dir: &Path, limit: Option<f64>) -> PathBuf {
    let body = limit.map_or(String::new(), |l| {
        format!("\n\n[vehicle.allowables]\nlimits = [{{ quantity = \"q_alpha\", unit = \"Pa*rad\", max_abs = {l:e} }}]\n")
    });
    edited_default_config(dir, "v.toml", &[("flight_azimuth_deg = 72.0", &format!("flight_azimuth_deg = 72.0{body}"))])
}

/// `P(Bin(n, p) ≤ x)`, summed term by term.
fn binomial_cdf(n: u64, x: u64, p: f64) -> f64 {
    let choose = |k: u64| (0..k).fold(1.0, |c, i| c * (n - i) as f64 / (i + 1) as f64);
    (0..=x).map(|k| choose(k) * p.powi(k as i32) * (1.0 - p).powi((n - k) as i32)).sum()
}

/// The 90 % Clopper–Pearson interval of `x` in `n` by its definition: each end leaves 5 %
/// on its side, `P(X ≥ x | lo) = 0.05` and `P(X ≤ x | hi) = 0.05` (ends 0 and 1 at x = 0, n).
fn check_interval(x: u64, n: u64, (lo, hi): (f64, f64)) {
    if x == 0 {
        assert_eq!(lo, 0.0);
    } else {
        assert!((1.0 - binomial_cdf(n, x - 1, lo) - 0.05).abs() < 1e-9, "{x}/{n}: lower end {lo}");
    }
    if x == n {
        assert_eq!(hi, 1.0);
    } else {
        assert!((binomial_cdf(n, x, hi) - 0.05).abs() < 1e-9, "{x}/{n}: upper end {hi}");
    }
}

fn close(a: f64, b: f64) {
    assert!((a - b).abs() < 1e-9, "{a} vs {b}");
}

/// A nullable UInt64 column by name.
fn opt_u64_column(batch: &arrow_array::RecordBatch, name: &str) -> Vec<Option<u64>> {
    use arrow_array::Array;
    let a = batch.column_by_name(name).unwrap().as_any().downcast_ref::<arrow_array::UInt64Array>().unwrap();
    (0..a.len()).map(|i| a.is_valid(i).then(|| a.value(i))).collect()
}

fn ok(args: &[&str]) -> String {
    let out = windload(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn availability_by_month_counts_the_profiles_within_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let db = database(dir.path(), &ROWS);
    let out = dir.path().join("out");
    let config = config(dir.path(), Some(LIMIT));
    let json = ok(&["availability", s(&config), "--db", s(&db), "--out", s(&out), "--json"]);

    // One row per month with profiles, in calendar order, then the row over all: January
    // 6 of 6 within, March 3 of 5 (mar2's month from its date), July 0 of 4.
    let (schema, rows) = read_parquet(&out.join("availability.parquet"));
    assert_eq!(str_column(&rows, "group"), ["Jan", "Mar", "Jul", "all"]);
    assert_eq!(opt_u64_column(&rows, "month"), [Some(1), Some(3), Some(7), None]);
    let (n, within) = (u64_column(&rows, "profiles_n"), u64_column(&rows, "within_n"));
    assert_eq!((n.as_slice(), within.as_slice()), ([6, 5, 4, 15].as_slice(), [6, 3, 0, 9].as_slice()));
    assert_eq!(u64_column(&rows, "failed_n"), [0, 0, 0, 0]);
    let fraction = f64_column(&rows, "fraction_within");
    let (lo, hi) = (f64_column(&rows, "fraction_within_lower"), f64_column(&rows, "fraction_within_upper"));
    for r in 0..4 {
        assert_eq!(fraction[r], Some(within[r] as f64 / n[r] as f64));
        check_interval(within[r], n[r], (lo[r].unwrap(), hi[r].unwrap()));
    }
    // All within, none within: the ends in closed form; 3 of 5 and 9 of 15 by bisection
    // on the binomial sums above, outside windload.
    close(lo[0].unwrap(), 0.05f64.powf(1.0 / 6.0));
    close(hi[2].unwrap(), 1.0 - 0.05f64.powf(0.25));
    close(lo[1].unwrap(), 0.189_255_377_437_770_8);
    close(hi[1].unwrap(), 0.923_559_608_587_671);
    close(lo[3].unwrap(), 0.359_565_210_217_653_75);
    close(hi[3].unwrap(), 0.809_135_313_825_828_4);
    assert_eq!(f64_column(&rows, "confidence"), [Some(0.9); 4]);
    let unit = |c: &str| schema.field_with_name(c).unwrap().metadata().get("unit").cloned().unwrap_or_default();
    assert_eq!(unit("fraction_within_upper"), "fraction of profiles_n");
    assert_eq!(unit("confidence"), "1");
    let meta = schema.metadata();
    assert_eq!(meta.get("windload.command").map(String::as_str), Some("availability"));
    assert_eq!(meta.get("windload.winds").map(String::as_str), Some("15"));
    assert_eq!(meta.get("windload.by").map(String::as_str), Some("month"));
    assert_eq!(meta.get("windload.wind_db").map(String::as_str), Some(s(&db)));
    assert!(meta.contains_key("windload.config_sha256") && meta.contains_key("windload.engine_version"));
    assert!(meta.get("windload.config_toml").unwrap().contains("[vehicle.allowables]"));
    assert!(meta.contains_key("windload.seed") && meta.contains_key("windload.accuracy_check"));

    // Per profile, in index order: the verdict, the margin on the q_alpha limit.
    let (pschema, profiles) = read_parquet(&out.join("availability_profiles.parquet"));
    let ids: Vec<&str> = ROWS.iter().map(|r| r.0).collect();
    assert_eq!(str_column(&profiles, "profile"), ids);
    assert_eq!(opt_u64_column(&profiles, "month")[11], Some(3));
    let margin = f64_column(&profiles, "min_margin");
    let verdict = str_column(&profiles, "verdict");
    for (i, row) in ROWS.iter().enumerate() {
        let strong = STRONG.contains(&row.1);
        assert_eq!(verdict[i], if strong { "exceeds" } else { "within" }, "{}", row.0);
        let m = margin[i].unwrap();
        assert!(if strong { (-0.6..-0.3).contains(&m) } else { (1.0..3.0).contains(&m) }, "{}: margin {m}", row.0);
    }
    // The same jet, the same margin, whatever the month.
    assert_eq!(margin[0], margin[10]);
    assert!(str_column(&profiles, "limiting_quantity").iter().all(|q| q == "q_alpha"));
    assert_eq!(pschema.field_with_name("min_margin").unwrap().metadata().get("unit").map(String::as_str), Some("1"));
    assert_eq!(pschema.metadata().get("windload.config_sha256"), meta.get("windload.config_sha256"));

    // The summary says the same.
    let doc: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!((doc["profiles"].as_u64(), doc["by"].as_str()), (Some(15), Some("month")));
    let march = &doc["groups"][1];
    assert_eq!((march["month"].as_u64(), march["profiles_n"].as_u64(), march["within_n"].as_u64()), (Some(3), Some(5), Some(3)));
    assert_eq!(march["fraction_within_upper"].as_f64(), hi[1]);

    // The plot: every month named, a bar for each of the three with profiles, the sample
    // size under each, the provenance inside.
    let svg = std::fs::read_to_string(out.join("availability.svg")).unwrap();
    assert!(svg.starts_with("<svg ") && svg.ends_with("</svg>"));
    assert_eq!(svg.matches("<svg").count(), 1);
    for m in ["Jan", "Feb", "Jun", "Jul", "Dec"] {
        assert!(svg.contains(&format!(">{m}<")), "{m}");
    }
    assert_eq!(svg.matches("<g stroke=").count(), 3);
    assert_eq!(svg.matches("<circle").count(), 3 + 1, "three points and the legend's");
    for note in [">n = 6<", ">n = 5<", ">n = 4<"] {
        assert!(svg.contains(note), "{note}");
    }
    assert!(svg.contains(&format!("windload.config_sha256: {}", meta["windload.config_sha256"])));
    // Every element closed: as many openings as closings or self-closings.
    let opened = svg.matches('<').count() - 2 * svg.matches("</").count();
    assert_eq!(opened, svg.matches("/>").count(), "unbalanced tags");

    // The same directory again: refused without --force, replaced with it.
    let again = ["availability", s(&config), "--db", s(&db), "--out", s(&out)];
    let refused = windload(&again);
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--force"));
}

#[test]
fn availability_by_site_of_a_date_range() {
    let dir = tempfile::tempdir().unwrap();
    let db = database(dir.path(), &ROWS);
    let out = dir.path().join("out");
    let config = config(dir.path(), Some(LIMIT));
    // From 2020 on: at KSC jan3-jan6 and mar2, mar3 within, mar4 and mar5 not; at VAN
    // jul3 and jul4, neither within.
    let summary = ok(&["availability", s(&config), "--db", s(&db), "--out", s(&out), "--by", "site", "--from", "2020-01-01", "--hours", "12"]);
    let (schema, rows) = read_parquet(&out.join("availability.parquet"));
    assert_eq!(str_column(&rows, "group"), ["KSC", "VAN", "all"]);
    assert_eq!(crate::common::opt_str_column(&rows, "site"), [Some("KSC".to_string()), Some("VAN".to_string()), None]);
    let (n, within) = (u64_column(&rows, "profiles_n"), u64_column(&rows, "within_n"));
    assert_eq!((n.as_slice(), within.as_slice()), ([8, 2, 10].as_slice(), [6, 0, 6].as_slice()));
    let (lo, hi) = (f64_column(&rows, "fraction_within_lower"), f64_column(&rows, "fraction_within_upper"));
    for r in 0..3 {
        check_interval(within[r], n[r], (lo[r].unwrap(), hi[r].unwrap()));
    }
    close(hi[1].unwrap(), 1.0 - 0.05f64.sqrt());
    assert!(schema.field_with_name("month").is_err());
    let meta = schema.metadata();
    assert_eq!(meta.get("windload.by").map(String::as_str), Some("site"));
    assert_eq!(meta.get("windload.selection").map(String::as_str), Some("hours = [12], a date from 2020-01-01"));
    assert!(summary.contains("10 profiles") && summary.contains("hours = [12], a date from 2020-01-01"), "{summary}");
    let ksc = summary.lines().find(|l| l.starts_with("KSC")).unwrap();
    assert!(ksc.contains(" 8 ") && ksc.contains(" 6 ") && ksc.contains("0.7500"), "{ksc}");
    let svg = std::fs::read_to_string(out.join("availability.svg")).unwrap();
    assert!(svg.contains(">KSC<") && svg.contains(">VAN<") && !svg.contains(">Jan<"));
    assert_eq!(svg.matches("<g stroke=").count(), 2);
    // One thread writes the same bytes.
    let one = dir.path().join("one");
    ok(&["availability", s(&config), "--db", s(&db), "--out", s(&one), "--by", "site", "--from", "2020-01-01", "--hours", "12", "--threads", "1"]);
    for file in ["availability.parquet", "availability_profiles.parquet", "availability.svg"] {
        assert_eq!(std::fs::read(out.join(file)).unwrap(), std::fs::read(one.join(file)).unwrap(), "{file}");
    }
}

#[test]
fn a_profile_that_cannot_be_run_is_counted_apart() {
    let dir = tempfile::tempdir().unwrap();
    // May: a profile that stops at 5 km, under a coverage policy that refuses to extend it.
    let mut rows = ROWS[..2].to_vec();
    rows.push(("may1", CALM[0], "KSC", "2020-05-01", "5"));
    let db = database(dir.path(), &rows);
    let short: String = jet_gust_csv(CALM[0]).lines().take(2 + 200).map(|l| format!("{l}\n")).collect();
    std::fs::write(db.join("may1.csv"), short).unwrap();
    let limit = format!(
        "flight_azimuth_deg = 72.0\n\n[vehicle.allowables]\nlimits = [{{ quantity = \"q_alpha\", unit = \"Pa*rad\", max_abs = {LIMIT:e} }}]\n"
    );
    let config = edited_default_config(
        dir.path(),
        "strict.toml",
        &[("flight_azimuth_deg = 72.0", &limit), ("coverage = { taper = { length_m = 2000.0 } }", "coverage = \"error\"")],
    );
    let out = dir.path().join("out");
    let result = windload(&["availability", s(&config), "--db", s(&db), "--out", s(&out)]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    // Written, then failed by run.max_failure_fraction = 0, as a run is.
    assert_eq!(result.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("1 of 3 profiles failed") && stderr.contains("id `may1`"), "{stderr}");
    let (_, groups) = read_parquet(&out.join("availability.parquet"));
    assert_eq!(str_column(&groups, "group"), ["Jan", "May", "all"]);
    assert_eq!(u64_column(&groups, "profiles_n"), [2, 0, 2]);
    assert_eq!(u64_column(&groups, "failed_n"), [0, 1, 1]);
    assert!(f64_column(&groups, "fraction_within")[1].unwrap().is_nan());
    assert_eq!((f64_column(&groups, "fraction_within_lower")[1], f64_column(&groups, "fraction_within_upper")[1]), (Some(0.0), Some(1.0)));
    let (_, profiles) = read_parquet(&out.join("availability_profiles.parquet"));
    assert_eq!(str_column(&profiles, "verdict"), ["within", "within", "failed"]);
    let failure = crate::common::opt_str_column(&profiles, "failure");
    assert!(failure[2].as_deref().unwrap().contains("invalid profile"), "{failure:?}");
    assert_eq!((failure[0].as_deref(), f64_column(&profiles, "min_margin")[2]), (None, None));
    // No point for May, only its note.
    let svg = std::fs::read_to_string(out.join("availability.svg")).unwrap();
    assert_eq!(svg.matches("<g stroke=").count(), 1);
    assert!(svg.contains(">n = 0<"));
}

#[test]
fn bad_input_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let mut rows = ROWS[..3].to_vec();
    rows.push(("undated", CALM[0], "KSC", "", ""));
    let db = database(dir.path(), &rows);
    let out = dir.path().join("out");
    let with = config(dir.path(), Some(LIMIT));
    let args = |extra: &[&'static str]| -> Vec<String> {
        let mut a: Vec<String> = ["availability", s(&with), "--db", s(&db), "--out", s(&out)].map(String::from).to_vec();
        a.extend(extra.iter().map(|e| e.to_string()));
        a
    };
    let refused = |extra: &[&'static str], fragments: &[&str]| {
        let a = args(extra);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        expect_refused(&a, &[&out], fragments);
    };
    // Nothing to judge against.
    let plain = dir.path().join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    let without = config(&plain, None);
    expect_refused(
        &["availability", s(&without), "--db", s(&db), "--out", s(&out)],
        &[&out],
        &["has no [vehicle.allowables]", "add moment_rows, moment_table or limits"],
    );
    refused(&["--months", "5"], &["has 4 profiles but not a profile with months = [5]", "widen the selection"]);
    refused(&["--by", "week"], &["--by week", "`month` or `site`"]);
    refused(&[], &["1 selected profiles have no month", "id `undated`", "--by site"]);
    refused(&["--from", "2021-01-01", "--to", "2020-01-01"], &["--from 2021-01-01 is after --to 2020-01-01"]);
    refused(&["--months", "13"], &["13"]);
    let nowhere = dir.path().join("nowhere");
    expect_refused(
        &["availability", s(&with), "--db", s(&nowhere), "--out", s(&out)],
        &[&out],
        &["--db", "is not a wind_db directory"],
    );
    // Grouped by site, the undated profile is judged with the rest.
    let summary = ok(&args(&["--by", "site"]).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(summary.lines().any(|l| l.starts_with("KSC") && l.contains(" 4 ")), "{summary}");
}

/// A jet plus gust blowing from `from_deg` (clockwise from north), as a
/// `altitude_m,speed_mps,direction_deg` profile.
fn jet_from(jet_mps: f64, from_deg: f64) -> String {
    let mut text = String::from("altitude_m,speed_mps,direction_deg\n");
    for line in jet_gust_csv(jet_mps).lines().skip(2) {
        text += &format!("{line},{from_deg}\n");
    }
    text
}

#[test]
fn a_two_plane_vehicle_is_judged_on_its_resultant_moment() {
    let dir = tempfile::tempdir().unwrap();
    // Calm jets (10 m/s) in January, strong ones (80 m/s) in July, each once along the flight
    // azimuth (72°, a headwind: the pitch plane) and once across it (162°: the yaw plane).
    // The planes are alike and uncoupled, so head and cross give the same resultant peak,
    // about 1.3e7 N·m calm and 6.9e7 N·m strong; the allowable lies between.
    let rows: [(&str, f64, f64, &str); 4] = [
        ("calm_head", 10.0, 72.0, "1"),
        ("calm_cross", 10.0, 162.0, "1"),
        ("strong_head", 80.0, 72.0, "7"),
        ("strong_cross", 80.0, 162.0, "7"),
    ];
    let db = dir.path().join("db");
    std::fs::create_dir_all(&db).unwrap();
    let mut index = String::from("id,file,source,site,date,hour,month\n");
    for (id, jet, from, month) in rows {
        std::fs::write(db.join(format!("{id}.csv")), jet_from(jet, from)).unwrap();
        index += &format!("{id},{id}.csv,made for the test,KSC,,12,{month}\n");
    }
    std::fs::write(db.join("index.csv"), index).unwrap();
    let allowables = "moment_rows = [{ station_m = 0.0, M_allow_Nm = 3e7 }, { station_m = 200.0, M_allow_Nm = 3e7 }]";
    let config = two_plane_config(dir.path(), allowables);
    let out = dir.path().join("out");
    ok(&["availability", s(&config), "--db", s(&db), "--out", s(&out)]);
    let (_, groups) = read_parquet(&out.join("availability.parquet"));
    assert_eq!(str_column(&groups, "group"), ["Jan", "Jul", "all"]);
    assert_eq!(u64_column(&groups, "within_n"), [2, 0, 2]);
    let (_, profiles) = read_parquet(&out.join("availability_profiles.parquet"));
    // The crosswind is held to the resultant, whose allowable it exceeds through the yaw
    // plane alone, as the headwind does through the pitch plane.
    assert_eq!(str_column(&profiles, "verdict"), ["within", "within", "exceeds", "exceeds"]);
    assert!(str_column(&profiles, "limiting_quantity").iter().all(|q| q == "bending_moment"));
    let margin = f64_column(&profiles, "min_margin");
    let relative = |a: Option<f64>, b: Option<f64>| ((a.unwrap() - b.unwrap()) / a.unwrap()).abs();
    assert!(relative(margin[0], margin[1]) < 1e-6 && relative(margin[2], margin[3]) < 1e-6, "{margin:?}");
}
