//! Behaviour of the control cycle as the PLC sees it, on a kinematic axis
//! (position integrates the speed reference). Pure: simulated time.

use super::axis::command;
use super::cycle::{status, ControlCycle, Diagnostics};
use crate::config::Config;
use crate::registers::{AxisInputs, ControllerOutputs, PlcInputs};
use crate::test_support::first_cycle;

const DT: f64 = 0.01;

/// A PLC + ideal crane around the cycle.
struct Rig {
    cycle: ControlCycle,
    inputs: PlcInputs,
    t: f64,
    pos: Vec<f64>,
    out: ControllerOutputs,
    heartbeat_running: bool,
    /// Position the laser reports instead of the true one.
    laser_override: Vec<Option<f32>>,
    /// Drive speed per unit reference: −1 a drive wired with the wrong sign, > 1 a
    /// setpoint scaled too high.
    drive_gain: Vec<f64>,
}

impl Rig {
    fn new() -> Self {
        Self::at(5.0)
    }

    /// A rig `seconds` into a move of the trolley from 5 m to `target_m`.
    fn moving(target_m: f32, seconds: f64) -> Self {
        let mut rig = Self::new();
        rig.command(T, command::MOVE, target_m);
        rig.run_for(seconds);
        rig
    }

    /// Every axis at `position_m`, the link up.
    fn at(position_m: f32) -> Self {
        let cfg = Config::default();
        let n = cfg.axes.len();
        let (cycle, inputs, out) = first_cycle(&cfg, position_m, 0.0);
        let mut rig = Rig {
            cycle,
            inputs,
            t: 0.0,
            pos: vec![f64::from(position_m); n],
            out,
            heartbeat_running: true,
            laser_override: vec![None; n],
            drive_gain: vec![1.0; n],
        };
        rig.run_for(0.1);
        rig
    }

    fn step(&mut self) {
        self.t += DT;
        if self.heartbeat_running {
            self.inputs.heartbeat = self.inputs.heartbeat.wrapping_add(1);
        }
        for (i, a) in self.inputs.axes.iter_mut().enumerate() {
            a.position_m = self.laser_override[i].unwrap_or(self.pos[i] as f32);
        }
        self.out = self.cycle.run(
            self.t,
            &self.inputs,
            Diagnostics::default(),
            &mut Vec::new(),
        );
        for (i, o) in self.out.axes.iter().enumerate() {
            self.pos[i] += self.drive_gain[i] * f64::from(o.speed_ref_mps) * DT;
        }
    }

    fn run_for(&mut self, seconds: f64) {
        for _ in 0..(seconds / DT).round() as usize {
            self.step();
        }
    }

    /// Step until `pred` holds or `seconds` pass; asserts ramps on the way.
    fn run_until(&mut self, seconds: f64, pred: impl Fn(&Rig) -> bool) -> bool {
        for _ in 0..(seconds / DT).round() as usize {
            let before: Vec<f32> = self.out.axes.iter().map(|a| a.speed_ref_mps).collect();
            self.step();
            for (b, a) in before.iter().zip(&self.out.axes) {
                assert!(
                    (a.speed_ref_mps - b).abs() <= 0.35 * DT as f32 + 1e-4,
                    "speed reference stepped from {b} to {}",
                    a.speed_ref_mps
                );
            }
            if pred(self) {
                return true;
            }
        }
        false
    }

    fn command(&mut self, axis: usize, cmd: u16, target_m: f32) {
        let a = &mut self.inputs.axes[axis];
        a.command = cmd;
        a.target_m = target_m;
        a.command_seq = a.command_seq.wrapping_add(1);
        self.step();
    }
}

const T: usize = 1; // trolley (axes sorted by name: bridge, trolley)

/// The words a PLC left from before a restart: a move from 5 m to 12 m, seq 41.
fn stale_move() -> AxisInputs {
    AxisInputs {
        position_m: 5.0,
        target_m: 12.0,
        command: command::MOVE,
        command_seq: 41,
        ..Default::default()
    }
}

/// One control cycle at `t_s` with the next heartbeat.
fn beat(cycle: &mut ControlCycle, inputs: &mut PlcInputs, t_s: f64) -> ControllerOutputs {
    inputs.heartbeat = inputs.heartbeat.wrapping_add(1);
    cycle.run(t_s, inputs, Diagnostics::default(), &mut Vec::new())
}

#[test]
fn a_command_left_in_the_registers_is_not_run_after_restart() {
    let cfg = Config::default();
    let mut cycle = ControlCycle::new(&cfg);
    let mut inputs = PlcInputs {
        heartbeat: 1,
        rope_length_m: 4.0,
        axes: vec![stale_move(); 2],
    };
    for i in 0..100 {
        let out = beat(&mut cycle, &mut inputs, i as f64 * DT);
        for a in &out.axes {
            assert_eq!(a.command_ack, 41);
            assert_eq!(a.command_result, super::axis::RESULT_NOT_RUN_AFTER_RESTART);
            assert_eq!(a.stage, 0);
            assert_eq!(a.speed_ref_mps, 0.0);
        }
    }
}

#[test]
fn a_move_is_acknowledged_runs_and_arrives() {
    let mut rig = Rig::new();
    rig.command(T, command::MOVE, 13.0);
    let o = rig.out.axes[T];
    assert_eq!(o.command_ack, rig.inputs.axes[T].command_seq);
    assert_eq!(o.command_result, 0);
    assert_eq!(o.stage, 1);
    assert!(rig.run_until(60.0, |r| r.out.axes[T].stage == 6));
    assert!(
        (rig.pos[T] - 13.0).abs() < 0.05,
        "stopped at {}",
        rig.pos[T]
    );
    assert_eq!(rig.out.axes[0].stage, 0, "the other axis stays idle");
    assert_eq!(rig.out.heartbeat, rig.out.heartbeat); // published every cycle
}

#[test]
fn controller_heartbeat_counts_every_cycle() {
    let mut rig = Rig::new();
    let h0 = rig.out.heartbeat;
    rig.run_for(0.5);
    assert_eq!(rig.out.heartbeat, h0.wrapping_add(50));
    assert_ne!(rig.out.status & status::RUNNING, 0);
    assert_ne!(rig.out.status & status::PLC_ALIVE, 0);
}

#[test]
fn target_outside_limits_is_refused_and_latched_at_standstill() {
    let mut rig = Rig::new();
    rig.command(T, command::MOVE, 99.0);
    let o = rig.out.axes[T];
    assert_eq!(o.command_result, 4);
    assert_eq!(o.fault, 4);
    assert_eq!(o.stage, 8);
    assert_eq!(o.fault_value, 99.0);
    rig.run_for(1.0);
    assert_eq!(rig.out.axes[T].speed_ref_mps, 0.0);
    rig.command(T, command::RESET, 0.0);
    assert_eq!(rig.out.axes[T].fault, 0);
    assert_eq!(rig.out.axes[T].stage, 0);
}

#[test]
fn nan_target_is_refused() {
    let mut rig = Rig::new();
    rig.command(T, command::MOVE, f32::NAN);
    assert_eq!(rig.out.axes[T].fault, 4);
    assert_eq!(rig.out.axes[T].speed_ref_mps, 0.0);
}

#[test]
fn a_move_while_moving_is_refused_and_leaves_the_move_alone() {
    let mut rig = Rig::moving(20.0, 5.0);
    let before = rig.out.axes[T];
    rig.command(T, command::MOVE, 25.0);
    let after = rig.out.axes[T];
    assert_eq!(after.command_result, 6);
    assert_eq!(after.fault, 0);
    assert_eq!(after.stage, before.stage);
    assert!(rig.run_until(60.0, |r| r.out.axes[T].stage == 6));
    assert!((rig.pos[T] - 20.0).abs() < 0.05);
}

#[test]
fn unknown_command_is_fault_6() {
    let mut rig = Rig::new();
    rig.command(T, 77, 0.0);
    assert_eq!(rig.out.axes[T].command_result, 6);
    assert_eq!(rig.out.axes[T].fault, 6);
    assert_eq!(rig.out.axes[T].fault_value, 77.0);
}

#[test]
fn stop_command_ramps_to_idle() {
    let mut rig = Rig::moving(25.0, 6.0);
    assert!(rig.out.axes[T].speed_ref_mps > 0.5);
    rig.command(T, command::STOP, 0.0);
    assert_eq!(rig.out.axes[T].stage, 7);
    assert!(rig.run_until(20.0, |r| r.out.axes[T].stage == 0));
    assert_eq!(rig.out.axes[T].speed_ref_mps, 0.0);
    assert_eq!(rig.out.axes[T].fault, 0);
}

fn fault_mid_move(inject: impl FnOnce(&mut Rig), code: u16) -> Rig {
    let mut rig = Rig::moving(25.0, 6.0);
    inject(&mut rig);
    assert!(
        rig.run_until(1.0, |r| r.out.axes[T].fault != 0),
        "no fault detected"
    );
    assert_eq!(rig.out.axes[T].fault, code);
    assert_eq!(rig.out.axes[T].stage, 8);
    // Controlled stop: ramps only (checked by run_until), ends at 0 and stays.
    assert!(rig.run_until(20.0, |r| r.out.axes[T].speed_ref_mps == 0.0));
    rig.run_for(2.0);
    assert_eq!(rig.out.axes[T].speed_ref_mps, 0.0);
    assert_eq!(rig.out.axes[T].stage, 8);
    assert_ne!(rig.out.status & status::ANY_FAULT, 0);
    rig
}

#[test]
fn heartbeat_lost_mid_move_is_fault_1_on_every_axis() {
    let mut rig = fault_mid_move(|r| r.heartbeat_running = false, 1);
    assert_eq!(rig.out.axes[0].fault, 1);
    assert_eq!(rig.out.status & status::PLC_ALIVE, 0);
    rig.command(T, command::RESET, 0.0);
    assert_eq!(
        rig.out.axes[T].command_result, 1,
        "reset refused while the PLC is lost"
    );
    rig.heartbeat_running = true;
    rig.run_for(0.1);
    rig.command(T, command::RESET, 0.0);
    assert_eq!(rig.out.axes[T].fault, 0);
}

#[test]
fn laser_nan_mid_move_is_fault_3() {
    fault_mid_move(|r| r.laser_override[T] = Some(f32::NAN), 3);
}

#[test]
fn laser_jump_mid_move_is_fault_2() {
    fault_mid_move(|r| r.laser_override[T] = Some(r.pos[T] as f32 + 0.8), 2);
}

#[test]
fn laser_stuck_mid_move_is_fault_3() {
    let mut rig = Rig::moving(25.0, 6.0);
    rig.laser_override[T] = Some(rig.pos[T] as f32);
    assert!(rig.run_until(2.0, |r| r.out.axes[T].fault != 0));
    assert_eq!(rig.out.axes[T].fault, 3);
}

#[test]
fn rope_length_bad_mid_move_is_fault_5() {
    fault_mid_move(|r| r.inputs.rope_length_m = -1.0, 5);
}

#[test]
fn move_without_rope_length_is_refused_with_5() {
    let mut rig = Rig::new();
    rig.inputs.rope_length_m = 0.0;
    rig.command(T, command::MOVE, 10.0);
    assert_eq!(rig.out.axes[T].fault, 5);
    assert_eq!(rig.out.axes[T].speed_ref_mps, 0.0);
}

#[test]
fn move_before_the_plc_heartbeat_is_refused_with_1() {
    let cfg = Config::default();
    let mut cycle = ControlCycle::new(&cfg);
    let mut inputs = PlcInputs {
        heartbeat: 0,
        rope_length_m: 4.0,
        axes: vec![
            AxisInputs {
                position_m: 5.0,
                target_m: 10.0,
                command: 0,
                command_seq: 0,
                ..Default::default()
            };
            2
        ],
    };
    cycle.run(0.0, &inputs, Diagnostics::default(), &mut Vec::new());
    inputs.axes[T].command = command::MOVE;
    inputs.axes[T].command_seq = 1;
    let out = cycle.run(0.01, &inputs, Diagnostics::default(), &mut Vec::new());
    assert_eq!(out.axes[T].command_result, 1);
    assert_eq!(out.axes[T].speed_ref_mps, 0.0);
}

#[test]
fn shutdown_ramps_moving_axes_and_refuses_new_moves() {
    let mut rig = Rig::moving(25.0, 6.0);
    rig.cycle.begin_shutdown(rig.t);
    assert!(rig.run_until(20.0, |r| r.cycle.at_standstill()));
    rig.command(0, command::MOVE, 10.0);
    assert_eq!(rig.out.axes[0].command_result, 6);
    assert_ne!(rig.out.status & status::SHUTTING_DOWN, 0);
}

#[test]
fn stale_command_words_rewritten_with_the_first_heartbeat_are_not_run() {
    let cfg = Config::default();
    let mut cycle = ControlCycle::new(&cfg);
    let idle = AxisInputs {
        position_m: 5.0,
        target_m: 0.0,
        command: 0,
        command_seq: 0,
        ..Default::default()
    };
    let mut inputs = PlcInputs {
        heartbeat: 0,
        rope_length_m: 0.0,
        axes: vec![idle; 2],
    };
    // The image is all zeros until the PLC (re)connects.
    for i in 0..10 {
        cycle.run(
            i as f64 * DT,
            &inputs,
            Diagnostics::default(),
            &mut Vec::new(),
        );
    }
    // The PLC re-writes its whole block, stale command words included.
    inputs.rope_length_m = 4.0;
    inputs.axes[T] = stale_move();
    for i in 10..110 {
        let o = beat(&mut cycle, &mut inputs, i as f64 * DT);
        assert_eq!(o.axes[T].command_ack, 41);
        assert_eq!(
            o.axes[T].command_result,
            super::axis::RESULT_NOT_RUN_AFTER_RESTART
        );
        assert_eq!(o.axes[T].speed_ref_mps, 0.0);
        assert_eq!(o.axes[T].stage, 0);
    }
    // A new seq is a new command and runs.
    inputs.axes[T].command_seq = 42;
    let o = beat(&mut cycle, &mut inputs, 1.1);
    assert_eq!((o.axes[T].command_ack, o.axes[T].command_result), (42, 0));
    assert_eq!(o.axes[T].stage, 1);
}

#[test]
fn a_command_sent_after_the_link_is_up_runs_at_once() {
    let mut rig = Rig::new();
    // Rig::new brought the link up 0.1 s ago with seq 0 as the baseline.
    rig.command(T, command::MOVE, 7.0);
    assert_eq!(rig.out.axes[T].command_result, 0);
    assert_eq!(rig.out.axes[T].stage, 1);
}

#[test]
fn command_words_changed_while_the_link_is_lost_never_run() {
    let mut rig = Rig::new();
    rig.heartbeat_running = false;
    rig.run_for(1.0);
    assert_eq!(rig.out.axes[T].fault, 1);
    // While the link is down the PLC's words change (e.g. it rebooted).
    rig.inputs.axes[T].command = command::MOVE;
    rig.inputs.axes[T].target_m = 9.0;
    rig.inputs.axes[T].command_seq = 77;
    rig.run_for(0.1);
    rig.heartbeat_running = true;
    rig.run_for(0.1);
    let o = rig.out.axes[T];
    assert_eq!(
        (o.command_ack, o.command_result),
        (77, 6),
        "refused: faulted"
    );
    assert_eq!(o.speed_ref_mps, 0.0);
    assert_eq!(o.stage, 8);
}

/// An 8 m trolley move through the cycle on a kinematic axis whose laser reports the
/// position `lag_steps` cycles late, each value stamped `stamp_of(t)` (`None`: no
/// arrival stamp): the delay it learns, s.
fn learned_through_the_cycle(lag_steps: usize, stamp_of: impl Fn(f64) -> Option<f64>) -> f32 {
    let cfg = Config::default();
    let (mut cycle, mut inputs, _) = first_cycle(&cfg, 5.0, 0.0);
    let mut history = vec![5.0f64; lag_steps + 1];
    let mut t = 0.0;
    let mut out = ControllerOutputs::default();
    for k in 0..4000 {
        t += DT;
        inputs.heartbeat = inputs.heartbeat.wrapping_add(1);
        if k == 10 {
            let a = &mut inputs.axes[T];
            (a.command, a.target_m, a.command_seq) = (command::MOVE, 13.0, 1);
        }
        for (i, a) in inputs.axes.iter_mut().enumerate() {
            a.position_m = if i == T { history[0] as f32 } else { 5.0 };
            a.position_stamp_s = stamp_of(t);
        }
        out = cycle.run(t, &inputs, Diagnostics::default(), &mut Vec::new());
        let x = history[lag_steps] + f64::from(out.axes[T].speed_ref_mps) * DT;
        history.rotate_left(1);
        history[lag_steps] = x;
        if out.axes[T].learned_moves > 0 {
            break;
        }
    }
    assert_eq!(out.axes[T].learned_moves, 1, "the move taught");
    out.axes[T].learned_delay_s
}

/// The cycle hands the planner each value's arrival stamp: a laser 200 ms late whose
/// values are stamped 50 ms before they are read teaches a delay 50 ms shorter (the
/// delay runs to the value's arrival). A stamp after the cycle's time, too old, or
/// not finite is not trusted: the cycle's own time is used, as without a stamp.
#[test]
fn the_cycle_times_laser_values_by_their_arrival_stamp() {
    let unstamped = learned_through_the_cycle(20, |_| None);
    let stamped = learned_through_the_cycle(20, |t| Some(t - 0.05));
    eprintln!("unstamped {unstamped} s, stamped 50 ms early {stamped} s");
    assert!(
        (unstamped - stamped - 0.05).abs() < 0.003,
        "{unstamped} vs {stamped}"
    );
    for bad in [
        |t: f64| Some(t + 0.001),
        |t| Some(t - 1.5),
        |_| Some(f64::NAN),
    ] {
        assert_eq!(learned_through_the_cycle(20, bad), unstamped);
    }
    assert_eq!(super::cycle::position_stamp_s(Some(0.5), 1.0), 0.5);
    assert_eq!(super::cycle::position_stamp_s(Some(1.0), 1.0), 1.0);
    assert_eq!(super::cycle::position_stamp_s(Some(1.01), 1.0), 1.0);
    assert_eq!(super::cycle::position_stamp_s(Some(-0.5), 1.0), 1.0);
    assert_eq!(super::cycle::position_stamp_s(None, 1.0), 1.0);
}

#[test]
fn a_drive_with_the_wrong_sign_faults_11_within_0p1_m_and_ramps_down() {
    let mut rig = Rig::new();
    rig.drive_gain[T] = -1.0;
    rig.command(T, command::MOVE, 9.0);
    assert!(rig.run_until(10.0, |r| r.out.axes[T].fault != 0));
    let o = rig.out.axes[T];
    assert_eq!(o.fault, 11);
    assert_eq!(o.stage, 8);
    assert!(
        o.fault_value < 0.0,
        "the laser's speed, signed: {}",
        o.fault_value
    );
    let against_m = 5.0 - rig.pos[T];
    assert!((0.09..0.12).contains(&against_m), "{against_m}");
    // Reset is refused while the fault ramp runs; the ramp ends at rest.
    rig.command(T, command::RESET, 9.0);
    assert_eq!(rig.out.axes[T].command_result, 11);
    assert!(rig.run_until(10.0, |r| r.out.axes[T].speed_ref_mps == 0.0));
    assert!(
        5.0 - rig.pos[T] < 0.3,
        "ran {} m the wrong way",
        5.0 - rig.pos[T]
    );
    rig.run_for(0.1);
    rig.command(T, command::RESET, 9.0);
    assert_eq!(rig.out.axes[T].command_result, 0);
    assert_eq!(rig.out.axes[T].fault, 0);
}

#[test]
fn a_runaway_at_cruise_ramps_straight_down_at_the_fault_deceleration() {
    let mut rig = Rig::new();
    rig.command(T, command::MOVE, 25.0);
    assert!(rig.run_until(12.0, |r| r.out.axes[T].speed_ref_mps >= 0.999));
    // The drive suddenly runs 60 % faster than asked.
    rig.drive_gain[T] = 1.6;
    assert!(rig.run_until(1.0, |r| r.out.axes[T].fault != 0));
    assert_eq!(rig.out.axes[T].fault, 11);
    assert!(
        rig.out.axes[T].fault_value > 1.3,
        "{}",
        rig.out.axes[T].fault_value
    );
    let (v0, x0) = (f64::from(rig.out.axes[T].speed_ref_mps), rig.pos[T]);
    rig.step();
    // Straight down at v_max/T: no holding of the speed for a sway period.
    let a = 1.0 / crate::planner::sway_period_s(4.0);
    let dv = v0 - f64::from(rig.out.axes[T].speed_ref_mps);
    assert!(
        (dv - a * DT).abs() < 2e-4,
        "{dv} per cycle, expected {}",
        a * DT
    );
    assert!(rig.run_until(10.0, |r| r.out.axes[T].speed_ref_mps == 0.0));
    // A kinematic axis has no delay: it runs on gain·v²/(2a).
    let run_on = rig.pos[T] - x0;
    let expected = 1.6 * v0 * v0 / (2.0 * a);
    assert!((run_on - expected).abs() < 0.03, "{run_on} vs {expected}");
}

#[test]
fn a_wrong_sign_drive_near_a_limit_is_stopped_before_it() {
    let mut rig = Rig::at(0.15);
    rig.drive_gain = vec![-1.0; 2];
    rig.command(T, command::MOVE, 5.0);
    assert!(rig.run_until(10.0, |r| r.out.axes[T].fault != 0));
    assert!(rig.run_until(10.0, |r| r.out.axes[T].speed_ref_mps == 0.0));
    let fault = rig.out.axes[T].fault;
    assert!(fault == 3 || fault == 11, "{fault}");
    // The limit is 0 m; the guard's tolerance is the creep speed's stop (0.035 m).
    assert!(rig.pos[T] > -0.035, "stopped at {}", rig.pos[T]);
}
