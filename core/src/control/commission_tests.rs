//! Guided commissioning (command 7) as the PLC sees it, on a kinematic axis (its
//! sign optionally wired wrong), in simulated time.

use super::axis::{command, CommissionState};
use crate::commission::Failure;
use crate::config::{from_toml_str, Config};
use crate::contract::{FaultCode, Stage};
use crate::test_support::{KinematicAxis, SimulatedTime};

const T: usize = 1; // trolley

/// The trolley of `cfg` on a kinematic axis at `x` whose drive has `sign`.
fn rig(cfg: &Config, x: f64, sign: f64) -> KinematicAxis {
    KinematicAxis::new(cfg, T, x, sign)
}

/// The default config's healthy trolley at 5 m, `s` seconds into command 7.
fn commissioning_for(s: f64) -> KinematicAxis {
    let mut r = rig(&Config::default(), 5.0, 1.0);
    r.command(command::COMMISSION);
    r.run_for(s);
    r
}

/// The trolley's commissioning state.
fn state(r: &KinematicAxis) -> CommissionState {
    r.cycle.axes()[T].commission_status().state.clone()
}

/// a0 at rope 4 m and v_max 1 m/s, per cycle (+ float32 rounding).
const RAMP_STEP: f64 = 0.0025 + 1e-5;
const COMMISSIONING: u16 = Stage::Commissioning.code();

#[test]
fn command_7_runs_the_sequence_in_stage_11_and_finishes_with_a_report() {
    let cfg = Config::default();
    let mut r = rig(&cfg, 5.0, 1.0);
    r.command(command::COMMISSION);
    assert_eq!(r.o().command_result, 0);
    assert_eq!(r.o().stage, COMMISSIONING);
    assert!(r.run_until(200.0, |r| r.o().stage == Stage::Idle.code()));
    assert_eq!(r.o().fault, 0);
    assert!(r.max_step_mps <= RAMP_STEP, "stepped {}", r.max_step_mps);
    assert!(r.min_x_m >= 0.0 && r.max_x_m <= 30.0);
    let CommissionState::Finished(rep) = state(&r) else {
        panic!("{:?}", state(&r));
    };
    // A kinematic axis whose laser is stamped when read (the cycle's time): the
    // delay is half the reference's 10 ms hold.
    assert!(
        (rep.dead_time_s - 0.005).abs() < 0.002,
        "{}",
        rep.dead_time_s
    );
    assert_eq!(rep.braking_table.len(), 4);
    assert_eq!(rep.rope_length_m, 4.0);
}

#[test]
fn a_wrong_drive_sign_latches_fault_12_value_1_within_centimetres() {
    let cfg = Config::default();
    let mut r = rig(&cfg, 5.0, -1.0);
    r.command(command::COMMISSION);
    assert!(r.run_until(10.0, |r| r.o().fault != 0));
    assert_eq!(r.o().fault, FaultCode::CommissioningFailed.code());
    assert_eq!(r.o().fault_value, f32::from(Failure::SignWrong.code()));
    assert_eq!(r.o().stage, Stage::Faulted.code());
    assert!(r.run_until(5.0, |r| r.o().speed_ref_mps == 0.0));
    r.run_for(0.5);
    assert!(r.max_step_mps <= RAMP_STEP, "stepped {}", r.max_step_mps);
    assert!((r.x_m - 5.0).abs() < 0.1, "travelled to {}", r.x_m);
    // Cleared by command 3 once at rest.
    r.command(command::RESET);
    assert_eq!(r.o().fault, 0);
}

#[test]
fn command_7_is_refused_without_room_in_manual_mode_and_while_moving() {
    let narrow = from_toml_str(
        "[axes.trolley]\nv_max = 1.0\nv_min = 0.1\ndead_time_s = 0.15\n\
         braking_table = [[0.08, 0.017], [0.10, 0.020], [0.12, 0.024], [0.15, 0.030]]\n\
         braking_table_rope_length = 4.0\nposition_limits = [0.0, 1.0]\n\
         position_noise_m = 0.005\nposition_frozen_timeout_ms = 1000\n\
         [axes.bridge]\nv_max = 1.0\nv_min = 0.1\ndead_time_s = 0.15\n\
         braking_table = [[0.08, 0.017], [0.10, 0.020], [0.12, 0.024], [0.15, 0.030]]\n\
         braking_table_rope_length = 4.0\nposition_limits = [0.0, 30.0]\n\
         position_noise_m = 0.005\nposition_frozen_timeout_ms = 1000\n",
    )
    .expect("config");
    let mut r = rig(&narrow, 0.5, 1.0);
    r.command(command::COMMISSION);
    assert_eq!(r.o().command_result, FaultCode::CommissioningFailed.code());
    assert_eq!(r.o().fault, FaultCode::CommissioningFailed.code());
    assert_eq!(r.o().fault_value, f32::from(Failure::NoRoom.code()));
    r.run_for(0.5);
    assert_eq!(r.x_m, 0.5, "nothing moved");

    let cfg = Config::default();
    let mut r = rig(&cfg, 5.0, 1.0);
    r.inputs.axes[T].mode = 1;
    r.run_for(0.1);
    r.command(command::COMMISSION);
    assert_eq!(r.o().command_result, FaultCode::NotAllowed.code());

    let mut r = rig(&cfg, 5.0, 1.0);
    r.inputs.axes[T].target_m = 9.0;
    r.command(command::MOVE);
    r.run_for(0.5);
    r.command(command::COMMISSION);
    assert_eq!(r.o().command_result, FaultCode::NotAllowed.code());
    assert_ne!(r.o().stage, COMMISSIONING);
}

#[test]
fn command_2_aborts_with_a_ramp_and_a_move_meanwhile_is_refused() {
    let mut r = commissioning_for(8.0);
    assert_eq!(r.o().stage, COMMISSIONING);
    r.inputs.axes[T].target_m = 9.0;
    r.command(command::MOVE);
    assert_eq!(r.o().command_result, FaultCode::NotAllowed.code());
    assert_eq!(r.o().stage, COMMISSIONING, "the run goes on");
    r.command(command::STOP);
    assert_eq!(r.o().command_result, 0);
    assert_eq!(r.o().stage, Stage::Stopping.code());
    assert!(r.run_until(5.0, |r| r.o().stage == Stage::Idle.code()));
    assert_eq!(r.o().fault, 0);
    assert!(r.max_step_mps <= RAMP_STEP, "stepped {}", r.max_step_mps);
    assert!(matches!(
        state(&r),
        CommissionState::Failed {
            why: Failure::Stopped,
            ..
        }
    ));
}

#[test]
fn heartbeat_loss_mid_run_is_fault_1_with_a_ramp() {
    let mut r = commissioning_for(6.0);
    r.heartbeat = false;
    assert!(r.run_until(2.0, |r| r.o().fault != 0));
    assert_eq!(r.o().fault, FaultCode::HeartbeatLost.code());
    assert!(r.run_until(5.0, |r| r.o().speed_ref_mps == 0.0));
    r.run_for(0.5);
    assert!(r.max_step_mps <= RAMP_STEP, "stepped {}", r.max_step_mps);
    assert!(matches!(
        state(&r),
        CommissionState::Failed {
            why: Failure::Faulted,
            ..
        }
    ));
}
