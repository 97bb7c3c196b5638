//! The tip path: reading `path.csv` (interface.md "path.csv") and resampling
//! the polyline for the planner.
//!
//! Frame: the boom plane, `x` horizontal (m), `y` up (m), the same world frame
//! as `base` and `ground_y` in `boom.toml` (model.md section 1). `t` is in s,
//! `phi` is the absolute angle of the last link in rad, measured from the
//! world `x` axis, counter-clockwise positive.

use std::io::Read;
use std::path::Path;

use crate::io::NumericCsv;
use crate::{Error, Result};

/// Largest number of waypoint rows accepted in `path.csv`.
pub const MAX_ROWS: usize = 1_000_000;

/// Largest number of samples [`resample`] produces.
pub const MAX_SAMPLES: usize = 10_000_000;

/// Segments not longer than this (m) count as repeated waypoints.
pub const MIN_SEGMENT_M: f64 = 1e-9;

/// Columns boomplan reads from `path.csv`.
const KNOWN: [&str; 4] = ["x", "y", "t", "phi"];

/// The user's path, as read from `path.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct PathSpec {
    /// Tip waypoints `[x, y]` (m, world frame), at least two, no two
    /// consecutive ones equal.
    pub waypoints: Vec<[f64; 2]>,
    /// Given time of each waypoint (s, strictly increasing), if the file has
    /// a `t` column: a given timing replaces the time law.
    pub t: Option<Vec<f64>>,
    /// Given absolute angle of the last link at each waypoint (rad), if the
    /// file has a `phi` column.
    pub phi: Option<Vec<f64>>,
    /// Things worth telling the user that are not errors (unused columns,
    /// extra cells).
    pub warnings: Vec<String>,
    /// 1-based line in the file of each waypoint (for messages that name a
    /// waypoint, e.g. an infeasible one).
    pub lines: Vec<u64>,
}

/// Read `path.csv` from disk. See [`parse_path`].
pub fn read_path(path: &Path) -> Result<PathSpec> {
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    parse_path(f, &path.display().to_string())
}

/// Parse a path table from `reader` (named `file` in messages).
///
/// Header row required; columns `x`, `y` (m) required, `t` (s, strictly
/// increasing) and `phi` (rad) optional, other columns ignored with a
/// warning. `#` lines and blank lines are skipped. Every cell of a used
/// column must be a finite number. At least two waypoints, no zero-length
/// segment, at most [`MAX_ROWS`] rows (read row by row, memory bounded).
pub fn parse_path<R: Read>(reader: R, file: &str) -> Result<PathSpec> {
    parse_path_limited(reader, file, MAX_ROWS)
}

fn parse_path_limited<R: Read>(reader: R, file: &str, max_rows: usize) -> Result<PathSpec> {
    let mut csv = NumericCsv::open(reader, file, max_rows)?;
    let expected = "x,y[,t][,phi]";
    let ix = csv.require("x", expected)?;
    let iy = csv.require("y", expected)?;
    let it = csv.column("t")?;
    let iphi = csv.column("phi")?;
    let mut warnings = Vec::new();
    for (k, h) in csv.header().iter().enumerate() {
        if h.is_empty() {
            warnings.push(format!(
                "{file}: line {}: column {} has no name and is ignored",
                csv.header_line(),
                k + 1
            ));
        } else if !KNOWN.contains(&h.as_str()) {
            warnings.push(format!(
                "{file}: line {}: column `{h}` is not used (boomplan reads x, y, t, phi)",
                csv.header_line()
            ));
        }
    }

    let mut cols: Vec<(usize, &str)> = vec![(ix, "x"), (iy, "y")];
    let slot_t = it.map(|i| {
        cols.push((i, "t"));
        cols.len() - 1
    });
    let slot_phi = iphi.map(|i| {
        cols.push((i, "phi"));
        cols.len() - 1
    });
    let mut out = [0.0f64; 4];
    let out = &mut out[..cols.len()];

    let mut waypoints: Vec<[f64; 2]> = Vec::new();
    let mut ts: Option<Vec<f64>> = slot_t.map(|_| Vec::new());
    let mut phis: Option<Vec<f64>> = slot_phi.map(|_| Vec::new());
    let mut lines: Vec<u64> = Vec::new();

    while let Some(line) = csv.next_row(&cols, out)? {
        let p = [out[0], out[1]];
        if let (Some(prev), Some(&prev_line)) = (waypoints.last(), lines.last()) {
            let len = (p[0] - prev[0]).hypot(p[1] - prev[1]);
            if len <= MIN_SEGMENT_M {
                return Err(csv.err(format!(
                    "lines {prev_line} and {line}: repeated waypoint (x = {} m, y = {} m) \
                     gives a zero-length segment; remove one of them",
                    p[0], p[1]
                )));
            }
        }
        if let (Some(k), Some(ts)) = (slot_t, ts.as_mut()) {
            let t = out[k];
            if let (Some(&prev), Some(&prev_line)) = (ts.last(), lines.last())
                && t <= prev
            {
                return Err(csv.err(format!(
                    "line {line}, column `t`: t = {t} s is not greater than t = {prev} s \
                     on line {prev_line}; `t` must be strictly increasing"
                )));
            }
            ts.push(t);
        }
        if let (Some(k), Some(phis)) = (slot_phi, phis.as_mut()) {
            phis.push(out[k]);
        }
        waypoints.push(p);
        lines.push(line);
    }
    if waypoints.len() < 2 {
        return Err(csv.err(format!(
            "at least two waypoints are needed, found {}",
            waypoints.len()
        )));
    }
    if let Some(line) = csv.long_row_line {
        warnings.push(format!(
            "{file}: line {line} (and maybe others) has more cells than the header; \
             the extra cells are ignored"
        ));
    }
    Ok(PathSpec {
        waypoints,
        t: ts,
        phi: phis,
        warnings,
        lines,
    })
}

/// The path resampled for the planner.
#[derive(Debug, Clone, PartialEq)]
pub struct Resampled {
    /// Sample points `[x, y]` (m, world frame) on the polyline, first and
    /// last waypoint included.
    pub points: Vec<[f64; 2]>,
    /// Arc length `s` of each sample from the first waypoint (m).
    pub s: Vec<f64>,
    /// `Some(i)` where the sample is user waypoint `i`, `None` in between.
    pub waypoint_index: Vec<Option<usize>>,
    /// Given time at each sample (s), linear in `s` between waypoints.
    pub t: Option<Vec<f64>>,
    /// Given last-link angle at each sample (rad), linear in `s` between
    /// waypoints.
    pub phi: Option<Vec<f64>>,
}

/// Resample the polyline `path` with at most `spacing` (m) between samples.
///
/// Every user waypoint is kept as a sample. Segment `i` from `P_i` to
/// `P_{i+1}`, of length `L_i = |P_{i+1} - P_i|`, is split into
/// `n_i = max(1, ceil(L_i / spacing))` equal parts:
/// `p = P_i + (k / n_i) (P_{i+1} - P_i)`, `s = s_i + (k / n_i) L_i`,
/// `k = 0..n_i`, with `s_i = sum_{j<i} L_j`. (`ceil` is taken with a relative
/// slack of 1e-9, so the part length is at most `spacing (1 + 1e-9)`.)
/// `t` and `phi`, if given, are interpolated linearly in `s` within each
/// segment. At most [`MAX_SAMPLES`] samples.
pub fn resample(path: &PathSpec, spacing: f64) -> Result<Resampled> {
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(Error::Usage(format!(
            "the resample spacing must be a finite number > 0 m, got {spacing}"
        )));
    }
    let w = &path.waypoints;
    let n_w = w.len();
    if n_w < 2 {
        return Err(Error::Usage(format!(
            "a path needs at least two waypoints, got {n_w}"
        )));
    }
    for (name, v) in [("t", &path.t), ("phi", &path.phi)] {
        if let Some(v) = v
            && v.len() != n_w
        {
            return Err(Error::Usage(format!(
                "path `{name}` has {} values for {n_w} waypoints",
                v.len()
            )));
        }
    }
    // Count first so the output is allocated once and bounded.
    let mut total: f64 = 1.0;
    for seg in w.windows(2) {
        let len = (seg[1][0] - seg[0][0]).hypot(seg[1][1] - seg[0][1]);
        total += parts(len, spacing);
        if !total.is_finite() || total > MAX_SAMPLES as f64 {
            return Err(Error::Usage(format!(
                "resampling at {spacing} m gives more than {MAX_SAMPLES} samples (the limit); \
                 use a larger spacing"
            )));
        }
    }
    let total = total as usize;
    let mut points = Vec::with_capacity(total);
    let mut s = Vec::with_capacity(total);
    let mut waypoint_index = Vec::with_capacity(total);
    let mut t = path.t.as_ref().map(|_| Vec::with_capacity(total));
    let mut phi = path.phi.as_ref().map(|_| Vec::with_capacity(total));
    let mut s_i = 0.0;
    for i in 0..n_w - 1 {
        let (a, b) = (w[i], w[i + 1]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = parts(len, spacing) as usize;
        for k in 0..n {
            let f = k as f64 / n as f64;
            points.push([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]);
            s.push(s_i + f * len);
            waypoint_index.push(if k == 0 { Some(i) } else { None });
            if let (Some(out), Some(src)) = (t.as_mut(), path.t.as_ref()) {
                out.push(src[i] + f * (src[i + 1] - src[i]));
            }
            if let (Some(out), Some(src)) = (phi.as_mut(), path.phi.as_ref()) {
                out.push(src[i] + f * (src[i + 1] - src[i]));
            }
        }
        s_i += len;
    }
    let last = n_w - 1;
    points.push(w[last]);
    s.push(s_i);
    waypoint_index.push(Some(last));
    if let (Some(out), Some(src)) = (t.as_mut(), path.t.as_ref()) {
        out.push(src[last]);
    }
    if let (Some(out), Some(src)) = (phi.as_mut(), path.phi.as_ref()) {
        out.push(src[last]);
    }
    Ok(Resampled {
        points,
        s,
        waypoint_index,
        t,
        phi,
    })
}

/// `max(1, ceil(len / spacing))` with a relative slack of 1e-9 (as f64).
fn parts(len: f64, spacing: f64) -> f64 {
    (len / spacing * (1.0 - 1e-9)).ceil().max(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<PathSpec> {
        parse_path(text.as_bytes(), "path.csv")
    }

    fn err(text: &str) -> String {
        match parse(text) {
            Ok(p) => panic!("expected an error, got {p:?}"),
            Err(e) => {
                assert_eq!(e.exit_code(), 2);
                e.to_string()
            }
        }
    }

    fn assert_has(msg: &str, frag: &str) {
        assert!(msg.contains(frag), "`{msg}` lacks `{frag}`");
    }

    #[test]
    fn reads_all_columns_comments_and_warnings() {
        let p = parse(
            "# a path\n x , y , t , phi , speed\n0, 1, 0, 0.1, 9\n\n# mid\n2, 1, 1.5, 0.2, 9\n3,4,2,0.3,9\n",
        )
        .unwrap();
        assert_eq!(p.waypoints, vec![[0.0, 1.0], [2.0, 1.0], [3.0, 4.0]]);
        assert_eq!(p.t, Some(vec![0.0, 1.5, 2.0]));
        assert_eq!(p.phi, Some(vec![0.1, 0.2, 0.3]));
        assert_eq!(p.lines, vec![3, 6, 7]);
        assert_eq!(p.warnings.len(), 1);
        assert_has(&p.warnings[0], "column `speed` is not used");
        assert_has(&p.warnings[0], "path.csv: line 2");
    }

    #[test]
    fn optional_columns_absent_and_any_order() {
        let p = parse("y,x\n1,0\n1,2\n").unwrap();
        assert_eq!(p.waypoints, vec![[0.0, 1.0], [2.0, 1.0]]);
        assert_eq!(p.t, None);
        assert_eq!(p.phi, None);
        assert!(p.warnings.is_empty());
    }

    #[test]
    fn error_no_header() {
        let e = err("0,1\n2,3\n");
        assert_has(&e, "path.csv: line 1: no header row");
    }

    #[test]
    fn error_empty_file() {
        let e = err("# only a comment\n\n");
        assert_has(&e, "path.csv: the file holds no header row");
    }

    #[test]
    fn error_missing_column() {
        let e = err("# c\nx,z\n0,1\n");
        assert_has(&e, "line 2: the header has no column `y`");
    }

    #[test]
    fn error_duplicate_column() {
        let e = err("x,y,y\n0,1,1\n1,1,1\n");
        assert_has(&e, "line 1: column `y` appears twice");
    }

    #[test]
    fn error_non_numeric_cell() {
        let e = err("x,y\n0,1\n# c\n2,abc\n");
        assert_has(&e, "path.csv: line 4, column `y`: `abc` is not a number");
    }

    #[test]
    fn error_nan_and_inf() {
        assert_has(
            &err("x,y\n0,1\nNaN,2\n"),
            "line 3, column `x`: `NaN` is not a finite",
        );
        assert_has(
            &err("x,y\n0,1\n1,-inf\n"),
            "line 3, column `y`: `-inf` is not a finite",
        );
        assert_has(&err("x,y,t\n0,1,0\n1,2,inf\n"), "line 3, column `t`");
    }

    #[test]
    fn error_missing_cell() {
        assert_has(&err("x,y\n0,1\n2\n"), "line 3, column `y`: missing value");
        assert_has(&err("x,y\n0,1\n,2\n"), "line 3, column `x`: missing value");
        assert_has(
            &err("x,y,phi\n0,1,0\n1,2, \n"),
            "line 3, column `phi`: missing value",
        );
    }

    #[test]
    fn error_repeated_waypoint_names_both_lines() {
        let e = err("x,y\n0,1\n\n0,1\n");
        assert_has(&e, "lines 2 and 4: repeated waypoint");
        // A later return to an earlier point (closed loop) is fine.
        assert!(parse("x,y\n0,0\n1,0\n0,0\n").is_ok());
    }

    #[test]
    fn error_non_increasing_t() {
        let e = err("x,y,t\n0,0,0\n1,0,1\n2,0,1\n");
        assert_has(
            &e,
            "line 4, column `t`: t = 1 s is not greater than t = 1 s on line 3",
        );
        assert_has(&err("x,y,t\n0,0,2\n1,0,1\n"), "line 3, column `t`");
    }

    #[test]
    fn error_too_few_waypoints() {
        assert_has(
            &err("x,y\n0,0\n"),
            "at least two waypoints are needed, found 1",
        );
        assert_has(&err("x,y\n"), "found 0");
    }

    #[test]
    fn error_row_limit() {
        let text = "x,y\n0,0\n1,0\n2,0\n3,0\n";
        assert!(parse_path_limited(text.as_bytes(), "path.csv", 4).is_ok());
        let e = parse_path_limited(text.as_bytes(), "path.csv", 3)
            .unwrap_err()
            .to_string();
        assert_has(&e, "line 5: more than 3 data rows (the limit)");
    }

    #[test]
    fn error_bad_utf8_names_line() {
        let bytes = b"x,y\n0,0\n1,\xff\n";
        let e = parse_path(&bytes[..], "path.csv").unwrap_err().to_string();
        assert_has(&e, "path.csv: line 3");
    }

    #[test]
    fn warns_on_extra_cells() {
        let p = parse("x,y\n0,0\n1,0,7\n").unwrap();
        assert_has(&p.warnings[0], "line 3 (and maybe others) has more cells");
    }

    fn spec(w: &[[f64; 2]]) -> PathSpec {
        PathSpec {
            waypoints: w.to_vec(),
            t: None,
            phi: None,
            warnings: vec![],
            lines: (1..=w.len() as u64).collect(),
        }
    }

    #[test]
    fn resample_keeps_waypoints_bounds_spacing_and_stays_on_segments() {
        let w = [
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 0.35],
            [-2.0, 4.0],
            [-2.05, 4.0],
        ];
        let spacing = 0.1;
        let r = resample(&spec(&w), spacing).unwrap();
        // Waypoints kept, in order, flagged.
        let flagged: Vec<(usize, usize)> = r
            .waypoint_index
            .iter()
            .enumerate()
            .filter_map(|(k, i)| i.map(|i| (k, i)))
            .collect();
        assert_eq!(flagged.len(), w.len());
        for (j, &(k, i)) in flagged.iter().enumerate() {
            assert_eq!(i, j);
            assert_eq!(r.points[k], w[i]);
        }
        // Expected part counts: ceil(1/0.1)=10, ceil(0.35/0.1)=4,
        // ceil(hypot(3,3.65)/0.1)=48, ceil(0.05/0.1)=1.
        let seg_len = [1.0f64, 0.35, 3.0f64.hypot(3.65), 0.05];
        let n: Vec<usize> = flagged.windows(2).map(|f| f[1].0 - f[0].0).collect();
        assert_eq!(n, vec![10, 4, 48, 1]);
        let total: f64 = seg_len.iter().sum();
        assert!((r.s.last().unwrap() - total).abs() < 1e-12);
        for k in 1..r.points.len() {
            let d =
                (r.points[k][0] - r.points[k - 1][0]).hypot(r.points[k][1] - r.points[k - 1][1]);
            assert!(d <= spacing * (1.0 + 1e-9), "gap {d} at {k}");
            assert!(d > 0.0);
            assert!(
                (r.s[k] - r.s[k - 1] - d).abs() < 1e-12,
                "s increment at {k}"
            );
        }
        // Every sample lies on its segment: cross product with the segment
        // direction vanishes and the parameter is in [0, 1].
        for (j, f) in flagged.windows(2).enumerate() {
            let (a, b) = (w[j], w[j + 1]);
            for p in &r.points[f[0].0..=f[1].0] {
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let cross = dx * (p[1] - a[1]) - dy * (p[0] - a[0]);
                let u = (dx * (p[0] - a[0]) + dy * (p[1] - a[1])) / (dx * dx + dy * dy);
                assert!(cross.abs() < 1e-12, "off segment {j}: {p:?}");
                assert!((-1e-12..=1.0 + 1e-12).contains(&u));
            }
        }
    }

    #[test]
    fn resample_exact_multiple_is_not_split_further() {
        let r = resample(&spec(&[[0.0, 0.0], [10.0, 0.0]]), 0.1).unwrap();
        assert_eq!(r.points.len(), 101);
        assert!((r.points[37][0] - 3.7).abs() < 1e-12);
    }

    #[test]
    fn resample_interpolates_t_and_phi_linearly_in_s() {
        let mut p = spec(&[[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]]);
        p.t = Some(vec![1.0, 3.0, 9.0]);
        p.phi = Some(vec![0.0, 1.0, -1.0]);
        let r = resample(&p, 1.0).unwrap();
        assert_eq!(r.points.len(), 8);
        let t = r.t.unwrap();
        let phi = r.phi.unwrap();
        for k in 0..r.points.len() {
            let s = r.s[k];
            let (te, pe) = if s <= 4.0 {
                (1.0 + 0.5 * s, s / 4.0)
            } else {
                (3.0 + 2.0 * (s - 4.0), 1.0 - 2.0 * (s - 4.0) / 3.0)
            };
            assert!((t[k] - te).abs() < 1e-12, "t at s={s}");
            assert!((phi[k] - pe).abs() < 1e-12, "phi at s={s}");
        }
    }

    #[test]
    fn resample_rejects_bad_spacing_and_sample_explosion() {
        let p = spec(&[[0.0, 0.0], [1.0, 0.0]]);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(resample(&p, bad).is_err());
        }
        let e = resample(&p, 1e-9).unwrap_err().to_string();
        assert_has(&e, "more than 10000000 samples");
    }
}
