//! The simulated run judged against the boom's own limits, whatever
//! tolerances the user gave (interface.md `check`): a run that left the
//! boom's stroke ranges or joint ranges, or whose tip ran off the plan by
//! more than a fraction of the boom's reach, or whose cylinders needed more
//! than `limits.force_margin` of their available force, is not a result. A chamber held
//! at the vapour floor for long is reported as a warning (see
//! [`VAPOUR_WARN_S`]).

use crate::config::BoomSpec;
use crate::hydraulics::JointCylinder;
use crate::hydraulics::actuator::{CAVITATION_BAND, P_VAPOUR, available_force};
use crate::model::Model;
use crate::model::kinematics::joint_positions;
use crate::sim::coupled::SimSample;

/// m, a stroke more than this past its `length_range` fails the run.
pub const STROKE_TOLERANCE_M: f64 = 1e-3;
/// rad, a joint more than this past its range fails the run.
pub const JOINT_TOLERANCE_RAD: f64 = 5e-3;
/// A tip error above this fraction of the reach (the sum of the link
/// lengths) fails the run.
pub const TIP_ERROR_FRACTION: f64 = 0.01;
/// Pa, a chamber below `P_VAPOUR + VAPOUR_BAND` counts as at the vapour
/// floor (the cavitation band of model.md 7, 0.5 bar).
pub const VAPOUR_BAND: f64 = CAVITATION_BAND;
/// s, a chamber at the vapour floor for longer than this in total is a
/// warning. Not a failure: without a counterbalance valve an overrunning
/// load empties the inflow chamber on real booms too (the pump problems of
/// `problems/` sit there 0.5-16 s and still track within centimetres); its
/// effect on the run is judged through the tip error.
pub const VAPOUR_WARN_S: f64 = 0.5;

/// A simulated cylinder force above `limits.force_margin (1 +
/// FORCE_TOLERANCE)` of the force available in its direction fails the run
/// (the margin the plan was held to, model.md 7b, on the simulated
/// pressures).
pub const FORCE_TOLERANCE: f64 = 1e-3;

/// How far one joint or stroke left its range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Excursion {
    /// Joint (0-based).
    pub joint: usize,
    /// s, time of the largest excursion.
    pub t: f64,
    /// rad or m past the range (> 0).
    pub past: f64,
    /// The value there.
    pub value: f64,
    /// The range.
    pub range: [f64; 2],
}

/// The run's verdict on the boom's own limits.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunLimits {
    /// Each failure in words (empty: within every limit).
    pub failures: Vec<String>,
    /// Warnings in words.
    pub warnings: Vec<String>,
    /// m, least height above `ground_y` of the joints `o_2 .. o_n` over the
    /// simulated run (infinite for a one-link boom).
    pub min_clearance_m: f64,
    /// s, per joint, total time a chamber spent at the vapour floor.
    pub vapour_s: Vec<f64>,
}

fn worst(
    samples: &[SimSample],
    joint: usize,
    range: [f64; 2],
    value: impl Fn(&SimSample) -> f64,
) -> Option<Excursion> {
    let mut w: Option<Excursion> = None;
    for s in samples {
        let v = value(s);
        let past = (range[0] - v).max(v - range[1]);
        if past.is_finite() && past > 0.0 && w.is_none_or(|e| past > e.past) {
            w = Some(Excursion {
                joint,
                t: s.t,
                past,
                value: v,
                range,
            });
        }
    }
    w
}

/// The simulated samples against the boom's stroke ranges, joint ranges,
/// a tip error of [`TIP_ERROR_FRACTION`] of the reach, and the vapour
/// floor; the simulated cylinder forces against the force margin of the
/// cylinders `cylinders` ([`crate::hydraulics::cylinders`]); the least
/// simulated clearance of the joints `o_2 .. o_n`.
pub fn run_limits(
    model: &Model,
    spec: &BoomSpec,
    cylinders: &[Option<JointCylinder>],
    samples: &[SimSample],
) -> RunLimits {
    let n = model.n;
    let mut out = RunLimits {
        min_clearance_m: f64::INFINITY,
        vapour_s: vec![0.0; n],
        ..Default::default()
    };
    for (i, l) in spec.links.iter().enumerate() {
        let name = l.display_name(i);
        if let Some(c) = &l.cylinder
            && let Some(e) = worst(samples, i, c.length_range, |s| s.stroke[i])
            && e.past > STROKE_TOLERANCE_M
        {
            out.failures.push(format!(
                "stroke of {name} {:.4} m at t = {:.2} s, {:.1} mm past its length_range [{:.4}, {:.4}] m",
                e.value,
                e.t,
                1e3 * e.past,
                e.range[0],
                e.range[1]
            ));
        }
        let off = model.links[i].offset;
        if let Some(r) = l.joint_range()
            && let Some(e) = worst(samples, i, r, |s| s.y[off])
            && e.past > JOINT_TOLERANCE_RAD
        {
            out.failures.push(format!(
                "joint of {name} {:.4} rad at t = {:.2} s, {:.1} mrad past its range [{:.4}, {:.4}] rad",
                e.value,
                e.t,
                1e3 * e.past,
                e.range[0],
                e.range[1]
            ));
        }
    }
    let margin = spec.limits.force_margin;
    for (i, c) in cylinders.iter().enumerate() {
        let Some(c) = c else { continue };
        let (ext, ret) = available_force(&c.params);
        let peak = samples
            .iter()
            .filter(|s| s.p_a[i].is_finite())
            .map(|s| {
                let f = s.force[i];
                (s.t, if f >= 0.0 { f / ext } else { -f / ret })
            })
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((t, r)) = peak
            && r > margin * (1.0 + FORCE_TOLERANCE)
        {
            out.failures.push(format!(
                "cylinder {} ({}) reached {:.1} % of its available force at t = {t:.2} s in the simulation, above limits.force_margin = {margin:.2}",
                i + 1,
                spec.links[i].display_name(i),
                100.0 * r
            ));
        }
    }
    let reach: f64 = model.links.iter().map(|l| l.length).sum();
    let tol = TIP_ERROR_FRACTION * reach;
    if let Some((t, e)) = samples
        .iter()
        .map(|s| {
            (
                s.t,
                (s.tip[0] - s.plan_tip[0]).hypot(s.tip[1] - s.plan_tip[1]),
            )
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        && e > tol
    {
        out.failures.push(format!(
            "tip error {e:.4} m at t = {t:.2} s above {:.0} % of the reach ({reach:.2} m): the run left the plan",
            100.0 * TIP_ERROR_FRACTION
        ));
    }
    let nd = model.ndof;
    for w in samples.windows(2) {
        let dt = w[1].t - w[0].t;
        for i in 0..n {
            let low = |s: &SimSample| s.p_a[i].min(s.p_b[i]) < P_VAPOUR + VAPOUR_BAND;
            if low(&w[0]) && low(&w[1]) {
                out.vapour_s[i] += dt;
            }
        }
    }
    for s in samples {
        let pts = joint_positions(model, &s.y[..nd]);
        for p in pts.iter().take(n).skip(1) {
            out.min_clearance_m = out.min_clearance_m.min(p[1] - spec.ground_y);
        }
    }
    for (i, &v) in out.vapour_s.iter().enumerate() {
        if v > VAPOUR_WARN_S {
            out.warnings.push(format!(
                "a chamber of {} is at the vapour floor (below {:.1} bar) for {v:.2} s: an overrunning load the valve does not meter",
                spec.links[i].display_name(i),
                (P_VAPOUR + VAPOUR_BAND) / 1e5
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::default_boom;

    /// A run of the default boom resting at the middle of every joint range
    /// with the tip on the plan, 11 samples 0.1 s apart; `edit` changes
    /// sample 5.
    fn run(edit: impl Fn(&mut SimSample, &Model)) -> RunLimits {
        run_k(|k, s, m| {
            if k == 5 {
                edit(s, m)
            }
        })
    }

    /// As [`run`], `edit` called on every sample with its index.
    fn run_k(edit: impl Fn(usize, &mut SimSample, &Model)) -> RunLimits {
        let spec = default_boom();
        let model = Model::new(&spec).unwrap();
        let n = model.n;
        let mut y = vec![0.0; 2 * model.ndof];
        for (i, l) in spec.links.iter().enumerate() {
            let r = l.joint_range().unwrap();
            y[model.links[i].offset] = 0.5 * (r[0] + r[1]);
        }
        let stroke: Vec<f64> = spec
            .links
            .iter()
            .zip(&model.links)
            .map(|(l, ml)| l.cylinder.as_ref().unwrap().geometry().length(y[ml.offset]))
            .collect();
        let tip = crate::model::kinematics::tip(&model, &y[..model.ndof]);
        let base = SimSample {
            t: 0.0,
            tip,
            plan_tip: tip,
            y,
            stroke,
            force: vec![0.0; n],
            p_a: vec![100e5; n],
            p_b: vec![20e5; n],
            u: vec![0.0; n],
            u_cmd: vec![0.0; n],
            energy: 0.0,
        };
        let samples: Vec<SimSample> = (0..11)
            .map(|k| {
                let mut s = base.clone();
                s.t = 0.1 * k as f64;
                edit(k, &mut s, &model);
                s
            })
            .collect();
        let cyl = crate::hydraulics::cylinders(&spec).unwrap();
        run_limits(&model, &spec, &cyl, &samples)
    }

    #[test]
    fn a_run_inside_every_limit_passes() {
        let r = run(|_, _| {});
        assert!(r.failures.is_empty() && r.warnings.is_empty(), "{r:?}");
        assert!(r.min_clearance_m.is_finite());
    }

    #[test]
    fn stroke_joint_and_tip_excursions_fail_past_their_thresholds_only() {
        let spec = default_boom();
        let [_, y_max] = spec.links[1].cylinder.as_ref().unwrap().length_range;
        let r = run(|s, _| s.stroke[1] = y_max + 2e-3);
        assert_eq!(r.failures.len(), 1, "{r:?}");
        assert!(r.failures[0].starts_with("stroke of link 2") && r.failures[0].contains("2.0 mm"));
        assert!(run(|s, _| s.stroke[1] = y_max + 0.5e-3).failures.is_empty());
        let [lo, _] = spec.links[2].joint_range().unwrap();
        let r = run(|s, m| s.y[m.links[2].offset] = lo - 8e-3);
        assert!(
            r.failures
                .iter()
                .any(|f| f.starts_with("joint of link 3") && f.contains("8.0 mrad")),
            "{r:?}"
        );
        assert!(
            run(|s, m| s.y[m.links[2].offset] = lo - 3e-3)
                .failures
                .iter()
                .all(|f| !f.starts_with("joint")),
        );
        let reach: f64 = spec.links.iter().map(|l| l.length).sum();
        let r = run(|s, _| s.tip[1] += 0.011 * reach);
        assert!(
            r.failures.iter().any(|f| f.starts_with("tip error")),
            "{r:?}"
        );
        assert!(run(|s, _| s.tip[1] += 0.009 * reach).failures.is_empty());
    }

    /// A simulated cylinder force fails the run just above the margin of
    /// the force available in its direction, not just below it.
    #[test]
    fn a_simulated_force_above_the_margin_fails() {
        let spec = default_boom();
        let cyl = crate::hydraulics::cylinders(&spec).unwrap();
        let (ext, ret) = available_force(&cyl[1].as_ref().unwrap().params);
        let m = spec.limits.force_margin;
        for (f, fails) in [
            (m * ext * 0.999, false),
            (m * ext * 1.002, true),
            (-m * ret * 0.999, false),
            (-m * ret * 1.002, true),
        ] {
            let r = run(|s, _| s.force[1] = f);
            let hit = r
                .failures
                .iter()
                .any(|x| x.contains("cylinder 2") && x.contains("available force"));
            assert_eq!(hit, fails, "force {f}: {:?}", r.failures);
        }
    }

    #[test]
    fn a_chamber_at_the_vapour_floor_warns_with_its_time() {
        // one sample low: no interval both ends low, no time
        assert!(run(|s, _| s.p_b[0] = 0.2e5).warnings.is_empty());
        // samples 2..=8 low: 0.6 s at the floor, a warning naming link 1
        let r = run_k(|k, s, _| {
            if (2..=8).contains(&k) {
                s.p_b[0] = 0.2e5
            }
        });
        assert!(
            (r.vapour_s[0] - 0.6).abs() < 1e-9 && r.vapour_s[1] == 0.0,
            "{r:?}"
        );
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].contains("link 1") && r.warnings[0].contains("0.60 s"));
        assert!(r.failures.is_empty());
        // 2..=6: 0.4 s, under the threshold
        let r = run_k(|k, s, _| {
            if (2..=6).contains(&k) {
                s.p_a[0] = 0.1e5
            }
        });
        assert!(r.warnings.is_empty() && (r.vapour_s[0] - 0.4).abs() < 1e-9);
    }
}
