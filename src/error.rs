//! One error type for the library, with the exit code each kind maps to.
//!
//! Bad input (a config, a table, a wind file, a command-line value) is an
//! [`Error::Input`], or an [`Error::Unreadable`] when a file could not be read or decoded:
//! the message names the file, the line or key, the value and what would fix it, and the
//! command exits with code 2 having written nothing.
//!
//! Every message is complete on its own (the command prints it alone, as `error: ...`);
//! where a library error caused it, that error is kept as the [`std::error::Error::source`]
//! ([`Cause`]), for callers that look into it.

use std::path::{Path, PathBuf};

/// Every failure the library reports.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The user's input is wrong: exit code 2, nothing written.
    #[error("{0}")]
    Input(String),
    /// An input file could not be read or decoded, as its cause says: exit code 2,
    /// nothing written.
    #[error("{message}")]
    Unreadable {
        /// The whole message: the file, and what the cause says.
        message: String,
        /// What failed.
        #[source]
        source: Cause,
    },
    /// The computation could not give a result (a response that is not finite, an
    /// ensemble none of whose scanned winds could be simulated): exit code 1. A result
    /// that fails a check the user asked for is no error but a command's verdict
    /// ([`crate::commands::Status::Failed`]).
    #[error("{0}")]
    Computation(String),
    /// An output could not be made (no columns to write, no binary to name): exit code 1.
    #[error("{0}")]
    Output(String),
    /// Writing an output failed (disk full, permissions): exit code 1.
    #[error("cannot write {}: {source}", path.display())]
    Unwritable {
        /// The file or folder that could not be written.
        path: PathBuf,
        /// What failed.
        #[source]
        source: Cause,
    },
}

/// A library error that caused an [`Error`], shown as it shows itself.
#[derive(Debug, thiserror::Error)]
pub enum Cause {
    /// Reading or writing a file.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// Parsing a TOML document.
    #[error(transparent)]
    Toml(#[from] toml::de::Error),
    /// Parsing a JSON document.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// Reading or writing a Parquet file.
    #[error(transparent)]
    Parquet(#[from] parquet::errors::ParquetError),
    /// Building or decoding Arrow data.
    #[error(transparent)]
    Arrow(#[from] arrow_schema::ArrowError),
    /// Writing CSV.
    #[error(transparent)]
    Csv(#[from] csv::Error),
}

impl Error {
    /// Process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) | Error::Unreadable { .. } => 2,
            Error::Computation(_) | Error::Output(_) | Error::Unwritable { .. } => 1,
        }
    }

    /// An input error about a file, with an optional line number.
    pub fn in_file(path: &Path, line: Option<u64>, msg: impl std::fmt::Display) -> Error {
        match line {
            Some(l) => Error::Input(format!("{}, line {l}: {msg}", path.display())),
            None => Error::Input(format!("{}: {msg}", path.display())),
        }
    }

    /// An input that could not be read: `what` (the file and what was read), then what
    /// `source` says.
    pub fn reading(what: impl std::fmt::Display, source: impl Into<Cause>) -> Error {
        let source = source.into();
        Error::Unreadable { message: format!("{what}: {source}"), source }
    }

    /// An output error with the path that could not be written.
    pub fn writing(path: &Path, source: impl Into<Cause>) -> Error {
        Error::Unwritable { path: path.to_path_buf(), source: source.into() }
    }
}

/// Result with the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Shorthand for an [`Error::Input`] built with `format!`.
#[macro_export]
macro_rules! input_err {
    ($($arg:tt)*) => { $crate::error::Error::Input(format!($($arg)*)) };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The message reads as the cause's text after the context; the cause itself stays
    /// reachable as the source.
    #[test]
    fn errors_keep_their_cause_as_the_source() {
        let gone = || std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let read = Error::reading("cannot read config c.toml", gone());
        assert_eq!(read.to_string(), "cannot read config c.toml: gone");
        assert_eq!(read.exit_code(), 2);
        let written = Error::writing(Path::new("out/peaks.parquet"), gone());
        assert_eq!(written.to_string(), "cannot write out/peaks.parquet: gone");
        assert_eq!(written.exit_code(), 1);
        for e in [read, written] {
            let source = std::error::Error::source(&e).expect("a source");
            assert!(matches!(source.downcast_ref::<Cause>(), Some(Cause::Io(io)) if io.kind() == std::io::ErrorKind::NotFound));
        }
    }
}
