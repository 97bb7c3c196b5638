//! `boom.toml` reader on arbitrary UTF-8: a validated `BoomSpec` or an input
//! error (exit code 2), never a panic. An accepted boom must also build a
//! model and survive a static pose at the middle of its joint ranges
//! without panicking (any error there is fine).
#![no_main]

use boomplan::config::parse_boom;
use boomplan::model::Model;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match parse_boom(text, "fuzz.toml") {
        Ok(spec) => {
            assert!(!spec.links.is_empty());
            // Keep each input cheap: the model of a long chain is still
            // built, the pose analysis only for short ones.
            if let Ok(model) = Model::new(&spec)
                && let Ok(act) = boomplan::control::Actuators::from_spec(&spec)
                && spec.links.len() <= 8
            {
                let alpha: Vec<f64> = spec
                    .links
                    .iter()
                    .map(|l| l.joint_range().map(|r| 0.5 * (r[0] + r[1])).unwrap_or(0.0))
                    .collect();
                let sim = boomplan::sim::coupled::SimSettings::from_spec(&spec);
                let _ = boomplan::report::pose::analyse(&model, &act, &sim, &alpha);
            }
        }
        Err(e) => assert_eq!(e.exit_code(), 2, "{e}"),
    }
});
