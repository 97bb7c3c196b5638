//! `simulate --free` (interface.md): no actuator, joints free, from rest with
//! straight links (`q = 0`) at the given joint angles. State `y = (z, z')`.

use super::dop853::Dop853;
use super::integrator::{Integrator, IntegratorSettings, OdeSystem};
use super::{Trajectory, integrate_observed};
use crate::model::dynamics::{elastic_energy, energies, forward, gravity_energy};
use crate::model::{Model, Workspace};
use std::cell::RefCell;

/// A free swing and its energy record.
#[derive(Debug, Clone)]
pub struct FreeSwing {
    /// Integrated trajectory, `y = (z, z')`.
    pub traj: Trajectory,
    /// J, total energy `T + U_e + U_g` at each output time.
    pub energy: Vec<f64>,
    /// Largest `|E(t) - E(0)|` divided by `m_total g l_total` (model.md 8).
    pub relative_drift: f64,
}

/// The free swing's right-hand side `f(t, y, dy)` with `y = (z, z')` of `nd`
/// coordinates: `dy = (z', z'')`, a mechanical system for the integrators
/// ([`OdeSystem::second_order`]).
struct Mechanical<F>(F, usize);

impl<F: FnMut(f64, &[f64], &mut [f64])> OdeSystem for Mechanical<F> {
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        (self.0)(t, y, dy)
    }

    fn second_order(&self) -> Option<usize> {
        Some(self.1)
    }
}

/// Names of the state components `(z, z')` for messages.
pub fn state_name(model: &Model, k: usize) -> String {
    let nd = model.ndof;
    let (base, dot) = if k < nd { (k, "") } else { (k - nd, "_dot") };
    for (i, l) in model.links.iter().enumerate() {
        if base == l.offset {
            return format!("alpha{dot}_{}", i + 1);
        }
        if base > l.offset && base <= l.offset + l.modes {
            return format!("q{dot}_{}_{}", i + 1, base - l.offset);
        }
    }
    format!("y[{k}]")
}

/// `T = 1/2 z'^T M z'` (J) from the row-major mass matrix `mass`, summed as
/// [`energies`] sums it.
fn kinetic_energy(mass: &[f64], zd: &[f64]) -> f64 {
    let nd = zd.len();
    let mut t = 0.0;
    for r in 0..nd {
        let mut s = 0.0;
        for k in 0..nd {
            s += mass[r * nd + k] * zd[k];
        }
        t += 0.5 * zd[r] * s;
    }
    t
}

/// Unactuated, undamped-as-given motion from rest at `alpha0` with `q = 0`,
/// on DOP853 with `settings` (see [`free_swing_with`]).
pub fn free_swing(
    model: &Model,
    alpha0: &[f64],
    duration: f64,
    dt_out: f64,
    settings: &IntegratorSettings,
) -> crate::Result<FreeSwing> {
    free_swing_with(model, alpha0, duration, dt_out, &mut Dop853::new(*settings))
}

/// Unactuated, undamped-as-given motion from rest at `alpha0` with `q = 0`
/// on `integrator`: `M(z) z'' = -h - D z' - K z - g` (model.md 4), state
/// `y = (z, z')`, output every `dt_out` s.
///
/// # Errors
/// [`crate::Error::Numerical`] when the integration fails or the mass
/// matrix loses definiteness (the right-hand side turns non-finite).
pub fn free_swing_with(
    model: &Model,
    alpha0: &[f64],
    duration: f64,
    dt_out: f64,
    integrator: &mut dyn Integrator,
) -> crate::Result<FreeSwing> {
    let nd = model.ndof;
    // The workspace of the last right-hand side and the state it was
    // evaluated at: the integrators evaluate `f` at an output state just
    // before handing it out (ROS34PW2 lands on every output time), so its
    // mass matrix gives `T = 1/2 z'^T M z'` there without a second
    // assembly.
    let ws = RefCell::new(Workspace::new(model));
    let last = RefCell::new(vec![f64::NAN; 2 * nd]);
    let tau = vec![0.0; model.n];
    let mut y0 = model.pack(alpha0, &[]);
    y0.extend(std::iter::repeat_n(0.0, nd));
    let rhs = |_t: f64, y: &[f64], dy: &mut [f64]| {
        let (z, zd) = y.split_at(nd);
        let mut ws = ws.borrow_mut();
        if forward(model, &mut ws, z, zd, &tau) {
            dy[..nd].copy_from_slice(zd);
            dy[nd..].copy_from_slice(&ws.zdd);
        } else {
            dy.iter_mut().for_each(|v| *v = f64::NAN);
        }
        last.borrow_mut().copy_from_slice(y);
    };
    let names = |k: usize| state_name(model, k);
    // Error scales as in the coupled run (`atol * scale` absolute): joint
    // angles 1 rad, modal coordinates 100 m, velocities 100 rad/s or m/s.
    // With `atol = rtol / 100` at `rtol = 1e-4` that is 1 urad on the joints
    // (10 um at a 10 m tip) while the lightly damped high bending modes,
    // which hardly move the tip, do not set the step.
    let scale: Vec<f64> = (0..2 * nd)
        .map(|k| {
            if k < nd && model.is_joint(k) {
                1.0
            } else {
                100.0
            }
        })
        .collect();
    // total energy T + U_e + U_g at each output state
    let mut energy = Vec::new();
    let mut spare = Workspace::new(model);
    let mut observe = |_t: f64, y: &[f64]| {
        let (z, zd) = y.split_at(nd);
        let same = last
            .borrow()
            .iter()
            .zip(y)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        let e = if same {
            let ws = ws.borrow();
            kinetic_energy(&ws.mass, zd) + elastic_energy(model, z) + gravity_energy(model, z)
        } else {
            let (t, ue, ug) = energies(model, &mut spare, z, zd);
            t + ue + ug
        };
        energy.push(e);
    };
    let traj = integrate_observed(
        integrator,
        &mut Mechanical(rhs, nd),
        0.0,
        duration,
        dt_out,
        &y0,
        &scale,
        &names,
        &mut observe,
    )?;
    let e0 = energy[0];
    let relative_drift =
        energy.iter().map(|e| (e - e0).abs()).fold(0.0, f64::max) / model.characteristic_energy();
    Ok(FreeSwing {
        traj,
        energy,
        relative_drift,
    })
}
