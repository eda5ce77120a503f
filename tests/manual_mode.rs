//! Manual mode (issue 11) against the real daemon over Modbus/TCP on loopback, with
//! an ideal crane (positions integrate the speed references, `crane_testkit::rig`):
//! the mode switch, the joystick followed with ramps only, command 1 refused, the
//! soft limit, a mode change while moving, heartbeat loss. Sway figures on the
//! simulated crane come from crane-sim (tests/sim_scenarios.rs, docs/RESULTS.md).

use std::time::{Duration, Instant};

use crane_testkit::daemon;
use crane_testkit::rig::{with_rig, Rig, MAX_RAMP_STEP_MPS, TROLLEY};
use tokio_modbus::prelude::Writer;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

const STAGE_MANUAL: u16 = crane_core::contract::Stage::Manual.code();
const MANUAL: u16 = crane_core::contract::Mode::Manual.code();

async fn set_mode(r: &mut Rig, mode: u16) {
    let a = r.map.addr("trolley.mode");
    r.ctx
        .write_single_register(a, mode)
        .await
        .expect("link")
        .expect("mode write refused");
}

async fn joystick(r: &mut Rig, v: f32) {
    r.write_f32("trolley.manual_speed", v).await;
}

/// Tick for `s` seconds (real time).
async fn run_for(r: &mut Rig, s: f64) {
    let end = Instant::now() + Duration::from_secs_f64(s);
    while Instant::now() < end {
        r.tick().await;
    }
}

/// Hold the joystick at `v` for `s` seconds (real time).
async fn hold(r: &mut Rig, v: f32, s: f64) {
    joystick(r, v).await;
    run_for(r, s).await;
}

/// Tick until the trolley's reference is 0 and stays 0 for 20 cycles.
async fn until_at_rest(r: &mut Rig, limit_s: f64) -> bool {
    let end = Instant::now() + Duration::from_secs_f64(limit_s);
    let mut still = 0;
    while Instant::now() < end {
        r.tick().await;
        still = if r.refs[TROLLEY] == 0.0 { still + 1 } else { 0 };
        if still >= 20 {
            return true;
        }
    }
    false
}

/// Into manual mode at standstill, joystick at rest (armed).
async fn enter_manual(r: &mut Rig) {
    joystick(r, 0.0).await;
    set_mode(r, MANUAL).await;
    assert!(
        r.until_stage(STAGE_MANUAL, Duration::from_secs(2)).await,
        "stage 9 not shown"
    );
}

#[test]
fn joystick_followed_with_ramps_then_a_stop_and_command_1_refused() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        // A joystick deflected before the switch does not start the crane.
        joystick(r, 0.5).await;
        set_mode(r, MANUAL).await;
        assert!(r.until_stage(STAGE_MANUAL, Duration::from_secs(2)).await);
        r.assert_still(50, "joystick held through the mode switch")
            .await;
        joystick(r, 0.0).await;
        r.ticks(5).await;
        let x0 = r.pos[TROLLEY];
        r.max_step = 0.0;
        hold(r, 0.8, 6.0).await;
        let moving = r.refs[TROLLEY];
        assert!(moving > 0.5, "following: {moving}");
        assert_eq!(r.stage(TROLLEY), STAGE_MANUAL);
        // Command 1 while moving in manual: refused with 6, the motion goes on.
        let (result, stage, fault) = r.command(TROLLEY, 1, 20.0).await;
        assert_eq!((result, stage, fault), (6, STAGE_MANUAL, 0));
        joystick(r, 0.0).await;
        assert!(until_at_rest(r, 20.0).await, "no stop after release");
        assert!(r.max_step <= MAX_RAMP_STEP_MPS, "stepped by {}", r.max_step);
        assert!(r.max_abs_ref <= 0.8 + 1e-6, "{}", r.max_abs_ref);
        let travelled = r.pos[TROLLEY] - x0;
        assert!(travelled > 3.0, "travelled {travelled}");
        eprintln!(
            "manual over Modbus: 0.8 m/s for 6 s travelled {travelled:.2} m, largest step {:.4} m/s per PLC cycle",
            r.max_step
        );
        // At standstill command 1 is refused and latched (as any refused move).
        let (result, _, fault) = r.command(TROLLEY, 1, 20.0).await;
        assert_eq!((result, fault), (6, 6));
        r.reset_ok("after the refused move").await;
    });
}

#[test]
fn held_towards_the_upper_limit_it_stops_inside_then_moves_away() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        r.pos[TROLLEY] = 25.0;
        r.ticks(5).await;
        enter_manual(r).await;
        hold(r, 1.0, 15.0).await;
        assert!(until_at_rest(r, 15.0).await, "did not stop");
        let at = r.pos[TROLLEY];
        assert!((29.5..=30.0).contains(&at), "stopped at {at}");
        assert_eq!(r.fault(TROLLEY), 0);
        r.assert_still(50, "held at the soft limit").await;
        hold(r, -0.5, 6.0).await;
        assert!(r.pos[TROLLEY] < at - 1.0, "moves away: {}", r.pos[TROLLEY]);
        joystick(r, 0.0).await;
        assert!(until_at_rest(r, 15.0).await);
        eprintln!("soft limit over Modbus: held +1.0 m/s from 25 m, stopped at {at:.3} m");
    });
}

#[test]
fn a_mode_change_while_moving_is_taken_at_standstill() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        enter_manual(r).await;
        hold(r, 0.5, 4.0).await;
        set_mode(r, 0).await;
        run_for(r, 1.0).await;
        assert_eq!(r.stage(TROLLEY), STAGE_MANUAL, "taken while moving");
        assert!(r.refs[TROLLEY] > 0.3);
        joystick(r, 0.0).await;
        assert!(
            r.until_stage(0, Duration::from_secs(15)).await,
            "not back to 0"
        );
        let target = r.pos[TROLLEY] + 2.0;
        let (result, stage, _) = r.command(TROLLEY, 1, target).await;
        assert_eq!((result, stage), (0, 1), "positioning again");
        assert!(r.until_stage(6, Duration::from_secs(30)).await);
    });
}

#[test]
fn heartbeat_lost_while_moving_in_manual_is_fault_1_and_a_ramped_stop() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        enter_manual(r).await;
        hold(r, 0.8, 7.0).await;
        assert!(r.refs[TROLLEY] > 0.5);
        r.max_step = 0.0;
        // The PLC stops beating (reads and position writes go on).
        let end = Instant::now() + Duration::from_secs(15);
        let mut faulted = None;
        let mut last_read = Instant::now();
        while Instant::now() < end {
            r.read_all().await;
            // Per control cycle, as the rig's tick measures it: a read that lands
            // late under load spans several of the daemon's cycles.
            let dt = last_read.elapsed().as_secs_f32();
            last_read = Instant::now();
            let v = r.f32("trolley.speed_ref");
            r.max_step = r
                .max_step
                .max(daemon::step_per_cycle(v - r.refs[TROLLEY], dt));
            r.refs[TROLLEY] = v;
            r.pos[TROLLEY] += v * 0.01;
            let p = r.pos[TROLLEY];
            r.write_f32("trolley.position", p).await;
            if r.fault(TROLLEY) == 1 && faulted.is_none() {
                faulted = Some(Instant::now());
            }
            if faulted.is_some() && v == 0.0 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        assert!(faulted.is_some(), "no fault 1");
        assert_eq!(r.refs[TROLLEY], 0.0, "not stopped");
        assert_eq!(r.stage(TROLLEY), 8);
        assert!(r.max_step <= MAX_RAMP_STEP_MPS, "stepped by {}", r.max_step);
        // Beating again, reset, joystick still held: nothing moves until it reads 0.
        r.ticks(10).await;
        r.reset_ok("after the heartbeat came back").await;
        r.assert_still(50, "joystick still held after the reset")
            .await;
    });
}

#[test]
fn bad_mode_and_joystick_values_fault_and_never_move() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        set_mode(r, 2).await;
        r.ticks(5).await;
        assert_eq!(r.fault(TROLLEY), 6);
        assert_eq!(r.f32("trolley.fault_value"), 2.0);
        r.assert_still(20, "mode 2").await;
        set_mode(r, MANUAL).await;
        r.ticks(3).await;
        r.reset_ok("mode valid again").await;
        assert!(r.until_stage(STAGE_MANUAL, Duration::from_secs(2)).await);
        joystick(r, f32::NAN).await;
        r.ticks(5).await;
        assert_eq!(r.fault(TROLLEY), 6);
        r.assert_still(20, "NaN joystick").await;
    });
}
