//! The console end to end over loopback: the real daemon (commissioned for the
//! simulated crane), the paper's 8 m trolley move driven by the real
//! `crane-sim` over Modbus/TCP in real time (~20 s), then `/metrics` parsed
//! with a Prometheus text-format parser, `/api/moves` and the move's CSV.

use std::process::Command;
use std::time::{Duration, Instant};

use crane_testkit::console::{commissioned_config, request, Daemon};
use crane_testkit::sim::{axis, run_connected};
use prometheus_parse::{Scrape, Value};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

fn scrape(d: &Daemon) -> Scrape {
    let (status, text) = d.get("/metrics");
    assert_eq!(status, 200, "{text}");
    Scrape::parse(text.lines().map(|l| Ok(l.to_string())))
        .unwrap_or_else(|e| panic!("metrics do not parse: {e}\n{text}"))
}

/// The value of `metric` with `axis` (if given), counter or gauge.
fn value(s: &Scrape, metric: &str, axis: Option<&str>) -> Option<f64> {
    s.samples
        .iter()
        .find(|x| x.metric == metric && axis.is_none_or(|a| x.labels.get("axis") == Some(a)))
        .and_then(|x| match x.value {
            Value::Counter(v) | Value::Gauge(v) | Value::Untyped(v) => Some(v),
            _ => None,
        })
}

#[test]
fn an_8m_move_shows_in_metrics_moves_and_its_trace() {
    let dir = tempfile::tempdir().unwrap();
    let config = commissioned_config(BIN, dir.path(), "paper_8m");
    let d = Daemon::start(BIN, Some(&config));

    // The per-axis families appear with the first snapshot the control cycle
    // publishes (one cycle after start-up); wait for it, at most 2 s.
    let deadline = Instant::now() + Duration::from_secs(2);
    let mut before = scrape(&d);
    while value(&before, "crane_moves_total", Some("trolley")).is_none()
        && Instant::now() < deadline
    {
        std::thread::sleep(Duration::from_millis(20));
        before = scrape(&d);
    }
    assert_eq!(
        value(&before, "crane_moves_total", Some("trolley")),
        Some(0.0)
    );
    assert_eq!(
        value(&before, "crane_last_move_error_meters", Some("trolley")),
        None
    );

    let (code, report, text) = run_connected(BIN, d.modbus, &config, "paper_8m");
    // 1 = the scenario's accuracy expectations were not met (possible on a
    // loaded machine); the console must report the move all the same.
    assert!(
        code == 0 || code == 1,
        "the 8 m move did not run:\n{text}\n--- daemon\n{}",
        d.log()
    );
    if code == 1 {
        eprintln!("note: the scenario's expectations were not met:\n{text}");
    }
    let t = axis(&report, "trolley");
    assert_eq!(t["final_fault"], 0, "{text}");
    let target_m = t["target_m"].as_f64().unwrap();
    let sim_error_m = target_m - t["final_position_m"].as_f64().unwrap();

    // The record is finished 1.5 s after the motion ended; crane-sim waits
    // for the plant to settle first, so it is there by now (poll a little).
    let mut s = scrape(&d);
    for _ in 0..50 {
        if value(&s, "crane_moves_total", Some("trolley")) == Some(1.0) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
        s = scrape(&d);
    }
    assert_eq!(value(&s, "crane_moves_total", Some("trolley")), Some(1.0));
    assert_eq!(value(&s, "crane_moves_total", Some("bridge")), Some(0.0));
    let error_m = value(&s, "crane_last_move_error_meters", Some("trolley")).unwrap();
    assert!(
        (error_m - sim_error_m).abs() <= 0.002,
        "console error {:.2} mm vs simulated crane {:.2} mm",
        error_m * 1e3,
        sim_error_m * 1e3
    );
    eprintln!(
        "console error {:+.3} mm, simulated crane {:+.3} mm (|Δ| {:.3} mm)",
        error_m * 1e3,
        sim_error_m * 1e3,
        (error_m - sim_error_m).abs() * 1e3
    );
    let duration_s = value(&s, "crane_last_move_duration_seconds", Some("trolley")).unwrap();
    assert!((10.0..30.0).contains(&duration_s), "{duration_s}");
    assert!(value(&s, "crane_last_move_residual_sway_degrees", Some("trolley")).is_some());
    // Counters that must have moved: the PLC's FC16 writes and FC3 reads.
    let fc = |f: &str| {
        s.samples
            .iter()
            .find(|x| {
                x.metric == "crane_modbus_requests_total" && x.labels.get("function") == Some(f)
            })
            .map(|x| match x.value {
                Value::Counter(v) => v,
                _ => 0.0,
            })
            .unwrap_or(0.0)
    };
    assert!(
        fc("16") > 1000.0 && fc("3") > 1000.0,
        "FC16 {} FC3 {}",
        fc("16"),
        fc("3")
    );
    assert!(value(&s, "crane_cycles_total", None).unwrap() > 1000.0);
    let lateness = s
        .samples
        .iter()
        .find(|x| x.metric == "crane_cycle_lateness_seconds")
        .expect("lateness histogram");
    match &lateness.value {
        Value::Histogram(b) => assert!(b
            .iter()
            .any(|c| c.less_than.is_infinite() && c.count > 1000.0)),
        v => panic!("lateness is not a histogram: {v:?}"),
    }

    let (status, body) = d.get("/api/moves");
    assert_eq!(status, 200);
    let moves: serde_json::Value = serde_json::from_str(&body).unwrap();
    let m = &moves[0];
    assert_eq!(m["axis"], "trolley", "{body}");
    assert_eq!(m["result"], "arrived", "{body}");
    assert_eq!(m["to_m"].as_f64(), Some(target_m));
    assert!((m["from_m"].as_f64().unwrap() - 1.0).abs() < 0.01, "{body}");
    assert!((m["error_m"].as_f64().unwrap() - error_m).abs() < 1e-9);
    let (status, csv) = d.get(m["csv"].as_str().unwrap());
    assert_eq!(status, 200);
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let cycle_s = 0.010;
    let move_cycles = (m["duration_s"].as_f64().unwrap() / cycle_s).floor() as usize;
    assert!(
        rows.len() >= move_cycles,
        "{} rows for {move_cycles} cycles of motion",
        rows.len()
    );
    assert!(rows.iter().all(|r| r.len() == 5));
    eprintln!(
        "CSV: {} rows for {move_cycles} cycles of motion",
        rows.len()
    );
    let peak = rows.iter().map(|r| r[2]).fold(0.0, f64::max);
    assert!(peak > 0.9, "speed_ref peak {peak}");

    // Read-only on the real server too.
    for method in ["POST", "PUT", "DELETE"] {
        for path in ["/", "/metrics", "/api/status", "/api/moves"] {
            assert_eq!(request(d.http, method, path).0, 405, "{method} {path}");
        }
    }
    assert_eq!(d.get("/no/such/page").0, 404);
}

/// A console port that cannot be bound: logged, and the daemon runs without it.
#[test]
fn a_console_port_in_use_does_not_stop_the_crane_control() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap();
    let (mut child, rx) = crane_testkit::log::spawn(Command::new(BIN).args([
        "run",
        "--listen",
        "127.0.0.1:0",
        "--http",
        &port.to_string(),
    ]));
    let (mut disabled, mut ready) = (false, false);
    let t0 = Instant::now();
    let mut seen = Vec::new();
    while !(disabled && ready) && t0.elapsed() < Duration::from_secs(20) {
        if let Ok(line) = rx.recv_timeout(Duration::from_millis(200)) {
            disabled |= line.contains("ERROR") && line.contains("console disabled: cannot bind");
            ready |= line.contains("first control cycle done: ready");
            seen.push(line);
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    let alive = child.try_wait().unwrap().is_none();
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    let log = seen.join("\n");
    assert!(disabled, "no error logged for the taken port:\n{log}");
    assert!(ready && alive, "the daemon did not keep running:\n{log}");
    assert!(status.success(), "exit {status:?} after SIGTERM:\n{log}");
    drop(taken);
}
