//! One axis of the simulated PLC: its register slots, its plant, the command
//! words it writes and what it read back from the daemon.

use crane_planner::plant::Plant;

use super::SimError;
use crate::layout::{Layout, Slot};
use crate::report::{CommandRecord, Learned, MoveRecord};

pub(super) struct AxisSlots {
    pub(super) position: Slot,
    pub(super) target: Slot,
    pub(super) command: Slot,
    pub(super) command_seq: Slot,
    pub(super) command_ack: Slot,
    pub(super) command_result: Slot,
    pub(super) speed_ref: Slot,
    pub(super) stage: Slot,
    pub(super) fault: Slot,
    pub(super) remaining: Slot,
    pub(super) sway: Slot,
    pub(super) learned_delay: Slot,
    pub(super) learned_speed_ratio: Slot,
    pub(super) learned_moves: Slot,
}

impl AxisSlots {
    pub(super) fn new(layout: &Layout, axis: &str) -> Result<Self, SimError> {
        let s = |f: &str| layout.slot(&format!("{axis}.{f}"));
        Ok(Self {
            position: s("position")?,
            target: s("target")?,
            command: s("command")?,
            command_seq: s("command_seq")?,
            command_ack: s("command_ack")?,
            command_result: s("command_result")?,
            speed_ref: s("speed_ref")?,
            stage: s("stage")?,
            fault: s("fault")?,
            remaining: s("remaining")?,
            sway: s("sway")?,
            learned_delay: s("learned_delay_s")?,
            learned_speed_ratio: s("learned_speed_ratio")?,
            learned_moves: s("learned_moves")?,
        })
    }
}

pub(super) struct Pending {
    pub(super) seq: u16,
    pub(super) issued_t_s: f64,
    pub(super) record: usize,
    pub(super) expect_result: Option<u16>,
}

pub(super) struct AxisSim {
    pub(super) name: String,
    pub(super) slots: AxisSlots,
    pub(super) plant: Plant,
    pub(super) initial_position_m: f64,
    // Read from the daemon.
    pub(super) speed_ref_mps: f64,
    pub(super) stage: u16,
    pub(super) fault: u16,
    pub(super) remaining_m: f64,
    pub(super) sway_deg: f64,
    pub(super) ack: u16,
    pub(super) result: u16,
    pub(super) learned: Learned,
    // The PLC's command words.
    pub(super) target_m: f64,
    pub(super) command: u16,
    pub(super) seq: u16,
    pub(super) pending: Option<Pending>,
    // Injected laser faults.
    pub(super) laser_offset_m: f64,
    pub(super) laser_stuck_m: Option<f64>,
    pub(super) laser_nan_until_s: Option<f64>,
    pub(super) last_laser_m: f64,
    // What the drive gets this cycle.
    pub(super) drive_ref_mps: f64,
    /// The PLC holds this drive at 0 after a link or daemon loss (see `run`).
    pub(super) inhibit: bool,
    /// The daemon says not moving, the drive has reference 0 and stands still.
    pub(super) at_rest: bool,
    // Statistics.
    pub(super) prev_ref_mps: Option<f64>,
    pub(super) max_ref_step_mps: f64,
    pub(super) max_speed_ref_mps: f64,
    pub(super) max_sway_rad: f64,
    pub(super) faults_seen: Vec<u16>,
    pub(super) move_target_m: Option<f64>,
    pub(super) move_started_s: Option<f64>,
    pub(super) move_time_s: Option<f64>,
    pub(super) commands: Vec<CommandRecord>,
    pub(super) moves: Vec<MoveRecord>,
    /// The learned registers when the current move was accepted.
    pub(super) learned_at_start: Learned,
    /// The load's sway state (θ, θ'/ω) and plant time when it was accepted.
    pub(super) sway_at_start: (f64, f64, f64),
}

/// (θ, θ'/ω) of the plant's pendulum, rad: its amplitude is the residual sway.
pub(super) fn sway_state(p: &Plant) -> (f64, f64) {
    let omega = (crane_planner::planner::G_MPS2 / p.rope_length_m()).sqrt();
    (p.sway_rad(), p.sway_rate_radps() / omega)
}

/// The sway this move added: the state at rest minus where the sway it
/// started with would be by now on its own (linear pendulum, constant rope:
/// z = θ + iθ'/ω turns by −ωΔt), rad.
pub(super) fn added_sway_rad(p: &Plant, start: (f64, f64, f64)) -> f64 {
    let omega = (crane_planner::planner::G_MPS2 / p.rope_length_m()).sqrt();
    let (th, w) = sway_state(p);
    let phi = -omega * (p.time_s() - start.2);
    let (c, s) = (phi.cos(), phi.sin());
    let free = (start.0 * c - start.1 * s, start.0 * s + start.1 * c);
    (th - free.0).hypot(w - free.1)
}

impl AxisSim {
    pub(super) fn laser_m(&mut self, t_s: Option<f64>) -> f64 {
        let v = if let Some(s) = self.laser_stuck_m {
            s
        } else {
            self.plant.laser_position_m() + self.laser_offset_m
        };
        let nan = matches!((self.laser_nan_until_s, t_s), (Some(until), Some(t)) if t < until);
        self.last_laser_m = if nan { f64::NAN } else { v };
        self.last_laser_m
    }
}

#[cfg(test)]
mod sway_tests {
    use super::*;
    use crane_planner::plant::PlantParams;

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
