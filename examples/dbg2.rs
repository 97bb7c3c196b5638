use boomplan::hydraulics::actuator::joint_stiffness;
use boomplan::model::boom::ActuatorKind;
use boomplan::model::modal::{JointCondition, frequencies};
use boomplan::model::statics::equilibrium;
use boomplan::model::{Model, Workspace};
use boomplan::sim::coupled::{Drive, drives};
fn main() {
    let t = std::fs::read_to_string("/tmp/default_boom.toml").unwrap();
    let model = Model::new(&toml::from_str(&t).unwrap()).unwrap();
    let alpha = [0.5, -0.6, -0.5, -0.4, -0.3];
    let mut ws = Workspace::new(&model);
    let st = equilibrium(&model, &mut ws, &alpha).unwrap();
    let d = drives(&model, ActuatorKind::Hydraulic).unwrap();
    let ka: Vec<f64> = d
        .iter()
        .enumerate()
        .map(|(i, d)| match d {
            Drive::Hydraulic { geo, params, .. } => {
                joint_stiffness(params, geo.length(alpha[i]), geo.moment_arm(alpha[i]))
            }
            _ => 0.0,
        })
        .collect();
    println!("k_alpha {:?}", ka);
    println!(
        "locked {:?}",
        frequencies(&model, &mut ws, &st, &JointCondition::Locked)
    );
    println!(
        "free {:?}",
        frequencies(&model, &mut ws, &st, &JointCondition::Free)
    );
    println!(
        "hyd {:?}",
        frequencies(&model, &mut ws, &st, &JointCondition::Hydraulic(ka))
    );
    let z = st.z.clone();
    let zd = vec![0.1; model.ndof];
    let tau = vec![0.0; 5];
    let n = 200000;
    let t0 = std::time::Instant::now();
    for _ in 0..n {
        boomplan::model::dynamics::forward(&model, &mut ws, &z, &zd, &tau);
    }
    println!(
        "forward: {:.3} us",
        t0.elapsed().as_secs_f64() / n as f64 * 1e6
    );
}
