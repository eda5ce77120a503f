//! `crane-planner learned show | reset` on a state file a real daemon wrote:
//! crane-sim plays two moves on a crane that brakes about twice as far as the
//! embedded table (`learn_restart`), the daemon learns and writes the file;
//! then `show` prints what the next start would use (the same delay as the
//! daemon's registers showed, a braking distance well beyond the table), and
//! `reset` is refused while a daemon holds the directory, and forgets once
//! none does.

use std::process::Command;

use crane_testkit::daemon::Daemon;
use crane_testkit::sim;
use serde_json::Value;

use crane_testkit::sim::f as num;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// `crane-planner learned ARGS`: (exit code, stdout, stderr).
fn learned(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(BIN)
        .arg("learned")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn show_json(state_dir: &str) -> Value {
    let (code, out, err) = learned(&["show", "--state-dir", state_dir, "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn axis<'a>(r: &'a Value, name: &str) -> &'a Value {
    r["axes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["name"] == name)
        .unwrap_or_else(|| panic!("no axis {name}: {r}"))
}

#[test]
fn show_prints_what_a_real_daemon_learned_and_reset_is_refused_while_one_runs() {
    let dir = tempfile::tempdir().unwrap();
    let state_dir = dir.path().to_str().unwrap();
    let (_, report, text) = sim::run_with_state(BIN, state_dir, "learn_restart");
    let learned_regs = &sim::axis(&report, "trolley")["learned"];
    let moves = learned_regs["moves"].as_u64().unwrap_or(0);
    assert!(moves >= 1, "nothing learned\n{text}");

    // show: the trolley restored, its delay the one the registers showed.
    let r = show_json(state_dir);
    assert_eq!(r["file"], "read", "{r}");
    assert!(r["written_unix_s"].as_f64().is_some(), "{r}");
    let t = axis(&r, "trolley");
    assert_eq!(t["state"], "restored", "{t}");
    assert_eq!(t["moves"].as_u64(), Some(moves), "{t}");
    let delay = num(t, "delay_in_use_s");
    assert!(
        (delay - num(learned_regs, "delay_s")).abs() < 1e-6,
        "show {delay} s, registers {}",
        learned_regs["delay_s"]
    );
    assert_eq!(t["braking_learned"], true, "{t}");
    // The plant brakes ≈ twice as far as the table: what is in use at v_min
    // and the move's 4 m rope is well beyond what the table says.
    let at = t["braking"]
        .as_array()
        .unwrap()
        .iter()
        .find(|b| num(b, "rope_m") == 4.0 && (num(b, "v_mps") - 0.08).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no point at 0.08 m/s, 4 m: {t}"));
    let (in_use, table) = (num(at, "distance_m"), num(at, "table_m"));
    eprintln!("d_b(0.08 m/s, 4 m): in use {in_use:.4} m, table {table:.4} m");
    assert!(
        in_use > 1.4 * table && in_use < 3.5 * table,
        "in use {in_use} m vs table {table} m"
    );
    assert_eq!(axis(&r, "bridge")["state"], "nothing learned");
    // The text form names the braking distances and when.
    let (code, text_out, _) = learned(&["show", "--state-dir", state_dir, "--axis", "trolley"]);
    assert_eq!(code, 0);
    assert!(text_out.contains("braking distance d_b"), "{text_out}");
    assert!(text_out.contains("last written"), "{text_out}");
    assert!(text_out.contains("rope 4.00 m"), "{text_out}");
    assert!(!text_out.contains("axis bridge"), "{text_out}");

    // reset while a daemon holds the directory: refused, the file kept.
    let d = Daemon::start(BIN, &["--http", "", "--state-dir", state_dir]);
    let (code, _, err) = learned(&["reset", "--state-dir", state_dir]);
    assert_ne!(code, 0, "reset while the daemon runs: {err}");
    assert!(err.contains("command 4"), "{err}");
    assert!(
        err.contains(&format!("PID {}", d.child.id())),
        "holder's PID not named: {err}"
    );
    assert!(dir.path().join("learned.json").exists());
    assert!(d.terminate().success());

    // No daemon: one axis forgotten, then the file.
    let (code, out, err) = learned(&["reset", "--state-dir", state_dir, "--axis", "trolley"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("forgotten: axis trolley"), "{out}");
    let t = show_json(state_dir);
    let t = axis(&t, "trolley");
    assert_eq!(t["state"], "nothing learned", "{t}");
    assert_eq!(t["moves"], 0);
    assert_eq!(t["braking_learned"], false);
    let (code, out, _) = learned(&["reset", "--state-dir", state_dir]);
    assert_eq!(code, 0);
    assert!(out.contains("removed"), "{out}");
    assert!(!dir.path().join("learned.json").exists());
}

#[test]
fn show_without_a_state_dir_or_with_an_unknown_axis_says_so() {
    let (code, _, err) = learned(&["show"]);
    assert_ne!(code, 0);
    assert!(err.contains("no state directory"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let (code, _, err) = learned(&["show", "--state-dir", d, "--axis", "hook"]);
    assert_ne!(code, 0);
    assert!(err.contains("no axis \"hook\""), "{err}");
    let (code, out, _) = learned(&["show", "--state-dir", d]);
    assert_eq!(code, 0);
    assert!(out.contains("missing"), "{out}");
    assert!(out.contains("axis trolley: nothing learned"), "{out}");
}
