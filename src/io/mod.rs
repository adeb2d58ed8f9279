//! Output files: Parquet tables with units and provenance, writing any file atomically,
//! and the output directories of runs and merges.

pub mod bytes;
pub mod outdir;
pub mod parquet;

use std::io::Write;
use std::path::{Path, PathBuf};

pub use parquet::{Column, Provenance, write_parquet, write_parquet_batches};

use crate::error::{Error, Result};

/// Refuse to read `path` unless it is a regular file: a directory, a device (`/dev/zero`
/// would be read for ever), a FIFO (which blocks until someone writes to it), a socket or a
/// file of the kernel's `/proc` or `/sys` is never a config, table, profile or sounding.
/// Checked on the path, before it is opened (opening a FIFO already blocks); the error
/// says what the path is, for the caller to name the key and path around it.
pub fn check_regular_file(path: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::FileTypeExt;
    let kind = std::fs::metadata(path)?.file_type();
    let what = if kind.is_dir() {
        "a directory"
    } else if kind.is_char_device() || kind.is_block_device() {
        "a device"
    } else if kind.is_fifo() {
        "a FIFO (named pipe)"
    } else if kind.is_socket() {
        "a socket"
    } else if std::fs::canonicalize(path).is_ok_and(|p| p.starts_with("/proc") || p.starts_with("/sys")) {
        "a file of the kernel's /proc or /sys"
    } else {
        return Ok(());
    };
    Err(std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("it is {what}, not a regular file: name a file")))
}

/// [`std::fs::read_to_string`] of an input, once [`check_regular_file`] passed.
pub fn read_input_text(path: &Path) -> std::io::Result<String> {
    check_regular_file(path)?;
    std::fs::read_to_string(path)
}

/// [`std::fs::File::open`] of an input, once [`check_regular_file`] passed.
pub fn open_input(path: &Path) -> std::io::Result<std::fs::File> {
    check_regular_file(path)?;
    std::fs::File::open(path)
}

/// This process's temporary name beside `path`: a file is written there, then renamed
/// over `path`, so a crash never leaves a truncated file under the real name.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Write `bytes` to [`temporary_path`], then rename it over `path` (see [`write_atomic_with`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |file| file.write_all(bytes))
}

/// Let `write` write the file to [`temporary_path`] (buffered), then rename it over `path`.
/// A failed write (a full disk) removes the temporary file, so the space comes back and
/// nothing is left behind.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = temporary_path(path);
    let written = std::fs::File::create(&tmp)
        .and_then(|file| {
            let mut out = std::io::BufWriter::new(file);
            write(&mut out)?;
            out.into_inner().map_err(std::io::IntoInnerError::into_error).map(drop)
        })
        .map_err(|e| Error::writing(&tmp, e))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| Error::writing(path, e)));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
