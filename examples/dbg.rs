use boomplan::model::Model;
use boomplan::model::boom::ActuatorKind;
use boomplan::sim::coupled::{JointTrajectory, SimSettings, simulate_plan};
fn main() {
    let t = std::fs::read_to_string("/tmp/default_boom.toml").unwrap();
    let model = Model::new(&toml::from_str(&t).unwrap()).unwrap();
    let alpha = [0.5, -0.6, -0.5, -0.4, -0.3];
    for act in [ActuatorKind::Seed, ActuatorKind::Hydraulic] {
        let plan = JointTrajectory::hold(&model, &alpha, 0.0).unwrap();
        let mut s = SimSettings::default();
        s.actuator = act;
        s.settle = 40.0;
        s.dt_output = 0.01;
        match simulate_plan(&model, &plan, &s) {
            Ok(r) => {
                let t0 = r.samples[0].tip;
                let te = r.samples.last().unwrap().tip;
                let maxd = r
                    .samples
                    .iter()
                    .map(|s| ((s.tip[0] - t0[0]).powi(2) + (s.tip[1] - t0[1]).powi(2)).sqrt())
                    .fold(0.0, f64::max);
                println!(
                    "{act:?}: steps {} evals {} wall {:.3}s drift end {:.2e} max {:.2e}",
                    r.steps,
                    r.evaluations,
                    r.wall_time_s,
                    ((te[0] - t0[0]).powi(2) + (te[1] - t0[1]).powi(2)).sqrt(),
                    maxd
                );
            }
            Err(e) => println!("{act:?}: {e}"),
        }
    }
}
