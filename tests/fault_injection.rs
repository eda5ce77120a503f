//! Fault injection beyond hostile_plc.rs (issue 13), against the real daemon
//! over loopback: a laser that sticks for 0.3 s mid-cruise, a rope length NaN
//! for one PLC cycle, a PLC that writes a new target every cycle, and a PLC
//! that reconnects every second during a move. Each ends with its documented
//! outcome (docs/RELIABILITY.md, docs/PLC.md) and nothing left moving.
//! Figures are printed with `--nocapture`.

use std::time::{Duration, Instant};

use crane_testkit::rig::{with_rig, Rig, MAX_RAMP_STEP_MPS, STATUS_PLC_ALIVE, TROLLEY};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// Injected in cruise: t1 ≈ 4.0 s at 4 m rope, so 4.5 s into a 5 → 20 m move.
const CRUISE_S: f64 = 4.5;

/// Start the trolley 5 → `target_m` and tick `after_s` into the move.
async fn into_the_move(r: &mut Rig, target_m: f32, after_s: f64) {
    let (result, _, _) = r.command(TROLLEY, 1, target_m).await;
    assert_eq!(result, 0, "move refused");
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs_f64(after_s) {
        r.tick().await;
        assert_eq!(r.fault(TROLLEY), 0, "fault before the injection");
    }
}

/// Tick to arrival with no fault; then 30 still cycles. Returns the error.
async fn arrives(r: &mut Rig, target_m: f32, label: &str) -> f32 {
    let end = Instant::now() + Duration::from_secs(40);
    while r.stage(TROLLEY) != 6 && Instant::now() < end {
        r.tick().await;
        assert_eq!(r.fault(TROLLEY), 0, "{label}: fault {}", r.fault(TROLLEY));
    }
    assert_eq!(r.stage(TROLLEY), 6, "{label}: did not arrive");
    r.assert_still(30, label).await;
    let err = r.pos[TROLLEY] - target_m;
    assert!(err.abs() < 0.03, "{label}: arrived at {}", r.pos[TROLLEY]);
    err
}

/// The laser sticks at its value for 0.3 s in cruise (1 m/s), then reads the
/// true position again (0.3 m further). Outcome: ridden through, no fault:
/// 0.3 s is below `position_frozen_timeout_ms` (1 s, fault 3), and the step
/// back to the truth is within the travel-based jump limit (1.5·v_max over the
/// time since the stuck value was first seen, fault 2). The reference keeps
/// ramping (no step) and the move arrives.
#[test]
fn laser_stuck_for_0_3_s_in_cruise_is_ridden_through() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        into_the_move(r, 20.0, CRUISE_S).await;
        let v = r.refs[TROLLEY];
        assert!(v > 0.5, "not cruising: {v}");
        r.max_step = 0.0;
        r.trolley_position = Some(r.pos[TROLLEY]);
        let t = Instant::now();
        while t.elapsed() < Duration::from_millis(300) {
            r.tick().await;
            assert_eq!(r.fault(TROLLEY), 0, "fault while stuck");
        }
        let stuck_m = r.pos[TROLLEY] - r.trolley_position.unwrap();
        r.trolley_position = None;
        let err = arrives(r, 20.0, "laser stuck 0.3 s").await;
        eprintln!(
            "laser stuck 0.3 s at {v:.3} m/s: resumed {stuck_m:.3} m ahead, no fault, \
             max step {:.4} m/s, arrival error {err:+.4} m",
            r.max_step
        );
        assert!(r.max_step < MAX_RAMP_STEP_MPS, "stepped {}", r.max_step);
    });
}

/// The rope length reads NaN for one PLC cycle in cruise. Outcome: fault 5 as
/// soon as a control cycle samples it (a rope length that cannot be planned
/// with is never filtered away), controlled stop by the ramp, held at 0; once
/// the value is good again a reset is accepted and a new move runs.
#[test]
fn rope_nan_for_one_cycle_in_cruise_is_fault_5_and_a_controlled_stop() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        into_the_move(r, 20.0, CRUISE_S).await;
        let v = r.refs[TROLLEY];
        r.max_step = 0.0;
        r.rope_m = f32::NAN;
        r.tick().await; // one PLC cycle with NaN in hoist.rope_length
        r.rope_m = 4.0;
        let t = Instant::now();
        while r.fault(TROLLEY) == 0 && t.elapsed() < Duration::from_millis(500) {
            r.tick().await;
        }
        assert_eq!(r.fault(TROLLEY), 5, "the NaN was not seen");
        assert_eq!(r.stage(TROLLEY), 8);
        assert_eq!(r.fault(0), 0, "the bridge faulted");
        let p0 = r.pos[TROLLEY];
        let end = Instant::now() + Duration::from_secs(12);
        let mut prev = r.refs[TROLLEY];
        while r.refs[TROLLEY] != 0.0 && Instant::now() < end {
            r.tick().await;
            assert!(r.refs[TROLLEY] <= prev + 1e-6, "reference rose");
            prev = r.refs[TROLLEY];
        }
        assert_eq!(r.refs[TROLLEY], 0.0, "not stopped");
        assert!(r.max_step < MAX_RAMP_STEP_MPS, "stepped {}", r.max_step);
        let stop_m = r.pos[TROLLEY] - p0;
        r.assert_still(30, "after the stop").await;
        assert_eq!(r.fault(TROLLEY), 5, "not latched");
        let (result, _, fault) = r.command(TROLLEY, 3, 0.0).await;
        assert_eq!((result, fault), (0, 0), "reset refused");
        let target = r.pos[TROLLEY] - 2.0;
        let (result, _, _) = r.command(TROLLEY, 1, target).await;
        assert_eq!(result, 0, "new move refused after reset");
        let err = arrives(r, target, "move after reset").await;
        eprintln!(
            "rope NaN for one cycle at {v:.3} m/s: fault 5, stop distance {stop_m:.3} m, \
             max step {:.4} m/s; reset and a 2 m move back arrive ({err:+.4} m)",
            r.max_step
        );
    });
}

/// The PLC writes a different target every cycle during a move, first
/// without a new `command_seq` (the target is only taken with a command:
/// ignored), then with one each cycle (a move mid-move is refused with 6, no
/// fault). Outcome: the move goes to the target it was started with.
#[test]
fn a_new_target_every_cycle_never_retargets_a_move() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        into_the_move(r, 12.0, 1.0).await;
        r.max_step = 0.0;
        for k in 0..150u16 {
            let t = 20.0 + f32::from(k % 7);
            r.write_f32("trolley.target", t).await;
            r.tick().await;
            assert_eq!(r.fault(TROLLEY), 0);
        }
        let mut refused = 0u32;
        let mut last_ack = r.u16("trolley.command_ack");
        for k in 0..150u16 {
            r.send(TROLLEY, 1, 25.0 - f32::from(k % 11)).await;
            r.tick().await;
            assert_eq!(r.fault(TROLLEY), 0, "fault at {k}");
            let ack = r.u16("trolley.command_ack");
            if ack != last_ack {
                assert_eq!(r.u16("trolley.command_result"), 6, "retarget taken");
                refused += 1;
                last_ack = ack;
            }
            if r.stage(TROLLEY) == 6 {
                break;
            }
        }
        let err = arrives(r, 12.0, "new target every cycle").await;
        eprintln!(
            "new target every cycle: 150 target-only writes ignored, {refused} retargets refused (6), \
             arrived at 12 m ({err:+.4} m), max step {:.4} m/s",
            r.max_step
        );
        assert!(refused > 50, "{refused}");
        assert!(r.max_step < MAX_RAMP_STEP_MPS, "stepped {}", r.max_step);
    });
}

/// The PLC closes its connection and reconnects every second during a move.
/// Outcome: nothing happens to the move: each gap (a few ms on loopback) is
/// far below `heartbeat_timeout_ms` (500 ms), so the link never drops, no
/// fault, the move arrives; the daemon holds one connection at a time.
#[test]
fn a_plc_reconnecting_every_second_during_a_move_changes_nothing() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        let (result, _, _) = r.command(TROLLEY, 1, 15.0).await;
        assert_eq!(result, 0);
        let (mut reconnects, mut last) = (0u32, Instant::now());
        let mut max_gap = Duration::ZERO;
        let end = Instant::now() + Duration::from_secs(40);
        while r.stage(TROLLEY) != 6 && Instant::now() < end {
            if last.elapsed() >= Duration::from_secs(1) {
                let t = Instant::now();
                r.reconnect().await;
                r.tick().await;
                max_gap = max_gap.max(t.elapsed());
                reconnects += 1;
                last = Instant::now();
            } else {
                r.tick().await;
            }
            assert_eq!(r.fault(TROLLEY), 0, "fault after {reconnects} reconnects");
            assert_ne!(
                r.u16("controller.status") & STATUS_PLC_ALIVE,
                0,
                "link lost"
            );
            assert!(r.u16("controller.connections") <= 2);
        }
        let err = arrives(r, 15.0, "reconnecting PLC").await;
        eprintln!(
            "PLC reconnecting every second: {reconnects} reconnects during the move, longest \
             reconnect+cycle {} ms, no fault, arrived ({err:+.4} m)",
            max_gap.as_millis()
        );
        assert!(reconnects >= 5, "{reconnects}");
    });
}
