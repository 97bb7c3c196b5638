//! Comparing two tip tracks (interface.md `compare`): simulated against
//! planned, two codes against each other, or a measured track from a real
//! boom against a simulation.

use std::io::Read;
use std::path::Path;

use crate::io::NumericCsv;
use crate::{Error, Result};

/// Largest number of rows read from a track file.
pub const MAX_TRACK_ROWS: usize = 10_000_000;

/// A tip track: positions (m, world frame of model.md section 1) at
/// strictly increasing times (s).
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Where the track came from (file name), for messages.
    pub source: String,
    /// Time (s), strictly increasing.
    pub t: Vec<f64>,
    /// Tip x (m).
    pub x: Vec<f64>,
    /// Tip y (m).
    pub y: Vec<f64>,
}

/// Read a track from a CSV file with columns `t, tip_x, tip_y` or `t, x, y`
/// (`tip_x`/`tip_y` win when both pairs are present, as in `sim.csv`; other
/// columns are ignored). Same rules and messages as `path.csv`: header row,
/// `#` comments, finite numbers, `t` strictly increasing, at least two rows.
pub fn read_track(path: &Path) -> Result<Track> {
    let f = crate::io::open_regular(path)?;
    parse_track(f, &path.display().to_string())
}

/// [`read_track`] from any reader, named `file` in messages.
pub fn parse_track<R: Read>(reader: R, file: &str) -> Result<Track> {
    let mut csv = NumericCsv::open(reader, file, MAX_TRACK_ROWS)?;
    let expected = "t,tip_x,tip_y` or `t,x,y";
    let it = csv.require("t", expected)?;
    let (ix, iy, nx, ny) = match (csv.column("tip_x")?, csv.column("tip_y")?) {
        (Some(ix), Some(iy)) => (ix, iy, "tip_x", "tip_y"),
        _ => (
            csv.require("x", expected)?,
            csv.require("y", expected)?,
            "x",
            "y",
        ),
    };
    let cols = [(it, "t"), (ix, nx), (iy, ny)];
    let mut out = [0.0; 3];
    let (mut t, mut x, mut y) = (Vec::new(), Vec::new(), Vec::new());
    let mut prev_line = 0;
    while let Some(line) = csv.next_row(&cols, &mut out)? {
        if let Some(&prev) = t.last()
            && out[0] <= prev
        {
            return Err(csv.err(format!(
                "line {line}, column `t`: t = {} s is not greater than t = {prev} s on line \
                 {prev_line}; `t` must be strictly increasing",
                out[0]
            )));
        }
        t.push(out[0]);
        x.push(out[1]);
        y.push(out[2]);
        prev_line = line;
    }
    if t.len() < 2 {
        return Err(csv.err(format!("at least two rows are needed, found {}", t.len())));
    }
    Ok(Track {
        source: file.to_string(),
        t,
        x,
        y,
    })
}

/// Result of [`compare`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// Largest distance between the tracks over the common span (m).
    pub max_m: f64,
    /// Root mean square distance over the common span, time-weighted (m).
    pub rms_m: f64,
    /// Time of the largest distance (s).
    pub t_of_max_s: f64,
    /// Common time span `[t0, t1]` (s).
    pub common_span: [f64; 2],
    /// Number of comparison instants: the union of both time grids within
    /// the common span, its ends included.
    pub samples: usize,
}

/// Linear interpolation of a track at `t`, `cursor` the index of the last
/// sample at or before `t` (advanced monotonically by the caller).
fn at(tr: &Track, cursor: &mut usize, t: f64) -> [f64; 2] {
    let n = tr.t.len();
    while *cursor + 1 < n && tr.t[*cursor + 1] <= t {
        *cursor += 1;
    }
    let i = *cursor;
    if i + 1 >= n {
        return [tr.x[n - 1], tr.y[n - 1]];
    }
    let f = ((t - tr.t[i]) / (tr.t[i + 1] - tr.t[i])).clamp(0.0, 1.0);
    [
        tr.x[i] + f * (tr.x[i + 1] - tr.x[i]),
        tr.y[i] + f * (tr.y[i + 1] - tr.y[i]),
    ]
}

/// Check what [`compare`] relies on: equal lengths, at least two samples,
/// finite values, strictly increasing time.
fn validate(tr: &Track) -> Result<()> {
    let n = tr.t.len();
    if tr.x.len() != n || tr.y.len() != n {
        return Err(Error::input(
            &tr.source,
            "t, x and y have different lengths",
        ));
    }
    if n < 2 {
        return Err(Error::input(
            &tr.source,
            "a track needs at least two samples",
        ));
    }
    for k in 0..n {
        if !(tr.t[k].is_finite() && tr.x[k].is_finite() && tr.y[k].is_finite()) {
            return Err(Error::input(
                &tr.source,
                format!("sample {k} is not finite"),
            ));
        }
        if k > 0 && tr.t[k] <= tr.t[k - 1] {
            return Err(Error::input(
                &tr.source,
                format!("time is not strictly increasing at sample {k}"),
            ));
        }
    }
    Ok(())
}

/// Distance between two tip tracks over their common time span.
///
/// Both tracks are taken as piecewise linear in time between their samples,
/// `a(t)` and `b(t)`, compared on `[t0, t1] = [max(a.t_0, b.t_0),
/// min(a.t_end, b.t_end)]` (error when it is empty or a single instant). On
/// the union `tau_0 = t0 < tau_1 < .. < tau_K = t1` of both time grids within
/// the span, the difference `e(t) = a(t) - b(t)` is linear on every
/// `[tau_k, tau_k+1]`, hence:
///
/// - `max_m = max_k |e(tau_k)|` is the exact maximum of `|e(t)|` (a convex
///   function on each interval peaks at an end);
/// - `rms_m = sqrt( (1 / (t1 - t0)) * integral_{t0}^{t1} |e(t)|^2 dt )`, the
///   time-weighted RMS, with the integral over each interval taken exactly:
///   `integral |e|^2 dt = h (|e_k|^2 + e_k . e_k+1 + |e_k+1|^2) / 3`,
///   `h = tau_k+1 - tau_k` (the trapezoid rule would overestimate it for
///   curved `|e|^2`). Uneven sampling therefore does not bias the RMS.
///
/// O(len a + len b), no allocation.
pub fn compare(a: &Track, b: &Track) -> Result<Comparison> {
    validate(a)?;
    validate(b)?;
    let (na, nb) = (a.t.len(), b.t.len());
    let t0 = a.t[0].max(b.t[0]);
    let t1 = a.t[na - 1].min(b.t[nb - 1]);
    if t1 <= t0 {
        return Err(Error::input(
            format!("{} and {}", a.source, b.source),
            format!(
                "the time spans do not overlap: [{}, {}] s and [{}, {}] s",
                a.t[0],
                a.t[na - 1],
                b.t[0],
                b.t[nb - 1]
            ),
        ));
    }
    // Merge cursors: next grid index of each track strictly after `tau`.
    let (mut ia, mut ib) = (0usize, 0usize);
    let (mut ca, mut cb) = (0usize, 0usize);
    let mut tau = t0;
    let mut e_prev = {
        let (pa, pb) = (at(a, &mut ca, tau), at(b, &mut cb, tau));
        [pa[0] - pb[0], pa[1] - pb[1]]
    };
    let mut max_m = e_prev[0].hypot(e_prev[1]);
    let mut t_of_max_s = tau;
    let mut integral = 0.0;
    let mut samples = 1usize;
    while tau < t1 {
        while ia < na && a.t[ia] <= tau {
            ia += 1;
        }
        while ib < nb && b.t[ib] <= tau {
            ib += 1;
        }
        let next_a = if ia < na { a.t[ia] } else { f64::INFINITY };
        let next_b = if ib < nb { b.t[ib] } else { f64::INFINITY };
        let next = next_a.min(next_b).min(t1);
        let (pa, pb) = (at(a, &mut ca, next), at(b, &mut cb, next));
        let e = [pa[0] - pb[0], pa[1] - pb[1]];
        let h = next - tau;
        integral += h
            * (e_prev[0] * e_prev[0]
                + e_prev[1] * e_prev[1]
                + e_prev[0] * e[0]
                + e_prev[1] * e[1]
                + e[0] * e[0]
                + e[1] * e[1])
            / 3.0;
        let d = e[0].hypot(e[1]);
        if d > max_m {
            max_m = d;
            t_of_max_s = next;
        }
        e_prev = e;
        tau = next;
        samples += 1;
    }
    let rms_m = (integral / (t1 - t0)).max(0.0).sqrt();
    Ok(Comparison {
        max_m,
        rms_m,
        t_of_max_s,
        common_span: [t0, t1],
        samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn track(t: Vec<f64>, f: impl Fn(f64) -> [f64; 2]) -> Track {
        let (x, y) = t.iter().map(|&t| f(t)).map(|p| (p[0], p[1])).unzip();
        Track {
            source: "test".into(),
            t,
            x,
            y,
        }
    }

    fn grid(t0: f64, dt: f64, n: usize) -> Vec<f64> {
        (0..n).map(|k| t0 + dt * k as f64).collect()
    }

    #[test]
    fn constant_offset_gives_max_equal_rms_equal_offset() {
        let a = track(grid(0.0, 0.013, 800), |t| {
            [3.0 * t.cos(), 2.0 + (2.0 * t).sin()]
        });
        let off = [0.03, -0.04];
        // Same curve on another grid (linear in t so interpolation is exact),
        // use a linear motion to keep interpolation of both exact.
        let lin = |t: f64| [1.0 + 0.5 * t, 2.0 - 0.25 * t];
        let a_lin = track(grid(0.0, 0.013, 800), lin);
        let b_lin = track(grid(-1.0, 0.0071, 2000), |t| {
            let p = lin(t);
            [p[0] + off[0], p[1] + off[1]]
        });
        let c = compare(&a_lin, &b_lin).unwrap();
        assert!((c.max_m - 0.05).abs() < 1e-12, "{c:?}");
        assert!((c.rms_m - 0.05).abs() < 1e-12, "{c:?}");
        assert_eq!(c.common_span[0], 0.0);
        assert!((c.common_span[1] - 0.013 * 799.0).abs() < 1e-12);
        // Same grid, curved track: offset exact at every sample.
        let b = track(a.t.clone(), |t| {
            [3.0 * t.cos() + off[0], 2.0 + (2.0 * t).sin() + off[1]]
        });
        let c = compare(&a, &b).unwrap();
        assert!((c.max_m - 0.05).abs() < 1e-12);
        assert!((c.rms_m - 0.05).abs() < 1e-12);
        assert_eq!(c.samples, 800);
    }

    #[test]
    fn rms_integral_is_exact_for_linear_error() {
        // e(t) = (t, 0) on [0, 1] from two samples: RMS = 1/sqrt(3)
        // (the trapezoid rule on |e|^2 would give 1/sqrt(2)).
        let a = track(vec![0.0, 1.0], |t| [t, 0.0]);
        let b = track(vec![0.0, 1.0], |_| [0.0, 0.0]);
        let c = compare(&a, &b).unwrap();
        assert!((c.rms_m - 1.0 / 3f64.sqrt()).abs() < 1e-15);
        assert_eq!(c.max_m, 1.0);
        assert_eq!(c.t_of_max_s, 1.0);
        assert_eq!(c.samples, 2);
    }

    #[test]
    fn union_grid_finds_peak_between_samples_of_one_track() {
        // a has a spike at t = 0.5 that b's grid does not sample.
        let a = track(vec![0.0, 0.5, 1.0], |t| {
            [0.0, if t == 0.5 { 1.0 } else { 0.0 }]
        });
        let b = track(vec![0.0, 1.0], |_| [0.0, 0.0]);
        let c = compare(&a, &b).unwrap();
        assert_eq!(c.max_m, 1.0);
        assert_eq!(c.t_of_max_s, 0.5);
        assert_eq!(c.samples, 3);
        // |e| is a tent: integral of e^2 = 1/3, RMS = 1/sqrt(3).
        assert!((c.rms_m - 1.0 / 3f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn time_shifted_sine_matches_closed_form() {
        // a: y = A sin(w t), b: y = A sin(w (t - tau)).
        // |a - b| = 2 A |sin(w tau / 2)| |cos(w t - w tau / 2)|:
        // max = 2 A sin(w tau / 2), at w t - w tau / 2 = k pi; over whole
        // periods RMS = max / sqrt(2).
        let (amp, w, tau) = (0.8, 2.0 * PI, 0.1);
        let a = track(grid(0.0, 1e-3, 4001), |t| [1.0, amp * (w * t).sin()]);
        let b = track(grid(-0.5, 7e-4, 7000), |t| {
            [1.0, amp * (w * (t - tau)).sin()]
        });
        let c = compare(&a, &b).unwrap();
        assert_eq!(c.common_span, [0.0, 4.0]);
        let max = 2.0 * amp * (w * tau / 2.0).sin();
        // Linear interpolation error <= A w^2 dt^2 / 8 per track, ~ 4e-6.
        assert!((c.max_m - max).abs() < 1e-5, "{} vs {max}", c.max_m);
        assert!((c.rms_m - max / 2f64.sqrt()).abs() < 1e-5, "{} vs", c.rms_m);
        // Peaks at t = tau/2 + k/2.
        let phase = (c.t_of_max_s - tau / 2.0).rem_euclid(0.5);
        assert!(phase.min(0.5 - phase) < 2e-3, "t_of_max {}", c.t_of_max_s);
        // Union grid size: all of a (4001) plus b's samples strictly inside
        // (0, 4) not equal to a's.
        assert!(c.samples > 4001 + 5000);
    }

    #[test]
    fn disjoint_spans_are_an_error() {
        let a = track(vec![0.0, 1.0], |_| [0.0, 0.0]);
        let b = track(vec![1.0, 2.0], |_| [0.0, 0.0]);
        let e = compare(&a, &b).unwrap_err().to_string();
        assert!(e.contains("do not overlap"), "{e}");
        let b = track(vec![2.0, 3.0], |_| [0.0, 0.0]);
        assert!(compare(&a, &b).is_err());
    }

    #[test]
    fn reads_both_column_conventions() {
        let t = parse_track(
            "# sim\nt,plan_tip_x,tip_x,tip_y,x\n0,9,1,2,7\n0.5,9,3,4,7\n".as_bytes(),
            "sim.csv",
        )
        .unwrap();
        assert_eq!(
            (t.t, t.x, t.y),
            (vec![0.0, 0.5], vec![1.0, 3.0], vec![2.0, 4.0])
        );
        let t = parse_track("y , x , t\n2,1,0\n4,3,1\n".as_bytes(), "m.csv").unwrap();
        assert_eq!((t.x, t.y), (vec![1.0, 3.0], vec![2.0, 4.0]));
    }

    #[test]
    fn track_errors_name_line_and_column() {
        let e = |s: &str| parse_track(s.as_bytes(), "m.csv").unwrap_err().to_string();
        assert!(e("t,tip_x\n0,1\n").contains("m.csv: line 1: the header has no column `x`"));
        assert!(e("t,x,y\n0,1,2\n\n1,1,zz\n").contains("line 4, column `y`: `zz` is not a number"));
        assert!(e("t,x,y\n0,1,2\n0,1,2\n").contains("line 3, column `t`: t = 0 s is not greater"));
        assert!(e("t,x,y\n0,1,2\n").contains("at least two rows"));
        assert!(e("t,x,y\n0,1,2\n1,nan,2\n").contains("line 3, column `x`"));
    }
}
