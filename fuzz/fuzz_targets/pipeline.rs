//! The whole `solve` pipeline on tiny problems: the base boom of the
//! command-line cases (paper-2arm, two links, two modes each) with 2 to 5
//! fuzzed waypoints within +-2.5 m of its start pose, optionally a fuzzed
//! `t` column (0.2 to 2.75 s per segment), a fuzzed profile (a fixed one of
//! 0.5 to 4 s) and actuator (the slow hydraulic one for a quarter of the
//! inputs), a 0.1 s settle window: each input simulates a few seconds at
//! most. Every outcome is fine except a panic or a numerical failure
//! (exit 4) on such a small, well-posed problem.
#![no_main]

use std::io::Write;
use std::sync::OnceLock;

use boomplan::config::{ActuatorKind, BoomSpec, Profile, parse_boom};
use boomplan::pipeline::{SolveOptions, solve};
use libfuzzer_sys::fuzz_target;

const BOOM: &str = include_str!("../../tests/bad_inputs/cli_base_boom.txt");

fn boom() -> &'static BoomSpec {
    static B: OnceLock<BoomSpec> = OnceLock::new();
    B.get_or_init(|| parse_boom(BOOM, "cli_base_boom.txt").expect("the base boom is valid"))
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 2 {
        return;
    }
    let (head, rest) = data.split_at(2);
    let n = 2 + (head[0] % 4) as usize;
    let flags = head[1];
    let with_t = flags & 1 != 0;
    let per = if with_t { 3 } else { 2 };
    if rest.len() < (n - 1) * per {
        return;
    }
    // First waypoint: the start pose's static tip (the boom's alpha_start).
    let mut csv = String::from(if with_t { "x,y,t\n" } else { "x,y\n" });
    let (mut x, mut y, mut t) = (2.4726f64, 8.4380f64, 0.0f64);
    csv += &if with_t {
        format!("{x},{y},{t}\n")
    } else {
        format!("{x},{y}\n")
    };
    for k in 0..n - 1 {
        let b = &rest[k * per..(k + 1) * per];
        x += (b[0] as i8) as f64 * 0.02;
        y += (b[1] as i8) as f64 * 0.02;
        csv += &if with_t {
            t += 0.2 + b[2] as f64 * 0.01;
            format!("{x},{y},{t}\n")
        } else {
            format!("{x},{y}\n")
        };
    }
    let file = std::env::temp_dir().join(format!("boomplan-fuzz-{}.csv", std::process::id()));
    {
        let mut f = std::fs::File::create(&file).expect("temp file");
        f.write_all(csv.as_bytes()).expect("temp file");
    }
    let spec = boom();
    let mut o = SolveOptions::from_spec(spec);
    o.profile = match (flags >> 1) % 3 {
        0 => Profile::Optimal,
        1 => Profile::Shaped,
        _ => Profile::Fixed,
    };
    o.duration = 0.5 + 0.5 * ((flags >> 3) % 8) as f64;
    o.actuator = if flags & 0xc0 == 0xc0 {
        ActuatorKind::Hydraulic
    } else {
        ActuatorKind::Seed
    };
    o.settle = 0.1;
    o.dt = 0.01;
    if let Err(e) = solve(spec, "cli_base_boom.txt", &file, &o) {
        assert_ne!(e.exit_code(), 4, "numerical failure on\n{csv}\n{o:?}\n{e}");
    }
});
