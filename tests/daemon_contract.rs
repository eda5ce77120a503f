//! The PLC contract of docs/PLC.md against the real daemon binary over
//! Modbus/TCP on loopback: register map, exceptions, the command handshake, a
//! move, faults with a controlled stop, shutdown, and config refusal.

use std::time::{Duration, Instant};

use crane_testkit::daemon;
use crane_testkit::daemon::{f32_words, rt, words_f32, Daemon, Map, Plc};
use tokio_modbus::prelude::*;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

const AXES: [&str; 2] = ["bridge", "trolley"];

#[test]
fn the_map_has_every_field_of_the_contract() {
    let map = Map::from_binary(BIN, None);
    let plc = [("plc.heartbeat", "u16"), ("hoist.rope_length", "f32")];
    let ctl = [
        ("controller.heartbeat", "u16"),
        ("controller.status", "u16"),
    ];
    for (n, t) in plc {
        assert_eq!(map.get(n).ty, t, "{n}");
        assert_eq!(map.get(n).access, "plc", "{n}");
    }
    for (n, t) in ctl {
        assert_eq!(map.get(n).ty, t, "{n}");
        assert_eq!(map.get(n).access, "controller", "{n}");
    }
    for axis in AXES {
        for (f, t, a) in [
            ("position", "f32", "plc"),
            ("target", "f32", "plc"),
            ("command", "u16", "plc"),
            ("command_seq", "u16", "plc"),
            ("command_ack", "u16", "controller"),
            ("speed_ref", "f32", "controller"),
            ("stage", "u16", "controller"),
            ("fault", "u16", "controller"),
            ("remaining", "f32", "controller"),
            ("sway", "f32", "controller"),
        ] {
            let name = format!("{axis}.{f}");
            assert_eq!(map.get(&name).ty, t, "{name}");
            assert_eq!(map.get(&name).access, a, "{name}");
        }
    }
}

#[test]
fn exceptions_are_answered_as_the_contract_says() {
    let d = Daemon::start(BIN, &[]);
    rt().block_on(async {
        let mut plc = Plc::new(BIN, d.addr).await;
        let (lo, hi) = plc.map.span();
        // Whole map readable with FC3 and FC4.
        let n = hi - lo;
        let all = plc.read_words(lo, n).await;
        assert_eq!(all.len(), n as usize);
        let inp = plc.ctx.read_input_registers(lo, n).await.unwrap().unwrap();
        assert_eq!(inp.len(), n as usize);
        // Outside the map: 02.
        let e = plc.ctx.read_holding_registers(hi, 1).await.unwrap();
        assert_eq!(e, Err(ExceptionCode::IllegalDataAddress));
        let e = plc.ctx.read_holding_registers(hi - 1, 2).await.unwrap();
        assert_eq!(e, Err(ExceptionCode::IllegalDataAddress));
        // Writing a controller register: 02 and nothing changes.
        let stage = plc.map.addr("trolley.stage");
        let e = plc.ctx.write_single_register(stage, 5).await.unwrap();
        assert_eq!(e, Err(ExceptionCode::IllegalDataAddress));
        assert_eq!(plc.read_u16("trolley.stage").await, 0);
        // A multi-register write that touches one controller register: nothing written.
        let hb = plc.map.addr("controller.heartbeat");
        let before = plc.read_words(hb - 1, 1).await;
        let e = plc
            .ctx
            .write_multiple_registers(hb - 1, &[0x1234, 0x5678])
            .await
            .unwrap();
        assert_eq!(e, Err(ExceptionCode::IllegalDataAddress));
        let after = plc.read_words(hb - 1, 1).await;
        assert_eq!(before, after);
        // Over the protocol's quantity limit: 03.
        let e = plc.ctx.read_holding_registers(lo, 126).await.unwrap();
        assert_eq!(e, Err(ExceptionCode::IllegalDataValue));
        // Coils do not exist: 01.
        let e = plc.ctx.read_coils(0, 1).await.unwrap();
        assert_eq!(e, Err(ExceptionCode::IllegalFunction));
        // FC23 where supported: write the PLC block, read it back.
        let rope = plc.map.addr("hoist.rope_length");
        let r = plc
            .ctx
            .read_write_multiple_registers(rope, 2, rope, &f32_words(6.5))
            .await
            .unwrap()
            .unwrap();
        assert_eq!(words_f32(&r), 6.5);
    });
}

#[test]
fn unit_ids_0_1_and_255_are_served() {
    let d = Daemon::start(BIN, &[]);
    rt().block_on(async {
        for unit in [0u8, 1, 255] {
            let mut ctx = daemon::connect(d.addr, unit).await;
            let hb = Map::from_binary(BIN, None).addr("controller.heartbeat");
            let r = ctx.read_holding_registers(hb, 1).await;
            assert!(matches!(r, Ok(Ok(_))), "unit {unit}: {r:?}");
        }
    });
}

/// A reference change between two reads per control period of the daemon's that
/// separates the two values: the ramp measure of these tests. Unlike
/// [`daemon::step_per_cycle`] (client-timed, normalised over at most 10 cycles) it
/// needs no cap: the count is the daemon's own, so a read late by a second spreads
/// its change over the 100 periods it spans (with the cap, a 0.0025 ramp read that late
/// showed 0.025), and a real step still shows whole between two reads a period apart.
fn step_per_period(dv_mps: f32, periods: u32) -> f32 {
    dv_mps.abs() / periods.max(1) as f32
}

/// A PLC with an ideal crane: position integrates the speed reference.
///
/// `max_step` is the largest change of an axis's reference per control cycle of the
/// daemon's: between two reads, divided by the daemon's periods between the two values
/// (`controller.heartbeat`, +1 per cycle run, plus `controller.overruns`, +1 per period
/// skipped or late; read in the same request as the references, one snapshot). It
/// measures the daemon's ramp, not the client's scheduling: timed by the client, one
/// late round trip in a tick (the other axis's read and write) made a read span more
/// of the daemon's cycles than the ticks' start times said (0.031 against the 0.03
/// bound on a 0.0025 ramp, at load 10), and so would a daemon cycle woken late (its
/// reference follows the clock).
struct KinematicPlc {
    plc: Plc,
    heartbeat: u16,
    pos: [f32; 2],
    pub heartbeat_running: bool,
    last: Instant,
    /// `controller.heartbeat` and `controller.overruns` at the last read.
    counts: Option<(u16, u32)>,
    pub refs: [f32; 2],
    pub max_step: [f32; 2],
}

impl KinematicPlc {
    /// Connected, rope 4 m, at `pos`, after 11 PLC cycles.
    async fn new(d: &Daemon, pos: [f32; 2]) -> Self {
        let mut k = KinematicPlc {
            plc: Plc::new(BIN, d.addr).await,
            heartbeat: 0,
            pos,
            heartbeat_running: true,
            last: Instant::now(),
            counts: None,
            refs: [0.0; 2],
            max_step: [0.0; 2],
        };
        k.plc.write_f32("hoist.rope_length", 4.0).await;
        for _ in 0..11 {
            k.tick().await;
        }
        k
    }

    /// Run PLC cycles for `d` (real time).
    async fn run_for(&mut self, d: Duration) {
        let t0 = Instant::now();
        while t0.elapsed() < d {
            self.tick().await;
        }
    }

    /// One read from `controller.heartbeat` to the last `speed_ref` (the references
    /// and the daemon's period count from one cycle); `None` once the daemon is gone.
    async fn read_block(&mut self) -> Option<Vec<u16>> {
        let lo = self.plc.map.addr("controller.heartbeat");
        let hi = self.plc.map.addr("trolley.speed_ref") + 2;
        match self.plc.ctx.read_holding_registers(lo, hi - lo).await {
            Ok(Ok(w)) => Some(w),
            _ => None,
        }
    }

    /// `name`'s words in a block from [`Self::read_block`].
    fn in_block<'w>(&self, block: &'w [u16], name: &str) -> &'w [u16] {
        let lo = self.plc.map.addr("controller.heartbeat");
        &block[usize::from(self.plc.map.addr(name) - lo)..]
    }

    /// The daemon's periods since the previous block (heartbeat + overruns; 1 for the
    /// first block).
    fn periods_since_last(&mut self, block: &[u16]) -> u32 {
        let beats = self.in_block(block, "controller.heartbeat")[0];
        let o = self.in_block(block, "controller.overruns");
        let overruns = (u32::from(o[0]) << 16) | u32::from(o[1]);
        let periods = self.counts.map_or(1, |(b, o)| {
            u32::from(beats.wrapping_sub(b)) + overruns.wrapping_sub(o)
        });
        self.counts = Some((beats, overruns));
        periods
    }

    async fn tick(&mut self) {
        let dt = self.last.elapsed().as_secs_f32();
        self.last = Instant::now();
        let w = self.read_block().await.expect("the daemon answers");
        let periods = self.periods_since_last(&w);
        for (i, axis) in AXES.iter().enumerate() {
            let v = words_f32(self.in_block(&w, &format!("{axis}.speed_ref")));
            self.pos[i] += v * dt;
            self.max_step[i] = self.max_step[i].max(step_per_period(v - self.refs[i], periods));
            self.refs[i] = v;
            let p = self.pos[i];
            self.plc.write_f32(&format!("{axis}.position"), p).await;
        }
        if self.heartbeat_running {
            self.heartbeat = self.heartbeat.wrapping_add(1);
            self.plc.write_u16("plc.heartbeat", self.heartbeat).await;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }

    async fn command(&mut self, axis: &str, cmd: u16, target: f32) -> (u16, u16) {
        self.plc.write_f32(&format!("{axis}.target"), target).await;
        self.plc.write_u16(&format!("{axis}.command"), cmd).await;
        let seq = self
            .plc
            .read_u16(&format!("{axis}.command_seq"))
            .await
            .wrapping_add(1);
        self.plc
            .write_u16(&format!("{axis}.command_seq"), seq)
            .await;
        for _ in 0..100 {
            self.tick().await;
            if self.plc.read_u16(&format!("{axis}.command_ack")).await == seq {
                let result = self.plc.read_u16(&format!("{axis}.command_result")).await;
                let stage = self.plc.read_u16(&format!("{axis}.stage")).await;
                return (result, stage);
            }
        }
        panic!("command {cmd} on {axis} not acknowledged");
    }

    async fn until(&mut self, secs: f32, name: &str, pred: impl Fn(u16) -> bool) -> bool {
        let end = Instant::now() + Duration::from_secs_f32(secs);
        while Instant::now() < end {
            self.tick().await;
            if pred(self.plc.read_u16(name).await) {
                return true;
            }
        }
        false
    }
}

#[test]
fn handshake_and_move_on_both_axes_at_once() {
    let d = Daemon::start(BIN, &[]);
    rt().block_on(async {
        let mut k = KinematicPlc::new(&d, [3.0, 5.0]).await;
        assert_ne!(
            k.plc.read_u16("controller.status").await & 0b10,
            0,
            "PLC alive bit"
        );
        let (r, s) = k.command("trolley", 1, 6.0).await;
        assert_eq!((r, s), (0, 1));
        let (r, _) = k.command("bridge", 1, 1.5).await;
        assert_eq!(r, 0);
        assert!(
            k.until(40.0, "trolley.stage", |s| s == 6).await,
            "trolley arrives"
        );
        assert!(
            k.until(40.0, "bridge.stage", |s| s == 6).await,
            "bridge arrives"
        );
        assert!((k.pos[1] - 6.0).abs() < 0.03, "trolley at {}", k.pos[1]);
        assert!((k.pos[0] - 1.5).abs() < 0.03, "bridge at {}", k.pos[0]);
        // 10 ms PLC cycle + read latency: a ramp at ≤ 0.35 m/s² never steps more than ~0.02.
        assert!(k.max_step[1] < 0.03, "speed stepped {}", k.max_step[1]);
        let remaining = k.plc.read_f32("trolley.remaining").await;
        assert!(remaining.abs() < 0.03);
    });
}

#[test]
fn heartbeat_lost_mid_move_faults_every_axis_with_a_ramp_down() {
    let d = Daemon::start(BIN, &[]);
    rt().block_on(async {
        let mut k = KinematicPlc::new(&d, [3.0, 5.0]).await;
        k.command("trolley", 1, 20.0).await;
        k.run_for(Duration::from_secs(5)).await;
        assert!(k.refs[1] > 0.5);
        k.heartbeat_running = false;
        let t_lost = Instant::now();
        assert!(k.until(2.0, "trolley.fault", |f| f == 1).await);
        let detect = t_lost.elapsed();
        assert!(
            detect >= Duration::from_millis(450),
            "fault before the timeout: {detect:?}"
        );
        assert_eq!(k.plc.read_u16("bridge.fault").await, 1);
        assert_eq!(k.plc.read_u16("trolley.stage").await, 8);
        let end = Instant::now() + Duration::from_secs(15);
        while k.refs[1] != 0.0 && Instant::now() < end {
            k.tick().await;
        }
        assert_eq!(k.refs[1], 0.0, "ramped to zero");
        for _ in 0..50 {
            k.tick().await;
            assert_eq!(k.refs[1], 0.0, "holds zero");
        }
        eprintln!(
            "max reference step per daemon cycle {:.4} m/s",
            k.max_step[1]
        );
        assert!(
            k.max_step[1] < 0.03,
            "the stop was a ramp, max step {}",
            k.max_step[1]
        );
        let (r, _) = k.command("trolley", 1, 10.0).await;
        assert_eq!(r, 6, "no move while faulted");
    });
}

#[test]
fn sigterm_mid_move_ramps_to_standstill_then_exits_0() {
    let d = Daemon::start(BIN, &[]);
    let k_final = rt().block_on(async {
        let mut k = KinematicPlc::new(&d, [3.0, 5.0]).await;
        k.command("trolley", 1, 25.0).await;
        k.run_for(Duration::from_secs(5)).await;
        let pid = d.child.id().to_string();
        std::process::Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap();
        // Keep playing the PLC until the daemon goes away.
        let mut last_ref = k.refs[1];
        loop {
            let dt = k.last.elapsed().as_secs_f32();
            k.last = Instant::now();
            let Some(w) = k.read_block().await else {
                break;
            };
            let periods = k.periods_since_last(&w);
            let v = words_f32(k.in_block(&w, "trolley.speed_ref"));
            assert!(
                step_per_period(v - last_ref, periods) < 0.03,
                "stepped from {last_ref} to {v} in {periods} control periods"
            );
            k.pos[1] += v * dt;
            last_ref = v;
            let hb = k.heartbeat.wrapping_add(1);
            k.heartbeat = hb;
            if k.plc
                .ctx
                .write_single_register(k.plc.map.addr("plc.heartbeat"), hb)
                .await
                .is_err()
            {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        last_ref
    });
    assert!(k_final.abs() < 0.05, "daemon left with speed_ref {k_final}");
    let mut d = d;
    let status = d.child.wait().unwrap();
    assert!(status.success(), "exit {status:?}");
}

#[test]
fn bad_configs_are_refused_by_key_before_binding() {
    let dir = tempfile::tempdir().unwrap();
    let axis = |extra: &str, v_min: &str, table: &str| {
        format!(
            "[axes.trolley]\nv_max = 1.0\nv_min = {v_min}\ndead_time_s = 0.15\n\
             braking_table = {table}\nbraking_table_rope_length = 4.0\n\
             position_limits = [0.0, 30.0]\n{extra}"
        )
    };
    let good_table = "[[0.08, 0.017], [0.10, 0.020]]";
    let cases = [
        (axis("", "2.0", good_table), "axes.trolley.v_min"),
        (axis("v_maxx = 1.0\n", "0.1", good_table), "v_maxx"),
        ("[control]\ncycle_ms = 0\n".to_string(), "control.cycle_ms"),
        (
            axis("", "0.1", "[[0.10, 0.020], [0.08, 0.017]]"),
            "axes.trolley.braking_table",
        ),
        (
            "[server]\nlisten = \"nowhere\"\n".to_string(),
            "server.listen",
        ),
    ];
    for (i, (toml, key)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&path, toml).unwrap();
        let out = std::process::Command::new(BIN)
            .arg("check-config")
            .arg(&path)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{toml} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(key),
            "{toml}: message does not name {key}: {err}"
        );
        // `run` refuses the same file before binding (a port that is free).
        let out = std::process::Command::new(BIN)
            .args(["run", "--listen", "127.0.0.1:0", "--config"])
            .arg(&path)
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(key), "run: {err}");
        assert!(!err.contains("listening on"));
    }
}

#[test]
fn sighup_with_a_broken_config_file_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = daemon::config_file(&dir, "[control]\ncycle_ms = 10\n");
    let d = Daemon::start(BIN, &["--config", path.to_str().unwrap()]);
    // The operator breaks the file, then asks for a reload.
    std::fs::write(&path, "[control]\ncycle_ms = \"fast\"\n[nonsense\n").unwrap();
    let pid = d.child.id().to_string();
    std::process::Command::new("kill")
        .args(["-HUP", &pid])
        .status()
        .unwrap();
    daemon::assert_control_cycles_run(BIN, d.addr);
    std::thread::sleep(Duration::from_millis(100));
    let log = d.log_lines().join("\n");
    assert!(log.contains("SIGHUP"), "SIGHUP not logged:\n{log}");
    let status = d.terminate();
    assert!(status.success());
}
