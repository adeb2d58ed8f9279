//! Bad input gets a clear error naming the file, line or key and the value, exit code 2,
//! and no output file. Each case edits a copy of the default vehicle.

use std::path::{Path, PathBuf};

use crate::common::{copy_default_vehicle, expect_refused, windload};

/// A copy of the default config and tables in a fresh folder, plus a covering wind.
struct Case {
    dir: tempfile::TempDir,
}

impl Case {
    /// The repository's layout: `configs/v.toml`, `configs/saturn_v_rigid/`, `wind_db/`.
    fn new() -> Case {
        let dir = tempfile::tempdir().unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        copy_default_vehicle(&dir.path().join("configs"), None);
        std::fs::create_dir(dir.path().join("wind_db")).unwrap();
        for entry in std::fs::read_dir(root.join("wind_db")).unwrap() {
            let entry = entry.unwrap();
            std::fs::copy(entry.path(), dir.path().join("wind_db").join(entry.file_name())).unwrap();
        }
        Case { dir }
    }

    /// A path inside the case's `configs/` folder.
    fn path(&self, rel: &str) -> PathBuf {
        self.dir.path().join("configs").join(rel)
    }

    /// Replace the first occurrence of `from` by `to` in a file of the case.
    fn edit(&self, rel: &str, from: &str, to: &str) -> &Case {
        let p = self.path(rel);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains(from), "{rel} has no `{from}`");
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        self
    }

    /// Run simulate; expect exit 2, no output, and every fragment in the message.
    fn expect_error(&self, fragments: &[&str]) {
        let out = self.path("out.parquet");
        expect_refused(
            &[
                "simulate",
                self.path("v.toml").to_str().unwrap(),
                "--wind",
                self.path("wind.csv").to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            &[&out],
            fragments,
        );
    }
}

#[test]
fn the_unedited_case_runs() {
    let case = Case::new();
    let out = case.path("out.parquet");
    let result = windload(&[
        "simulate",
        case.path("v.toml").to_str().unwrap(),
        "--wind",
        case.path("wind.csv").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    assert!(out.exists());
}

#[test]
fn unknown_key() {
    Case::new().edit("v.toml", "output_step_s = 0.01", "output_step_s = 0.01\nouput_step = 2").expect_error(&[
        "v.toml",
        "line 14",
        "unknown field `ouput_step`",
    ]);
}

#[test]
fn missing_key() {
    Case::new().edit("v.toml", "output_step_s = 0.01\n", "").expect_error(&["v.toml", "missing field `output_step_s`"]);
}

#[test]
fn unknown_model() {
    Case::new().edit("v.toml", "model = \"rigid_body\"", "model = \"flexible\"").expect_error(&["v.toml", "flexible"]);
}

#[test]
fn missing_table() {
    Case::new()
        .edit("v.toml", "saturn_v_rigid/stations.csv", "saturn_v_rigid/station.csv")
        .expect_error(&["vehicle.stations", "station.csv", "cannot read"]);
}

#[test]
fn unreadable_table() {
    let case = Case::new();
    std::fs::create_dir(case.path("saturn_v_rigid/dir.csv")).unwrap();
    case.edit("v.toml", "saturn_v_rigid/coefficients.csv", "saturn_v_rigid/dir.csv")
        .expect_error(&["vehicle.coefficients", "dir.csv", "cannot read"]);
}

#[test]
fn duplicated_time() {
    // Line 4 of coefficients.csv is t = 4 s; make it repeat t = 2 s.
    Case::new().edit("saturn_v_rigid/coefficients.csv", "\n4,15.9158", "\n2,15.9158").expect_error(&[
        "coefficients.csv",
        "line 4",
        "repeats",
    ]);
}

#[test]
fn decreasing_time() {
    Case::new().edit("saturn_v_rigid/coefficients.csv", "\n4,15.9158", "\n1,15.9158").expect_error(&[
        "coefficients.csv",
        "line 4",
        "decreases",
    ]);
}

#[test]
fn decreasing_time_in_a_station_table() {
    Case::new().edit("saturn_v_rigid/stations.csv", "\n2,5,", "\n-1,5,").expect_error(&[
        "stations.csv",
        "station 5 m",
        "decreases",
    ]);
}

#[test]
fn nan_value() {
    Case::new().edit("saturn_v_rigid/stations.csv", "0,15,2.12786,", "0,15,NaN,").expect_error(&[
        "stations.csv",
        "line 3",
        "M_gamma_Nm_per_rad",
        "NaN",
    ]);
}

#[test]
fn infinite_value() {
    Case::new().edit("saturn_v_rigid/coefficients.csv", ",11.7771,", ",inf,").expect_error(&[
        "coefficients.csv",
        "line 3",
        "K1",
        "not a finite number",
    ]);
}

#[test]
fn not_a_number() {
    Case::new().edit("saturn_v_rigid/coefficients.csv", ",11.7771,", ",11.7771x,").expect_error(&[
        "coefficients.csv",
        "line 3",
        "`11.7771x` is not a number",
    ]);
}

#[test]
fn unknown_column() {
    Case::new().edit("saturn_v_rigid/coefficients.csv", "t_s,altitude_m,", "t_s,altitud_m,").expect_error(&[
        "coefficients.csv",
        "altitud_m",
    ]);
}

#[test]
fn velocity_not_positive_in_the_window() {
    let case = Case::new();
    let p = case.path("saturn_v_rigid/coefficients.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    // Set V = 0 on the row at t = 20 s.
    let edited: Vec<String> = text
        .lines()
        .map(|l| {
            let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
            if f[0] == "20" {
                f[2] = "0".into();
            }
            f.join(",")
        })
        .collect();
    std::fs::write(&p, edited.join("\n")).unwrap();
    case.expect_error(&["velocity_mps is 0", "t = 20 s", "V must be positive"]);
}

#[test]
fn window_outside_the_tables() {
    Case::new().edit("v.toml", "end_s = 150.0", "end_s = 170.0").expect_error(&["170", "0-160 s"]);
}

#[test]
fn window_not_whole_steps() {
    Case::new().edit("v.toml", "end_s = 150.0", "end_s = 150.005").expect_error(&["150.005", "whole number"]);
}

#[test]
fn subinterval_off_the_grid() {
    Case::new()
        .edit("v.toml", "[analysis]", "[propagator]\nmethod = \"magnus4\"\nsubinterval_s = 0.505\n\n[analysis]")
        .expect_error(&["0.505", "output steps"]);
}

#[test]
fn wind_not_covering_the_flight() {
    // The config's coverage policy applies to a wind file too: make it refuse.
    let case = Case::new();
    case.edit("v.toml", "coverage = { taper = { length_m = 2000.0 } }", "coverage = \"error\"");
    std::fs::write(case.path("wind.csv"), "altitude_m,wind_mps\n0,0\n10000,30\n").unwrap();
    case.expect_error(&["wind.csv", "covers 0-10000 m", "above 10000 m", "t = 150 s"]);
}

#[test]
fn wind_with_bad_rows() {
    let case = Case::new();
    std::fs::write(case.path("wind.csv"), "altitude_m,wind_mps\n0,0\n5000,1\n4000,2\n").unwrap();
    case.expect_error(&["wind.csv", "line 4", "`altitude_m` decreases"]);
}
