//! Shared helpers for the integration tests: small models written as real config files.

use std::path::{Path, PathBuf};
use std::process::Command;

use windload::config::{ConfigSource, Setup};

/// A constant-coefficient state-space model with `C = I`, `D = 0`, written to `dir`
/// as a config plus tables, loaded as a [`Setup`]. `propagator` is the `[propagator]` body.
pub fn constant_model(dir: &Path, a: &[Vec<f64>], b: &[f64], window: (f64, f64, f64), propagator: &str) -> Setup {
    let n = a.len();
    let mut csv = String::from("t_s,matrix,row,col,value\n");
    for t in [0.0, 1000.0] {
        for i in 0..n {
            for (j, aij) in a[i].iter().enumerate() {
                csv += &format!("{t},A,{i},{j},{aij}\n");
            }
            csv += &format!("{t},B,{i},0,{}\n", b[i]);
            csv += &format!("{t},C,{i},{i},1\n");
        }
    }
    std::fs::write(dir.join("matrices.csv"), csv).unwrap();
    // Altitude 100 m/s · t, so a wind linear in altitude is a ramp in time.
    std::fs::write(dir.join("trajectory.csv"), "t_s,altitude_m\n0,0\n1000,100000\n").unwrap();
    let states: Vec<String> = (0..n).map(|i| format!("{{ name = \"z{i}\", unit = \"-\" }}")).collect();
    let outputs: Vec<String> = (0..n).map(|i| format!("{{ quantity = \"z{i}\", unit = \"-\" }}")).collect();
    let toml = format!(
        "[vehicle]\nmodel = \"state_space\"\nmatrices = \"matrices.csv\"\ntrajectory = \"trajectory.csv\"\n\
         flight_azimuth_deg = 0.0\nstates = [{}]\ninputs = [\"pitch\"]\noutputs = [{}]\n\n\
         [analysis]\nstart_s = {}\nend_s = {}\noutput_step_s = {}\n\n[propagator]\n{propagator}\n",
        states.join(", "),
        outputs.join(", "),
        window.0,
        window.1,
        window.2
    );
    let path = dir.join("model.toml");
    std::fs::write(&path, toml).unwrap();
    Setup::load(ConfigSource::File(path)).unwrap()
}

/// A 24-state model's matrix table of at least `rows` rows, as CSV text: all of A (24×24),
/// B (24×4), C (16×24) and D (16×4) at each of as many times, 0.01 s apart, as it takes
/// (1,120 rows a time), values spread over five decades. Read with [`large_model`].
pub fn large_matrix_table(rows: usize) -> String {
    let (n, m, p) = LARGE_MODEL;
    let per_time = n * n + n * m + p * n + p * m;
    let mut text = String::with_capacity(rows * 40);
    text += "t_s,matrix,row,col,value\n";
    for k in 0..rows.div_ceil(per_time) {
        let t = 0.01 * k as f64;
        for (name, r, c) in [("A", n, n), ("B", n, m), ("C", p, n), ("D", p, m)] {
            for i in 0..r {
                for j in 0..c {
                    let v = ((i * 31 + j * 17 + k) as f64 * 0.618).sin() * 10f64.powi((i % 5) as i32);
                    text += &format!("{t},{name},{i},{j},{v}\n");
                }
            }
        }
    }
    text
}

/// States, inputs and outputs of [`large_matrix_table`]'s model.
pub const LARGE_MODEL: (usize, usize, usize) = (24, 4, 16);

/// The model of a [`large_matrix_table`], flying a short trajectory.
pub fn large_model(matrices: &windload::table::read::Table) -> windload::Result<windload::vehicle::LtvModel> {
    use windload::vehicle::{OutputSpec, Signal};
    let (n, m, p) = LARGE_MODEL;
    let trajectory =
        windload::table::read::Table::parse_csv(Path::new("trajectory.csv"), "t_s,altitude_m\n0,0\n100,50000\n")?;
    let signals = |k: usize| (0..k).map(|i| Signal { name: format!("s{i}"), unit: "-".into() }).collect::<Vec<_>>();
    let outputs =
        signals(p).into_iter().map(|s| OutputSpec { quantity: s.name, unit: s.unit, station_m: None }).collect();
    windload::vehicle::TabulatedStateSpace::model(
        matrices,
        &trajectory,
        signals(n),
        vec![windload::vehicle::Plane::Pitch; m],
        outputs,
        0.0,
    )
}

/// Largest absolute difference relative to the largest |exact| value.
pub fn relative_error(values: &[f64], exact: &[f64]) -> f64 {
    let scale = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    values.iter().zip(exact).fold(0.0f64, |m, (v, e)| m.max((v - e).abs())) / scale
}

/// The repository's default config.
pub fn default_config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/saturn_v_rigid.toml")
}

/// A copy of the default vehicle in `dir`, for a test to edit: its config as `dir/v.toml`
/// (returned), its tables in `dir/saturn_v_rigid/`, and the jet-plus-gust wind as
/// `dir/wind.csv`. The config's `wind_db = "../wind_db"` is pointed at `wind_db`, or kept
/// (for a copy the caller puts beside `dir`).
pub fn copy_default_vehicle(dir: &Path, wind_db: Option<&Path>) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::create_dir_all(dir.join("saturn_v_rigid")).unwrap();
    for f in ["coefficients.csv", "stations.csv"] {
        std::fs::copy(root.join("configs/saturn_v_rigid").join(f), dir.join("saturn_v_rigid").join(f)).unwrap();
    }
    let mut config = std::fs::read_to_string(default_config()).unwrap();
    if let Some(db) = wind_db {
        assert!(config.contains("\"../wind_db\""), "the default config's wind_db changed");
        config = config.replace("\"../wind_db\"", &format!("\"{}\"", db.display()));
    }
    let path = dir.join("v.toml");
    std::fs::write(&path, config).unwrap();
    std::fs::write(dir.join("wind.csv"), jet_gust_csv(75.0)).unwrap();
    path
}

/// A jet (peak `jet_mps` at 12 km) plus a 9 m/s 1-cosine gust of 300 m at the jet peak,
/// as a CSV profile `altitude_m,wind_mps` every 25 m from 0 to 70 km.
pub fn jet_gust_csv(jet_mps: f64) -> String {
    let mut s = String::from("# jet plus 1-cosine gust\naltitude_m,wind_mps\n");
    for i in 0..=2800 {
        let h = i as f64 * 25.0;
        let jet = jet_mps * (-((h - 12_000.0) / 3_500.0).powi(2)).exp();
        let gust = if (11_850.0..=12_150.0).contains(&h) {
            4.5 * (1.0 - (2.0 * std::f64::consts::PI * (h - 11_850.0) / 300.0).cos())
        } else {
            0.0
        };
        s += &format!("{h},{}\n", jet + gust);
    }
    s
}

/// Scale the `M_gamma` column of station `station` (as the table spells it, e.g. `"60"`) in
/// the copy of the default vehicle at `vehicle` ([`copy_default_vehicle`]) by `factor`.
pub fn scale_station_m_gamma(vehicle: &Path, station: &str, factor: f64) {
    let stations = vehicle.join("saturn_v_rigid/stations.csv");
    let table = std::fs::read_to_string(&stations).unwrap();
    let mut edited = 0;
    let lines: Vec<String> = table
        .lines()
        .map(|l| {
            let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
            if f.get(1).map(String::as_str) == Some(station) {
                f[2] = format!("{}", f[2].parse::<f64>().unwrap() * factor);
                edited += 1;
            }
            f.join(",")
        })
        .collect();
    assert!(edited > 0, "the station table has station {station}");
    std::fs::write(&stations, lines.join("\n") + "\n").unwrap();
}

/// Run the `windload` binary.
pub fn windload(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_windload")).args(args).output().expect("the binary runs")
}

/// A path as the `&str` an argument list takes.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Run the binary and expect success; its stdout.
pub fn run_ok(args: &[&str]) -> String {
    let out = windload(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// The default config written to `dir/name` with its tables and wind_db pointing back at
/// the repository's, after replacing each `(from, to)` (each `from` must occur).
pub fn edited_default_config(dir: &Path, name: &str, edits: &[(&str, &str)]) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut text = std::fs::read_to_string(default_config())
        .unwrap()
        .replace("\"saturn_v_rigid/", &format!("\"{}/", root.join("configs/saturn_v_rigid").display()))
        .replace("\"../wind_db\"", &format!("\"{}\"", root.join("wind_db").display()));
    for (from, to) in edits {
        assert!(text.contains(from), "the default config has no `{from}`");
        text = text.replacen(from, to, 1);
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Run the binary with `args` and expect bad input: exit code 2, a one-line message with
/// every fragment (argument errors add a usage paragraph after it), and neither `outputs`
/// nor temporary files beside them written.
pub fn expect_refused(args: &[&str], outputs: &[&Path], fragments: &[&str]) {
    let result = windload(args);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "exit code of {args:?}; stderr: {stderr}");
    let message = stderr.split("\n\n").next().unwrap().trim();
    assert_eq!(message.lines().count(), 1, "a one-line message: {stderr}");
    for f in fragments {
        assert!(message.contains(f), "`{f}` missing from: {stderr}");
    }
    for out in outputs {
        assert!(!out.exists(), "{} was written", out.display());
        let leftovers: Vec<_> = std::fs::read_dir(out.parent().unwrap())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
            .collect();
        assert!(leftovers.is_empty(), "temporary files left behind");
    }
}

/// The default vehicle with a `[propagator]` table of `propagator`, written as a config in `dir`
/// whose tables point back at the repository's.
pub fn reference_vehicle(dir: &Path, propagator: &str) -> Setup {
    let path = edited_default_config(dir, "vehicle.toml", &[("[analysis]", &format!("[propagator]\n{propagator}\n\n[analysis]"))]);
    Setup::load(ConfigSource::File(path)).unwrap()
}

/// The jet-plus-gust profile as the model sees it.
pub fn jet_gust_wind(setup: &Setup, jet_mps: f64) -> windload::propagate::PlaneWind {
    let profile =
        windload::wind::Profile::parse_in_plane_csv(Path::new("jet_gust.csv"), &jet_gust_csv(jet_mps), windload::wind::SpeedLimit::default()).unwrap();
    windload::wind::plane_wind(&setup.model, &setup.grid, &profile, windload::wind::Coverage::Error, windload::wind::SpeedLimit::default()).unwrap()
}

/// Read a Parquet file back: its Arrow schema and all rows as one batch.
pub fn read_parquet(path: &Path) -> (arrow_schema::SchemaRef, arrow_array::RecordBatch) {
    let file = std::fs::File::open(path).unwrap();
    let builder = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
    let schema = builder.schema().clone();
    let batches: Vec<_> = builder.build().unwrap().map(|b| b.unwrap()).collect();
    (schema.clone(), arrow_select_concat(&schema, &batches))
}

fn arrow_select_concat(schema: &arrow_schema::SchemaRef, batches: &[arrow_array::RecordBatch]) -> arrow_array::RecordBatch {
    use arrow_array::{Array, Float32Array, Float64Array, StringArray, UInt64Array};
    use std::sync::Arc;
    let columns = (0..schema.fields().len())
        .map(|c| -> arrow_array::ArrayRef {
            let parts: Vec<&dyn Array> = batches.iter().map(|b| b.column(c).as_ref()).collect();
            match schema.field(c).data_type() {
                arrow_schema::DataType::Float64 => Arc::new(Float64Array::from_iter(
                    parts.iter().flat_map(|a| a.as_any().downcast_ref::<Float64Array>().unwrap().iter()),
                )),
                arrow_schema::DataType::Float32 => Arc::new(Float32Array::from_iter(
                    parts.iter().flat_map(|a| a.as_any().downcast_ref::<Float32Array>().unwrap().iter()),
                )),
                arrow_schema::DataType::UInt64 => Arc::new(UInt64Array::from_iter(
                    parts.iter().flat_map(|a| a.as_any().downcast_ref::<UInt64Array>().unwrap().iter()),
                )),
                arrow_schema::DataType::Utf8 => Arc::new(StringArray::from_iter(
                    parts.iter().flat_map(|a| a.as_any().downcast_ref::<StringArray>().unwrap().iter()),
                )),
                other => panic!("unexpected column type {other}"),
            }
        })
        .collect();
    arrow_array::RecordBatch::try_new(schema.clone(), columns).unwrap()
}

/// A Float64 column by name.
pub fn f64_column(batch: &arrow_array::RecordBatch, name: &str) -> Vec<Option<f64>> {
    batch
        .column_by_name(name)
        .unwrap()
        .as_any()
        .downcast_ref::<arrow_array::Float64Array>()
        .unwrap()
        .iter()
        .collect()
}

/// A UInt64 column by name.
pub fn u64_column(batch: &arrow_array::RecordBatch, name: &str) -> Vec<u64> {
    batch
        .column_by_name(name)
        .unwrap()
        .as_any()
        .downcast_ref::<arrow_array::UInt64Array>()
        .unwrap()
        .values()
        .to_vec()
}

/// A Utf8 column without nulls, by name.
pub fn str_column(batch: &arrow_array::RecordBatch, name: &str) -> Vec<String> {
    opt_str_column(batch, name).into_iter().map(|s| s.expect("no nulls in this column")).collect()
}

/// A nullable Utf8 column by name.
pub fn opt_str_column(batch: &arrow_array::RecordBatch, name: &str) -> Vec<Option<String>> {
    batch
        .column_by_name(name)
        .unwrap()
        .as_any()
        .downcast_ref::<arrow_array::StringArray>()
        .unwrap()
        .iter()
        .map(|s| s.map(str::to_string))
        .collect()
}

/// The two-plane vehicle's config with `allowables` as its `[vehicle.allowables]` body,
/// written as `dir/two_plane.toml` with its tables pointing back at the repository's.
pub fn two_plane_config(dir: &Path, allowables: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("configs/flex_two_plane.toml"))
        .unwrap()
        .replace("\"flex_two_plane/", &format!("\"{}/", root.join("configs/flex_two_plane").display()))
        .replace("\"../wind_db\"", &format!("\"{}\"", root.join("wind_db").display()))
        .replacen("\n[analysis]", &format!("\n[vehicle.allowables]\n{allowables}\n\n[analysis]"), 1);
    let path = dir.join("two_plane.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Point `config` (written by [`edited_default_config`] into `dir`) at copies of the
/// default vehicle's tables in `dir/tables`, for a test that edits a table; the path of
/// the copied `stations.csv`.
pub fn with_copied_tables(dir: &Path, config: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/saturn_v_rigid");
    let tables = dir.join("tables");
    std::fs::create_dir_all(&tables).unwrap();
    for name in ["coefficients.csv", "stations.csv"] {
        std::fs::copy(root.join(name), tables.join(name)).unwrap();
    }
    let text = std::fs::read_to_string(config).unwrap().replace(&format!("{}/", root.display()), "tables/");
    std::fs::write(config, text).unwrap();
    tables.join("stations.csv")
}
