//! The `solve` pipeline (interface.md "Commands"): read the path, resample,
//! plan the joint angles, give the motion a time law, re-check every limit on
//! the sampled plan, compute the required cylinder forces, simulate with PD
//! tracking through the motion and a settle window, and collect the report.
//! Each stage is a function of [`stages`] handing typed values to the next;
//! the force re-timing loop of the time law is [`retime`]. Nothing here
//! writes files: [`SolveOutcome::write`] does, whole or not at all.

pub mod retime;
pub mod stages;

use crate::config::{ActuatorKind, BoomSpec, Feedforward, Profile};
use crate::control::Actuators;
pub use crate::hydraulics::first_frequencies;
use crate::model::{Model, Workspace};
use crate::plan::ik::PlannerKind;
use crate::report::metrics::{Residual, TipError};
use crate::report::outputs::{SolveReport, plan_table, sim_table};
use crate::report::{ErrorPlot, OutputDir, Table, TipPlot};
use crate::sim::coupled::SimResult;
pub use crate::timing::timing_limits;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of one solve (the command line's flags over the boom file's).
#[derive(Debug, Clone)]
pub struct SolveOptions {
    /// Which tip the planner puts on the path.
    pub planner: PlannerKind,
    /// Time-law profile.
    pub profile: Profile,
    /// s, duration of the `fixed` profile.
    pub duration: f64,
    /// Actuator model of the simulation.
    pub actuator: ActuatorKind,
    /// Feed-forward of the controller.
    pub feedforward: Feedforward,
    /// s, output step.
    pub dt: f64,
    /// s, settle window.
    pub settle: f64,
    /// m, tolerances (exit 1 when exceeded).
    pub max_tip_error: Option<f64>,
    /// m.
    pub max_rms_error: Option<f64>,
    /// m.
    pub max_residual: Option<f64>,
}

impl SolveOptions {
    /// The boom file's settings.
    pub fn from_spec(spec: &BoomSpec) -> Self {
        Self {
            planner: PlannerKind::Flex,
            profile: spec.timing.profile,
            duration: spec.timing.duration,
            actuator: spec.simulation.actuator,
            feedforward: spec.simulation.feedforward,
            dt: spec.simulation.dt_output,
            settle: spec.simulation.settle,
            max_tip_error: spec.check.max_tip_error,
            max_rms_error: spec.check.max_rms_error,
            max_residual: spec.check.max_residual,
        }
    }
}

/// Everything a solve produced.
#[derive(Debug)]
pub struct SolveOutcome {
    /// `report.html`.
    pub page: String,
    /// `plan.csv`'s bytes ([`Table::to_csv`] of `plan_table`).
    pub plan_csv: Vec<u8>,
    /// `sim.csv`'s bytes.
    pub sim_csv: Vec<u8>,
    /// `plan.csv`.
    pub plan_table: Table,
    /// `sim.csv`.
    pub sim_table: Table,
    /// `report.json`.
    pub report: SolveReport,
    /// `tip.svg` content.
    pub tip_plot: TipPlot,
    /// `error.svg` content.
    pub error_plot: ErrorPlot,
    /// Tip error statistics.
    pub tip_error: TipError,
    /// Residual vibration.
    pub residual: Residual,
    /// s, motion duration.
    pub duration_s: f64,
    /// s, time-optimal duration.
    pub optimal_duration_s: f64,
    /// Tolerance failures (empty: passed).
    pub failures: Vec<String>,
    /// Short summary for stdout.
    pub summary: String,
}

/// Sets its flag when dropped: the simulation started for a law the force
/// re-timing replaced ([`retime::retime`] drops what it was handed for
/// that law) stops instead of running to its end.
#[derive(Default)]
struct CancelOnDrop(std::sync::Arc<std::sync::atomic::AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

/// A law timed again after a simulation (smoothed for the simulated
/// ringing, or slowed where the simulated force exceeded the margin), kept
/// for its lower simulated force peak.
struct Resimulated {
    /// The law.
    time: stages::TimeStage,
    /// Its sampled plan.
    sampled: stages::SampledPlan,
    /// Its simulation.
    sim: SimResult,
    /// Largest simulated `|force ratio|` ([`stages::simulated_force_peak`]).
    peak: f64,
    /// Its `plan.csv`.
    plan_table: Table,
}

/// Solve a path file with a boom: the whole pipeline, no file output.
pub fn solve(
    spec: &BoomSpec,
    boom_source: &str,
    path_file: &Path,
    o: &SolveOptions,
) -> crate::Result<SolveOutcome> {
    let t_all = Instant::now();
    let model = Model::new(spec)?;
    let act = Actuators::from_spec(spec)?;
    let mut ws = Workspace::new(&model);
    let mut path = stages::read_and_resample(spec, path_file)?;
    let plan = stages::plan_joints(&model, spec, o, &mut path.rs)?;
    let run = stages::Run {
        model: &model,
        act: &act,
        spec,
        o,
    };
    // The first law that meets the sampled limits gets its controller
    // reference and simulation on a thread of their own, started before
    // that law's flexible inverse dynamics: the reference is built there
    // (handed back through a channel for the sampled plan) and the
    // simulation runs on while the inverse dynamics, the sampled plan and
    // plan.csv are computed here. The force re-timing keeps that law in
    // every run that does not retime (the thread's result is dropped when a
    // slower law replaces it). It needs a reference the inverse dynamics do
    // not change ([`stages::reference_needs_flexible`]).
    std::thread::scope(|sc| {
        let run = &run;
        let (model_r, rs, pl) = (&model, &path.rs, &plan.plan);
        let (time, started) = stages::time_law(
            run,
            &mut ws,
            &path.rs,
            &plan.plan,
            None,
            None,
            &mut |rows, samples, motion| {
                let duration = samples.last().map_or(0.0, |s| s.t);
                if stages::reference_needs_flexible(o, &model, rows)
                    || crate::io::bound_output(duration + o.settle, "", o.dt, "", model.n).is_err()
                {
                    return None;
                }
                let (rows, samples, motion) = (rows.to_vec(), samples.to_vec(), motion.clone());
                let (tx, rx) = std::sync::mpsc::sync_channel(1);
                let cancel = CancelOnDrop::default();
                let flag = std::sync::Arc::clone(&cancel.0);
                // a panic stays in the thread (a dropped, unjoined one
                // would panic the scope); a reference that fails is built
                // again, with its error, by the sampled plan
                let job = move || {
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        let mut ws_ref = Workspace::new(model_r);
                        let tr = stages::reference(
                            run,
                            &mut ws_ref,
                            rs,
                            pl,
                            &rows,
                            &samples,
                            &motion,
                            None,
                        )
                        .ok()
                        .map(std::sync::Arc::new);
                        let _ = tx.send(tr.clone());
                        tr.map(|tr| stages::simulate_unless(run, &tr, Some(&flag)))
                    }))
                    .unwrap_or_else(|_| {
                        Some(Err(crate::Error::Numerical(
                            "internal: the simulation panicked".into(),
                        )))
                    })
                };
                Some((rx, sc.spawn(job), cancel))
            },
        )?;
        // the output's size bound of a time law's run (the law and the
        // settle window sampled every `dt`), for the law and its re-time
        let bound_output = |law: &crate::timing::TimeLaw| {
            crate::io::bound_output(
                law.duration() + o.settle,
                "the motion's duration (the time law) plus the settle window",
                o.dt,
                "the output step (--dt or [simulation] dt_output)",
                model.n,
            )
        };
        bound_output(&time.law.timed.law)?;
        // the thread's reference, or none (then the sampled plan builds it
        // and the simulation runs here); `_cancel` lives until the join
        let (trajectory, simulation, _cancel) = match started {
            Some((rx, h, c)) => match rx.recv().ok().flatten() {
                Some(tr) => (Some(tr), Some(h), Some(c)),
                None => (None, None, Some(c)),
            },
            None => (None, None, None),
        };
        let sampled = stages::sample_plan(run, &mut ws, &path.rs, &plan.plan, &time, trajectory)?;
        let plan_table = plan_table(&model, &sampled.samples);
        let plan_csv = simulation.as_ref().map(|_| plan_table.to_csv());
        let sim = match simulation {
            Some(h) => h.join().ok().flatten().unwrap_or_else(|| {
                Err(crate::Error::Numerical(
                    "internal: the simulation panicked".into(),
                ))
            })?,
            None => stages::simulate(run, &sampled.trajectory)?,
        };
        // a law timed again after a simulation: with the smoothing `hz` and
        // the local caps `caps`, bounded, sampled and simulated, and kept
        // (`Some`) only when its simulated force peak (the largest |force
        // ratio|) is below `before`, the peak of the law it would replace
        let force_peak = |s: &SimResult| stages::simulated_force_peak(&act.cylinders, s);
        let resimulate = |ws: &mut Workspace,
                          hz: Option<f64>,
                          caps: Option<&stages::LocalSlowdown>,
                          before: f64|
         -> crate::Result<Option<Resimulated>> {
            let (time, _) =
                stages::time_law(run, ws, &path.rs, &plan.plan, hz, caps, &mut |_, _, _| {
                    None::<()>
                })?;
            bound_output(&time.law.timed.law)?;
            let sampled = stages::sample_plan(run, ws, &path.rs, &plan.plan, &time, None)?;
            let sim = stages::simulate(run, &sampled.trajectory)?;
            let peak = force_peak(&sim);
            Ok((peak < before).then(|| Resimulated {
                plan_table: crate::report::outputs::plan_table(&model, &sampled.samples),
                time,
                sampled,
                sim,
                peak,
            }))
        };
        // a cylinder force excess only the simulation shows (the plan's
        // flexible inverse dynamics met the margin): the law is timed again,
        // smoothed over one period of the joints-held mode ringing at the
        // simulated peak, simulated again, and kept when its simulated peak
        // is the lower ([`stages::simulated_smoothing`])
        let mut smoothed_for = None;
        let (time, sampled, sim, plan_table, plan_csv) =
            match stages::simulated_smoothing(run, &path.rs, &time, &sim) {
                Some((hz, joint, ratio)) => {
                    let excess = format!(
                        "cylinder {} reached {:.1} % of its available force in the simulation \
                         (its flexible inverse dynamics {:.1} %)",
                        joint + 1,
                        100.0 * ratio,
                        100.0 * time.law.inverse.peak_ratio.ratio.abs()
                    );
                    match resimulate(&mut ws, Some(hz), None, force_peak(&sim)) {
                        Ok(Some(mut again)) => {
                            again.time.law.timed.diagnostics.notes.push(format!(
                                "timed again after the simulation of the first law: {excess}; \
                                 every law smoothed for {hz:.3} Hz"
                            ));
                            smoothed_for = Some(hz);
                            (again.time, again.sampled, again.sim, again.plan_table, None)
                        }
                        Ok(None) => (time, sampled, sim, plan_table, plan_csv),
                        Err(e) => {
                            // the smoothed re-timing gave no law: the first
                            // one is kept, and the report says so
                            let mut time = time;
                            time.law.timed.diagnostics.notes.push(format!(
                                "after the simulation of this law ({excess}) a law smoothed \
                                 for {hz:.3} Hz was tried and gave none ({e}); this law kept"
                            ));
                            (time, sampled, sim, plan_table, plan_csv)
                        }
                    }
                }
                None => (time, sampled, sim, plan_table, plan_csv),
            };
        // a simulated force excess left: the law slowed where the simulation
        // exceeded the margin, sampled and simulated again, a bounded number
        // of rounds; the law of the least simulated peak is kept
        // ([`stages::simulated_slowdown`])
        let (mut time, mut sampled, mut sim, mut plan_table, mut plan_csv) =
            (time, sampled, sim, plan_table, plan_csv);
        let mut slow: Option<stages::LocalSlowdown> = None;
        for round in 0..stages::SIMULATED_SLOWDOWN_ROUNDS {
            // the kept law's excess, on top of the caps it was timed with
            let Some((caps, joint, ratio)) =
                stages::simulated_slowdown(run, &path.rs, &time, &sampled, &sim, slow.as_ref())
            else {
                break;
            };
            // a law that fails or is not lower ends the rounds
            let Ok(Some(mut again)) =
                resimulate(&mut ws, smoothed_for, Some(&caps), force_peak(&sim))
            else {
                break;
            };
            again.time.law.timed.diagnostics.notes.push(format!(
                "slowed where the simulation exceeded the force margin (round {}): \
                 cylinder {} reached {:.1} % of its available force in the simulation, \
                 {:.1} % after",
                round + 1,
                joint + 1,
                100.0 * ratio,
                100.0 * again.peak
            ));
            slow = Some(caps);
            plan_csv = None;
            (time, sampled, sim, plan_table) =
                (again.time, again.sampled, again.sim, again.plan_table);
        }
        let sim_table = sim_table(&model, &sim);
        // The CSV bytes not rendered yet are rendered on a thread of their
        // own while the run is judged and report.html rendered.
        let (judged, report, summary, page, plan_csv, sim_csv) = std::thread::scope(|sc| {
            let csv = sc.spawn(|| {
                let plan_csv = plan_csv.unwrap_or_else(|| plan_table.to_csv());
                (plan_csv, sim_table.to_csv())
            });
            let judged = stages::judge(run, &path.path, &sampled, &sim);
            let judged = judged.map(|judged| {
                let all = stages::Stages {
                    spec,
                    boom_source,
                    path_file,
                    o,
                    model: &model,
                    path: &path,
                    plan: &plan,
                    time: &time,
                    sampled: &sampled,
                    sim: &sim,
                    judged: &judged,
                };
                let report = all.report(t_all.elapsed().as_secs_f64());
                let summary = all.summary();
                let page = crate::report::html::solve_page(
                    spec,
                    &model,
                    &act.cylinders,
                    &plan_table,
                    &sim_table,
                    &report,
                    &path.path.waypoints,
                );
                (judged, report, summary, page)
            });
            let (plan_csv, sim_csv) = csv.join().unwrap_or_else(|_| {
                let e = || {
                    Err(crate::Error::Numerical(
                        "internal: rendering the CSV tables panicked".into(),
                    ))
                };
                (e(), e())
            });
            let (judged, report, summary, page) = judged?;
            Ok::<_, crate::Error>((judged, report, summary, page, plan_csv, sim_csv))
        })?;
        let (page, plan_csv, sim_csv) = (page?, plan_csv?, sim_csv?);
        Ok(SolveOutcome {
            page,
            plan_csv,
            sim_csv,
            plan_table,
            sim_table,
            report,
            duration_s: time.law.timed.law.duration(),
            optimal_duration_s: time.optimal_duration,
            summary,
            tip_error: judged.tip_error,
            residual: judged.residual,
            failures: judged.failures,
            tip_plot: judged.tip_plot,
            error_plot: judged.error_plot,
        })
    })
}

impl SolveOutcome {
    /// Write `plan.csv`, `sim.csv`, `report.json`, `tip.svg`, `error.svg`,
    /// `report.html` into `dir`: all rendered first, then written to temporary names and
    /// renamed together (a failure leaves a previous result untouched).
    pub fn write(&self, dir: &Path) -> crate::Result<PathBuf> {
        let rep = self.report.to_json()?;
        let tip = crate::report::plot::render_tip_svg(&self.tip_plot)?;
        let err = crate::report::plot::render_error_svg(&self.error_plot)?;
        let out = OutputDir::create(dir)?;
        out.write_all(&[
            ("plan.csv", &self.plan_csv),
            ("sim.csv", &self.sim_csv),
            ("report.json", rep.as_bytes()),
            ("tip.svg", tip.as_bytes()),
            ("error.svg", err.as_bytes()),
            ("report.html", self.page.as_bytes()),
        ])?;
        Ok(dir.to_path_buf())
    }
}
