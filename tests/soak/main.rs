//! The fault soak of issue 23 (docs/RELIABILITY.md, "Fault soak"): the release
//! daemon, crane-sim as the PLC and crane, moves about every 20 s on both axes,
//! 16 readers polling the whole map, while the test repeatedly
//! (a) kills the PLC's connection (a short kill the PLC reconnects through at
//!     once, and a long one that holds it down for 1.5 s),
//! (b) SIGSTOPs the daemon for 300 ms,
//! (c) fills the state directory's disk (a 1 MiB tmpfs, when it can be
//!     mounted; else the directory is made read-only with chmod),
//! (d) replays every frame of the fuzz corpus (`frame`, `request`) on side
//!     connections.
//! At the end it prints a report and asserts what issue 23 asks: every move
//! arrived or ended in a documented fault, no unexpected fault, the learned
//! state intact (the file parses, matches what the daemon has learned, and a
//! restarted daemon loads it), RSS growth ≤ 1 MB.
//!
//! ```sh
//! cargo build --release --workspace
//! SOAK_S=3600 cargo test --release --test soak -- --ignored --nocapture
//! ```
//! `SOAK_S` (default 3600) is the length of the move script, s. crane-sim
//! connects through a TCP proxy of the test's (so the test can kill the PLC's
//! connection); the proxy connects to the daemon from 127.0.0.2, the only
//! address in `server.writers`, so the readers and the fuzz frames (from
//! 127.0.0.1) can never write.
//!
//! Here: the constants and the run itself. Beside it, one concept a module:
//! the move script and config (`scenario`), the state directory and its disk
//! (`state_dir`), the daemon process (`daemon`), the PLC's link (`proxy`), the
//! readers (`readers`), the fuzz replay (`fuzz`), the injection schedule
//! (`inject`), crane-sim's report judged against it (`outcome`) and the
//! daemon's figures (`metrics`).

mod daemon;
mod fuzz;
mod inject;
mod metrics;
mod outcome;
mod proxy;
mod readers;
mod scenario;
mod state_dir;

use std::collections::BTreeMap;
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use crane_testkit::daemon::Map;
use serde_json::Value;

use daemon::{renice, rss_kb, Daemon};
use fuzz::{corpus_frames, fuzz, FuzzTally};
use inject::{schedule, Done, Inject};
use metrics::{faults_total, field_of, lateness_p99_bucket, metric, sum_of};
use outcome::{classify_faults, classify_moves, fault_events, unmatched_onsets, MoveTally};
use proxy::Proxy;
use readers::{learned, reader, Fields, Monitor};
use scenario::{config, scenario_toml};
use state_dir::{file_decisions, StateDir};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// The PLC's address (the proxy's upstream side): the only writer.
const PLC: [u8; 4] = [127, 0, 0, 2];
const LOCAL: [u8; 4] = [127, 0, 0, 1];
const READERS: usize = 16;
const READER_PERIOD: Duration = Duration::from_millis(50);
const AXES: [&str; 2] = ["bridge", "trolley"];
/// One move per axis per slot, targets cycling (m).
const SLOT_S: f64 = 20.0;
const TARGETS: [[f64; 3]; 2] = [[9.0, 6.0, 3.0], [8.0, 5.0, 2.0]];
/// After the trolley's move came to rest, before the next slot.
const SLOT_WAIT_S: f64 = 9.0;
/// One round of injections.
const ROUND_S: f64 = 60.0;
/// No injection this close to the end of the script: the last moves are
/// undisturbed and write the learned state on a writable disk.
const QUIET_END_S: f64 = 35.0;
/// RSS "start": after the first round (every connection open, every
/// injection done once) and once the console's move history is full (it keeps
/// the last `MOVES_KEPT` moves, each with its trace: ≈ 30 kB a move until then).
const WARM_S: f64 = 60.0;
const MOVES_KEPT: f64 = crane_planner::http::MOVES_KEPT as f64;
const STOP_FOR: Duration = Duration::from_millis(300);
const LONG_DOWN: Duration = Duration::from_millis(1500);
const TMPFS_SIZE: &str = "1m";
const RSS_GROWTH_MAX_KB: i64 = 1024;
/// A fault 1 (heartbeat lost) this long after a link/daemon injection is its effect.
const HEARTBEAT_EFFECT_S: f64 = 4.0;

#[test]
#[ignore = "the fault soak: SOAK_S seconds (default 3600) with the release build; see the file's header"]
fn fault_soak() {
    let soak_s: f64 = std::env::var("SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3600.0);
    let slots = (soak_s / SLOT_S).round().max(3.0) as usize;
    let script_s = slots as f64 * SLOT_S;
    let dir = tempfile::tempdir().unwrap();
    let state = StateDir::new(dir.path().join("state"));
    let scenario = dir.path().join("soak.toml");
    std::fs::write(&scenario, scenario_toml(slots, script_s * 1.5 + 120.0)).unwrap();
    let cfg_path = config(dir.path(), &scenario, &state.path);
    let cfg_text = std::fs::read_to_string(&cfg_path).unwrap();
    let cfg = crane_core::config::from_toml_str(&cfg_text).expect("the soak's config");
    let map = Map::from_binary(BIN, Some(&cfg_path));
    let fields = Arc::new(Fields::new(&map));
    let frames = corpus_frames();

    let mut d = Daemon::start(&cfg_path, true);
    let pid = d.pid();
    let daemon_niced = renice(pid, -5);
    let rss_spawn = rss_kb(pid);
    eprintln!(
        "soak: {slots} slots of ~{SLOT_S} s, daemon pid {pid} on {}, state dir {} ({}), {} fuzz frames",
        d.modbus,
        state.path.display(),
        state.how(),
        frames.len()
    );

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let monitor = Arc::new(Mutex::new(Monitor::default()));
    let fuzz_tally = Arc::new(FuzzTally::default());
    let mut done: Vec<Done> = Vec::new();
    let mut rss: Vec<(f64, i64)> = Vec::new();
    let mut sim_niced = false;

    let state_how = state.how();
    let (sim_out, tallies, metrics_warm, metrics_end, disk_failed, t0, sim_end_s) =
        rt.block_on(async {
            let proxy = Proxy::start(d.modbus).await;
            let readers: Vec<_> = (0..READERS)
                .map(|i| {
                    tokio::spawn(reader(
                        d.modbus,
                        fields.clone(),
                        (i == 0).then(|| monitor.clone()),
                        stop.clone(),
                    ))
                })
                .collect();
            let fuzzer = tokio::spawn(fuzz(d.modbus, frames, fuzz_tally.clone(), stop.clone()));

            // crane-sim, the PLC and the crane, through the proxy.
            let sim = Command::new(BIN.sim())
                .args(["run", "--quiet", "--json", "--connect"])
                .arg(proxy.addr.to_string())
                .arg("--config")
                .arg(&cfg_path)
                .arg("--scenario")
                .arg(&scenario)
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .expect("start crane-sim");
            sim_niced = renice(sim.id(), -10);
            let (tx, rx) = mpsc::channel::<Output>();
            std::thread::spawn(move || {
                let _ = tx.send(sim.wait_with_output().expect("crane-sim"));
            });

            // The script's clock: its first command.
            let started = Instant::now();
            let t0 = loop {
                if let Some(t) = monitor.lock().unwrap().t0 {
                    break t;
                }
                assert!(
                    started.elapsed() < Duration::from_secs(60),
                    "crane-sim never issued a command"
                );
                tokio::time::sleep(Duration::from_millis(5)).await;
            };
            let at = |s: f64| t0 + Duration::from_secs_f64(s.max(0.0));
            let since = |i: Instant| i.saturating_duration_since(t0).as_secs_f64();

            let mut sim_out = None;
            let mut metrics_warm = None;
            let mut fallback_warm = None;
            let mut next_rss = 0.0;
            let mut disk_failed = 0u32;
            let mut sim_end_s = 0.0;
            let mut plan = schedule(script_s).into_iter().peekable();
            let mut pending_gap: Vec<usize> = Vec::new();
            while sim_out.is_none() {
                let now_s = since(Instant::now());
                if now_s >= next_rss {
                    let kb = rss_kb(pid);
                    rss.push((now_s, kb));
                    next_rss += 10.0;
                    if now_s >= WARM_S {
                        let m = d.metrics();
                        let finished = sum_of(&m, "crane_moves_total");
                        if fallback_warm.is_none() {
                            fallback_warm = Some((kb, m.clone(), now_s, finished));
                        }
                        if metrics_warm.is_none() && finished >= MOVES_KEPT + 2.0 {
                            metrics_warm = Some((kb, m, now_s, finished));
                        }
                    }
                }
                // Kills: when did the PLC get through again?
                if let Some(up) = proxy.last_up() {
                    pending_gap.retain(|&i| {
                        let kill = done[i].t_s;
                        let up_s = since(up);
                        if up_s > kill {
                            done[i].gap_s = Some(up_s - kill);
                            false
                        } else {
                            true
                        }
                    });
                }
                if let Some(&(t, what)) = plan.peek() {
                    if Instant::now() >= at(t) {
                        plan.next();
                        let t_s = since(Instant::now());
                        let detail = match what {
                            Inject::KillShort => format!("{} reset", proxy.kill(Duration::ZERO)),
                            Inject::KillLong => format!("{} reset", proxy.kill(LONG_DOWN)),
                            Inject::Stop => {
                                d.signal(rustix::process::Signal::STOP);
                                std::thread::sleep(STOP_FOR);
                                d.signal(rustix::process::Signal::CONT);
                                format!("{} ms", STOP_FOR.as_millis())
                            }
                            Inject::DiskBreak => {
                                let fails = state.break_it();
                                disk_failed += u32::from(fails);
                                format!("a write fails: {fails}")
                            }
                            Inject::DiskRestore => {
                                state.restore();
                                String::new()
                            }
                        };
                        if matches!(what, Inject::KillShort | Inject::KillLong) {
                            pending_gap.push(done.len());
                        }
                        done.push(Done {
                            t_s,
                            what,
                            detail,
                            gap_s: None,
                        });
                        continue;
                    }
                }
                if let Ok(o) = rx.try_recv() {
                    sim_out = Some(o);
                    sim_end_s = since(Instant::now());
                }
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            state.restore();
            // The writer thread writes the last lesson.
            tokio::time::sleep(Duration::from_secs(2)).await;
            rss.push((since(Instant::now()), rss_kb(pid)));
            let metrics_end = (rss_kb(pid), d.metrics());
            stop.store(true, Ordering::Relaxed);
            let mut tallies = Vec::new();
            for r in readers {
                tallies.push(r.await.unwrap());
            }
            let _ = fuzzer.await;
            drop(proxy);
            let history_full = metrics_warm.is_some();
            (
                sim_out.unwrap(),
                tallies,
                (metrics_warm.or(fallback_warm), history_full),
                metrics_end,
                disk_failed,
                t0,
                sim_end_s,
            )
        });

    // ---- crane-sim's report
    let report: Value = serde_json::from_slice(&sim_out.stdout).unwrap_or_else(|e| {
        panic!(
            "crane-sim: no JSON report ({e})\n{}",
            String::from_utf8_lossy(&sim_out.stderr)
        )
    });
    // The script's clock (t0 = the first ack the monitor saw) against crane-sim's:
    // its first acknowledged command.
    let t_ack_sim = report["events"]
        .as_array()
        .into_iter()
        .flatten()
        .find(|e| {
            e["what"]
                .as_str()
                .is_some_and(|w| w.contains("acknowledged"))
        })
        .and_then(|e| e["t_s"].as_f64())
        .unwrap_or(0.0);
    for x in &mut done {
        x.t_s += t_ack_sim;
    }
    let faults = classify_faults(&fault_events(&report), &done);
    let moves = MoveTally::of(&classify_moves(&report, &faults, &done));

    // ---- the learned state, live and on disk
    let mon = monitor.lock().unwrap();
    let live_moves = mon.learned_moves;
    let live_delay = mon.learned_delay_s;
    let decreases = mon.decreases.clone();
    // Every onset reader 0 saw is one crane-sim saw, or the PLC gone after the script.
    let (onsets_after_end, onsets_unmatched) =
        unmatched_onsets(&mon.onsets, t0, t_ack_sim, sim_end_s, &faults);
    let onsets_seen = mon.onsets.len();
    drop(mon);
    let (file_moves, restores) = file_decisions(&state.path, &cfg.axes);

    // ---- stop the daemon; its own lateness figures
    let status = d.terminate();
    let log = d.log();
    let stopped = log
        .iter()
        .rev()
        .find(|l| l.contains("stopped") && l.contains("late_p99_us"));
    let late = |k: &str| stopped.and_then(|l| field_of(l, k));
    let (warn_kinds, errors) = daemon::log_summary(&log);
    drop(d);

    // ---- a restarted daemon loads what the first one learned
    let mut d2 = Daemon::start(&cfg_path, false);
    std::thread::sleep(Duration::from_millis(500));
    let (moves2, delay2) = rt.block_on(learned(d2.modbus, &fields));
    d2.terminate();
    drop(d2);
    drop(state);

    // ---- the report
    let ((rss_warm, m_warm, warm_s, warm_moves), history_full) = match metrics_warm {
        (Some(w), full) => (w, full),
        (None, _) => ((-1, String::new(), 0.0, 0.0), false),
    };
    let (rss_end, m_end) = metrics_end;
    let unexpected_faults: Vec<_> = faults.iter().filter(|f| !f.3).collect();
    let mut inj: BTreeMap<String, usize> = BTreeMap::new();
    for x in &done {
        *inj.entry(format!("{:?}", x.what)).or_default() += 1;
    }
    let gaps: Vec<f64> = done
        .iter()
        .filter(|x| x.what == Inject::KillShort)
        .filter_map(|x| x.gap_s)
        .collect();
    let long_gaps: Vec<f64> = done
        .iter()
        .filter(|x| x.what == Inject::KillLong)
        .filter_map(|x| x.gap_s)
        .collect();
    let range = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(0.0, f64::max);
        format!("{:.0}–{:.0} ms", lo * 1e3, hi * 1e3)
    };
    let reads: u64 = tallies.iter().map(|t| t.reads).sum();
    let read_errors: u64 = tallies.iter().map(|t| t.errors).sum();
    let reconnects: u64 = tallies.iter().map(|t| t.connects).sum();
    let duration = report["duration_s"].as_f64().unwrap_or(0.0);

    println!("\n==== fault soak report (SOAK_S={soak_s}) ====");
    println!(
        "script: {slots} slots, ran {:.0} s (crane-sim), crane-sim exit {:?}, passed {}, late PLC cycles {}, longest {:.0} ms",
        duration,
        sim_out.status.code(),
        report["passed"],
        report["late_cycles"],
        report["longest_cycle_s"].as_f64().unwrap_or(0.0) * 1e3
    );
    println!(
        "priorities: daemon nice -5 {}, crane-sim nice -10 {}",
        if daemon_niced { "set" } else { "NOT set" },
        if sim_niced { "set" } else { "NOT set" }
    );
    println!("crane-sim failures: {}", report["failures"]);
    println!("injections: {inj:?}");
    for x in &done {
        println!(
            "  {:7.1} s {:11} {}{}",
            x.t_s,
            format!("{:?}", x.what),
            x.detail,
            x.gap_s
                .map(|g| format!(", PLC relayed again after {:.0} ms", g * 1e3))
                .unwrap_or_default()
        );
    }
    println!(
        "  short kills: PLC back after {}; long kills (held {} ms): back after {}",
        range(&gaps),
        LONG_DOWN.as_millis(),
        range(&long_gaps)
    );
    println!(
        "  state dir: {state_how}; a write failed after {disk_failed} of {} breaks",
        inj.get("DiskBreak").copied().unwrap_or(0)
    );
    println!(
        "  fuzz: {} passes, {} frames sent on side connections, {} answered, {} closed by the daemon",
        fuzz_tally.passes.load(Ordering::Relaxed),
        fuzz_tally.frames.load(Ordering::Relaxed),
        fuzz_tally.answered.load(Ordering::Relaxed),
        fuzz_tally.closed_by_daemon.load(Ordering::Relaxed)
    );
    println!(
        "readers: {READERS} × every {} ms: {reads} reads, {read_errors} failed (timeouts during SIGSTOP), {reconnects} connects",
        READER_PERIOD.as_millis()
    );
    println!(
        "moves: {} commanded, {} arrived (max error {:.1} mm), outcomes {:?}",
        moves.commanded, moves.arrived, moves.max_error_mm, moves.by_outcome
    );
    println!(
        "faults (crane-sim): {} onsets, {} expected, {} unexpected; reader 0 saw {onsets_seen} \
         ({onsets_after_end} after the script: the PLC gone; not seen by crane-sim: {onsets_unmatched:?}); \
         daemon crane_faults_total {:?}",
        faults.len(),
        faults.len() - unexpected_faults.len(),
        unexpected_faults.len(),
        faults_total(&m_end)
    );
    for f in &faults {
        println!(
            "  {:7.1} s {:7} fault {:2} {} — {}",
            f.0,
            AXES[f.1],
            f.2,
            if f.3 { "expected  " } else { "UNEXPECTED" },
            f.4
        );
    }
    for m in &moves.unexpected {
        println!("  UNEXPECTED move {m}");
    }
    println!(
        "learned state: live moves {live_moves:?} delay {live_delay:?}; file moves {file_moves:?}, decide {restores:?}; \
         restarted daemon moves {moves2:?} delay {delay2:?}; decreases while running {decreases:?}"
    );
    println!(
        "RSS: {rss_spawn} kB at spawn, {rss_warm} kB at {warm_s:.0} s (start: {warm_moves} moves finished, \
         console history {}), {rss_end} kB at the end: growth {} kB",
        if history_full { "full" } else { "NOT yet full: the growth includes its filling" },
        rss_end - rss_warm
    );
    println!(
        "  samples (s, kB): {:?}",
        rss.iter()
            .step_by((rss.len() / 12).max(1))
            .map(|(t, k)| (t.round() as i64, *k))
            .collect::<Vec<_>>()
    );
    println!(
        "cycle lateness (the daemon's stopped line): p50 {:?} µs, p99 {:?} µs, max {:?} µs; cycles {:?}, overruns {:?}; /metrics p99 bucket le={:?} (warm: {:?})",
        late("late_p50_us"),
        late("late_p99_us"),
        late("late_max_us"),
        late("cycles"),
        late("overruns"),
        lateness_p99_bucket(&m_end).map(|b| b.0),
        lateness_p99_bucket(&m_warm).map(|b| b.0),
    );
    println!(
        "modbus: frames rejected {:?}, exceptions {:?}",
        metric(&m_end, "crane_modbus_frames_rejected_total"),
        metric(&m_end, "crane_modbus_exceptions_total"),
    );
    println!("daemon exit: {status:?}; warnings/errors by message: {warn_kinds:#?}");
    println!("==== end of report ====\n");

    // ---- Done when (issue 23)
    assert!(
        report["started"].as_bool() == Some(true),
        "crane-sim never started"
    );
    assert!(
        moves.commanded >= slots,
        "fewer moves than slots: {}",
        moves.commanded
    );
    assert!(
        moves.unexpected.is_empty(),
        "moves neither arrived nor ended in an expected fault: {:#?}",
        moves.unexpected
    );
    assert!(
        unexpected_faults.is_empty(),
        "unexpected faults: {unexpected_faults:#?}"
    );
    assert!(
        onsets_unmatched.is_empty(),
        "faults only reader 0 saw: {onsets_unmatched:?}"
    );
    assert!(errors.is_empty(), "errors in the daemon's log: {errors:#?}");
    assert!(decreases.is_empty(), "learned state lost: {decreases:?}");
    for (i, a) in AXES.iter().enumerate() {
        assert!(live_moves[i] > 0, "{a}: nothing learned in the soak");
        assert_eq!(
            file_moves[i],
            Some(live_moves[i]),
            "{a}: the file does not hold what the daemon learned"
        );
        assert!(restores[i].starts_with("restore"), "{a}: {}", restores[i]);
        assert_eq!(
            moves2[i], live_moves[i],
            "{a}: the restarted daemon lost moves"
        );
        // `learned_delay_s` is the delay in use, derived from the state: a
        // restarted daemon shows it to a few µs (7.5 µs in the 20 min check).
        assert!(
            (delay2[i] - live_delay[i]).abs() <= 1e-4,
            "{a}: the restarted daemon's delay {} against {}",
            delay2[i],
            live_delay[i]
        );
    }
    assert!(status.success(), "daemon exit {status:?}");
    assert!(
        rss_end - rss_warm <= RSS_GROWTH_MAX_KB,
        "RSS grew {} kB",
        rss_end - rss_warm
    );
}
