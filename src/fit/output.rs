//! Outputs of `fit` (interface.md): the calibrated `boom.toml` (the input
//! with the fitted values replaced, each with a comment giving its estimate
//! and standard error; everything else of the user's file kept, through
//! `toml_edit`), `fit.json` and `fit.svg` (measured against simulated before
//! and after).

use plotters::prelude::*;
use serde_json::{Value, json};
use toml_edit::{Array, DocumentMut, InlineTable, Item, Table, value};

use super::log::Run;
use super::params::ParamKind;
use super::{FitOutcome, RunOutput, signal_rms};
use crate::config::BoomSpec;
use crate::{Error, Result};

fn num(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// `fit.json`.
pub fn fit_json(base: &BoomSpec, boom_file: &str, runs: &[Run], o: &FitOutcome) -> Value {
    let mut params = serde_json::Map::new();
    for (k, p) in o.params.iter().enumerate() {
        let (lo, hi) = p.bounds();
        let at_bound = o.theta[k] <= lo + 1e-9 || o.theta[k] >= hi - 1e-9;
        params.insert(
            p.name.clone(),
            json!({
                "value": num(o.value(base, k)),
                "std_error": o.std_error(base, k).map(num).unwrap_or(Value::Null),
                "initial": num(p.value(base, o.theta0[k])),
                "unit": p.unit(),
                "lower": num(p.value(base, lo)),
                "upper": num(p.value(base, hi)),
                "at_bound": at_bound,
            }),
        );
    }
    let names: Vec<&str> = o.params.iter().map(|p| p.name.as_str()).collect();
    let corr: Vec<Vec<Value>> = (0..o.params.len())
        .map(|i| {
            (0..o.params.len())
                .map(|k| num(o.correlations[(i, k)]))
                .collect()
        })
        .collect();
    let mut rms = serde_json::Map::new();
    let mut signals = Vec::new();
    let multi = runs.len() > 1;
    for (run, name, kind, b, a) in signal_rms(runs, o) {
        let key = if multi {
            format!("{}:{name}", runs[run].file())
        } else {
            name.clone()
        };
        let noise = match &runs[run] {
            Run::Time(r) => r
                .signals
                .iter()
                .position(|s| s.name == name)
                .map(|i| o.noise[run][i].clone()),
            Run::Freq(_) => o.noise[run].first().cloned(),
        };
        rms.insert(
            key,
            json!({
                "before": num(b),
                "after": num(a),
                "unit": kind.map_or("Hz", |k| k.unit()),
            }),
        );
        signals.push(json!({
            "run": runs[run].file(),
            "signal": name,
            "noise": noise.as_ref().map(|n| num(n.sigma)).unwrap_or(Value::Null),
            "noise_source": noise.map(|n| if n.given { "given" } else { "estimated" }),
        }));
    }
    json!({
        "boom": boom_file,
        "runs": runs.iter().map(Run::file).collect::<Vec<_>>(),
        "parameters": params,
        "correlations": { "names": names, "matrix": corr },
        "cost_before": num(o.cost_before),
        "cost_after": num(o.cost_after),
        "residuals": o.m,
        "residual_variance": num(o.residual_variance),
        "rms": rms,
        "signals": signals,
        "status": o.status.name(),
        "undetermined": o.undetermined,
        "iterations": o.iterations,
        "simulations": o.simulations,
        "integration": integration(o),
        "wall_time_s": o.wall_time_s,
    })
}

/// fit.json `integration`: how the runs were simulated, and
/// `refined_shift_std_errors`, the largest parameter shift (in standard
/// errors) that integrating more finely (a tenth of the tolerance, half
/// the fixed step) would make at the optimum ([`super::integration_shift`]).
fn integration(o: &FitOutcome) -> serde_json::Value {
    use super::replay::Stepping;
    let shift = o.step_shift.map(num);
    match o.stepping {
        Stepping::Fixed(h) => json!({
            "kind": "fixed_step", "step_s": h, "refined_shift_std_errors": shift,
        }),
        Stepping::Adaptive(r) => json!({
            "kind": "adaptive", "rtol": r, "refined_shift_std_errors": shift,
        }),
        Stepping::File => json!({
            "kind": "adaptive", "rtol": "boom file", "refined_shift_std_errors": shift,
        }),
    }
}

fn sig(v: f64) -> String {
    format!("{v:.4e}")
}

fn set_with_comment(t: &mut Table, key: &str, v: f64, comment: &str) {
    let keep = t
        .get(key)
        .and_then(Item::as_value)
        .map(|x| x.decor().prefix().cloned());
    t[key] = value(v);
    if let Some(val) = t[key].as_value_mut() {
        if let Some(Some(p)) = keep {
            val.decor_mut().set_prefix(p);
        }
        val.decor_mut().set_suffix(format!("  # {comment}"));
    }
}

/// The boom file `text` with the fitted values of `o` written in, each
/// with a comment `fit: estimate +- standard error (file: old value)`.
pub fn calibrated_toml(text: &str, file: &str, base: &BoomSpec, o: &FitOutcome) -> Result<String> {
    let mut doc: DocumentMut = text
        .parse()
        .map_err(|e| Error::input(file, format!("cannot edit as TOML: {e}")))?;
    let fitted = o.calibrated(base);
    let n = base.links.len();
    let note = |k: usize| {
        let se = o
            .std_error(base, k)
            .map(sig)
            .unwrap_or_else(|| "undetermined".into());
        let p = &o.params[k];
        let unit = p.unit();
        format!("fit `{}`: {} +- {se} {unit}", p.name, sig(o.value(base, k)))
    };
    for (k, p) in o.params.iter().enumerate() {
        match p.kind {
            ParamKind::BulkModulus => {
                let t = doc
                    .entry("hydraulics")
                    .or_insert(Item::Table(Table::new()))
                    .as_table_mut()
                    .ok_or_else(|| Error::input(file, "`hydraulics` is not a table"))?;
                let old = base.hydraulics.bulk_modulus_bar;
                set_with_comment(
                    t,
                    "bulk_modulus_bar",
                    fitted.hydraulics.bulk_modulus_bar,
                    &format!("{} (file: {old})", note(k)),
                );
            }
            kind => {
                let links = doc
                    .get_mut("links")
                    .and_then(Item::as_array_of_tables_mut)
                    .ok_or_else(|| Error::input(file, "no [[links]] tables to edit"))?;
                let idx: Vec<usize> = match (kind, p.link) {
                    (ParamKind::TipMass, _) => vec![n - 1],
                    (_, Some(j)) => vec![j],
                    (_, None) => (0..n).collect(),
                };
                for j in idx {
                    let t = links
                        .get_mut(j)
                        .ok_or_else(|| Error::input(file, format!("links[{}] missing", j + 1)))?;
                    let (bl, fl) = (&base.links[j], &fitted.links[j]);
                    match kind {
                        ParamKind::Ei => set_with_comment(
                            t,
                            "ei",
                            fl.ei,
                            &format!("{} (file: {})", note(k), bl.ei),
                        ),
                        ParamKind::Damping => set_with_comment(
                            t,
                            "damping_ratio",
                            fl.damping_ratio,
                            &format!("{} (file: {})", note(k), bl.damping_ratio),
                        ),
                        ParamKind::ValveFlow | ParamKind::Friction => {
                            let (Some(bc), Some(fc)) = (&bl.cylinder, &fl.cylinder) else {
                                continue;
                            };
                            let c = t
                                .entry("cylinder")
                                .or_insert(Item::Table(Table::new()))
                                .as_table_mut()
                                .ok_or_else(|| {
                                    Error::input(file, format!("links[{}].cylinder", j + 1))
                                })?;
                            if kind == ParamKind::ValveFlow {
                                set_with_comment(
                                    c,
                                    "valve_flow_lpm",
                                    fc.valve_flow_lpm,
                                    &format!("{} (file: {})", note(k), bc.valve_flow_lpm),
                                );
                            } else {
                                set_with_comment(
                                    c,
                                    "friction_viscous",
                                    fc.friction_viscous,
                                    &format!("{} (file: {})", note(k), bc.friction_viscous),
                                );
                                set_with_comment(
                                    c,
                                    "friction_coulomb",
                                    fc.friction_coulomb,
                                    &format!(
                                        "scaled with friction_viscous (file: {})",
                                        bc.friction_coulomb
                                    ),
                                );
                            }
                        }
                        ParamKind::TipMass => {
                            let m = o.value(base, k);
                            if m > 0.0 {
                                let mut pm = InlineTable::new();
                                pm.insert("x", bl.length.into());
                                pm.insert("mass", m.into());
                                let arr = t
                                    .entry("point_masses")
                                    .or_insert(value(Array::new()))
                                    .as_array_mut()
                                    .ok_or_else(|| {
                                        Error::input(file, format!("links[{}].point_masses", j + 1))
                                    })?;
                                arr.push(pm);
                                if let Some(last) = arr.iter_mut().last() {
                                    last.decor_mut().set_suffix(format!(" # {} ", note(k)));
                                }
                            }
                        }
                        ParamKind::BulkModulus => {}
                    }
                }
            }
        }
    }
    let head = format!(
        "# Calibrated by `boomplan fit` from {} ({} parameters, status {}, cost {:.4e} -> {:.4e}).\n",
        file,
        o.params.len(),
        o.status.name(),
        o.cost_before,
        o.cost_after
    );
    Ok(head + &doc.to_string())
}

/// One panel of fit.svg: title, abscissa, measured, before, after.
type Panel = (String, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

const MEASURED: RGBColor = RGBColor(120, 120, 120);
const BEFORE: RGBColor = RGBColor(255, 127, 14);
const AFTER: RGBColor = RGBColor(31, 119, 180);

/// `fit.svg`: for the first time run, one panel per signal (at most 6):
/// measured, simulated with the file's values and with the fitted ones; for
/// a frequency run, measured and model frequencies per pose.
pub fn fit_svg(runs: &[Run], o: &FitOutcome) -> Result<String> {
    let mut panels: Vec<Panel> = Vec::new();
    for (k, run) in runs.iter().enumerate() {
        match (run, &o.before[k], &o.after[k]) {
            (Run::Time(r), RunOutput::Time(b), RunOutput::Time(a)) => {
                for (i, s) in r.signals.iter().enumerate() {
                    if panels.len() < 6 {
                        panels.push((
                            format!("{} {} ({})", r.file_name(), s.name, s.kind.unit()),
                            r.t.clone(),
                            s.values.clone(),
                            b[i].clone(),
                            a[i].clone(),
                        ));
                    }
                }
            }
            (Run::Freq(r), RunOutput::Freq(b), RunOutput::Freq(a)) => {
                for j in 0..2 {
                    let rows: Vec<usize> =
                        (0..r.f.len()).filter(|&q| r.f[q][j].is_some()).collect();
                    if !rows.is_empty() && panels.len() < 6 {
                        panels.push((
                            format!("{} f{} per pose (Hz)", r.file_name(), j + 1),
                            rows.iter().map(|&q| (q + 1) as f64).collect(),
                            rows.iter().filter_map(|&q| r.f[q][j]).collect(),
                            rows.iter().map(|&q| b[q][j]).collect(),
                            rows.iter().map(|&q| a[q][j]).collect(),
                        ));
                    }
                }
            }
            _ => {}
        }
    }
    let rows = panels.len().div_ceil(2).max(1) as u32;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 80 + 300 * rows)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| Error::Numerical(format!("fit.svg: {e}"));
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let (title, body) = root.split_vertically(60);
        title
            .draw(&Text::new(
                format!(
                    "boomplan fit: measured (grey), file values (orange), fitted (blue); cost {:.3e} -> {:.3e}, {}",
                    o.cost_before,
                    o.cost_after,
                    o.status.name()
                ),
                (20, 20),
                ("sans-serif", 18),
            ))
            .map_err(|x| e(&x))?;
        let areas = body.split_evenly((rows as usize, 2));
        for (area, (name, x, m, b, a)) in areas.iter().zip(&panels) {
            let finite = m
                .iter()
                .chain(b)
                .chain(a)
                .copied()
                .filter(|v| v.is_finite());
            let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(v), h.max(v))
            });
            let pad = ((hi - lo) * 0.05).max(1e-9);
            let (x0, x1) = (x[0], x[x.len() - 1].max(x[0] + 1e-9));
            let mut ch = ChartBuilder::on(area)
                .caption(name, ("sans-serif", 14))
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, (lo - pad)..(hi + pad))
                .map_err(|x| e(&x))?;
            ch.configure_mesh()
                .light_line_style(WHITE)
                .draw()
                .map_err(|x| e(&x))?;
            let thin = |v: &[f64]| -> Vec<(f64, f64)> {
                let step = (x.len() / 1500).max(1);
                x.iter()
                    .zip(v)
                    .step_by(step)
                    .map(|(a, b)| (*a, *b))
                    .collect()
            };
            ch.draw_series(
                thin(m)
                    .into_iter()
                    .map(|p| Circle::new(p, 1, MEASURED.filled())),
            )
            .map_err(|x| e(&x))?;
            ch.draw_series(LineSeries::new(thin(b), BEFORE.stroke_width(1)))
                .map_err(|x| e(&x))?;
            ch.draw_series(LineSeries::new(thin(a), AFTER.stroke_width(2)))
                .map_err(|x| e(&x))?;
        }
        root.present().map_err(|x| e(&x))?;
    }
    Ok(svg)
}

trait FileName {
    fn file_name(&self) -> String;
}

impl FileName for super::log::TimeRun {
    fn file_name(&self) -> String {
        short(&self.file)
    }
}

impl FileName for super::log::FreqRun {
    fn file_name(&self) -> String {
        short(&self.file)
    }
}

fn short(f: &str) -> String {
    std::path::Path::new(f)
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| f.to_string())
}
