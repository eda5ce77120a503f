//! The shipped Grafana dashboards (deploy/grafana/*.json) import and query
//! only what exists: valid JSON with a schema version, a `$crane` variable over
//! the daemon's `instance` label, every panel with a query, and every metric a
//! panel's PromQL names is one the real daemon exports on `/metrics` (scraped
//! here after a move and a Modbus exception, so every family has a series), a
//! recording rule of deploy/prometheus/, or one Prometheus makes itself
//! (`up`, `scrape_duration_seconds`, `ALERTS`).

use std::collections::BTreeSet;
use std::path::Path;

use std::time::{Duration, Instant};

use crane_core::contract::Stage;
use crane_testkit::console::Daemon;
use crane_testkit::daemon;
use crane_testkit::rig::{Rig, TROLLEY};
use serde_json::Value;
use tokio_modbus::prelude::Reader;

/// This build's daemon.
const BIN: crane_testkit::Bin = crane_testkit::bin!();

const DASHBOARDS: [&str; 2] = ["crane-fleet.json", "crane.json"];

/// What Prometheus adds to every scrape, and its alert series.
const PROMETHEUS_OWN: [&str; 3] = ["up", "scrape_duration_seconds", "ALERTS"];

/// PromQL's grouping and matching keywords: a label list follows them.
const GROUPING: [&str; 6] = [
    "by",
    "without",
    "on",
    "ignoring",
    "group_left",
    "group_right",
];

/// PromQL's other keywords (never a metric name).
const KEYWORDS: [&str; 7] = ["bool", "and", "or", "unless", "offset", "inf", "nan"];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every series name the daemon's exposition declares: from `# TYPE` lines
/// (so families without samples yet, `crane_last_move_*` before a first move,
/// count), with the sample suffixes of their type.
fn exported(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let mut w = line.split_whitespace();
        if w.next() != Some("#") || w.next() != Some("TYPE") {
            continue;
        }
        let (Some(name), Some(kind)) = (w.next(), w.next()) else {
            continue;
        };
        match kind {
            "counter" => {
                out.insert(format!("{}_total", name.trim_end_matches("_total")));
            }
            "histogram" => {
                for s in ["_bucket", "_sum", "_count"] {
                    out.insert(format!("{name}{s}"));
                }
            }
            _ => {
                out.insert(name.to_string());
            }
        }
    }
    out
}

/// The `record:` names of the shipped rules.
fn recorded() -> BTreeSet<String> {
    let rules =
        std::fs::read_to_string(root().join("deploy/prometheus/crane-planner.rules.yml")).unwrap();
    rules
        .lines()
        .filter_map(|l| l.trim().strip_prefix("- record: "))
        .map(|n| n.trim().to_string())
        .collect()
}

/// The metric names a PromQL expression selects: identifiers outside strings,
/// label matchers, ranges and `by (…)`-style label lists that are neither a
/// function call nor a keyword nor a number.
fn metric_names(expr: &str) -> Vec<String> {
    let chars: Vec<char> = expr.chars().collect();
    let mut names = Vec::new();
    let mut i = 0;
    let mut label_list = false;
    while i < chars.len() {
        let c = chars[i];
        match c {
            '"' | '\'' | '`' => {
                i += 1;
                while i < chars.len() && chars[i] != c {
                    if chars[i] == '\\' {
                        i += 1;
                    }
                    i += 1;
                }
                i += 1;
            }
            '{' | '[' => {
                let close = if c == '{' { '}' } else { ']' };
                while i < chars.len() && chars[i] != close {
                    if chars[i] == '"' {
                        i += 1;
                        while i < chars.len() && chars[i] != '"' {
                            i += 1;
                        }
                    }
                    i += 1;
                }
                i += 1;
            }
            '(' if label_list => {
                while i < chars.len() && chars[i] != ')' {
                    i += 1;
                }
                label_list = false;
                i += 1;
            }
            c if c.is_ascii_alphabetic() || c == '_' || c == ':' || c == '$' => {
                let start = i;
                while i < chars.len()
                    && (chars[i].is_ascii_alphanumeric() || matches!(chars[i], '_' | ':' | '$'))
                {
                    i += 1;
                }
                let word: String = chars[start..i].iter().collect();
                let mut j = i;
                while j < chars.len() && chars[j] == ' ' {
                    j += 1;
                }
                // A call, or an aggregation with its grouping first (`sum by (a) (…)`).
                let rest: String = chars[j..].iter().collect();
                let call = rest.starts_with('(')
                    || ["by", "without"].iter().any(|k| {
                        rest.strip_prefix(k)
                            .is_some_and(|r| r.trim_start().starts_with('('))
                    });
                let lower = word.to_lowercase();
                if GROUPING.contains(&lower.as_str()) {
                    label_list = call;
                } else if !call && !KEYWORDS.contains(&lower.as_str()) && !word.starts_with('$') {
                    names.push(word);
                }
            }
            c if c.is_ascii_digit() || c == '.' => {
                // A number (1e-3, 0x10): skip it with its exponent.
                while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '.') {
                    i += 1;
                }
            }
            _ => i += 1,
        }
    }
    names
}

#[test]
fn the_expression_scanner_finds_metrics_only() {
    assert_eq!(
        metric_names(
            "sum by (code) (increase(crane_faults_total{instance=~\"$crane\",x=\"a{b}\"}[1h])) > 0"
        ),
        ["crane_faults_total"]
    );
    assert_eq!(
        metric_names("histogram_quantile(0.5, rate(crane_cycle_lateness_seconds_bucket{i=\"$crane\"}[$__rate_interval])) * 1e3 or vector(0)"),
        ["crane_cycle_lateness_seconds_bucket"]
    );
    assert_eq!(
        metric_names("a / on (axis) group_left b unless c:rec:ratio offset 5m"),
        ["a", "b", "c:rec:ratio"]
    );
}

/// Every panel, rows' nested panels included.
fn panels(v: &Value) -> Vec<&Value> {
    let mut out = Vec::new();
    for p in v["panels"].as_array().into_iter().flatten() {
        out.push(p);
        out.extend(panels(p));
    }
    out
}

/// The daemon's exposition once every family has a series: a move finished (the
/// `crane_last_move_*` gauges), Modbus requests answered and one exception.
fn populated_metrics(d: &Daemon) -> String {
    daemon::rt().block_on(async {
        let mut r = Rig::new(BIN, d.modbus).await;
        let (result, _, _) = r.command(TROLLEY, 1, 6.0).await;
        assert_eq!(result, 0, "move refused");
        // Arrived, or (on a machine too loaded to keep the heartbeat) faulted: either
        // way the move gets its record and the crane_last_move_* gauges.
        let end = Instant::now() + Duration::from_secs(40);
        let done = [Stage::Arrived.code(), Stage::Faulted.code()];
        while !done.contains(&r.stage(TROLLEY)) && Instant::now() < end {
            r.tick().await;
        }
        assert!(
            done.contains(&r.stage(TROLLEY)),
            "the move did not end: stage {}",
            r.stage(TROLLEY)
        );
        let mut ctx = daemon::connect(d.modbus, 255).await;
        let answer = ctx
            .read_holding_registers(60000, 1)
            .await
            .expect("an answer");
        assert!(
            answer.is_err(),
            "address 60000 is outside the map: {answer:?}"
        );
    });
    // The move's record is finished 1.5 s after its motion ended (a fault's ramp first).
    let end = Instant::now() + Duration::from_secs(20);
    loop {
        let (status, text) = d.get("/metrics");
        assert_eq!(status, 200, "{text}");
        if text.contains("crane_last_move_error_meters{") || Instant::now() > end {
            return text;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn every_panel_queries_only_metrics_the_daemon_exports() {
    let d = Daemon::start(BIN, None);
    let text = populated_metrics(&d);
    let mut known = exported(&text);
    assert!(
        known.contains("crane_moves_total")
            && known.contains("crane_cycle_lateness_seconds_bucket")
            && known.contains("crane_last_move_error_meters")
            && known.contains("crane_configured_delay_seconds")
            && known.contains("crane_modbus_requests_total")
            && known.contains("crane_modbus_exceptions_total"),
        "the exposition's TYPE lines: {known:?}"
    );
    let rules = recorded();
    assert!(rules.len() >= 5, "recording rules: {rules:?}");
    known.extend(rules);
    known.extend(PROMETHEUS_OWN.map(String::from));

    let mut used = BTreeSet::new();
    for file in DASHBOARDS {
        let path = root().join("deploy/grafana").join(file);
        let raw = std::fs::read_to_string(&path).unwrap();
        let v: Value =
            serde_json::from_str(&raw).unwrap_or_else(|e| panic!("{file}: not JSON: {e}"));
        // Importable: a title, a uid, a schema version Grafana 9+ migrates from.
        assert!(
            v["title"].as_str().is_some_and(|t| !t.is_empty()),
            "{file}: title"
        );
        assert!(
            v["uid"].as_str().is_some_and(|t| !t.is_empty()),
            "{file}: uid"
        );
        assert!(
            v["schemaVersion"].as_u64().is_some_and(|s| s >= 30),
            "{file}: schemaVersion {}",
            v["schemaVersion"]
        );
        let vars = v["templating"]["list"].as_array().expect("templating.list");
        let crane = vars
            .iter()
            .find(|t| t["name"] == "crane")
            .unwrap_or_else(|| panic!("{file}: no $crane variable"));
        let q = crane["query"]["query"].as_str().unwrap_or_default();
        assert!(
            q.starts_with("label_values(") && q.contains(", instance)"),
            "{file}: $crane is not over the instance label: {q}"
        );
        let selector = &q["label_values(".len()..q.rfind(',').unwrap_or(q.len())];
        for name in metric_names(selector) {
            assert!(known.contains(&name), "{file}: $crane queries {name}");
        }
        let panels = panels(&v);
        let mut ids = BTreeSet::new();
        let mut queried = 0;
        for p in &panels {
            let title = p["title"].as_str().unwrap_or("?");
            let id = p["id"]
                .as_u64()
                .unwrap_or_else(|| panic!("{file}: {title}: no id"));
            assert!(ids.insert(id), "{file}: panel id {id} twice");
            if p["type"] == "row" {
                continue;
            }
            let targets = p["targets"].as_array().map(Vec::as_slice).unwrap_or(&[]);
            assert!(
                !targets.is_empty(),
                "{file}: panel {title:?} queries nothing"
            );
            for t in targets {
                let expr = t["expr"].as_str().unwrap_or_default();
                assert!(
                    expr.contains("$crane"),
                    "{file}: {title:?}: {expr:?} is not filtered by $crane"
                );
                let names = metric_names(expr);
                assert!(
                    !names.is_empty(),
                    "{file}: {title:?}: no metric in {expr:?}"
                );
                for name in names {
                    assert!(
                        known.contains(&name),
                        "{file}: panel {title:?} queries {name}, which neither the daemon \
                         exports nor a rule records ({expr})"
                    );
                    used.insert(name);
                }
                queried += 1;
            }
        }
        assert!(queried >= 10, "{file}: only {queried} queries");
    }
    // The panels: state, faults, moves, error, sway, lateness, learning.
    for want in [
        "crane_plc_alive",
        "crane_axis_fault",
        "crane:moves:rate1h",
        "crane_last_move_error_meters",
        "crane_last_move_residual_sway_degrees",
        "crane:cycle_lateness_seconds:p99_5m",
        "crane_axis_position_meters",
        "crane_axis_speed_ref_meters_per_second",
        "crane_axis_sway_degrees",
        "crane_axis_stage",
        "crane_learned_delay_seconds",
        "crane_learned_speed_ratio",
    ] {
        assert!(used.contains(want), "no panel shows {want}");
    }
}
