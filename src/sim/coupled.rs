//! Simulation of a joint-space plan through the full coupled model
//! (model.md sections 4, 6, 7): flexible chain + per-joint actuator + PD
//! tracking with feed-forward.
//!
//! State `y = (z, z', [p_A, p_B, u] per hydraulic cylinder)`, then, with
//! the active damping on (`[simulation] active_damping > 0`), one block of
//! the band-pass filter states `[w, v]` per hydraulic cylinder
//! ([`crate::control::damping`]), then, with the pressure feedback's
//! washout on (`[simulation] pressure_feedback_washout > 0`), one low-passed
//! load-pressure deviation `p_w` per hydraulic cylinder
//! ([`crate::control::spool`]), then the counterbalance valves' lagged pilot
//! pressures where they have pilot damping; pressures in Pa.
//! Joint `i`'s torque is `tau_i = r_i(alpha_i) F_i` (virtual work, model.md 6).
//!
//! - `hydraulic`: `F` from the chamber pressures, friction and end stops
//!   ([`crate::hydraulics::actuator::force`]); spool command
//!   `u = sat(u_ff - sgn(r)(K_p e + K_d e'))` ([`crate::control`]).
//! - `seed`: `F = F_ff - k_p e - k_d e' - c y' - m_v y''` (paper eq. 9, 11,
//!   12, sign-corrected), the `m_v y''` part carried as `m_v r^2` on the
//!   joint's mass-matrix diagonal and `m_v r r' alpha'^2` in its velocity
//!   terms.
//! - A joint without a cylinder is driven by a PD torque with the seed gains
//!   (N m/rad): `tau = tau_ff - k_p e - k_d e'`.

use super::free::state_name;
use super::integrator::{FailureKind, Integrator, IntegratorSettings, OdeSystem, Span};
use super::rosenbrock::RosenbrockW;
use crate::config::{ActuatorKind, Feedforward};
use crate::control::chamber::{MeteredSpool, metered_spool};
use crate::control::damping::{self, Corners};
use crate::control::spool::{SpoolInputs, SpoolJoint, SpoolLaw};
use crate::control::{Actuators, Controller, seed};
use crate::geometry::CylinderGeometry;
use crate::hydraulics::JointCylinder;
use crate::hydraulics::actuator::{
    self, ActuatorState, HydraulicParams, derivatives, holding_state,
};
use crate::model::dynamics::{Parts, energies, evaluate, solve_accelerations};
use crate::model::kinematics::tip;
use crate::model::linalg::cholesky_solve;
use crate::model::statics::equilibrium;
use crate::model::{Model, Workspace};
use nalgebra::DMatrix;

use crate::config::defaults;

/// A planned joint motion sampled in time (rest to rest), with the planned
/// tip and the feed-forward cylinder forces.
#[derive(Debug, Clone)]
pub struct JointTrajectory {
    /// s, strictly increasing.
    pub t: Vec<f64>,
    /// rad, per sample, per joint.
    pub alpha: Vec<Vec<f64>>,
    /// rad/s.
    pub alpha_dot: Vec<Vec<f64>>,
    /// rad/s^2.
    pub alpha_ddot: Vec<Vec<f64>>,
    /// m, planned (static, deflected) tip per sample.
    pub tip: Vec<[f64; 2]>,
    /// N, feed-forward cylinder force per sample and joint (the static
    /// holding force, or the inverse-dynamics force with
    /// `--feedforward dynamic`); N m for joints without a cylinder.
    pub force_ff: Vec<Vec<f64>>,
}

/// Desired joint state at one time.
#[derive(Debug, Clone)]
pub struct Desired {
    /// rad.
    pub alpha: Vec<f64>,
    /// rad/s.
    pub alpha_dot: Vec<f64>,
    /// N (or N m).
    pub force: Vec<f64>,
    /// m.
    pub tip: [f64; 2],
}

impl JointTrajectory {
    /// Motion end time (s).
    pub fn duration(&self) -> f64 {
        *self.t.last().unwrap_or(&0.0)
    }

    /// Where `t` falls: `Ok((a, s))` between samples `a` and `a + 1` at the
    /// fraction `s` in `[0, 1)`, or `Err(k)`, the sample held before the
    /// start (`k = 0`) or after the end (`k = n - 1`).
    fn locate(&self, t: f64) -> Result<(usize, f64), usize> {
        self.located(t, self.t.partition_point(|&x| x <= t))
    }

    /// [`JointTrajectory::locate`] walking from `hint`'s last index (the
    /// first sample after the previous `t`) instead of bisecting: a few
    /// comparisons for times that move forward in small steps (the planned
    /// chamber state's grid), the same answer.
    fn locate_from(&self, t: f64, hint: &std::cell::Cell<usize>) -> Result<(usize, f64), usize> {
        let n = self.t.len();
        let mut k = hint.get().min(n);
        while k < n && self.t[k] <= t {
            k += 1;
        }
        while k > 0 && self.t[k - 1] > t {
            k -= 1;
        }
        hint.set(k);
        self.located(t, k)
    }

    /// `locate`'s answer from `k`, the number of samples at or before `t`.
    fn located(&self, t: f64, k: usize) -> Result<(usize, f64), usize> {
        let n = self.t.len();
        if k == 0 || n == 1 {
            return Err(0);
        }
        if k >= n {
            return Err(n - 1);
        }
        let a = k - 1;
        Ok((a, (t - self.t[a]) / (self.t[k] - self.t[a])))
    }

    /// Cubic Hermite weights at fraction `s` of an interval of `h` s: of
    /// `(p_a, h v_a, p_b, h v_b)` for the position and of `(p_a, v_a, p_b,
    /// v_b)` for the rate.
    fn hermite(s: f64, h: f64) -> ([f64; 4], [f64; 4]) {
        (
            [
                2.0 * s * s * s - 3.0 * s * s + 1.0,
                s * s * s - 2.0 * s * s + s,
                -2.0 * s * s * s + 3.0 * s * s,
                s * s * s - s * s,
            ],
            [
                (6.0 * s * s - 6.0 * s) / h,
                3.0 * s * s - 4.0 * s + 1.0,
                (-6.0 * s * s + 6.0 * s) / h,
                3.0 * s * s - 2.0 * s,
            ],
        )
    }

    /// Joint `i`'s planned angle (rad) and rate (rad/s) at time `t` (s), the
    /// same cubic Hermite interpolation as [`JointTrajectory::eval`], at rest
    /// outside the plan's span.
    pub fn joint_at(&self, t: f64, i: usize) -> (f64, f64) {
        self.joint_located(self.locate(t), i)
    }

    /// [`JointTrajectory::joint_at`] with the search walking from `hint`
    /// ([`JointTrajectory::locate_from`]).
    fn joint_at_from(&self, t: f64, i: usize, hint: &std::cell::Cell<usize>) -> (f64, f64) {
        self.joint_located(self.locate_from(t, hint), i)
    }

    fn joint_located(&self, at: Result<(usize, f64), usize>, i: usize) -> (f64, f64) {
        let (a, s) = match at {
            Ok(x) => x,
            Err(k) => return (self.alpha[k][i], 0.0),
        };
        let h = self.t[a + 1] - self.t[a];
        let (w, d) = Self::hermite(s, h);
        let (pa, pb) = (self.alpha[a][i], self.alpha[a + 1][i]);
        let (va, vb) = (self.alpha_dot[a][i], self.alpha_dot[a + 1][i]);
        (
            w[0] * pa + w[1] * h * va + w[2] * pb + w[3] * h * vb,
            d[0] * pa + d[1] * va + d[2] * pb + d[3] * vb,
        )
    }

    /// Joint `i`'s planned force (N, or N m) at time `t` (s), linear between
    /// samples as in [`JointTrajectory::eval`], held outside the span.
    pub fn force_at(&self, t: f64, i: usize) -> f64 {
        self.force_located(self.locate(t), i)
    }

    /// [`JointTrajectory::force_at`] with the search walking from `hint`.
    fn force_at_from(&self, t: f64, i: usize, hint: &std::cell::Cell<usize>) -> f64 {
        self.force_located(self.locate_from(t, hint), i)
    }

    fn force_located(&self, at: Result<(usize, f64), usize>, i: usize) -> f64 {
        match at {
            Ok((a, s)) => (1.0 - s) * self.force_ff[a][i] + s * self.force_ff[a + 1][i],
            Err(k) => self.force_ff[k][i],
        }
    }

    /// Desired state at `t` (held at the last sample after the end): cubic
    /// Hermite in `alpha` with the sampled `alpha'`, linear in the rest.
    pub fn eval(&self, t: f64, out: &mut Desired) {
        let (a, s) = match self.locate(t) {
            Ok(x) => x,
            Err(k) => {
                out.alpha.copy_from_slice(&self.alpha[k]);
                out.alpha_dot.iter_mut().for_each(|v| *v = 0.0);
                out.force.copy_from_slice(&self.force_ff[k]);
                out.tip = self.tip[k];
                return;
            }
        };
        let b = a + 1;
        let h = self.t[b] - self.t[a];
        let (w, d) = Self::hermite(s, h);
        for i in 0..out.alpha.len() {
            let (pa, pb) = (self.alpha[a][i], self.alpha[b][i]);
            let (va, vb) = (self.alpha_dot[a][i], self.alpha_dot[b][i]);
            out.alpha[i] = w[0] * pa + w[1] * h * va + w[2] * pb + w[3] * h * vb;
            out.alpha_dot[i] = d[0] * pa + d[1] * va + d[2] * pb + d[3] * vb;
            out.force[i] = (1.0 - s) * self.force_ff[a][i] + s * self.force_ff[b][i];
        }
        out.tip = [
            (1.0 - s) * self.tip[a][0] + s * self.tip[b][0],
            (1.0 - s) * self.tip[a][1] + s * self.tip[b][1],
        ];
    }

    /// A plan that holds `alpha` still for `duration` (tests, `simulate`),
    /// its forces those of the cylinders of `act`.
    pub fn hold(
        model: &Model,
        act: &Actuators,
        alpha: &[f64],
        duration: f64,
    ) -> crate::Result<Self> {
        let mut ws = Workspace::new(model);
        let st = equilibrium(model, &mut ws, alpha)?;
        let drives = drives(model, act, ActuatorKind::Seed);
        let f: Vec<f64> = drives
            .iter()
            .enumerate()
            .map(|(i, d)| d.force_for_torque(st.torques[i], alpha[i]))
            .collect();
        let tp = tip(model, &st.z);
        let z = vec![0.0; alpha.len()];
        Ok(Self {
            t: vec![0.0, duration],
            alpha: vec![alpha.to_vec(), alpha.to_vec()],
            alpha_dot: vec![z.clone(), z.clone()],
            alpha_ddot: vec![z.clone(), z],
            tip: vec![tp, tp],
            force_ff: vec![f.clone(), f],
        })
    }
}

/// How one joint is driven.
#[derive(Debug, Clone)]
pub enum Drive {
    /// Full hydraulics (state `[p_A, p_B, u]` at `state_offset`).
    Hydraulic {
        /// Cylinder pin geometry.
        geo: CylinderGeometry,
        /// Cylinder and valve parameters.
        params: HydraulicParams,
        /// Index of `p_A` in the simulation state.
        state_offset: usize,
        /// Constants of the joint's spool law (gain-schedule arm, available
        /// force).
        law: SpoolJoint,
    },
    /// Seed force element.
    Seed {
        /// Cylinder pin geometry.
        geo: CylinderGeometry,
        /// N s/m, viscous term `c`.
        c: f64,
        /// kg, moving mass `m_v`.
        m_v: f64,
        /// The cylinder's hydraulics (its oil-column stiffness `k_oil`,
        /// model.md 5c).
        params: HydraulicParams,
        /// Whether the seed law carries the paper's cylinder spring
        /// `-k_oil(y_d) (y - y_d)` ([`SimSettings::seed_spring`]; [`drives`]
        /// leaves it off, [`CoupledSystem::new`] sets it).
        spring: bool,
    },
    /// No cylinder: PD torque.
    Torque,
}

impl Drive {
    /// Cylinder force (N) that gives joint torque `tau` at `alpha`
    /// (`F = tau / r`); the torque itself for a cylinder-less joint.
    pub fn force_for_torque(&self, tau: f64, alpha: f64) -> f64 {
        match self {
            Drive::Hydraulic { geo, .. } | Drive::Seed { geo, .. } => tau / geo.moment_arm(alpha),
            Drive::Torque => tau,
        }
    }

    /// Cylinder geometry, if any.
    pub fn geometry(&self) -> Option<&CylinderGeometry> {
        match self {
            Drive::Hydraulic { geo, .. } | Drive::Seed { geo, .. } => Some(geo),
            Drive::Torque => None,
        }
    }
}

/// Drives of every joint of `model` by the actuators `act` for an actuator
/// kind; hydraulic state offsets start at `2 ndof`; the seed law's cylinder
/// spring off.
pub fn drives(model: &Model, act: &Actuators, kind: ActuatorKind) -> Vec<Drive> {
    let mut off = 2 * model.ndof;
    let mut out = Vec::with_capacity(model.n);
    for (i, cyl) in act.cylinders.iter().enumerate() {
        let d = match *cyl {
            None => Drive::Torque,
            Some(jc) => {
                let JointCylinder {
                    geometry: geo,
                    params,
                } = jc;
                match kind {
                    ActuatorKind::Hydraulic => {
                        let d = Drive::Hydraulic {
                            geo,
                            params,
                            state_offset: off,
                            law: SpoolJoint::new(act.joint_ranges[i], &jc),
                        };
                        off += 3;
                        d
                    }
                    ActuatorKind::Seed => Drive::Seed {
                        geo,
                        c: params.c_v,
                        m_v: params.moving_mass,
                        params,
                        spring: false,
                    },
                }
            }
        };
        out.push(d);
    }
    out
}

/// Simulation settings (documented defaults; `validate`).
#[derive(Debug, Clone)]
pub struct SimSettings {
    /// Actuator model (default hydraulic).
    pub actuator: ActuatorKind,
    /// Feed-forward (default dynamic).
    pub feedforward: Feedforward,
    /// s, output step (default [`defaults::DT_OUTPUT`]).
    pub dt_output: f64,
    /// s, settle window after the motion (default [`defaults::SETTLE`]).
    pub settle: f64,
    /// Integrator settings (ROS34PW2 with dense output,
    /// [`super::rosenbrock::RosenbrockW::with_dense`]; defaults
    /// [`IntegratorSettings::coupled`]).
    pub integrator: IntegratorSettings,
    /// Load-pressure feedback gain `K_F` of the hydraulic controller
    /// (spool per unit of available force; default [`defaults::PRESSURE_FEEDBACK`]).
    pub pressure_feedback: f64,
    /// Ratio `N` of the least first frequency to the washout corner of the
    /// load-pressure feedback (`w_wo = w_1 / N`, [`crate::control::spool`];
    /// default [`defaults::PRESSURE_FEEDBACK_WASHOUT`], 0 = the static law:
    /// no filter states).
    pub pressure_feedback_washout: f64,
    /// Share `beta` of the position gain the load-pressure feedback may take
    /// back at a held pose of adverse holding stiffness
    /// ([`crate::control::spool::scheduled_pressure_feedback`]; default
    /// [`defaults::PRESSURE_FEEDBACK_SCHEDULE`], 0 = off: `K_F` everywhere).
    pub pressure_feedback_schedule: f64,
    /// Gain `g` of the active damping term (dimensionless,
    /// [`crate::control::damping`]; default [`defaults::ACTIVE_DAMPING`], 0 =
    /// off: no filter states).
    pub active_damping: f64,
    /// Feed the oil columns' compression under the planned force's change
    /// forward (`[simulation] compression_feedforward`, default
    /// [`defaults::COMPRESSION_FEEDFORWARD`]; [`crate::control::spool`]).
    pub compression_feedforward: bool,
    /// Initial deflection (default: static equilibrium).
    pub start: crate::config::StartDeflection,
    /// Seed actuator only: add the paper's cylinder spring (`[simulation]
    /// seed_spring`, model.md 7; default false).
    pub seed_spring: bool,
    /// s, wall-time limit of the run (default [`super::default_max_wall`]:
    /// `--max-wall`, else 3600 s); exceeding it is a numerical failure
    /// (exit 4) saying how far the run got.
    pub max_wall_s: f64,
    /// Recorded spool commands that replace the controller's (open loop,
    /// `simulate --replay`); `None` (default) runs the controller.
    pub spool: Option<std::sync::Arc<SpoolRecord>>,
}

/// Recorded spool commands `u_i(t)` (dimensionless, `[-1, 1]`) of a measured
/// run, driving the valves open loop: linear between samples, held before
/// the first and after the last; the valve lag `T_v` (model.md 6) acts on
/// them as on the controller's command.
#[derive(Debug, Clone, PartialEq)]
pub struct SpoolRecord {
    /// s, strictly increasing, on the simulation's clock (first sample 0).
    pub t: Vec<f64>,
    /// Command per sample, per joint (joints without a cylinder ignored).
    pub u: Vec<Vec<f64>>,
}

impl SpoolRecord {
    /// Joint `i`'s command at time `t` (s), saturated to `[-1, 1]`.
    pub fn at(&self, t: f64, i: usize) -> f64 {
        let k = self.t.partition_point(|&x| x <= t);
        let v = if k == 0 {
            self.u[0][i]
        } else if k >= self.t.len() {
            self.u[self.t.len() - 1][i]
        } else {
            let s = (t - self.t[k - 1]) / (self.t[k] - self.t[k - 1]);
            (1.0 - s) * self.u[k - 1][i] + s * self.u[k][i]
        };
        actuator::sat_spool(v)
    }
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            actuator: ActuatorKind::Hydraulic,
            feedforward: Feedforward::Dynamic,
            dt_output: defaults::DT_OUTPUT,
            settle: defaults::SETTLE,
            integrator: IntegratorSettings::coupled(),
            pressure_feedback: defaults::PRESSURE_FEEDBACK,
            pressure_feedback_washout: defaults::PRESSURE_FEEDBACK_WASHOUT,
            pressure_feedback_schedule: defaults::PRESSURE_FEEDBACK_SCHEDULE,
            active_damping: defaults::ACTIVE_DAMPING,
            compression_feedforward: defaults::COMPRESSION_FEEDFORWARD,
            start: crate::config::StartDeflection::Static,
            seed_spring: false,
            max_wall_s: super::default_max_wall(),
            spool: None,
        }
    }
}

impl SimSettings {
    /// The boom file's `[simulation]` table: actuator, feed-forward, output
    /// step, settle window, integrator `rtol` (with `atol = rtol / 100` on
    /// the scaled state), the load-pressure feedback gain, the start and the
    /// seed spring.
    pub fn from_spec(spec: &crate::config::BoomSpec) -> Self {
        let sim = &spec.simulation;
        Self {
            actuator: sim.actuator,
            feedforward: sim.feedforward,
            dt_output: sim.dt_output,
            settle: sim.settle,
            pressure_feedback: sim.pressure_feedback,
            pressure_feedback_washout: sim.pressure_feedback_washout,
            pressure_feedback_schedule: sim.pressure_feedback_schedule,
            active_damping: sim.active_damping,
            compression_feedforward: sim.compression_feedforward,
            start: sim.start,
            seed_spring: sim.seed_spring,
            max_wall_s: super::default_max_wall(),
            spool: None,
            integrator: IntegratorSettings {
                rtol: sim.rtol,
                atol: sim.rtol * 1e-2,
                ..IntegratorSettings::coupled()
            },
        }
    }

    /// Check the settings.
    pub fn validate(&self) -> crate::Result<()> {
        if !(self.dt_output > 0.0 && self.dt_output.is_finite()) {
            return Err(crate::Error::Usage(format!(
                "dt_output must be > 0 (got {})",
                self.dt_output
            )));
        }
        if !(self.settle >= 0.0 && self.settle.is_finite()) {
            return Err(crate::Error::Usage(format!(
                "settle must be >= 0 (got {})",
                self.settle
            )));
        }
        if !(self.active_damping >= 0.0 && self.active_damping.is_finite()) {
            return Err(crate::Error::Usage(format!(
                "active_damping must be finite and >= 0 (got {})",
                self.active_damping
            )));
        }
        if !(self.pressure_feedback_washout >= 0.0 && self.pressure_feedback_washout.is_finite()) {
            return Err(crate::Error::Usage(format!(
                "pressure_feedback_washout must be finite and >= 0 (got {})",
                self.pressure_feedback_washout
            )));
        }
        if !(self.pressure_feedback_schedule >= 0.0 && self.pressure_feedback_schedule < 1.0) {
            return Err(crate::Error::Usage(format!(
                "pressure_feedback_schedule must be in [0, 1) (got {})",
                self.pressure_feedback_schedule
            )));
        }
        if self.max_wall_s.is_nan() || self.max_wall_s <= 0.0 {
            return Err(crate::Error::Usage(format!(
                "--max-wall must be > 0 s (got {})",
                self.max_wall_s
            )));
        }
        self.integrator.validate()
    }
}

/// One output sample of the coupled simulation.
#[derive(Debug, Clone)]
pub struct SimSample {
    /// s.
    pub t: f64,
    /// m, simulated tip.
    pub tip: [f64; 2],
    /// m, planned tip.
    pub plan_tip: [f64; 2],
    /// Full state `(z, z', hydraulic states)`.
    pub y: Vec<f64>,
    /// m, per joint (NaN without cylinder).
    pub stroke: Vec<f64>,
    /// N, cylinder force per joint (N m for a cylinder-less joint).
    pub force: Vec<f64>,
    /// Pa, chamber pressures per joint (NaN where not hydraulic).
    pub p_a: Vec<f64>,
    /// Pa.
    pub p_b: Vec<f64>,
    /// Spool position per joint (NaN where not hydraulic).
    pub u: Vec<f64>,
    /// Spool command per joint, the valve's input (NaN where not hydraulic).
    pub u_cmd: Vec<f64>,
    /// J, mechanical energy `T + U_e + U_g`.
    pub energy: f64,
}

/// Result of a coupled simulation.
#[derive(Debug, Clone)]
pub struct SimResult {
    /// Output samples at `dt_output`.
    pub samples: Vec<SimSample>,
    /// Accepted integrator steps.
    pub steps: u32,
    /// Right-hand-side evaluations.
    pub evaluations: u32,
    /// LU factorisations of the integrator's iteration matrix.
    pub factorisations: u32,
    /// Jacobian evaluations (finite differences: one right-hand side per
    /// state component each, counted in `evaluations`).
    pub jacobians: u32,
    /// Rejected integrator steps.
    pub rejected: u32,
    /// s, end of the motion (settle window starts here).
    pub motion_end: f64,
    /// s, wall time of the integration.
    pub wall_time_s: f64,
}

/// Each joint's planned chamber state ([`crate::control::chamber`]) along
/// `plan`, the planned force's rate averaged over `window` s as the
/// compression feed-forward's (`None` for a joint without a hydraulic
/// cylinder). Each joint's table is a function of its own plan columns
/// only: every hydraulic joint but the first is computed on a thread of its
/// own (the same tables; the first error in joint order is the one
/// returned).
fn planned_chambers(
    model: &Model,
    plan: &JointTrajectory,
    drives: &[Drive],
    window: f64,
) -> crate::Result<Vec<Option<MeteredSpool>>> {
    let end = plan.duration() + 1.0;
    let one = |i: usize| -> crate::Result<Option<MeteredSpool>> {
        match &drives[i] {
            Drive::Hydraulic { geo, params, .. } => {
                // the table's times only move forward: the sample searches
                // walk on from where the last one ended
                let hints: [std::cell::Cell<usize>; 4] = Default::default();
                metered_spool(
                    params,
                    end,
                    |t| {
                        let (a, ad) = plan.joint_at_from(t, i, &hints[0]);
                        let (y, r) = geo.length_and_arm(a);
                        (y, r * ad)
                    },
                    |t| plan.force_at_from(t, i, &hints[1]),
                    |t| {
                        (plan.force_at_from(t + 0.5 * window, i, &hints[2])
                            - plan.force_at_from(t - 0.5 * window, i, &hints[3]))
                            / window
                    },
                )
            }
            .map(Some)
            .map_err(|e| {
                crate::Error::Infeasible(format!("{} at the first pose: {e}", model.link_name(i)))
            }),
            _ => Ok(None),
        }
    };
    let hydraulic: Vec<usize> = (0..drives.len())
        .filter(|&i| matches!(drives[i], Drive::Hydraulic { .. }))
        .collect();
    let mut tables: Vec<Option<crate::Result<Option<MeteredSpool>>>> =
        (0..drives.len()).map(|_| None).collect();
    std::thread::scope(|sc| {
        let one = &one;
        let later: Vec<_> = hydraulic
            .iter()
            .skip(1)
            .map(|&i| (i, sc.spawn(move || one(i))))
            .collect();
        if let Some(&i) = hydraulic.first() {
            tables[i] = Some(one(i));
        }
        for (i, h) in later {
            // a panic there is one here (the same function)
            tables[i] = Some(h.join().unwrap_or_else(|_| one(i)));
        }
    });
    tables.into_iter().map(|t| t.unwrap_or(Ok(None))).collect()
}

/// Per plan sample, per joint, the load-pressure feedback gain `K_F,eff`
/// scheduled on the held pose's holding-force stroke stiffness
/// ([`crate::control::spool::scheduled_pressure_feedback`] with `beta`):
/// at every sample the statics ([`crate::model::statics`], the static
/// deflection warm-started along the plan) give the holding torques `tau_s`
/// and `dtau_s,i/dalpha_i`, hence `k_F,i`
/// ([`crate::control::spool::holding_stroke_stiffness`]); `K_F` for joints
/// without a hydraulic cylinder.
fn scheduled_feedback(
    model: &Model,
    plan: &JointTrajectory,
    drives: &[Drive],
    ctrl: &Controller,
    k_feedback: f64,
    beta: f64,
) -> crate::Result<Vec<Vec<f64>>> {
    let stiffness = holding_stiffnesses(model, &plan.alpha, drives)?;
    Ok(stiffness
        .iter()
        .map(|k_f| {
            drives
                .iter()
                .enumerate()
                .map(|(i, d)| match d {
                    Drive::Hydraulic { law, .. } => {
                        let kp = ctrl.gains.get(i).map_or(0.0, |g| g.kp);
                        crate::control::spool::scheduled_pressure_feedback(
                            k_feedback, beta, kp, law.r_ref, law.f_ext, k_f[i],
                        )
                    }
                    _ => k_feedback,
                })
                .collect()
        })
        .collect())
}

/// N/m, per pose of `poses` (rad, per joint), per joint, the holding force's
/// stroke stiffness `k_F,i = dF_hold,i/dy_i`
/// ([`crate::control::spool::holding_stroke_stiffness`]) from the statics'
/// holding torques and their sensitivity `dtau_s,i/dalpha_i` (the other
/// joints held, the static deflection following; warm-started from pose to
/// pose); NaN for joints without a hydraulic cylinder.
fn holding_stiffnesses(
    model: &Model,
    poses: &[Vec<f64>],
    drives: &[Drive],
) -> crate::Result<Vec<Vec<f64>>> {
    let red = &model.reduced;
    let n = model.n;
    let mut sc = red.scratch();
    let mut ev = red.eval_buffers();
    let mut z = vec![0.0; model.ndof];
    poses
        .iter()
        .enumerate()
        .map(|(k, alpha)| {
            // the statics of `Reduced::evaluate` without its kinematics
            for (l, &a) in red.links.iter().zip(alpha) {
                z[l.off] = a;
            }
            if red.nq > 0 {
                red.statics(&mut z, &mut sc).map_err(|e| {
                    crate::Error::Numerical(format!(
                        "pressure feedback schedule: statics at plan sample {k}: {e}"
                    ))
                })?;
                red.sensitivity(&mut sc, &mut ev);
                red.holding(&sc, &mut ev, true);
            } else {
                red.grad_hess(&z, &mut sc, true);
                red.holding(&sc, &mut ev, false);
            }
            Ok(drives
                .iter()
                .enumerate()
                .map(|(i, d)| match d {
                    Drive::Hydraulic { geo, .. } => {
                        crate::control::spool::holding_stroke_stiffness(
                            ev.tau[i],
                            ev.jtau[i * n + i],
                            geo.moment_arm(alpha[i]),
                            geo.moment_arm_derivative(alpha[i]),
                        )
                    }
                    _ => f64::NAN,
                })
                .collect())
        })
        .collect()
}

/// Joint `i`'s entry of the per-sample table `v` at the plan interval `at`
/// ([`JointTrajectory::locate`]), linear between samples, held outside.
#[inline]
fn sampled_at(v: &[Vec<f64>], at: Result<(usize, f64), usize>, i: usize) -> f64 {
    match at {
        Ok((a, s)) => (1.0 - s) * v[a][i] + s * v[a + 1][i],
        Err(k) => v[k][i],
    }
}

/// The right-hand side of the coupled system, reusable (no allocation in
/// [`CoupledSystem::rhs`]).
#[derive(Clone)]
pub struct CoupledSystem<'a> {
    model: &'a Model,
    plan: &'a JointTrajectory,
    drives: Vec<Drive>,
    ctrl: Controller,
    spool_law: SpoolLaw,
    start: crate::config::StartDeflection,
    ws: Workspace,
    des: Desired,
    tau: Vec<f64>,
    /// Recorded commands replacing the controller's, if any.
    spool: Option<std::sync::Arc<SpoolRecord>>,
    /// Last spool command per joint (NaN where not hydraulic).
    u_cmd: Vec<f64>,
    /// The active damping term, when on.
    damping: Option<ActiveDamping>,
    /// The pressure feedback's washout, when on.
    washout: Option<Washout>,
    /// Per plan sample, per joint, the load-pressure feedback gain scheduled
    /// on the held pose's stroke stiffness ([`scheduled_feedback`]), linear
    /// between samples as the planned force; `None` with the schedule off
    /// (`K_F` everywhere).
    feedback_gain: Option<Vec<Vec<f64>>>,
    /// s, window of the compression feed-forward's force-rate average (0:
    /// no compression feed-forward), [`crate::control::spool`].
    compression_window: f64,
    /// Per joint, the `dynamic` feed-forward's planned chamber state
    /// ([`crate::control::chamber`]; `None` for a joint without a cylinder,
    /// with the `static` feed-forward or without the compression
    /// feed-forward).
    metered: Vec<Option<MeteredSpool>>,
    /// Per joint, the index of its counterbalance valve's lagged pilot
    /// pressures `p_fA, p_fB` (Pa, `p_fB` follows; after the damping and
    /// washout filters' states) with pilot damping on its valve, `usize::MAX`
    /// without ([`actuator::pilot_rates`]).
    pilot: Vec<usize>,
    /// State length.
    pub dim: usize,
}

impl<'a> CoupledSystem<'a> {
    /// Build for a model driven by the actuators `act`, a plan and settings.
    pub fn new(
        model: &'a Model,
        act: &Actuators,
        plan: &'a JointTrajectory,
        s: &SimSettings,
    ) -> crate::Result<Self> {
        let mut drives = drives(model, act, s.actuator);
        for d in &mut drives {
            if let Drive::Seed { spring, .. } = d {
                *spring = s.seed_spring;
            }
        }
        let geometry: Vec<_> = drives.iter().map(|d| d.geometry().copied()).collect();
        let picks = seed::pose_indices(plan.alpha.len());
        let poses: Vec<&[f64]> = picks.iter().map(|&k| plan.alpha[k].as_slice()).collect();
        // the least first frequency along the plan, found once for the
        // derived gains, the compression window and the washout corner
        let w1_found = std::cell::Cell::new(None);
        let least_w1 = || -> crate::Result<f64> {
            if let Some(w1) = w1_found.get() {
                return Ok(w1);
            }
            let w1 = crate::control::gains::least_first_frequency(model, &act.cylinders, &poses)?;
            w1_found.set(Some(w1));
            Ok(w1)
        };
        let ctrl = Controller::for_run(model, act, s.actuator, &poses, &geometry, least_w1)?;
        if s.actuator == ActuatorKind::Seed {
            // the linearised closed loop must be stable along the whole plan
            // (control::seed::closed_loop_stiffness)
            let springs: Vec<Option<HydraulicParams>> = drives
                .iter()
                .map(|d| match d {
                    Drive::Seed { params, spring, .. } => spring.then_some(*params),
                    _ => None,
                })
                .collect();
            if let Some(u) =
                seed::check_closed_loop(model, &poses, &geometry, &springs, &ctrl.gains)?
            {
                let k = picks[u.pose];
                return Err(crate::Error::Infeasible(format!(
                    "seed actuator: the closed loop is unstable at plan sample {k} (t = {:.3} s): \
                     the linearised stiffness H + diag(|r| k_p) has the eigenvalue {:.4e} N m/rad, \
                     mostly at the joint of {}; raise its kp (N/rad) in [links.control]",
                    plan.t[k],
                    u.least,
                    model.link_name(u.joint)
                )));
            }
        }
        let n_h = drives
            .iter()
            .filter(|d| matches!(d, Drive::Hydraulic { .. }))
            .count();
        let n = model.n;
        let damping = if s.active_damping > 0.0 && n_h > 0 {
            Some(ActiveDamping::new(
                model,
                &act.cylinders,
                plan,
                &drives,
                s.active_damping,
                2 * model.ndof + 3 * n_h,
            )?)
        } else {
            None
        };
        let filters = if damping.is_some() { 2 * n_h } else { 0 };
        let mut next = 2 * model.ndof + 3 * n_h + filters;
        // the least first frequency along the plan, for the compression
        // window and the washout corner
        let wants_w1 = n_h > 0
            && ((s.compression_feedforward && s.spool.is_none())
                || (s.pressure_feedback > 0.0 && s.pressure_feedback_washout > 0.0));
        let w1 = if wants_w1 { least_w1()? } else { f64::NAN };
        let washout = match crate::control::spool::washout_corner(w1, s.pressure_feedback_washout) {
            Some(corner) if n_h > 0 && s.pressure_feedback > 0.0 => Some(Washout {
                corner,
                offset: drives
                    .iter()
                    .map(|d| match d {
                        Drive::Hydraulic { .. } => {
                            next += 1;
                            next - 1
                        }
                        _ => usize::MAX,
                    })
                    .collect(),
            }),
            _ => None,
        };
        let pilot: Vec<usize> = drives
            .iter()
            .map(|d| match d {
                Drive::Hydraulic { params, .. } if actuator::has_pilot_lag(params) => {
                    next += 2;
                    next - 2
                }
                _ => usize::MAX,
            })
            .collect();
        let compression_window = if s.compression_feedforward && n_h > 0 && s.spool.is_none() {
            crate::control::spool::COMPRESSION_WINDOW * std::f64::consts::TAU / w1
        } else {
            0.0
        };
        let metered = if compression_window > 0.0 && s.feedforward == Feedforward::Dynamic {
            planned_chambers(model, plan, &drives, compression_window)?
        } else {
            vec![None; n]
        };
        let feedback_gain = if s.pressure_feedback > 0.0 && s.pressure_feedback_schedule > 0.0 {
            Some(scheduled_feedback(
                model,
                plan,
                &drives,
                &ctrl,
                s.pressure_feedback,
                s.pressure_feedback_schedule,
            )?)
        } else {
            None
        };
        Ok(Self {
            model,
            plan,
            drives,
            ctrl,
            spool_law: SpoolLaw {
                feedforward: s.feedforward,
                pressure_feedback: s.pressure_feedback,
            },
            start: s.start,
            ws: Workspace::new(model),
            des: Desired {
                alpha: vec![0.0; n],
                alpha_dot: vec![0.0; n],
                force: vec![0.0; n],
                tip: [0.0; 2],
            },
            tau: vec![0.0; n],
            spool: s.spool.clone(),
            u_cmd: vec![f64::NAN; n],
            damping,
            washout,
            feedback_gain,
            compression_window,
            metered,
            pilot,
            dim: next,
        })
    }

    /// The state indices of hydraulic joint `i` whose cylinder state starts
    /// at `state_offset`, by kind: `p_A, p_B, u`, its damping filter's `w,
    /// v` (with the active damping on), its washout state `p_w` (with the
    /// washout on), its valve's lagged pilot pressures
    /// `p_fA, p_fB` (with pilot damping); `usize::MAX` for a kind the joint
    /// does not have.
    fn joint_states(&self, i: usize, state_offset: usize) -> [usize; STATE_KINDS] {
        let o = state_offset;
        let none = usize::MAX;
        let (w, v) = match &self.damping {
            Some(d) => (d.offset[i], d.offset[i] + 1),
            None => (none, none),
        };
        let (fa, fb) = match self.pilot[i] {
            usize::MAX => (none, none),
            k => (k, k + 1),
        };
        let p_w = self.washout.as_ref().map_or(none, |wo| wo.offset[i]);
        [o, o + 1, o + 2, w, v, p_w, fa, fb]
    }

    /// Error scales of the state (the absolute tolerance is `atol *
    /// scale`): joint angles 1 rad, modal coordinates 100 m, velocities 100
    /// (rad/s, m/s), pressures 1e9 Pa, spool 100. With the default atol 1e-7
    /// that is 0.1 urad, 10 um, 10 um/s, 1 mbar: tight where the tip position
    /// is made, loose enough that lightly damped high modes and oil columns
    /// ringing at micro amplitudes do not set the step. The damping and
    /// washout filters' states (Pa, after the hydraulic ones) are pressures.
    pub fn error_scales(&self) -> Vec<f64> {
        let nd = self.model.ndof;
        let hyd_end = 2 * nd
            + 3 * self
                .drives
                .iter()
                .filter(|d| matches!(d, Drive::Hydraulic { .. }))
                .count();
        (0..self.dim)
            .map(|k| {
                if k >= hyd_end {
                    1e9
                } else if k < nd {
                    if self.model.is_joint(k) { 1.0 } else { 100.0 }
                } else if k < 2 * nd || (k - 2 * nd) % 3 == 2 {
                    100.0
                } else {
                    1e9
                }
            })
            .collect()
    }

    /// Drives of the joints.
    pub fn drives(&self) -> &[Drive] {
        &self.drives
    }

    /// Initial state: static equilibrium at the first planned pose, at rest,
    /// with the pressures that hold it (spool centred).
    pub fn initial_state(&mut self) -> crate::Result<Vec<f64>> {
        let model = self.model;
        let alpha0 = &self.plan.alpha[0];
        let mut st = equilibrium(model, &mut self.ws, alpha0)?;
        if self.start == crate::config::StartDeflection::Straight {
            // straight links at rest; the pressures hold the joint torques of
            // the straight boom
            st.z = model.pack(alpha0, &[]);
            let mut g = vec![0.0; model.ndof];
            crate::model::dynamics::potential_gradient(model, &mut self.ws, &st.z, &mut g);
            st.torques = model.links.iter().map(|l| g[l.offset]).collect();
        }
        let mut y = vec![0.0; self.dim];
        y[..model.ndof].copy_from_slice(&st.z);
        for (i, d) in self.drives.iter().enumerate() {
            if let Drive::Hydraulic {
                geo,
                params,
                state_offset,
                ..
            } = d
            {
                let f = st.torques[i] / geo.moment_arm(alpha0[i]);
                let hs = holding_state(params, f, geo.length(alpha0[i])).map_err(|e| {
                    crate::Error::Infeasible(format!(
                        "{} at the first pose: {e}",
                        model.link_name(i)
                    ))
                })?;
                y[*state_offset..*state_offset + 3].copy_from_slice(&hs);
                if let Some(o) = self.pilot.get(i).copied().filter(|&o| o != usize::MAX) {
                    // at rest the pilot lines have settled
                    y[o..o + 2].copy_from_slice(&hs[..2]);
                }
                if let Some(dm) = &self.damping {
                    let o = dm.offset[i];
                    let p_l = (actuator::pressure_force(params, &hs) - f) / params.area_a;
                    y[o..o + 2].copy_from_slice(&damping::rest_state(p_l));
                }
                if let Some(wo) = &self.washout {
                    // at rest the low-pass has settled on the deviation
                    y[wo.offset[i]] = (actuator::pressure_force(params, &hs) - f) / params.area_a;
                }
            }
        }
        Ok(y)
    }

    /// Joint forces and torques at state `y` and time `t` into `self.tau`
    /// (and actuator state rates into `dy` for hydraulic joints); returns the
    /// per-joint cylinder force through `force_out` if given.
    fn actuate(
        &mut self,
        t: f64,
        y: &[f64],
        dy: Option<&mut [f64]>,
        mut force_out: Option<&mut [f64]>,
    ) {
        let model = self.model;
        let nd = model.ndof;
        self.plan.eval(t, &mut self.des);
        let mut dy = dy;
        // the plan's interval at the feed-forward's times, searched once for
        // the joints that share them (equal valve lags)
        let plan = self.plan;
        let mut memo = [(f64::NAN, Err(0)); 3];
        // the scheduled feedback gain's interval (the planned force's)
        let at_t = self.feedback_gain.as_ref().map(|_| plan.locate(t));
        let mut located = |slot: usize, t: f64| {
            let (tm, at) = &mut memo[slot];
            if *tm != t {
                *tm = t;
                *at = plan.locate(t);
            }
            *at
        };
        for (i, d) in self.drives.iter().enumerate() {
            let k = model.links[i].offset;
            let (a, ad) = (y[k], y[nd + k]);
            let e = a - self.des.alpha[i];
            let ed = ad - self.des.alpha_dot[i];
            let (f, tau) = match d {
                Drive::Hydraulic {
                    geo,
                    params,
                    state_offset,
                    law,
                } => {
                    let (yl, r) = geo.length_and_arm(a);
                    let ydot = r * ad;
                    let st: ActuatorState =
                        [y[*state_offset], y[state_offset + 1], y[state_offset + 2]];
                    let (y_des, rd) = geo.length_and_arm(self.des.alpha[i]);
                    // the feed-forward's time: one spool lag ahead with the
                    // lead, and the planned stroke there
                    let (t_ff, y_ff, lead_stroke_rate) = if self.spool_law.needs_lead() {
                        let t_ff = t + params.t_v;
                        let (al, adl) = plan.joint_located(located(0, t_ff), i);
                        let (y_l, r_l) = geo.length_and_arm(al);
                        (t_ff, y_l, r_l * adl)
                    } else {
                        (t, y_des, 0.0)
                    };
                    let f_p = actuator::pressure_force(params, &st);
                    let f_plan = self.des.force[i]
                        + actuator::friction_force(params, rd * self.des.alpha_dot[i]);
                    let pressure_trend = match &self.washout {
                        Some(wo) => {
                            let o = wo.offset[i];
                            if let Some(dy) = dy.as_deref_mut() {
                                dy[o] = crate::control::spool::washout_rate(
                                    y[o],
                                    (f_p - f_plan) / params.area_a,
                                    wo.corner,
                                );
                            }
                            params.area_a * y[o]
                        }
                        None => 0.0,
                    };
                    let u_ad = match &self.damping {
                        Some(dm) => {
                            let o = dm.offset[i];
                            let x = [y[o], y[o + 1]];
                            let corners = dm.corners.at(t);
                            let rates =
                                damping::filter_rates(&x, (f_p - f_plan) / params.area_a, corners);
                            if let Some(dy) = dy.as_deref_mut() {
                                dy[o..o + 2].copy_from_slice(&rates);
                            }
                            let v = damping::signal(&x, &rates, corners);
                            damping::spool(dm.gain, r, law.r_ref, params.area_a, v, law.f_ext)
                        }
                        None => 0.0,
                    };
                    // the oil column's compression under the planned force's
                    // change, its rate averaged over the window
                    let w = self.compression_window;
                    let compression_rate = if w > 0.0 {
                        let df = plan.force_located(located(1, t_ff + 0.5 * w), i)
                            - plan.force_located(located(2, t_ff - 0.5 * w), i);
                        df / w / actuator::oil_stiffness(params, y_ff)
                    } else {
                        0.0
                    };
                    let inputs = SpoolInputs {
                        e,
                        edot: ed,
                        r,
                        pressure_force: f_p,
                        planned_force: self.des.force[i],
                        planned_stroke_rate: rd * self.des.alpha_dot[i],
                        lead_stroke_rate,
                        damping: u_ad,
                        pressure_trend,
                        compression_rate,
                        metered: self.metered[i].as_ref().map(|m| m.at(t_ff)),
                    };
                    let k_feedback = match (&self.feedback_gain, at_t) {
                        (Some(g), Some(at)) => sampled_at(g, at, i),
                        _ => self.spool_law.pressure_feedback,
                    };
                    let u_cmd = self
                        .spool_law
                        .command_with_feedback(&self.ctrl, i, params, law, &inputs, k_feedback);
                    let u_cmd = self.spool.as_ref().map_or(u_cmd, |rec| rec.at(t, i));
                    self.u_cmd[i] = u_cmd;
                    if let Some(dy) = dy.as_deref_mut() {
                        let der = match self.pilot[i] {
                            usize::MAX => derivatives(params, &st, yl, ydot, u_cmd),
                            o => {
                                let pf = [y[o], y[o + 1]];
                                dy[o..o + 2]
                                    .copy_from_slice(&actuator::pilot_rates(params, &st, pf));
                                actuator::derivatives_piloted(params, &st, pf, yl, ydot, u_cmd)
                            }
                        };
                        dy[*state_offset..state_offset + 3].copy_from_slice(&der);
                    }
                    let f = actuator::force(params, &st, yl, ydot);
                    (f, r * f)
                }
                Drive::Seed {
                    geo,
                    c,
                    params,
                    spring,
                    ..
                } => {
                    let (y_a, r) = geo.length_and_arm(a);
                    let (yd, r_des) = geo.length_and_arm(self.des.alpha[i]);
                    // model.md 7: the feed-forward torque (the planned force at
                    // the planned arm) turned into force at the actual arm
                    let tau_ff = self.des.force[i] * r_des;
                    let inputs = seed::SeedInputs {
                        e,
                        edot: ed,
                        r,
                        stroke_rate: r * ad,
                        f_ff: if r != 0.0 {
                            tau_ff / r
                        } else {
                            self.des.force[i]
                        },
                    };
                    let mut f = seed::force(self.ctrl.gains_of(i), *c, &inputs);
                    if *spring {
                        // paper eq. 12's `k y`: the oil column about the
                        // planned stroke
                        f -= actuator::oil_stiffness(params, yd) * (y_a - yd);
                    }
                    (f, r * f)
                }
                Drive::Torque => {
                    let g = self
                        .ctrl
                        .gains
                        .get(i)
                        .copied()
                        .unwrap_or(Controller::DEFAULT_SEED);
                    let tau = seed::torque(g, e, ed, self.des.force[i]);
                    (tau, tau)
                }
            };
            self.tau[i] = tau;
            if let Some(fo) = force_out.as_deref_mut() {
                fo[i] = f;
            }
        }
    }

    /// `y' = f(t, y)`.
    pub fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        let model = self.model;
        let nd = model.ndof;
        self.actuate(t, y, Some(dy), None);
        let (z, zd) = (&y[..nd], &y[nd..2 * nd]);
        evaluate(model, &mut self.ws, z, zd, Parts::All);
        // seed actuator inertia m_v y'': M_ii += m_v r^2, h_i += m_v r r' alpha'^2
        for (i, d) in self.drives.iter().enumerate() {
            if let Drive::Seed { geo, m_v, .. } = d
                && *m_v > 0.0
            {
                let k = model.links[i].offset;
                let r = geo.moment_arm(z[k]);
                let rp = geo.moment_arm_derivative(z[k]);
                self.ws.mass[k * nd + k] += m_v * r * r;
                self.ws.h[k] += m_v * r * rp * zd[k] * zd[k];
            }
        }
        if solve_accelerations(model, &mut self.ws, z, zd, &self.tau) {
            dy[..nd].copy_from_slice(zd);
            dy[nd..2 * nd].copy_from_slice(&self.ws.zdd);
        } else {
            dy.iter_mut().for_each(|v| *v = f64::NAN);
        }
    }

    /// Name of state component `k` (messages).
    pub fn state_name(&self, k: usize) -> String {
        let nd = self.model.ndof;
        if k < 2 * nd {
            return state_name(self.model, k);
        }
        for (i, d) in self.drives.iter().enumerate() {
            if let Drive::Hydraulic { state_offset, .. } = d
                && k >= *state_offset
                && k < state_offset + 3
            {
                return format!("{}_{}", ["p_a", "p_b", "u"][k - state_offset], i + 1);
            }
            if let Some(dm) = &self.damping
                && dm.offset[i] != usize::MAX
                && k >= dm.offset[i]
                && k < dm.offset[i] + 2
            {
                return format!("{}_{}", ["damping_w", "damping_v"][k - dm.offset[i]], i + 1);
            }
            if let Some(wo) = &self.washout
                && wo.offset[i] != usize::MAX
                && k == wo.offset[i]
            {
                return format!("washout_{}", i + 1);
            }
            if self.pilot[i] != usize::MAX && k >= self.pilot[i] && k < self.pilot[i] + 2 {
                return format!("{}_{}", ["pilot_a", "pilot_b"][k - self.pilot[i]], i + 1);
            }
        }
        format!("y[{k}]")
    }

    /// Output sample at `(t, y)`.
    pub fn sample(&mut self, t: f64, y: &[f64]) -> SimSample {
        let model = self.model;
        let nd = model.ndof;
        let n = model.n;
        let mut force = vec![0.0; n];
        self.actuate(t, y, None, Some(&mut force));
        let (z, zd) = (&y[..nd], &y[nd..2 * nd]);
        let (te, ue, ug) = energies(model, &mut self.ws, z, zd);
        let mut stroke = vec![f64::NAN; n];
        let mut p_a = vec![f64::NAN; n];
        let mut p_b = vec![f64::NAN; n];
        let mut u = vec![f64::NAN; n];
        for (i, d) in self.drives.iter().enumerate() {
            if let Some(geo) = d.geometry() {
                stroke[i] = geo.length(z[model.links[i].offset]);
            }
            if let Drive::Hydraulic { state_offset, .. } = d {
                p_a[i] = y[*state_offset];
                p_b[i] = y[state_offset + 1];
                u[i] = y[state_offset + 2];
            }
        }
        SimSample {
            t,
            tip: tip(model, z),
            plan_tip: self.des.tip,
            y: y.to_vec(),
            stroke,
            force,
            p_a,
            p_b,
            u,
            u_cmd: self.u_cmd.clone(),
            energy: te + ue + ug,
        }
    }
}

/// Simulate `plan` through `model` driven by the actuators `act`, through
/// the motion and `settle` seconds after it.
pub fn simulate_plan(
    model: &Model,
    act: &Actuators,
    plan: &JointTrajectory,
    s: &SimSettings,
) -> crate::Result<SimResult> {
    simulate_plan_unless(model, act, plan, s, None)
}

/// [`simulate_plan`], given up (an error) once `cancel` is set: checked at
/// every output time and before the output samples are computed (a
/// simulation whose result is no longer wanted stops taking a core).
pub fn simulate_plan_unless(
    model: &Model,
    act: &Actuators,
    plan: &JointTrajectory,
    s: &SimSettings,
    cancel: Option<&std::sync::atomic::AtomicBool>,
) -> crate::Result<SimResult> {
    let cancelled = || cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed));
    let stopped = || crate::Error::Numerical("the simulation was cancelled".into());
    s.validate()?;
    let start = std::time::Instant::now();
    let mut sys = CoupledSystem::new(model, act, plan, s)?;
    let y0 = sys.initial_state()?;
    let t_end = plan.duration() + s.settle;
    let scale = sys.error_scales();
    let mut watch = super::RunWatch::new(t_end, s.max_wall_s);
    // The output samples are each a function of their own `(t, y)`
    // ([`CoupledSystem::sample`]): they are taken on a thread of their own,
    // with a copy of the system, as the integration hands the states out
    // (the same values, in order).
    let mut sampler_sys = sys.clone();
    // states go over in batches: a wake-up of the sampler per output time
    // cost a context switch each
    let (tx, rx) = std::sync::mpsc::channel::<Vec<(f64, Vec<f64>)>>();
    // set when the run failed: the samples are not wanted
    let failed = std::sync::atomic::AtomicBool::new(false);
    let (stats, samples, wall) = std::thread::scope(|sc| {
        let failed = &failed;
        let sampler = sc.spawn(move || {
            rx.iter()
                .take_while(|_| !failed.load(std::sync::atomic::Ordering::Relaxed))
                .flatten()
                .map(|(t, y)| sampler_sys.sample(t, &y))
                .collect::<Vec<_>>()
        });
        let mut batch = Vec::with_capacity(SAMPLE_BATCH);
        let stats = {
            let mut jsys = StructuredJacobian::new(&mut sys, &scale);
            RosenbrockW::ros34pw2(s.integrator)
                .with_dense(true)
                .integrate(
                    &mut jsys,
                    Span {
                        t0: 0.0,
                        t1: t_end,
                        dt_out: s.dt_output,
                    },
                    &y0,
                    &scale,
                    &mut |t, y| {
                        // a send fails only once the sampler has panicked,
                        // which the join below passes on
                        batch.push((t, y.to_vec()));
                        if batch.len() == SAMPLE_BATCH {
                            let full =
                                std::mem::replace(&mut batch, Vec::with_capacity(SAMPLE_BATCH));
                            let _ = tx.send(full);
                        }
                        watch.tick(t) && !cancelled()
                    },
                )
        };
        if stats.is_err() {
            failed.store(true, std::sync::atomic::Ordering::Relaxed);
        } else if !batch.is_empty() {
            let _ = tx.send(batch);
        }
        drop(tx);
        let wall = start.elapsed().as_secs_f64();
        let samples = sampler
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p));
        (stats, samples, wall)
    });
    let stats = match stats {
        Ok(st) => st,
        Err(f) if f.kind == FailureKind::Stopped && cancelled() => return Err(stopped()),
        Err(f) if f.kind == FailureKind::Stopped => return Err(watch.wall_error()),
        Err(f) => return Err(f.to_error(&|k| sys.state_name(k))),
    };
    drop(watch);
    if cancelled() {
        return Err(stopped());
    }
    Ok(SimResult {
        samples,
        steps: stats.steps as u32,
        factorisations: stats.factorisations as u32,
        jacobians: stats.jacobians as u32,
        rejected: stats.rejected as u32,
        evaluations: stats.evaluations as u32,
        motion_end: plan.duration(),
        wall_time_s: wall,
    })
}

/// Output states handed to the sampler at a time ([`simulate_plan_unless`]).
const SAMPLE_BATCH: usize = 64;

/// The coupled system with a Jacobian that uses its structure (model.md 8):
/// the hydraulic states `(p_A, p_B, u)` of cylinder `i` (and its damping
/// filter's `w, v`, its washout's `p_w`) drive only their own rates and, through the joint torque `tau_i`, the accelerations
/// `z'' = M^-1 (Q - h - D z' - K z - g)`. So
///
/// ```text
/// d(x_j')/d(x_i) = 0 for cylinders j != i            (block-diagonal hydraulics)
/// d z''/d x_i    = M^-1 e_i  d tau_i/d x_i            (one column of M^-1 per joint)
/// d z' /d x_i    = 0
/// ```
///
/// The hydraulic columns then cost three actuator-only evaluations (every
/// cylinder's `p_A` perturbed at once, then `p_B`, then `u`: forward
/// differences, no dynamics evaluation) and `n` Cholesky solves with the
/// factor of the base point; the `2 n_dof` mechanical columns are forward
/// differences of the whole right-hand side. On the default boom (15
/// coordinates, 5 cylinders, 45 states) a Jacobian takes 31 evaluations
/// instead of 45. The `z'` half of the mechanical columns is taken on a
/// thread of its own with a copy of the system (the right-hand side is a
/// function of `(t, y)` alone: the same columns).
struct StructuredJacobian<'s, 'a> {
    sys: &'s mut CoupledSystem<'a>,
    /// The copy the `z'` columns are evaluated with, and its scratch (a
    /// perturbed state, its rates, the columns).
    helper: CoupledSystem<'a>,
    helper_cols: Vec<f64>,
    scale: &'s [f64],
    /// Scratch: a perturbed state, its rates, the base torques and the
    /// columns of `M^-1` at the joints.
    ytmp: Vec<f64>,
    f1: Vec<f64>,
    tau0: Vec<f64>,
    minv: Vec<f64>,
}

impl<'s, 'a> StructuredJacobian<'s, 'a> {
    fn new(sys: &'s mut CoupledSystem<'a>, scale: &'s [f64]) -> Self {
        let dim = sys.dim;
        let nd = sys.model.ndof;
        let n = sys.model.n;
        Self {
            helper: sys.clone(),
            helper_cols: vec![0.0; nd * dim],
            sys,
            scale,
            ytmp: vec![0.0; dim],
            f1: vec![0.0; dim],
            tau0: vec![0.0; n],
            minv: vec![0.0; n * nd],
        }
    }

    fn delta(&self, y: &[f64], c: usize) -> f64 {
        1e-7 * self.scale[c].max(y[c].abs())
    }
}

impl OdeSystem for StructuredJacobian<'_, '_> {
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.sys.rhs(t, y, dy);
    }

    /// `y = (z, z', actuator states)`, `dy[..nd] = z'` ([`CoupledSystem::rhs`]).
    fn second_order(&self) -> Option<usize> {
        Some(self.sys.model.ndof)
    }

    fn jacobian(&mut self, t: f64, y: &[f64], f0: &[f64], jac: &mut DMatrix<f64>) -> Option<usize> {
        let model = self.sys.model;
        let nd = model.ndof;
        let dim = self.sys.dim;
        jac.fill(0.0);
        // base point: torques and the factor of M
        self.sys.rhs(t, y, &mut self.f1);
        let mut evaluations = 1;
        self.tau0.copy_from_slice(&self.sys.tau);
        for (i, l) in model.links.iter().enumerate() {
            let col = &mut self.minv[i * nd..(i + 1) * nd];
            col.iter_mut().for_each(|v| *v = 0.0);
            col[l.offset] = 1.0;
            cholesky_solve(&self.sys.ws.chol, nd, col);
        }
        // hydraulic columns (and the damping and washout filters'), one state kind of
        // every cylinder at a time
        for g in 0..STATE_KINDS {
            self.ytmp.copy_from_slice(y);
            let mut any = false;
            for (i, d) in self.sys.drives.iter().enumerate() {
                if let Drive::Hydraulic { state_offset, .. } = d {
                    let c = self.sys.joint_states(i, *state_offset)[g];
                    if c != usize::MAX {
                        self.ytmp[c] += self.delta(y, c);
                        any = true;
                    }
                }
            }
            if !any {
                continue;
            }
            self.f1.copy_from_slice(f0);
            let ytmp = std::mem::take(&mut self.ytmp);
            let mut f1 = std::mem::take(&mut self.f1);
            self.sys.actuate(t, &ytmp, Some(&mut f1), None);
            for (i, d) in self.sys.drives.iter().enumerate() {
                if let Drive::Hydraulic { state_offset, .. } = d {
                    let own = self.sys.joint_states(i, *state_offset);
                    let c = own[g];
                    if c == usize::MAX {
                        continue;
                    }
                    let dc = ytmp[c] - y[c];
                    for &r in own.iter().filter(|&&r| r != usize::MAX) {
                        jac[(r, c)] = (f1[r] - f0[r]) / dc;
                    }
                    let dtau = (self.sys.tau[i] - self.tau0[i]) / dc;
                    for r in 0..nd {
                        jac[(nd + r, c)] = self.minv[i * nd + r] * dtau;
                    }
                }
            }
            self.ytmp = ytmp;
            self.f1 = f1;
        }
        // mechanical columns: forward differences of the whole system, the
        // `z` columns here and the `z'` ones on the helper's thread
        let delta = |c: usize| 1e-7 * self.scale[c].max(y[c].abs());
        let (helper, cols) = (&mut self.helper, &mut self.helper_cols);
        let (sys, ytmp, f1) = (&mut *self.sys, &mut self.ytmp, &mut self.f1);
        let fd = |sys: &mut CoupledSystem<'_>,
                  c: usize,
                  ytmp: &mut [f64],
                  f1: &mut [f64],
                  col: &mut dyn FnMut(usize, f64)| {
            let d = delta(c);
            ytmp.copy_from_slice(y);
            ytmp[c] += d;
            sys.rhs(t, ytmp, f1);
            for r in 0..dim {
                col(r, (f1[r] - f0[r]) / d);
            }
        };
        let joined = std::thread::scope(|sc| {
            let fd = &fd;
            let later = sc.spawn(move || {
                let (mut yt, mut ft) = (vec![0.0; dim], vec![0.0; dim]);
                for c in nd..2 * nd {
                    let out = &mut cols[(c - nd) * dim..(c - nd + 1) * dim];
                    fd(helper, c, &mut yt, &mut ft, &mut |r, v| out[r] = v);
                }
            });
            for c in 0..nd {
                fd(sys, c, ytmp, f1, &mut |r, v| jac[(r, c)] = v);
            }
            later.join().is_ok()
        });
        for c in nd..2 * nd {
            if joined {
                for r in 0..dim {
                    jac[(r, c)] = self.helper_cols[(c - nd) * dim + r];
                }
            } else {
                // a panic there is one here (the same function)
                fd(self.sys, c, &mut self.ytmp, &mut self.f1, &mut |r, v| {
                    jac[(r, c)] = v
                });
            }
        }
        evaluations += 2 * nd;
        Some(evaluations)
    }
}

/// Kinds of a hydraulic joint's own states ([`CoupledSystem::joint_states`]):
/// `p_A, p_B, u, w, v, p_w, p_fA, p_fB`.
const STATE_KINDS: usize = 8;

/// The load-pressure feedback's washout of a run ([`crate::control::spool`]):
/// its corner and where each hydraulic joint's filter state sits.
#[derive(Debug, Clone)]
struct Washout {
    /// rad/s, `w_wo = w_1 / N`.
    corner: f64,
    /// Index of joint `i`'s `p_w` (Pa); `usize::MAX` without a hydraulic
    /// cylinder.
    offset: Vec<usize>,
}

/// The active damping term of a run ([`crate::control::damping`]): its gain,
/// the filter corners along the plan and where each hydraulic joint's filter
/// states sit in the state.
#[derive(Debug, Clone)]
struct ActiveDamping {
    /// Gain `g` (dimensionless).
    gain: f64,
    /// `w_h, w_l` along the plan.
    corners: Corners,
    /// Index of joint `i`'s `w` (`v` follows); `usize::MAX` without a
    /// hydraulic cylinder.
    offset: Vec<usize>,
}

impl ActiveDamping {
    /// For `plan` on `model` with the `drives` of a run and the cylinders
    /// `cylinders` ([`Actuators::cylinders`]): the corners from the first
    /// two frequencies (oil-column joints, model.md 5c) of
    /// [`damping::SCHEDULE_POSES`] planned poses evenly in time, the filter
    /// states from index `first` on.
    fn new(
        model: &Model,
        cylinders: &[Option<JointCylinder>],
        plan: &JointTrajectory,
        drives: &[Drive],
        gain: f64,
        first: usize,
    ) -> crate::Result<Self> {
        let n = plan.t.len();
        let m = damping::SCHEDULE_POSES.min(n);
        let mut ws = Workspace::new(model);
        let mut freq = Vec::with_capacity(m);
        for j in 0..m {
            let k = if m == 1 { 0 } else { j * (n - 1) / (m - 1) };
            let st = equilibrium(model, &mut ws, &plan.alpha[k])?;
            let (f1, f2) = crate::hydraulics::first_frequencies(model, cylinders, &mut ws, &st.z);
            if !(f1.is_finite() && f1 > 0.0) {
                return Err(crate::Error::Numerical(format!(
                    "active damping: no first frequency at plan sample {k} ({f1} Hz)"
                )));
            }
            // a boom with one mode: the low-pass above the first
            let f2 = if f2.is_finite() && f2 > f1 {
                f2
            } else {
                3.0 * f1
            };
            freq.push((plan.t[k], f1, f2));
        }
        let mut next = first;
        let offset = drives
            .iter()
            .map(|d| match d {
                Drive::Hydraulic { .. } => {
                    next += 2;
                    next - 2
                }
                _ => usize::MAX,
            })
            .collect();
        Ok(Self {
            gain,
            corners: Corners::from_frequencies(&freq),
            offset,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::default_boom;

    /// The structured Jacobian ([`StructuredJacobian`]) with the washout and
    /// the active damping on, at a state off the default boom's held pose
    /// (pressures moved, spools open, filter states off rest), against
    /// central differences of the whole right-hand side: every column of
    /// the cylinders' own states (pressures, spool, damping filters,
    /// washout) within 1e-4 of the column's largest entry. The washout's own
    /// entries are the filter's: `d p_w' / d p_w = -w_wo` and `d u' / d p_w
    /// = K_F A_A / (F_ext T_v)` (the spool follows its unsaturated command
    /// with the lag `T_v`, [`crate::control::spool`]).
    #[test]
    fn the_structured_jacobian_matches_central_differences_with_the_washout() {
        let mut spec = default_boom();
        spec.simulation.pressure_feedback_washout = 3.0;
        spec.simulation.active_damping = 0.5;
        let model = Model::new(&spec).unwrap();
        let act = Actuators::from_spec(&spec).unwrap();
        let alpha: Vec<f64> = spec
            .links
            .iter()
            .map(|l| l.joint_range().map_or(0.0, |r| 0.5 * (r[0] + r[1])))
            .collect();
        let plan = JointTrajectory::hold(&model, &act, &alpha, 10.0).unwrap();
        let mut s = SimSettings::from_spec(&spec);
        s.compression_feedforward = false;
        let mut sys = CoupledSystem::new(&model, &act, &plan, &s).unwrap();
        let mut y = sys.initial_state().unwrap();
        let wo = sys.washout.clone().expect("the washout is on");
        let dm = sys.damping.clone().expect("the active damping is on");
        let mut hydraulic = vec![];
        for (i, d) in sys.drives.iter().enumerate() {
            if let Drive::Hydraulic {
                state_offset,
                params,
                law,
                ..
            } = d
            {
                let o = *state_offset;
                y[o] *= 1.03;
                y[o + 1] += 2e5;
                y[o + 2] = if i % 2 == 0 { 0.04 } else { -0.03 };
                y[dm.offset[i]] += 1e5;
                y[dm.offset[i] + 1] -= 5e4;
                y[wo.offset[i]] += 3e5;
                hydraulic.push((i, o, params.area_a, params.t_v, law.f_ext));
            }
        }
        assert!(!hydraulic.is_empty());
        let (n, nd, t) = (sys.dim, model.ndof, 1.0);
        let scale = sys.error_scales();
        let mut f0 = vec![0.0; n];
        sys.rhs(t, &y, &mut f0);
        let mut jac = DMatrix::<f64>::zeros(n, n);
        StructuredJacobian::new(&mut sys, &scale).jacobian(t, &y, &f0, &mut jac);
        let (mut yp, mut fp, mut fm) = (y.clone(), vec![0.0; n], vec![0.0; n]);
        for c in 2 * nd..n {
            let h = 1e-6 * y[c].abs().max(if c < 2 * nd { 1e-3 } else { 1.0 });
            yp[c] = y[c] + h;
            sys.rhs(t, &yp, &mut fp);
            yp[c] = y[c] - h;
            sys.rhs(t, &yp, &mut fm);
            yp[c] = y[c];
            let want: Vec<f64> = (0..n).map(|r| (fp[r] - fm[r]) / (2.0 * h)).collect();
            let big = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (r, w) in want.iter().enumerate() {
                assert!(
                    (jac[(r, c)] - w).abs() <= 1e-4 * big,
                    "column {} row {}: {} against {w}",
                    sys.state_name(c),
                    sys.state_name(r),
                    jac[(r, c)]
                );
            }
        }
        for &(i, o, area_a, t_v, f_ext) in &hydraulic {
            let k = wo.offset[i];
            assert!(
                (jac[(k, k)] / -wo.corner - 1.0).abs() < 1e-6,
                "{} against {}",
                jac[(k, k)],
                -wo.corner
            );
            let du = s.pressure_feedback * area_a / (f_ext * t_v);
            assert!(
                (jac[(o + 2, k)] / du - 1.0).abs() < 1e-4,
                "spool rate {} against {du}",
                jac[(o + 2, k)]
            );
        }
    }

    /// The default boom held at `alpha` (rad) with the load-pressure
    /// feedback schedule at `beta`: its system, model and spec.
    fn held(alpha: &[f64], beta: f64) -> (Model, Actuators, JointTrajectory, SimSettings) {
        let spec = default_boom();
        let model = Model::new(&spec).unwrap();
        let act = Actuators::from_spec(&spec).unwrap();
        let plan = JointTrajectory::hold(&model, &act, alpha, 10.0).unwrap();
        let mut s = SimSettings::from_spec(&spec);
        s.pressure_feedback_schedule = beta;
        // no planned chamber table (the folded pose is held past the
        // available force; the schedule reads the statics only)
        s.compression_feedforward = false;
        (model, act, plan, s)
    }

    /// The default boom's mid-range pose (every joint favourable: the
    /// holding force grows with the stroke) and a folded pose whose joint 4
    /// (0-based 3, its distal sections hanging back past the vertical) has an
    /// adverse holding stiffness `k_F` about 5.8 times the position gain's
    /// `K_p / r_ref` in units of `F_ext` (found by a grid over the ranges).
    fn mid_and_adverse() -> (Vec<f64>, Vec<f64>) {
        let mid = default_boom()
            .links
            .iter()
            .map(|l| l.joint_range().map_or(0.0, |r| 0.5 * (r[0] + r[1])))
            .collect();
        (mid, vec![-0.05, -0.925, -1.95, -1.95, -0.925])
    }

    /// N/m, joint `i`'s holding-force stroke stiffness by central
    /// differences of `F_hold = tau_s / r` (the statics' equilibrium at
    /// `alpha_i +- h`, the other joints held) over the stroke `y(alpha_i)`.
    fn fd_holding_stiffness(model: &Model, geo: &CylinderGeometry, alpha: &[f64], i: usize) -> f64 {
        let mut ws = Workspace::new(model);
        let h = 1e-5;
        let mut f = |a: f64| {
            let mut al = alpha.to_vec();
            al[i] = a;
            equilibrium(model, &mut ws, &al).unwrap().torques[i] / geo.moment_arm(a)
        };
        let (ap, am) = (alpha[i] + h, alpha[i] - h);
        (f(ap) - f(am)) / (geo.length(ap) - geo.length(am))
    }

    /// The statics' `k_F = (dtau_s/dalpha / r - tau_s r' / r^2) / r`
    /// ([`holding_stiffnesses`]) against central differences of the
    /// holding force over the stroke, every hydraulic joint of both poses,
    /// within 1e-4 (relative); and the sign the schedule reads: every joint
    /// of the mid pose favourable, joint 4 of the folded one adverse.
    #[test]
    fn the_holding_stroke_stiffness_matches_finite_differences() {
        let (mid, adverse) = mid_and_adverse();
        for (pose, want_adverse) in [(&mid, None), (&adverse, Some(3))] {
            let (model, act, _, _) = held(pose, 0.0);
            let drv = drives(&model, &act, ActuatorKind::Hydraulic);
            let k = holding_stiffnesses(&model, std::slice::from_ref(pose), &drv).unwrap();
            for (i, d) in drv.iter().enumerate() {
                let Drive::Hydraulic { geo, .. } = d else {
                    continue;
                };
                let fd = fd_holding_stiffness(&model, geo, pose, i);
                assert!(
                    (k[0][i] - fd).abs() <= 1e-4 * fd.abs(),
                    "joint {i} at {pose:?}: {} against {fd}",
                    k[0][i]
                );
                match want_adverse {
                    None => assert!(fd > 0.0, "joint {i} at the mid pose: {fd}"),
                    Some(j) if j == i => assert!(fd < 0.0, "joint {i} at {pose:?}: {fd}"),
                    _ => {}
                }
            }
        }
    }

    /// The scheduled gain ([`scheduled_feedback`], `beta = 0.5`): at the
    /// folded pose joint 4's adverse `k_F` (central differences) binds it
    /// (as it does any other joint whose `k_F` asks it),
    /// `K_F,eff = beta (K_p / r_ref) F_ext / |k_F|` (below `K_F = 1`), so the
    /// static loop keeps `(1 - beta)` of the position gain, `K_p / r_ref +
    /// K_F,eff k_F / F_ext = (K_p / r_ref) / 2` where the unscheduled sum is
    /// negative (the held joint walks off); a joint it does not bind, and
    /// every joint of the mid pose, keeps `K_F` exactly; with the schedule off no
    /// table is built.
    #[test]
    fn the_feedback_schedule_binds_only_at_an_adverse_holding_stiffness() {
        let (mid, adverse) = mid_and_adverse();
        for (pose, must_bind) in [(&mid, None), (&adverse, Some(3))] {
            let (model, act, plan, s) = held(pose, 0.5);
            let sys = CoupledSystem::new(&model, &act, &plan, &s).unwrap();
            let g = sys.feedback_gain.as_ref().expect("the schedule is on");
            for (i, d) in sys.drives.iter().enumerate() {
                let Drive::Hydraulic { geo, law, .. } = d else {
                    continue;
                };
                let kp = sys.ctrl.gains[i].kp / law.r_ref;
                let k_f = fd_holding_stiffness(&model, geo, pose, i);
                let want = 0.5 * kp * law.f_ext / -k_f;
                let binds = k_f < 0.0 && want < s.pressure_feedback;
                if must_bind == Some(i) {
                    assert!(binds && kp + s.pressure_feedback * k_f / law.f_ext < 0.0);
                }
                if must_bind.is_none() {
                    assert!(!binds, "joint {i} at the mid pose");
                }
                for row in g {
                    if binds {
                        assert!(
                            (row[i] / want - 1.0).abs() < 1e-4,
                            "{} against {want}",
                            row[i]
                        );
                        let margin = kp + row[i] * k_f / law.f_ext;
                        assert!(
                            (margin / (0.5 * kp) - 1.0).abs() < 1e-3,
                            "{margin} against {kp}"
                        );
                    } else {
                        assert_eq!(row[i], s.pressure_feedback, "joint {i} at {pose:?}");
                    }
                }
            }
            let (model, act, plan, s) = held(pose, 0.0);
            let sys = CoupledSystem::new(&model, &act, &plan, &s).unwrap();
            assert!(sys.feedback_gain.is_none());
        }
    }
}
