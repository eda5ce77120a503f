//! The shipped Prometheus rules (deploy/prometheus/): `promtool check rules`
//! and `promtool test rules` pass, every alert has its unit tests (one that
//! fires and one that expects silence), its `for`, `severity`, `summary`,
//! `description` and a `runbook_url` whose section exists in
//! docs/OPERATIONS.md.
//!
//! Needs Debian's `prometheus` package for promtool (.ci/run installs it).
//! Without it the promtool checks fail when `CI` is set and are skipped (with
//! a note) otherwise; the structural checks always run.

use std::path::{Path, PathBuf};
use std::process::Command;

use crane_core::control::FaultCode;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn rules_file() -> PathBuf {
    root().join("deploy/prometheus/crane-planner.rules.yml")
}

/// The unit tests: the short alerts evaluated every 5 s, the hour-long ones every minute.
fn tests_files() -> [PathBuf; 2] {
    [
        "crane-planner.rules.test.yml",
        "crane-planner.rules.slow.test.yml",
    ]
    .map(|f| root().join("deploy/prometheus").join(f))
}

/// promtool on PATH (or `$PROMTOOL`); `None`: skip, or fail under CI.
fn promtool() -> Option<PathBuf> {
    crane_testkit::tool::prometheus_package("PROMTOOL", "promtool")
}

fn run(exe: &Path, args: &[&std::ffi::OsStr]) -> String {
    let out = Command::new(exe)
        .args(args)
        .current_dir(root())
        .output()
        .expect("run promtool");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "promtool {args:?} failed:\n{text}");
    text
}

#[test]
fn promtool_checks_the_rules() {
    let Some(exe) = promtool() else { return };
    let text = run(
        &exe,
        &["check".as_ref(), "rules".as_ref(), rules_file().as_os_str()],
    );
    assert!(text.contains("SUCCESS"), "{text}");
}

#[test]
fn promtool_unit_tests_pass() {
    let Some(exe) = promtool() else { return };
    let files = tests_files();
    let mut args: Vec<&std::ffi::OsStr> = vec!["test".as_ref(), "rules".as_ref()];
    args.extend(files.iter().map(|f| f.as_os_str()));
    let text = run(&exe, &args);
    assert_eq!(text.matches("SUCCESS").count(), files.len(), "{text}");
}

/// The rules file's alerts: (name, its block of lines).
fn alerts(text: &str) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    for line in text.lines() {
        if let Some(name) = line.trim().strip_prefix("- alert: ") {
            out.push((name.trim().to_string(), String::new()));
        } else if line.trim_start().starts_with("- record: ") {
            // A recording rule after the alerts would end the last block.
            out.push((String::new(), String::new()));
        } else if let Some((_, block)) = out.last_mut() {
            block.push_str(line);
            block.push('\n');
        }
    }
    out.retain(|(name, _)| !name.is_empty());
    out
}

/// The unit tests' `alert_rule_test` entries, one string each (the inline
/// `- {eval_time: …}` and the block `- eval_time: …` forms).
fn test_cases(text: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut open = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("- eval_time:") || t.starts_with("- {eval_time:") {
            out.push(String::new());
            open = true;
        } else if t.starts_with("- name:")
            || t.ends_with("_test:")
            || t.starts_with("input_series:")
        {
            open = false;
        }
        if open {
            if let Some(c) = out.last_mut() {
                c.push_str(line);
                c.push('\n');
            }
        }
    }
    out
}

#[test]
fn every_alert_is_documented_and_tested() {
    let rules = std::fs::read_to_string(rules_file()).unwrap();
    let tests: String = tests_files()
        .iter()
        .map(|f| std::fs::read_to_string(f).unwrap())
        .collect();
    let ops = std::fs::read_to_string(root().join("docs/OPERATIONS.md")).unwrap();
    let alerts = alerts(&rules);
    let cases = test_cases(&tests);
    assert!(alerts.len() >= 12, "alerts: {alerts:?}");
    for (name, block) in &alerts {
        for key in [
            "expr:",
            "for:",
            "severity:",
            "summary:",
            "description:",
            "runbook_url:",
        ] {
            assert!(block.contains(key), "{name} has no {key}\n{block}");
        }
        // The runbook: a section of OPERATIONS.md named after the alert.
        let anchor = name.to_lowercase();
        // (CraneFaultLatched links the row of its code: `#fault-<code>`, checked below.)
        assert!(
            block.contains(&format!("OPERATIONS.md#{anchor}"))
                || block.contains("OPERATIONS.md#fault-{{"),
            "{name}: runbook_url is not OPERATIONS.md#{anchor}"
        );
        assert!(
            ops.lines().any(|l| l.trim() == format!("### {name}")),
            "docs/OPERATIONS.md has no section \"### {name}\""
        );
        assert!(
            ops.contains(&format!("[{name}](#{anchor})")),
            "docs/OPERATIONS.md's alert table does not list {name}"
        );
        // Its unit tests: one case that expects it firing, three that expect silence.
        let cases: Vec<&String> = cases
            .iter()
            .filter(|c| {
                c.contains(&format!("alertname: {name},"))
                    || c.contains(&format!("alertname: {name}\n"))
            })
            .collect();
        assert!(
            cases.iter().any(|c| c.contains("exp_labels")),
            "{name}: no unit test expects it to fire"
        );
        assert!(
            cases
                .iter()
                .filter(|c| c.contains("exp_alerts: []"))
                .count()
                >= 3,
            "{name}: fewer than 3 unit tests expect silence (healthy, glitch, recovered)"
        );
    }
    // The fault alert's runbook links one anchor per code; each must exist.
    assert!(
        rules.contains("OPERATIONS.md#fault-{{"),
        "fault runbook_url"
    );
    for code in FaultCode::ALL {
        let c = code.code();
        assert!(
            ops.contains(&format!("<a id=\"fault-{c}\"></a>{c} |")),
            "docs/OPERATIONS.md has no row for fault {c}"
        );
        assert!(
            rules.contains(&format!("eq $c \"{c}\" }}}}")),
            "CraneFaultLatched's summary does not name fault {c}"
        );
    }
}
