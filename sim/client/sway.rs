//! The load's sway as the PLC's report measures it: the pendulum state and
//! the sway a move added on top of the one it started with.

use crane_sim::plant::Plant;

/// (θ, θ'/ω) of the plant's pendulum, rad: its amplitude is the residual sway.
pub(super) fn sway_state(p: &Plant) -> (f64, f64) {
    let omega = (crane_core::planner::G_MPS2 / p.rope_length_m()).sqrt();
    (p.sway_rad(), p.sway_rate_radps() / omega)
}

/// The sway this move added: the state at rest minus where the sway it
/// started with would be by now on its own (linear pendulum, constant rope:
/// z = θ + iθ'/ω turns by −ωΔt), rad.
pub(super) fn added_sway_rad(p: &Plant, start: (f64, f64, f64)) -> f64 {
    let omega = (crane_core::planner::G_MPS2 / p.rope_length_m()).sqrt();
    let (th, w) = sway_state(p);
    let phi = -omega * (p.time_s() - start.2);
    let (c, s) = (phi.cos(), phi.sin());
    let free = (start.0 * c - start.1 * s, start.0 * s + start.1 * c);
    (th - free.0).hypot(w - free.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crane_sim::plant::PlantParams;

    #[test]
    fn a_free_swing_adds_nothing_and_a_push_adds_its_own_sway() {
        let mut p = Plant::new(PlantParams {
            initial_sway_rad: 0.01,
            ..PlantParams::ideal(4.0)
        })
        .unwrap();
        let (th, w) = sway_state(&p);
        let start = (th, w, p.time_s());
        for _ in 0..300 {
            p.step(0.01, 0.0);
        }
        let free = added_sway_rad(&p, start);
        assert!(free < 2e-4, "free swing counted as added: {free}");
        assert!((p.residual_sway_rad() - 0.01).abs() < 2e-4);
        // A short push at standstill adds sway of its own.
        let (th, w) = sway_state(&p);
        let start = (th, w, p.time_s());
        for i in 0..200 {
            p.step(0.01, if i < 50 { 0.5 } else { 0.0 });
        }
        assert!(added_sway_rad(&p, start) > 0.01);
    }
}
