//! Generated problems through the planner (`boomplan::generate`).
//!
//! ```text
//! cargo run --release --example generated -- [N] [SEED] [--solve] [--heavy] [--digitised]
//!     [--write DIR] [--pilot-ratio K] [--pilot-damping S] [--opening-band B]
//!     [--only I,J,...]
//! ```
//!
//! N problems (default 200) of seed SEED (default 1): each certified
//! feasible one is planned and judged (static tip within 2 mm of the path,
//! every holding ratio within `limits.force_margin` at the planned poses);
//! the infeasible ones must be refused. With `--solve`, the certified ones
//! also run the whole pipeline (`pipeline::solve`, no files) and the RMS
//! tip error is reported against 0.1 % of the reach, with each solve's wall
//! and CPU time (the solves above 5 s listed), time-law profile, status,
//! duration over the time-optimal one and residual ringing (summed up: how
//! many within 15 %, the mean ratio, the mean and largest ringing). Prints
//! the success
//! rate, worst static tip error, worst ratio, mean and max planner time,
//! and the failures with their seeds. With `--write DIR`, each problem is
//! also written as a problem folder `DIR/gen-<i>` (boom.toml, path.csv) for
//! `boomplan solve` or `boomplan check`. `--pilot-ratio K`,
//! `--pilot-damping S` and `--opening-band B` set every counterbalance
//! valve's `pilot_ratio`, `pilot_damping_s` and `opening_band`
//! (interface.md, README) before anything is planned or written.
//! With `--heavy`, the problems are [`heavy_problem`]'s: the same booms and
//! paths with the loads near the cylinders' limits (the path's bottleneck
//! holding ratio 0.70-0.84). With `--digitised`, each problem's
//! path is redigitised (`generate::digitised`: points every 0.05-0.5 m with
//! 1-10 mm of noise, certified on the clean path); with `--solve` the RMS
//! tip error is then taken against the clean path, and the clean problem is
//! solved too for the ratio of the motion durations. `--only I,J,...` runs
//! only those problem indices of the N (the others are not generated).

use boomplan::generate::{Expect, digitised, heavy_problem, problem};
use boomplan::geometry::CylinderGeometry;
use boomplan::hydraulics::actuator::available_force;
use boomplan::model::Model;
use boomplan::model::statics::equilibrium;
use boomplan::pipeline::{SolveOptions, solve};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let run_solve = args.iter().any(|a| a == "--solve");
    let heavy = args.iter().any(|a| a == "--heavy");
    let noisy = args.iter().any(|a| a == "--digitised");
    let write = args
        .iter()
        .position(|a| a == "--write")
        .and_then(|k| args.get(k + 1))
        .map(std::path::PathBuf::from);
    let value_of = |flag: &str| -> Option<f64> {
        args.iter()
            .position(|a| a == flag)
            .and_then(|k| args.get(k + 1))
            .map(|v| v.parse().expect("a number after the flag"))
    };
    let (pilot_ratio, pilot_damping) = (value_of("--pilot-ratio"), value_of("--pilot-damping"));
    let opening_band = value_of("--opening-band");
    let only: Option<Vec<usize>> = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|k| args.get(k + 1))
        .map(|v| {
            v.split(',')
                .map(|i| i.trim().parse().expect("problem indices after --only"))
                .collect()
        });
    let nums: Vec<u64> = args
        .iter()
        .enumerate()
        .filter(|(k, _)| {
            k.checked_sub(1)
                .map(|j| {
                    !matches!(
                        args[j].as_str(),
                        "--write"
                            | "--pilot-ratio"
                            | "--pilot-damping"
                            | "--opening-band"
                            | "--only"
                    )
                })
                .unwrap_or(true)
        })
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    let n = nums.first().copied().unwrap_or(200) as usize;
    let seed = nums.get(1).copied().unwrap_or(1);
    let (mut cert, mut ok, mut infeas, mut refused, mut uncert, mut unc_planned) =
        (0, 0, 0, 0, 0, 0);
    let (mut worst_tip, mut worst_ratio) = (0.0f64, 0.0f64);
    let mut times = Vec::new();
    // plans whose worst holding ratio is above the load limit, and of them
    // those where a pose within it exists at their worst sample
    let (mut above, mut lower) = (0, 0);
    let (mut solved, mut solve_ok, mut failed) = (0, 0, 0);
    // motion durations (s) and the farthest a simulated joint went past the
    // range the planner keeps (rad, problem, joint)
    let mut durations: Vec<f64> = Vec::new();
    // (duration over the time-optimal one, residual ringing in m) per solve
    let mut timing: Vec<(f64, f64)> = Vec::new();
    let mut worst_past = (f64::NEG_INFINITY, 0, 0);
    // digitised: (duration over the clean path's, RMS to the clean path
    // over its bar, conditioned path's largest deviation m)
    let mut ratios: Vec<(usize, f64, f64, f64)> = Vec::new();
    // solves above 5 s of wall or CPU time: (problem, wall s, CPU s)
    let mut slow: Vec<(usize, f64, f64)> = Vec::new();
    for i in 0..n {
        if only.as_ref().is_some_and(|o| !o.contains(&i)) {
            continue;
        }
        let made = if heavy {
            heavy_problem(seed, i)
        } else if noisy {
            digitised(seed, i)
        } else {
            problem(seed, i)
        };
        let mut p = match made {
            Ok(p) => p,
            Err(e) => {
                println!("problem {i}: generator error: {e}");
                continue;
            }
        };
        for l in &mut p.spec.links {
            if let Some(cb) = l.cylinder.as_mut().and_then(|c| c.counterbalance.as_mut()) {
                cb.pilot_ratio = pilot_ratio.unwrap_or(cb.pilot_ratio);
                cb.pilot_damping_s = pilot_damping.unwrap_or(cb.pilot_damping_s);
                cb.opening_band = opening_band.unwrap_or(cb.opening_band);
            }
        }
        if let Some(root) = &write {
            let dir = root.join(format!("gen-{i}"));
            std::fs::create_dir_all(&dir).expect("problem folder");
            std::fs::write(dir.join("boom.toml"), p.boom_toml().expect("boom.toml"))
                .expect("boom.toml");
            std::fs::write(dir.join("path.csv"), p.path_csv()).expect("path.csv");
        }
        let t = Instant::now();
        let res = p.plan();
        let dt = t.elapsed().as_secs_f64();
        match &p.expect {
            Expect::Feasible(poses) => {
                cert += 1;
                if heavy {
                    let (_, r) = judge(&p, &vec![[0.0; 2]; poses.len()], poses);
                    println!(
                        "heavy problem {i}: supply {:.1} bar, certificate's worst ratio {r:.3}",
                        p.spec.hydraulics.supply_bar
                    );
                }
                times.push(dt);
                match res {
                    Ok((pts, pl)) => {
                        let (tip, ratio) = judge(&p, &pts, &pl.alpha);
                        let limit = p.spec.limits.force_margin - p.spec.planner.load_headroom;
                        if ratio > limit + 1e-6 {
                            above += 1;
                            let (k, least) = lower_pose(&p, &pts, &pl.alpha);
                            if least < limit - 1e-3 {
                                lower += 1;
                            }
                            println!(
                                "  problem {i}: planned holding ratio {ratio:.3} above the load limit {limit:.2} (sample {k}; the least any pose needs there {least:.3})"
                            );
                        }
                        worst_tip = worst_tip.max(tip);
                        worst_ratio = worst_ratio.max(ratio);
                        if tip <= 2e-3 && ratio <= p.spec.limits.force_margin + 1e-6 {
                            ok += 1;
                        } else {
                            println!(
                                "FAIL problem {i} (seed {}, {}): tip {tip:.2e} m, ratio {ratio:.3}",
                                p.seed,
                                p.kind.name()
                            );
                        }
                    }
                    Err(e) => {
                        println!("FAIL problem {i} (seed {}, {}): {e}", p.seed, p.kind.name())
                    }
                }
                if run_solve {
                    solved += 1;
                    let dir = std::env::temp_dir().join(format!("boomplan-gen-{}", p.seed));
                    std::fs::create_dir_all(&dir).expect("temp dir");
                    let path = dir.join("path.csv");
                    std::fs::write(&path, p.path_csv()).expect("path.csv");
                    let (wall, cpu) = (Instant::now(), cpu_seconds());
                    let solved_as = solve(
                        &p.spec,
                        "generated",
                        &path,
                        &SolveOptions::from_spec(&p.spec),
                    );
                    let (wall, cpu) = (wall.elapsed().as_secs_f64(), cpu_seconds() - cpu);
                    if wall > 5.0 || cpu > 5.0 {
                        slow.push((i, wall, cpu));
                    }
                    match solved_as {
                        Ok(o) => {
                            let bar = 1e-3 * p.reach();
                            let rms = match &p.digitiser {
                                None => o.tip_error.rms_m,
                                Some(d) => {
                                    let rms = rms_to(&o.sim_table, &d.clean);
                                    let clean = problem(seed, i).expect("clean problem");
                                    let dir = dir.join("clean");
                                    std::fs::create_dir_all(&dir).expect("temp dir");
                                    let cp = dir.join("path.csv");
                                    std::fs::write(&cp, clean.path_csv()).expect("path.csv");
                                    let co = solve(
                                        &clean.spec,
                                        "generated",
                                        &cp,
                                        &SolveOptions::from_spec(&clean.spec),
                                    );
                                    let r = co.map_or(f64::NAN, |c| o.duration_s / c.duration_s);
                                    let dev = o.report.path.max_deviation_m;
                                    println!(
                                        "  digitised every {:.3} m, {:.1} mm noise: duration {r:.3} x clean, RMS to clean {rms:.4} m, conditioned within {dev:.4} m",
                                        d.spacing,
                                        1e3 * d.sigma
                                    );
                                    ratios.push((i, r, rms / bar, dev));
                                    rms
                                }
                            };
                            if rms <= bar {
                                solve_ok += 1;
                            }
                            println!(
                                "solve problem {i} (seed {}): RMS {rms:.4} m (bar {bar:.4} m), {wall:.2} s wall, {cpu:.2} s CPU",
                                p.seed
                            );
                            durations.push(o.duration_s);
                            let t = &o.report.timing;
                            println!(
                                "  timing {} {:?}, {:.3} x the time-optimal law, ringing {:.4} m",
                                t.profile, t.status, t.ratio_to_optimal, o.residual.ringing_m
                            );
                            timing.push((t.ratio_to_optimal, o.residual.ringing_m));
                            let (past, j) = past_kept_range(&p.spec, &o.sim_table);
                            if past > worst_past.0 {
                                worst_past = (past, i, j);
                            }
                            if !o.failures.is_empty() {
                                failed += 1;
                                println!("  failures: {}", o.failures.join("; "));
                            }
                        }
                        Err(e) => println!(
                            "solve problem {i} (seed {}): {e} ({wall:.2} s wall, {cpu:.2} s CPU)",
                            p.seed
                        ),
                    }
                }
            }
            Expect::Infeasible(why) => {
                infeas += 1;
                match res {
                    Err(e) => {
                        refused += 1;
                        println!("refused problem {i} ({}; {why}): {e}", p.kind.name());
                    }
                    Ok(_) => println!(
                        "NOT REFUSED problem {i} (seed {}, {}): {why}",
                        p.seed,
                        p.kind.name()
                    ),
                }
            }
            Expect::Uncertified(why) => {
                uncert += 1;
                if std::env::var_os("GEN_VERBOSE").is_some() {
                    let got = match &res {
                        Ok(_) => "planned".to_string(),
                        Err(e) => format!("{e}"),
                    };
                    println!(
                        "uncertified problem {i} ({}): {why}; planner: {got}",
                        p.kind.name()
                    );
                }
                if res.is_ok() {
                    unc_planned += 1;
                }
            }
        }
    }
    let mean = times.iter().sum::<f64>() / times.len().max(1) as f64;
    let max = times.iter().copied().fold(0.0, f64::max);
    println!(
        "seed {seed}, {n} problems: {cert} certified feasible, {ok} planned within the bar ({:.1} %); \
         {infeas} infeasible, {refused} refused; {uncert} uncertified ({unc_planned} of them planned)",
        100.0 * ok as f64 / cert.max(1) as f64
    );
    println!(
        "worst static tip error {worst_tip:.2e} m, worst ratio {worst_ratio:.3}, planner mean {mean:.3} s, max {max:.3} s"
    );
    println!(
        "plans above the load limit: {above}, of them {lower} where a pose within it exists at the worst sample"
    );
    if run_solve {
        println!(
            "solve: {solve_ok} of {solved} within RMS 0.1 % of the reach, {failed} failing their tolerances or the run limits"
        );
        println!(
            "motion duration mean {:.2} s (sum {:.1} s); farthest a simulated joint went past the planner's kept range: {:.1} mrad (problem {}, joint {})",
            durations.iter().sum::<f64>() / durations.len().max(1) as f64,
            durations.iter().sum::<f64>(),
            1e3 * worst_past.0,
            worst_past.1,
            worst_past.2 + 1
        );
        let n = timing.len().max(1) as f64;
        println!(
            "timing: {} of {} within 15 % of the time-optimal law, mean {:.3} x; ringing mean {:.4} m, max {:.4} m",
            timing.iter().filter(|r| r.0 <= 1.15 + 1e-12).count(),
            timing.len(),
            timing.iter().map(|r| r.0).sum::<f64>() / n,
            timing.iter().map(|r| r.1).sum::<f64>() / n,
            timing.iter().map(|r| r.1).fold(0.0, f64::max)
        );
        println!(
            "solves above 5 s (wall or CPU time of the process): {}",
            if slow.is_empty() {
                "none".to_string()
            } else {
                slow.iter()
                    .map(|(i, w, c)| format!("{i} ({w:.1} s wall, {c:.1} s CPU)"))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        );
        if noisy {
            let within = ratios.iter().filter(|r| r.1 <= 1.2 && r.2 <= 1.0).count();
            let worst = ratios
                .iter()
                .fold((0, 0.0f64), |w, r| if r.1 > w.1 { (r.0, r.1) } else { w });
            println!(
                "digitised: {within} of {} within 1.2 x the clean duration and the RMS bar to the clean path; longest {:.3} x (problem {}); largest conditioned deviation {:.4} m",
                ratios.len(),
                worst.1,
                worst.0,
                ratios.iter().map(|r| r.3).fold(0.0, f64::max)
            );
        }
    }
}

/// s, CPU time of this process so far (user and system, every thread):
/// `/proc/self/stat` fields 14 and 15 in clock ticks of 1/100 s (Linux;
/// 0 where it cannot be read).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // the fields after the command name's closing parenthesis, from field 3
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest
        .split_whitespace()
        .skip(11)
        .take(2)
        .filter_map(|v| v.parse().ok())
        .collect();
    f.iter().sum::<f64>() / 100.0
}

/// RMS (m) over `sim.csv`'s rows of the simulated tip's distance to the
/// polyline `w`.
fn rms_to(sim: &boomplan::io::Table, w: &[[f64; 2]]) -> f64 {
    let col = |name: &str| sim.headers.iter().position(|h| h == name).expect("column");
    let (ix, iy) = (col("tip_x"), col("tip_y"));
    let dist = |p: [f64; 2]| {
        w.windows(2)
            .map(|s| {
                let (a, b) = (s[0], s[1]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let l2 = dx * dx + dy * dy;
                let u = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0);
                (p[0] - a[0] - u * dx).hypot(p[1] - a[1] - u * dy)
            })
            .fold(f64::INFINITY, f64::min)
    };
    let sum: f64 = sim.rows.iter().map(|r| dist([r[ix], r[iy]]).powi(2)).sum();
    (sum / sim.rows.len().max(1) as f64).sqrt()
}

/// Worst static tip distance (m) from its path point and worst holding ratio
/// over the planned poses, from statics recomputed at `alpha` (model.md 5,
/// 6, 7b).
fn judge(p: &boomplan::generate::Problem, pts: &[[f64; 2]], alpha: &[Vec<f64>]) -> (f64, f64) {
    let model = Model::new(&p.spec).expect("model");
    let mut ws = boomplan::model::Workspace::new(&model);
    let cyl = boomplan::hydraulics::cylinders(&p.spec).expect("cylinders");
    let (mut tip, mut ratio) = (0.0f64, 0.0f64);
    for (k, a) in alpha.iter().enumerate() {
        let st = equilibrium(&model, &mut ws, a).expect("statics");
        let t = boomplan::model::kinematics::tip(&model, &st.z);
        tip = tip.max((t[0] - pts[k][0]).hypot(t[1] - pts[k][1]));
        for (i, c) in cyl.iter().enumerate() {
            let Some(c) = c else { continue };
            let g: CylinderGeometry = c.geometry;
            let f = st.torques[i] / g.moment_arm(a[i]);
            let (ext, ret) = available_force(&c.params);
            ratio = ratio.max(if f >= 0.0 { f / ext } else { -f / ret });
        }
    }
    (tip, ratio)
}

/// The planned sample with the worst holding ratio and the least ratio any
/// pose needs at its point (the per-sample search from the planned pose and
/// 24 seeded starts).
fn lower_pose(
    p: &boomplan::generate::Problem,
    pts: &[[f64; 2]],
    alpha: &[Vec<f64>],
) -> (usize, f64) {
    let (mut k, mut worst) = (0, f64::NEG_INFINITY);
    for (j, a) in alpha.iter().enumerate() {
        let (_, r) = judge(p, &pts[j..=j], std::slice::from_ref(a));
        if r > worst {
            (k, worst) = (j, r);
        }
    }
    let model = Model::new(&p.spec).expect("model");
    let set = boomplan::plan::ik::PlannerSettings::from_spec(&p.spec).expect("settings");
    let least = boomplan::plan::ik::least_ratio_pose(&model, &set, pts[k], &alpha[k..=k], 24, 7)
        .map_or(f64::NAN, |l| l.ratio);
    (k, least)
}

/// The farthest (rad) any simulated joint (`sim.csv` `alpha_i`) went past
/// the range the planner keeps (the boom's, `planner.joint_margin` inside;
/// negative: inside), with its 0-based joint.
fn past_kept_range(spec: &boomplan::config::BoomSpec, sim: &boomplan::io::Table) -> (f64, usize) {
    let m = spec.planner.joint_margin;
    let mut out = (f64::NEG_INFINITY, 0);
    for (i, l) in spec.links.iter().enumerate() {
        let (Some([lo, hi]), Some(c)) = (
            l.joint_range(),
            sim.headers
                .iter()
                .position(|h| *h == format!("alpha_{}", i + 1)),
        ) else {
            continue;
        };
        for r in &sim.rows {
            let past = (lo + m - r[c]).max(r[c] - hi + m);
            if past > out.0 {
                out = (past, i);
            }
        }
    }
    out
}
