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

/// One 6 m arm (1500 kg uniform, `tip_mass` kg at the tip, damping ratio
/// 0.02) on one 125/80 mm cylinder (stroke range `[1.4, 2.6]` m, 0.3 L dead
/// volumes, a 60 L/min valve at 10 bar, `T_v` 20 ms, no Coulomb friction, no
/// leakage) from `A = pin_a` (m, inertial frame) to `B = (2.0, 0)` m on the
/// link, on a 320 / 3 bar supply with a 12 000 bar bulk modulus: the
/// hydraulic tests' one-cylinder boom.
pub struct CylinderArm<'a> {
    /// Boom name.
    pub name: &'a str,
    /// N m^2.
    pub ei: f64,
    /// Cantilever modes of the arm.
    pub modes: usize,
    /// kg.
    pub tip_mass: f64,
    /// m, the cylinder's pin `A`.
    pub pin_a: [f64; 2],
    /// N s/m.
    pub friction_viscous: f64,
    /// Extra `[links.cylinder]` lines (e.g. a counterbalance valve).
    pub cylinder_extra: &'a str,
    /// `[links.control]` `kp` (1/rad) and `kd` (s/rad).
    pub kp: f64,
    /// s/rad.
    pub kd: f64,
}

impl CylinderArm<'_> {
    /// The boom file.
    pub fn toml(&self) -> String {
        format!(
            r#"
name = "{name}"
gravity = 9.81
base = [0.0, 0.0]
ground_y = -10.0
[[links]]
name = "arm"
length = 6.0
mass = 1500.0
ei = {ei:?}
modes = {modes}
damping_ratio = 0.02
point_masses = [{{ x = 6.0, mass = {tip:?} }}]
  [links.cylinder]
  parent_point = [{ax:?}, {ay:?}]
  link_point = [2.0, 0.0]
  length_range = [1.4, 2.6]
  bore_mm = 125.0
  rod_mm = 80.0
  dead_volume_l = [0.3, 0.3]
  valve_flow_lpm = 60.0
  valve_dp_bar = 10.0
  valve_time_constant = 0.02
  friction_viscous = {cv:?}
  friction_coulomb = 0.0
  leakage = 0.0
  {extra}
  [links.control]
  kp = {kp:?}
  kd = {kd:?}
[hydraulics]
supply_bar = 320.0
tank_bar = 3.0
bulk_modulus_bar = 12000.0
pump_flow_lpm = 120.0
"#,
            name = self.name,
            ei = self.ei,
            modes = self.modes,
            tip = self.tip_mass,
            ax = self.pin_a[0],
            ay = self.pin_a[1],
            cv = self.friction_viscous,
            extra = self.cylinder_extra,
            kp = self.kp,
            kd = self.kd,
        )
    }
}

/// The `boomplan` binary under test.
pub fn bin() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_BIN_EXE_boomplan"))
}

/// `problems/`.
pub fn problems_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems")
}

/// Every folder under `problems/` holding each of `files`, sorted.
pub fn problem_folders(files: &[&str]) -> Vec<std::path::PathBuf> {
    let mut dirs: Vec<std::path::PathBuf> = std::fs::read_dir(problems_dir())
        .expect("problems/ exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| files.iter().all(|f| p.join(f).is_file()))
        .collect();
    dirs.sort();
    dirs
}

/// A folder's last name.
pub fn name_of(dir: &std::path::Path) -> String {
    dir.file_name().unwrap().to_string_lossy().into_owned()
}

/// `problems/<name>/boom.toml`.
pub fn problem_boom(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("problems")
        .join(name)
        .join("boom.toml")
}

/// `problems/<name>/boom.toml`'s text without its `[check]` table (no
/// tolerances: runs judged by their own assertions).
pub fn boom_text_without_check(name: &str) -> String {
    let text = std::fs::read_to_string(problem_boom(name)).unwrap();
    text.split("\n[check]").next().unwrap().to_string()
}

/// [`boom_text_without_check`] written to `dir/boom.toml`; its path.
pub fn boom_without_check(dir: &std::path::Path, name: &str) -> std::path::PathBuf {
    let boom = dir.join("boom.toml");
    std::fs::write(&boom, boom_text_without_check(name)).unwrap();
    boom
}

/// `boomplan simulate --boom BOOM --replay LOG --out OUT` (panics when the
/// binary cannot be started; the exit status is the caller's to check).
pub fn replay(
    boom: &std::path::Path,
    log: &std::path::Path,
    out: &std::path::Path,
) -> std::process::Output {
    std::process::Command::new(bin())
        .args(["simulate", "--boom"])
        .arg(boom)
        .arg("--replay")
        .arg(log)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// A JSON file (panics when unreadable).
pub fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Column `name` of a plain CSV text (header line first, no comments).
pub fn csv_column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let h: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = h
        .iter()
        .position(|c| *c == name)
        .unwrap_or_else(|| panic!("{name}"));
    lines
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect()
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
