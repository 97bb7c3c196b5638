//! Shared helpers for the integration tests.
#![allow(dead_code)]

use boomplan::config::BoomSpec;
use boomplan::control::Actuators;
use boomplan::model::Model;
use boomplan::report::Table;
use boomplan::sim::coupled::JointTrajectory;

/// A boom spec from TOML text (test fixture, panics on error).
pub fn spec(text: &str) -> BoomSpec {
    toml::from_str(text).expect("test boom parses")
}

/// A boom file with the model and the actuators built from it (the model
/// holds the physics only; the simulation takes the actuators beside it).
pub struct Boom {
    /// The boom file.
    pub spec: BoomSpec,
    /// The model built from it.
    pub model: Model,
    /// Its actuators.
    pub act: Actuators,
}

impl Boom {
    /// Build from a validated boom file (panics on error).
    pub fn new(spec: &BoomSpec) -> Self {
        Self {
            spec: spec.clone(),
            model: Model::new(spec).expect("test boom builds"),
            act: Actuators::from_spec(spec).expect("test boom's actuators"),
        }
    }
}

impl std::ops::Deref for Boom {
    type Target = Model;
    fn deref(&self) -> &Model {
        &self.model
    }
}

/// One uniform link: length l, mass m, EI, modes, gravity, kinematics,
/// optional tip point mass.
pub fn one_link(l: f64, m: f64, ei: f64, modes: usize, g: f64, kin: &str, tip_mass: f64) -> Model {
    let pm = if tip_mass > 0.0 {
        format!("point_masses = [{{ x = {l}, mass = {tip_mass} }}]")
    } else {
        String::new()
    };
    let t = format!(
        "gravity = {g}\nbeam_kinematics = \"{kin}\"\n[[links]]\nlength = {l}\nmass = {m}\nei = {ei}\nmodes = {modes}\ndamping_ratio = 0.0\n{pm}\n"
    );
    Model::new(&spec(&t)).unwrap()
}

/// A chain of `n` links with `modes` each (lengths 3..5 m, varied masses).
pub fn chain(n: usize, modes: usize, g: f64, kin: &str, ei: f64) -> Model {
    let mut t = format!("gravity = {g}\nbeam_kinematics = \"{kin}\"\nbase = [0.0, 1.0]\n");
    for i in 0..n {
        let l = 3.0 + (i % 3) as f64;
        let m = 300.0 - 30.0 * i as f64;
        t += &format!(
            "[[links]]\nname = \"L{i}\"\nlength = {l}\nmass = {m}\nei = {ei}\nmodes = {modes}\ndamping_ratio = 0.0\npoint_masses = [{{ x = {x}, mass = 20.0 }}]\n",
            x = 0.6 * l
        );
    }
    Model::new(&spec(&t)).unwrap()
}

/// Index of column `name` of a result table (panics when missing).
pub fn column(t: &Table, name: &str) -> usize {
    t.headers
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("column `{name}` missing"))
}

/// The simulator's trajectory rebuilt from a pipeline's `plan.csv` table:
/// `t, alpha_i, alpha_dot_i, alpha_ddot_i, tip_x, tip_y, force_i` are exactly
/// what the pipeline hands to `simulate_plan` (the table holds the same
/// `f64` values).
pub fn trajectory_from_plan_table(t: &Table, n: usize) -> JointTrajectory {
    let ct = column(t, "t");
    let (cx, cy) = (column(t, "tip_x"), column(t, "tip_y"));
    let idx =
        |nm: &str| -> Vec<usize> { (1..=n).map(|i| column(t, &format!("{nm}_{i}"))).collect() };
    let (ca, cad, cadd, cf) = (
        idx("alpha"),
        idx("alpha_dot"),
        idx("alpha_ddot"),
        idx("force"),
    );
    let pick = |r: &Vec<f64>, c: &[usize]| -> Vec<f64> { c.iter().map(|&k| r[k]).collect() };
    JointTrajectory {
        t: t.rows.iter().map(|r| r[ct]).collect(),
        alpha: t.rows.iter().map(|r| pick(r, &ca)).collect(),
        alpha_dot: t.rows.iter().map(|r| pick(r, &cad)).collect(),
        alpha_ddot: t.rows.iter().map(|r| pick(r, &cadd)).collect(),
        tip: t.rows.iter().map(|r| [r[cx], r[cy]]).collect(),
        force_ff: t.rows.iter().map(|r| pick(r, &cf)).collect(),
    }
}

/// Largest `|force_ratio_i|` over every sample of a `plan.csv`, which must
/// have `n` such columns.
pub fn peak_force_ratio(plan_csv: &std::path::Path, n: usize) -> f64 {
    let plan = std::fs::read_to_string(plan_csv).unwrap();
    let mut lines = plan.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cols: Vec<usize> = (0..header.len())
        .filter(|&k| header[k].starts_with("force_ratio_"))
        .collect();
    assert_eq!(cols.len(), n, "{header:?}");
    lines
        .flat_map(|l| {
            let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            cols.iter().map(move |&c| v[c].abs()).collect::<Vec<_>>()
        })
        .fold(0.0, f64::max)
}
