//! A Parquet file of a run read whole: its provenance (the schema metadata) and its
//! columns by name and type, with errors that name the file and the column.

use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::{Array, Float32Array, Float64Array, RecordBatch, StringArray, UInt64Array};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::error::{Error, Result};

/// A Parquet file read whole: schema metadata, column names and record batches.
pub(crate) struct Table {
    pub(crate) path: PathBuf,
    metadata: arrow_schema::Metadata,
    pub(crate) columns: Vec<String>,
    batches: Vec<RecordBatch>,
}

impl Table {
    pub(crate) fn read(path: &Path) -> Result<Table> {
        let file = File::open(path).map_err(|e| Error::Input(format!("cannot read {}: {e}", path.display())))?;
        let unreadable = |e: parquet::errors::ParquetError| Error::in_file(path, None, format!("not a readable Parquet file: {e}"));
        let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(unreadable)?;
        let schema = builder.schema().clone();
        let batches = builder
            .build()
            .map_err(unreadable)?
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|e| Error::in_file(path, None, format!("cannot decode: {e}")))?;
        Ok(Table {
            path: path.to_path_buf(),
            metadata: schema.metadata().clone(),
            columns: schema.fields().iter().map(|f| f.name().clone()).collect(),
            batches,
        })
    }

    /// Provenance value `windload.KEY`.
    pub(crate) fn meta(&self, key: &str) -> Result<&str> {
        self.metadata
            .get(&format!("windload.{key}"))
            .map(String::as_str)
            .ok_or_else(|| Error::in_file(&self.path, None, format!("no `windload.{key}` in the schema metadata: not a windload run output")))
    }

    /// The provenance, `windload.KEY` as `(KEY, value)`, sorted by key.
    pub(crate) fn provenance(&self) -> Vec<(&str, &str)> {
        let mut keyed: Vec<(&str, &str)> =
            self.metadata.iter().filter_map(|(k, v)| Some((k.strip_prefix("windload.")?, v.as_str()))).collect();
        keyed.sort();
        keyed
    }

    fn arrays<'a, T: Array + 'static>(&'a self, name: &str, kind: &str) -> Result<Vec<&'a T>> {
        self.batches
            .iter()
            .map(|b| {
                let column = b
                    .column_by_name(name)
                    .ok_or_else(|| Error::in_file(&self.path, None, format!("no column `{name}`")))?;
                column
                    .as_any()
                    .downcast_ref::<T>()
                    .ok_or_else(|| Error::in_file(&self.path, None, format!("column `{name}` is {}, not {kind}", column.data_type())))
            })
            .collect()
    }

    pub(crate) fn f64(&self, name: &str) -> Result<Vec<Option<f64>>> {
        Ok(self.arrays::<Float64Array>(name, "float64")?.into_iter().flat_map(|a| a.iter()).collect())
    }

    pub(super) fn f32(&self, name: &str) -> Result<Vec<Option<f32>>> {
        Ok(self.arrays::<Float32Array>(name, "float32")?.into_iter().flat_map(|a| a.iter()).collect())
    }

    pub(crate) fn u64(&self, name: &str) -> Result<Vec<Option<u64>>> {
        Ok(self.arrays::<UInt64Array>(name, "uint64")?.into_iter().flat_map(|a| a.iter()).collect())
    }

    pub(crate) fn str(&self, name: &str) -> Result<Vec<Option<&str>>> {
        Ok(self.arrays::<StringArray>(name, "utf8")?.into_iter().flat_map(|a| a.iter()).collect())
    }

    /// A column that must have no nulls, for the keys of a row.
    pub(crate) fn required<T>(&self, name: &str, values: Vec<Option<T>>) -> Result<Vec<T>> {
        values
            .into_iter()
            .enumerate()
            .map(|(i, v)| v.ok_or_else(|| Error::in_file(&self.path, None, format!("column `{name}` is null in row {i}"))))
            .collect()
    }
}
