//! Streaming reader for numeric CSV tables (`path.csv`, measured or simulated
//! tip tracks) with error messages that name the file, the 1-based line in the
//! file and the column.
//!
//! Rules shared by every numeric input table:
//! - the first non-comment, non-blank line is the header row (names trimmed);
//! - lines starting with `#` (after leading blanks) and blank lines are skipped;
//! - every cell of a used column must be a finite number (`NaN`/`inf` refused);
//! - at most `max_rows` data rows, [`MAX_LINE_BYTES`] per line and
//!   [`MAX_BYTES`] in all are read, one line at a time, so memory stays
//!   bounded whatever the file holds.
//!
//! Lines are split here rather than by the `csv` crate: its record positions
//! point at the end of the previous record, so after comment or blank lines
//! its line numbers are off.

use std::io::{BufRead, BufReader, Read};

use crate::{Error, Result};

/// Largest input file read, in bytes (256 MiB).
pub const MAX_BYTES: u64 = 256 * 1024 * 1024;

/// A reader that fails (instead of silently truncating) past a byte limit.
struct LimitedRead<R> {
    inner: R,
    remaining: u64,
    limit: u64,
}

impl<R: Read> Read for LimitedRead<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.remaining == 0 {
            // Probe one byte: exactly `limit` bytes is still fine.
            let mut probe = [0u8; 1];
            return match self.inner.read(&mut probe)? {
                0 => Ok(0),
                _ => Err(std::io::Error::other(format!(
                    "file is larger than the limit of {} bytes",
                    self.limit
                ))),
            };
        }
        let cap = buf
            .len()
            .min(usize::try_from(self.remaining).unwrap_or(usize::MAX));
        let n = self.inner.read(&mut buf[..cap])?;
        self.remaining -= n as u64;
        Ok(n)
    }
}

/// Longest line accepted, in bytes (64 KiB).
pub const MAX_LINE_BYTES: u64 = 64 * 1024;

/// A numeric CSV table being read row by row.
///
/// Cells follow RFC 4180 quoting within a line (`"a,b"`, `""` for a quote);
/// a quoted cell cannot span lines.
pub struct NumericCsv<R: Read> {
    rdr: BufReader<LimitedRead<R>>,
    file: String,
    buf: Vec<u8>,
    cells: String,
    ends: Vec<usize>,
    line_no: u64,
    header: Vec<String>,
    header_line: u64,
    rows: usize,
    max_rows: usize,
}

/// Split one line into cells (trimmed, quotes removed) stored back to back
/// in `cells`, with the end offset of each cell in `ends`. `Err` on a quote
/// left open.
fn split_cells(
    line: &str,
    cells: &mut String,
    ends: &mut Vec<usize>,
) -> std::result::Result<(), ()> {
    fn finish(cells: &mut String, start: usize, ends: &mut Vec<usize>) {
        let lead = cells[start..].len() - cells[start..].trim_start().len();
        cells.drain(start..start + lead);
        let kept = cells[start..].trim_end().len();
        cells.truncate(start + kept);
        ends.push(cells.len());
    }
    cells.clear();
    ends.clear();
    let mut start = 0;
    let mut in_quotes = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        if in_quotes {
            if c == '"' {
                if chars.peek() == Some(&'"') {
                    chars.next();
                    cells.push('"');
                } else {
                    in_quotes = false;
                }
            } else {
                cells.push(c);
            }
            continue;
        }
        match c {
            ',' => {
                finish(cells, start, ends);
                start = cells.len();
            }
            '"' if cells[start..].trim().is_empty() => {
                cells.truncate(start);
                in_quotes = true;
            }
            _ => cells.push(c),
        }
    }
    if in_quotes {
        return Err(());
    }
    finish(cells, start, ends);
    Ok(())
}

impl<R: Read> NumericCsv<R> {
    /// Open `reader` (named `file` in messages) and read its header row.
    pub fn open(reader: R, file: &str, max_rows: usize) -> Result<Self> {
        Self::open_limited(reader, file, max_rows, MAX_BYTES)
    }

    fn open_limited(reader: R, file: &str, max_rows: usize, max_bytes: u64) -> Result<Self> {
        let rdr = BufReader::new(LimitedRead {
            inner: reader,
            remaining: max_bytes,
            limit: max_bytes,
        });
        let mut me = NumericCsv {
            rdr,
            file: file.to_string(),
            buf: Vec::new(),
            cells: String::new(),
            ends: Vec::new(),
            line_no: 0,
            header: Vec::new(),
            header_line: 0,
            rows: 0,
            max_rows,
        };
        match me.next_record()? {
            None => {
                return Err(me.err(
                    "the file holds no header row (a header row naming the columns is required)",
                ));
            }
            Some(line) => {
                me.header_line = line;
                me.header = (0..me.ends.len()).map(|k| me.cell(k).to_string()).collect();
            }
        }
        Ok(me)
    }

    /// Cell `k` of the current record ("" past its end).
    fn cell(&self, k: usize) -> &str {
        match self.ends.get(k) {
            None => "",
            Some(&end) => {
                let start = if k == 0 { 0 } else { self.ends[k - 1] };
                &self.cells[start..end]
            }
        }
    }

    /// Read the next line that is neither blank nor a comment and split it
    /// into cells; its 1-based line number, `None` at the end of the file.
    fn next_record(&mut self) -> Result<Option<u64>> {
        loop {
            self.buf.clear();
            let n = (&mut self.rdr)
                .take(MAX_LINE_BYTES + 1)
                .read_until(b'\n', &mut self.buf)
                .map_err(|e| self.err(format!("after line {}: {e}", self.line_no)))?;
            if n == 0 {
                return Ok(None);
            }
            self.line_no += 1;
            let line_no = self.line_no;
            if n as u64 > MAX_LINE_BYTES {
                return Err(self.err(format!(
                    "line {line_no}: longer than the limit of {MAX_LINE_BYTES} bytes"
                )));
            }
            let text = std::str::from_utf8(&self.buf)
                .map_err(|e| self.err(format!("line {line_no}: not valid UTF-8 ({e})")))?;
            // A UTF-8 byte order mark (spreadsheet exports) starts line 1.
            let text = if line_no == 1 {
                text.strip_prefix('\u{feff}').unwrap_or(text)
            } else {
                text
            };
            let text = text.trim();
            if text.is_empty() || text.starts_with('#') {
                continue;
            }
            let mut cells = std::mem::take(&mut self.cells);
            let mut ends = std::mem::take(&mut self.ends);
            let split = split_cells(text, &mut cells, &mut ends);
            self.cells = cells;
            self.ends = ends;
            if split.is_err() {
                return Err(self.err(format!("line {line_no}: a quoted cell is not closed")));
            }
            return Ok(Some(line_no));
        }
    }

    /// An input error in this file.
    pub fn err(&self, msg: impl Into<String>) -> Error {
        Error::input(self.file.clone(), msg)
    }

    /// The file name used in messages.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// Column names of the header row (trimmed).
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// 1-based line of the header row in the file.
    pub fn header_line(&self) -> u64 {
        self.header_line
    }

    /// Index of column `name`, `None` when absent; an error when it appears
    /// more than once.
    pub fn column(&self, name: &str) -> Result<Option<usize>> {
        let mut hits = self.header.iter().enumerate().filter(|(_, h)| *h == name);
        let first = hits.next().map(|(i, _)| i);
        if let Some((j, _)) = hits.next() {
            return Err(self.err(format!(
                "line {}: column `{name}` appears twice (columns {} and {})",
                self.header_line,
                first.unwrap_or(0) + 1,
                j + 1
            )));
        }
        Ok(first)
    }

    /// Index of the required column `name`; the error explains a missing
    /// header row when the first row is all numbers.
    pub fn require(&self, name: &str, expected: &str) -> Result<usize> {
        if let Some(i) = self.column(name)? {
            return Ok(i);
        }
        let all_numbers = self
            .header
            .iter()
            .all(|h| !h.is_empty() && h.parse::<f64>().is_ok());
        if all_numbers {
            Err(self.err(format!(
                "line {}: no header row (the first row holds numbers); the first row must \
                 name the columns, e.g. `{expected}`",
                self.header_line
            )))
        } else {
            Err(self.err(format!(
                "line {}: the header has no column `{name}` (found: {}); expected `{expected}`",
                self.header_line,
                self.header
                    .iter()
                    .map(|h| format!("`{h}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )))
        }
    }

    /// Read the next data row: `out[k]` receives the value of column
    /// `cols[k].0` (named `cols[k].1`). Returns the row's 1-based line, or
    /// `None` at the end of the file.
    pub fn next_row(&mut self, cols: &[(usize, &str)], out: &mut [f64]) -> Result<Option<u64>> {
        let Some(line) = self.next_record()? else {
            return Ok(None);
        };
        if self.rows >= self.max_rows {
            return Err(self.err(format!(
                "line {line}: more than {} data rows (the limit)",
                self.max_rows
            )));
        }
        self.rows += 1;
        if self.ends.len() > self.header.len() {
            // `21,5,7,5` under `x,y` would otherwise read as x = 21, y = 5.
            return Err(self.err(format!(
                "line {line}: {} cells for the {} columns of the header (line {}): \
                 decimal commas (`21,5` for 21.5)? write decimals with a point; \
                 or a column name missing from the header",
                self.ends.len(),
                self.header.len(),
                self.header_line
            )));
        }
        for (&(idx, name), slot) in cols.iter().zip(out.iter_mut()) {
            let cell = self.cell(idx);
            if cell.is_empty() {
                return Err(self.err(format!("line {line}, column `{name}`: missing value")));
            }
            let v: f64 = cell.parse().map_err(|_| {
                self.err(format!(
                    "line {line}, column `{name}`: `{cell}` is not a number"
                ))
            })?;
            if !v.is_finite() {
                return Err(self.err(format!(
                    "line {line}, column `{name}`: `{cell}` is not a finite number"
                )));
            }
            *slot = v;
        }
        Ok(Some(line))
    }

    /// Number of data rows read so far.
    pub fn rows(&self) -> usize {
        self.rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_numbers_count_comments_and_blank_lines() {
        let text = "# c\n\n  x , y\n# mid\n1,2\n\n   \n3,4\n";
        let mut r = NumericCsv::open(text.as_bytes(), "f.csv", 10).unwrap();
        assert_eq!(r.header_line(), 3);
        assert_eq!(r.header(), &["x".to_string(), "y".to_string()]);
        let cols = [(0, "x"), (1, "y")];
        let mut out = [0.0; 2];
        assert_eq!(r.next_row(&cols, &mut out).unwrap(), Some(5));
        assert_eq!(out, [1.0, 2.0]);
        assert_eq!(r.next_row(&cols, &mut out).unwrap(), Some(8));
        assert_eq!(out, [3.0, 4.0]);
        assert_eq!(r.next_row(&cols, &mut out).unwrap(), None);
    }

    #[test]
    fn byte_limit_is_an_error_not_a_truncation() {
        let text = "x,y\n1,2\n3,4\n";
        let exact = NumericCsv::open_limited(text.as_bytes(), "f.csv", 10, text.len() as u64);
        let mut r = exact.unwrap();
        let mut out = [0.0; 2];
        let cols = [(0, "x"), (1, "y")];
        while r.next_row(&cols, &mut out).unwrap().is_some() {}
        let mut r = NumericCsv::open_limited(text.as_bytes(), "f.csv", 10, 9).unwrap();
        let e = loop {
            match r.next_row(&cols, &mut out) {
                Ok(Some(_)) => continue,
                Ok(None) => panic!("limit not enforced"),
                Err(e) => break e.to_string(),
            }
        };
        assert!(e.contains("limit of 9 bytes"), "{e}");
    }

    #[test]
    fn splits_quoted_and_blank_cells() {
        let mut cells = String::new();
        let mut ends = Vec::new();
        split_cells(r#" "x" , "a,""b""" ,, 3 "#, &mut cells, &mut ends).unwrap();
        let got: Vec<&str> = ends
            .iter()
            .scan(0, |st, &e| {
                let c = &cells[*st..e];
                *st = e;
                Some(c)
            })
            .collect();
        assert_eq!(got, vec!["x", r#"a,"b""#, "", "3"]);
        assert!(split_cells(r#"1,"open"#, &mut cells, &mut ends).is_err());
    }

    #[test]
    fn crlf_and_quoted_header() {
        let text = "\"x\",\"y\"\r\n1,2\r\n";
        let mut r = NumericCsv::open(text.as_bytes(), "f.csv", 10).unwrap();
        assert_eq!(r.header(), &["x".to_string(), "y".to_string()]);
        let mut out = [0.0; 2];
        assert_eq!(
            r.next_row(&[(0, "x"), (1, "y")], &mut out).unwrap(),
            Some(2)
        );
        assert_eq!(out, [1.0, 2.0]);
    }

    #[test]
    fn line_length_limit() {
        let text = format!("x,y\n1,{}\n", "2".repeat(MAX_LINE_BYTES as usize));
        let mut r = NumericCsv::open(text.as_bytes(), "f.csv", 10).unwrap();
        let mut out = [0.0; 2];
        let e = r
            .next_row(&[(0, "x"), (1, "y")], &mut out)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2: longer than the limit"), "{e}");
    }

    #[test]
    fn duplicate_column_is_an_error() {
        let r = NumericCsv::open("x,y,x\n".as_bytes(), "f.csv", 10).unwrap();
        let e = r.column("x").unwrap_err().to_string();
        assert!(
            e.contains("line 1: column `x` appears twice (columns 1 and 3)"),
            "{e}"
        );
    }
}
