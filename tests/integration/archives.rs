//! Measured winds as the archives serve them, end to end through `windload winds import`:
//! an IGRA 2 station file (plain and zipped, selected by date and hour), the University of
//! Wyoming's current CSV (speeds in m/s or knots, told by the header) beside `TEXT:LIST`,
//! a directory of them with one summary line per file, and a `measured` source that
//! selects by site, months and dates; and what cannot be read refused with nothing
//! written. The extracts are written here from the published formats; winds are checked
//! against values worked by hand.

use std::io::Write as _;
use std::path::Path;

use crate::common::{expect_refused, run_ok, s};
use windload::wind::{Components, Ensemble, WindDb, WindsConfig};

/// An IGRA 2 extract of station USM00072210 in the archive's fixed columns: five
/// soundings, of which 1996-02-01 is at 06Z and 1996-02-02 has one level with wind.
pub(crate) const IGRA: &str = "\
#USM00072210 1995 12 15 00 0005    4 ncdc-gts ncdc-gts  275392  -822903
21 -9999 101600B   10B  242B-9999 -9999   200    31
10 -9999 100000   148   242B-9999 -9999   210    72
20 -9999  92500 -9999   242B-9999 -9999   230    95
10 -9999  85000  1497   242B-9999 -9999   250   154
#USM00072210 1996 01 10 12 1205    3 ncdc-gts ncdc-gts  275392  -822903
21 -9999 101500B   10B  242B-9999 -9999 -9999 -9999
10 -9999 100000   140   242B-9999 -9999    90    50
10 -9999  85000  1490   242B-9999 -9999    95    88
#USM00072210 1996 02 01 06 0605    2 ncdc-gts ncdc-gts  275392  -822903
10 -9999 100000   150   242B-9999 -9999   300    60
10 -9999  85000  1510   242B-9999 -9999   310    90
#USM00072210 1996 02 02 00 0005    2 ncdc-gts ncdc-gts  275392  -822903
10 -9999 100000   150   242B-9999 -9999 -8888 -8888
10 -9999  85000  1510   242B-9999 -9999   310    90
#USM00072210 1996 07 04 00 0005    2 ncdc-gts ncdc-gts  275392  -822903
10 -9999 100000   120   242B-9999 -9999    90    20
10 -9999  85000  1530   242B-9999 -9999   100    41
";

/// A current-service CSV sounding with its speed column named `speed_header`.
pub(crate) fn csv_sounding(speed_header: &str) -> String {
    format!(
        "time,longitude,latitude,pressure_hPa,geopotential height_m,temperature_C,dew point temperature_C,\
         ice point temperature_C,relative humidity_%,humidity wrt ice_%,mixing ratio_g/kg,wind direction_degree,{speed_header}\n\
         2024-01-15 00:00:00,-82.4,27.7,1016.0,10,21.4,18.0,,80,,13.0,,\n\
         2024-01-15 00:00:00,-82.4,27.7,1000.0,146,19.8,17.1,,84,,12.4,300,12.5\n\
         2024-01-15 00:00:00,-82.4,27.7,850.0,1497,15.1,10.0,,71,,9.1,45,20\n"
    )
}



/// The east and north components of profile `id` at its altitudes.
fn east_north(db: &WindDb, id: &str) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let p = db.get(id, windload::wind::SpeedLimit::default()).unwrap();
    let Components::Horizontal { east_mps, north_mps } = p.components else { panic!("{id}: horizontal expected") };
    (p.altitude_m, east_mps, north_mps)
}

fn assert_close(got: &[f64], expect: &[f64], what: &str) {
    assert_eq!(got.len(), expect.len(), "{what}: {got:?}");
    for (g, e) in got.iter().zip(expect) {
        assert!((g - e).abs() < 1e-9, "{what}: {got:?} against {expect:?}");
    }
}

#[test]
fn an_igra_station_file_zipped_is_imported_by_date_and_hour_with_hand_computed_winds() {
    let dir = tempfile::tempdir().unwrap();
    let zipped = dir.path().join("USM00072210-data.txt.zip");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&zipped).unwrap());
    zip.start_file("USM00072210-data.txt", zip::write::SimpleFileOptions::default()).unwrap();
    zip.write_all(IGRA.as_bytes()).unwrap();
    zip.finish().unwrap();
    let db = dir.path().join("db");
    let args = ["winds", "import", s(&zipped), "--db", s(&db), "--from", "1995-12-01", "--to", "1996-12-31", "--hours", "00,12"];
    let out = run_ok(&args);
    assert!(
        out.contains("USM00072210-data.txt in ")
            && out.contains("IGRA 2 station file: 5 soundings, 4 selected, 3 added as profiles (1 levels skipped without wind, 1 without height), 1 skipped"),
        "{out}"
    );
    assert!(out.contains("skipped USM00072210 1996-02-02 00Z (line 13): 1 of its 2 levels have height and wind"), "{out}");
    let opened = WindDb::open(&db).unwrap();
    assert_eq!(opened.ids(), ["USM00072210_1995-12-15_00z", "USM00072210_1996-01-10_12z", "USM00072210_1996-07-04_00z"]);
    let e = opened.entry("USM00072210_1995-12-15_00z").unwrap();
    assert_eq!((e.site.as_str(), e.date.as_str(), e.hour, e.month), ("USM00072210", "1995-12-15", Some(0), Some(12)));
    assert_eq!(e.notes, "3 of 4 levels used, 0 skipped without wind, 1 without height");
    assert_eq!(e.file, Path::new("USM00072210/USM00072210_1995-12-15_00z.csv"));
    // By hand, u = −S sin(dir), v = −S cos(dir), S = WSPD / 10:
    // 10 m, 3.1 m/s from 200°: u = 3.1 × 0.3420201433256687, v = 3.1 × 0.9396926207859084;
    // 148 m, 7.2 m/s from 210°: u = 7.2 × 0.5, v = 7.2 × 0.8660254037844386;
    // 1497 m, 15.4 m/s from 250°: u = 15.4 × 0.9396926207859084, v = 15.4 × 0.3420201433256687.
    let (h, u, v) = east_north(&opened, "USM00072210_1995-12-15_00z");
    assert_eq!(h, [10.0, 148.0, 1497.0]);
    assert_close(&u, &[1.060262444309573, 3.6, 14.471266360102991], "u");
    assert_close(&v, &[2.913047124436316, 6.235382907247958, 5.267110207215295], "v");
    // The same file again: every id is taken, nothing is added.
    let index = std::fs::read_to_string(db.join("index.csv")).unwrap();
    expect_refused(&args, &[], &["id `USM00072210_1995-12-15_00z` is already in the index"]);
    assert_eq!(std::fs::read_to_string(db.join("index.csv")).unwrap(), index);
}

#[test]
fn a_measured_source_selects_exactly_the_months_asked_for() {
    let dir = tempfile::tempdir().unwrap();
    let station = dir.path().join("USM00072210-data.txt");
    std::fs::write(&station, IGRA).unwrap();
    let db = dir.path().join("db");
    run_ok(&["winds", "import", s(&station), "--db", s(&db)]);
    // Another site's winter profile, which a `site` selection leaves out.
    std::fs::write(dir.path().join("other.csv"), csv_sounding("wind speed_m/s").replace("2024-01-15", "1996-01-20")).unwrap();
    run_ok(&["winds", "import", s(&dir.path().join("other.csv")), "--db", s(&db), "--site", "elsewhere"]);
    let ensemble = |selection: &str| {
        let toml = format!("[winds]\nseed = 1\n[[winds.sources]]\nkind = \"measured\"\nwind_db = \"db\"\n{selection}\n");
        let raw = WindsConfig::from_toml(Path::new("w.toml"), &toml).unwrap();
        Ensemble::validate(&raw, dir.path(), None, 72.0)
    };
    let members = |selection: &str| -> Vec<String> {
        let e = ensemble(selection).unwrap();
        (0..e.len()).map(|i| e.member(i).unwrap().profile.source).collect()
    };
    let winter = members("months = [12, 1, 2]");
    assert_eq!(winter.len(), 4, "{winter:?}");
    for (m, id) in winter.iter().zip(["_1995-12-15_00z", "_1996-01-10_12z", "_1996-02-01_06z", "id other "]) {
        assert!(m.contains(id), "{m} is not {id}");
    }
    let at_site = members("site = \"USM00072210\"\nmonths = [12, 1, 2]\nfrom = \"1996-01-01\"");
    assert_eq!(at_site.len(), 2, "{at_site:?}");
    assert!(at_site[0].contains("USM00072210_1996-01-10_12z") && at_site[1].contains("USM00072210_1996-02-01_06z"));
    assert_eq!(members("months = [7]\nto = \"1996-07-04\"").len(), 1);
    let noon = members("months = [12, 1, 2]\nhours = [12]");
    assert!(noon.len() == 1 && noon[0].contains("USM00072210_1996-01-10_12z"), "{noon:?}");
    let e = ensemble("hours = [24]").unwrap_err().to_string();
    assert!(e.contains("winds.sources[0].hours = [24]: list nominal hours from 0 to 23"), "{e}");
    let e = ensemble("months = [6]").unwrap_err().to_string();
    assert!(e.contains("winds.sources[0]: no profile of wind_db") && e.contains("months = [6]"), "{e}");
    let e = ensemble("months = [0, 13]").unwrap_err().to_string();
    assert!(e.contains("winds.sources[0].months = [0, 13]"), "{e}");
    let e = ensemble("from = \"1996-02-30\"").unwrap_err().to_string();
    assert!(e.contains("winds.sources[0].from = \"1996-02-30\" is not a date"), "{e}");
}

#[test]
fn a_directory_of_wyoming_soundings_gives_one_line_per_file_with_units_from_the_header() {
    let dir = tempfile::tempdir().unwrap();
    let soundings = dir.path().join("soundings");
    std::fs::create_dir(&soundings).unwrap();
    std::fs::write(soundings.join("a_mps.csv"), csv_sounding("wind speed_m/s")).unwrap();
    std::fs::write(soundings.join("b_knots.csv"), csv_sounding("wind speed_knot")).unwrap();
    std::fs::write(soundings.join("c_text_list.txt"), crate::hostile::SOUNDING).unwrap();
    let db = dir.path().join("db");
    let out = run_ok(&["winds", "import", s(&soundings), "--db", s(&db), "--site", "72210"]);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 4, "{out}");
    assert!(lines[0].contains("a_mps.csv: University of Wyoming CSV sounding: 3 rows read, 2 used, 1 skipped without wind"), "{out}");
    assert!(lines[1].contains("b_knots.csv: University of Wyoming CSV sounding") && lines[1].ends_with("added as id b_knots"), "{out}");
    assert!(lines[2].contains("c_text_list.txt: University of Wyoming TEXT:LIST sounding"), "{out}");
    assert!(lines[3].starts_with("added 3 profiles from 3 files"), "{out}");
    let opened = WindDb::open(&db).unwrap();
    let e = opened.entry("a_mps").unwrap();
    assert_eq!((e.date.as_str(), e.hour, e.month, e.site.as_str()), ("2024-01-15", Some(0), Some(1), "72210"));
    // By hand: 12.5 m/s from 300°: u = 12.5 × 0.8660254037844387, v = −12.5 × 0.5;
    // 20 m/s from 45°: u = v = −20/√2.
    let (h, u, v) = east_north(&opened, "a_mps");
    assert_eq!(h, [146.0, 1497.0]);
    assert_close(&u, &[10.825317547305483, -14.142135623730951], "u in m/s");
    assert_close(&v, &[-6.250000000000002, -14.142135623730951], "v in m/s");
    // The same numbers in knots: 20 knots = 20 × 1852/3600 m/s.
    let (_, u, v) = east_north(&opened, "b_knots");
    assert_close(&u, &[10.825317547305483 * 1852.0 / 3600.0, -7.275343104208256], "u in knots");
    assert_close(&v, &[-6.250000000000002 * 1852.0 / 3600.0, -7.275343104208257], "v in knots");
}

#[test]
fn unknown_units_broken_archives_and_misplaced_arguments_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("s.csv");
    std::fs::write(&file, csv_sounding("wind speed_km/h")).unwrap();
    let db = dir.path().join("db");
    expect_refused(
        &["winds", "import", s(&file), "--db", s(&db)],
        &[&db],
        &["s.csv", "column `wind speed_km/h`", "the unit `km/h` cannot be told"],
    );
    std::fs::write(&file, csv_sounding("wind speed_m/s")).unwrap();
    expect_refused(&["winds", "import", s(&file), "--db", s(&db), "--hours", "00"], &[&db], &["--hours", "holds none"]);
    let station = dir.path().join("station.txt");
    std::fs::write(&station, IGRA).unwrap();
    expect_refused(&["winds", "import", s(&station), "--db", s(&db), "--id", "x"], &[&db], &["leave out --id"]);
    expect_refused(&["winds", "import", s(&station), "--db", s(&db), "--from", "1996-1-1"], &[&db], &["--from", "YYYY-MM-DD"]);
    // A directory with one good file and a station file cut off: nothing is written.
    let soundings = dir.path().join("soundings");
    std::fs::create_dir(&soundings).unwrap();
    std::fs::write(soundings.join("a.csv"), csv_sounding("wind speed_m/s")).unwrap();
    let cut = &IGRA[..IGRA.len() - 60];
    std::fs::write(soundings.join("b-data.txt"), cut).unwrap();
    expect_refused(
        &["winds", "import", s(&soundings), "--db", s(&db)],
        &[&db],
        &["b-data.txt, line 16: the header announces 2 levels, but only 1 level lines follow"],
    );
    let broken = dir.path().join("broken.zip");
    std::fs::write(&broken, b"PK\x03\x04 not really an archive").unwrap();
    expect_refused(&["winds", "import", s(&broken), "--db", s(&db)], &[&db], &["broken.zip", "not a readable zip archive"]);
}
