//! Output tables of interface.md ("Output files"): `sim.csv` of a coupled
//! or free simulation.

use super::Table;
use crate::model::Model;
use crate::model::kinematics::tip;
use crate::sim::coupled::SimResult;
use crate::sim::free::FreeSwing;

/// Column names of the joint and modal states: `alpha_i, alpha_dot_i,
/// q_i_p, q_dot_i_p` (1-based).
fn state_headers(model: &Model) -> Vec<String> {
    let n = model.n;
    let mut h: Vec<String> = (1..=n).map(|i| format!("alpha_{i}")).collect();
    h.extend((1..=n).map(|i| format!("alpha_dot_{i}")));
    for (i, l) in model.links.iter().enumerate() {
        h.extend((1..=l.modes).map(|p| format!("q_{}_{p}", i + 1)));
    }
    for (i, l) in model.links.iter().enumerate() {
        h.extend((1..=l.modes).map(|p| format!("q_dot_{}_{p}", i + 1)));
    }
    h
}

fn state_values(model: &Model, y: &[f64], row: &mut Vec<f64>) {
    let nd = model.ndof;
    row.extend(model.links.iter().map(|l| y[l.offset]));
    row.extend(model.links.iter().map(|l| y[nd + l.offset]));
    for l in &model.links {
        row.extend((0..l.modes).map(|p| y[l.offset + 1 + p]));
    }
    for l in &model.links {
        row.extend((0..l.modes).map(|p| y[nd + l.offset + 1 + p]));
    }
}

/// `sim.csv` of a coupled simulation: `t, tip_x, tip_y, plan_tip_x,
/// plan_tip_y, tip_error, alpha_i, alpha_dot_i, q_i_p, q_dot_i_p, stroke_i,
/// force_i, p_a_i, p_b_i` (bar), `u_i, energy` (J).
pub fn sim_table(model: &Model, r: &SimResult) -> Table {
    let n = model.n;
    let mut h: Vec<String> = [
        "t",
        "tip_x",
        "tip_y",
        "plan_tip_x",
        "plan_tip_y",
        "tip_error",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    h.extend(state_headers(model));
    for name in ["stroke", "force", "p_a", "p_b", "u"] {
        h.extend((1..=n).map(|i| format!("{name}_{i}")));
    }
    h.push("energy".into());
    let mut t = Table::new(h);
    for s in &r.samples {
        let e = (s.tip[0] - s.plan_tip[0]).hypot(s.tip[1] - s.plan_tip[1]);
        let mut row = vec![s.t, s.tip[0], s.tip[1], s.plan_tip[0], s.plan_tip[1], e];
        state_values(model, &s.y, &mut row);
        row.extend(&s.stroke);
        row.extend(&s.force);
        row.extend(s.p_a.iter().map(|p| p / 1e5));
        row.extend(s.p_b.iter().map(|p| p / 1e5));
        row.extend(&s.u);
        row.push(s.energy);
        t.rows.push(row);
    }
    t
}

/// `sim.csv` of `simulate --free`: `t, tip_x, tip_y, alpha_i, alpha_dot_i,
/// q_i_p, q_dot_i_p, energy`.
pub fn free_table(model: &Model, r: &FreeSwing) -> Table {
    let mut h: Vec<String> = ["t", "tip_x", "tip_y"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    h.extend(state_headers(model));
    h.push("energy".into());
    let mut t = Table::new(h);
    for (k, y) in r.traj.y.iter().enumerate() {
        let p = tip(model, &y[..model.ndof]);
        let mut row = vec![r.traj.t[k], p[0], p[1]];
        state_values(model, y, &mut row);
        row.push(r.energy[k]);
        t.rows.push(row);
    }
    t
}
