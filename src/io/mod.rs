//! Output files: Parquet tables with units and provenance.

pub mod parquet;

pub use parquet::{write_parquet, Column, Provenance};
