//! The tip path: reading `path.csv` (interface.md "path.csv") and resampling
//! the polyline for the planner.
//!
//! Frame: the boom plane, `x` horizontal (m), `y` up (m), the same world frame
//! as `base` and `ground_y` in `boom.toml` (model.md section 1). `t` is in s,
//! `phi` is the absolute angle of the last link in rad, measured from the
//! world `x` axis, counter-clockwise positive.

use std::io::Read;
use std::path::Path;
use std::sync::Arc;

use crate::io::NumericCsv;
use crate::{Error, Result};

/// Largest number of waypoint rows accepted in `path.csv`.
pub const MAX_ROWS: usize = 1_000_000;

/// Largest number of samples [`resample`] produces. The planner keeps a few
/// kB per sample (poses, sensitivities, the time law's grid), so this keeps a
/// run within a few hundred MB.
pub const MAX_SAMPLES: usize = 200_000;

/// The error of a path whose resampling at `spacing` (m) would exceed
/// [`MAX_SAMPLES`].
fn too_many_samples(spacing: f64) -> Error {
    Error::Usage(format!(
        "`[planner] resample = {} m` gives more than {MAX_SAMPLES} samples along \
         the path (the limit, about {} MB for the planner); use a larger spacing",
        fmt_num(spacing),
        MAX_SAMPLES * SAMPLE_BYTES / 1_000_000
    ))
}

/// Waypoints closer than this (m) to the previous kept one are merged into it
/// (digitised paths are full of them; a 1 mm segment would make the time law's
/// grid and the planner's differences ill-posed).
pub const MERGE_M: f64 = 1e-3;

/// Interior waypoints within this distance (m) of the chord of their run are
/// dropped: a collinear run is resampled as one segment.
pub const COLLINEAR_M: f64 = 1e-3;

/// Default `[planner] jog_blend` (m, [`crate::config::defaults::JOG_BLEND`]):
/// corners joined by segments shorter than twice this are a jog, smoothed
/// as one curve reaching this far along the segments before and after it
/// (see [`resample_rounded`]).
pub const JOG_M: f64 = crate::config::defaults::JOG_BLEND;

/// Rounding length (m) of a lone corner in the tests.
#[cfg(test)]
const BLEND_M: f64 = 0.1;

/// Corners turning by more than this (rad, 120 deg) are left sharp (the path
/// nearly reverses there and the motion stops at the waypoint anyway).
pub const BLEND_MAX_TURN: f64 = 2.0 * std::f64::consts::FRAC_PI_3;

/// Largest coordinate accepted (m): a boom reaches tens of metres.
pub const MAX_COORD_M: f64 = 1e4;

/// Longest run of waypoints tested for collinearity at once (bounds the work
/// at `O(rows * MAX_RUN)`).
const MAX_RUN: usize = 64;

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
    let f = crate::io::open_regular(path)?;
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

    let given = if slot_t.is_some() { "t" } else { "phi" };
    let mut merged: Vec<(u64, u64, f64)> = Vec::new();
    while let Some(line) = csv.next_row(&cols, out)? {
        let p = [out[0], out[1]];
        for (v, name) in [(p[0], "x"), (p[1], "y")] {
            if v.abs() > MAX_COORD_M {
                return Err(csv.err(format!(
                    "line {line}, column `{name}`: {name} = {} m is farther than {} m from \
                     the base frame's origin; a boom reaches tens of metres",
                    fmt_num(v),
                    fmt_num(MAX_COORD_M)
                )));
            }
        }
        if let (Some(prev), Some(&prev_line)) = (waypoints.last(), lines.last()) {
            let len = (p[0] - prev[0]).hypot(p[1] - prev[1]);
            if len <= MERGE_M {
                if slot_t.is_some() || slot_phi.is_some() {
                    return Err(csv.err(format!(
                        "lines {prev_line} and {line}: waypoints {} m apart (closer than \
                         {} m) cannot be merged because the file gives `{given}`; \
                         remove one of them",
                        fmt_num(len),
                        fmt_num(MERGE_M)
                    )));
                }
                merged.push((prev_line, line, len));
                continue;
            }
        }
        if let (Some(k), Some(ts)) = (slot_t, ts.as_mut()) {
            let t = out[k];
            if let (Some(&prev), Some(&prev_line)) = (ts.last(), lines.last())
                && t <= prev
            {
                return Err(csv.err(format!(
                    "line {line}, column `t`: t = {} s is not greater than t = {} s \
                     on line {prev_line}; `t` must be strictly increasing",
                    fmt_num(t),
                    fmt_num(prev)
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
    for (k, &(a, b, d)) in merged.iter().enumerate() {
        if k == 5 {
            warnings.push(format!(
                "{file}: {} more waypoints merged the same way",
                merged.len() - 5
            ));
            break;
        }
        warnings.push(format!(
            "{file}: line {b} merged into line {a}: the waypoints are {} m apart \
             (closer than {} m)",
            fmt_num(d),
            fmt_num(MERGE_M)
        ));
    }
    if waypoints.len() < 2 {
        return Err(csv.err(format!(
            "at least two waypoints are needed, found {}{}",
            waypoints.len(),
            if merged.is_empty() {
                String::new()
            } else {
                format!(
                    " after merging waypoints closer than {} m",
                    fmt_num(MERGE_M)
                )
            }
        )));
    }
    if ts.is_none() && phis.is_none() {
        drop_collinear(&mut waypoints, &mut lines);
    }
    Ok(PathSpec {
        waypoints,
        t: ts,
        phi: phis,
        warnings,
        lines,
    })
}

/// Drop interior waypoints that lie within [`COLLINEAR_M`] of the chord of
/// their run (and progress along it), so a straight run is one segment.
fn drop_collinear(w: &mut Vec<[f64; 2]>, lines: &mut Vec<u64>) {
    let n = w.len();
    let mut keep = vec![true; n];
    let mut i = 0;
    while i + 1 < n {
        // Extend the run i..=j while every point between lies on the chord.
        let mut j = i + 1;
        while j + 1 < n && j + 1 - i <= MAX_RUN && on_chord(&w[i..=j + 1]) {
            j += 1;
        }
        for k in i + 1..j {
            keep[k] = false;
        }
        i = j;
    }
    let mut k = 0;
    w.retain(|_| {
        k += 1;
        keep[k - 1]
    });
    let mut k = 0;
    lines.retain(|_| {
        k += 1;
        keep[k - 1]
    });
}

/// Whether the interior points of `run` lie within [`COLLINEAR_M`] of the
/// chord from its first to its last point, in increasing order along it.
fn on_chord(run: &[[f64; 2]]) -> bool {
    let (a, b) = (run[0], run[run.len() - 1]);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    if len <= MERGE_M {
        return false;
    }
    let (ux, uy) = (dx / len, dy / len);
    let mut last = 0.0;
    run[1..run.len() - 1].iter().all(|p| {
        let (px, py) = (p[0] - a[0], p[1] - a[1]);
        let along = px * ux + py * uy;
        let off = (px * uy - py * ux).abs();
        let ok = off <= COLLINEAR_M && along > last && along < len;
        last = along;
        ok
    })
}

/// A number for a message: at most 6 significant digits, no trailing zeros
/// (`0.1`, `1e+308`, `2.5e-07`).
pub fn fmt_num(v: f64) -> String {
    crate::error::fmt_num(v)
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
    /// The path the samples lie on, as a function of `s`
    /// ([`PathCurve::at`]): a sample inserted between two others is put on
    /// it, not on their chord.
    pub curve: Arc<PathCurve>,
}

/// One piece of a [`PathCurve`]: a straight piece from `a` along the unit
/// vector `u`, or a rounded corner.
#[derive(Debug, Clone, PartialEq)]
enum Shape {
    Line { a: [f64; 2], u: [f64; 2] },
    Curve(Blend),
}

/// The resampled path itself, straight pieces and blends by arc length:
/// piece `k` starts at `s0_k` (m) and is `len_k` long; its point at `s` is
/// `a + (s - s0) u` on a straight piece and [`Blend`]'s point at the
/// fraction `(s - s0) / len` of its arc length on a blend, the same
/// parametrisation the samples of [`resample_rounded`] were placed by, so
/// the curve passes through every sample at its `s`.
#[derive(Debug, Clone, PartialEq)]
pub struct PathCurve {
    /// The first waypoint (m): the curve of a path without length.
    start: [f64; 2],
    /// `(s0, len, shape)` per piece, `s0` ascending.
    pieces: Vec<(f64, f64, Shape)>,
}

impl PathCurve {
    /// The polyline through `points` (m), `s` its chord lengths: the curve
    /// of samples given without one.
    pub fn polyline(points: &[[f64; 2]]) -> Self {
        let mut s0 = 0.0;
        let mut pieces = Vec::new();
        for p in points.windows(2) {
            let len = (p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1]);
            if len > 0.0 {
                pieces.push((
                    s0,
                    len,
                    Shape::Line {
                        a: p[0],
                        u: unit(p[0], p[1], len),
                    },
                ));
            }
            s0 += len;
        }
        Self {
            start: points.first().copied().unwrap_or([0.0; 2]),
            pieces,
        }
    }

    /// The point (m) at arc length `s` (m; clamped to the path).
    pub fn at(&self, s: f64) -> [f64; 2] {
        let k = self.pieces.partition_point(|p| p.0 <= s);
        let Some((s0, len, shape)) = self.pieces.get(k.saturating_sub(1)) else {
            return self.start;
        };
        let f = ((s - s0) / len).clamp(0.0, 1.0);
        match shape {
            Shape::Line { a, u } => [a[0] + f * len * u[0], a[1] + f * len * u[1]],
            Shape::Curve(b) => b.at_arc(f).0,
        }
    }
}

/// How corners are rounded by [`resample_rounded`] (m; 0: off).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rounding {
    /// `[planner] corner_blend`: a lone corner is rounded over this length
    /// on each side.
    pub corner_m: f64,
    /// `[planner] jog_blend`: a jog (corners joined by segments shorter
    /// than `2 jog_m`) is replaced by one curve reaching this far along the
    /// segments before and after it.
    pub jog_m: f64,
    /// [`ROUND_SHARE`] of `[planner] path_tolerance`: a lone corner turning
    /// by at most [`SMALL_TURN`] (where `corner_m` is 0) is rounded over as
    /// much of its segments as keeps the curve within this distance of the
    /// corner, a jog's curve is kept only if it stays this close to the
    /// polyline it replaces, and the samples' chords stay within a quarter
    /// of it of the curves.
    pub small_turn_m: f64,
}

impl Rounding {
    /// The boom file's `[planner] corner_blend`, `jog_blend` and
    /// [`ROUND_SHARE`] of its `path_tolerance`.
    pub fn from_spec(planner: &crate::config::PlannerSpec) -> Self {
        Self {
            corner_m: planner.corner_blend,
            jog_m: planner.jog_blend,
            small_turn_m: ROUND_SHARE * planner.path_tolerance,
        }
    }
}

/// Share of `[planner] path_tolerance` the simplification of [`condition`]
/// takes: every waypoint within it of the kept polyline.
pub const SIMPLIFY_SHARE: f64 = 0.5;

/// Share of `[planner] path_tolerance` the rounding of the kept polyline
/// takes ([`Rounding::small_turn_m`]); a quarter of it again bounds the
/// samples' chords across the curves, so the three add up to the
/// tolerance.
pub const ROUND_SHARE: f64 = 0.4;

/// Turns of at most this (rad, 30 deg) are small: what a digitised curve
/// or a straight line's noise leaves at a waypoint after [`condition`]; they
/// are rounded within the tolerance ([`Rounding::small_turn_m`]). Larger
/// turns are corners of the drawn path and keep the corner logic of
/// [`resample_rounded`].
pub const SMALL_TURN: f64 = std::f64::consts::FRAC_PI_6;

/// Distance (m) from the corner `P` to the quintic blend of
/// [`resample_rounded`] over `d` on each side of a turn by `theta`: the
/// blend's middle, `p(1/2) - P = 0.1875 d (u_out - u_in)`, is
/// `0.375 d sin(theta / 2)` from `P`.
fn blend_offset(d: f64, theta: f64) -> f64 {
    0.375 * d * (0.5 * theta).sin()
}

/// The path made fit for planning within `tolerance` (m, `[planner]
/// path_tolerance`) of every waypoint: the waypoints are simplified
/// (Douglas-Peucker) so that every waypoint lies within [`SIMPLIFY_SHARE`]
/// of `tolerance` of
/// the kept polyline, which keeps its first and last waypoint and, of the
/// others, only those that the shape needs (the corners of the drawn path,
/// points of a curve that far apart in sagitta); digitiser noise inside the
/// band goes. The simplification runs first on the [`smoothed`] waypoints
/// (its kept vertices then the smoothed points, so an outlier of the noise
/// does not become a corner), and is taken if every file waypoint is within
/// the budget [`raw_within`] checks; else it runs on the file's waypoints
/// as they are: a lone waypoint off the line by more than the budget is
/// followed (far enough to bring it within the simplification's share),
/// not cut. [`resample_rounded`] then rounds the small turns left within
/// the rest ([`Rounding::small_turn_m`]). A path with `t`
/// or `phi` (its timing or poses belong to each waypoint), a `tolerance` of
/// 0 or two waypoints are returned as they are.
pub fn condition(path: &PathSpec, tolerance: f64) -> PathSpec {
    let n = path.waypoints.len();
    if tolerance.is_nan() || tolerance <= 0.0 || path.t.is_some() || path.phi.is_some() || n < 3 {
        return path.clone();
    }
    let eps = SIMPLIFY_SHARE * tolerance;
    // First on the smoothed waypoints, kept only if every file waypoint is
    // then within the tolerance's budget; else on the file's own.
    let smooth = smoothed(
        &path.waypoints,
        SMOOTH_HALF_WINDOW * tolerance,
        RAW_SHARE * tolerance,
        SMOOTH_SHARE * tolerance,
    );
    let (keep, pts) = simplify_smoothed(&path.waypoints, &smooth, eps, tolerance);
    let (keep, pts) = if raw_within(&path.waypoints, &pts, &keep, tolerance) {
        (keep, pts)
    } else {
        (simplify(&path.waypoints, eps), path.waypoints.clone())
    };
    PathSpec {
        waypoints: keep.iter().map(|&k| pts[k]).collect(),
        t: None,
        phi: None,
        warnings: path.warnings.clone(),
        lines: keep.iter().map(|&k| path.lines[k]).collect(),
    }
}

/// Share of `[planner] path_tolerance` the first and last waypoint may
/// move when [`condition`] smooths the waypoints before simplifying them
/// (the motion starts and ends within it of them); the others may move by
/// [`RAW_SHARE`] of it.
pub const SMOOTH_SHARE: f64 = 0.4;

/// Half the arc length of the moving average of [`smoothed`], in
/// `[planner] path_tolerance`s (0.2 m for 0.02 m).
pub const SMOOTH_HALF_WINDOW: f64 = 10.0;

/// Each interior waypoint moved onto the least-squares line of the
/// polyline over the arc `half` (m) either side of it (the window shifted,
/// not shrunk, near the ends, where it holds the first or last `2 half`),
/// but by at most `limit` (m), the first and last by at most `end_limit`;
/// a waypoint at a corner of the drawn path: where the chords of
/// the polyline over `half` of arc before and after it turn by more than
/// [`SMALL_TURN`] (not judged within `half / 2` of an end, where a chord is
/// too short to tell noise from a turn). The chords, not the waypoint's
/// own turn, judge the corner: waypoints digitised about as far apart as
/// the noise turn by tens of degrees each, while a chord `half` long turns
/// by about `sigma / half` (under 2 deg for 5 mm over 0.2 m) on a line and
/// by the drawn turn at a corner. The fit is over the polyline, not its
/// vertices, so the collinear waypoints the reader drops do not weigh the
/// outliers it keeps, and a waypoint moves across the line only, not along
/// it. Digitiser noise of a few sigma leaves the smoothed points within the
/// simplification's band of the drawn line, so its outliers are not kept as
/// vertices: `limit` must let an outlier of the noise reach the line (an
/// 18 mm one moved by 8 mm stays 10 mm off it, at the band's edge, and the
/// vertex kept there tilts the segments either side, so that others go
/// beyond the band in turn: 12 vertices on the 14 m slab line every 0.02 m
/// with 5 mm of noise). The polyline's moments are summed once, so each waypoint
/// costs `O(log n)`.
fn smoothed(w: &[[f64; 2]], half: f64, limit: f64, end_limit: f64) -> Vec<[f64; 2]> {
    let n = w.len();
    let mut s = vec![0.0; n];
    for k in 1..n {
        s[k] = s[k - 1] + (w[k][0] - w[k - 1][0]).hypot(w[k][1] - w[k - 1][1]);
    }
    let total = s[n - 1];
    // Coordinates from the first waypoint (the moments' sums stay small).
    let o = w[0];
    let rel = |p: [f64; 2]| [p[0] - o[0], p[1] - o[1]];
    let at = |j: usize, x: f64| {
        let f = (x - s[j]) / (s[j + 1] - s[j]);
        [
            w[j][0] + f * (w[j + 1][0] - w[j][0]),
            w[j][1] + f * (w[j + 1][1] - w[j][1]),
        ]
    };
    // The polyline's point at arc length `x` (clamped to its ends) and the
    // segment it lies on.
    let locate = |x: f64| {
        let j = s.partition_point(|&v| v <= x).clamp(1, n - 1) - 1;
        (j, at(j, x.clamp(0.0, total)))
    };
    // Moments `[l, int x, int y, int x^2, int xy, int y^2]` (ds) of the
    // straight piece from `p` to `q`, `l` long.
    let moments = |p: [f64; 2], q: [f64; 2], l: f64| {
        let (p, q) = (rel(p), rel(q));
        [
            l,
            0.5 * l * (p[0] + q[0]),
            0.5 * l * (p[1] + q[1]),
            l / 3.0 * (p[0] * p[0] + p[0] * q[0] + q[0] * q[0]),
            l / 6.0 * (2.0 * p[0] * p[1] + p[0] * q[1] + q[0] * p[1] + 2.0 * q[0] * q[1]),
            l / 3.0 * (p[1] * p[1] + p[1] * q[1] + q[1] * q[1]),
        ]
    };
    // cum[j]: the moments of the polyline up to waypoint j.
    let mut cum = vec![[0.0; 6]; n];
    for j in 1..n {
        let m = moments(w[j - 1], w[j], s[j] - s[j - 1]);
        cum[j] = std::array::from_fn(|i| cum[j - 1][i] + m[i]);
    }
    let upto = |x: f64| {
        let (j, p) = locate(x);
        let m = moments(w[j], p, x - s[j]);
        std::array::from_fn::<f64, 6, _>(|i| cum[j][i] + m[i])
    };
    let h = half.min(0.5 * total);
    (0..n)
        .map(|k| {
            if h <= 0.0 {
                return w[k];
            }
            // A corner of the drawn path (its chords over `half` turn by
            // more than SMALL_TURN) stays.
            if k > 0 && k + 1 < n && s[k].min(total - s[k]) >= 0.5 * half {
                let (a, b, c) = (locate(s[k] - half).1, w[k], locate(s[k] + half).1);
                let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
                let turn = (u[0] * v[1] - u[1] * v[0])
                    .atan2(u[0] * v[0] + u[1] * v[1])
                    .abs();
                if turn > SMALL_TURN {
                    return w[k];
                }
            }
            let lo = (s[k] - h).clamp(0.0, total - 2.0 * h);
            let (m0, m1) = (upto(lo), upto(lo + 2.0 * h));
            let m: [f64; 6] = std::array::from_fn(|i| m1[i] - m0[i]);
            let (mx, my) = (m[1] / m[0], m[2] / m[0]);
            let (sxx, sxy, syy) = (
                m[3] / m[0] - mx * mx,
                m[4] / m[0] - mx * my,
                m[5] / m[0] - my * my,
            );
            // The fitted line: through the mean along the principal axis.
            let ang = 0.5 * (2.0 * sxy).atan2(sxx - syy);
            let (ux, uy) = (ang.cos(), ang.sin());
            let p = rel(w[k]);
            let along = (p[0] - mx) * ux + (p[1] - my) * uy;
            let (dx, dy) = (mx + along * ux - p[0], my + along * uy - p[1]);
            let d = dx.hypot(dy);
            let limit = if k == 0 || k + 1 == n {
                end_limit
            } else {
                limit
            };
            let f = if d > limit { limit / d } else { 1.0 };
            [w[k][0] + f * dx, w[k][1] + f * dy]
        })
        .collect()
}

/// Whether every file waypoint `raw[k]` is close enough to the kept
/// polyline (`pts[keep]`, the segment between the kept points around `k`)
/// that the rounding of [`resample_rounded`] and its chords keep it within
/// `tolerance`: at most `tolerance` less a tenth for the chords and less
/// the larger of the two vertices' rounding offsets (turns up to
/// [`SMALL_TURN`], [`blend_offset`] over half the shorter adjacent segment,
/// capped at [`ROUND_SHARE`]; larger turns keep their corner).
fn raw_within(raw: &[[f64; 2]], pts: &[[f64; 2]], keep: &[usize], tolerance: f64) -> bool {
    let v: Vec<[f64; 2]> = keep.iter().map(|&k| pts[k]).collect();
    let offset = |i: usize| {
        if i == 0 || i + 1 >= v.len() {
            return 0.0;
        }
        let (a, b, c) = (v[i - 1], v[i], v[i + 1]);
        let (l1, l2) = (
            (b[0] - a[0]).hypot(b[1] - a[1]),
            (c[0] - b[0]).hypot(c[1] - b[1]),
        );
        if l1 <= 0.0 || l2 <= 0.0 {
            return ROUND_SHARE * tolerance;
        }
        let cos = ((b[0] - a[0]) * (c[0] - b[0]) + (b[1] - a[1]) * (c[1] - b[1])) / (l1 * l2);
        let theta = cos.clamp(-1.0, 1.0).acos();
        if theta > SMALL_TURN {
            0.0
        } else {
            blend_offset(0.5 * l1.min(l2), theta).min(ROUND_SHARE * tolerance)
        }
    };
    keep.windows(2).enumerate().all(|(i, seg)| {
        let budget = 0.9 * tolerance - offset(i).max(offset(i + 1));
        (seg[0]..=seg[1]).all(|k| segment_distance(raw[k], v[i], v[i + 1]) <= budget)
    })
}

/// Share of `[planner] path_tolerance` within which
/// [`simplify_smoothed`] keeps every file waypoint of the kept polyline.
pub const RAW_SHARE: f64 = 0.8;

/// Douglas-Peucker on the smoothed points `smooth` (within `eps`) and the
/// file's `raw` ones (within [`RAW_SHARE`] of `tolerance`) at once: a
/// segment is split at its farthest smoothed point (kept there) while one
/// is beyond `eps`, else at its farthest file waypoint while one is beyond
/// that share: a lone outlier is followed just far enough. Its vertex goes
/// from the segment towards it until the outlier is within the share of
/// it, if the turn so drawn is small (at most [`SMALL_TURN`]) and its
/// rounding leaves the outlier within [`raw_within`]'s `0.9 tolerance`
/// (an outlier of the noise, a millimetre or two beyond the share, is then
/// followed by a bend of a millimetre or two, not one to its smoothed point
/// that tilts the segments either side); else it is kept `eps` from it on
/// the way to its smoothed point (at the smoothed point if that is nearer),
/// so the outlier is within `eps` of the path without the spike to it (at
/// dense waypoints a turn of tens of degrees) that following it all the
/// way would draw. The kept indices and the points (smoothed, or so moved) at
/// every index.
fn simplify_smoothed(
    raw: &[[f64; 2]],
    smooth: &[[f64; 2]],
    eps: f64,
    tolerance: f64,
) -> (Vec<usize>, Vec<[f64; 2]>) {
    let raw_eps = RAW_SHARE * tolerance;
    let n = raw.len();
    let mut pts = smooth.to_vec();
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let far = |w: &[[f64; 2]]| {
            (a + 1..b)
                .map(|k| (k, segment_distance(w[k], pts[a], pts[b])))
                .fold((a, f64::NEG_INFINITY), |m, x| if x.1 > m.1 { x } else { m })
        };
        let (ks, ds) = far(smooth);
        let split = if ds > eps {
            Some(ks)
        } else {
            let (kr, dr) = far(raw);
            if dr > raw_eps {
                let (r, m) = (raw[kr], smooth[kr]);
                let q = nearest_on_segment(r, pts[a], pts[b]);
                let f = raw_eps / dr;
                let v = [r[0] + f * (q[0] - r[0]), r[1] + f * (q[1] - r[1])];
                pts[kr] = if raw_eps + turn_offset(pts[a], v, pts[b], tolerance) <= 0.9 * tolerance
                {
                    v
                } else {
                    let d = (m[0] - r[0]).hypot(m[1] - r[1]);
                    let f = if d > eps { eps / d } else { 1.0 };
                    [r[0] + f * (m[0] - r[0]), r[1] + f * (m[1] - r[1])]
                };
                Some(kr)
            } else {
                None
            }
        };
        if let Some(k) = split {
            keep[k] = true;
            stack.push((k, b));
            stack.push((a, k));
        }
    }
    ((0..n).filter(|&k| keep[k]).collect(), pts)
}

/// Douglas-Peucker: the indices of the waypoints kept so that every
/// waypoint is within `eps` (m) of the segment between the kept ones around
/// it (first and last always kept, in order).
fn simplify(w: &[[f64; 2]], eps: f64) -> Vec<usize> {
    let n = w.len();
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (mut far, mut dmax) = (a, f64::NEG_INFINITY);
        for (k, &p) in w.iter().enumerate().take(b).skip(a + 1) {
            let d = segment_distance(p, w[a], w[b]);
            if d > dmax {
                dmax = d;
                far = k;
            }
        }
        if dmax > eps {
            keep[far] = true;
            stack.push((far, b));
            stack.push((a, far));
        }
    }
    (0..n).filter(|&k| keep[k]).collect()
}

/// How far the rounding of [`resample_rounded`] moves the path from the
/// vertex `b` between `a` and `c` (m): [`blend_offset`] over half the
/// shorter segment, capped at [`ROUND_SHARE`] of `tolerance`, for a turn
/// of at most [`SMALL_TURN`]; `None` for a larger turn (a corner, kept) or
/// an empty segment.
fn small_turn_offset(a: [f64; 2], b: [f64; 2], c: [f64; 2], tolerance: f64) -> Option<f64> {
    let (l1, l2) = (
        (b[0] - a[0]).hypot(b[1] - a[1]),
        (c[0] - b[0]).hypot(c[1] - b[1]),
    );
    if l1 <= 0.0 || l2 <= 0.0 {
        return None;
    }
    let cos = ((b[0] - a[0]) * (c[0] - b[0]) + (b[1] - a[1]) * (c[1] - b[1])) / (l1 * l2);
    let theta = cos.clamp(-1.0, 1.0).acos();
    (theta <= SMALL_TURN)
        .then(|| blend_offset(0.5 * l1.min(l2), theta).min(ROUND_SHARE * tolerance))
}

/// [`small_turn_offset`], infinite where the turn is not small: what a
/// vertex drawn to follow an outlier may cost of the tolerance.
fn turn_offset(a: [f64; 2], b: [f64; 2], c: [f64; 2], tolerance: f64) -> f64 {
    small_turn_offset(a, b, c, tolerance).unwrap_or(f64::INFINITY)
}

/// The point of the segment `a b` nearest to `p`.
fn nearest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let u = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + u * dx, a[1] + u * dy]
}

/// Distance (m) from `p` to the segment `a b`.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let q = nearest_on_segment(p, a, b);
    (p[0] - q[0]).hypot(p[1] - q[1])
}

/// The largest distance (m) from a waypoint of `waypoints` to the polyline
/// through `points` (the resampled path): how far the conditioned path
/// strays from what the user drew. A grid of cells as large as the longest
/// segment finds each waypoint's nearest segment without testing them all.
pub fn max_deviation(waypoints: &[[f64; 2]], points: &[[f64; 2]]) -> f64 {
    if points.is_empty() {
        return f64::INFINITY;
    }
    if points.len() == 1 {
        return waypoints
            .iter()
            .map(|p| (p[0] - points[0][0]).hypot(p[1] - points[0][1]))
            .fold(0.0, f64::max);
    }
    let longest = points
        .windows(2)
        .map(|q| (q[1][0] - q[0][0]).hypot(q[1][1] - q[0][1]))
        .fold(0.0, f64::max);
    let cell = longest.max(1e-3);
    let key = |p: [f64; 2]| ((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64);
    let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> =
        std::collections::HashMap::new();
    for (k, q) in points.windows(2).enumerate() {
        let (a, b) = (key(q[0]), key(q[1]));
        for i in a.0.min(b.0)..=a.0.max(b.0) {
            for j in a.1.min(b.1)..=a.1.max(b.1) {
                grid.entry((i, j)).or_default().push(k);
            }
        }
    }
    let nearest = |p: [f64; 2]| {
        let c = key(p);
        let mut best = f64::INFINITY;
        // Ring r holds every segment within r cells of p's cell; one more
        // ring than the distance found is enough.
        for r in 0i64.. {
            for i in c.0 - r..=c.0 + r {
                for j in c.1 - r..=c.1 + r {
                    if (i - c.0).abs() != r && (j - c.1).abs() != r {
                        continue;
                    }
                    if let Some(v) = grid.get(&(i, j)) {
                        for &k in v {
                            best = best.min(segment_distance(p, points[k], points[k + 1]));
                        }
                    }
                }
            }
            if best <= r as f64 * cell || r > 1_000_000 {
                break;
            }
        }
        best
    };
    waypoints.iter().map(|&p| nearest(p)).fold(0.0, f64::max)
}

/// Resample the path with at most `spacing` (m) between samples, corners
/// rounded as `rounding` says (both 0: sharp, see [`resample`]).
///
/// Straight pieces: segment `i` from `P_i` to `P_{i+1}` (less the rounded
/// ends, below), of length `L_i`, is split into
/// `n_i = max(1, ceil(L_i / spacing))` equal parts:
/// `p = A + (k / n_i) (B - A)`, `s = s_A + (k / n_i) L_i`. (`ceil` is taken
/// with a relative slack of 1e-9, so the part length is at most
/// `spacing (1 + 1e-9)`.)
///
/// Corners (only without `t` and `phi`): an interior waypoint where the path
/// turns by `0 < theta <= 120 deg` is a corner. Corners joined by segments
/// shorter than `2 jog_m` form a jog `P_i .. P_j` (a sideways step, a
/// digitising wobble) if the path's direction before and after it differs
/// by at most 120 deg; the jog is one curve from `A = P_i - d u_in` to
/// `C = P_j + d u_out`, `d = min(jog_m, L_{i-1} / 2, L_j / 2)`, so its
/// curvature scales with the jog's size over `d^2`, not with one over its
/// own short segments. A lone corner `P` (or a corner of a jog when
/// `jog_m = 0`) is rounded over `d = min(corner_m, L_in / 2, L_out / 2)`
/// from `A = P - d u_in` to `C = P + d u_out` if `corner_m > 0`. The curve
/// is the quintic Hermite
/// `p(u) = h0 A + h5 C + m (h1 u_in + h4 u_out)`, `u in [0, 1]`, with `m`
/// the polyline's length from `A` to `C` (`2d` for one corner),
/// `h0 = 1 - 10u^3 + 15u^4 - 6u^5`, `h5 = 1 - h0`,
/// `h1 = u - 6u^3 + 8u^4 - 3u^5`, `h4 = -4u^3 + 7u^4 - 3u^5`. It matches
/// position, tangent and (zero) curvature of both lines at `A` and `C`, so
/// the curvature is bounded and continuous along the whole path; it passes
/// `0.265 d` inside a 90 deg corner (0.027 m at `d = 0.1 m`) and a step of
/// height `h` as `h (1 - h0(u))` across. The blend is split into at least 2
/// parts of equal arc length; its middle sample is flagged as its first
/// waypoint (the other waypoints of a jog have no sample).
///
/// Every other waypoint is a sample. `t` and `phi`, if given, are
/// interpolated linearly in `s` within each segment. At most [`MAX_SAMPLES`]
/// samples, counted before anything is allocated.
pub fn resample_rounded(path: &PathSpec, spacing: f64, rounding: Rounding) -> Result<Resampled> {
    resample_with(path, spacing, rounding)
}

/// [`resample_rounded`] without rounding: the polyline itself, every
/// waypoint a sample.
pub fn resample(path: &PathSpec, spacing: f64) -> Result<Resampled> {
    resample_with(path, spacing, Rounding::default())
}

/// The rounded pieces of the path: for segment `k`, how much is cut off its
/// start and end (m), whether it lies inside a jog (no samples of its own),
/// and the blend that follows it.
struct Corners {
    trim_start: Vec<f64>,
    trim_end: Vec<f64>,
    inside: Vec<bool>,
    after: Vec<Option<Blend>>,
    /// Whether any blend rounds a small turn ([`Rounding::small_turn_m`]).
    soft: bool,
}

impl Corners {
    /// The straight piece of segment `k` left between its roundings: its
    /// start `A` (after the rounding at waypoint `k`, m), its unit direction
    /// `u` and its length (m, `|P_k+1 - P_k| - trim_start - trim_end`, at
    /// least 0).
    fn line(&self, w: &[[f64; 2]], seg_len: &[f64], k: usize) -> ([f64; 2], [f64; 2], f64) {
        let u = unit(w[k], w[k + 1], seg_len[k]);
        let a = [
            w[k][0] + self.trim_start[k] * u[0],
            w[k][1] + self.trim_start[k] * u[1],
        ];
        (a, u, self.straight_len(seg_len, k))
    }

    /// m, the length of [`Corners::line`] alone.
    fn straight_len(&self, seg_len: &[f64], k: usize) -> f64 {
        (seg_len[k] - self.trim_start[k] - self.trim_end[k]).max(0.0)
    }
}

fn corners(w: &[[f64; 2]], seg_len: &[f64], r: Rounding) -> Corners {
    let n_seg = seg_len.len();
    let mut c = Corners {
        trim_start: vec![0.0; n_seg],
        trim_end: vec![0.0; n_seg],
        inside: vec![false; n_seg],
        after: vec![None; n_seg],
        soft: false,
    };
    let dir = |k: usize| unit(w[k], w[k + 1], seg_len[k]);
    let turn = |a: [f64; 2], b: [f64; 2]| {
        (a[0] * b[1] - a[1] * b[0])
            .atan2(a[0] * b[0] + a[1] * b[1])
            .abs()
    };
    // Corner at waypoint i (1 <= i <= n_seg - 1): between segments i-1, i.
    let is_corner = |i: usize| {
        let t = turn(dir(i - 1), dir(i));
        t > 1e-9 && t <= BLEND_MAX_TURN
    };
    let blend = |i: usize, j: usize, d: f64| {
        let (u_in, u_out) = (dir(i - 1), dir(j));
        let m = 2.0 * d + seg_len[i..j].iter().sum::<f64>();
        Blend::new(
            [w[i][0] - d * u_in[0], w[i][1] - d * u_in[1]],
            [w[j][0] + d * u_out[0], w[j][1] + d * u_out[1]],
            u_in,
            u_out,
            m,
        )
    };
    let place = |c: &mut Corners, i: usize, j: usize, d: f64, b: Blend| {
        c.trim_end[i - 1] = d;
        c.trim_start[j] = d;
        for k in i..j {
            c.inside[k] = true;
        }
        c.after[i - 1] = Some(b);
    };
    // Whether the jog's curve stays within `small_turn_m` of the polyline
    // it replaces (from `d` before `P_i` to `d` after `P_j`), checked at
    // 16 points per segment against the curve's 256 chords.
    let jog_within = |b: &Blend, i: usize, j: usize| {
        let curve: Vec<[f64; 2]> = (0..=256).map(|k| b.at(k as f64 / 256.0)).collect();
        let mut poly = vec![b.a];
        poly.extend_from_slice(&w[i..=j]);
        poly.push(b.c);
        poly.windows(2).all(|q| {
            (0..=16).all(|k| {
                let f = k as f64 / 16.0;
                let p = [
                    q[0][0] + f * (q[1][0] - q[0][0]),
                    q[0][1] + f * (q[1][1] - q[0][1]),
                ];
                curve
                    .windows(2)
                    .map(|e| segment_distance(p, e[0], e[1]))
                    .fold(f64::INFINITY, f64::min)
                    <= r.small_turn_m
            })
        })
    };
    let mut i = 1;
    while i < n_seg {
        if !is_corner(i) {
            i += 1;
            continue;
        }
        let mut j = i;
        while r.jog_m > 0.0 && j + 1 < n_seg && seg_len[j] < 2.0 * r.jog_m && is_corner(j + 1) {
            j += 1;
        }
        let jog = (j > i && turn(dir(i - 1), dir(j)) <= BLEND_MAX_TURN).then(|| {
            let d = r.jog_m.min(0.5 * seg_len[i - 1]).min(0.5 * seg_len[j]);
            (d, blend(i, j, d))
        });
        match jog {
            // With a tolerance, a jog whose curve would stray from it is
            // taken corner by corner instead.
            Some((d, b)) if r.small_turn_m <= 0.0 || jog_within(&b, i, j) => {
                place(&mut c, i, j, d, b);
            }
            _ => {
                for k in i..=j {
                    let half = (0.5 * seg_len[k - 1]).min(0.5 * seg_len[k]);
                    let theta = turn(dir(k - 1), dir(k));
                    if r.corner_m > 0.0 {
                        let d = r.corner_m.min(half);
                        place(&mut c, k, k, d, blend(k, k, d));
                    } else if r.small_turn_m > 0.0 && theta <= SMALL_TURN {
                        let d = (r.small_turn_m / blend_offset(1.0, theta)).min(half);
                        place(&mut c, k, k, d, blend(k, k, d));
                        c.soft = true;
                    }
                }
            }
        }
        i = j + 1;
    }
    c
}

fn resample_with(path: &PathSpec, spacing: f64, rounding: Rounding) -> Result<Resampled> {
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(Error::Usage(format!(
            "the resample spacing must be a finite number > 0 m, got {}",
            fmt_num(spacing)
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
    let seg_len: Vec<f64> = w
        .windows(2)
        .map(|p| (p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1]))
        .collect();
    let n_seg = n_w - 1;
    let given = path.t.is_some() || path.phi.is_some();
    let c = corners(
        w,
        &seg_len,
        if given { Rounding::default() } else { rounding },
    );
    let curve = Arc::new(path_curve(w, &seg_len, &c));
    if c.soft {
        return resample_uniform(
            w,
            &seg_len,
            &c,
            spacing,
            0.25 * rounding.small_turn_m,
            curve,
        );
    }
    // Count first so the output is allocated once and bounded.
    let mut total: f64 = 1.0;
    for k in 0..n_seg {
        if !c.inside[k] {
            total += parts(c.straight_len(&seg_len, k), spacing);
        }
        if let Some(b) = &c.after[k] {
            total += b.parts(spacing) + 1.0;
        }
        if !total.is_finite() || total > MAX_SAMPLES as f64 {
            return Err(too_many_samples(spacing));
        }
    }
    let total = total as usize;
    let mut points = Vec::with_capacity(total);
    let mut s = Vec::with_capacity(total);
    let mut waypoint_index = Vec::with_capacity(total);
    let mut t = path.t.as_ref().map(|_| Vec::with_capacity(total));
    let mut phi = path.phi.as_ref().map(|_| Vec::with_capacity(total));
    let mut s_i = 0.0;
    for i in 0..n_seg {
        if c.inside[i] {
            continue;
        }
        let len = seg_len[i];
        // The straight piece from A (after the rounding at i) to B.
        let (a, u, straight) = c.line(w, &seg_len, i);
        let n = parts(straight, spacing) as usize;
        // A blend ends where this piece starts: its last sample is A.
        let skip_first = i > 0 && (c.after[i - 1].is_some() || c.inside[i - 1]);
        for k in 0..n {
            if k == 0 && skip_first {
                continue;
            }
            let f = k as f64 / n as f64;
            points.push([a[0] + f * straight * u[0], a[1] + f * straight * u[1]]);
            s.push(s_i + f * straight);
            waypoint_index.push(if k == 0 { Some(i) } else { None });
            if let (Some(out), Some(src)) = (t.as_mut(), path.t.as_ref()) {
                out.push(src[i] + f * (src[i + 1] - src[i]));
            }
            if let (Some(out), Some(src)) = (phi.as_mut(), path.phi.as_ref()) {
                out.push(src[i] + f * (src[i + 1] - src[i]));
            }
        }
        s_i += straight;
        if let Some(b) = &c.after[i] {
            let m = b.parts(spacing) as usize;
            // Two blends that share the whole segment between them (each
            // took half of it): the first sample of this one is the last of
            // the one before.
            let joined = skip_first && straight <= 1e-12 * len;
            for k in usize::from(joined)..=m {
                let (p, sb) = b.at_arc(k as f64 / m as f64);
                points.push(p);
                s.push(s_i + sb);
                waypoint_index.push(if k == m / 2 { Some(i + 1) } else { None });
            }
            s_i += b.len;
        }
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
        curve,
    })
}

/// The pieces of the path rounded as `c` says, in the order and with the
/// arc lengths [`resample_with`] and [`resample_uniform`] sample them by.
fn path_curve(w: &[[f64; 2]], seg_len: &[f64], c: &Corners) -> PathCurve {
    let mut s0 = 0.0;
    let mut pieces = Vec::new();
    for i in 0..seg_len.len() {
        if !c.inside[i] {
            let (a, u, straight) = c.line(w, seg_len, i);
            if straight > 0.0 {
                pieces.push((s0, straight, Shape::Line { a, u }));
            }
            s0 += straight;
        }
        if let Some(b) = &c.after[i] {
            pieces.push((s0, b.len, Shape::Curve(b.clone())));
            s0 += b.len;
        }
    }
    PathCurve {
        start: w[0],
        pieces,
    }
}

/// A piece of the rounded path: a straight piece from `a` along the unit
/// vector `u`, or a blend.
enum Piece<'a> {
    Line { a: [f64; 2], u: [f64; 2] },
    Curve(&'a Blend),
}

/// The resampling of a path with small turns rounded: samples at equal arc
/// length between consecutive hard points (the ends and the corners left
/// sharp), every blend and straight piece in between sampled as one curve.
/// The planner reads its samples as equally spaced (its smoothing term is a
/// second difference by index), so a run of blends and short straight
/// pieces split piece by piece (a 0.1 m piece, then 0.02 m, then 0.07 m)
/// would read as joint accelerations that are not there. A rounded
/// waypoint is flagged at the sample nearest its blend's middle (at most
/// one waypoint per sample); waypoints inside a jog have none.
///
/// A run's spacing is also at most `sqrt(8 chord_m / kappa)` for the
/// largest curvature `kappa` of its curves, so a chord strays at most
/// `chord_m` (m) from the curve.
fn resample_uniform(
    w: &[[f64; 2]],
    seg_len: &[f64],
    c: &Corners,
    spacing: f64,
    chord_m: f64,
    curve: Arc<PathCurve>,
) -> Result<Resampled> {
    let n_seg = seg_len.len();
    // Runs between hard points: (pieces with their lengths, and the
    // waypoints at arc positions within the run).
    struct Run<'a> {
        start: usize,
        pieces: Vec<(Piece<'a>, f64)>,
        marks: Vec<(f64, usize)>,
        len: f64,
    }
    let run_spacing = |r: &Run| {
        r.pieces.iter().fold(spacing, |h, (p, _)| match p {
            Piece::Curve(b) if b.kappa_max > 0.0 => h.min((8.0 * chord_m / b.kappa_max).sqrt()),
            _ => h,
        })
    };
    let mut runs: Vec<Run> = Vec::new();
    let mut cur = Run {
        start: 0,
        pieces: Vec::new(),
        marks: Vec::new(),
        len: 0.0,
    };
    for i in 0..n_seg {
        if !c.inside[i] {
            let (a, u, straight) = c.line(w, seg_len, i);
            if straight > 0.0 {
                cur.pieces.push((Piece::Line { a, u }, straight));
                cur.len += straight;
            }
        }
        match &c.after[i] {
            Some(b) => {
                cur.marks.push((cur.len + 0.5 * b.len, i + 1));
                cur.pieces.push((Piece::Curve(b), b.len));
                cur.len += b.len;
            }
            None if !c.inside[i] && i + 1 < n_seg => {
                // A sharp waypoint: the run ends here.
                let next = Run {
                    start: i + 1,
                    pieces: Vec::new(),
                    marks: Vec::new(),
                    len: 0.0,
                };
                runs.push(std::mem::replace(&mut cur, next));
            }
            None => {}
        }
    }
    runs.push(cur);
    let mut total: f64 = 1.0;
    for r in &runs {
        total += parts(r.len, run_spacing(r));
        if !total.is_finite() || total > MAX_SAMPLES as f64 {
            return Err(too_many_samples(spacing));
        }
    }
    let total = total as usize;
    let mut points = Vec::with_capacity(total);
    let mut s = Vec::with_capacity(total);
    let mut waypoint_index = Vec::with_capacity(total);
    let mut s_run = 0.0;
    for r in &runs {
        let n = parts(r.len, run_spacing(r)) as usize;
        let first = points.len();
        let (mut p, mut p0) = (0usize, 0.0f64);
        for k in 0..n {
            let x = r.len * k as f64 / n as f64;
            let q = if k == 0 {
                w[r.start]
            } else {
                while p + 1 < r.pieces.len() && x > p0 + r.pieces[p].1 {
                    p0 += r.pieces[p].1;
                    p += 1;
                }
                let (piece, len) = &r.pieces[p];
                let f = ((x - p0) / len).clamp(0.0, 1.0);
                match piece {
                    Piece::Line { a, u } => [a[0] + f * len * u[0], a[1] + f * len * u[1]],
                    Piece::Curve(b) => b.at_arc(f).0,
                }
            };
            points.push(q);
            s.push(s_run + x);
            waypoint_index.push(if k == 0 { Some(r.start) } else { None });
        }
        for &(x, i) in &r.marks {
            let k = first + ((x / r.len * n as f64).round() as usize).min(n);
            if k < first + n && waypoint_index[k].is_none() {
                waypoint_index[k] = Some(i);
            }
        }
        s_run += r.len;
    }
    points.push(w[w.len() - 1]);
    s.push(s_run);
    waypoint_index.push(Some(w.len() - 1));
    Ok(Resampled {
        points,
        s,
        waypoint_index,
        t: None,
        phi: None,
        curve,
    })
}

/// Bytes the planner and the time law keep per path sample (poses,
/// sensitivities, grid rows; an upper estimate for a 6-joint boom).
pub const SAMPLE_BYTES: usize = 2_000;

/// Unit vector from `a` to `b`, `len = |b - a| > 0`.
fn unit(a: [f64; 2], b: [f64; 2], len: f64) -> [f64; 2] {
    [(b[0] - a[0]) / len, (b[1] - a[1]) / len]
}

/// Subdivisions of a blend's parameter for its arc-length table.
const BLEND_TABLE: usize = 64;

/// A rounded corner: the quintic Hermite curve of [`resample`] with its
/// arc-length table.
#[derive(Debug, Clone, PartialEq)]
struct Blend {
    a: [f64; 2],
    c: [f64; 2],
    /// Tangents at `A` and `C` scaled by `m` (m).
    v0: [f64; 2],
    v1: [f64; 2],
    /// Arc length at `u = j / BLEND_TABLE` (m).
    table: Vec<f64>,
    /// Total arc length (m).
    len: f64,
    /// Largest curvature (1/m), from the turning of the table's chords.
    kappa_max: f64,
}

impl Blend {
    /// From `a` (tangent `u_in`) to `c` (tangent `u_out`), tangents scaled
    /// by `m` (m).
    fn new(a: [f64; 2], c: [f64; 2], u_in: [f64; 2], u_out: [f64; 2], m: f64) -> Self {
        let mut b = Blend {
            a,
            c,
            v0: [m * u_in[0], m * u_in[1]],
            v1: [m * u_out[0], m * u_out[1]],
            table: Vec::with_capacity(BLEND_TABLE + 1),
            len: 0.0,
            kappa_max: 0.0,
        };
        let mut prev = b.at(0.0);
        b.table.push(0.0);
        for j in 1..=BLEND_TABLE {
            let q = b.at(j as f64 / BLEND_TABLE as f64);
            b.len += (q[0] - prev[0]).hypot(q[1] - prev[1]);
            b.table.push(b.len);
            prev = q;
        }
        let q: Vec<[f64; 2]> = (0..=BLEND_TABLE)
            .map(|j| b.at(j as f64 / BLEND_TABLE as f64))
            .collect();
        for j in 1..BLEND_TABLE {
            let (p0, p1, p2) = (q[j - 1], q[j], q[j + 1]);
            let t1 = (p1[1] - p0[1]).atan2(p1[0] - p0[0]);
            let t2 = (p2[1] - p1[1]).atan2(p2[0] - p1[0]);
            let mut dt = (t2 - t1).abs();
            if dt > std::f64::consts::PI {
                dt = std::f64::consts::TAU - dt;
            }
            let ds = 0.5 * (b.table[j + 1] - b.table[j - 1]);
            if ds > 0.0 {
                b.kappa_max = b.kappa_max.max(dt / ds);
            }
        }
        b
    }

    /// The curve at parameter `u`.
    fn at(&self, u: f64) -> [f64; 2] {
        let (u3, u4, u5) = (u * u * u, u * u * u * u, u * u * u * u * u);
        let h0 = 1.0 - 10.0 * u3 + 15.0 * u4 - 6.0 * u5;
        let h1 = u - 6.0 * u3 + 8.0 * u4 - 3.0 * u5;
        let h4 = -4.0 * u3 + 7.0 * u4 - 3.0 * u5;
        let h5 = 1.0 - h0;
        std::array::from_fn(|k| h0 * self.a[k] + h5 * self.c[k] + h1 * self.v0[k] + h4 * self.v1[k])
    }

    /// At least 2 parts of at most `spacing` each.
    fn parts(&self, spacing: f64) -> f64 {
        parts(self.len, spacing).max(2.0)
    }

    /// The point at fraction `f` of the arc length, and its arc length.
    fn at_arc(&self, f: f64) -> ([f64; 2], f64) {
        if f <= 0.0 {
            return (self.a, 0.0);
        }
        if f >= 1.0 {
            return (self.c, self.len);
        }
        let target = f * self.len;
        let j = self
            .table
            .partition_point(|&x| x < target)
            .clamp(1, BLEND_TABLE);
        let (s0, s1) = (self.table[j - 1], self.table[j]);
        let w = if s1 > s0 {
            (target - s0) / (s1 - s0)
        } else {
            0.0
        };
        let u = (j as f64 - 1.0 + w) / BLEND_TABLE as f64;
        (self.at(u), target)
    }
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
        let e = err("x,y,t\n0,1,0\n\n0,1,1\n");
        assert_has(&e, "lines 2 and 4: waypoints 0 m apart");
        assert_has(&e, "the file gives `t`");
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
    fn error_on_extra_cells_names_decimal_commas() {
        let e = err("x,y\n21,5,7,5\n1,0\n");
        assert_has(&e, "line 2: 4 cells for the 2 columns of the header");
        assert_has(&e, "decimal commas");
    }

    #[test]
    fn byte_order_mark_is_accepted() {
        let p = parse("\u{feff}x,y\n0,0\n1,0\n").unwrap();
        assert_eq!(p.waypoints, vec![[0.0, 0.0], [1.0, 0.0]]);
    }

    #[test]
    fn near_duplicates_merge_with_a_warning_naming_the_lines() {
        // 1 mm, 0.1 mm and 10 nm after the first point; a 0.1 mm step.
        let p =
            parse("x,y\n22,7.5\n21.9995,7.5\n21.9999,7.5\n15,7.5\n15,7.5001\n15,9.5\n").unwrap();
        assert_eq!(p.waypoints, vec![[22.0, 7.5], [15.0, 7.5], [15.0, 9.5]]);
        assert_eq!(p.lines, vec![2, 5, 7]);
        assert_eq!(p.warnings.len(), 3);
        assert_has(&p.warnings[0], "line 3 merged into line 2");
        assert_has(&p.warnings[2], "line 6 merged into line 5");
        // All within 1 mm: fewer than two waypoints are left.
        assert_has(&err("x,y\n0,0\n0,0.0005\n"), "after merging");
    }

    #[test]
    fn collinear_runs_are_one_segment() {
        // A 0.1 mm jog mid-line is on the chord within 1 mm.
        let p = parse("x,y\n22,7.5\n18.5,7.5001\n15,7.5\n15,9.5\n").unwrap();
        assert_eq!(p.waypoints, vec![[22.0, 7.5], [15.0, 7.5], [15.0, 9.5]]);
        assert!(p.warnings.is_empty());
        // A return along the same line is not a run.
        let p = parse("x,y\n0,0\n1,0\n0,0\n").unwrap();
        assert_eq!(p.waypoints.len(), 3);
        // With `t` every waypoint is kept.
        let p = parse("x,y,t\n0,0,0\n1,0,1\n2,0,2\n").unwrap();
        assert_eq!(p.waypoints.len(), 3);
    }

    #[test]
    fn far_waypoint_is_refused_naming_line_and_column() {
        assert_has(
            &err("x,y\n0,0\n1e308,0\n"),
            "line 3, column `x`: x = 1e308 m",
        );
    }

    fn corner(m: f64) -> Rounding {
        Rounding {
            corner_m: m,
            ..Rounding::default()
        }
    }

    /// Largest discrete curvature (turning angle over step, 1/m) of `r`.
    fn max_curvature(r: &Resampled) -> f64 {
        (1..r.points.len() - 1)
            .map(|k| {
                let (a, b, c) = (r.points[k - 1], r.points[k], r.points[k + 1]);
                let t1 = (b[1] - a[1]).atan2(b[0] - a[0]);
                let t2 = (c[1] - b[1]).atan2(c[0] - b[0]);
                ((t2 - t1) / (0.5 * (r.s[k + 1] - r.s[k - 1]))).abs()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn step_jog_is_one_gentle_curve() {
        // A 2 mm sideways step mid-line: two opposite 90 deg corners 2 mm
        // apart.
        let p = parse("x,y\n22,7.5\n18.5,7.5\n18.5,7.502\n15,7.502\n").unwrap();
        assert_eq!(p.waypoints.len(), 4);
        let check = |r: &Resampled| {
            assert!(r.s.windows(2).all(|w| w[1] > w[0]), "s strictly increasing");
            assert!(r.points.windows(2).all(|w| w[0] != w[1]), "no sample twice");
            // Within the step's band, ends kept, about the polyline's length.
            assert!(
                r.points
                    .iter()
                    .all(|q| (7.5 - 1e-9..=7.502 + 1e-9).contains(&q[1]))
            );
            assert_eq!(r.points[0], [22.0, 7.5]);
            assert_eq!(*r.points.last().unwrap(), [15.0, 7.502]);
            let end = *r.s.last().unwrap();
            assert!(end > 7.0 - 1e-9 && end < 7.002, "{end}");
        };
        // Fine samples (2 mm) so the discrete curvature resolves the curves.
        // As a jog: one S-curve from 0.05 m before to 0.05 m after the step,
        // curvature about h * 5.77 / (2d)^2 = 1.15 / m.
        let jog = Rounding {
            jog_m: JOG_M,
            ..Rounding::default()
        };
        let r = resample_rounded(&p, 0.002, jog).unwrap();
        check(&r);
        let flagged: Vec<usize> = r.waypoint_index.iter().flatten().copied().collect();
        assert_eq!(flagged, vec![0, 1, 3]);
        let k = max_curvature(&r);
        assert!(k > 0.5 && k < 2.0, "jog curvature {k} 1/m");
        // Corner by corner (no jog rounding): each corner can take only 1 mm,
        // so the curvature is three orders of magnitude larger.
        let r = resample_rounded(&p, 0.002, corner(BLEND_M)).unwrap();
        check(&r);
        let flagged: Vec<usize> = r.waypoint_index.iter().flatten().copied().collect();
        assert_eq!(flagged, vec![0, 1, 2, 3]);
        assert!(max_curvature(&r) > 500.0, "{}", max_curvature(&r));
        // Sharp: the polyline.
        let r = resample(&p, 0.1).unwrap();
        assert!(r.points.contains(&[18.5, 7.5]) && r.points.contains(&[18.5, 7.502]));
    }

    #[test]
    fn lone_corners_are_not_jogs() {
        // Corners 1 m apart are no jog: with only jog rounding they stay
        // sharp, every waypoint a sample.
        let p = spec(&[[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [3.0, 1.0]]);
        let jog = Rounding {
            jog_m: JOG_M,
            ..Rounding::default()
        };
        assert_eq!(
            resample_rounded(&p, 0.1, jog).unwrap(),
            resample(&p, 0.1).unwrap()
        );
        // A U-turn within 2 jog_m (net turn 180 deg) is no jog either.
        let p = spec(&[[0.0, 0.0], [2.0, 0.0], [2.0, 0.05], [0.0, 0.05]]);
        assert_eq!(
            resample_rounded(&p, 0.1, jog).unwrap(),
            resample(&p, 0.1).unwrap()
        );
    }

    #[test]
    fn rounded_corner_has_bounded_continuous_curvature() {
        let p = spec(&[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]);
        let h = 0.002;
        let r = resample_rounded(&p, h, corner(BLEND_M)).unwrap();
        // Ends kept, corner waypoint flagged once, spacing bounded.
        assert_eq!(r.points[0], [0.0, 0.0]);
        assert_eq!(*r.points.last().unwrap(), [2.0, 2.0]);
        let flagged: Vec<usize> = r.waypoint_index.iter().filter_map(|i| *i).collect();
        assert_eq!(flagged, vec![0, 1, 2]);
        // The corner's sample lies 0.265 d inside the corner.
        let k = r.waypoint_index.iter().position(|i| *i == Some(1)).unwrap();
        let inside = (r.points[k][0] - 2.0).hypot(r.points[k][1]);
        assert!((inside - 0.0265).abs() < 1e-3, "{inside}");
        // Discrete curvature (turning angle over step): bounded, and small
        // next to the blend's ends (continuous, no jump from 0).
        let mut kappa = Vec::new();
        for k in 1..r.points.len() - 1 {
            let (a, b, c) = (r.points[k - 1], r.points[k], r.points[k + 1]);
            let t1 = (b[1] - a[1]).atan2(b[0] - a[0]);
            let t2 = (c[1] - b[1]).atan2(c[0] - b[0]);
            let ds = 0.5 * (r.s[k + 1] - r.s[k - 1]);
            assert!(ds > 0.0 && ds <= h * (1.0 + 1e-9));
            kappa.push((t2 - t1) / ds);
        }
        let max = kappa.iter().cloned().fold(0.0, f64::max);
        assert!(max > 5.0 && max < 30.0, "max curvature {max}");
        for w in kappa.windows(2) {
            assert!((w[1] - w[0]).abs() < 0.05 * max, "curvature jumps {w:?}");
        }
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
        assert_has(&e, "more than 200000 samples");
    }

    /// A seeded digitised polyline: points every `sp` m along `w`, each
    /// moved by gaussian noise of `sigma` m in x and y.
    fn digitised(w: &[[f64; 2]], sp: f64, sigma: f64, seed: u64) -> PathSpec {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let mut gauss = || normal.sample(&mut rng);
        let mut pts = vec![];
        for (k, seg) in w.windows(2).enumerate() {
            let (a, b) = (seg[0], seg[1]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let n = (len / sp).round().max(1.0) as usize;
            for j in usize::from(k > 0)..=n {
                let f = j as f64 / n as f64;
                pts.push([
                    a[0] + f * (b[0] - a[0]) + sigma * gauss(),
                    a[1] + f * (b[1] - a[1]) + sigma * gauss(),
                ]);
            }
        }
        let text: String = std::iter::once("x,y\n".to_string())
            .chain(pts.iter().map(|p| format!("{},{}\n", p[0], p[1])))
            .collect();
        parse(&text).unwrap()
    }

    fn conditioned(p: &PathSpec, tol: f64, spacing: f64) -> (PathSpec, Resampled, f64) {
        let c = condition(p, tol);
        let r = Rounding {
            jog_m: JOG_M,
            small_turn_m: ROUND_SHARE * tol,
            ..Rounding::default()
        };
        let rs = resample_rounded(&c, spacing, r).unwrap();
        let dev = max_deviation(&p.waypoints, &rs.points);
        (c, rs, dev)
    }

    /// Largest turn (rad) between consecutive sample chords.
    fn max_turn(r: &Resampled) -> (f64, usize) {
        (1..r.points.len() - 1)
            .map(|k| {
                let (a, b, c) = (r.points[k - 1], r.points[k], r.points[k + 1]);
                let t1 = (b[1] - a[1]).atan2(b[0] - a[0]);
                let t2 = (c[1] - b[1]).atan2(c[0] - b[0]);
                let mut d = (t2 - t1).abs();
                if d > std::f64::consts::PI {
                    d = std::f64::consts::TAU - d;
                }
                (d, k)
            })
            .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a })
    }

    #[test]
    fn a_noisy_line_becomes_a_line_within_tolerance() {
        // The slab line, 32 -> 18 m at 4.5 m, every 0.1 m, 3 mm noise.
        let p = digitised(&[[32.0, 4.5], [18.0, 4.5]], 0.1, 0.003, 1);
        assert!(p.waypoints.len() > 100);
        let (c, rs, dev) = conditioned(&p, 0.02, 0.1);
        assert!(dev <= 0.02, "deviation {dev}");
        // Noise of 3 mm inside a 10 mm band: two or a few waypoints.
        assert!(c.waypoints.len() <= 4, "{} kept", c.waypoints.len());
        // Samples equally spaced (within 1 %), and no sample chord turns
        // by more than 3 deg (the noisy polyline's turns by 5-10 deg): a
        // line, not a zigzag.
        let h: Vec<f64> = rs.s.windows(2).map(|w| w[1] - w[0]).collect();
        let (lo, hi) = h
            .iter()
            .fold((f64::MAX, 0.0f64), |a, &v| (a.0.min(v), a.1.max(v)));
        assert!(
            hi <= 0.1 * (1.0 + 1e-9) && lo > 0.99 * hi,
            "spacing {lo}..{hi}"
        );
        let (t, _) = max_turn(&rs);
        assert!(t < 3f64.to_radians(), "turn {} deg", t.to_degrees());
        // Every sample within 3 sigma + the tolerance of the true line.
        assert!(rs.points.iter().all(|q| (q[1] - 4.5).abs() < 0.009 + 0.02));
        // With 0 tolerance the waypoints are taken as they are.
        assert_eq!(condition(&p, 0.0), p);
    }

    #[test]
    fn outliers_of_the_noise_are_not_kept_as_vertices() {
        // The slab line every 0.1 m with 5 mm noise: outliers of 2-3 sigma
        // lie beyond the simplification's 10 mm band, the smoothed points
        // within it (a few kept where one is beyond 16 mm; 35 of about
        // 120 without the smoothing); the bound holds against every waypoint.
        for seed in 1..6 {
            let p = digitised(&[[32.0, 4.5], [18.0, 4.5]], 0.1, 0.005, seed);
            let (c, rs, dev) = conditioned(&p, 0.02, 0.1);
            assert!(dev <= 0.02, "seed {seed}: deviation {dev}");
            assert!(
                c.waypoints.len() <= 6,
                "seed {seed}: {} kept of {}",
                c.waypoints.len(),
                p.waypoints.len()
            );
            assert!(
                rs.points.len() <= 160,
                "seed {seed}: {} samples",
                rs.points.len()
            );
        }
    }

    #[test]
    fn a_noisy_right_angle_keeps_its_corner_within_tolerance() {
        // 4 m along x, then 3 m up; every 0.05 m with 2 mm noise.
        let corner = [24.0, 4.5];
        let p = digitised(&[[20.0, 4.5], corner, [24.0, 7.5]], 0.05, 0.002, 7);
        let (c, rs, dev) = conditioned(&p, 0.02, 0.1);
        assert!(dev <= 0.02, "deviation {dev}");
        assert!(c.waypoints.len() <= 5, "{} kept", c.waypoints.len());
        // The largest turn is the corner's, about 90 deg at one sample
        // within the tolerance of the drawn corner (a jog of noise there
        // may split it over two samples 0.05 m apart at most).
        let (t, k) = max_turn(&rs);
        let q = rs.points[k];
        assert!(
            (q[0] - corner[0]).hypot(q[1] - corner[1]) <= 0.02 + 0.05,
            "corner sample {q:?}"
        );
        assert!(t > 60f64.to_radians(), "corner turn {} deg", t.to_degrees());
        // Away from the corner (0.3 m) the path is smooth.
        for j in 1..rs.points.len() - 1 {
            let d = (rs.points[j][0] - corner[0]).hypot(rs.points[j][1] - corner[1]);
            if d > 0.3 {
                let (a, b, e) = (rs.points[j - 1], rs.points[j], rs.points[j + 1]);
                let t1 = (b[1] - a[1]).atan2(b[0] - a[0]);
                let t2 = (e[1] - b[1]).atan2(e[0] - b[0]);
                assert!((t2 - t1).abs() < 2f64.to_radians(), "turn at {b:?}");
            }
        }
    }

    #[test]
    fn waypoints_as_far_apart_as_the_noise_are_no_corners() {
        // The slab line every 0.02 m with 5 mm noise and every 0.01 m with
        // 3 mm: a third or more of the waypoints turn by more than 30 deg
        // (296 for 0.02 m / 5 mm, seed 1), the chords over
        // the smoothing window by a degree or two. A line within the
        // tolerance, no corner left (every sample chord turns by less than
        // SMALL_TURN).
        for (sp, sigma) in [(0.02, 0.005), (0.01, 0.003)] {
            for seed in 1..4 {
                let p = digitised(&[[32.0, 4.5], [18.0, 4.5]], sp, sigma, seed);
                let w = &p.waypoints;
                let sharp = (1..w.len() - 1)
                    .filter(|&k| {
                        let (a, b, c) = (w[k - 1], w[k], w[k + 1]);
                        let t1 = (b[1] - a[1]).atan2(b[0] - a[0]);
                        let t2 = (c[1] - b[1]).atan2(c[0] - b[0]);
                        let d = (t2 - t1).abs();
                        d.min(std::f64::consts::TAU - d) > SMALL_TURN
                    })
                    .count();
                assert!(
                    3 * sharp > w.len(),
                    "{sp}/{sigma}: {sharp} sharp of {}",
                    w.len()
                );
                let (c, rs, dev) = conditioned(&p, 0.02, 0.1);
                assert!(dev <= 0.02, "{sp}/{sigma} seed {seed}: deviation {dev}");
                assert!(
                    c.waypoints.len() <= 12,
                    "{sp}/{sigma} seed {seed}: {} kept of {}",
                    c.waypoints.len(),
                    w.len()
                );
                let (t, k) = max_turn(&rs);
                assert!(
                    t < SMALL_TURN,
                    "{sp}/{sigma} seed {seed}: turn {} deg at {:?}",
                    t.to_degrees(),
                    rs.points[k]
                );
            }
        }
    }

    #[test]
    fn a_noisy_zigzag_keeps_its_corners() {
        // Legs of 1 m turning by +-60 deg, every 0.02 m with 3 mm noise:
        // each drawn corner stays a corner (a sample turning by more than
        // 45 deg within 0.05 m of it), the legs are lines.
        let mut w = vec![[20.0, 5.0]];
        for k in 0..4 {
            let a = if k % 2 == 0 { 0.5f64 } else { -0.5 };
            let q = w[w.len() - 1];
            w.push([q[0] + a.cos(), q[1] + a.sin()]);
        }
        let p = digitised(&w, 0.02, 0.003, 11);
        let (_, rs, dev) = conditioned(&p, 0.02, 0.1);
        assert!(dev <= 0.02, "deviation {dev}");
        let turn_at = |k: usize| {
            let (a, b, c) = (rs.points[k - 1], rs.points[k], rs.points[k + 1]);
            let t1 = (b[1] - a[1]).atan2(b[0] - a[0]);
            let t2 = (c[1] - b[1]).atan2(c[0] - b[0]);
            let d = (t2 - t1).abs();
            d.min(std::f64::consts::TAU - d)
        };
        for corner in &w[1..w.len() - 1] {
            let best = (1..rs.points.len() - 1)
                .filter(|&k| {
                    let q = rs.points[k];
                    (q[0] - corner[0]).hypot(q[1] - corner[1]) <= 0.05
                })
                .map(turn_at)
                .fold(0.0, f64::max);
            assert!(
                best > 45f64.to_radians(),
                "corner {corner:?}: {} deg",
                best.to_degrees()
            );
        }
        // Away from the corners (0.3 m) every sample chord turns by less
        // than 5 deg.
        for k in 1..rs.points.len() - 1 {
            let q = rs.points[k];
            let near = w.iter().any(|c| (q[0] - c[0]).hypot(q[1] - c[1]) <= 0.3);
            assert!(
                near || turn_at(k) < 5f64.to_radians(),
                "turn {} deg at {q:?}",
                turn_at(k).to_degrees()
            );
        }
    }

    #[test]
    fn paths_with_t_or_phi_are_not_conditioned() {
        let p = parse("x,y,t\n0,0,0\n1,0.003,1\n2,0,2\n").unwrap();
        assert_eq!(condition(&p, 0.02), p);
        let p = parse("x,y,phi\n0,0,0\n1,0.003,0\n2,0,0\n").unwrap();
        assert_eq!(condition(&p, 0.02), p);
    }

    #[test]
    fn max_deviation_is_the_distance_to_the_nearest_segment() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        let w = [[0.5, 0.2], [1.3, 0.5], [3.0, 1.0], [0.0, 0.0]];
        let d = max_deviation(&w, &pts);
        assert!((d - 2.0).abs() < 1e-12, "{d}");
        assert!((max_deviation(&w[..2], &pts) - 0.3).abs() < 1e-12);
    }

    /// The path's curve passes through every sample at its `s`, however it
    /// was resampled: corner blends, a jog's curve, small turns rounded
    /// (samples at equal arc length over a run of pieces), a path with `t`
    /// (sharp), at fine and coarse spacings; and between two samples it
    /// leaves the chord on a blend (by about `h^2 kappa / 8`) and stays on
    /// it on a straight piece.
    #[test]
    fn the_curve_passes_through_every_sample() {
        let corner_path = spec(&[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [3.0, 2.5]]);
        let jog_path = parse("x,y\n22,7.5\n18.5,7.5\n18.5,7.502\n15,7.502\n").unwrap();
        let soft = spec(&[[0.0, 0.0], [1.0, 0.1], [2.0, 0.3], [3.0, 0.6]]);
        let timed = parse("x,y,t\n0,0,0\n1,0,2\n1,1,5\n").unwrap();
        let small = Rounding {
            small_turn_m: 0.01,
            ..Rounding::default()
        };
        let jog = Rounding {
            jog_m: JOG_M,
            ..Rounding::default()
        };
        for (p, r) in [
            (&corner_path, corner(0.5)),
            (&jog_path, jog),
            (&soft, small),
            (&timed, corner(0.5)),
        ] {
            for h in [0.013, 0.1, 0.7] {
                let rs = resample_rounded(p, h, r).unwrap();
                for (k, (q, &s)) in rs.points.iter().zip(&rs.s).enumerate() {
                    let c = rs.curve.at(s);
                    let d = (c[0] - q[0]).hypot(c[1] - q[1]);
                    assert!(d < 1e-12, "h {h}, sample {k} at s = {s}: {q:?} vs {c:?}");
                }
            }
        }
        // Off the chord on the corner's blend, on it along a straight piece.
        let rs = resample_rounded(&corner_path, 0.1, corner(0.5)).unwrap();
        let off = |k: usize| {
            let (a, b) = (rs.points[k], rs.points[k + 1]);
            let c = rs.curve.at(0.5 * (rs.s[k] + rs.s[k + 1]));
            segment_distance(c, a, b)
        };
        let k = rs
            .waypoint_index
            .iter()
            .position(|i| *i == Some(1))
            .unwrap();
        assert!(off(k) > 1e-3, "{}", off(k));
        assert!(off(0) < 1e-15, "{}", off(0));
    }

    #[test]
    fn blend_offset_is_the_quintics_middle() {
        let b = Blend::new([-1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0], 2.0);
        let m = b.at(0.5);
        let off = m[0].hypot(m[1]);
        assert!((off - blend_offset(1.0, std::f64::consts::FRAC_PI_2)).abs() < 1e-12);
    }

    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config {
            cases: 48,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x0d15_c0de),
            ..proptest::test_runner::Config::default()
        })]

        /// Seeded random polylines (2-5 corners of any angle), digitised
        /// at 0.03-0.5 m with 0-10 mm noise, conditioned at 5-50 mm: every
        /// waypoint is within the tolerance of the resampled path.
        #[test]
        fn the_deviation_bound_holds(
            seed in 0u64..1_000_000,
            legs in proptest::collection::vec((0.5f64..6.0, -3.1f64..3.1), 1..5),
            sp in 0.03f64..0.5,
            sigma in 0.0f64..0.01,
            tol in 0.005f64..0.05,
        ) {
            let mut w = vec![[20.0, 5.0]];
            let mut ang = 0.0f64;
            for &(len, turn) in &legs {
                ang += turn;
                let q = w[w.len() - 1];
                w.push([q[0] + len * ang.cos(), q[1] + len * ang.sin()]);
            }
            let p = digitised(&w, sp, sigma, seed);
            let (_, rs, dev) = conditioned(&p, tol, 0.1);
            proptest::prop_assert!(dev <= tol * (1.0 + 1e-9), "deviation {dev} > {tol}");
            proptest::prop_assert!(rs.s.windows(2).all(|v| v[1] > v[0]));
        }
    }
}
