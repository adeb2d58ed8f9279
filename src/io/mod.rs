//! Output files: Parquet tables with units and provenance, writing any file atomically,
//! and the output directories of runs and merges.

pub mod outdir;
pub mod parquet;

use std::path::{Path, PathBuf};

pub use parquet::{Column, Provenance, write_parquet, write_parquet_batches};

use crate::error::{Error, Result};

/// This process's temporary name beside `path`: a file is written there, then renamed
/// over `path`, so a crash never leaves a truncated file under the real name.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Write `bytes` to [`temporary_path`], then rename it over `path`. A failed write (a full
/// disk) removes the temporary file, so the space comes back and nothing is left behind.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temporary_path(path);
    let written = std::fs::write(&tmp, bytes)
        .map_err(|e| Error::writing(&tmp, e))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| Error::writing(path, e)));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
