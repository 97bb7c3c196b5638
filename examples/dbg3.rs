use boomplan::sim::rosenbrock::*;
fn main() {
    let mut k = 0;
    let st = integrate_ros2(
        |t, y, dy| {
            dy[0] = -1000.0 * (y[0] - t.cos());
            dy[1] = -0.5 * y[1];
        },
        0.0,
        5.0,
        0.5,
        &[1.0, 1.0],
        &[1.0, 1.0],
        &Ros2Settings {
            rtol: 1e-7,
            atol: 1e-9,
            h_max: 0.1,
            ..Default::default()
        },
        |t, y| {
            if k < 20 {
                println!("{t} {y:?}");
            }
            k += 1;
        },
    );
    println!("{:?}", st.map(|s| s));
}
