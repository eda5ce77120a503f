//! Load benchmark (not a timed test): the real daemon on loopback, a PLC that
//! plays the simulated crane (`plant::Plant`, default parameters, rope 4 m)
//! through the paper's 8 m trolley move, and N extra clients reading the whole
//! register map flat out during the move and its settle time.
//!
//! Reports per client count: request latency p50/p99/max, requests/s, errors
//! (every request must be answered), the control-cycle wake-up lateness the
//! daemon measured itself (its final `stopped` log line), and the move's final
//! error (target − the plant's *true* position, 2 s after arrival) and residual
//! sway. The planner is configured as on a crane: braking table and drive
//! delay commissioned on the same plant ([`commissioned_planner_params`]).
//!
//! The PLC runs on its own OS thread and runtime, as a real PLC has its own
//! CPU: on a 2-core machine the load clients would otherwise starve it, which
//! would measure the bench, not the daemon.
//!
//! Each client count runs once per *variant* of the daemon's configuration:
//! `normal` (the default scheduler) and `fifo` (`control.realtime_priority`
//! = 50: SCHED_FIFO for the control thread), optionally `fifo_cpuN` (also
//! `control.cpu = N`). The "granted" column says what the machine allowed
//! (from the daemon's log). To add a kind of load, add a generator next to
//! [`spawn_modbus_readers`] and start it in [`run`]; its tasks stop when
//! `stop` is set and return their latencies and errors.
//!
//! `cargo bench --bench modbus_load` (env `LOAD_CLIENTS=0,4,16,32`,
//! `LOAD_VARIANTS=normal,fifo,fifo_cpu1`, `LOAD_DAEMON_BIN`: another daemon
//! binary in place of this build's, for an A/B).
//!
//! Second section ([`http_flood`]): the console's HTTP flood during the same
//! move (env `LOAD_HTTP_RPS=0,1000`, `LOAD_HTTP_RUNS=3`).
//!
//! First section ([`modbus_compare`]): the daemon beside a plain tokio-modbus
//! server, same load client (by default the lean [`raw_fc3`] one, pinned
//! with [`pinning`]), interleaved rounds at 1, 4 and 16 connections.
//! `LOAD_SECTIONS=compare,move,http` (the default: all three) picks sections.

mod http_flood;
mod modbus_compare;
mod pinning;
mod raw_fc3;

use std::io::{BufRead, BufReader, Write as _};
use std::net::SocketAddr;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crane_core::config::Config;
use crane_core::registers::RegisterMap;
use crane_sim::compare::commissioned_planner_params;
use crane_sim::plant::{Plant, PlantParams};
use crane_testkit::plc as plc_block;
use tokio_modbus::prelude::*;

const BIN: &str = env!("CARGO_BIN_EXE_crane-planner");
const ROPE_M: f64 = 4.0;
const FROM_M: f64 = 2.0;
/// The paper's travel.
const TRAVEL_M: f64 = 8.0;
/// After arrival, the PLC keeps the loop closed this long before measuring.
const SETTLE_S: f64 = 2.0;
const PLC_CYCLE: Duration = Duration::from_millis(10);
/// Nice level of the daemon, as in deploy/crane-planner.service.
const DAEMON_NICE: &str = "-5";
/// Nice level of the PLC thread (below the daemon: it stands for separate hardware).
const PLC_NICE: &str = "-10";
/// A request not answered within this counts as an error.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(2);

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return; // `cargo test --benches` lists targets
    }
    if std::env::args().any(|a| a == modbus_compare::PLAIN_SERVER_ARG) {
        return modbus_compare::plain_server_main();
    }
    let sections = std::env::var("LOAD_SECTIONS").unwrap_or_else(|_| "compare,move,http".into());
    let section = |name: &str| sections.split(',').any(|s| s.trim() == name);
    if section("compare") {
        modbus_compare::section(&daemon_bin());
    }
    if !section("move") && !section("http") {
        return;
    }
    let clients: Vec<usize> = std::env::var("LOAD_CLIENTS")
        .unwrap_or_else(|_| "0,4,16,32".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let variants: Vec<Variant> = std::env::var("LOAD_VARIANTS")
        .unwrap_or_else(|_| "normal,fifo".into())
        .split(',')
        .filter_map(|s| Variant::parse(s.trim()))
        .collect();
    let dir = tempfile::tempdir().expect("tempdir");
    let config = dir.path().join("commissioned.toml");
    let toml = commissioned_config();
    std::fs::File::create(&config)
        .and_then(|mut f| f.write_all(toml.as_bytes()))
        .expect("write config");
    println!("commissioned config:\n{toml}");
    if section("move") {
        println!("| variant | granted | clients | requests | req/s | errors | p50 µs | p99 µs | max µs | cycle late p50 µs | p99 µs | max µs | overruns | PLC cycle max ms | final error mm | residual sway ° | move s |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        for v in &variants {
            for &n in &clients {
                run(n, &config, v);
            }
        }
    }
    if section("http") {
        http_flood::section(&config);
    }
}

/// A configuration of the daemon under test.
struct Variant {
    name: String,
    /// Environment overrides (`CRANE_PLANNER__...`).
    env: Vec<(&'static str, String)>,
}

impl Variant {
    fn parse(name: &str) -> Option<Variant> {
        let mut env = Vec::new();
        if name.starts_with("fifo") {
            env.push((
                "CRANE_PLANNER__CONTROL__REALTIME_PRIORITY",
                "50".to_string(),
            ));
        }
        if let Some(cpu) = name.split("_cpu").nth(1) {
            env.push(("CRANE_PLANNER__CONTROL__CPU", cpu.to_string()));
        }
        (name == "normal" || name.starts_with("fifo")).then(|| Variant {
            name: name.to_string(),
            env,
        })
    }
}

/// Both axes with the braking table and drive delay measured on the default plant.
fn commissioned_config() -> String {
    let (params, table) = commissioned_planner_params(&PlantParams::default(), ROPE_M, 1.0, 0.1)
        .expect("commissioning");
    let table: Vec<String> = table
        .iter()
        .map(|(v, d)| format!("[{v:?}, {d:?}]"))
        .collect();
    // `position_noise_m` widens the jump check (fault 2); see docs/RELIABILITY.md.
    let noise = std::env::var("LOAD_POSITION_NOISE_M")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .map(|v| format!("position_noise_m = {v:?}\n"))
        .unwrap_or_default();
    let mut s =
        String::from("# Written by benches/modbus_load: commissioned on PlantParams::default().\n");
    for axis in ["bridge", "trolley"] {
        s += &format!(
            "[axes.{axis}]\nv_max = {:?}\nv_min = {:?}\ndead_time_s = {:?}\nbraking_table = [{}]\n\
             braking_table_rope_length = {ROPE_M:?}\nposition_limits = [0.0, 30.0]\n{noise}\n",
            params.v_max_mps(),
            params.v_min_mps(),
            params.dead_time_s(),
            table.join(", ")
        );
    }
    s
}

/// What the PLC saw over the move.
#[derive(Debug, Default)]
struct MoveReport {
    final_error_m: f64,
    residual_sway_deg: f64,
    move_s: f64,
    plc_cycle_max_ms: f64,
    fault: u16,
    /// The PLC's last cycles before a fault was first seen (diagnosis).
    before_fault: Vec<String>,
}

fn quantile(sorted: &[u64], p: f64) -> u64 {
    sorted
        .get(((sorted.len() as f64 * p) as usize).min(sorted.len().saturating_sub(1)))
        .copied()
        .unwrap_or(0)
}

/// The daemon under test: this build's, or `LOAD_DAEMON_BIN` (another build,
/// for an A/B of a change under the same bench).
fn daemon_bin() -> String {
    std::env::var("LOAD_DAEMON_BIN").unwrap_or_else(|_| BIN.into())
}

/// The daemon binary as deployed: deploy/crane-planner.service runs it at
/// Nice=-5 (needs root here; without it the daemon runs at the bench's level).
fn daemon_command() -> Command {
    if daemon_nice_allowed() {
        let mut c = Command::new("nice");
        c.args(["-n", DAEMON_NICE, &daemon_bin()]);
        c
    } else {
        Command::new(daemon_bin())
    }
}

/// Read `who`'s log lines up to "listening on <addr>"; the address.
fn listening_addr(
    lines: &mut impl Iterator<Item = std::io::Result<String>>,
    who: &str,
) -> SocketAddr {
    loop {
        let l = lines
            .next()
            .unwrap_or_else(|| panic!("{who} exited"))
            .expect("log line");
        if let Some(rest) = l.split("listening on ").nth(1) {
            break rest
                .split_whitespace()
                .next()
                .and_then(|a| a.parse().ok())
                .expect("listen address");
        }
    }
}

/// The value of `key=` in the daemon's `stopped` log line ("?" when absent).
fn log_field(line: &str, key: &str) -> String {
    line.split(&format!("{key}="))
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .unwrap_or("?")
        .to_string()
}

fn run(n: usize, config: &std::path::Path, variant: &Variant) {
    let mut cmd = daemon_command();
    let mut child = cmd
        .args(["run", "--listen", "127.0.0.1:0", "--config"])
        .arg(config)
        .env("RUST_LOG", "info")
        .env("CRANE_PLANNER__SERVER__MAX_CONNECTIONS", "64")
        .envs(variant.env.iter().map(|(k, v)| (*k, v.as_str())))
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn daemon (cargo bench builds it)");
    let mut lines = BufReader::new(child.stderr.take().expect("stderr")).lines();
    let addr = listening_addr(&mut lines, "daemon");
    let map = RegisterMap::from_config(&Config::default());
    let span = map.span();
    let (span_lo, span_len) = (span.start as u16, (span.end - span.start) as u16);
    let stop = Arc::new(AtomicBool::new(false));

    // The PLC: its own thread and runtime.
    let plc = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            // A PLC has a CPU of its own; here it shares 2 cores with 32
            // flat-out clients, so it gets the scheduler's preference instead.
            let reniced = renice_this_thread(PLC_NICE);
            if !reniced {
                eprintln!("note: could not renice the PLC thread (not root?)");
            }
            tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .expect("PLC runtime")
                .block_on(plc(addr, map, stop))
        })
    };

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("client runtime");
    let t_start = Instant::now();
    let (lat, errors) = rt.block_on(async {
        let tasks = spawn_modbus_readers(n, addr, span_lo, span_len, &stop);
        let mut all = Vec::new();
        let mut errors = 0;
        for t in tasks {
            let (l, e) = t.await.expect("client task");
            all.extend(l);
            errors += e;
        }
        all.sort_unstable();
        (all, errors)
    });
    let report = plc.join().expect("PLC thread");
    let seconds = t_start.elapsed().as_secs_f64();
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill");
    let mut summary = String::new();
    let mut faults = Vec::new();
    let mut granted = Vec::new();
    for l in lines.map_while(Result::ok) {
        if l.contains("stopped") {
            summary = l;
        } else if l.contains("fault latched") {
            faults.push(l);
        } else if l.contains("SCHED_FIFO refused") {
            granted.push("FIFO refused");
        } else if l.contains("runs SCHED_FIFO") {
            granted.push("FIFO 50");
        } else if l.contains("control thread pinned") {
            granted.push("pinned");
        } else if l.contains("could not pin") {
            granted.push("pin refused");
        }
    }
    let granted = if granted.is_empty() {
        "-".to_string()
    } else {
        granted.join(", ")
    };
    let _ = child.wait();
    let field = |k: &str| log_field(&summary, k);
    let total = lat.len();
    println!(
        "| {} | {granted} | {n} | {total} | {:.0} | {errors} | {} | {} | {} | {} | {} | {} | {} | {:.1} | {:+.2} | {:.3} | {:.2} |",
        variant.name,
        total as f64 / seconds,
        quantile(&lat, 0.5),
        quantile(&lat, 0.99),
        lat.last().copied().unwrap_or(0),
        field("late_p50_us"),
        field("late_p99_us"),
        field("late_max_us"),
        field("overruns"),
        report.plc_cycle_max_ms,
        report.final_error_m * 1000.0,
        report.residual_sway_deg,
        report.move_s,
    );
    if report.fault != 0 {
        println!("  (trolley fault {} during the move)", report.fault);
        for l in faults {
            println!("  daemon: {l}");
        }
        println!("  PLC cycles before: t ms | dt ms | position write µs | laser m | speed_ref");
        for l in &report.before_fault {
            println!("  {l}");
        }
    }
}

/// One FC3 of `quantity` registers from `start` within [`REQUEST_TIMEOUT`]: its
/// latency in µs, and `Ok(whether all `quantity` words came back)` for an answer
/// (an exception counts as not), `Err(())` for a transport error or a timeout.
async fn timed_read(
    ctx: &mut tokio_modbus::client::Context,
    start: u16,
    quantity: u16,
) -> (u64, Result<bool, ()>) {
    let t = Instant::now();
    let r =
        tokio::time::timeout(REQUEST_TIMEOUT, ctx.read_holding_registers(start, quantity)).await;
    let us = t.elapsed().as_micros() as u64;
    let reply = match r {
        Ok(Ok(answer)) => Ok(matches!(answer, Ok(ref w) if w.len() == usize::from(quantity))),
        _ => Err(()),
    };
    (us, reply)
}

/// `n` clients reading the whole map flat out until `stop`; each returns its
/// request latencies (µs) and error count.
fn spawn_modbus_readers(
    n: usize,
    addr: SocketAddr,
    span_lo: u16,
    span_len: u16,
    stop: &Arc<AtomicBool>,
) -> Vec<tokio::task::JoinHandle<(Vec<u64>, u64)>> {
    (0..n)
        .map(|_| {
            let stop = stop.clone();
            tokio::spawn(async move {
                let mut lat = Vec::with_capacity(200_000);
                let mut errors = 0u64;
                let Ok(mut ctx) = tcp::connect_slave(addr, Slave(255)).await else {
                    return (lat, 1);
                };
                while !stop.load(Ordering::Relaxed) {
                    let (us, reply) = timed_read(&mut ctx, span_lo, span_len).await;
                    lat.push(us);
                    if reply != Ok(true) {
                        errors += 1;
                        if reply.is_err() {
                            // Transport error or timeout: reconnect.
                            match tcp::connect_slave(addr, Slave(255)).await {
                                Ok(c) => ctx = c,
                                Err(_) => tokio::time::sleep(Duration::from_millis(10)).await,
                            }
                        }
                    }
                }
                (lat, errors)
            })
        })
        .collect()
}

/// Whether `nice -n -5` works here (root, or CAP_SYS_NICE).
fn daemon_nice_allowed() -> bool {
    Command::new("nice")
        .args(["-n", DAEMON_NICE, "true"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
        && Command::new("nice")
            .args(["-n", DAEMON_NICE, "nice"])
            .output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == DAEMON_NICE)
}

/// Set this thread's nice level (Linux: nice is per thread) with `renice`.
fn renice_this_thread(level: &str) -> bool {
    let Ok(link) = std::fs::read_link("/proc/thread-self") else {
        return false;
    };
    let Some(tid) = link.file_name().and_then(|t| t.to_str()).map(str::to_owned) else {
        return false;
    };
    Command::new("renice")
        .args(["-n", level, "-p", &tid])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// One PLC cycle every 10 ms: step the plant over the elapsed time with the
/// reference it was given, write heartbeat and laser position, read the map.
/// Commands the 8 m move once the daemon sees the PLC alive, measures 2 s
/// after arrival, then tells the clients to stop.
async fn plc(addr: SocketAddr, map: RegisterMap, stop: Arc<AtomicBool>) -> MoveReport {
    let mut report = MoveReport::default();
    let ctx = tcp::connect_slave(addr, Slave(255))
        .await
        .expect("PLC connect");
    let mut plc = plc_block::PlcBlock::new(ctx, map);
    let mut plant = Plant::new(PlantParams {
        rope_length_m: ROPE_M,
        initial_position_m: FROM_M,
        ..PlantParams::default()
    })
    .expect("plant");
    let target = FROM_M + TRAVEL_M;
    plc.write_f32("hoist.rope_length", ROPE_M as f32).await;
    let mut speed_ref = 0.0f64;
    let mut last = Instant::now();
    let mut ticker = tokio::time::interval(PLC_CYCLE);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut cycle_max = Duration::ZERO;
    let mut phase = 0u8; // 0 warm-up, 1 moving, 2 settling
    let (mut t_move, mut t_arrived) = (None::<Instant>, None::<Instant>);
    let mut seq = 0u16;
    let started = Instant::now();
    let mut history: Vec<String> = Vec::new();
    loop {
        ticker.tick().await;
        let now = Instant::now();
        let dt = now.duration_since(last);
        last = now;
        if phase > 0 {
            cycle_max = cycle_max.max(dt);
        }
        plant.step(dt.as_secs_f64(), speed_ref);
        let pos = plant.laser_position_m() as f32;
        let t_write = Instant::now();
        plc.write_f32("trolley.position", pos).await;
        plc.beat().await;
        if report.fault == 0 {
            if history.len() == 12 {
                history.remove(0);
            }
            history.push(format!(
                "{:.1} | {:.1} | {} | {pos:.4} | {speed_ref:.4}",
                started.elapsed().as_secs_f64() * 1000.0,
                dt.as_secs_f64() * 1000.0,
                t_write.elapsed().as_micros()
            ));
        }
        plc.read_all().await;
        let at_f32 = |n: &str| plc.f32(n);
        let at_u16 = |n: &str| plc.u16(n);
        speed_ref = f64::from(at_f32("trolley.speed_ref"));
        if report.fault == 0 && at_u16("trolley.fault") != 0 {
            report.before_fault = std::mem::take(&mut history);
        }
        report.fault = report.fault.max(at_u16("trolley.fault"));
        match phase {
            0 if at_u16("controller.status") & 0b10 != 0
                && started.elapsed() > Duration::from_millis(300) =>
            {
                seq = at_u16("trolley.command_seq").wrapping_add(1);
                plc.command("trolley", 1, target as f32, seq).await;
                t_move = Some(Instant::now());
                phase = 1;
            }
            1 if at_u16("trolley.command_ack") == seq && at_u16("trolley.stage") == 6 => {
                t_arrived = Some(Instant::now());
                phase = 2;
            }
            1 if at_u16("trolley.fault") != 0
                || t_move.is_some_and(|t| t.elapsed() > Duration::from_secs(60)) =>
            {
                break;
            }
            2 if t_arrived.is_some_and(|t| t.elapsed().as_secs_f64() >= SETTLE_S) => break,
            _ => {}
        }
    }
    stop.store(true, Ordering::Relaxed);
    report.final_error_m = target - plant.true_position_m();
    report.residual_sway_deg = plant.residual_sway_rad().to_degrees();
    report.move_s = match (t_move, t_arrived) {
        (Some(m), Some(a)) => a.duration_since(m).as_secs_f64(),
        _ => f64::NAN,
    };
    report.plc_cycle_max_ms = cycle_max.as_secs_f64() * 1000.0;
    report
}
