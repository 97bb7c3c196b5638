//! `path.csv` reader on arbitrary bytes: it must return a `PathSpec` or an
//! input error (exit code 2), never panic; an accepted path satisfies the
//! documented invariants (interface.md "path.csv").
#![no_main]

use boomplan::plan::path::{MERGE_M, parse_path};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match parse_path(data, "fuzz.csv") {
        Ok(p) => {
            let n = p.waypoints.len();
            assert!(n >= 2, "accepted {n} waypoints");
            assert_eq!(p.lines.len(), n);
            for w in &p.waypoints {
                assert!(w[0].is_finite() && w[1].is_finite());
            }
            for s in p.waypoints.windows(2) {
                let len = (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]);
                assert!(
                    len >= 0.5 * MERGE_M,
                    "segment of {len} m accepted (waypoints closer than MERGE_M merge)"
                );
            }
            if let Some(t) = &p.t {
                assert_eq!(t.len(), n);
                assert!(t.windows(2).all(|w| w[1] > w[0]), "t not increasing");
                assert!(t.iter().all(|v| v.is_finite()));
            }
            if let Some(phi) = &p.phi {
                assert_eq!(phi.len(), n);
                assert!(phi.iter().all(|v| v.is_finite()));
            }
            assert!(p.lines.windows(2).all(|w| w[1] > w[0]));
        }
        Err(e) => assert_eq!(e.exit_code(), 2, "{e}"),
    }
});
