//! Output files: Parquet tables with units and provenance.

pub mod parquet;

pub use parquet::{write_parquet, write_parquet_batches, Column, Provenance};
