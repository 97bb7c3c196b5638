//! Numeric CSV tables (`plan.csv`, `sim.csv`, interface.md "Output files").
//!
//! Numbers are written in the shortest form that parses back to the same
//! `f64` bit pattern (Rust's round-trip formatting), so values are exact and
//! the bytes depend only on the values: identical runs give identical files.
//! Plain decimal notation is used for `1e-5 <= |v| < 1e16` (and 0), scientific
//! (`1.5e-7`) otherwise. Non-finite values are written `NaN`, `inf`, `-inf`.

use std::io::Write;

use crate::{Error, Result};

/// A table of numbers with named columns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    /// Column names (the header row).
    pub headers: Vec<String>,
    /// Rows, each with one value per header.
    pub rows: Vec<Vec<f64>>,
}

/// Append `v` to `out` in the shortest round-trip form (see module doc).
pub fn write_f64(out: &mut Vec<u8>, v: f64) {
    let a = v.abs();
    // Writing into a Vec<u8> cannot fail.
    let _ = if a == 0.0 || (1e-5..1e16).contains(&a) || !v.is_finite() {
        write!(out, "{v}")
    } else {
        write!(out, "{v:e}")
    };
}

impl Table {
    /// An empty table with these column names.
    pub fn new<S: Into<String>>(headers: impl IntoIterator<Item = S>) -> Self {
        Table {
            headers: headers.into_iter().map(Into::into).collect(),
            rows: Vec::new(),
        }
    }

    /// The CSV bytes: header row, then one line per row, `\n` line ends.
    /// Error if a row's length differs from the header's.
    pub fn to_csv(&self) -> Result<Vec<u8>> {
        let ncol = self.headers.len();
        if let Some((i, r)) = self.rows.iter().enumerate().find(|(_, r)| r.len() != ncol) {
            return Err(Error::Numerical(format!(
                "internal: table row {i} has {} values for {ncol} columns",
                r.len()
            )));
        }
        // About 20 bytes per value. The `csv` crate quotes header names
        // (RFC 4180) and joins the cells; values are formatted by
        // [`write_f64`] so the bytes stay exact and deterministic.
        let out = Vec::with_capacity(16 * ncol + 20 * ncol * self.rows.len());
        let mut w = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(out);
        let internal = |e: csv::Error| Error::Numerical(format!("internal: writing a table: {e}"));
        w.write_record(&self.headers).map_err(internal)?;
        let mut cells: Vec<Vec<u8>> = vec![Vec::new(); ncol];
        for row in &self.rows {
            for (cell, &v) in cells.iter_mut().zip(row) {
                cell.clear();
                write_f64(cell, v);
            }
            w.write_record(&cells).map_err(internal)?;
        }
        let out = w
            .into_inner()
            .map_err(|e| Error::Numerical(format!("internal: writing a table: {e}")))?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt(v: f64) -> String {
        let mut out = Vec::new();
        write_f64(&mut out, v);
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn formats_are_short_and_exact() {
        assert_eq!(fmt(0.0), "0");
        assert_eq!(fmt(-0.0), "-0");
        assert_eq!(fmt(0.1), "0.1");
        assert_eq!(fmt(-2.5), "-2.5");
        assert_eq!(fmt(1e-5), "0.00001");
        assert_eq!(fmt(1.5e-7), "1.5e-7");
        assert_eq!(fmt(1e300), "1e300");
        assert_eq!(fmt(123456.0), "123456");
        assert_eq!(fmt(f64::NAN), "NaN");
        assert_eq!(fmt(f64::NEG_INFINITY), "-inf");
    }

    #[test]
    fn every_value_round_trips_bit_exactly() {
        // A deterministic spread over many magnitudes (xorshift bits).
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if !v.is_finite() {
                continue;
            }
            let s = fmt(v);
            let back: f64 = s.parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v:e} -> {s}");
        }
    }

    #[test]
    fn csv_bytes_are_deterministic_and_parse_back() {
        let mut t = Table::new(["t", "tip_x", "a,b"]);
        for k in 0..50 {
            let s = k as f64 * 0.01;
            t.rows
                .push(vec![s, (3.0 * s).sin() * 1e-7, 1.0 / (1.0 + s)]);
        }
        let a = t.to_csv().unwrap();
        let b = t.clone().to_csv().unwrap();
        assert_eq!(a, b);
        let text = String::from_utf8(a).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t,tip_x,\"a,b\""));
        assert_eq!(lines.next(), Some("0,0,1"));
        for (row, line) in t.rows.iter().skip(1).zip(lines.by_ref()) {
            let vals: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
            assert_eq!(&vals, row);
        }
        assert_eq!(lines.next(), None);
        assert!(text.ends_with('\n'));
    }

    #[test]
    fn ragged_rows_are_refused() {
        let mut t = Table::new(["a", "b"]);
        t.rows.push(vec![1.0]);
        assert!(
            t.to_csv()
                .unwrap_err()
                .to_string()
                .contains("row 0 has 1 values")
        );
    }
}
