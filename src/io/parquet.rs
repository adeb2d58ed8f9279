//! Writing long-form Parquet tables that pandas, polars and DuckDB read as they are.
//!
//! Every column carries its unit in Arrow field metadata (`unit`); provenance (engine
//! version, config SHA-256 and text, and what the command adds: seed, ensemble size...)
//! goes into the Arrow schema's metadata, which the Parquet writer also stores as the
//! file's key-value metadata, so `pyarrow.parquet.read_table(f).schema.metadata` and
//! `pq.ParquetFile(f).metadata.metadata` both show it. Files are written under a
//! temporary name in the same folder and renamed, so a crash never leaves a truncated file.

use std::collections::HashMap;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, Float32Array, Float64Array, RecordBatch, StringArray, UInt64Array};
use arrow_schema::{Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use crate::error::{Error, Result};

/// Key-value provenance stored in every output file.
#[derive(Debug, Clone, Default)]
pub struct Provenance {
    /// Ordered `(key, value)` pairs; keys are prefixed `windload.` on write.
    pub entries: Vec<(String, String)>,
}

impl Provenance {
    /// Engine version, config hash and text, and the command that wrote the file.
    pub fn new(command: &str, config_sha256: &str, config_text: &str) -> Provenance {
        let mut p = Provenance::default();
        p.push("engine", "windload");
        p.push("engine_version", env!("CARGO_PKG_VERSION"));
        p.push("command", command);
        p.push("config_sha256", config_sha256);
        p.push("config_toml", config_text);
        p
    }

    /// Add an entry.
    pub fn push(&mut self, key: &str, value: impl ToString) {
        self.entries.push((key.to_string(), value.to_string()));
    }

    /// The value of the first entry `key`, if any.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.entries.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// The entries under the keys they are written with.
    fn keyed(&self) -> impl Iterator<Item = (String, String)> + '_ {
        self.entries.iter().map(|(k, v)| (format!("windload.{k}"), v.clone()))
    }

    fn to_map(&self) -> HashMap<String, String> {
        self.keyed().collect()
    }
}

/// One output column with its unit (empty for unitless columns such as names).
pub struct Column {
    /// Column name.
    pub name: String,
    /// Unit, stored in the field metadata as `unit`.
    pub unit: String,
    /// Whether the column may hold nulls.
    pub nullable: bool,
    /// Values.
    pub array: ArrayRef,
}

impl Column {
    /// A non-null f64 column.
    pub fn f64(name: &str, unit: &str, values: Vec<f64>) -> Column {
        Column { name: name.into(), unit: unit.into(), nullable: false, array: Arc::new(Float64Array::from(values)) }
    }
    /// A nullable f64 column.
    pub fn f64_opt(name: &str, unit: &str, values: Vec<Option<f64>>) -> Column {
        Column { name: name.into(), unit: unit.into(), nullable: true, array: Arc::new(Float64Array::from(values)) }
    }
    /// A nullable f32 column, for values kept by the million where f64 would double the
    /// file for digits the statistics do not need.
    pub fn f32_opt(name: &str, unit: &str, values: Vec<Option<f32>>) -> Column {
        Column { name: name.into(), unit: unit.into(), nullable: true, array: Arc::new(Float32Array::from(values)) }
    }
    /// A u64 column.
    pub fn u64(name: &str, unit: &str, values: Vec<u64>) -> Column {
        Column { name: name.into(), unit: unit.into(), nullable: false, array: Arc::new(UInt64Array::from(values)) }
    }
    /// A nullable string column.
    pub fn utf8_opt(name: &str, values: Vec<Option<String>>) -> Column {
        Column { name: name.into(), unit: String::new(), nullable: true, array: Arc::new(StringArray::from(values)) }
    }
    /// A nullable u64 column.
    pub fn u64_opt(name: &str, unit: &str, values: Vec<Option<u64>>) -> Column {
        Column { name: name.into(), unit: unit.into(), nullable: true, array: Arc::new(UInt64Array::from(values)) }
    }
    /// A string column.
    pub fn utf8(name: &str, values: Vec<String>) -> Column {
        Column { name: name.into(), unit: String::new(), nullable: false, array: Arc::new(StringArray::from(values)) }
    }
    /// A string column from borrowed values.
    pub fn utf8_from<'a>(name: &str, values: impl IntoIterator<Item = &'a str>) -> Column {
        Column {
            name: name.into(),
            unit: String::new(),
            nullable: false,
            array: Arc::new(StringArray::from_iter_values(values)),
        }
    }
    /// A nullable string column from borrowed values.
    pub fn utf8_opt_from<'a>(name: &str, values: impl IntoIterator<Item = Option<&'a str>>) -> Column {
        Column {
            name: name.into(),
            unit: String::new(),
            nullable: true,
            array: Arc::new(values.into_iter().collect::<StringArray>()),
        }
    }
}

/// Write `columns` as one Parquet file at `path` (atomically: temporary name, then rename).
pub fn write_parquet(path: &Path, columns: Vec<Column>, provenance: &Provenance) -> Result<()> {
    write_parquet_batches(path, std::iter::once(Ok(columns)), provenance)
}

/// Write the column batches of `batches` (the same names, types and units in each) as one
/// Parquet file at `path`, atomically. Batch by batch, so a large table never sits in
/// memory whole; a row group is closed once it holds the writer's maximum of rows. The
/// columns of a batch are encoded side by side on the current rayon pool (each column's
/// encoding is its own).
pub fn write_parquet_batches(
    path: &Path,
    batches: impl IntoIterator<Item = Result<Vec<Column>>>,
    provenance: &Provenance,
) -> Result<()> {
    use parquet::arrow::arrow_writer::{ArrowColumnWriter, ArrowRowGroupWriterFactory, compute_leaves};
    use parquet::file::writer::SerializedFileWriter;
    use rayon::prelude::*;

    /// The open file and the row group being encoded (its column writers and rows).
    struct Open {
        file: SerializedFileWriter<File>,
        factory: ArrowRowGroupWriterFactory,
        schema: Arc<Schema>,
        group: Option<(Vec<ArrowColumnWriter>, usize)>,
    }
    let bad = |e: parquet::errors::ParquetError| Error::writing(path, e);
    let close_group = |open: &mut Open| -> Result<()> {
        let Some((writers, _)) = open.group.take() else { return Ok(()) };
        let chunks =
            writers.into_par_iter().map(ArrowColumnWriter::close).collect::<Result<Vec<_>, _>>().map_err(bad)?;
        let mut row_group = open.file.next_row_group().map_err(bad)?;
        for chunk in chunks {
            chunk.append_to_row_group(&mut row_group).map_err(bad)?;
        }
        row_group.close().map_err(bad)?;
        Ok(())
    };
    let tmp = super::temporary_path(path);
    let result = (|| -> Result<()> {
        // The provenance also as the file's own key-value metadata: the Arrow writer keeps the
        // schema's metadata only inside `ARROW:schema`, which readers without Arrow (DuckDB's
        // `parquet_kv_metadata`, parquet-tools) do not decode.
        let provenance_kv = provenance.keyed().map(|(k, v)| KeyValue::new(k, v));
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_key_value_metadata(Some(provenance_kv.collect()))
            .build();
        let max_rows = props.max_row_group_row_count().unwrap_or(usize::MAX);
        let mut open: Option<Open> = None;
        for columns in batches {
            let columns = columns?;
            let open = match open.as_mut() {
                Some(open) => open,
                None => {
                    let schema = schema(&columns, provenance);
                    let file = File::create(&tmp).map_err(|e| Error::writing(&tmp, e))?;
                    // The Arrow writer stores the Arrow schema (units, provenance) in the
                    // file's metadata; its parts then encode row groups column by column.
                    let writer = ArrowWriter::try_new(file, schema.clone(), Some(props.clone())).map_err(bad)?;
                    let (file, factory) = writer.into_serialized_writer().map_err(bad)?;
                    open.insert(Open { file, factory, schema, group: None })
                }
            };
            // Checks that the columns match the schema and each other in length.
            let batch = RecordBatch::try_new(open.schema.clone(), columns.into_iter().map(|c| c.array).collect())
                .map_err(|e| Error::writing(path, e))?;
            let (writers, held) = match open.group.as_mut() {
                Some(group) => group,
                None => {
                    let index = open.file.flushed_row_groups().len();
                    open.group.insert((open.factory.create_column_writers(index).map_err(bad)?, 0))
                }
            };
            writers
                .par_iter_mut()
                .zip(batch.columns().par_iter().zip(open.schema.fields().par_iter()))
                .try_for_each(|(writer, (array, field))| {
                    compute_leaves(field, array)?.iter().try_for_each(|leaf| writer.write(leaf))
                })
                .map_err(bad)?;
            *held += batch.num_rows();
            if *held >= max_rows {
                close_group(open)?;
            }
        }
        let mut open = open.ok_or_else(|| Error::Output(format!("{}: no columns to write", path.display())))?;
        close_group(&mut open)?;
        let file = open.file.into_inner().map_err(bad)?;
        file.sync_all().map_err(|e| Error::writing(path, e))?;
        std::fs::rename(&tmp, path).map_err(|e| Error::writing(path, e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// The Arrow schema of `columns`: units in field metadata, provenance in the schema's.
fn schema(columns: &[Column], provenance: &Provenance) -> Arc<Schema> {
    let fields: Vec<Field> = columns
        .iter()
        .map(|c| {
            let mut f = Field::new(&c.name, c.array.data_type().clone(), c.nullable);
            if !c.unit.is_empty() {
                f = f.with_metadata(HashMap::from([("unit".to_string(), c.unit.clone())]));
            }
            f
        })
        .collect();
    Arc::new(Schema::new_with_metadata(fields, provenance.to_map()))
}
