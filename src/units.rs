//! Unit conversions between the boom file's engineering units and SI.
//!
//! The boom file gives pressures in bar, flows in L/min, bores in mm and
//! volumes in litres (interface.md); the physics (model.md) runs in SI:
//! Pa, m^3/s, m, m^3. Every conversion is written once here.

/// Pa per bar.
pub const PA_PER_BAR: f64 = 1e5;
/// (L/min) per (m^3/s): 1 m^3/s = 1000 L/s = 60 000 L/min.
pub const LPM_PER_M3S: f64 = 60_000.0;

/// bar -> Pa.
#[inline]
pub fn bar_to_pa(bar: f64) -> f64 {
    bar * PA_PER_BAR
}

/// Pa -> bar.
#[inline]
pub fn pa_to_bar(pa: f64) -> f64 {
    pa / PA_PER_BAR
}

/// L/min -> m^3/s.
#[inline]
pub fn lpm_to_m3s(lpm: f64) -> f64 {
    lpm / LPM_PER_M3S
}

/// m^3/s -> L/min.
#[inline]
pub fn m3s_to_lpm(q: f64) -> f64 {
    q * LPM_PER_M3S
}

/// mm -> m.
#[inline]
pub fn mm_to_m(mm: f64) -> f64 {
    mm * 1e-3
}

/// L -> m^3.
#[inline]
pub fn litre_to_m3(l: f64) -> f64 {
    l * 1e-3
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_round_trip() {
        assert_eq!(bar_to_pa(320.0), 3.2e7);
        assert_eq!(pa_to_bar(3.2e7), 320.0);
        assert_eq!(lpm_to_m3s(120.0), 0.002);
        assert!((m3s_to_lpm(lpm_to_m3s(180.0)) - 180.0).abs() < 1e-12);
        assert_eq!(mm_to_m(220.0), 0.22);
        assert_eq!(litre_to_m3(2.5), 0.0025);
    }
}
