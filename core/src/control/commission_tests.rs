//! Guided commissioning (command 7) as the PLC sees it, on a kinematic axis (its
//! sign optionally wired wrong), in simulated time.

use super::axis::{command, CommissionState};
use super::cycle::{ControlCycle, Diagnostics};
use crate::commission::Failure;
use crate::config::{from_toml_str, Config};
use crate::contract::{FaultCode, Stage};
use crate::registers::{AxisOutputs, ControllerOutputs, PlcInputs};
use crate::test_support::first_cycle;

const DT: f64 = 0.01;
const T: usize = 1; // trolley

struct Rig {
    cycle: ControlCycle,
    inputs: PlcInputs,
    out: ControllerOutputs,
    t: f64,
    x: f64,
    /// +1 healthy, −1 the drive's sign wired wrong.
    sign: f64,
    heartbeat: bool,
    max_step: f64,
    min_x: f64,
    max_x: f64,
}

impl Rig {
    fn new(cfg: &Config, x: f64, sign: f64) -> Self {
        let (cycle, inputs, out) = first_cycle(cfg, x as f32, 0.0);
        let mut r = Rig {
            cycle,
            inputs,
            out,
            t: 0.0,
            x,
            sign,
            heartbeat: true,
            max_step: 0.0,
            min_x: x,
            max_x: x,
        };
        r.run_for(0.1);
        r
    }
    fn o(&self) -> AxisOutputs {
        self.out.axes[T]
    }
    fn step(&mut self) {
        self.t += DT;
        if self.heartbeat {
            self.inputs.heartbeat = self.inputs.heartbeat.wrapping_add(1);
        }
        self.inputs.axes[T].position_m = self.x as f32;
        let before = self.o().speed_ref_mps;
        self.out = self.cycle.run(
            self.t,
            &self.inputs,
            Diagnostics::default(),
            &mut Vec::new(),
        );
        let r = f64::from(self.o().speed_ref_mps);
        self.max_step = self.max_step.max((r - f64::from(before)).abs());
        self.x += self.sign * r * DT;
        self.min_x = self.min_x.min(self.x);
        self.max_x = self.max_x.max(self.x);
    }
    fn run_for(&mut self, s: f64) {
        for _ in 0..(s / DT).round() as usize {
            self.step();
        }
    }
    fn run_until(&mut self, s: f64, pred: impl Fn(&Rig) -> bool) -> bool {
        for _ in 0..(s / DT).round() as usize {
            self.step();
            if pred(self) {
                return true;
            }
        }
        false
    }
    fn command(&mut self, cmd: u16) {
        let a = &mut self.inputs.axes[T];
        a.command = cmd;
        a.command_seq = a.command_seq.wrapping_add(1);
        self.step();
    }
    fn state(&self) -> CommissionState {
        self.cycle.axes()[T].commission_status().state.clone()
    }
}

/// a0 at rope 4 m and v_max 1 m/s, per cycle (+ float32 rounding).
const RAMP_STEP: f64 = 0.0025 + 1e-5;
const COMMISSIONING: u16 = Stage::Commissioning.code();

#[test]
fn command_7_runs_the_sequence_in_stage_11_and_finishes_with_a_report() {
    let cfg = Config::default();
    let mut r = Rig::new(&cfg, 5.0, 1.0);
    r.command(command::COMMISSION);
    assert_eq!(r.o().command_result, 0);
    assert_eq!(r.o().stage, COMMISSIONING);
    assert!(r.run_until(200.0, |r| r.o().stage == Stage::Idle.code()));
    assert_eq!(r.o().fault, 0);
    assert!(r.max_step <= RAMP_STEP, "stepped {}", r.max_step);
    assert!(r.min_x >= 0.0 && r.max_x <= 30.0);
    let CommissionState::Finished(rep) = r.state() else {
        panic!("{:?}", r.state());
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
    let mut r = Rig::new(&cfg, 5.0, -1.0);
    r.command(command::COMMISSION);
    assert!(r.run_until(10.0, |r| r.o().fault != 0));
    assert_eq!(r.o().fault, FaultCode::CommissioningFailed.code());
    assert_eq!(r.o().fault_value, f32::from(Failure::SignWrong.code()));
    assert_eq!(r.o().stage, Stage::Faulted.code());
    assert!(r.run_until(5.0, |r| r.o().speed_ref_mps == 0.0));
    r.run_for(0.5);
    assert!(r.max_step <= RAMP_STEP, "stepped {}", r.max_step);
    assert!((r.x - 5.0).abs() < 0.1, "travelled to {}", r.x);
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
    let mut r = Rig::new(&narrow, 0.5, 1.0);
    r.command(command::COMMISSION);
    assert_eq!(r.o().command_result, FaultCode::CommissioningFailed.code());
    assert_eq!(r.o().fault, FaultCode::CommissioningFailed.code());
    assert_eq!(r.o().fault_value, f32::from(Failure::NoRoom.code()));
    r.run_for(0.5);
    assert_eq!(r.x, 0.5, "nothing moved");

    let cfg = Config::default();
    let mut r = Rig::new(&cfg, 5.0, 1.0);
    r.inputs.axes[T].mode = 1;
    r.run_for(0.1);
    r.command(command::COMMISSION);
    assert_eq!(r.o().command_result, FaultCode::NotAllowed.code());

    let mut r = Rig::new(&cfg, 5.0, 1.0);
    r.inputs.axes[T].target_m = 9.0;
    r.command(command::MOVE);
    r.run_for(0.5);
    r.command(command::COMMISSION);
    assert_eq!(r.o().command_result, FaultCode::NotAllowed.code());
    assert_ne!(r.o().stage, COMMISSIONING);
}

#[test]
fn command_2_aborts_with_a_ramp_and_a_move_meanwhile_is_refused() {
    let cfg = Config::default();
    let mut r = Rig::new(&cfg, 5.0, 1.0);
    r.command(command::COMMISSION);
    r.run_for(8.0);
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
    assert!(r.max_step <= RAMP_STEP, "stepped {}", r.max_step);
    assert!(matches!(
        r.state(),
        CommissionState::Failed {
            why: Failure::Stopped,
            ..
        }
    ));
}

#[test]
fn heartbeat_loss_mid_run_is_fault_1_with_a_ramp() {
    let cfg = Config::default();
    let mut r = Rig::new(&cfg, 5.0, 1.0);
    r.command(command::COMMISSION);
    r.run_for(6.0);
    r.heartbeat = false;
    assert!(r.run_until(2.0, |r| r.o().fault != 0));
    assert_eq!(r.o().fault, FaultCode::HeartbeatLost.code());
    assert!(r.run_until(5.0, |r| r.o().speed_ref_mps == 0.0));
    r.run_for(0.5);
    assert!(r.max_step <= RAMP_STEP, "stepped {}", r.max_step);
    assert!(matches!(
        r.state(),
        CommissionState::Failed {
            why: Failure::Faulted,
            ..
        }
    ));
}
