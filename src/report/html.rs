//! `report.html` (interface.md "Output files") and `check`'s `index.html`.
//!
//! One self-contained page per run: the data it draws embedded as JSON in a
//! `<script type="application/json">` element, the script and styles inline
//! (`html/page.js`, `html/page.css`, no library, no network). The page draws
//! the deflected boom from the modal coordinates with the model's kinematics
//! (model.md 2-3) and the cylinders pin to pin (model.md 6); [`geometry`] is
//! the same computation in Rust (used by `tip.svg` and the tests), over the
//! same sampled shape tables ([`LinkDraw`]) the page receives.
//!
//! Display decimation only (the CSV files keep every sample): at most
//! [`MAX_FRAMES`] animation frames and [`MAX_POINTS`] points per plotted
//! series, the latter by peak-keeping buckets (each bucket keeps its least
//! and its largest value, so no limit excursion disappears from a plot).

use super::Table;
use crate::config::{BeamKinematics, BoomSpec};
use crate::hydraulics::{JointCylinder, first_frequencies};
use crate::model::Model;
use crate::model::kinematics::rotate;
use crate::model::shapes::{CantileverMode, MAX_MODES, gauss_legendre};
use crate::timing::timing_limits;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// Most animation frames embedded in a page.
pub const MAX_FRAMES: usize = 400;
/// Most points per plotted series.
pub const MAX_POINTS: usize = 1200;
/// Straight segments per drawn link (the beam shape sampled at
/// `SEGMENTS + 1` evenly spaced points).
pub const SEGMENTS: usize = 12;
/// The files `solve` writes beside `report.html`, linked from it.
pub const SOLVE_OUTPUTS: [&str; 5] = ["plan.csv", "sim.csv", "report.json", "tip.svg", "error.svg"];
/// The files `simulate --plan` writes beside `report.html`.
pub const SIMULATE_OUTPUTS: [&str; 2] = ["sim.csv", "report.json"];
/// Poses along the plan at which the first frequencies are computed.
const FREQUENCY_POSES: usize = 60;

/// Sampled mode-shape data of one link, as the page receives it: at
/// `xi_k = k / SEGMENTS` the shapes `phi_p(xi_k)` (1) and the foreshortening
/// integrals `G_pr(x_k) = int_0^x_k phi_p'(s) phi_r'(s) ds` (1/m, model.md 3;
/// zero for linear and paper kinematics), so that a point of the link is
/// `[x_k - 1/2 q^T G_k q, phi_k^T q]` in the link frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkDraw {
    /// Link name.
    pub name: String,
    /// m.
    pub length: f64,
    /// Number of modes `m_i`.
    pub modes: usize,
    /// Index of `alpha_i` in `z` (`q_ip` at `offset + p`).
    pub offset: usize,
    /// m, `x_k = xi_k l`.
    pub x: Vec<f64>,
    /// `phi[k][p]`.
    pub phi: Vec<Vec<f64>>,
    /// `g[k][p m + r]` (1/m).
    pub g: Vec<Vec<f64>>,
    /// `phi_p'(l)` (1/m): the tip slope `psi_i = tip_slope . q_i`.
    pub tip_slope: Vec<f64>,
}

/// A cylinder's pins: `a` in the parent frame (origin joint `i`, axes along
/// link `i-1`'s tip tangent; inertial for joint 1), `b` in link `i`'s base
/// frame (m, model.md 6), and its stroke range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CylinderDraw {
    /// 0-based joint.
    pub joint: usize,
    /// m.
    pub a: [f64; 2],
    /// m.
    pub b: [f64; 2],
    /// m, `[y_min, y_max]`.
    pub range: [f64; 2],
}

/// The boom as the page draws it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoomDraw {
    /// m, joint 1.
    pub base: [f64; 2],
    /// m.
    pub ground_y: f64,
    /// m, least joint height above the ground.
    pub clearance: f64,
    /// `true` for the paper's kinematics (`o_{i+1} = o_i + A(theta_i) [l_i, 0]`,
    /// no tip slope carried).
    pub paper: bool,
    /// Links, base to tip.
    pub links: Vec<LinkDraw>,
    /// Cylinders, where given.
    pub cylinders: Vec<CylinderDraw>,
}

/// Animation frames: the simulated and the planned state at the same times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frames {
    /// s.
    pub t: Vec<f64>,
    /// Index of each frame in `sim.csv`'s rows.
    pub row: Vec<usize>,
    /// Simulated `z = (alpha_1, q_1, alpha_2, q_2, ..)` per frame.
    pub sim: Vec<Vec<f64>>,
    /// Planned `z` (the plan's angles and static deflection) per frame,
    /// interpolated in time; the last planned pose after the motion.
    pub plan: Vec<Vec<f64>>,
}

/// One plotted series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    /// Legend label.
    pub label: String,
    /// s.
    pub t: Vec<f64>,
    /// Values in the plot's unit.
    pub y: Vec<f64>,
}

/// A limit line of a plot; values beyond it are drawn as broken.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Limit {
    /// Legend label.
    pub label: String,
    /// Value in the plot's unit.
    pub value: f64,
    /// `true`: values above break it; `false`: values below.
    pub upper: bool,
    /// Indices of the curves it judges (empty: drawn for reference only).
    pub curves: Vec<usize>,
}

/// One plot under the boom, synchronised with the slider.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plot {
    /// Element id.
    pub id: String,
    /// Title.
    pub title: String,
    /// Unit of the values.
    pub unit: String,
    /// Series.
    pub curves: Vec<Curve>,
    /// Limit lines.
    pub limits: Vec<Limit>,
    /// s, a shaded window from here to the end (the settle window).
    pub window_from: Option<f64>,
    /// What broke a limit (empty: nothing).
    pub broken: Vec<String>,
}

/// Everything `report.html` embeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PageData {
    /// Page title.
    pub title: String,
    /// Summary rows `(label, value)`.
    pub summary: Vec<(String, String)>,
    /// `Some(passed)` when the run was judged.
    pub passed: Option<bool>,
    /// Failures of the check (the plots' broken limits are in
    /// [`Plot::broken`]).
    pub failures: Vec<String>,
    /// Other output files of the run, linked from the page.
    pub outputs: Vec<String>,
    /// Rows of `plan.csv` and of `sim.csv`.
    pub samples: Samples,
    /// s, end of the motion (start of the settle window).
    pub motion_end: f64,
    /// The boom.
    pub boom: BoomDraw,
    /// Animation frames.
    pub frames: Frames,
    /// m, planned tip track.
    pub plan_tip: Vec<[f64; 2]>,
    /// m, simulated tip track.
    pub sim_tip: Vec<[f64; 2]>,
    /// m, the path file's waypoints.
    pub waypoints: Vec<[f64; 2]>,
    /// Plots.
    pub plots: Vec<Plot>,
}

/// Row counts of the run's tables.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Samples {
    /// `plan.csv` rows.
    pub plan: usize,
    /// `sim.csv` rows.
    pub sim: usize,
}

/// What a page is made from.
pub struct PageInput<'a> {
    /// The boom file.
    pub spec: &'a BoomSpec,
    /// The model built from it.
    pub model: &'a Model,
    /// Its cylinders ([`crate::hydraulics::cylinders`]).
    pub cylinders: &'a [Option<JointCylinder>],
    /// `plan.csv`.
    pub plan: &'a Table,
    /// `sim.csv`.
    pub sim: &'a Table,
    /// `report.json`.
    pub report: &'a Value,
    /// m, waypoints of the path file (empty when not known).
    pub waypoints: &'a [[f64; 2]],
    /// Names of the other files written beside the page.
    pub outputs: &'a [&'a str],
}

/// Shape tables of every link (see [`LinkDraw`]); the last point of each is
/// the model's own tip point, so drawn links end exactly on the joints.
pub fn link_tables(model: &Model) -> Vec<LinkDraw> {
    let inext = model.kinematics == BeamKinematics::Inextensible;
    let (sx, sw) = gauss_legendre(24);
    model
        .links
        .iter()
        .map(|l| {
            let m = l.modes;
            let modes: Vec<CantileverMode> = (1..=m).map(CantileverMode::new).collect();
            let mut x = Vec::with_capacity(SEGMENTS + 1);
            let mut phi = Vec::with_capacity(SEGMENTS + 1);
            let mut g = Vec::with_capacity(SEGMENTS + 1);
            for k in 0..=SEGMENTS {
                let xi = k as f64 / SEGMENTS as f64;
                if k == SEGMENTS {
                    x.push(l.tip.x);
                    phi.push(l.tip.phi[..m].to_vec());
                    g.push(
                        (0..m * m)
                            .map(|j| l.tip.g[(j / m) * MAX_MODES + j % m])
                            .collect(),
                    );
                    continue;
                }
                x.push(xi * l.length);
                phi.push(modes.iter().map(|md| md.eval(xi)[0]).collect());
                // G(x) = int_0^x phi_p' phi_r' ds by the model's 24-point rule
                let mut gk = vec![0.0; m * m];
                if inext && xi > 0.0 {
                    for (s, w) in sx.iter().zip(&sw) {
                        let d: Vec<f64> = modes.iter().map(|md| md.eval(s * xi)[1]).collect();
                        for p in 0..m {
                            for r in 0..m {
                                gk[p * m + r] += w * xi * d[p] * d[r] / l.length;
                            }
                        }
                    }
                }
                g.push(gk);
            }
            LinkDraw {
                name: l.name.clone(),
                length: l.length,
                modes: m,
                offset: l.offset,
                x,
                phi,
                g,
                tip_slope: l.tip_slope[..m].to_vec(),
            }
        })
        .collect()
}

/// The boom drawn at one state.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// m, each link's polyline, `SEGMENTS + 1` points from joint `i` to
    /// joint `i+1` (the tip for the last).
    pub links: Vec<Vec<[f64; 2]>>,
    /// m, `o_1 .. o_n` and the tip.
    pub joints: Vec<[f64; 2]>,
    /// rad, `theta_i` of each link frame.
    pub theta: Vec<f64>,
    /// m, each cylinder's pins `[A, B]` in the inertial frame.
    pub cylinders: Vec<[[f64; 2]; 2]>,
}

/// The boom at `z` with the deflection magnified `mag` times (the modal
/// coordinates scaled, so `mag = 1` is the model's kinematics exactly and
/// `mag = 0` the rigid boom), model.md 3:
///
/// ```text
/// R_i(x_k) = o_i + A(theta_i) [x_k - 1/2 q_i^T G_k q_i, phi_k^T q_i]
/// theta_i  = sum_{j<=i} alpha_j + sum_{j<i} psi_j,  o_{i+1} = R_i(l_i)
/// A_i = o_i + A(theta_i - alpha_i) a_i,   B_i = o_i + A(theta_i) b_i
/// ```
///
/// `page.js` computes the same, in the same order.
pub fn geometry(boom: &BoomDraw, z: &[f64], mag: f64) -> Geometry {
    let mut o = boom.base;
    let mut theta = 0.0;
    let mut g = Geometry {
        links: Vec::new(),
        joints: vec![o],
        theta: Vec::new(),
        cylinders: Vec::new(),
    };
    for l in &boom.links {
        let alpha = z[l.offset];
        theta += alpha;
        let q: Vec<f64> = (0..l.modes).map(|p| mag * z[l.offset + 1 + p]).collect();
        let (c, s) = (theta.cos(), theta.sin());
        let pts: Vec<[f64; 2]> = (0..l.x.len())
            .map(|k| link_point(l, k, &q, boom.paper, (c, s), o))
            .collect();
        for cy in boom.cylinders.iter().filter(|cy| cy.joint == g.theta.len()) {
            let pa = rotate((theta - alpha).cos(), (theta - alpha).sin(), cy.a);
            let pb = rotate(c, s, cy.b);
            g.cylinders
                .push([[o[0] + pa[0], o[1] + pa[1]], [o[0] + pb[0], o[1] + pb[1]]]);
        }
        g.theta.push(theta);
        o = *pts.last().unwrap_or(&o);
        g.joints.push(o);
        g.links.push(pts);
        if !boom.paper {
            theta += l.tip_slope.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>();
        }
    }
    g
}

/// Point `k` of link `l`'s drawing table, the link's own frame at `o`
/// rotated by `(cos, sin)` of its angle, with the modal coordinates `q`
/// (already magnified).
#[inline]
fn link_point(
    l: &LinkDraw,
    k: usize,
    q: &[f64],
    paper: bool,
    cs: (f64, f64),
    o: [f64; 2],
) -> [f64; 2] {
    let mut u = 0.0;
    let mut v = 0.0;
    for a in 0..l.modes {
        let sa: f64 = (0..l.modes).map(|b| l.g[k][a * l.modes + b] * q[b]).sum();
        u -= 0.5 * sa * q[a];
        v += l.phi[k][a] * q[a];
    }
    let r = if paper && k + 1 == l.x.len() {
        [l.length, 0.0]
    } else {
        [l.x[k] + u, v]
    };
    let d = rotate(cs.0, cs.1, r);
    [o[0] + d[0], o[1] + d[1]]
}

/// The joints of [`geometry`] (`Geometry::joints`: joint 1, the link ends
/// and the tip) without the links' drawing points: each link's end point
/// only, the same arithmetic.
pub fn joint_points(boom: &BoomDraw, z: &[f64], mag: f64) -> Vec<[f64; 2]> {
    let mut o = boom.base;
    let mut theta = 0.0;
    let mut joints = Vec::with_capacity(boom.links.len() + 1);
    joints.push(o);
    // one buffer for every link's modal coordinates (a page calls this for
    // every simulated row)
    let mut q = Vec::with_capacity(boom.links.iter().map(|l| l.modes).max().unwrap_or(0));
    for l in &boom.links {
        theta += z[l.offset];
        q.clear();
        q.extend((0..l.modes).map(|p| mag * z[l.offset + 1 + p]));
        if let Some(k) = l.x.len().checked_sub(1) {
            o = link_point(l, k, &q, boom.paper, (theta.cos(), theta.sin()), o);
        }
        joints.push(o);
        if !boom.paper {
            theta += l.tip_slope.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>();
        }
    }
    joints
}

/// The boom as the page and `tip.svg` draw it.
pub fn boom_draw(spec: &BoomSpec, model: &Model) -> BoomDraw {
    BoomDraw {
        base: model.base,
        ground_y: spec.ground_y,
        clearance: spec.clearance,
        paper: model.kinematics == BeamKinematics::Paper,
        links: link_tables(model),
        cylinders: spec
            .links
            .iter()
            .enumerate()
            .filter_map(|(i, l)| {
                l.cylinder.as_ref().map(|c| CylinderDraw {
                    joint: i,
                    a: c.parent_point,
                    b: c.link_point,
                    range: c.length_range,
                })
            })
            .collect(),
    }
}

/// Evenly spaced indices into `n` rows, at most `max`, first and last kept.
pub fn frame_rows(n: usize, max: usize) -> Vec<usize> {
    if n <= max {
        return (0..n).collect();
    }
    let mut v: Vec<usize> = (0..max)
        .map(|k| ((k as f64) * (n - 1) as f64 / (max - 1) as f64).round() as usize)
        .collect();
    v.dedup();
    v
}

/// Peak-keeping decimation of `(t, y)` to at most `max` points: the series
/// cut into `max / 2` buckets of consecutive samples, each keeping its least
/// and its largest value in time order (first and last sample kept).
/// Non-finite values are dropped.
pub fn peak_buckets(t: &[f64], y: &[f64], max: usize) -> (Vec<f64>, Vec<f64>) {
    let idx: Vec<usize> = (0..t.len().min(y.len()))
        .filter(|&k| y[k].is_finite() && t[k].is_finite())
        .collect();
    if idx.len() <= max {
        return (
            idx.iter().map(|&k| t[k]).collect(),
            idx.iter().map(|&k| y[k]).collect(),
        );
    }
    let buckets = (max / 2).max(1);
    let mut keep = Vec::with_capacity(max + 2);
    for b in 0..buckets {
        let lo = b * idx.len() / buckets;
        let hi = ((b + 1) * idx.len() / buckets).max(lo + 1);
        let part = &idx[lo..hi];
        let (mut kmin, mut kmax) = (part[0], part[0]);
        for &k in part {
            if y[k] < y[kmin] {
                kmin = k;
            }
            if y[k] > y[kmax] {
                kmax = k;
            }
        }
        keep.push(kmin.min(kmax));
        if kmin != kmax {
            keep.push(kmin.max(kmax));
        }
    }
    keep.dedup();
    (
        keep.iter().map(|&k| t[k]).collect(),
        keep.iter().map(|&k| y[k]).collect(),
    )
}

/// Column `name` of a table (`None` when absent).
fn column(t: &Table, name: &str) -> Option<Vec<f64>> {
    let c = t.headers.iter().position(|h| h == name)?;
    Some(
        t.rows
            .iter()
            .map(|r| r.get(c).copied().unwrap_or(f64::NAN))
            .collect(),
    )
}

/// `z` rows (`alpha_i`, then `q_i_p`) of a table holding those columns
/// (missing modal columns read as zero).
fn z_rows(model: &Model, t: &Table) -> Vec<Vec<f64>> {
    let mut cols = vec![None; model.ndof];
    for (i, l) in model.links.iter().enumerate() {
        cols[l.offset] = t
            .headers
            .iter()
            .position(|h| *h == format!("alpha_{}", i + 1));
        for p in 1..=l.modes {
            cols[l.offset + p] = t
                .headers
                .iter()
                .position(|h| *h == format!("q_{}_{p}", i + 1));
        }
    }
    t.rows
        .iter()
        .map(|r| {
            cols.iter()
                .map(|c| c.and_then(|c| r.get(c).copied()).unwrap_or(0.0))
                .collect()
        })
        .collect()
}

/// Linear interpolation of rows `zs` at times `ts`, held at the ends.
fn z_at(ts: &[f64], zs: &[Vec<f64>], t: f64) -> Vec<f64> {
    let k = ts.partition_point(|&v| v <= t);
    if k == 0 {
        return zs[0].clone();
    }
    if k >= ts.len() {
        return zs[ts.len() - 1].clone();
    }
    let (t0, t1) = (ts[k - 1], ts[k]);
    let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    zs[k - 1]
        .iter()
        .zip(&zs[k])
        .map(|(a, b)| a + w * (b - a))
        .collect()
}

/// A plot of per-cylinder (or single) series from a table.
fn series(t: &[f64], y: &[f64], label: String) -> Curve {
    let (t, y) = peak_buckets(t, y, MAX_POINTS);
    Curve {
        label,
        t: t.iter().map(|&v| round_sig(v, 7)).collect(),
        y: y.iter().map(|&v| round_sig(v, 5)).collect(),
    }
}

/// `v` to `digits` significant digits (display series only: the page's
/// size is mostly digits; the frames keep every bit).
///
/// The value of `format!("{v:.*e}", digits - 1)` read back, without the
/// text for `digits <= 9` and `|v|` in `1e-300 .. 1e300` away from a tie:
/// the mantissa `M = round(v 10^s)` (`10^(digits-1) <= M < 10^digits`)
/// and then `M 10^-s` by one correctly rounded multiplication or division
/// of exact values (the fast path of decimal parsing, `|s| <= 22`), which
/// is what parsing the text gives. Where `v 10^s` lies within `1e-6` of a
/// half-integer (the float product may then round the other way than the
/// exact decimal) or the exponents leave the exact range, the text is used.
/// A page's series take some 20 000 of these.
pub fn round_sig(v: f64, digits: usize) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    if let Some(r) = round_sig_fast(v, digits) {
        return r;
    }
    format!("{v:.*e}", digits - 1).parse().unwrap_or(v)
}

/// [`round_sig`] without formatting, `None` where it cannot be sure.
fn round_sig_fast(v: f64, digits: usize) -> Option<f64> {
    const POW10: [f64; 23] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
        1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
    ];
    const NEG_POW10: [f64; 23] = [
        1e0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13,
        1e-14, 1e-15, 1e-16, 1e-17, 1e-18, 1e-19, 1e-20, 1e-21, 1e-22,
    ];
    let a = v.abs();
    // below 1e9 the product's rounding error (< 1.2e-7) stays inside the
    // tie guard
    if !((1..=9).contains(&digits) && (1e-300..1e300).contains(&a)) {
        return None;
    }
    // decimal exponent e with 10^e <= a < 10^(e+1) (checked below): with
    // `2^b <= a < 2^(b+1)`, `e` is `e0 = floor(b log10 2)` or `e0 + 1`
    // (`78913 / 2^18` is log10 2 to 8e-7), decided by `a >= 10^(e0+1)`,
    // without `log10`. An `e` one too large or too small (the float powers
    // of ten are rounded) leaves the mantissa `m` outside
    // `10^(digits-1) .. 10^digits`, and the text is used, except where `a`
    // rounds up to the power of ten itself, the value both give.
    let b = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    let e0 = (b * 78_913) >> 18;
    let up = e0 + 1;
    let ten_up = match usize::try_from(up) {
        Ok(k) if k < POW10.len() => POW10[k],
        Ok(_) => return None,
        Err(_) => *NEG_POW10.get(up.unsigned_abs() as usize)?,
    };
    let e = if a >= ten_up { up } else { e0 };
    let s = digits as i32 - 1 - e;
    if s.unsigned_abs() as usize >= POW10.len() {
        return None;
    }
    let p = POW10[s.unsigned_abs() as usize];
    // exact when `s >= 0` and `a 10^s` < 2^53 is exact, else one rounding
    let x = if s >= 0 { a * p } else { a / p };
    // `round` and `trunc` of `0 < x < 1e11` by the integer conversion
    // (exact; the fraction `x - t` is exact below 2^52)
    let t = x as u64 as f64;
    let frac = x - t;
    let m = if frac >= 0.5 { t + 1.0 } else { t };
    let lo = POW10[digits - 1];
    if (frac - 0.5).abs() < 1e-6 || !(lo..10.0 * lo).contains(&m) {
        return None;
    }
    let r = if s >= 0 { m / p } else { m * p };
    Some(r.copysign(v))
}

/// Messages for every curve value beyond a limit of the plot.
fn judge(plot: &mut Plot) {
    for (i, c) in plot.curves.iter().enumerate() {
        for lim in plot.limits.iter().filter(|l| l.curves.contains(&i)) {
            let worst = if lim.upper {
                c.y.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            } else {
                c.y.iter().copied().fold(f64::INFINITY, f64::min)
            };
            let broke = if lim.upper {
                worst > lim.value
            } else {
                worst < lim.value
            };
            if broke && worst.is_finite() {
                plot.broken.push(format!(
                    "{}: {} {:.4} {} beyond {} {:.4} {}",
                    plot.title, c.label, worst, plot.unit, lim.label, lim.value, plot.unit
                ));
            }
        }
    }
}

fn plot(id: &str, title: &str, unit: &str, curves: Vec<Curve>, mut limits: Vec<Limit>) -> Plot {
    for l in limits.iter_mut().filter(|l| l.curves.is_empty()) {
        l.curves = (0..curves.len()).collect();
    }
    let mut p = Plot {
        id: id.into(),
        title: title.into(),
        unit: unit.into(),
        curves,
        limits,
        window_from: None,
        broken: Vec::new(),
    };
    judge(&mut p);
    p
}

fn limit(label: &str, value: f64, upper: bool) -> Limit {
    Limit {
        label: label.into(),
        value,
        upper,
        curves: Vec::new(),
    }
}

/// Summary rows from `report.json` (what the stdout summary says).
fn summary_rows(r: &Value) -> Vec<(String, String)> {
    let f = |v: &Value| v.as_f64();
    let s = |v: &Value| match v {
        Value::String(s) => Some(s.clone()),
        Value::Null => None,
        other => Some(other.to_string()),
    };
    let mut rows = Vec::new();
    let mut push = |k: &str, v: Option<String>| {
        if let Some(v) = v {
            rows.push((k.to_string(), v));
        }
    };
    push(
        "boom",
        match &r["boom"] {
            Value::Object(_) => s(&r["boom"]["name"]).map(|n| {
                format!(
                    "{n} ({}, {} links)",
                    s(&r["boom"]["source"]).unwrap_or_default(),
                    r["boom"]["links"]
                )
            }),
            other => s(other),
        },
    );
    push(
        "path",
        s(&r["path"]["file"]).map(|p| {
            format!(
                "{p}: {} waypoints, {:.2} m, {} samples",
                r["path"]["waypoints"],
                f(&r["path"]["length_m"]).unwrap_or(f64::NAN),
                r["path"]["samples"]
            )
        }),
    );
    push("plan", s(&r["plan"]));
    push(
        "planner",
        s(&r["planner"]["kind"]).map(|k| {
            format!(
                "{k}: {}, {} iterations, residual {:.2e} m",
                s(&r["planner"]["status"]).unwrap_or_default(),
                r["planner"]["iterations"],
                f(&r["planner"]["max_position_residual_m"]).unwrap_or(f64::NAN)
            )
        }),
    );
    push(
        "motion",
        f(&r["timing"]["duration_s"]).map(|d| {
            format!(
                "{d:.2} s ({} law; time-optimal {:.2} s, ratio {:.2})",
                s(&r["timing"]["profile"]).unwrap_or_default(),
                f(&r["timing"]["time_optimal_duration_s"]).unwrap_or(f64::NAN),
                f(&r["timing"]["ratio_to_optimal"]).unwrap_or(f64::NAN)
            )
        }),
    );
    push(
        "simulation",
        s(&r["simulation"]["actuator"]).map(|a| {
            format!(
                "{a} actuator, {} feed-forward, {:.2} s simulated in {} steps",
                s(&r["simulation"]["feedforward"]).unwrap_or_default(),
                f(&r["simulation"]["simulated_s"]).unwrap_or(f64::NAN),
                r["simulation"]["steps"]
            )
        }),
    );
    push(
        "tip error",
        f(&r["tip_error"]["max_m"]).map(|m| {
            format!(
                "max {m:.4} m, RMS {:.4} m, final {:.4} m",
                f(&r["tip_error"]["rms_m"]).unwrap_or(f64::NAN),
                f(&r["tip_error"]["final_m"]).unwrap_or(f64::NAN)
            )
        }),
    );
    push(
        "residual",
        f(&r["residual_vibration"]["amplitude_m"]).map(|a| {
            format!(
                "{a:.4} m, settles in {} (window {:.1} s)",
                f(&r["residual_vibration"]["settling_time_s"])
                    .map(|v| format!("{v:.2} s"))
                    .unwrap_or_else(|| "never".into()),
                f(&r["residual_vibration"]["window_s"]).unwrap_or(f64::NAN)
            )
        }),
    );
    push(
        "modes",
        f(&r["modes"]["first_hz_start"]).map(|a| {
            format!(
                "first {a:.3} Hz at start, {:.3} Hz at end",
                f(&r["modes"]["first_hz_end"]).unwrap_or(f64::NAN)
            )
        }),
    );
    push(
        "limits used",
        f(&r["limits"]["max_force_ratio"]).map(|fr| {
            format!(
                "stroke speed {:.0} %, pump flow {:.0} %, force {:.0} %, least clearance {:.2} m",
                100.0 * f(&r["limits"]["max_stroke_speed_ratio"]).unwrap_or(f64::NAN),
                100.0 * f(&r["limits"]["max_flow_ratio"]).unwrap_or(f64::NAN),
                100.0 * fr,
                f(&r["limits"]["min_clearance_m"]).unwrap_or(f64::NAN)
            )
        }),
    );
    rows
}

/// The page's data (see [`PageData`]).
pub fn page_data(inp: &PageInput) -> crate::Result<PageData> {
    let (spec, model) = (inp.spec, inp.model);
    let n = model.n;
    let boom = boom_draw(spec, model);
    let need = |t: &Table, file: &str, name: &str| {
        column(t, name).ok_or_else(|| crate::Error::input(file, format!("no column {name}")))
    };
    let st = need(inp.sim, "sim.csv", "t")?;
    if st.is_empty() || inp.plan.rows.is_empty() {
        return Err(crate::Error::input("report.html", "no samples to draw"));
    }
    let pt = need(inp.plan, "plan.csv", "t")?;
    let sim_z = z_rows(model, inp.sim);
    let plan_z = z_rows(model, inp.plan);
    // the first frequencies along the plan (an eigen-solve a pose) on a
    // thread of their own while the rest of the page is put together
    std::thread::scope(|sc| {
        let freq = sc.spawn(|| plan_frequencies(inp, &pt, &plan_z));
        let motion_end = *pt.last().unwrap_or(&0.0);
        let rows = frame_rows(st.len(), MAX_FRAMES);
        let frames = Frames {
            t: rows.iter().map(|&k| st[k]).collect(),
            sim: rows.iter().map(|&k| sim_z[k].clone()).collect(),
            plan: rows.iter().map(|&k| z_at(&pt, &plan_z, st[k])).collect(),
            row: rows,
        };
        let xy = |t: &Table, file: &str| -> crate::Result<Vec<[f64; 2]>> {
            let (x, y) = (need(t, file, "tip_x")?, need(t, file, "tip_y")?);
            let k = frame_rows(x.len(), MAX_POINTS);
            Ok(k.iter()
                .map(|&k| [round_sig(x[k], 7), round_sig(y[k], 7)])
                .collect())
        };
        let plan_tip = xy(inp.plan, "plan.csv")?;
        let sim_tip = xy(inp.sim, "sim.csv")?;

        let mut plots = Vec::new();
        // tip error and residual window
        {
            let mut curves = Vec::new();
            if let Some(e) = column(inp.sim, "tip_error") {
                curves.push(series(&st, &e, "tip error |tip - planned|".into()));
            }
            let (x, y) = (
                need(inp.sim, "sim.csv", "tip_x")?,
                need(inp.sim, "sim.csv", "tip_y")?,
            );
            let rest = [*x.last().unwrap_or(&0.0), *y.last().unwrap_or(&0.0)];
            let k0 = st.partition_point(|&v| v < motion_end);
            let res: Vec<f64> = (k0..st.len())
                .map(|k| (x[k] - rest[0]).hypot(y[k] - rest[1]))
                .collect();
            curves.push(series(
                &st[k0..],
                &res,
                "|tip - final rest| after the motion".into(),
            ));
            let mut lims = Vec::new();
            if let Some(v) = spec.check.max_tip_error {
                lims.push(limit("max_tip_error", v, true));
            }
            let mut lims: Vec<Limit> = lims
                .into_iter()
                .map(|l| Limit {
                    curves: vec![0],
                    ..l
                })
                .collect();
            if let Some(v) = spec.check.max_residual {
                // the tolerance is on half the peak-to-peak deviation, not on
                // this distance: drawn for reference, judged in the summary
                lims.push(Limit {
                    curves: vec![usize::MAX],
                    ..limit("max_residual (on half peak-to-peak)", v, true)
                });
            }
            let mut p = plot(
                "tip-error",
                "Tip error and residual vibration",
                "m",
                curves,
                lims,
            );
            p.window_from = Some(motion_end);
            plots.push(p);
        }
        // force ratio per cylinder against the margin
        let cyl: Vec<usize> = boom.cylinders.iter().map(|c| c.joint).collect();
        {
            let curves = cyl
                .iter()
                .filter_map(|&i| {
                    column(inp.plan, &format!("force_ratio_{}", i + 1))
                        .map(|y| series(&pt, &y, format!("cylinder {}", i + 1)))
                })
                .collect::<Vec<_>>();
            if !curves.is_empty() {
                let m = spec.limits.force_margin;
                plots.push(plot(
                    "force-ratio",
                    "Planned force ratio (required / available force)",
                    "1",
                    curves,
                    vec![
                        limit("force_margin", m, true),
                        limit("-force_margin", -m, false),
                    ],
                ));
            }
        }
        // stroke speed ratio per cylinder
        {
            let lims = timing_limits(spec);
            let curves = cyl
                .iter()
                .filter_map(|&i| {
                    let c = lims.cylinders.get(i)?.as_ref()?;
                    let v = column(inp.plan, &format!("stroke_speed_{}", i + 1))?;
                    let r: Vec<f64> = v
                        .iter()
                        .map(|&v| {
                            if v >= 0.0 {
                                v / c.max_extend_speed
                            } else {
                                v / c.max_retract_speed
                            }
                        })
                        .collect();
                    Some(series(&pt, &r, format!("cylinder {}", i + 1)))
                })
                .collect::<Vec<_>>();
            if !curves.is_empty() {
                plots.push(plot(
                    "stroke-speed",
                    "Stroke speed ratio (speed / the valve's or max_speed; retracting negative)",
                    "1",
                    curves,
                    vec![
                        limit("extend limit", 1.0, true),
                        limit("retract limit", -1.0, false),
                    ],
                ));
            }
        }
        // pump flow
        if let Some(q) = column(inp.plan, "flow_lpm") {
            plots.push(plot(
                "pump-flow",
                "Pump flow needed by the plan",
                "l/min",
                vec![series(&pt, &q, "flow".into())],
                vec![limit("pump_flow_lpm", spec.hydraulics.pump_flow_lpm, true)],
            ));
        }
        // chamber pressures
        {
            let mut curves = Vec::new();
            for &i in &cyl {
                for (side, name) in [("a", "piston"), ("b", "rod")] {
                    if let Some(p) = column(inp.sim, &format!("p_{side}_{}", i + 1)) {
                        curves.push(series(&st, &p, format!("cylinder {} {name} side", i + 1)));
                    }
                }
            }
            if !curves.is_empty() && curves.iter().any(|c| c.y.iter().any(|v| *v != 0.0)) {
                plots.push(plot(
                    "pressure",
                    "Simulated chamber pressures",
                    "bar",
                    curves,
                    // a chamber above the supply is a held load, not a broken limit
                    vec![Limit {
                        curves: vec![usize::MAX],
                        ..limit("supply_bar", spec.hydraulics.supply_bar, true)
                    }],
                ));
            }
        }
        // spool
        {
            let curves: Vec<Curve> = cyl
                .iter()
                .filter_map(|&i| {
                    column(inp.sim, &format!("u_{}", i + 1))
                        .map(|u| series(&st, &u, format!("cylinder {}", i + 1)))
                })
                .collect();
            if !curves.is_empty() && curves.iter().any(|c| c.y.iter().any(|v| *v != 0.0)) {
                let mut p = plot(
                    "spool",
                    "Simulated spool opening",
                    "1",
                    curves,
                    vec![
                        limit("fully open", 1.0, true),
                        limit("fully open", -1.0, false),
                    ],
                );
                for c in &p.curves {
                    if c.y.iter().any(|v| v.abs() >= 1.0) {
                        p.broken.push(format!("spool of {} saturates", c.label));
                    }
                }
                plots.push(p);
            }
        }
        // clearance of joints 2..n (and the tip) above the ground
        if n > 1 || spec.clearance > 0.0 {
            let cl: Vec<f64> = sim_z
                .iter()
                .map(|z| {
                    joint_points(&boom, z, 1.0)[1..n]
                        .iter()
                        .map(|p| p[1] - spec.ground_y)
                        .fold(f64::INFINITY, f64::min)
                })
                .collect();
            if cl.iter().any(|v| v.is_finite()) {
                plots.push(plot(
                    "clearance",
                    "Least joint height above the ground (joints 2..n, simulated)",
                    "m",
                    vec![series(&st, &cl, "least joint height".into())],
                    vec![limit("clearance", spec.clearance, false)],
                ));
            }
        }
        // first frequencies along the plan
        {
            // a panic there is one here (the same function)
            let (t, f1, f2) = freq
                .join()
                .unwrap_or_else(|_| plan_frequencies(inp, &pt, &plan_z));
            if !t.is_empty() {
                plots.push(plot(
                    "frequencies",
                    "First natural frequencies along the plan (static pose, oil columns)",
                    "Hz",
                    vec![
                        series(&t, &f1, "first".into()),
                        series(&t, &f2, "second".into()),
                    ],
                    vec![],
                ));
            }
        }

        let check = &inp.report["check"];
        let passed = check["passed"].as_bool();
        let failures: Vec<String> = check["failures"]
            .as_array()
            .map(|v| {
                v.iter()
                    .filter_map(|x| x.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        let name = match &inp.report["boom"] {
            Value::Object(o) => o.get("name").and_then(|v| v.as_str()).unwrap_or(""),
            Value::String(s) => s.as_str(),
            _ => "",
        };
        Ok(PageData {
            title: format!(
                "boomplan: {}",
                if name.is_empty() { &spec.name } else { name }
            ),
            summary: summary_rows(inp.report),
            passed,
            failures,
            outputs: inp.outputs.iter().map(|s| s.to_string()).collect(),
            samples: Samples {
                plan: inp.plan.rows.len(),
                sim: inp.sim.rows.len(),
            },
            motion_end,
            boom,
            frames,
            plan_tip,
            sim_tip,
            waypoints: inp.waypoints.to_vec(),
            plots,
        })
    })
}

/// The first natural frequencies `(t, first, second)` at
/// [`FREQUENCY_POSES`] of the plan's rows (times `pt`, coordinates
/// `plan_z`), evenly spaced.
fn plan_frequencies(
    inp: &PageInput,
    pt: &[f64],
    plan_z: &[Vec<f64>],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut ws = crate::model::Workspace::new(inp.model);
    let (mut t, mut f1, mut f2) = (Vec::new(), Vec::new(), Vec::new());
    for k in frame_rows(pt.len(), FREQUENCY_POSES) {
        let (a, b) = first_frequencies(inp.model, inp.cylinders, &mut ws, &plan_z[k]);
        t.push(pt[k]);
        f1.push(a);
        f2.push(b);
    }
    (t, f1, f2)
}

const TEMPLATE: &str = include_str!("html/page.html");
const SCRIPT: &str = include_str!("html/page.js");
const STYLE: &str = include_str!("html/page.css");
/// Id of the element holding the embedded JSON.
pub const DATA_ID: &str = "boomplan-data";

/// Escape text for HTML element content.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The page for `data`: the JSON embedded with `<` written `\u003c`, so no
/// string in it can close the script element.
pub fn render(data: &PageData) -> crate::Result<String> {
    let json = serde_json::to_string(data)
        .map_err(|e| crate::Error::Numerical(format!("report.html: {e}")))?
        .replace('<', "\\u003c");
    Ok(TEMPLATE
        .replace("{{TITLE}}", &esc(&data.title))
        .replace("{{STYLE}}", STYLE)
        .replace("{{SCRIPT}}", SCRIPT)
        .replace("{{DATA_ID}}", DATA_ID)
        .replace("{{DATA}}", &json))
}

/// `report.html` for a run.
pub fn page(inp: &PageInput) -> crate::Result<String> {
    render(&page_data(inp)?)
}

/// The embedded data of a page written by [`render`].
pub fn extract(html: &str) -> Option<PageData> {
    let open = format!("<script type=\"application/json\" id=\"{DATA_ID}\">");
    let a = html.find(&open)? + open.len();
    let b = a + html[a..].find("</script>")?;
    serde_json::from_str(&html[a..b]).ok()
}

/// `report.html` of `solve`.
pub fn solve_page(
    spec: &BoomSpec,
    model: &Model,
    cylinders: &[Option<JointCylinder>],
    plan: &Table,
    sim: &Table,
    report: &impl Serialize,
    waypoints: &[[f64; 2]],
) -> crate::Result<String> {
    let report = serde_json::to_value(report)
        .map_err(|e| crate::Error::Numerical(format!("report.html: {e}")))?;
    page(&PageInput {
        spec,
        model,
        cylinders,
        plan,
        sim,
        report: &report,
        waypoints,
        outputs: &SOLVE_OUTPUTS,
    })
}

/// `report.html` of `simulate --plan`: the plan file read back as a table
/// (it has passed the plan reader's checks already).
pub fn simulate_page(
    spec: &BoomSpec,
    model: &Model,
    cylinders: &[Option<JointCylinder>],
    plan_file: &std::path::Path,
    sim: &Table,
    report: &Value,
) -> crate::Result<String> {
    let name = plan_file.display().to_string();
    let mut rd = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_path(plan_file)
        .map_err(|e| crate::Error::io(plan_file, e))?;
    let headers: Vec<String> = rd
        .headers()
        .map_err(|e| crate::Error::input(&name, e.to_string()))?
        .iter()
        .map(|h| h.trim_start_matches('\u{feff}').to_string())
        .collect();
    let mut plan = Table::new(headers);
    for rec in rd.records() {
        let rec = rec.map_err(|e| crate::Error::input(&name, e.to_string()))?;
        plan.rows
            .push(rec.iter().map(|c| c.parse().unwrap_or(f64::NAN)).collect());
    }
    page(&PageInput {
        spec,
        model,
        cylinders,
        plan: &plan,
        sim,
        report,
        waypoints: &[],
        outputs: &SIMULATE_OUTPUTS,
    })
}

/// Write `index.html` into `check`'s output folder `out`.
pub fn write_index(out: &std::path::Path, rows: &[IndexRow]) -> crate::Result<()> {
    std::fs::create_dir_all(out).map_err(|e| crate::Error::io(out, e))?;
    super::atomic_write(&out.join("index.html"), index_page(rows).as_bytes())
}

/// One row of `check`'s `index.html`.
#[derive(Debug, Clone)]
pub struct IndexRow {
    /// Problem name (and folder under the output folder).
    pub name: String,
    /// s.
    pub motion_s: f64,
    /// m.
    pub max_m: f64,
    /// m.
    pub rms_m: f64,
    /// m.
    pub residual_m: f64,
    /// `None` passed; `Some(reason)` failed (a tolerance, or an error).
    pub failure: Option<String>,
    /// The problem's input is invalid (exit 2 on its own): counted apart in
    /// `check`'s summary.
    pub invalid: bool,
    /// The problem's `report.html` was written.
    pub has_page: bool,
}

impl IndexRow {
    /// The verdict as `check` prints it and `index.html` shows it: `pass`,
    /// `FAIL: <reason>` (a tolerance exceeded or a run error), or
    /// `INVALID: <reason>` (the problem's input is invalid).
    pub fn verdict(&self) -> String {
        match &self.failure {
            None => "pass".to_string(),
            Some(f) if self.invalid => format!("INVALID: {f}"),
            Some(f) => format!("FAIL: {f}"),
        }
    }

    /// CSS class of the verdict cell: `pass`, `fail` or `invalid`.
    fn verdict_class(&self) -> &'static str {
        match (&self.failure, self.invalid) {
            (None, _) => "pass",
            (Some(_), true) => "invalid",
            (Some(_), false) => "fail",
        }
    }
}

/// The summary line of `check` (stdout and the heading of `index.html`):
/// `P of N problems passed`, with ` (K invalid)` when some are invalid.
pub fn index_summary(rows: &[IndexRow]) -> String {
    let passed = rows.iter().filter(|r| r.failure.is_none()).count();
    let invalid = rows.iter().filter(|r| r.invalid).count();
    let mut s = format!("{passed} of {} problems passed", rows.len());
    if invalid > 0 {
        s += &format!(" ({invalid} invalid)");
    }
    s
}

/// `index.html` of `check`: one row per problem, linked to its page.
pub fn index_page(rows: &[IndexRow]) -> String {
    let mut body = String::new();
    for r in rows {
        let name = if r.has_page {
            format!(
                "<a href=\"{0}/report.html\">{1}</a>",
                esc(&r.name),
                esc(&r.name)
            )
        } else {
            esc(&r.name)
        };
        let verdict = format!(
            "<td class=\"{}\">{}</td>",
            r.verdict_class(),
            esc(&r.verdict())
        );
        body += &format!(
            "<tr><td>{name}</td><td>{:.2}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td>{verdict}</tr>\n",
            r.motion_s, r.max_m, r.rms_m, r.residual_m
        );
    }
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>boomplan check</title>\n<style>\n{STYLE}\n</style></head>\n<body><h1>boomplan check: {}</h1>\n<table class=\"summary index\"><tr><th>problem</th><th>motion [s]</th><th>max error [m]</th><th>RMS error [m]</th><th>residual [m]</th><th>verdict</th></tr>\n{body}</table>\n<p>Each name opens the problem's report (the boom animated, the limits over time).</p>\n</body></html>\n",
        esc(&index_summary(rows))
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_buckets_keep_extremes_and_bound_the_count() {
        let t: Vec<f64> = (0..10_000).map(|k| k as f64 * 1e-3).collect();
        let mut y: Vec<f64> = t.iter().map(|t| (3.0 * t).sin()).collect();
        y[4321] = 7.5;
        y[8765] = -3.25;
        let (tt, yy) = peak_buckets(&t, &y, MAX_POINTS);
        assert!(yy.len() <= MAX_POINTS, "{}", yy.len());
        assert!(yy.contains(&7.5) && yy.contains(&-3.25));
        assert!(tt.windows(2).all(|w| w[1] > w[0]), "time order kept");
        assert_eq!(tt[0], 0.0);
    }

    fn row(name: &str, failure: Option<&str>, invalid: bool) -> IndexRow {
        IndexRow {
            name: name.into(),
            motion_s: 1.0,
            max_m: 0.01,
            rms_m: 0.005,
            residual_m: 0.001,
            failure: failure.map(String::from),
            invalid,
            has_page: false,
        }
    }

    #[test]
    fn index_says_invalid_like_the_summary_table() {
        let rows = [
            row("ok", None, false),
            row("short", Some("max tip error 0.2 m > 0.15 m"), false),
            row("bad", Some("error (exit 2): boom.toml: key x"), true),
        ];
        let html = index_page(&rows);
        assert!(html.contains("<td class=\"pass\">pass</td>"), "{html}");
        assert!(
            html.contains("<td class=\"fail\">FAIL: max tip error 0.2 m &gt; 0.15 m</td>"),
            "{html}"
        );
        assert!(
            html.contains("<td class=\"invalid\">INVALID: error (exit 2): boom.toml: key x</td>"),
            "{html}"
        );
        assert!(!html.contains("FAIL: error (exit 2)"), "{html}");
        assert!(
            html.contains("1 of 3 problems passed (1 invalid)"),
            "{html}"
        );
        assert_eq!(
            rows[2].verdict(),
            "INVALID: error (exit 2): boom.toml: key x"
        );
        assert_eq!(index_summary(&rows[..2]), "1 of 2 problems passed");
    }

    #[test]
    fn round_sig_is_the_formatted_value_read_back() {
        let slow = |v: f64, d: usize| -> f64 { format!("{v:.*e}", d - 1).parse().unwrap() };
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for k in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let m = (x >> 11) as f64 / (1u64 << 53) as f64;
            let v = (m - 0.5) * 10f64.powi(k % 41 - 20);
            for d in [5, 7] {
                assert_eq!(round_sig(v, d).to_bits(), slow(v, d).to_bits(), "{v:e} {d}");
            }
        }
        // ties, powers of ten and their neighbours
        for v in [
            0.5f64,
            1.5,
            2.5,
            1.25,
            1.000_000_5,
            0.123_456_75,
            1e7,
            9_999_999.5,
            1e-7,
            0.1,
            0.7,
        ] {
            for w in [
                v,
                -v,
                f64::from_bits(v.to_bits() + 1),
                f64::from_bits(v.to_bits() - 1),
            ] {
                for d in [1, 5, 7] {
                    assert_eq!(round_sig(w, d).to_bits(), slow(w, d).to_bits(), "{w:e} {d}");
                }
            }
        }
        // every power of ten the fast path reaches and the values a few
        // ulps and half a last digit either side (the exponent's edges)
        for k in -26..=34 {
            let p: f64 = format!("1e{k}").parse().unwrap();
            for d in [1, 2, 5, 7, 9] {
                let half = 0.5 * p * 10f64.powi(1 - d as i32);
                for w in [p, p - half, p + half, p - 0.1 * half, p - 1e-3 * half]
                    .into_iter()
                    .flat_map(|w| {
                        (-3i64..=3).map(move |u| f64::from_bits((w.to_bits() as i64 + u) as u64))
                    })
                {
                    assert_eq!(round_sig(w, d).to_bits(), slow(w, d).to_bits(), "{w:e} {d}");
                }
            }
        }
        assert_eq!(round_sig(0.0, 7), 0.0);
        assert!(round_sig(f64::NAN, 7).is_nan());
    }

    #[test]
    fn frame_rows_keep_the_ends() {
        let r = frame_rows(10_001, MAX_FRAMES);
        assert_eq!(r.len(), MAX_FRAMES);
        assert_eq!((r[0], *r.last().unwrap()), (0, 10_000));
        assert_eq!(frame_rows(5, MAX_FRAMES), vec![0, 1, 2, 3, 4]);
    }

    /// The clearance plot's joint points are the drawing's joints, bit for
    /// bit, on both kinematics, with the links bent.
    #[test]
    fn joint_points_are_the_drawings_joints() {
        let mut paper: crate::config::BoomSpec =
            toml::from_str(include_str!("../../problems/paper-2arm/boom.toml")).unwrap();
        paper.links.iter_mut().for_each(|l| l.modes = 3);
        for spec in [crate::config::default_boom(), paper] {
            let model = Model::new(&spec).unwrap();
            let boom = boom_draw(&spec, &model);
            let z: Vec<f64> = (0..model.ndof)
                .map(|k| {
                    if model.is_joint(k) {
                        0.3 - 0.1 * k as f64
                    } else {
                        0.02 * (k as f64).sin()
                    }
                })
                .collect();
            for mag in [1.0, 25.0] {
                let g = geometry(&boom, &z, mag);
                let j = joint_points(&boom, &z, mag);
                assert_eq!(j.len(), model.n + 1);
                let bits = |v: &[[f64; 2]]| -> Vec<u64> {
                    v.iter()
                        .flat_map(|p| [p[0].to_bits(), p[1].to_bits()])
                        .collect()
                };
                assert_eq!(bits(&j), bits(&g.joints), "{}", spec.name);
                // bent: the tip is not where the straight links put it
                let rigid: Vec<f64> = (0..model.ndof)
                    .map(|k| if model.is_joint(k) { z[k] } else { 0.0 })
                    .collect();
                let r = joint_points(&boom, &rigid, mag);
                let (a, b) = (j[model.n], r[model.n]);
                assert!((a[0] - b[0]).hypot(a[1] - b[1]) > 1e-3, "{}", spec.name);
            }
        }
    }

    #[test]
    fn embedded_json_survives_script_closing_text() {
        let spec = crate::config::default_boom();
        let model = Model::new(&spec).unwrap();
        let boom = boom_draw(&spec, &model);
        let data = PageData {
            title: "a </script> b".into(),
            summary: vec![("k".into(), "</script><b>".into())],
            passed: Some(false),
            failures: vec!["x < y".into()],
            outputs: vec![],
            samples: Samples { plan: 1, sim: 1 },
            motion_end: 0.0,
            frames: Frames {
                t: vec![0.0],
                row: vec![0],
                sim: vec![vec![0.0; model.ndof]],
                plan: vec![vec![0.0; model.ndof]],
            },
            boom,
            plan_tip: vec![],
            sim_tip: vec![],
            waypoints: vec![],
            plots: vec![],
        };
        let html = render(&data).unwrap();
        assert_eq!(extract(&html).as_ref(), Some(&data));
        assert_eq!(html.matches("</script>").count(), 2, "data and script only");
    }
}
