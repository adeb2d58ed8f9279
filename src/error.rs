//! One error type for the library, with the exit code each kind maps to.
//!
//! Bad input (a config, a table, a wind file, a command-line value) is an
//! [`Error::Input`]: the message names the file, the line or key, the value and what
//! would fix it, and the command exits with code 2 having written nothing.

use std::path::Path;

/// Every failure the library reports.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The user's input is wrong: exit code 2, nothing written.
    #[error("{0}")]
    Input(String),
    /// The computation could not give a result (a response that is not finite, an
    /// ensemble none of whose scanned winds could be simulated): exit code 1. A result
    /// that fails a check the user asked for is no error but a command's verdict
    /// ([`crate::commands::Status::Failed`]).
    #[error("{0}")]
    Computation(String),
    /// Writing an output failed (disk full, permissions): exit code 1.
    #[error("{0}")]
    Output(String),
}

impl Error {
    /// Process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            Error::Computation(_) | Error::Output(_) => 1,
        }
    }

    /// An input error about a file, with an optional line number.
    pub fn in_file(path: &Path, line: Option<u64>, msg: impl std::fmt::Display) -> Error {
        match line {
            Some(l) => Error::Input(format!("{}, line {l}: {msg}", path.display())),
            None => Error::Input(format!("{}: {msg}", path.display())),
        }
    }

    /// An output error with the path that could not be written.
    pub fn writing(path: &Path, err: impl std::fmt::Display) -> Error {
        Error::Output(format!("cannot write {}: {err}", path.display()))
    }
}

/// Result with the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Shorthand for an [`Error::Input`] built with `format!`.
#[macro_export]
macro_rules! input_err {
    ($($arg:tt)*) => { $crate::error::Error::Input(format!($($arg)*)) };
}
