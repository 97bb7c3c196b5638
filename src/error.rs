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

/// A number for a message, with a bounded precision: at most 6 significant
/// digits and no trailing zeros (`0.1`, `2.86622e6`,
/// `1e308`, `2.5e-7`); `inf`, `-inf` and `NaN` as such.
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        return "0".to_string();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    let trim = |t: String| -> String {
        if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        }
    };
    if (1e-4..1e6).contains(&a) {
        let decimals = (5 - a.log10().floor() as i32).max(0) as usize;
        let t = trim(format!("{v:.decimals$}"));
        // Rounding can carry into a seventh digit (999999.5 -> 1000000).
        if t.trim_start_matches('-').len() <= 8 {
            return t;
        }
    }
    let t = format!("{v:.5e}");
    let (m, e) = t.split_once('e').unwrap_or((&t, "0"));
    format!("{}e{e}", trim(m.to_string()))
}

#[cfg(test)]
mod tests {
    use super::fmt_num;

    #[test]
    fn numbers_in_messages_have_bounded_precision() {
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(0.1), "0.1");
        assert_eq!(fmt_num(-2.5), "-2.5");
        assert_eq!(fmt_num(10.68), "10.68");
        assert_eq!(fmt_num(2866219.4), "2.86622e6");
        assert_eq!(fmt_num(1311396497.54), "1.3114e9");
        assert_eq!(fmt_num(1e308), "1e308");
        assert_eq!(fmt_num(1e-300), "1e-300");
        assert_eq!(fmt_num(2.5e-7), "2.5e-7");
        assert_eq!(fmt_num(1.0 / 3.0), "0.333333");
        assert_eq!(fmt_num(123456.7), "123457");
        assert_eq!(fmt_num(f64::INFINITY), "inf");
        for v in [1e-300, 3.3e-5, 0.1, 7.77, 1e5, 999999.9, 1e20] {
            assert!(fmt_num(v).len() <= 12, "{v} -> {}", fmt_num(v));
        }
    }
}
