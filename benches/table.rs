//! Reading a large state-space model: a 24-state model's matrix table of 1,000,000 rows
//! (the generator in `tests/integration/common.rs`) parsed from CSV text, read from a
//! Parquet file, and the model built from the table. Ten flat samples each, so the bench
//! takes well under a minute.

#[path = "../tests/integration/common.rs"]
#[allow(dead_code)] // the bench uses only the table generator and the model
mod common;

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use arrow_array::{ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray};
use criterion::{Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use windload::table::read::Table;

/// `table` written as a Parquet file at `path`, with the writer's default row groups.
fn write_parquet(table: &Table, path: &Path) {
    let f64s = |name: &str| Arc::new(Float64Array::from(table.numeric_column(name).unwrap())) as ArrayRef;
    let ints = |name: &str| {
        Arc::new(Int64Array::from_iter_values(table.index_column(name).unwrap().into_iter().map(|i| i as i64)))
    };
    let batch = RecordBatch::try_from_iter([
        ("t_s", f64s("t_s")),
        ("matrix", Arc::new(StringArray::from(table.text_column("matrix").unwrap())) as ArrayRef),
        ("row", ints("row")),
        ("col", ints("col")),
        ("value", f64s("value")),
    ])
    .unwrap();
    let mut writer = parquet::arrow::ArrowWriter::try_new(std::fs::File::create(path).unwrap(), batch.schema(), None)
        .expect("a Parquet writer");
    writer.write(&batch).unwrap();
    writer.close().unwrap();
}

fn table(c: &mut Criterion) {
    let text = common::large_matrix_table(1_000_000);
    let path = Path::new("matrices.csv");
    let table = Table::parse_csv(path, &text).expect("the table parses");
    let dir = tempfile::tempdir().unwrap();
    let parquet = dir.path().join("matrices.parquet");
    write_parquet(&table, &parquet);
    eprintln!(
        "matrix table: {} rows, {:.1} MB of CSV, {:.1} MB of Parquet",
        table.len(),
        text.len() as f64 / 1e6,
        std::fs::metadata(&parquet).unwrap().len() as f64 / 1e6
    );
    let mut group = c.benchmark_group("table");
    group.sample_size(10).sampling_mode(SamplingMode::Flat).warm_up_time(Duration::from_secs(1));
    group.throughput(Throughput::Elements(table.len() as u64));
    // Ten parses take about 10 s; the others fit in 4 s.
    group.measurement_time(Duration::from_secs(12));
    group.bench_function("parse the CSV (1,000,160 rows, 24 states)", |b| {
        b.iter(|| Table::parse_csv(path, &text).expect("the table parses"))
    });
    group.measurement_time(Duration::from_secs(4));
    group.bench_function("read the Parquet file", |b| {
        b.iter(|| Table::read(&parquet, |e| panic!("{e}")).expect("the table reads"))
    });
    group.bench_function("build the model from the parsed table", |b| {
        b.iter(|| common::large_model(&table).expect("the model builds"))
    });
    group.finish();
}

criterion_group!(benches, table);
criterion_main!(benches);
