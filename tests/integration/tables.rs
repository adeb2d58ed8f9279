//! State-space tables of any size and shape: sparse matrix tables, Parquet tables, the
//! trajectory's informational columns, and a large table read in linear time.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use arrow_array::{ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray, UInt32Array};
use crate::common::{large_matrix_table, large_model};
use windload::config::{ConfigSource, Setup};
use windload::table::read::Table;
use windload::vehicle::LtvModel;

/// One row of a matrix table: time, matrix, row, column, value.
type Entry = (f64, &'static str, usize, usize, f64);

/// A 4-state, 2-input, 3-output model at 41 times, 0-200 s: two coupled modes whose
/// couplings, wind inputs and feed-through are zero over parts of the flight. Every entry
/// at every time, zeros included.
fn dense_rows() -> Vec<Entry> {
    let mut rows = Vec::new();
    for k in 0..=40 {
        let t = 5.0 * k as f64;
        // Zero outside [from, to], a smooth irrational-valued bump inside.
        let on = |from: f64, to: f64, scale: f64| {
            if (from..=to).contains(&t) { scale * (1.0 + (0.37 * t).sin() / 3.0) } else { 0.0 }
        };
        let (w1, w2) = (2.0 + 0.01 * t, 5.0 - 0.004 * t);
        let a = [
            [0.0, 1.0, 0.0, 0.0],
            [-w1 * w1, -0.04 * w1, on(50.0, 100.0, 0.7), 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [on(80.0, 150.0, -0.3), 0.0, -w2 * w2, -0.06 * w2],
        ];
        let b = [[0.0, 0.0], [on(0.0, 160.0, 0.02), on(100.0, 200.0, 0.01)], [0.0, 0.0], [0.0, on(20.0, 60.0, 0.03)]];
        let c = [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, on(10.0, 190.0, 2.5e5), 0.0], [3.0e4 / (1.0 + t), 0.0, 1.0e4, 0.0]];
        let d = [[0.0, 0.0], [0.0, 0.0], [on(30.0, 70.0, 12.0), 0.0]];
        for (name, matrix) in [("A", a.as_flattened().chunks(4)), ("C", c.as_flattened().chunks(4))] {
            for (i, row) in matrix.enumerate() {
                rows.extend(row.iter().enumerate().map(|(j, &v)| (t, name, i, j, v)));
            }
        }
        for (name, matrix) in [("B", b.as_flattened().chunks(2)), ("D", d.as_flattened().chunks(2))] {
            for (i, row) in matrix.enumerate() {
                rows.extend(row.iter().enumerate().map(|(j, &v)| (t, name, i, j, v)));
            }
        }
    }
    rows
}

/// The same model with the zeros left out, and each time's rows in reverse order.
fn sparse_rows() -> Vec<Entry> {
    let mut rows: Vec<Entry> = dense_rows().into_iter().filter(|e| e.4 != 0.0).collect();
    for time in rows.chunk_by_mut(|a, b| a.0 == b.0) {
        time.reverse();
    }
    rows
}

fn csv(rows: &[Entry]) -> String {
    let mut text = String::from("# t_s,matrix,row,col,value\nt_s,matrix,row,col,value\n");
    for (t, m, r, c, v) in rows {
        text += &format!("{t},{m},{r},{c},{v}\n");
    }
    text
}

/// `columns` as a Parquet file at `path`, in row groups of 100 rows.
fn write_parquet(path: &Path, columns: Vec<(&str, ArrayRef)>) {
    let batch = RecordBatch::try_from_iter(columns).unwrap();
    let props = parquet::file::properties::WriterProperties::builder().set_max_row_group_row_count(Some(100)).build();
    let file = std::fs::File::create(path).unwrap();
    let mut writer = parquet::arrow::ArrowWriter::try_new(file, batch.schema(), Some(props)).unwrap();
    writer.write(&batch).unwrap();
    writer.close().unwrap();
}

/// The matrix table as Parquet: `row` as Int64, `col` as UInt32.
fn matrices_parquet(path: &Path, rows: &[Entry]) {
    write_parquet(
        path,
        vec![
            ("t_s", Arc::new(Float64Array::from_iter_values(rows.iter().map(|e| e.0))) as ArrayRef),
            ("matrix", Arc::new(StringArray::from_iter_values(rows.iter().map(|e| e.1)))),
            ("row", Arc::new(Int64Array::from_iter_values(rows.iter().map(|e| e.2 as i64)))),
            ("col", Arc::new(UInt32Array::from_iter_values(rows.iter().map(|e| e.3 as u32)))),
            ("value", Arc::new(Float64Array::from_iter_values(rows.iter().map(|e| e.4)))),
        ],
    );
}

const TRAJECTORY_CSV: &str = "t_s,altitude_m\n0,0\n60,9000.5\n120,31000.25\n200,70000\n";

/// A config for the 4-state model reading `matrices` and `trajectory` in `dir`.
fn setup(dir: &Path, matrices: &str, trajectory: &str) -> windload::Result<Setup> {
    let toml = format!(
        "[vehicle]\nmodel = \"state_space\"\nmatrices = \"{matrices}\"\ntrajectory = \"{trajectory}\"\n\
         flight_azimuth_deg = 30.0\n\
         states = [{{ name = \"q1\", unit = \"m\" }}, {{ name = \"q1_dot\", unit = \"m/s\" }}, \
         {{ name = \"q2\", unit = \"m\" }}, {{ name = \"q2_dot\", unit = \"m/s\" }}]\n\
         inputs = [\"pitch\", \"yaw\"]\n\
         outputs = [{{ quantity = \"q1\", unit = \"m\" }}, \
         {{ quantity = \"bending_moment\", unit = \"N*m\", station_m = 40.0 }}, \
         {{ quantity = \"bending_moment\", unit = \"N*m\", station_m = 60.0 }}]\n\n\
         [analysis]\nstart_s = 0.0\nend_s = 200.0\noutput_step_s = 0.05\n\n[propagator]\nmethod = \"magnus4\"\nsubinterval_s = 0.5\n"
    );
    let path = dir.join("model.toml");
    std::fs::write(&path, toml).unwrap();
    Setup::load(ConfigSource::File(path))
}

fn bits(values: impl IntoIterator<Item = f64>) -> Vec<u64> {
    values.into_iter().map(f64::to_bits).collect()
}

/// The matrices at `t`, every entry's bits.
fn matrix_bits(model: &LtvModel, t: f64) -> Vec<u64> {
    let m = model.eval(t);
    bits([m.a.as_slice(), m.b.as_slice(), m.c.as_slice(), m.d.as_slice(), m.offset.as_slice()].concat())
}

/// The outputs of `setup` for a deterministic two-plane wind, every value's bits.
fn response_bits(setup: &Setup) -> Vec<u64> {
    let prop = setup.propagator(setup.method).unwrap();
    let w: Vec<f64> = (0..prop.times() * prop.m).map(|i| 10.0 * (i as f64 * 0.013).sin() + (i % 7) as f64).collect();
    let mut out = vec![0.0; prop.times() * prop.p];
    prop.run(&w, &mut out);
    bits(out)
}

/// Two setups hold the same model: every matrix at many times (the table's, between them
/// and off the grid), the altitude, the knots and the window, and the propagated outputs.
fn assert_same_model(a: &Setup, b: &Setup) {
    let (ma, mb) = (&a.model, &b.model);
    assert_eq!(bits(ma.knots.iter().copied()), bits(mb.knots.iter().copied()));
    assert_eq!(ma.time_range, mb.time_range);
    for k in 0..=4000 {
        let t = k as f64 * 0.05 + if k % 3 == 0 { 0.0 } else { 0.0123 };
        assert_eq!(matrix_bits(ma, t), matrix_bits(mb, t), "matrices at t = {t} s");
        assert_eq!(ma.altitude_at(t).to_bits(), mb.altitude_at(t).to_bits(), "altitude at t = {t} s");
    }
    let response = response_bits(a);
    assert!(response.iter().any(|&v| f64::from_bits(v) != 0.0));
    assert_eq!(response, response_bits(b), "propagated outputs");
}

#[test]
fn a_sparse_table_is_the_dense_model_with_its_zeros() {
    let dir = tempfile::tempdir().unwrap();
    let (dense, sparse) = (dense_rows(), sparse_rows());
    assert!(sparse.len() < dense.len() * 3 / 4, "{} of {} rows are not zero", sparse.len(), dense.len());
    std::fs::write(dir.path().join("dense.csv"), csv(&dense)).unwrap();
    std::fs::write(dir.path().join("sparse.csv"), csv(&sparse)).unwrap();
    std::fs::write(dir.path().join("trajectory.csv"), TRAJECTORY_CSV).unwrap();
    let dense = setup(dir.path(), "dense.csv", "trajectory.csv").unwrap();
    let sparse = setup(dir.path(), "sparse.csv", "trajectory.csv").unwrap();
    // The coupling A[1][2] is zero before 50 s, not linear from its first listing.
    assert_eq!(sparse.model.eval(45.0).a[(1, 2)], 0.0);
    assert!(sparse.model.eval(47.5).a[(1, 2)] > 0.0);
    assert_same_model(&dense, &sparse);
}

#[test]
fn a_parquet_table_is_the_csv_model() {
    let dir = tempfile::tempdir().unwrap();
    let rows = sparse_rows();
    std::fs::write(dir.path().join("matrices.csv"), csv(&rows)).unwrap();
    std::fs::write(dir.path().join("trajectory.csv"), TRAJECTORY_CSV).unwrap();
    matrices_parquet(&dir.path().join("matrices.parquet"), &rows);
    let column = |values: &[f64]| Arc::new(Float64Array::from(values.to_vec())) as ArrayRef;
    write_parquet(
        &dir.path().join("trajectory.parquet"),
        vec![
            ("t_s", column(&[0.0, 60.0, 120.0, 200.0])),
            ("altitude_m", column(&[0.0, 9000.5, 31000.25, 70000.0])),
            ("mach", column(&[0.0, 1.2, 3.5, 7.0])),
        ],
    );
    let from_csv = setup(dir.path(), "matrices.csv", "trajectory.csv").unwrap();
    let from_parquet = setup(dir.path(), "matrices.parquet", "trajectory.parquet").unwrap();
    assert_same_model(&from_csv, &from_parquet);
}

/// The message of loading the 4-state model from `matrices` (CSV text, or Parquet rows
/// when the name ends in `.parquet`): bad input, exit code 2.
fn refused(matrices: &str, rows: &[Entry], csv_text: Option<&str>) -> String {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("trajectory.csv"), TRAJECTORY_CSV).unwrap();
    match csv_text {
        Some(text) => std::fs::write(dir.path().join(matrices), text).unwrap(),
        None => matrices_parquet(&dir.path().join(matrices), rows),
    }
    let e = setup(dir.path(), matrices, "trajectory.csv").expect_err("refused");
    assert_eq!(e.exit_code(), 2, "{e}");
    e.to_string()
}

#[test]
fn an_entry_twice_at_one_time_is_refused_naming_both_rows() {
    let mut rows = sparse_rows();
    let first = rows.iter().position(|e| e.0 == 5.0).unwrap();
    rows.insert(first + 3, rows[first + 1]);
    let (t, m, r, c, _) = rows[first + 1];
    let what = format!("{m}[{r}][{c}] at t = {t} s is also given on");
    // CSV lines count the comment and header lines; Parquet rows count from 1.
    let e = refused("m.csv", &rows, Some(&csv(&rows)));
    assert!(e.contains(&format!("m.csv, line {}: {what} line {}", first + 6, first + 4)), "{e}");
    let e = refused("m.parquet", &rows, None);
    assert!(
        e.contains(&format!("m.parquet, row {} of the table: {what} row {} of the table", first + 4, first + 2)),
        "{e}"
    );
}

#[test]
fn decreasing_time_is_refused() {
    let mut rows = sparse_rows();
    let at = rows.iter().position(|e| e.0 == 10.0).unwrap();
    rows[at].0 = 1.0;
    let e = refused("m.csv", &rows, Some(&csv(&rows)));
    assert!(e.contains(&format!("m.csv, line {}: t_s decreases (1 after 5)", at + 3)), "{e}");
    let e = refused("m.parquet", &rows, None);
    assert!(e.contains(&format!("row {} of the table: t_s decreases (1 after 5)", at + 1)), "{e}");
}

#[test]
fn a_parquet_column_of_the_wrong_type_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("trajectory.csv"), TRAJECTORY_CSV).unwrap();
    let rows = sparse_rows();
    write_parquet(
        &dir.path().join("m.parquet"),
        vec![
            ("t_s", Arc::new(Float64Array::from_iter_values(rows.iter().map(|e| e.0))) as ArrayRef),
            ("matrix", Arc::new(StringArray::from_iter_values(rows.iter().map(|e| e.1)))),
            ("row", Arc::new(Float64Array::from_iter_values(rows.iter().map(|e| e.2 as f64)))),
            ("col", Arc::new(UInt32Array::from_iter_values(rows.iter().map(|e| e.3 as u32)))),
            ("value", Arc::new(Float64Array::from_iter_values(rows.iter().map(|e| e.4)))),
        ],
    );
    let e = setup(dir.path(), "m.parquet", "trajectory.csv").expect_err("refused");
    assert_eq!(e.exit_code(), 2);
    let e = e.to_string();
    assert!(e.contains("m.parquet: column `row` has type Float64; it must be an integer type"), "{e}");
}

#[test]
fn the_trajectory_takes_its_informational_columns() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("m.csv"), csv(&sparse_rows())).unwrap();
    std::fs::write(dir.path().join("plain.csv"), TRAJECTORY_CSV).unwrap();
    let full = "t_s,altitude_m,velocity_mps,dynamic_pressure_pa,mach\n\
                0,0,0,0,0\n60,9000.5,400,30000,1.2\n120,31000.25,1500,12000,4.5\n200,70000,3000,100,9\n";
    std::fs::write(dir.path().join("full.csv"), full).unwrap();
    let plain = setup(dir.path(), "m.csv", "plain.csv").unwrap();
    assert_same_model(&plain, &setup(dir.path(), "m.csv", "full.csv").unwrap());
    // Checked like any column, though the dynamics do not use them.
    std::fs::write(dir.path().join("bad.csv"), full.replace("1500,12000,4.5", "1500,12000,inf")).unwrap();
    let e = setup(dir.path(), "m.csv", "bad.csv").expect_err("refused").to_string();
    assert!(e.contains("bad.csv, line 4: column `mach`: inf is not a finite number"), "{e}");
    std::fs::write(dir.path().join("typo.csv"), full.replace(",mach", ",mac")).unwrap();
    let e = setup(dir.path(), "m.csv", "typo.csv").expect_err("refused").to_string();
    assert!(e.contains("unknown column `mac`") && e.contains("velocity_mps, dynamic_pressure_pa, mach"), "{e}");
}

/// Reading a table is linear in its size: 300,000 rows (about 10 MB) read and built in well
/// under 20 s, which counting lines from the file's start for every row took many times over.
#[test]
fn a_large_table_reads_in_linear_time() {
    let text = large_matrix_table(300_000);
    let start = Instant::now();
    let table = Table::parse_csv(&PathBuf::from("large.csv"), &text).unwrap();
    let model = large_model(&table).unwrap();
    let elapsed = start.elapsed();
    assert!(table.len() >= 300_000);
    assert_eq!(model.eval(1.234).a.nrows(), 24);
    assert!(elapsed < Duration::from_secs(20), "{} rows took {elapsed:?}", table.len());
}
