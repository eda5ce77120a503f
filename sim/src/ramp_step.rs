//! How large a step of the speed reference is, as a PLC that reads it sees it: the
//! measure behind crane-sim's `max_ref_step_mps` and the tests' ramp checks.

/// The daemon's default control cycle: the unit a reference step is measured in, s.
pub const CONTROL_CYCLE_S: f64 = 0.01;

/// The change of the reference between two reads `dt_s` apart, per control cycle: on a
/// loaded machine one PLC cycle can span several of the daemon's, each allowed its own
/// ramp step. Normalised over at most 10 cycles, so that a real step (cruise to 0 at
/// once) still shows far above any ramp.
pub fn per_cycle(dv_mps: f64, dt_s: f64) -> f64 {
    dv_mps.abs() / (dt_s / CONTROL_CYCLE_S).clamp(1.0, 10.0)
}

#[cfg(test)]
mod tests {
    use super::per_cycle;

    #[test]
    fn a_late_read_shares_its_change_among_the_cycles_it_spans_but_a_step_still_shows() {
        assert!((per_cycle(-0.0025, 0.004) - 0.0025).abs() < 1e-12);
        assert!((per_cycle(0.03, 0.03) - 0.01).abs() < 1e-12);
        // Cruise to 0 at once, read half a second later: still 0.1 m/s per cycle.
        assert!((per_cycle(-1.0, 0.5) - 0.1).abs() < 1e-12);
    }
}
