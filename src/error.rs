//! One error type for the whole tool, mapped to the exit codes of
//! `interface.md` ("Exit codes").
//!
//! | code | meaning |
//! |------|---------|
//! | 0 | done, every tolerance held |
//! | 1 | a tolerance or `[check]` fell short ([`Error::Tolerance`]) |
//! | 2 | invalid input or usage ([`Error::Input`], [`Error::Usage`], [`Error::Io`]) |
//! | 3 | infeasible ([`Error::Infeasible`]) |
//! | 4 | numerical failure ([`Error::Numerical`]) |

use std::path::PathBuf;

/// Every failure boomplan reports. The message is what the user reads.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input file content: names the file and where (line/column or key).
    #[error("{file}: {msg}")]
    Input { file: String, msg: String },
    /// Bad command line.
    #[error("usage: {0}")]
    Usage(String),
    /// A file could not be read or written.
    #[error("{path}: {msg}")]
    Io { path: PathBuf, msg: String },
    /// The problem cannot be solved within its limits (exit 3).
    #[error("infeasible: {0}")]
    Infeasible(String),
    /// A numerical method failed (exit 4).
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// A tolerance was exceeded (exit 1).
    #[error("tolerance exceeded: {0}")]
    Tolerance(String),
}

impl Error {
    /// Process exit code of `interface.md`.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Tolerance(_) => 1,
            Error::Input { .. } | Error::Usage(_) | Error::Io { .. } => 2,
            Error::Infeasible(_) => 3,
            Error::Numerical(_) => 4,
        }
    }

    /// Shorthand for an input error in `file`.
    pub fn input(file: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Input {
            file: file.into(),
            msg: msg.into(),
        }
    }

    /// Shorthand for an I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, err: impl std::fmt::Display) -> Self {
        Error::Io {
            path: path.into(),
            msg: err.to_string(),
        }
    }
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;
