//! Numeric CSV tables (`plan.csv`, `sim.csv`, interface.md "Output files").
//!
//! Numbers are written in the shortest form that parses back to the same
//! `f64` bit pattern (the shortest round-trip digits of Żmij, the same as
//! Ryu's, and those of Rust's formatting except where two shortest forms are
//! equally near the value: Żmij and Ryu take the even last digit, Rust the
//! one away from zero, and all read back to the same bits), so values are
//! exact and the bytes depend only on the values: identical runs give
//! identical files.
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
///
/// Żmij's shortest digits (`zmij`, serde_json's formatter) in Rust's
/// layout (`{}` / `{:e}`): Żmij already switches to scientific notation
/// outside `1e-5 <= |v| < 1e16`, so only its `.0` on integral values and the
/// `+` of a positive exponent (`1e+300`) are dropped. Several times faster
/// than `core::fmt` on the tables' values (a solve writes about 240 000 of
/// them), about half Ryu's instructions.
pub fn write_f64(out: &mut Vec<u8>, v: f64) {
    if v == 0.0 || !v.is_finite() {
        // Writing into a Vec<u8> cannot fail.
        let _ = write!(out, "{v}");
        return;
    }
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(v).as_bytes();
    let s = s.strip_suffix(b".0").unwrap_or(s);
    // a positive exponent (`|v| >= 1e16`) is written `e+d`, `e+dd`, `e+ddd`
    let plus = (v.abs() >= 1e16)
        .then(|| s.iter().position(|&c| c == b'+'))
        .flatten();
    match plus {
        Some(k) => {
            out.extend_from_slice(&s[..k]);
            out.extend_from_slice(&s[k + 1..]);
        }
        None => out.extend_from_slice(s),
    }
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
        // (RFC 4180); the numbers never need quoting and are joined here,
        // formatted by [`write_f64`] so the bytes stay exact and
        // deterministic.
        let mut w = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(Vec::with_capacity(16 * ncol));
        let internal = |e: csv::Error| Error::Numerical(format!("internal: writing a table: {e}"));
        w.write_record(&self.headers).map_err(internal)?;
        let mut out = w
            .into_inner()
            .map_err(|e| Error::Numerical(format!("internal: writing a table: {e}")))?;
        out.reserve(20 * ncol * self.rows.len());
        for row in &self.rows {
            for (j, &v) in row.iter().enumerate() {
                if j > 0 {
                    out.push(b',');
                }
                write_f64(&mut out, v);
            }
            out.push(b'\n');
        }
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

    /// The layout the module doc specifies, by `core::fmt`.
    fn fmt_std(v: f64) -> String {
        let a = v.abs();
        if a == 0.0 || (1e-5..1e16).contains(&a) || !v.is_finite() {
            format!("{v}")
        } else {
            format!("{v:e}")
        }
    }

    #[test]
    fn fast_formatting_is_rusts_up_to_ties() {
        for v in [
            1e-5,
            9.999_999_999_999_999e-6,
            1e16,
            9_999_999_999_999_998.0,
            1e15,
            0.1 + 0.2,
            -123456.0,
            5e-324,
            f64::MAX,
            f64::MIN_POSITIVE,
            2.5e-8,
            -7.0e22,
            1.0,
            -1.0,
        ] {
            assert_eq!(fmt(v), fmt_std(v), "{v:e}");
        }
        // an exact tie: 165793407361858.125 between ..8.12 and ..8.13
        let tie = 165_793_407_361_858.0 + 0.125;
        assert_eq!(fmt(tie), "165793407361858.12");
        assert_eq!(fmt_std(tie), "165793407361858.13");
        // random bit patterns (every magnitude) and values of the tables'
        // magnitudes (1e-7 .. 1e7, xorshift mantissas)
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        let mut ties = 0;
        for k in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = if k % 2 == 0 {
                f64::from_bits(x)
            } else {
                let m = (x >> 11) as f64 / (1u64 << 53) as f64;
                (m - 0.5) * 10f64.powi(k % 15 - 7)
            };
            ties += usize::from(same_or_tie(v));
        }
        assert!(ties < 200, "{ties} ties in 200 000");
    }

    /// `fmt(v)` is Rust's text, or differs from it only in one digit of an
    /// exact tie (see the module doc); either way it reads back to `v`.
    fn same_or_tie(v: f64) -> bool {
        let (a, b) = (fmt(v), fmt_std(v));
        if !v.is_finite() {
            assert_eq!(a, b);
            return false;
        }
        let back: f64 = a.parse().unwrap();
        assert_eq!(back.to_bits(), v.to_bits(), "{v:e} -> {a}");
        if a == b {
            return false;
        }
        assert_eq!(a.len(), b.len(), "{v:e}: {a} against {b}");
        let diff: Vec<usize> = (0..a.len())
            .filter(|&i| a.as_bytes()[i] != b.as_bytes()[i])
            .collect();
        assert_eq!(diff.len(), 1, "{v:e}: {a} against {b}");
        let (x, y) = (a.as_bytes()[diff[0]], b.as_bytes()[diff[0]]);
        assert!(
            x.abs_diff(y) == 1 && (x - b'0').is_multiple_of(2),
            "{v:e}: {a} against {b}"
        );
        true
    }

    /// The previous formatter's text (Ryu, `.0` dropped): the tables'
    /// bytes did not change with the formatter.
    fn fmt_ryu(v: f64) -> String {
        if v == 0.0 || !v.is_finite() {
            return format!("{v}");
        }
        let mut b = ryu::Buffer::new();
        let s = b.format_finite(v);
        s.strip_suffix(".0").unwrap_or(s).to_string()
    }

    #[test]
    fn digits_are_ryus() {
        for v in [
            1e16,
            -1e16,
            1.5e16,
            9_999_999_999_999_998.0,
            1e22,
            1e100,
            1.7976931348623157e308,
            1e-5,
            9.999_999_999_999_999e-6,
            1e-100,
            5e-324,
            2.2250738585072014e-308,
            165_793_407_361_858.0 + 0.125,
        ] {
            assert_eq!(fmt(v), fmt_ryu(v), "{v:e}");
            assert_eq!(fmt(-v), fmt_ryu(-v), "{:e}", -v);
        }
        // random bit patterns, the tables' magnitudes, subnormals, and
        // dyadic values with few bits (where exact ties lie)
        let mut x: u64 = 0x853C_49E6_748F_EA9B;
        for k in 0..300_000u64 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = match k % 4 {
                0 => f64::from_bits(x),
                1 => {
                    let m = (x >> 11) as f64 / (1u64 << 53) as f64;
                    (m - 0.5) * 10f64.powi((k % 31) as i32 - 15)
                }
                2 => f64::from_bits(x >> 12),
                _ => ((x >> 11) as f64 + 0.5) * 2f64.powi((k % 2000) as i32 - 1000),
            };
            assert_eq!(fmt(v), fmt_ryu(v), "{v:e}");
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
