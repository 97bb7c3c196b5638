//! Joint-space plans as the simulator takes them: `plan.csv` reading
//! (`simulate --plan`) and the construction of a [`JointTrajectory`] with
//! planned tip and feed-forward forces.

use super::coupled::{Drive, JointTrajectory, drives};
use crate::config::{ActuatorKind, Feedforward};
use crate::control::Actuators;
use crate::io::NumericCsv;
use crate::model::dynamics::{Parts, evaluate};
use crate::model::kinematics::tip;
use crate::model::statics::equilibrium_from;
use crate::model::{Model, Workspace};
use crate::timing::spline::{CubicSpline, EndCondition};
use std::path::Path;

/// Largest number of plan rows read.
pub const MAX_PLAN_ROWS: usize = 1_000_000;

/// Joint samples of a plan: `alpha_dot` / `alpha_ddot` are `None` when the
/// file has no derivative columns.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanSamples {
    /// s, strictly increasing.
    pub t: Vec<f64>,
    /// rad.
    pub alpha: Vec<Vec<f64>>,
    /// rad/s.
    pub alpha_dot: Option<Vec<Vec<f64>>>,
    /// rad/s^2.
    pub alpha_ddot: Option<Vec<Vec<f64>>>,
}

/// Read `plan.csv`: required `t, alpha_1..alpha_n`; `alpha_dot_i` and
/// `alpha_ddot_i` used when all are present.
pub fn read_plan(path: &Path, n: usize) -> crate::Result<PlanSamples> {
    let file = path.display().to_string();
    let f = crate::io::open_regular(path)?;
    let mut csv = NumericCsv::open(f, &file, MAX_PLAN_ROWS)?;
    let expected = "t,alpha_1,..";
    let joints = csv
        .header()
        .iter()
        .filter(|h| {
            h.strip_prefix("alpha_")
                .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
        })
        .count();
    if joints != n {
        return Err(csv.err(format!(
            "line {}: the plan has {joints} joint columns (alpha_1..alpha_{joints}) but the \
             boom has {n} joints; a plan is made for one boom",
            csv.header_line()
        )));
    }
    let mut names: Vec<String> = vec!["t".into()];
    names.extend((1..=n).map(|i| format!("alpha_{i}")));
    let mut cols = Vec::new();
    for nm in &names {
        cols.push(csv.require(nm, expected)?);
    }
    let dot: Vec<String> = (1..=n).map(|i| format!("alpha_dot_{i}")).collect();
    let ddot: Vec<String> = (1..=n).map(|i| format!("alpha_ddot_{i}")).collect();
    let find_all =
        |csv: &NumericCsv<std::fs::File>, v: &[String]| -> crate::Result<Option<Vec<usize>>> {
            let mut out = Vec::new();
            for nm in v {
                match csv.column(nm)? {
                    Some(i) => out.push(i),
                    None => return Ok(None),
                }
            }
            Ok(Some(out))
        };
    let dcols = find_all(&csv, &dot)?;
    let ddcols = find_all(&csv, &ddot)?;
    let mut spec: Vec<(usize, &str)> = cols
        .iter()
        .zip(&names)
        .map(|(&c, n)| (c, n.as_str()))
        .collect();
    if let Some(d) = &dcols {
        spec.extend(d.iter().zip(&dot).map(|(&c, n)| (c, n.as_str())));
    }
    if let Some(d) = &ddcols {
        spec.extend(d.iter().zip(&ddot).map(|(&c, n)| (c, n.as_str())));
    }
    let mut row = vec![0.0; spec.len()];
    let mut out = PlanSamples {
        t: vec![],
        alpha: vec![],
        alpha_dot: dcols.as_ref().map(|_| vec![]),
        alpha_ddot: ddcols.as_ref().map(|_| vec![]),
    };
    while let Some(line) = csv.next_row(&spec, &mut row)? {
        if let Some(&tl) = out.t.last()
            && row[0] <= tl
        {
            return Err(csv.err(format!(
                "line {line}, column `t`: {} is not greater than the previous {tl}",
                row[0]
            )));
        }
        out.t.push(row[0]);
        out.alpha.push(row[1..=n].to_vec());
        let mut k = n + 1;
        if let Some(v) = out.alpha_dot.as_mut() {
            v.push(row[k..k + n].to_vec());
            k += n;
        }
        if let Some(v) = out.alpha_ddot.as_mut() {
            v.push(row[k..k + n].to_vec());
        }
    }
    if out.t.len() < 2 {
        return Err(crate::Error::input(file, "a plan needs at least two rows"));
    }
    Ok(out)
}

/// Fill missing derivatives from a not-a-knot cubic spline of each joint
/// angle in time.
pub fn with_derivatives(mut p: PlanSamples) -> crate::Result<PlanSamples> {
    if p.alpha_dot.is_some() && p.alpha_ddot.is_some() {
        return Ok(p);
    }
    let n = p.alpha[0].len();
    let m = p.t.len();
    let mut ad = vec![vec![0.0; n]; m];
    let mut add = vec![vec![0.0; n]; m];
    for i in 0..n {
        let y: Vec<f64> = p.alpha.iter().map(|a| a[i]).collect();
        let end = if m >= 4 {
            EndCondition::NotAKnot
        } else {
            EndCondition::Natural
        };
        let sp = CubicSpline::new(&p.t, &y, end)?;
        for k in 0..m {
            let (_, d1, d2) = sp.eval(p.t[k]);
            ad[k][i] = d1;
            add[k][i] = d2;
        }
    }
    if p.alpha_dot.is_none() {
        p.alpha_dot = Some(ad);
    }
    if p.alpha_ddot.is_none() {
        p.alpha_ddot = Some(add);
    }
    Ok(p)
}

/// Build the simulator's trajectory: planned static tip at every sample
/// (statics warm-started along the plan) and the feed-forward forces
/// `F = tau / r`: `static`, the holding torque `tau_s(alpha_d)`; `dynamic`,
/// the quasi-static inverse dynamics of model.md 7b,
/// `tau = M_aa(alpha, q_s) alpha'' + h_a(alpha, alpha') + tau_s(alpha)`, as
/// `solve` uses it, with the holding torque at the last sample (the plan
/// ends at rest, where `alpha''` drops to 0); the cylinders those of `act`.
pub fn build_trajectory(
    model: &Model,
    act: &Actuators,
    p: &PlanSamples,
    ff: Feedforward,
) -> crate::Result<JointTrajectory> {
    let p = with_derivatives(p.clone())?;
    let alpha_dot = p.alpha_dot.as_ref().expect("filled");
    let alpha_ddot = p.alpha_ddot.as_ref().expect("filled");
    let drv = drives(model, act, ActuatorKind::Seed);
    let mut ws = Workspace::new(model);
    let nd = model.ndof;
    let mut z = model.pack(&p.alpha[0], &[]);
    let mut zd = vec![0.0; nd];
    let mut tips = Vec::with_capacity(p.t.len());
    let mut forces = Vec::with_capacity(p.t.len());
    let last = p.t.len() - 1;
    for (k, a) in p.alpha.iter().enumerate() {
        for (i, l) in model.links.iter().enumerate() {
            z[l.offset] = a[i];
        }
        let st = equilibrium_from(model, &mut ws, &z)?;
        z = st.z.clone();
        tips.push(tip(model, &st.z));
        let mut tau = st.torques.clone();
        if ff == Feedforward::Dynamic && k < last {
            for (i, l) in model.links.iter().enumerate() {
                zd[l.offset] = alpha_dot[k][i];
            }
            evaluate(model, &mut ws, &st.z, &zd, Parts::All);
            for (i, li) in model.links.iter().enumerate() {
                let r = li.offset;
                tau[i] += ws.h[r]
                    + model
                        .links
                        .iter()
                        .enumerate()
                        .map(|(j, lj)| ws.mass[r * nd + lj.offset] * alpha_ddot[k][j])
                        .sum::<f64>();
            }
        }
        let f: Vec<f64> = drv
            .iter()
            .enumerate()
            .map(|(i, d): (usize, &Drive)| d.force_for_torque(tau[i], a[i]))
            .collect();
        forces.push(f);
    }
    Ok(JointTrajectory {
        t: p.t.clone(),
        alpha: p.alpha.clone(),
        alpha_dot: p.alpha_dot.clone().expect("filled"),
        alpha_ddot: p.alpha_ddot.clone().expect("filled"),
        tip: tips,
        force_ff: forces,
    })
}
