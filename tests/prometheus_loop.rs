//! A real Prometheus in the loop: the real daemon (named `[http] crane`), the
//! real crane-sim moving its trolley over Modbus/TCP, and Debian's
//! `prometheus` (2.x) scraping the console every second with the shipped
//! rules (deploy/prometheus/crane-planner.rules.yml). Asked over Prometheus's
//! HTTP API:
//!
//! 1. the rules loaded, every alert with its `for`, severity, summary,
//!    description and runbook (as Prometheus parsed them);
//! 2. `crane_moves_total` rose by the moves crane-sim ran, with the `crane` label;
//! 3. `CranePlcHeartbeatLost` is silent while crane-sim's PLC beats, pending
//!    once crane-sim has stopped (its heartbeat with it) and firing within its
//!    `for` + the daemon's heartbeat timeout + one scrape + one evaluation
//!    (+ slack for a loaded machine), not before its `for`;
//! 4. it resolves when a PLC beats again (crane-sim reconnects and resets);
//! 5. every query of the Grafana dashboards (deploy/grafana/) parses and runs
//!    on this Prometheus, `$crane` set to the daemon, and most return data.
//!
//! ~35 s. Needs `prometheus` (.ci/run installs it): fails when `CI` is set
//! and skips (with a note) otherwise.

use std::io::Read;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crane_testkit::console::{commissioned_config, get_http_1_0, Daemon};
use serde_json::Value;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

const CRANE: &str = "loop crane 1";
/// The shipped rule's `for` (checked against what Prometheus loaded).
const HEARTBEAT_FOR: Duration = Duration::from_secs(10);
/// control.heartbeat_timeout_ms of the embedded default.
const HEARTBEAT_TIMEOUT: Duration = Duration::from_millis(500);
/// Scrape and evaluation interval of the test's Prometheus.
const INTERVAL: Duration = Duration::from_secs(1);
/// What a loaded 2-core machine may add (process start-up, a late scrape).
const SLACK: Duration = Duration::from_secs(3);

fn prometheus() -> Option<PathBuf> {
    crane_testkit::tool::prometheus_package("PROMETHEUS", "prometheus")
}

/// A free loopback port (bound, read, released).
fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// The child is killed (and reaped) on drop, also when an assertion fails.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn encode(q: &str) -> String {
    q.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                (b as char).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// A Prometheus API answer's `data`.
fn api(prom: SocketAddr, path: &str) -> Value {
    let (status, body) = get_http_1_0(prom, path).unwrap_or_else(|e| panic!("GET {path}: {e}"));
    assert_eq!(status, 200, "GET {path}: {body}");
    let v: Value = serde_json::from_str(&body).unwrap_or_else(|e| panic!("{path}: {e}: {body}"));
    assert_eq!(v["status"], "success", "{body}");
    v["data"].clone()
}

/// The single value of an instant query, if it has one series.
fn query_value(prom: SocketAddr, q: &str) -> Option<f64> {
    let data = api(prom, &format!("/api/v1/query?query={}", encode(q)));
    let r = data["result"].as_array()?;
    if r.len() != 1 {
        return None;
    }
    r[0]["value"][1].as_str()?.parse().ok()
}

/// The state of `alertname` (`pending`, `firing`), `None` when inactive.
fn alert_state(prom: SocketAddr, alertname: &str) -> Option<(String, Value)> {
    let data = api(prom, "/api/v1/alerts");
    data["alerts"]
        .as_array()?
        .iter()
        .find(|a| a["labels"]["alertname"] == alertname)
        .map(|a| (a["state"].as_str().unwrap_or("").to_string(), a.clone()))
}

fn wait_for<T>(what: &str, within: Duration, mut f: impl FnMut() -> Option<T>) -> (T, Duration) {
    let t0 = Instant::now();
    loop {
        if let Some(v) = f() {
            return (v, t0.elapsed());
        }
        assert!(t0.elapsed() < within, "{what}: not within {within:?}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// `crane-sim run --connect` on `scenario` (TOML), written to `path` first;
/// killed on drop.
fn crane_sim(modbus: SocketAddr, config: &Path, path: &Path, scenario: &str) -> Reaped {
    std::fs::write(path, scenario).unwrap();
    let child = Command::new(BIN.sim())
        .args(["run", "--quiet", "--json", "--connect"])
        .arg(modbus.to_string())
        .arg("--config")
        .arg(config)
        .arg("--scenario")
        .arg(path)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("crane-sim");
    Reaped(child)
}

/// A crane-sim scenario of the trolley at rope 4 m, from `initial_m`: its
/// header, then `steps` (`[[steps]]` tables).
fn trolley_scenario(
    name: &str,
    description: &str,
    seed: u64,
    initial_m: f64,
    steps: &str,
) -> String {
    format!(
        "name = \"{name}\"\ndescription = \"{description}\"\nseed = {seed}\nrope_length_m = 4.0\n\n\
         [axes.trolley]\ninitial_position_m = {initial_m:?}\n{steps}"
    )
}

/// Two trolley moves, then the PLC stops.
fn moves_scenario() -> String {
    trolley_scenario(
        "prometheus_loop_moves",
        "Two trolley moves for tests/prometheus_loop.rs, then the PLC stops.",
        25,
        1.0,
        r#"
[[steps]]
kind = "move"
axis = "trolley"
target_m = 2.0

[[steps]]
kind = "move"
axis = "trolley"
target_m = 1.5
"#,
    )
}

/// The PLC back: both faults reset, heartbeat for 8 s.
fn back_scenario() -> String {
    trolley_scenario(
        "prometheus_loop_back",
        "The PLC back for tests/prometheus_loop.rs: both faults reset, heartbeat for 8 s.",
        26,
        1.5,
        r#"
[[steps]]
kind = "reset"
axis = "trolley"

[[steps]]
kind = "reset"
axis = "bridge"

[[steps]]
kind = "wait"
wait_s = 8.0
"#,
    )
}

#[test]
fn prometheus_counts_the_moves_and_alerts_on_the_lost_heartbeat() {
    let Some(exe) = prometheus() else { return };
    let t_test = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let config = commissioned_config(BIN, dir.path(), "short_move");
    let toml = std::fs::read_to_string(&config).unwrap();
    let named = if toml.contains("\n[http]\n") {
        toml.replacen("\n[http]\n", &format!("\n[http]\ncrane = \"{CRANE}\"\n"), 1)
    } else {
        format!("{toml}\n[http]\ncrane = \"{CRANE}\"\n")
    };
    std::fs::write(&config, named).unwrap();
    let d = Daemon::start(BIN, Some(&config));

    let rules =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/prometheus/crane-planner.rules.yml");
    let prom_addr: SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let prom_yml = dir.path().join("prometheus.yml");
    std::fs::write(
        &prom_yml,
        format!(
            "global:\n  scrape_interval: {s}s\n  evaluation_interval: {s}s\nrule_files:\n  - {rules}\n\
             scrape_configs:\n  - job_name: crane-planner\n    static_configs:\n      - targets: [\"{http}\"]\n",
            s = INTERVAL.as_secs(),
            rules = rules.display(),
            http = d.http,
        ),
    )
    .unwrap();
    let prom_log = dir.path().join("prometheus.log");
    let _prom = Reaped(
        Command::new(&exe)
            .arg(format!("--config.file={}", prom_yml.display()))
            .arg(format!(
                "--storage.tsdb.path={}",
                dir.path().join("data").display()
            ))
            .arg(format!("--web.listen-address={prom_addr}"))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&prom_log).unwrap())
            .spawn()
            .expect("start prometheus"),
    );
    let log = || std::fs::read_to_string(&prom_log).unwrap_or_default();
    wait_for("prometheus ready", Duration::from_secs(20), || {
        get_http_1_0(prom_addr, "/-/ready")
            .ok()
            .filter(|(s, _)| *s == 200)
            .map(|_| ())
    });

    // 1. The rules as Prometheus loaded them.
    let groups = api(prom_addr, "/api/v1/rules");
    let loaded: Vec<&Value> = groups["groups"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|g| g["rules"].as_array().unwrap().iter())
        .collect();
    let alerts: Vec<&&Value> = loaded.iter().filter(|r| r["type"] == "alerting").collect();
    assert!(
        alerts.len() >= 12,
        "alerting rules loaded: {}\n{}",
        alerts.len(),
        log()
    );
    assert!(
        loaded.iter().any(|r| r["type"] == "recording"),
        "no recording rules"
    );
    for a in &alerts {
        let name = a["name"].as_str().unwrap();
        assert!(a["duration"].as_f64().unwrap() > 0.0, "{name}: no `for`");
        assert!(
            ["critical", "warning", "info"]
                .iter()
                .any(|s| a["labels"]["severity"]
                    .as_str()
                    .is_some_and(|v| v.contains(s))),
            "{name}: severity {}",
            a["labels"]["severity"]
        );
        for key in ["summary", "description", "runbook_url"] {
            assert!(
                a["annotations"][key]
                    .as_str()
                    .is_some_and(|v| !v.is_empty()),
                "{name}: no {key}"
            );
        }
        assert!(a["health"] != "err", "{name}: {a}");
    }
    let heartbeat_rule = alerts
        .iter()
        .find(|a| a["name"] == "CranePlcHeartbeatLost")
        .expect("CranePlcHeartbeatLost loaded");
    assert_eq!(
        heartbeat_rule["duration"].as_f64(),
        Some(HEARTBEAT_FOR.as_secs_f64())
    );

    // 2. Moves counted. The scrape works and every series carries the crane.
    let moves_q = format!("sum(crane_moves_total{{job=\"crane-planner\",crane=\"{CRANE}\"}})");
    let (before, _) = wait_for("first scrape", Duration::from_secs(15), || {
        query_value(prom_addr, &moves_q)
    });
    assert_eq!(
        query_value(prom_addr, "up{job=\"crane-planner\"}"),
        Some(1.0),
        "{}",
        log()
    );
    let mut sim = crane_sim(
        d.modbus,
        &config,
        &dir.path().join("moves.toml"),
        &moves_scenario(),
    );
    // While crane-sim's PLC beats, the heartbeat alert is (or becomes) inactive.
    wait_for(
        "heartbeat alert inactive while the PLC beats",
        Duration::from_secs(10),
        || {
            alert_state(prom_addr, "CranePlcHeartbeatLost")
                .is_none()
                .then_some(())
        },
    );
    let status = sim.0.wait().unwrap();
    let t_stop = Instant::now();
    let mut err = String::new();
    if let Some(mut e) = sim.0.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    // 1 = accuracy expectations missed (a loaded machine): not this test's subject.
    assert!(
        matches!(status.code(), Some(0 | 1)),
        "crane-sim: {status}\n{err}"
    );
    let (after, waited) = wait_for("two moves counted", Duration::from_secs(5), || {
        query_value(prom_addr, &moves_q).filter(|&v| v >= before + 2.0)
    });
    assert_eq!(
        after,
        before + 2.0,
        "crane_moves_total rose by the 2 moves run"
    );
    eprintln!(
        "crane_moves_total {before} -> {after} ({:.1} s after crane-sim ended, {:.1} s into the test)",
        waited.as_secs_f64(),
        t_test.elapsed().as_secs_f64()
    );

    // 3. The PLC is gone: pending, then firing within its `for` + the rest.
    wait_for("heartbeat alert pending", Duration::from_secs(8), || {
        alert_state(prom_addr, "CranePlcHeartbeatLost").map(|_| ())
    });
    let pending_after = t_stop.elapsed();
    let bound = HEARTBEAT_FOR + HEARTBEAT_TIMEOUT + 2 * INTERVAL + SLACK;
    let (alert, _) = wait_for(
        "heartbeat alert firing",
        bound.saturating_sub(pending_after),
        || {
            alert_state(prom_addr, "CranePlcHeartbeatLost")
                .filter(|(state, _)| state == "firing")
                .map(|(_, a)| a)
        },
    );
    let firing_after = t_stop.elapsed();
    assert!(
        firing_after >= HEARTBEAT_FOR,
        "fired {firing_after:?} after the PLC stopped, before its `for` ({HEARTBEAT_FOR:?})"
    );
    assert_eq!(alert["labels"]["crane"], CRANE, "{alert}");
    assert_eq!(alert["labels"]["severity"], "critical", "{alert}");
    eprintln!(
        "CranePlcHeartbeatLost: pending {:.1} s, firing {:.1} s after crane-sim ended (for {} s, bound {:.1} s)",
        pending_after.as_secs_f64(),
        firing_after.as_secs_f64(),
        HEARTBEAT_FOR.as_secs(),
        bound.as_secs_f64()
    );

    // 4. A PLC again: resolved within a scrape and an evaluation (+ slack).
    let mut back = crane_sim(
        d.modbus,
        &config,
        &dir.path().join("back.toml"),
        &back_scenario(),
    );
    let ((), resolved_after) = wait_for("heartbeat alert resolved", Duration::from_secs(6), || {
        alert_state(prom_addr, "CranePlcHeartbeatLost")
            .is_none()
            .then_some(())
    });
    assert_eq!(
        query_value(prom_addr, &format!("crane_plc_alive{{crane=\"{CRANE}\"}}")),
        Some(1.0)
    );
    eprintln!(
        "CranePlcHeartbeatLost resolved {:.1} s after crane-sim reconnected; test {:.1} s",
        resolved_after.as_secs_f64(),
        t_test.elapsed().as_secs_f64()
    );

    // 5. The dashboards' queries, as Grafana would send them for this crane.
    let (mut queries, mut empty) = (0, Vec::new());
    for file in ["crane-fleet.json", "crane.json"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("deploy/grafana")
            .join(file);
        let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let mut stack: Vec<&Value> = v["panels"].as_array().unwrap().iter().collect();
        while let Some(p) = stack.pop() {
            stack.extend(p["panels"].as_array().into_iter().flatten());
            for t in p["targets"].as_array().into_iter().flatten() {
                let expr = t["expr"]
                    .as_str()
                    .unwrap()
                    .replace("$__rate_interval", "1m")
                    .replace("$crane", &d.http.to_string());
                let data = api(prom_addr, &format!("/api/v1/query?query={}", encode(&expr)));
                queries += 1;
                if data["result"].as_array().is_none_or(|r| r.is_empty()) {
                    empty.push(format!("{file}: {:?}: {expr}", p["title"]));
                }
            }
        }
    }
    eprintln!(
        "dashboard queries: {queries} run, {} without data: {empty:?}",
        empty.len()
    );
    assert!(queries >= 30, "{queries} dashboard queries");
    // Empty only where this run had nothing to count: no Modbus exception was
    // answered (the family has no series before its first).
    assert!(
        empty
            .iter()
            .all(|e| e.contains("crane_modbus_exceptions_total")),
        "dashboard queries without data: {empty:#?}"
    );
    let _ = back.0.kill();
    let _ = back.0.wait();
}
