//! Shared helpers for the integration tests.
#![allow(dead_code)]

use boomplan::model::Model;
use boomplan::model::boom::BoomSpec;

/// A boom spec from TOML text (test fixture, panics on error).
pub fn spec(text: &str) -> BoomSpec {
    toml::from_str(text).expect("test boom parses")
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
