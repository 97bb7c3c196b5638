//! SVG plots (interface.md "Output files"): `tip.svg` (planned vs simulated
//! tip track, equal axes, the boom drawn at a few instants) and `error.svg`
//! (tip error and residual vibration over time).
//!
//! Coordinates are the world frame of model.md section 1: `x` horizontal,
//! `y` up, metres. Text is written as SVG `<text>` (font family
//! `sans-serif`), laid out by the viewer; no font files are needed.
//! Long series are thinned to what the pixels can show (peaks kept), so the
//! files stay small whatever the simulation length.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::io::atomic_write;
use crate::{Error, Result};

/// Canvas of `tip.svg` (px).
const TIP_SIZE: (u32, u32) = (1000, 800);
/// Canvas of `error.svg` (px).
const ERROR_SIZE: (u32, u32) = (1000, 540);

const PLANNED: RGBColor = RGBColor(31, 119, 180);
const SIMULATED: RGBColor = RGBColor(214, 39, 40);
const BOOM: RGBColor = RGBColor(90, 90, 90);
const GROUND: RGBColor = RGBColor(160, 120, 80);
const TOL_TIP: RGBColor = RGBColor(255, 127, 14);
const TOL_RES: RGBColor = RGBColor(148, 103, 189);
const SETTLE: RGBColor = RGBColor(120, 160, 220);
const RINGING: RGBColor = RGBColor(44, 160, 44);
const CREEP: RGBColor = RGBColor(140, 86, 75);

/// The boom at one instant (m, world frame): the drawn polyline from the
/// base joint through the links' deflected shapes to the tip, the joints
/// marked on it, and the rigid boom (`q = 0`, the same angles) beneath.
#[derive(Debug, Clone, PartialEq)]
pub struct BoomSnapshot {
    /// Time of the snapshot (s), shown as its label.
    pub t_s: f64,
    /// The boom's polyline: base joint, points along each link, tip.
    pub points: Vec<[f64; 2]>,
    /// Joints `o_1 .. o_n` and the tip, marked with dots (empty: every
    /// point of `points` is marked).
    pub joints: Vec<[f64; 2]>,
    /// The rigid boom's joints and tip (empty: not drawn).
    pub rigid: Vec<[f64; 2]>,
}

impl BoomSnapshot {
    /// The boom at state `z` as the model bends it (model.md 2-3: each link
    /// sampled at [`super::html::SEGMENTS`] segments, foreshortening
    /// included), over its rigid boom.
    pub fn deflected(
        spec: &crate::config::BoomSpec,
        model: &crate::model::Model,
        t_s: f64,
        z: &[f64],
    ) -> Self {
        let boom = super::html::boom_draw(spec, model);
        let g = super::html::geometry(&boom, z, 1.0);
        let mut points = vec![boom.base];
        for l in &g.links {
            points.extend_from_slice(&l[1..]);
        }
        Self {
            t_s,
            points,
            joints: g.joints,
            rigid: super::html::geometry(&boom, z, 0.0).joints,
        }
    }
}

/// Content of `tip.svg`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TipPlot {
    /// Plot title.
    pub title: String,
    /// Planned tip track `[x, y]` (m).
    pub planned: Vec<[f64; 2]>,
    /// Simulated tip track `[x, y]` (m).
    pub simulated: Vec<[f64; 2]>,
    /// User waypoints `[x, y]` (m).
    pub waypoints: Vec<[f64; 2]>,
    /// Ground height (m), `ground_y` of boom.toml.
    pub ground_y: f64,
    /// The boom at a few instants.
    pub snapshots: Vec<BoomSnapshot>,
}

/// Content of `error.svg`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ErrorPlot {
    /// Plot title.
    pub title: String,
    /// Tip error `[t (s), |tip - planned tip| (m)]` over the whole
    /// simulation.
    pub tip_error: Vec<[f64; 2]>,
    /// End of the motion = start of the settle window (s), if any.
    pub settle_start_s: Option<f64>,
    /// Residual deviation `[t (s), |tip(t) - tip at rest| (m)]` in the settle
    /// window.
    pub residual: Vec<[f64; 2]>,
    /// Ringing `[t (s), |tip(t) - trend(t)| (m)]` in the settle window
    /// (report::metrics::detrend).
    pub ringing: Vec<[f64; 2]>,
    /// Creep `[t (s), |trend(t) - trend at rest| (m)]` in the settle window.
    pub creep: Vec<[f64; 2]>,
    /// `residual_vibration.ringing_m` and `creep_m` (m), named in the legend.
    pub ringing_creep_m: Option<[f64; 2]>,
    /// Tolerance on the tip error (m), drawn over the whole span.
    pub max_tip_error: Option<f64>,
    /// Tolerance on the residual vibration (m), drawn over the settle window.
    pub max_residual: Option<f64>,
}

fn finite(p: &[f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// Keep the points of a track that move at least `tol` (m) from the last
/// kept one (first and last always kept): at `tol` = half a pixel the drawn
/// line is unchanged.
fn thin_track(points: &[[f64; 2]], tol: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let pts: Vec<&[f64; 2]> = points.iter().filter(|p| finite(p)).collect();
    for (k, p) in pts.iter().enumerate() {
        let keep = match out.last() {
            None => true,
            Some(&(x, y)) => k + 1 == pts.len() || (p[0] - x).hypot(p[1] - y) >= tol,
        };
        if keep {
            out.push((p[0], p[1]));
        }
    }
    out
}

/// Thin a time series for `columns` pixel columns over `[t0, t1]`: per
/// column the first, smallest, largest and last sample are kept (in time
/// order), so every peak survives.
fn thin_series(points: &[[f64; 2]], t0: f64, t1: f64, columns: u32) -> Vec<(f64, f64)> {
    let pts: Vec<[f64; 2]> = points.iter().copied().filter(finite).collect();
    if pts.len() <= 4 * columns as usize || t1 <= t0 {
        return pts.iter().map(|p| (p[0], p[1])).collect();
    }
    let col = |t: f64| (((t - t0) / (t1 - t0)) * f64::from(columns)).floor() as i64;
    let mut out = Vec::with_capacity(4 * columns as usize + 4);
    let mut start = 0;
    while start < pts.len() {
        let c = col(pts[start][0]);
        let mut end = start;
        let (mut imin, mut imax) = (start, start);
        while end < pts.len() && col(pts[end][0]) == c {
            if pts[end][1] < pts[imin][1] {
                imin = end;
            }
            if pts[end][1] > pts[imax][1] {
                imax = end;
            }
            end += 1;
        }
        let mut idx = [start, imin, imax, end - 1];
        idx.sort_unstable();
        let mut last = usize::MAX;
        for i in idx {
            if i != last {
                out.push((pts[i][0], pts[i][1]));
                last = i;
            }
        }
        start = end;
    }
    out
}

/// Bounding box `[xmin, xmax, ymin, ymax]` of finite points, `None` if none.
fn bounds<'a>(pts: impl Iterator<Item = &'a [f64; 2]>) -> Option<[f64; 4]> {
    pts.filter(|p| finite(p)).fold(None, |b, p| {
        Some(match b {
            None => [p[0], p[0], p[1], p[1]],
            Some([a, b, c, d]) => [a.min(p[0]), b.max(p[0]), c.min(p[1]), d.max(p[1])],
        })
    })
}

/// Ranges with the same metres per pixel in x and y: the box `b` padded by
/// 5 % (at least 1 m span), `right_px` pixels kept free right of it (for
/// labels), and widened in one direction to the aspect of the plotting area
/// `px = (width, height)`, centred on the box. With `m = max(dx / (w -
/// right_px), dy / h)` metres per pixel, the x range spans `m w` and the y
/// range `m h`.
fn equal_axes(b: [f64; 4], px: (u32, u32), right_px: u32) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (f64::from(px.0.max(1)), f64::from(px.1.max(1)));
    let free = f64::from(right_px).min(0.5 * w);
    let span = (b[1] - b[0]).max(b[3] - b[2]).max(1.0);
    let pad = 0.05 * span;
    let (dx, dy) = (b[1] - b[0] + 2.0 * pad, b[3] - b[2] + 2.0 * pad);
    let mpp = (dx / (w - free)).max(dy / h);
    // Centre the box in the part of the width left of the free margin.
    let cx = 0.5 * (b[0] + b[1]) + 0.5 * free * mpp;
    let cy = 0.5 * (b[2] + b[3]);
    (
        (cx - 0.5 * mpp * w, cx + 0.5 * mpp * w),
        (cy - 0.5 * mpp * h, cy + 0.5 * mpp * h),
    )
}

fn draw_err(e: impl std::fmt::Display) -> String {
    format!("drawing the plot failed: {e}")
}

/// The plots' chart: metres (or seconds) against metres.
type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The series' legend, upper right, of both plots.
fn draw_legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> std::result::Result<(), String> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .draw()
        .map_err(draw_err)
}

/// Chart frame shared by the measuring and the drawing pass.
fn tip_chart<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, Shift>,
    title: &str,
    xr: (f64, f64),
    yr: (f64, f64),
) -> std::result::Result<Chart<'a, 'b>, String> {
    ChartBuilder::on(root)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(draw_err)
}

/// Render `tip.svg`; also the pixels per metre in x and y actually used
/// (equal by construction, returned for checking).
fn render_tip(data: &TipPlot) -> std::result::Result<(String, f64, f64), String> {
    // Pass 1: the size of the plotting area (it does not depend on ranges).
    let px = {
        let mut scratch = String::new();
        let root = SVGBackend::with_string(&mut scratch, TIP_SIZE).into_drawing_area();
        let chart = tip_chart(&root, &data.title, (0.0, 1.0), (0.0, 1.0))?;
        chart.plotting_area().dim_in_pixel()
    };
    let snap_pts = data.snapshots.iter().flat_map(|s| s.points.iter());
    let all = data
        .planned
        .iter()
        .chain(&data.simulated)
        .chain(&data.waypoints)
        .chain(snap_pts);
    let mut b = bounds(all).unwrap_or([0.0, 1.0, 0.0, 1.0]);
    if data.ground_y.is_finite() {
        b[2] = b[2].min(data.ground_y);
        b[3] = b[3].max(data.ground_y);
    }
    let (xr, yr) = equal_axes(b, px, 80);
    let tol = 0.5 * (xr.1 - xr.0) / f64::from(px.0.max(1));

    let mut svg = String::new();
    let scale;
    {
        let root = SVGBackend::with_string(&mut svg, TIP_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = tip_chart(&root, &data.title, xr, yr)?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .axis_desc_style(("sans-serif", 18))
            .label_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(draw_err)?;
        let p0 = chart.backend_coord(&(xr.0, yr.0));
        let p1 = chart.backend_coord(&(xr.1, yr.1));
        scale = (
            f64::from(p1.0 - p0.0) / (xr.1 - xr.0),
            f64::from(p0.1 - p1.1) / (yr.1 - yr.0),
        );

        if data.ground_y.is_finite() {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(xr.0, yr.0), (xr.1, data.ground_y)],
                    GROUND.mix(0.25).filled(),
                )))
                .map_err(draw_err)?
                .label(format!("ground (y = {} m)", data.ground_y))
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 20, y + 6)], GROUND.mix(0.25).filled())
                });
            chart
                .draw_series(LineSeries::new(
                    [(xr.0, data.ground_y), (xr.1, data.ground_y)],
                    GROUND.stroke_width(2),
                ))
                .map_err(draw_err)?;
        }
        for (k, snap) in data.snapshots.iter().enumerate() {
            if snap.rigid.len() > 1 {
                let series = chart
                    .draw_series(DashedLineSeries::new(
                        snap.rigid
                            .iter()
                            .filter(|p| finite(p))
                            .map(|p| (p[0], p[1])),
                        8,
                        5,
                        BOOM.mix(0.45).stroke_width(2),
                    ))
                    .map_err(draw_err)?;
                if k == 0 {
                    series
                        .label("rigid boom (same joint angles)")
                        .legend(|(x, y)| {
                            PathElement::new(
                                vec![(x, y), (x + 20, y)],
                                BOOM.mix(0.45).stroke_width(2),
                            )
                        });
                }
            }
            let pts = thin_track(&snap.points, tol);
            let style = BOOM.mix(0.75).stroke_width(4);
            let series = chart
                .draw_series(LineSeries::new(pts.iter().copied(), style))
                .map_err(draw_err)?;
            if k == 0 {
                series
                    .label("boom (labelled with its time)")
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], BOOM.stroke_width(4))
                    });
            }
            let marks = if snap.joints.is_empty() {
                &snap.points
            } else {
                &snap.joints
            };
            chart
                .draw_series(
                    marks
                        .iter()
                        .filter(|p| finite(p))
                        .map(|p| Circle::new((p[0], p[1]), 3, BOOM.filled())),
                )
                .map_err(draw_err)?;
            if let Some(tip) = snap.points.iter().rev().find(|p| finite(p)) {
                let label = format!("t = {:.2} s", snap.t_s);
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at((tip[0], tip[1]))
                            + Text::new(label, (6, 6), ("sans-serif", 14).into_font().color(&BOOM)),
                    ))
                    .map_err(draw_err)?;
            }
        }
        chart
            .draw_series(LineSeries::new(
                thin_track(&data.simulated, tol),
                SIMULATED.stroke_width(3),
            ))
            .map_err(draw_err)?
            .label("simulated tip")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], SIMULATED.stroke_width(2))
            });
        chart
            .draw_series(LineSeries::new(
                thin_track(&data.planned, tol),
                PLANNED.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label("planned tip")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], PLANNED.stroke_width(2)));
        if !data.waypoints.is_empty() {
            chart
                .draw_series(
                    data.waypoints
                        .iter()
                        .filter(|p| finite(p))
                        .map(|p| Cross::new((p[0], p[1]), 6, BLACK.stroke_width(2))),
                )
                .map_err(draw_err)?
                .label("waypoints")
                .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
        }
        draw_legend(&mut chart)?;
        root.present().map_err(draw_err)?;
    }
    Ok((svg, scale.0, scale.1))
}

/// `tip.svg` as text: planned and simulated tip tracks, waypoints, ground
/// and the boom at a few instants, with equal axes (the same metres per
/// pixel in x and y, so shapes and deflections are not distorted).
pub fn render_tip_svg(data: &TipPlot) -> Result<String> {
    render_tip(data)
        .map(|r| r.0)
        .map_err(|e| Error::io("tip.svg", e))
}

/// Render [`render_tip_svg`] and write it atomically to `path`.
pub fn tip_svg(path: &Path, data: &TipPlot) -> Result<()> {
    let svg = render_tip(data).map_err(|e| Error::io(path, e))?.0;
    atomic_write(path, svg.as_bytes())
}

fn render_error(data: &ErrorPlot) -> std::result::Result<String, String> {
    let tb = bounds(
        data.tip_error
            .iter()
            .chain(&data.residual)
            .chain(&data.ringing)
            .chain(&data.creep),
    );
    let (mut t0, mut t1, mut ymax) = match tb {
        Some(b) => (b[0], b[1], b[3].max(0.0)),
        None => (0.0, 1.0, 0.0),
    };
    if let Some(ts) = data.settle_start_s.filter(|v| v.is_finite()) {
        t0 = t0.min(ts);
        t1 = t1.max(ts);
    }
    if t1 <= t0 {
        t1 = t0 + 1.0;
    }
    for tol in [data.max_tip_error, data.max_residual]
        .into_iter()
        .flatten()
    {
        if tol.is_finite() {
            ymax = ymax.max(tol);
        }
    }
    // Headroom above the data for the legend.
    let ymax = if ymax > 0.0 { 1.4 * ymax } else { 1.0 };

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, ERROR_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&data.title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(t0..t1, 0.0..ymax)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc("distance (m)")
            .y_label_formatter(&|v| format!("{v:.3}"))
            .axis_desc_style(("sans-serif", 18))
            .label_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(draw_err)?;
        let columns = chart.plotting_area().dim_in_pixel().0;

        let settle = data.settle_start_s.filter(|v| v.is_finite());
        if let Some(ts) = settle {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(ts, 0.0), (t1, ymax)],
                    SETTLE.mix(0.15).filled(),
                )))
                .map_err(draw_err)?
                .label(format!("settle window (motion ends at {ts:.2} s)"))
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 20, y + 6)], SETTLE.mix(0.3).filled())
                });
            chart
                .draw_series(DashedLineSeries::new(
                    [(ts, 0.0), (ts, ymax)],
                    6,
                    4,
                    SETTLE.stroke_width(2),
                ))
                .map_err(draw_err)?;
        }
        if let Some(tol) = data.max_tip_error.filter(|v| v.is_finite()) {
            chart
                .draw_series(DashedLineSeries::new(
                    [(t0, tol), (t1, tol)],
                    10,
                    5,
                    TOL_TIP.stroke_width(2),
                ))
                .map_err(draw_err)?
                .label(format!("max_tip_error = {tol} m"))
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], TOL_TIP.stroke_width(2))
                });
        }
        if let Some(tol) = data.max_residual.filter(|v| v.is_finite()) {
            let from = settle.unwrap_or(t0);
            chart
                .draw_series(DashedLineSeries::new(
                    [(from, tol), (t1, tol)],
                    4,
                    4,
                    TOL_RES.stroke_width(2),
                ))
                .map_err(draw_err)?
                .label(format!("max_residual = {tol} m"))
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], TOL_RES.stroke_width(2))
                });
        }
        chart
            .draw_series(LineSeries::new(
                thin_series(&data.tip_error, t0, t1, columns),
                PLANNED.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label("tip error |tip - planned tip|")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], PLANNED.stroke_width(2)));
        if !data.residual.is_empty() {
            chart
                .draw_series(LineSeries::new(
                    thin_series(&data.residual, t0, t1, columns),
                    SIMULATED.stroke_width(2),
                ))
                .map_err(draw_err)?
                .label("residual: |tip - tip at rest|")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], SIMULATED.stroke_width(2))
                });
        }
        let (ring_m, creep_m) = match data.ringing_creep_m {
            Some([r, c]) => (
                format!(" (ringing_m = {r:.4} m)"),
                format!(" (creep_m = {c:.4} m)"),
            ),
            None => (String::new(), String::new()),
        };
        for (series, colour, label) in [
            (
                &data.ringing,
                RINGING,
                format!("ringing: |tip - trend|{ring_m}"),
            ),
            (
                &data.creep,
                CREEP,
                format!("creep: |trend - trend at rest|{creep_m}"),
            ),
        ] {
            if series.is_empty() {
                continue;
            }
            chart
                .draw_series(LineSeries::new(
                    thin_series(series, t0, t1, columns),
                    colour.stroke_width(2),
                ))
                .map_err(draw_err)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        draw_legend(&mut chart)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

/// `error.svg` as text: tip error over time, the settle window shaded from
/// the end of the motion, the residual deviation in it, and the tolerance
/// lines where given.
pub fn render_error_svg(data: &ErrorPlot) -> Result<String> {
    render_error(data).map_err(|e| Error::io("error.svg", e))
}

/// Render [`render_error_svg`] and write it atomically to `path`.
pub fn error_svg(path: &Path, data: &ErrorPlot) -> Result<()> {
    let svg = render_error(data).map_err(|e| Error::io(path, e))?;
    atomic_write(path, svg.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3-link boom on a straight tip path, simulated with a decaying sway.
    pub(super) fn sample() -> (TipPlot, ErrorPlot) {
        let base = [0.0, 3.2];
        let lens = [10.0, 9.0, 8.0];
        let pose = |a: f64| {
            let angles = [0.9 + 0.3 * a, -0.9 - 0.4 * a, -0.5 + 0.2 * a];
            let mut p = base;
            let mut th = 0.0;
            let mut pts = vec![p];
            for (l, d) in lens.iter().zip(angles) {
                th += d;
                p = [p[0] + l * th.cos(), p[1] + l * th.sin()];
                pts.push(p);
            }
            pts
        };
        let n = 6001;
        let (t_motion, dt) = (5.0, 0.002);
        let mut planned = Vec::new();
        let mut simulated = Vec::new();
        let mut tip_error = Vec::new();
        let mut residual = Vec::new();
        let end = *pose(1.0).last().unwrap();
        for k in 0..n {
            let t = k as f64 * dt;
            let a = (t / t_motion).min(1.0);
            let s = a * a * (3.0 - 2.0 * a);
            let p = *pose(s).last().unwrap();
            let sway = 0.12 * (-0.4 * t).exp() * (2.0 * std::f64::consts::PI * 0.6 * t).sin();
            let q = [p[0] + 0.3 * sway, p[1] + sway];
            if t <= t_motion {
                planned.push(p);
            }
            simulated.push(q);
            tip_error.push([t, (q[0] - p[0]).hypot(q[1] - p[1])]);
            if t >= t_motion {
                residual.push([t, (q[0] - end[0]).hypot(q[1] - end[1])]);
            }
        }
        let tip = TipPlot {
            title: "pump-42m5: tip track".into(),
            planned,
            simulated,
            waypoints: vec![*pose(0.0).last().unwrap(), end],
            ground_y: 0.0,
            snapshots: [0.0, 0.5, 1.0]
                .iter()
                .map(|&a| BoomSnapshot {
                    t_s: a * t_motion,
                    points: pose(a * a * (3.0 - 2.0 * a)),
                    joints: vec![],
                    rigid: vec![],
                })
                .collect(),
        };
        let err = ErrorPlot {
            title: "pump-42m5: tip error and residual vibration".into(),
            tip_error,
            settle_start_s: Some(t_motion),
            ringing: residual.iter().map(|p| [p[0], 0.8 * p[1]]).collect(),
            creep: residual.iter().map(|p| [p[0], 0.2 * p[1]]).collect(),
            ringing_creep_m: Some([0.0123, 0.0045]),
            residual,
            max_tip_error: Some(0.15),
            max_residual: Some(0.05),
        };
        (tip, err)
    }

    fn has_text(svg: &str, text: &str) -> bool {
        svg.contains(&format!(">\n{text}\n</text>"))
    }

    #[test]
    fn tip_plot_has_equal_axes_and_all_text() {
        let (tip, _) = sample();
        let (svg, sx, sy) = render_tip(&tip).unwrap();
        // Pixel coordinates are integers: allow one pixel over the plot.
        assert!(sx > 10.0, "{sx} px/m");
        assert!((sx - sy).abs() / sx < 2e-3, "x {sx} px/m, y {sy} px/m");
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        for t in [
            "pump-42m5: tip track",
            "x (m)",
            "y (m)",
            "planned tip",
            "simulated tip",
            "waypoints",
            "ground (y = 0 m)",
            "boom (labelled with its time)",
            "t = 0.00 s",
            "t = 2.50 s",
            "t = 5.00 s",
        ] {
            assert!(has_text(&svg, t), "missing text `{t}`");
        }
    }

    #[test]
    fn equal_axes_for_tall_and_wide_boxes() {
        for b in [
            [0.0, 40.0, 0.0, 2.0],
            [0.0, 1.0, -30.0, 30.0],
            [5.0, 5.0, 1.0, 1.0],
        ] {
            let px = (900, 700);
            let ((x0, x1), (y0, y1)) = equal_axes(b, px, 80);
            let (mx, my) = ((x1 - x0) / 900.0, (y1 - y0) / 700.0);
            assert!((mx - my).abs() <= 1e-12 * mx.max(my), "{b:?}");
            // The box is inside, the free margin right of it.
            assert!(x0 < b[0] && b[1] + 80.0 * mx <= x1 + 1e-9 && y0 < b[2] && b[3] < y1);
        }
    }

    #[test]
    fn error_plot_has_text_and_keeps_the_peak() {
        let (_, mut err) = sample();
        // A one-sample spike that thinning must not lose.
        err.tip_error[1234][1] = 0.5;
        let svg = render_error_svg(&err).unwrap();
        for t in [
            "pump-42m5: tip error and residual vibration",
            "t (s)",
            "distance (m)",
            "settle window (motion ends at 5.00 s)",
            "max_tip_error = 0.15 m",
            "max_residual = 0.05 m",
            "tip error |tip - planned tip|",
            "residual: |tip - tip at rest|",
            "ringing: |tip - trend| (ringing_m = 0.0123 m)",
            "creep: |trend - trend at rest| (creep_m = 0.0045 m)",
        ] {
            assert!(has_text(&svg, t), "missing text `{t}`");
        }
        let columns = 900;
        let thin = thin_series(&err.tip_error, 0.0, 12.0, columns);
        assert!(thin.len() <= 4 * columns as usize + 4, "{}", thin.len());
        assert!(thin.len() < err.tip_error.len() / 2);
        assert!(thin.contains(&(err.tip_error[1234][0], 0.5)));
        assert!(thin.windows(2).all(|w| w[0].0 < w[1].0), "time order");
        // Every column keeps its extremes: compare with a direct scan.
        let col = |t: f64| ((t / 12.0) * f64::from(columns)).floor() as i64;
        for c in [0i64, 100, 450, 899] {
            let in_col = err.tip_error.iter().filter(|p| col(p[0]) == c);
            let max = in_col.clone().map(|p| p[1]).fold(f64::MIN, f64::max);
            let min = in_col.map(|p| p[1]).fold(f64::MAX, f64::min);
            let kept: Vec<f64> = thin.iter().filter(|p| col(p.0) == c).map(|p| p.1).collect();
            assert!(kept.contains(&max) && kept.contains(&min), "column {c}");
        }
    }

    #[test]
    fn thin_track_stays_within_tolerance() {
        let pts: Vec<[f64; 2]> = (0..10_000)
            .map(|k| {
                let a = k as f64 * 1e-3;
                [a.cos() * 10.0, a.sin() * 10.0]
            })
            .collect();
        let tol = 0.05;
        let thin = thin_track(&pts, tol);
        assert!(thin.len() <= pts.len() / 5 + 1, "{}", thin.len());
        assert_eq!(thin[0], (pts[0][0], pts[0][1]));
        assert_eq!(*thin.last().unwrap(), (pts[9999][0], pts[9999][1]));
        // Every dropped point is within `tol` of the last kept one before it.
        let mut j = 0;
        for p in &pts {
            if j + 1 < thin.len() && (p[0], p[1]) == thin[j + 1] {
                j += 1;
            }
            assert!((p[0] - thin[j].0).hypot(p[1] - thin[j].1) < tol + 1e-12);
        }
    }

    #[test]
    fn empty_and_non_finite_data_render_without_panic() {
        assert!(render_tip_svg(&TipPlot::default()).is_ok());
        assert!(render_error_svg(&ErrorPlot::default()).is_ok());
        let tip = TipPlot {
            planned: vec![[f64::NAN, 1.0], [1.0, 2.0]],
            simulated: vec![[f64::INFINITY, 0.0]],
            ground_y: f64::NAN,
            snapshots: vec![BoomSnapshot {
                t_s: 1.0,
                points: vec![],
                joints: vec![],
                rigid: vec![],
            }],
            ..TipPlot::default()
        };
        assert!(render_tip_svg(&tip).is_ok());
        let err = ErrorPlot {
            tip_error: vec![[0.0, f64::NAN], [1.0, 0.1]],
            settle_start_s: Some(f64::NAN),
            max_tip_error: Some(f64::INFINITY),
            ..ErrorPlot::default()
        };
        assert!(render_error_svg(&err).is_ok());
    }

    #[test]
    fn files_are_written_and_deterministic() {
        let (tip, err) = sample();
        let d = tempfile::tempdir().unwrap();
        let (pt, pe) = (d.path().join("tip.svg"), d.path().join("error.svg"));
        tip_svg(&pt, &tip).unwrap();
        error_svg(&pe, &err).unwrap();
        assert_eq!(
            std::fs::read_to_string(&pt).unwrap(),
            render_tip_svg(&tip).unwrap()
        );
        assert_eq!(
            std::fs::read_to_string(&pe).unwrap(),
            render_error_svg(&err).unwrap()
        );
        // Thinned: a 6001-sample run gives files of tens of kB.
        assert!(std::fs::metadata(&pe).unwrap().len() < 200_000);
    }

    #[test]
    #[ignore = "writes /tmp/plot_check for looking at the plots"]
    fn write_samples_for_viewing() {
        let (tip, err) = sample();
        tip_svg(Path::new("/tmp/plot_check/tip.svg"), &tip).unwrap();
        error_svg(Path::new("/tmp/plot_check/error.svg"), &err).unwrap();
    }
}
