//! Bad values from the PLC, against the real daemon binary over Modbus/TCP on
//! loopback: non-finite and absurd positions, targets and rope lengths, unknown
//! commands, a `command_seq` that changes every cycle, and peers outside
//! `server.writers` / `server.clients`. Each must end in its fault code or
//! rejection and never in motion: the speed reference stays 0, or ramps down.
//!
//! Figures (detection time, stop distance) are printed with `--nocapture`;
//! docs/RELIABILITY.md records them.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use crane_testkit::daemon;
use crane_testkit::daemon::{f32_words, rt, Daemon};
use crane_testkit::rig::{with_rig, Rig, MAX_RAMP_STEP_MPS, TROLLEY};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_modbus::prelude::*;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// Standstill, position NaN/±inf/absurd: no fault until a move is commanded,
/// then the move is refused with code 3 (latched), the crane never moves, and
/// reset is refused while the value is bad.
#[test]
fn bad_positions_refuse_the_move_with_fault_3() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        for bad in [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            1e30,
            -1e30,
            31.5,
        ] {
            let what = format!("position {bad}");
            r.trolley_position = Some(bad);
            r.ticks(5).await;
            assert_eq!(r.u16("trolley.fault"), 0, "{what}: faulted at standstill");
            let (result, stage, fault) = r.command(TROLLEY, 1, 10.0).await;
            assert_eq!((result, stage, fault), (3, 8, 3), "{what}");
            if bad.is_finite() {
                assert_eq!(r.f32("trolley.fault_value"), bad, "{what}");
            }
            r.assert_still(20, &what).await;
            let (result, _, fault) = r.command(TROLLEY, 3, 0.0).await;
            assert_eq!(
                (result, fault),
                (3, 3),
                "{what}: reset with the cause present"
            );
            r.trolley_position = None;
            r.reset_once_cleared(&what).await;
        }
        assert_eq!(r.max_abs_ref, 0.0);
    });
}

/// Targets NaN/±inf/1e30 and just outside `position_limits` [0, 30]: fault 4.
#[test]
fn bad_targets_refuse_the_move_with_fault_4() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e30, -0.5, 30.5] {
            let what = format!("target {bad}");
            let (result, stage, fault) = r.command(TROLLEY, 1, bad).await;
            assert_eq!((result, stage, fault), (4, 8, 4), "{what}");
            if bad.is_finite() {
                assert_eq!(r.f32("trolley.fault_value"), bad, "{what}");
            }
            r.assert_still(20, &what).await;
            r.reset_ok(&what).await;
        }
        assert_eq!(r.max_abs_ref, 0.0);
    });
}

/// Rope length NaN/negative/0/outside `hoist.rope_length_limits` [0.5, 30]:
/// fault 5; reset refused while the rope value is bad.
#[test]
fn bad_rope_lengths_refuse_the_move_with_fault_5() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        for bad in [f32::NAN, f32::INFINITY, -4.0, 0.0, 0.49, 30.5, 1e30] {
            let what = format!("rope {bad}");
            r.rope_m = bad;
            r.ticks(3).await;
            let (result, stage, fault) = r.command(TROLLEY, 1, 10.0).await;
            assert_eq!((result, stage, fault), (5, 8, 5), "{what}");
            r.assert_still(20, &what).await;
            let (result, _, _) = r.command(TROLLEY, 3, 0.0).await;
            assert_eq!(result, 5, "{what}: reset with the cause present");
            r.rope_m = 4.0;
            r.reset_once_cleared(&what).await;
        }
        assert_eq!(r.max_abs_ref, 0.0);
    });
}

/// Commands 4 and 65535 at standstill: result and fault 6, value = the command.
/// Mid-move: result 6, no fault, the move goes on unchanged.
#[test]
fn unknown_commands_are_refused_with_6_and_never_move() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        // 4 is "forget what was learned" (issue 9): accepted at standstill, no motion.
        let (result, stage, fault) = r.command(TROLLEY, 4, 10.0).await;
        assert_eq!((result, stage, fault), (0, 0, 0), "command 4 at standstill");
        r.assert_still(10, "command 4").await;
        // 6 is "move to destination" (issue 24): with no destinations
        // configured every id is unknown, result 10, nothing latched or moved.
        let (result, stage, fault) = r.command(TROLLEY, 6, 10.0).await;
        assert_eq!(
            (result, stage, fault),
            (10, 0, 0),
            "command 6 without destinations"
        );
        r.assert_still(10, "command 6").await;
        for cmd in [5u16, 0x00FF, 0x8000, 65535] {
            let what = format!("command {cmd}");
            let (result, stage, fault) = r.command(TROLLEY, cmd, 10.0).await;
            assert_eq!((result, stage, fault), (6, 8, 6), "{what}");
            assert_eq!(r.f32("trolley.fault_value"), f32::from(cmd), "{what}");
            r.assert_still(10, &what).await;
            r.reset_ok(&what).await;
        }
        assert_eq!(r.max_abs_ref, 0.0);
        // Mid-move: refused, and the move is left as it was.
        let (result, _, _) = r.command(TROLLEY, 1, 12.0).await;
        assert_eq!(result, 0);
        r.ticks(100).await;
        let v0 = r.refs[TROLLEY];
        assert!(v0 > 0.1, "moving: {v0}");
        for cmd in [4u16, 65535, 1] {
            let (result, stage, fault) = r.command(TROLLEY, cmd, 25.0).await;
            assert_eq!(result, 6, "command {cmd} mid-move");
            assert_eq!(fault, 0, "command {cmd} mid-move latched a fault");
            assert!((1..=5).contains(&stage), "stage {stage} after {cmd}");
        }
        assert!(
            r.refs[TROLLEY] >= v0,
            "the move slowed: {v0} → {}",
            r.refs[TROLLEY]
        );
        let end = Instant::now() + Duration::from_secs(40);
        while r.u16("trolley.stage") != 6 && Instant::now() < end {
            r.tick().await;
        }
        assert_eq!(r.u16("trolley.stage"), 6, "did not arrive");
        let err = r.pos[TROLLEY] - 12.0;
        eprintln!(
            "mid-move refusals: arrived at 12 m with error {:+.4} m",
            err
        );
        assert!(err.abs() < 0.03, "went to {} (retargeted?)", r.pos[TROLLEY]);
        assert!(r.max_step < MAX_RAMP_STEP_MPS, "step {}", r.max_step);
    });
}

enum Inject {
    Position(f32),
    /// Laser offset by this much from the true position.
    Jump(f32),
    Rope(f32),
    /// Laser stuck at the value it had when injected.
    Freeze,
}

/// How the reference must behave after a fault.
#[derive(Clone, Copy, PartialEq)]
enum Expect {
    /// Non-increasing from the fault on (fault in cruise).
    RampDown,
}

/// Move the trolley 5 → 20 m, inject `after_s` into the move, and check: the
/// fault code, stage 8, no step, the reference down to 0 and held there.
/// Prints detection time and stop distance.
fn mid_move_fault(inject: Inject, code: u16, after_s: f64, expect: Expect, label: &str) {
    with_rig(BIN, &[], async |r: &mut Rig| {
        let (result, _, _) = r.command(TROLLEY, 1, 20.0).await;
        assert_eq!(result, 0);
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs_f64(after_s) {
            r.tick().await;
        }
        let v_inject = r.refs[TROLLEY];
        let stage_inject = r.u16("trolley.stage");
        assert!(v_inject > 0.2, "not moving: {v_inject}");
        match inject {
            Inject::Position(p) => r.trolley_position = Some(p),
            Inject::Jump(dx) => r.trolley_position = Some(r.pos[TROLLEY] + dx),
            Inject::Rope(l) => r.rope_m = l,
            Inject::Freeze => r.trolley_position = Some(r.pos[TROLLEY]),
        }
        let (t_inject, p_inject) = (Instant::now(), r.pos[TROLLEY]);
        let mut detect = None;
        while t_inject.elapsed() < Duration::from_secs(2) {
            r.tick().await;
            if let Inject::Jump(dx) = inject {
                r.trolley_position = Some(r.pos[TROLLEY] + dx);
            }
            if r.u16("trolley.fault") != 0 {
                detect = Some(t_inject.elapsed());
                break;
            }
        }
        let detect = detect.unwrap_or_else(|| panic!("{label}: no fault within 2 s"));
        assert_eq!(r.u16("trolley.fault"), code, "{label}");
        assert_eq!(r.u16("trolley.stage"), 8, "{label}");
        assert_eq!(r.u16("bridge.fault"), 0, "{label}: the other axis faulted");
        r.max_step = 0.0;
        let mut peak = r.refs[TROLLEY];
        let end = Instant::now() + Duration::from_secs(12);
        while r.refs[TROLLEY] != 0.0 && Instant::now() < end {
            let before = r.refs[TROLLEY];
            r.tick().await;
            if let Inject::Jump(dx) = inject {
                r.trolley_position = Some(r.pos[TROLLEY] + dx);
            }
            let v = r.refs[TROLLEY];
            peak = peak.max(v);
            let rose = v > before + 1e-6;
            match expect {
                Expect::RampDown => assert!(!rose, "{label}: reference rose {before} → {v}"),
            }
            assert!(v <= 1.0 + 1e-6, "{label}: above v_max: {v}");
        }
        let stop_s = t_inject.elapsed();
        assert_eq!(r.refs[TROLLEY], 0.0, "{label}: not at 0 after 12 s");
        assert!(
            r.max_step < MAX_RAMP_STEP_MPS,
            "{label}: stop stepped {}",
            r.max_step
        );
        let stop_m = r.pos[TROLLEY] - p_inject;
        r.assert_still(30, label).await;
        assert_eq!(r.u16("trolley.fault"), code, "{label}: fault not latched");
        eprintln!(
            "{label}: stage {stage_inject} at {v_inject:.3} m/s; fault {code} seen after {} ms; \
             peak {peak:.3} m/s; reference 0 after {} ms; stop distance {stop_m:.3} m; max step {:.4} m/s",
            detect.as_millis(),
            stop_s.as_millis(),
            r.max_step
        );
    });
}

/// Injected in cruise (t1 ≈ 4.0 s at 4 m rope, so 4.5 s into the move).
const CRUISE_S: f64 = 4.5;

#[test]
fn position_nan_mid_move_is_fault_3_and_ramps_down() {
    let label = "position NaN in cruise";
    mid_move_fault(
        Inject::Position(f32::NAN),
        3,
        CRUISE_S,
        Expect::RampDown,
        label,
    );
}

#[test]
fn position_1e30_mid_move_is_fault_3_and_ramps_down() {
    let label = "position 1e30 in cruise";
    mid_move_fault(Inject::Position(1e30), 3, CRUISE_S, Expect::RampDown, label);
}

#[test]
fn position_jump_mid_move_is_fault_2_and_ramps_down() {
    let label = "position +0.5 m jump in cruise";
    mid_move_fault(Inject::Jump(0.5), 2, CRUISE_S, Expect::RampDown, label);
}

#[test]
fn position_frozen_mid_move_is_fault_3_and_ramps_down() {
    let label = "position frozen in cruise";
    mid_move_fault(Inject::Freeze, 3, CRUISE_S, Expect::RampDown, label);
}

#[test]
fn rope_nan_mid_move_is_fault_5_and_ramps_down() {
    let label = "rope NaN in cruise";
    mid_move_fault(Inject::Rope(f32::NAN), 5, CRUISE_S, Expect::RampDown, label);
}

#[test]
fn rope_negative_mid_move_is_fault_5_and_ramps_down() {
    let label = "rope -1 m in cruise";
    mid_move_fault(Inject::Rope(-1.0), 5, CRUISE_S, Expect::RampDown, label);
}

/// A fault while accelerating (stage 1): the reference turns down at once.
#[test]
fn position_nan_while_accelerating_ramps_down_at_once() {
    let label = "position NaN in stage 1";
    mid_move_fault(Inject::Position(f32::NAN), 3, 1.5, Expect::RampDown, label);
}

/// What a move/stop flood did.
struct Flood {
    accepted: u32,
    refused: u32,
    max_abs_ref: f32,
    drift_m: f32,
    settle_ms: u128,
    max_step: f32,
}

/// A PLC that alternates move and stop with a new `command_seq` every cycle
/// (200 commands, ~2.5 s): every command is acknowledged in order, none
/// latches a fault, a stop is never refused, and after the last stop the crane
/// comes to standstill without a step and stays there.
fn move_stop_flood() -> Flood {
    let d = Daemon::start(BIN, &[]);
    rt().block_on(async {
        let mut r = Rig::new(BIN, d.addr).await;
        r.max_step = 0.0;
        let p0 = r.pos[TROLLEY];
        let base = r.seq[TROLLEY];
        let mut last_ack = base;
        let (mut accepted, mut refused) = (0u32, 0u32);
        for i in 0..200u16 {
            let cmd = if i % 2 == 0 { 1 } else { 2 };
            let seq = r.send(TROLLEY, cmd, 15.0).await;
            r.tick().await;
            let ack = r.u16("trolley.command_ack");
            // The ack is a seq we sent, never older than the last one seen
            // (the daemon may see two writes in one cycle and skip one).
            assert!(
                ack.wrapping_sub(last_ack) <= seq.wrapping_sub(last_ack),
                "ack {ack} not between {last_ack} and {seq}"
            );
            if ack != last_ack {
                // Odd seqs (from base) were moves, even ones stops.
                let was_move = ack.wrapping_sub(base) % 2 == 1;
                match (was_move, r.u16("trolley.command_result")) {
                    (true, 0) => accepted += 1,
                    (true, 6) => refused += 1,
                    (false, 0) => {}
                    (m, other) => panic!(
                        "result {other} for a {} command",
                        if m { "move" } else { "stop" }
                    ),
                }
                last_ack = ack;
            }
            assert_eq!(r.u16("trolley.fault"), 0, "a fault latched at cycle {i}");
        }
        let last = r.seq[TROLLEY];
        let t_last = Instant::now();
        while (r.refs[TROLLEY] != 0.0
            || matches!(r.u16("trolley.stage"), 1..=5 | 7)
            || r.u16("trolley.command_ack") != last)
            && t_last.elapsed() < Duration::from_secs(12)
        {
            r.tick().await;
        }
        assert_eq!(r.u16("trolley.command_ack"), last, "last stop not taken");
        assert_eq!(r.refs[TROLLEY], 0.0, "still moving after the last stop");
        r.assert_still(20, "after the flood").await;
        let drift = r.pos[TROLLEY] - p0;
        eprintln!(
            "move/stop flood: 200 commands, moves seen accepted {accepted}, refused (6) {refused}, \
             max |speed_ref| {:.4} m/s, drift {drift:.4} m, standstill {} ms after the last stop",
            r.max_abs_ref,
            t_last.elapsed().as_millis()
        );
        assert!(
            r.max_abs_ref <= 1.0 + 1e-6,
            "above v_max: {}",
            r.max_abs_ref
        );
        assert!(r.max_step < MAX_RAMP_STEP_MPS, "stepped {}", r.max_step);
        Flood {
            accepted,
            refused,
            max_abs_ref: r.max_abs_ref,
            drift_m: drift,
            settle_ms: t_last.elapsed().as_millis(),
            max_step: r.max_step,
        }
    })
}

/// The flood ends at standstill soon after the last stop, every move having
/// been stopped one cycle after it started.
#[test]
fn alternating_move_stop_every_cycle_ends_at_standstill() {
    let f = move_stop_flood();
    assert!(f.accepted > 20, "accepted {}", f.accepted);
    assert!(f.settle_ms < 2_000, "settled after {} ms", f.settle_ms);
    eprintln!(
        "flood: {} moves accepted, {} refused; max {:.3} m/s, drift {:.3} m, max step {:.4} m/s",
        f.accepted, f.refused, f.max_abs_ref, f.drift_m, f.max_step
    );
}

/// The contract (docs/PLC.md: a controlled stop ramps down): a stop issued
/// one cycle after a move must keep the crane creeping, not let it get going.
#[test]
fn alternating_move_stop_every_cycle_never_gets_going() {
    let f = move_stop_flood();
    assert!(f.max_abs_ref < 0.05, "got going: {} m/s", f.max_abs_ref);
    assert!(f.drift_m.abs() < 0.05, "drifted {} m", f.drift_m);
}

/// A PLC that bumps `command_seq` every cycle with the same move: the first is
/// taken, the repeats are refused (6) without a fault while moving, and the
/// move arrives as planned.
#[test]
fn repeated_move_every_cycle_runs_one_move() {
    with_rig(BIN, &[], async |r: &mut Rig| {
        let (result, _, _) = r.command(TROLLEY, 1, 8.0).await;
        assert_eq!(result, 0);
        let end = Instant::now() + Duration::from_secs(40);
        let (mut refused, mut last_ack) = (0u32, r.seq[TROLLEY]);
        let mut repeating = true;
        while r.u16("trolley.stage") != 6 && Instant::now() < end {
            if repeating {
                r.send(TROLLEY, 1, 8.0).await;
            }
            r.tick().await;
            assert_eq!(r.u16("trolley.fault"), 0, "fault mid-move");
            let ack = r.u16("trolley.command_ack");
            if repeating && ack != last_ack {
                let result = r.u16("trolley.command_result");
                let stage = r.u16("trolley.stage");
                let near = (r.pos[TROLLEY] - 8.0).abs() < 0.03;
                // A repeat that lands in the cycle after arrival is a new
                // move: zero-length (stage 6) or a millimetre correction
                // (stage 1 at the target). Anything else taken mid-move is a bug.
                assert!(
                    result == 6 || stage == 6 || near,
                    "repeat taken mid-move: result {result}, stage {stage}, at {:.4} m",
                    r.pos[TROLLEY]
                );
                refused += u32::from(result == 6);
                repeating = result == 6;
                last_ack = ack;
            }
        }
        assert_eq!(r.u16("trolley.stage"), 6, "did not arrive");
        let err = r.pos[TROLLEY] - 8.0;
        eprintln!("repeated move: {refused} repeats refused with 6, arrival error {err:+.4} m");
        assert!(refused > 100);
        assert!(err.abs() < 0.03, "arrived at {}", r.pos[TROLLEY]);
        assert!(r.max_step < MAX_RAMP_STEP_MPS, "step {}", r.max_step);
    });
}

/// [`with_rig`] on a daemon whose config file has `server` in its `[server]` table.
fn with_rig_on(server: &str, test: impl AsyncFnOnce(&mut Rig)) -> Daemon {
    let dir = tempfile::tempdir().unwrap();
    let cfg = daemon::config_file(&dir, &format!("[server]\n{server}\n"));
    with_rig(BIN, &["--config", cfg.to_str().unwrap()], test)
}

async fn connect_from(local: &str, addr: SocketAddr) -> std::io::Result<tokio::net::TcpStream> {
    let sock = tokio::net::TcpSocket::new_v4()?;
    sock.bind(format!("{local}:0").parse().unwrap())?;
    sock.connect(addr).await
}

/// `server.writers = ["127.0.0.1/32"]`: a client on 127.0.0.2 gets exception
/// 01 for FC6/FC16/FC23, nothing changes, its reads work, nothing moves.
#[test]
fn a_non_writer_gets_01_and_nothing_changes_or_moves() {
    with_rig_on(r#"writers = ["127.0.0.1/32"]"#, async |r: &mut Rig| {
        let stream = connect_from("127.0.0.2", r.addr).await.unwrap();
        assert_eq!(stream.local_addr().unwrap().ip().to_string(), "127.0.0.2");
        let mut evil = tokio_modbus::client::tcp::attach_slave(stream, Slave(255));
        let (lo, hi) = r.map.span();
        let plc_fields: Vec<String> = r
            .map
            .0
            .iter()
            .filter(|(_, f)| f.access == "plc")
            .map(|(n, _)| n.clone())
            .filter(|n| n != "plc.heartbeat" && !n.ends_with(".position"))
            .collect();
        r.read_all().await;
        let before: Vec<u16> = plc_fields.iter().map(|n| r.u16(n)).collect();
        let ack0 = r.u16("trolley.command_ack");
        let target = r.map.addr("trolley.target");
        let command = r.map.addr("trolley.command");
        let rope = r.map.addr("hoist.rope_length");
        let mut refused = 0;
        for round in 0..20u16 {
            let e = evil.write_single_register(command + 1, 1000 + round).await;
            assert_eq!(e.unwrap(), Err(ExceptionCode::IllegalFunction));
            let e = evil
                .write_multiple_registers(target, &f32_words(20.0))
                .await;
            assert_eq!(e.unwrap(), Err(ExceptionCode::IllegalFunction));
            let e = evil
                .write_multiple_registers(command, &[1, 2000 + round])
                .await;
            assert_eq!(e.unwrap(), Err(ExceptionCode::IllegalFunction));
            let e = evil
                .read_write_multiple_registers(lo, 4, rope, &f32_words(f32::NAN))
                .await;
            assert_eq!(e.unwrap(), Err(ExceptionCode::IllegalFunction));
            refused += 4;
            // Reads work, FC3 and FC4.
            let all = evil.read_holding_registers(lo, hi - lo).await.unwrap();
            assert_eq!(all.map(|w| w.len()), Ok(usize::from(hi - lo)));
            let all = evil.read_input_registers(lo, hi - lo).await.unwrap();
            assert_eq!(all.map(|w| w.len()), Ok(usize::from(hi - lo)));
            r.tick().await;
        }
        r.assert_still(30, "after non-writer writes").await;
        let after: Vec<u16> = plc_fields.iter().map(|n| r.u16(n)).collect();
        assert_eq!(before, after, "a non-writer changed {plc_fields:?}");
        assert_eq!(r.u16("trolley.command_ack"), ack0);
        assert_eq!(r.u16("trolley.fault"), 0);
        assert_eq!(r.max_abs_ref, 0.0);
        // The writer still commands normally.
        let (result, _, _) = r.command(TROLLEY, 1, 6.0).await;
        assert_eq!(result, 0);
        eprintln!("non-writer: {refused} writes answered 01, 40 reads served, nothing changed");
    });
}

/// `server.clients = ["127.0.0.1/32"]`: a client on 127.0.0.3 is closed at
/// accept (no reply to its request), and the allowed PLC is unaffected.
#[test]
fn a_foreign_client_is_closed_at_accept() {
    let d = with_rig_on(r#"clients = ["127.0.0.1/32"]"#, async |r: &mut Rig| {
        for _ in 0..5 {
            let t = Instant::now();
            // The kernel completes the handshake; the daemon closes at accept.
            let Ok(mut s) = connect_from("127.0.0.3", r.addr).await else {
                continue;
            };
            let read = [0, 1, 0, 0, 0, 6, 255, 3, 0, 0, 0, 1];
            let _ = s.write_all(&read).await;
            let mut buf = [0u8; 16];
            let got = tokio::time::timeout(Duration::from_secs(2), s.read(&mut buf))
                .await
                .expect("foreign connection left open");
            assert!(
                matches!(got, Ok(0) | Err(_)),
                "foreign client got a reply: {got:?}"
            );
            eprintln!("foreign client closed after {} µs", t.elapsed().as_micros());
            r.tick().await;
        }
        r.assert_still(10, "after foreign clients").await;
        let (result, _, _) = r.command(TROLLEY, 1, 6.0).await;
        assert_eq!(result, 0, "the PLC is still served");
    });
    let log = d.log_lines().join("\n");
    assert!(log.contains("peer not in server.clients"), "{log}");
}
