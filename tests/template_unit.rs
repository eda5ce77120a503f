//! Two cranes on one PC, as deploy/crane-planner@.service runs them: the
//! template's `ExecStart` and `StateDirectory` expanded for the instances
//! `bay3-1` and `bay3-2` (config `/etc/crane-planner/%i.toml`, `$STATE_DIRECTORY`
//! = `/var/lib/crane-planner-%i`, both moved under a temporary root) start two
//! daemons side by side: each serves its own Modbus and console port, labels
//! its metrics with its own `[http] crane`, and holds its own state directory;
//! a third daemon pointed at a state directory already held is refused.
//! (systemd itself is not run here: `deploy/check-unit.sh` verifies the unit.)

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::Duration;

use crane_testkit::console::request;

/// This build's daemon.
const BIN: crane_testkit::Bin = crane_testkit::bin!();

const UNIT: &str = include_str!("../deploy/crane-planner@.service");

/// The value of `key=` in the unit (the only such line).
fn setting(key: &str) -> &'static str {
    let mut found = UNIT
        .lines()
        .filter_map(|l| l.strip_prefix(&format!("{key}=")))
        .collect::<Vec<_>>();
    assert_eq!(
        found.len(),
        1,
        "{key}= in crane-planner@.service: {found:?}"
    );
    found.remove(0)
}

struct Instance {
    child: Child,
    modbus: SocketAddr,
    http: SocketAddr,
    state_dir: PathBuf,
}

impl Drop for Instance {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn after(line: &str, marker: &str, end: char) -> Option<SocketAddr> {
    let rest = line.split(marker).nth(1)?;
    rest.split(|c: char| c == end || c.is_whitespace())
        .next()?
        .parse()
        .ok()
}

/// The template's command for `instance`, with `/etc` and `/var/lib` under `root`.
fn start(root: &Path, instance: &str) -> Result<Instance, String> {
    let exec = setting("ExecStart").replace("%i", instance);
    let mut words = exec.split_whitespace();
    assert_eq!(words.next(), Some("/usr/bin/crane-planner"), "{exec}");
    let args: Vec<String> = words
        .map(|w| match w.strip_prefix('/') {
            Some(abs) if abs.starts_with("etc/") => root.join(abs).display().to_string(),
            _ => w.to_string(),
        })
        .collect();
    let state_dir = root
        .join("var/lib")
        .join(setting("StateDirectory").replace("%i", instance));
    // systemd creates the state directory before ExecStart.
    std::fs::create_dir_all(&state_dir).unwrap();
    let (mut child, rx) = crane_testkit::log::spawn(
        Command::new(BIN)
            .args(&args)
            .env("STATE_DIRECTORY", &state_dir),
    );
    let (mut modbus, mut http, mut log) = (None, None, Vec::new());
    while modbus.is_none() || http.is_none() {
        let Ok(line) = rx.recv_timeout(Duration::from_secs(20)) else {
            let _ = child.kill();
            let status = child.wait().unwrap();
            return Err(format!("{instance}: {status}\n{}", log.join("\n")));
        };
        modbus = modbus.or_else(|| after(&line, "listening on ", ' '));
        http = http.or_else(|| after(&line, "console at http://", '/'));
        log.push(line);
    }
    Ok(Instance {
        child,
        modbus: modbus.unwrap(),
        http: http.unwrap(),
        state_dir,
    })
}

/// A crane's config: both ports chosen by the kernel (the console on 127.0.0.2, a
/// loopback address of its own: `http.listen` may not repeat `server.listen`).
fn config(crane: &str) -> String {
    format!(
        "[server]\nlisten = \"127.0.0.1:0\"\n\n[http]\nlisten = \"127.0.0.2:0\"\ncrane = \"{crane}\"\n"
    )
}

#[test]
fn two_instances_of_the_template_run_side_by_side() {
    assert!(setting("ExecStart").contains("/etc/crane-planner/%i.toml"));
    assert!(setting("StateDirectory").contains("%i"));
    let root = tempfile::tempdir().unwrap();
    let etc = root.path().join("etc/crane-planner");
    std::fs::create_dir_all(&etc).unwrap();
    let cranes = [("bay3-1", "bay-3 crane 1"), ("bay3-2", "bay-3 crane 2")];
    for (instance, crane) in cranes {
        std::fs::write(etc.join(format!("{instance}.toml")), config(crane)).unwrap();
    }
    let a = start(root.path(), cranes[0].0).unwrap();
    let b = start(root.path(), cranes[1].0).unwrap();
    assert_ne!(a.modbus, b.modbus);
    assert_ne!(a.http, b.http);
    assert_ne!(a.state_dir, b.state_dir);
    for (inst, (_, crane)) in [&a, &b].into_iter().zip(cranes) {
        let (status, metrics) = request(inst.http, "GET", "/metrics");
        assert_eq!(status, 200, "{metrics}");
        let label = format!("crane=\"{crane}\"");
        let samples: Vec<&str> = metrics
            .lines()
            .filter(|l| !l.starts_with('#') && !l.is_empty())
            .collect();
        assert!(!samples.is_empty());
        for l in &samples {
            assert!(l.contains(&label), "{crane}: {l}");
        }
        let (_, status_json) = request(inst.http, "GET", "/api/status");
        let v: serde_json::Value = serde_json::from_str(&status_json).unwrap();
        assert_eq!(v["crane"], crane, "{status_json}");
        // Each holds its own state directory (the daemon.lock of learning.state_dir).
        assert!(
            inst.state_dir.join("daemon.lock").is_file(),
            "{}: no lock in its state directory",
            inst.state_dir.display()
        );
    }
    // Two daemons never share a state directory: a third on bay3-1's is refused.
    std::fs::write(etc.join("bay3-1-again.toml"), config("again")).unwrap();
    let dup = root.path().join("var/lib/crane-planner-bay3-1-again");
    let _ = std::fs::remove_dir_all(&dup);
    std::os::unix::fs::symlink(&a.state_dir, &dup).unwrap();
    let err = start(root.path(), "bay3-1-again")
        .err()
        .expect("a second daemon on a held state directory must not start");
    assert!(
        err.contains(&a.child.id().to_string()),
        "the refusal names the holder's PID {}: {err}",
        a.child.id()
    );
    // Both still serve.
    for inst in [&a, &b] {
        assert_eq!(request(inst.http, "GET", "/api/status").0, 200);
    }
}
