//! Destinations and protected zones (issue 24) against the real daemon over
//! Modbus/TCP on loopback, with the ideal crane of `crane_testkit::rig`
//! (positions integrate the references): command 6 on both axes in one
//! write sequenced around a zone, refusals 9 and 10 with nothing moving, and
//! the joystick's soft limit at a zone's edge. The sway figures on the
//! simulated crane come from crane-sim (`sim/scenarios/zone_press.toml`,
//! tests/sim_scenarios.rs).

use std::time::{Duration, Instant};

use crane_core::contract::{command, CommandResult, Stage};
use crane_testkit::daemon::{self, Daemon};
use crane_testkit::plc::f32_words;
use crane_testkit::rig::{Rig, AXES, TROLLEY};
use tokio_modbus::prelude::Writer;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// The zone (bridge 10–14 m × trolley 3–6 m, clearance 0.2 m) and
/// destinations around it.
use crane_core::test_support::PRESS_TOML as ZONED;

/// Whether the load at `at` (bridge, trolley) is inside the zone grown by its clearance.
fn in_press(at: [f32; 2]) -> bool {
    at[0] > 9.8 && at[0] < 14.2 && at[1] > 2.8 && at[1] < 6.2
}

fn with_zones(test: impl AsyncFnOnce(&mut Rig)) -> Daemon {
    let dir = tempfile::tempdir().unwrap();
    let path = daemon::config_file(&dir, ZONED);
    let d = Daemon::start(BIN, &["--config", path.to_str().unwrap()]);
    daemon::rt().block_on(async {
        let mut r = Rig::new(BIN, d.addr).await;
        test(&mut r).await;
    });
    d
}

/// Both axes' `destination` = `id`, then both commands in one FC16
/// (`bridge.command` … `trolley.command_seq` are one run of registers).
async fn both(r: &mut Rig, cmd: u16, id: u16) -> [u16; 2] {
    for axis in AXES {
        let a = r.map.addr(&format!("{axis}.destination"));
        r.ctx
            .write_single_register(a, id)
            .await
            .expect("link")
            .expect("destination write refused");
    }
    r.seq = r.seq.map(|s| s.wrapping_add(1));
    let start = r.map.addr("bridge.command");
    let pos = f32_words(r.pos[TROLLEY]);
    let words = [cmd, r.seq[0], pos[0], pos[1], 0, 0, cmd, r.seq[1]];
    assert_eq!(
        r.map.addr("trolley.command_seq"),
        start + 7,
        "one run of registers"
    );
    assert_eq!(r.map.addr("trolley.position"), start + 2);
    r.ctx
        .write_multiple_registers(start, &words)
        .await
        .expect("link")
        .expect("commands refused");
    r.seq
}

/// Tick until both axes acknowledged `seq`; their results.
async fn results(r: &mut Rig, seq: [u16; 2]) -> [u16; 2] {
    for _ in 0..100 {
        r.tick().await;
        if AXES
            .iter()
            .zip(seq)
            .all(|(a, s)| r.u16(&format!("{a}.command_ack")) == s)
        {
            return AXES.map(|a| r.u16(&format!("{a}.command_result")));
        }
    }
    panic!("commands never acknowledged");
}

#[test]
fn both_axes_to_a_destination_across_the_press_are_sequenced_clear_of_it() {
    with_zones(async |r: &mut Rig| {
        r.pos = [5.0, 1.0];
        r.ticks(5).await;
        let seq = both(r, command::DESTINATION, 1).await;
        assert_eq!(results(r, seq).await, [CommandResult::ACCEPTED; 2]);
        assert_eq!(r.stage(TROLLEY), Stage::Waiting.code());
        let t0 = Instant::now();
        let mut trolley_started_at = None;
        while Instant::now() - t0 < Duration::from_secs(60) {
            r.tick().await;
            assert!(
                !in_press(r.pos),
                "the load entered the press at {:?}",
                r.pos
            );
            if trolley_started_at.is_none() && r.refs[TROLLEY] != 0.0 {
                trolley_started_at = Some(r.pos[0]);
            }
            if [0, 1].iter().all(|&i| r.stage(i) == Stage::Arrived.code()) {
                break;
            }
        }
        let bridge_at = trolley_started_at.expect("the trolley never started");
        assert!(
            bridge_at >= 14.2,
            "trolley started with the bridge at {bridge_at}"
        );
        assert!(
            (r.pos[0] - 19.0).abs() < 0.005 && (r.pos[1] - 8.0).abs() < 0.005,
            "{:?}",
            r.pos
        );
        eprintln!(
            "sequenced 5→19 × 1→8: {:.1} s, trolley started at bridge {bridge_at:.2} m",
            t0.elapsed().as_secs_f64()
        );
    });
}

#[test]
fn a_target_in_the_press_a_blocked_path_and_an_unknown_id_are_refused_and_nothing_moves() {
    with_zones(async |r: &mut Rig| {
        // Destination 2 leaves the trolley open: with the trolley at 4 m the
        // bridge at 12 m is inside the press.
        r.pos = [5.0, 4.0];
        r.ticks(5).await;
        let a = r.map.addr("bridge.destination");
        r.ctx.write_single_register(a, 2).await.unwrap().unwrap();
        let (result, stage, fault) = r.command(0, command::DESTINATION, 0.0).await;
        assert_eq!((result, stage, fault), (CommandResult::NO_CLEAR_PATH, 0, 0));
        r.assert_still(50, "destination inside the press").await;
        // Command 1 across the press with the trolley in its span: no order
        // exists (the trolley is not commanded).
        let (result, _, fault) = r.command(0, command::MOVE, 19.0).await;
        assert_eq!((result, fault), (CommandResult::NO_CLEAR_PATH, 0));
        r.assert_still(50, "blocked path").await;
        // Both axes to an unknown id: 10 on both.
        let seq = both(r, command::DESTINATION, 77).await;
        assert_eq!(
            results(r, seq).await,
            [CommandResult::UNKNOWN_DESTINATION; 2]
        );
        r.assert_still(50, "unknown destination").await;
        assert_eq!([r.fault(0), r.fault(1)], [0, 0], "9 and 10 latch nothing");
        // The same bridge move goes once the trolley is out of the span.
        r.pos[TROLLEY] = 1.0;
        r.ticks(3).await;
        let (result, _, _) = r.command(0, command::MOVE, 19.0).await;
        assert_eq!(result, CommandResult::ACCEPTED);
    });
}

#[test]
fn the_joystick_stops_before_the_press_with_the_bridge_in_its_span_and_backs_off_at_once() {
    with_zones(async |r: &mut Rig| {
        r.pos = [12.0, 1.0];
        r.ticks(5).await;
        let a = r.map.addr("trolley.manual_speed");
        let mode = r.map.addr("trolley.mode");
        r.write_f32("trolley.manual_speed", 0.0).await;
        r.ctx.write_single_register(mode, 1).await.unwrap().unwrap();
        assert!(
            r.until_stage(Stage::Manual.code(), Duration::from_secs(2))
                .await
        );
        assert_eq!(r.map.addr("trolley.manual_speed"), a);
        r.write_f32("trolley.manual_speed", 1.0).await;
        let mut max_m = 0.0f32;
        let mut still = 0;
        let t0 = Instant::now();
        while Instant::now() - t0 < Duration::from_secs(20) && still < 100 {
            r.tick().await;
            max_m = max_m.max(r.pos[TROLLEY]);
            still = if r.refs[TROLLEY] == 0.0 && r.pos[TROLLEY] > 1.5 {
                still + 1
            } else {
                0
            };
        }
        assert_eq!(still, 100, "the trolley never stopped");
        assert!(
            max_m <= 2.8,
            "the trolley reached {max_m} m: the clearance edge is 2.8 m"
        );
        eprintln!("joystick at 1 m/s towards the press: stopped at {max_m:.3} m (edge 2.8 m)");
        // Backing off is followed at once.
        r.write_f32("trolley.manual_speed", -1.0).await;
        r.ticks(20).await;
        assert!(
            r.refs[TROLLEY] < 0.0,
            "not following the joystick away from the press"
        );
    });
}
