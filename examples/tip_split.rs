//! The simulated tip error of one problem split into its parts.
//!
//! ```text
//! cargo run --release --example tip_split -- BOOM.toml PATH.csv
//! ```
//!
//! Solves the problem twice, without and with `[simulation]
//! deflection_compensation`, and on the run without it splits the tip
//! error `e = tip(alpha_sim, q_sim) - p` (m, world frame) sample by sample:
//!
//! - (a) joint tracking: `tip(alpha_sim, q_s(alpha_sim)) - p`;
//! - (b) dynamic bending: `tip(alpha_sim, q_sim) - tip(alpha_sim, q_s(alpha_sim))`,
//!   itself `(b_qs)`, the quasi-static inertial deflection `J_q dq` of the
//!   planned `alpha, alpha', alpha''` ([`boomplan::control::deflection`]),
//!   plus the rest `(b - b_qs)`, the ringing;
//! - the inverse dynamics with the joints held on the plan
//!   ([`boomplan::sim::inverse`]): `tip(alpha_plan, q_id) - p`.
//!
//! Prints the RMS (over the simulated samples, as the report's RMS) of each
//! part and of `e - b_qs`.

use boomplan::config::load_boom;
use boomplan::control::deflection::InertialDeflection;
use boomplan::model::Model;
use boomplan::model::kinematics::tip;
use boomplan::model::statics::equilibrium;
use boomplan::pipeline::{SolveOptions, solve};
use boomplan::sim::inverse::{JointMotion, inverse_dynamics};
use std::path::PathBuf;

fn col(h: &[String], name: &str) -> usize {
    h.iter()
        .position(|x| x == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

fn rms(v: &[[f64; 2]]) -> f64 {
    (v.iter().map(|e| e[0] * e[0] + e[1] * e[1]).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let boom = PathBuf::from(&args[0]);
    let path = PathBuf::from(&args[1]);
    let mut spec = load_boom(&boom).expect("boom");
    let reach = 1e-3 * spec.links.iter().map(|l| l.length).sum::<f64>();
    for comp in [false, true] {
        spec.simulation.deflection_compensation = comp;
        let o = SolveOptions::from_spec(&spec);
        let t0 = std::time::Instant::now();
        let out = solve(&spec, "boom", &path, &o).expect("solve");
        let tend = out.duration_s;
        let (mut s1, mut n1, mut s2, mut n2) = (0.0, 0, 0.0, 0);
        let ie = col(&out.sim_table.headers, "tip_error");
        for r in &out.sim_table.rows {
            if r[0] <= tend {
                s1 += r[ie] * r[ie];
                n1 += 1;
            } else {
                s2 += r[ie] * r[ie];
                n2 += 1;
            }
        }
        println!(
            "  motion RMS {:.4} m, settle RMS {:.4} m",
            (s1 / n1.max(1) as f64).sqrt(),
            (s2 / n2.max(1) as f64).sqrt()
        );
        println!(
            "compensation {comp}: RMS {:.4} m, max {:.4} m (0.1 % of the links' length {reach:.4} m), duration {:.2} s, {:.2} s wall",
            out.tip_error.rms_m,
            out.tip_error.max_m,
            out.duration_s,
            t0.elapsed().as_secs_f64()
        );
        if comp {
            continue;
        }
        let model = Model::new(&spec).expect("model");
        let mut ws = boomplan::model::Workspace::new(&model);
        let n = model.n;
        let (sh, pt) = (&out.sim_table.headers, &out.plan_table);
        let ph = &pt.headers;
        let ia: Vec<usize> = (1..=n).map(|i| col(sh, &format!("alpha_{i}"))).collect();
        let pa: Vec<usize> = (1..=n).map(|i| col(ph, &format!("alpha_{i}"))).collect();
        let pd: Vec<usize> = (1..=n)
            .map(|i| col(ph, &format!("alpha_dot_{i}")))
            .collect();
        let pdd: Vec<usize> = (1..=n)
            .map(|i| col(ph, &format!("alpha_ddot_{i}")))
            .collect();
        let ptx = col(ph, "tip_x");
        let qcols: Vec<Vec<usize>> = model
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| {
                (1..=l.modes)
                    .map(|p| col(sh, &format!("q_{}_{p}", i + 1)))
                    .collect()
            })
            .collect();
        let (itx, ipx) = (col(sh, "tip_x"), col(sh, "plan_tip_x"));
        let pts: Vec<f64> = pt.rows.iter().map(|r| r[0]).collect();
        let mut ev = InertialDeflection::new(&model);
        let (mut e, mut a, mut b, mut bqs, mut ring, mut rest) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        for r in &out.sim_table.rows {
            let t = r[0];
            let alpha: Vec<f64> = ia.iter().map(|&c| r[c]).collect();
            let mut z = vec![0.0; model.ndof];
            for (i, l) in model.links.iter().enumerate() {
                z[l.offset] = alpha[i];
                for (p, &c) in qcols[i].iter().enumerate() {
                    z[l.offset + 1 + p] = r[c];
                }
            }
            let p = [r[ipx], r[ipx + 1]];
            let tsim = [r[itx], r[itx + 1]];
            let zs = equilibrium(&model, &mut ws, &alpha).expect("statics").z;
            let ts = tip(&model, &zs);
            let _ = tip(&model, &z);
            // the plan's motion at t (the last sample after the motion)
            let k = pts.partition_point(|&x| x < t - 1e-9).min(pts.len() - 1);
            let pr = &pt.rows[k];
            let (ap, ad, add): (Vec<f64>, Vec<f64>, Vec<f64>) = if t <= pts[pts.len() - 1] + 1e-9 {
                (
                    pa.iter().map(|&c| pr[c]).collect(),
                    pd.iter().map(|&c| pr[c]).collect(),
                    pdd.iter().map(|&c| pr[c]).collect(),
                )
            } else {
                (
                    pa.iter().map(|&c| pr[c]).collect(),
                    vec![0.0; n],
                    vec![0.0; n],
                )
            };
            let d = ev.at(&ap, &ad, &add).expect("deflection").dp;
            let ee = [tsim[0] - p[0], tsim[1] - p[1]];
            let bb = [tsim[0] - ts[0], tsim[1] - ts[1]];
            e.push(ee);
            a.push([ts[0] - p[0], ts[1] - p[1]]);
            b.push(bb);
            bqs.push(d);
            ring.push([bb[0] - d[0], bb[1] - d[1]]);
            rest.push([ee[0] - d[0], ee[1] - d[1]]);
        }
        println!(
            "  RMS: total {:.4}, (a) joint tracking {:.4}, (b) dynamic bending {:.4} = quasi-static inertial {:.4} + ringing {:.4}; total without the quasi-static part {:.4} m",
            rms(&e),
            rms(&a),
            rms(&b),
            rms(&bqs),
            rms(&ring),
            rms(&rest)
        );
        // inverse dynamics with the joints held on the plan
        let cyl = boomplan::hydraulics::cylinders(&spec).expect("cylinders");
        let al: Vec<Vec<f64>> = pt
            .rows
            .iter()
            .map(|r| pa.iter().map(|&c| r[c]).collect())
            .collect();
        let ad: Vec<Vec<f64>> = pt
            .rows
            .iter()
            .map(|r| pd.iter().map(|&c| r[c]).collect())
            .collect();
        let add: Vec<Vec<f64>> = pt
            .rows
            .iter()
            .map(|r| pdd.iter().map(|&c| r[c]).collect())
            .collect();
        let id = inverse_dynamics(
            &model,
            &cyl,
            JointMotion {
                t: &pts,
                alpha: &al,
                alpha_dot: &ad,
                alpha_ddot: &add,
            },
        )
        .expect("inverse dynamics");
        let mut eid = vec![];
        let mut eqs = vec![];
        for (k, r) in pt.rows.iter().enumerate() {
            let mut z = vec![0.0; model.ndof];
            let mut m = 0;
            for (i, l) in model.links.iter().enumerate() {
                z[l.offset] = al[k][i];
                for p in 0..l.modes {
                    z[l.offset + 1 + p] = id.q[k][m];
                    m += 1;
                }
            }
            let tp = tip(&model, &z);
            let ee = [tp[0] - r[ptx], tp[1] - r[ptx + 1]];
            let d = ev.at(&al[k], &ad[k], &add[k]).expect("deflection").dp;
            eid.push(ee);
            eqs.push([ee[0] - d[0], ee[1] - d[1]]);
        }
        println!(
            "  inverse dynamics, joints held on the plan: tip RMS {:.4} m over the motion, {:.4} m without the quasi-static part",
            rms(&eid),
            rms(&eqs)
        );
    }
}
