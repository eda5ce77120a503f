//! The router through the whole control cycle (pure, simulated time).

use crate::config::{from_toml_str, Config};
use crate::contract::{command, CommandResult, Stage};
use crate::control::cycle::{ControlCycle, Diagnostics};
use crate::registers::{AxisInputs, PlcInputs};

use crate::test_support::PRESS_TOML as ZONED;

struct Rig {
    cycle: ControlCycle,
    inputs: PlcInputs,
    t_s: f64,
}

impl Rig {
    fn new(cfg: &Config, bridge_m: f32, trolley_m: f32) -> Self {
        let axis = |p: f32| AxisInputs {
            position_m: p,
            target_m: p,
            ..Default::default()
        };
        let mut r = Rig {
            cycle: ControlCycle::new(cfg),
            inputs: PlcInputs {
                heartbeat: 0,
                rope_length_m: 4.0,
                axes: vec![axis(bridge_m), axis(trolley_m)],
            },
            t_s: 0.0,
        };
        // Bring the PLC link up (baselines taken).
        for _ in 0..3 {
            r.step();
        }
        r
    }

    fn step(&mut self) -> crate::registers::ControllerOutputs {
        self.t_s += 0.01;
        self.inputs.heartbeat = self.inputs.heartbeat.wrapping_add(1);
        let mut events = Vec::new();
        self.cycle
            .run(self.t_s, &self.inputs, Diagnostics::default(), &mut events)
    }

    /// Command `cmd` on the axes in `which` in one write.
    fn command(&mut self, which: &[usize], cmd: u16, destination: u16, target_m: f32) {
        for &i in which {
            let a = &mut self.inputs.axes[i];
            a.command = cmd;
            a.destination = destination;
            a.target_m = target_m;
            a.command_seq = a.command_seq.wrapping_add(1);
        }
    }
}

#[test]
fn unknown_or_axis_less_destinations_are_refused_with_10_and_nothing_latches() {
    let cfg = from_toml_str(ZONED).unwrap();
    let mut r = Rig::new(&cfg, 5.0, 1.0);
    r.command(&[0, 1], command::DESTINATION, 99, 0.0);
    let out = r.step();
    for a in &out.axes {
        assert_eq!(a.command_result, CommandResult::UNKNOWN_DESTINATION);
        assert_eq!(
            (a.fault, a.stage, a.speed_ref_mps),
            (0, Stage::Idle.code(), 0.0)
        );
    }
    // Destination 3 has no bridge coordinate: 10 on the bridge; the trolley goes.
    r.command(&[0, 1], command::DESTINATION, 3, 0.0);
    let out = r.step();
    assert_eq!(
        out.axes[0].command_result,
        CommandResult::UNKNOWN_DESTINATION
    );
    assert_eq!(out.axes[1].command_result, CommandResult::ACCEPTED);
    assert!(
        (out.axes[1].remaining_m - 1.0).abs() < 1e-6,
        "{:?}",
        out.axes[1]
    );
}

#[test]
fn a_target_inside_a_zone_or_a_blocked_path_is_refused_with_9() {
    let cfg = from_toml_str(ZONED).unwrap();
    // The bridge to 12 m with the trolley at 4 m: inside the press.
    let mut r = Rig::new(&cfg, 5.0, 4.0);
    r.command(&[0], command::DESTINATION, 2, 0.0);
    let out = r.step();
    assert_eq!(out.axes[0].command_result, CommandResult::NO_CLEAR_PATH);
    assert_eq!((out.axes[0].fault, out.axes[0].speed_ref_mps), (0, 0.0));
    // Command 1 to 19 m across it: blocked too (the trolley is not commanded).
    r.command(&[0], command::MOVE, 0, 19.0);
    let out = r.step();
    assert_eq!(out.axes[0].command_result, CommandResult::NO_CLEAR_PATH);
    for _ in 0..50 {
        let out = r.step();
        assert_eq!(out.axes[0].speed_ref_mps, 0.0);
    }
    // With the trolley out of the press's span the same move goes.
    r.inputs.axes[1].position_m = 1.0;
    r.command(&[0], command::MOVE, 0, 19.0);
    let out = r.step();
    assert_eq!(out.axes[0].command_result, CommandResult::ACCEPTED);
}

#[test]
fn a_diagonal_across_the_press_holds_the_trolley_until_the_bridge_passed() {
    let cfg = from_toml_str(ZONED).unwrap();
    let mut r = Rig::new(&cfg, 5.0, 1.0);
    r.command(&[0, 1], command::DESTINATION, 1, 0.0);
    let out = r.step();
    assert_eq!(out.axes[0].command_result, CommandResult::ACCEPTED);
    assert_eq!(out.axes[1].command_result, CommandResult::ACCEPTED);
    assert_eq!(out.axes[1].stage, Stage::Waiting.code());
    assert!((out.axes[1].remaining_m - 7.0).abs() < 1e-6);
    // The bridge runs (laser follows the reference), the trolley waits until
    // the bridge is past 14 m + clearance + sway bound.
    let mut released_at = None;
    for _ in 0..6000 {
        let out = r.step();
        let b = &mut r.inputs.axes[0];
        b.position_m += out.axes[0].speed_ref_mps * 0.01;
        if out.axes[1].stage != Stage::Waiting.code() && released_at.is_none() {
            released_at = Some(b.position_m);
        }
        if released_at.is_none() {
            assert_eq!(out.axes[1].speed_ref_mps, 0.0);
        }
    }
    let at = released_at.expect("released");
    assert!((14.2..15.0).contains(&at), "released at {at}");
}

/// Run `n` cycles (at least one) with both lasers following the references
/// of the cycle before.
fn follow(r: &mut Rig, n: usize) -> crate::registers::ControllerOutputs {
    let mut out = r.step();
    for _ in 1..n.max(1) {
        for i in 0..2 {
            r.inputs.axes[i].position_m += out.axes[i].speed_ref_mps * 0.01;
        }
        out = r.step();
    }
    for i in 0..2 {
        r.inputs.axes[i].position_m += out.axes[i].speed_ref_mps * 0.01;
    }
    out
}

#[test]
fn a_stop_drops_the_held_move_and_a_leader_at_rest_short_of_the_gate_releases_or_drops_it() {
    let cfg = from_toml_str(ZONED).unwrap();
    let mut r = Rig::new(&cfg, 5.0, 1.0);
    r.command(&[0, 1], command::DESTINATION, 1, 0.0);
    r.step();
    r.command(&[1], command::STOP, 0, 0.0);
    let out = r.step();
    assert_eq!(out.axes[1].stage, Stage::Idle.code());
    // The bridge stopped before the press: the trolley's whole path is
    // clear from there, so it goes.
    let mut r = Rig::new(&cfg, 5.0, 1.0);
    r.command(&[0, 1], command::DESTINATION, 1, 0.0);
    follow(&mut r, 200);
    r.command(&[0], command::STOP, 0, 0.0);
    let out = follow(&mut r, 2000);
    assert!(
        r.inputs.axes[0].position_m < 9.0,
        "{}",
        r.inputs.axes[0].position_m
    );
    assert!(r.inputs.axes[1].position_m > 7.9, "{:?}", out.axes[1]);
    // The bridge stopped inside the press's span with the trolley below it:
    // the trolley's move is dropped and it never moves.
    let mut r = Rig::new(&cfg, 11.0, 1.0);
    r.command(&[0, 1], command::DESTINATION, 1, 0.0);
    let out = r.step();
    assert_eq!(out.axes[1].stage, Stage::Waiting.code());
    r.command(&[0], command::STOP, 0, 0.0);
    for _ in 0..2000 {
        let out = follow(&mut r, 1);
        assert_eq!(out.axes[1].speed_ref_mps, 0.0);
    }
    let out = r.step();
    assert_eq!(out.axes[1].stage, Stage::Idle.code());
    assert_eq!(r.inputs.axes[1].position_m, 1.0);
}

#[test]
fn the_joystick_stops_before_a_zone_edge_while_the_other_axis_is_in_its_span() {
    let cfg = from_toml_str(ZONED).unwrap();
    // Bridge at 12 m (inside the press's bridge span), trolley at 1 m in
    // manual mode, pushed towards the press at 1 m/s.
    let mut r = Rig::new(&cfg, 12.0, 1.0);
    r.inputs.axes[1].mode = crate::contract::Mode::Manual.code();
    follow(&mut r, 30);
    r.inputs.axes[1].manual_speed_mps = 1.0;
    let mut max_m = 0.0f32;
    let out = (0..1500).fold(None, |_, _| {
        let out = follow(&mut r, 1);
        max_m = max_m.max(r.inputs.axes[1].position_m);
        Some(out)
    });
    let out = out.unwrap();
    assert_eq!(out.axes[1].speed_ref_mps, 0.0, "stopped");
    assert!(
        max_m <= 2.8,
        "the trolley reached {max_m} m, the edge is 2.8 m"
    );
    assert!(max_m > 2.0, "stopped far too early: {max_m} m");
    // Away at once.
    r.inputs.axes[1].manual_speed_mps = -1.0;
    follow(&mut r, 10);
    let out = follow(&mut r, 1);
    assert!(out.axes[1].speed_ref_mps < 0.0, "{:?}", out.axes[1]);
    // With the bridge out of the span the same push is not limited by the press.
    let mut r = Rig::new(&cfg, 5.0, 1.0);
    r.inputs.axes[1].mode = crate::contract::Mode::Manual.code();
    follow(&mut r, 30);
    r.inputs.axes[1].manual_speed_mps = 1.0;
    follow(&mut r, 1200);
    assert!(
        r.inputs.axes[1].position_m > 6.5,
        "{}",
        r.inputs.axes[1].position_m
    );
}
