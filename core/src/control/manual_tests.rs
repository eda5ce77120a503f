//! Manual mode as the PLC sees it (issue 11), on a kinematic axis in simulated time.

use super::axis::command;
use crate::config::Config;
use crate::contract::{Mode, Stage};
use crate::test_support::{KinematicAxis, SimulatedTime};

const DT: f64 = KinematicAxis::DT_S;
const T: usize = 1; // trolley

/// The default config's trolley on a kinematic axis at `x`.
fn at(x: f64) -> KinematicAxis {
    KinematicAxis::new(&Config::default(), T, x, 1.0)
}

/// In manual mode at `x`, the joystick read released once (so a deflection is taken).
fn in_manual_at(x: f64) -> KinematicAxis {
    let mut r = at(x);
    r.mode(MANUAL);
    r.hold(0.0, 0.1);
    r
}

/// What the operator does on the trolley.
trait Operator {
    /// Hold the joystick at `v` for `s` seconds.
    fn hold(&mut self, v: f32, s: f64);
    /// Switch the mode register to `m`; one cycle.
    fn mode(&mut self, m: u16);
    /// Deflect the joystick to `v` (taken by the next cycle).
    fn joystick(&mut self, v: f32);
    /// No speed reference.
    fn at_rest(&self) -> bool;
}

impl Operator for KinematicAxis {
    fn hold(&mut self, v: f32, s: f64) {
        self.joystick(v);
        self.run_for(s);
    }
    fn mode(&mut self, m: u16) {
        self.inputs.axes[T].mode = m;
        self.step();
    }
    fn joystick(&mut self, v: f32) {
        self.inputs.axes[T].manual_speed_mps = v;
    }
    fn at_rest(&self) -> bool {
        self.o().speed_ref_mps == 0.0
    }
}

const MANUAL: u16 = Mode::Manual.code();
const STAGE_MANUAL: u16 = Stage::Manual.code();

#[test]
fn manual_mode_follows_the_joystick_with_ramps_and_stops_on_release() {
    let mut r = at(5.0);
    r.joystick(0.5);
    r.mode(MANUAL);
    assert_eq!(r.o().stage, STAGE_MANUAL);
    // Deflected when the mode changed: nothing moves until it reads 0.
    r.run_for(2.0);
    assert_eq!(r.o().speed_ref_mps, 0.0);
    r.hold(0.0, 0.1);
    r.hold(0.5, 10.0);
    assert!(
        (f64::from(r.o().speed_ref_mps) - 0.5).abs() < 1e-6,
        "{}",
        r.o().speed_ref_mps
    );
    assert_eq!(r.o().stage, STAGE_MANUAL);
    r.joystick(0.0);
    assert!(r.run_until(20.0, KinematicAxis::at_rest));
    r.run_for(1.0);
    assert!(r.at_rest());
    // The acceleration limit (v_max/T at 4 m) per 10 ms cycle, never a step.
    assert!(r.max_step_mps <= 0.25 * DT + 1e-6, "{}", r.max_step_mps);
    assert!(r.x_m > 9.0, "moved to {}", r.x_m);
}

#[test]
fn command_1_is_refused_with_6_in_manual_mode() {
    let mut r = at(5.0);
    r.mode(MANUAL);
    r.inputs.axes[T].target_m = 10.0;
    r.command(command::MOVE);
    assert_eq!(r.o().command_result, 6);
    assert_eq!(r.o().fault, 6, "latched at standstill, as any refused move");
    r.command(command::RESET);
    assert_eq!(r.o().fault, 0);
    // While moving it is refused and the motion goes on.
    r.hold(0.0, 0.1);
    r.hold(0.6, 6.0);
    r.command(command::MOVE);
    assert_eq!(r.o().command_result, 6);
    assert_eq!(r.o().fault, 0);
    assert!(r.o().speed_ref_mps > 0.3);
}

#[test]
fn a_mode_change_while_moving_waits_for_standstill() {
    let mut r = in_manual_at(5.0);
    r.hold(0.4, 5.0);
    r.mode(Mode::Positioning.code());
    r.run_for(2.0);
    assert_eq!(r.o().stage, STAGE_MANUAL, "not taken while moving");
    assert!(r.o().speed_ref_mps > 0.3, "still following the joystick");
    r.joystick(0.0);
    assert!(r.run_until(20.0, |r| r.o().stage == Stage::Idle.code()));
    assert!(r.at_rest());
    // Back in positioning: a move runs.
    r.inputs.axes[T].target_m = (r.x_m + 3.0) as f32;
    r.command(command::MOVE);
    assert_eq!(r.o().command_result, 0);
    assert_eq!(r.o().stage, Stage::Accelerate.code());
}

#[test]
fn heartbeat_loss_in_manual_is_fault_1_with_a_ramped_stop_and_no_restart_on_reset() {
    let mut r = in_manual_at(5.0);
    r.hold(0.8, 8.0);
    r.heartbeat = false;
    assert!(r.run_until(1.0, |r| r.o().fault == 1));
    assert_eq!(r.o().stage, Stage::Faulted.code());
    r.max_step_mps = 0.0;
    assert!(r.run_until(20.0, KinematicAxis::at_rest));
    assert!(
        r.max_step_mps <= 0.25 * DT + 1e-6,
        "ramped: {}",
        r.max_step_mps
    );
    r.heartbeat = true;
    r.run_for(0.2);
    r.command(command::RESET);
    assert_eq!(r.o().fault, 0);
    // The joystick is still held: nothing moves until it reads 0.
    r.run_for(2.0);
    assert!(r.at_rest());
    assert_eq!(r.o().stage, STAGE_MANUAL);
    r.hold(0.0, 0.1);
    r.hold(0.3, 3.0);
    assert!(r.o().speed_ref_mps > 0.1);
}

#[test]
fn command_2_in_manual_stops_until_the_joystick_is_released() {
    let mut r = in_manual_at(5.0);
    r.hold(-0.5, 8.0);
    r.command(command::STOP);
    assert_eq!(r.o().command_result, 0);
    assert_eq!(r.o().stage, Stage::Stopping.code());
    assert!(r.run_until(20.0, KinematicAxis::at_rest));
    assert_eq!(r.o().stage, STAGE_MANUAL);
    r.run_for(2.0);
    assert!(r.at_rest(), "held joystick ignored after the stop");
}

#[test]
fn bad_manual_inputs_latch_faults_and_never_move() {
    // An unknown mode: fault 6 with the value.
    let mut r = at(5.0);
    r.mode(7);
    assert_eq!(r.o().fault, 6);
    assert_eq!(r.o().fault_value, 7.0);
    assert_eq!(r.o().stage, Stage::Faulted.code());
    // A NaN joystick in manual mode: fault 6.
    let mut r = at(5.0);
    r.mode(MANUAL);
    r.joystick(f32::NAN);
    r.step();
    assert_eq!(r.o().fault, 6);
    r.run_for(1.0);
    assert!(r.at_rest());
    // A deflected joystick with a bad rope: fault 5, nothing moves.
    let mut r = in_manual_at(5.0);
    r.inputs.rope_length_m = f32::NAN;
    r.hold(0.5, 1.0);
    assert_eq!(r.o().fault, 5);
    assert!(r.at_rest());
}

#[test]
fn held_towards_a_limit_it_stops_inside_it() {
    let mut r = in_manual_at(25.0);
    r.hold(1.0, 30.0);
    assert!(r.at_rest());
    assert!(r.x_m <= 30.0 && r.x_m >= 29.5, "{}", r.x_m);
    assert_eq!(r.o().fault, 0);
    r.hold(-0.5, 8.0);
    assert!(r.x_m < 28.0, "moves away: {}", r.x_m);
}
