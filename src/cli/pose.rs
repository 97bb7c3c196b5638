//! `boomplan pose --boom BOOM.toml --alpha A1,A2,.. [--json]`.

use crate::control::Actuators;
use crate::model::Model;
use crate::report::pose::{PoseReport, analyse};
use crate::sim::coupled::SimSettings;
use std::path::PathBuf;

/// Arguments of `pose`.
#[derive(Debug, clap::Args)]
pub struct PoseArgs {
    /// Boom file (default: the embedded default boom).
    #[arg(long)]
    pub boom: Option<PathBuf>,
    /// Relative joint angles in rad, comma separated (one per joint).
    #[arg(long, allow_hyphen_values = true)]
    pub alpha: String,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Run `pose`.
pub fn run(a: &PoseArgs) -> crate::Result<()> {
    let (spec, src) = super::resolve_boom(a.boom.as_deref())?;
    let alpha = super::parse_list(&a.alpha, "--alpha")?;
    let model = Model::new(&spec)?;
    let act = Actuators::from_spec(&spec)?;
    let r = analyse(&model, &act, &SimSettings::from_spec(&spec), &alpha)?;
    let mut warnings = super::outside_limits(&spec, &alpha, 0.0);
    // a growing mode anywhere in the loop, the first two listed or higher
    // (a small cylinder under a heavy tip mass with a high kp rings at its
    // oil-column frequency while the first two are damped)
    if let Some(m) = r
        .closed_loop
        .iter()
        .chain(&r.closed_loop_least)
        .filter(|m| m.damping_ratio < 0.0)
        .min_by(|a, b| a.damping_ratio.total_cmp(&b.damping_ratio))
    {
        warnings.push(format!(
            "the linearised closed loop is unstable at this pose: {:.3} Hz (zeta {:.3}) grows \
             (lower [links.control] kp / kd of the joint that rings)",
            m.frequency_hz, m.damping_ratio
        ));
    }
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    if a.json {
        let mut v = serde_json::to_value(&r).map_err(|e| crate::Error::Numerical(e.to_string()))?;
        if let Some(o) = v.as_object_mut() {
            o.insert("warnings".into(), serde_json::json!(warnings));
        }
        super::say(
            &(serde_json::to_string_pretty(&v)
                .map_err(|e| crate::Error::Numerical(e.to_string()))?
                + "
"),
        );
    } else {
        eprintln!("boom: {src}");
        super::say(&table(&spec.name, &model, &r));
    }
    Ok(())
}

fn list(v: &[f64], prec: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.prec$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Human-readable pose table of the boom named `boom`.
pub fn table(boom: &str, model: &Model, r: &PoseReport) -> String {
    let mut s = String::new();
    s += &format!("boom {} ({} links, {} DOF)\n", boom, model.n, model.ndof);
    s += &format!(
        "rigid tip          x = {:9.4} m   y = {:9.4} m\n",
        r.rigid_tip[0], r.rigid_tip[1]
    );
    s += &format!(
        "static tip         x = {:9.4} m   y = {:9.4} m\n",
        r.static_tip[0], r.static_tip[1]
    );
    s += &format!(
        "sag                {:.4} m (tip offset {:.4} m)\n",
        r.sag_m, r.tip_offset_m
    );
    s += "\njoint  alpha[rad]  theta[rad]  holding torque[kN m]  q_static[m]\n";
    for i in 0..model.n {
        s += &format!(
            "{:>5}  {:>10.4}  {:>10.4}  {:>20.2}  [{}]\n",
            i + 1,
            r.alpha[i],
            r.theta[i],
            r.holding_torques_nm[i] / 1e3,
            list(&r.q_static[i], 5)
        );
    }
    if !r.cylinders.is_empty() {
        s += "\ncylinder  length[m]  arm[m]  force[kN]  force ratio\n";
        for c in &r.cylinders {
            s += &format!(
                "{:>8}  {:>9.4}  {:>6.4}  {:>9.1}  {:>11.3}\n",
                c.joint,
                c.length_m,
                c.moment_arm_m,
                c.force_n / 1e3,
                c.force_ratio
            );
        }
    }
    let f = &r.frequencies_hz;
    let k = 6;
    s += "\nnatural frequencies [Hz] (lowest six)\n";
    s += &format!(
        "  locked     {}\n",
        list(&f.locked[..f.locked.len().min(k)], 3)
    );
    s += &format!("  free       {}\n", list(&f.free[..f.free.len().min(k)], 3));
    if f.hydraulic.is_empty() {
        s += "  hydraulic  (no cylinders)\n";
    } else {
        s += &format!(
            "  hydraulic  {}\n",
            list(&f.hydraulic[..f.hydraulic.len().min(k)], 3)
        );
    }
    if let Some(e) = &r.closed_loop_error {
        s += &format!("closed loop        not analysed: {e}\n");
    }
    if !r.closed_loop.is_empty() {
        let modes: Vec<String> = r
            .closed_loop
            .iter()
            .map(|m| format!("{:.3} Hz (zeta {:.3})", m.frequency_hz, m.damping_ratio))
            .collect();
        s += &format!("closed loop        {}\n", modes.join(", "));
    }
    if let Some(m) = &r.closed_loop_least {
        s += &format!(
            "  least damped     {:.3} Hz (zeta {:.3}) of all its modes and poles\n",
            m.frequency_hz, m.damping_ratio
        );
    }
    let grows = r.closed_loop.iter().any(|m| m.damping_ratio < 0.0)
        || r.closed_loop_least.is_some_and(|m| m.damping_ratio < 0.0);
    if grows {
        s += "  (a negative zeta grows: the closed loop is unstable at this pose)\n";
    }
    s
}
