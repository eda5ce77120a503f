//! Where the compare section's load client and servers run (`COMPARE_PIN`).
//!
//! `C:S` puts the client's threads on CPU C and each server's on CPU S, with
//! `taskset` (a process started on one CPU sizes its tokio runtime to one
//! worker); `none` leaves both to the scheduler. The default `0:1` keeps the
//! client and the server under test off each other's CPU, so that at 16
//! connections the server's own work sets the pace. `0:0` puts them on one
//! CPU: a single connection's ping-pong is then two context switches on one
//! CPU instead of two cross-CPU wake-ups, and the rate is set by the client's
//! and the server's CPU per request.

use std::process::{Command, Stdio};

/// Where the load client and the servers run (`COMPARE_PIN`): `C:S` = the
/// client's threads on CPU C, each server's on CPU S (with `taskset`), or
/// `none`. The default is `0:1` when the machine has ≥ 2 CPUs and `taskset`
/// works, so the client and the server under test never take each other's CPU.
pub struct Pinning {
    client: Option<usize>,
    server: Option<usize>,
}

impl Pinning {
    pub fn from_env() -> Pinning {
        let none = Pinning {
            client: None,
            server: None,
        };
        let spec = std::env::var("COMPARE_PIN").unwrap_or_else(|_| "0:1".into());
        if spec.trim() == "none" {
            return none;
        }
        let (c, s): (usize, usize) = spec
            .split_once(':')
            .and_then(|(c, s)| Some((c.trim().parse().ok()?, s.trim().parse().ok()?)))
            .unwrap_or_else(|| panic!("COMPARE_PIN={spec}: expected C:S (CPU numbers) or none"));
        let cpus = std::thread::available_parallelism().map_or(1, usize::from);
        let taskset = Command::new("taskset")
            .args(["-c", "0", "true"])
            .status()
            .is_ok_and(|s| s.success());
        if cpus <= c.max(s) || !taskset {
            eprintln!("compare: not pinned ({cpus} CPUs, taskset works: {taskset})");
            return none;
        }
        Pinning {
            client: Some(c),
            server: Some(s),
        }
    }

    pub fn describe(&self) -> String {
        match (self.client, self.server) {
            (Some(c), Some(s)) if c == s => format!("client and servers pinned to CPU {c}"),
            (Some(c), Some(s)) => format!("client pinned to CPU {c}, servers to CPU {s}"),
            _ => "not pinned".into(),
        }
    }

    /// `program` as a command, started on the server CPU if pinned.
    pub fn server_command(&self, program: &str) -> Command {
        match self.server {
            Some(cpu) => {
                let mut c = Command::new("taskset");
                c.args(["-c", &cpu.to_string(), program]);
                c
            }
            None => Command::new(program),
        }
    }

    /// Pin the calling thread (threads it starts inherit it) to the client CPU.
    pub fn pin_client_thread(&self) {
        let Some(cpu) = self.client else { return };
        let tid = std::fs::read_link("/proc/thread-self")
            .ok()
            .and_then(|l| l.file_name()?.to_str()?.parse::<u32>().ok());
        let pinned = tid.is_some_and(|tid| {
            Command::new("taskset")
                .args(["-p", "-c", &cpu.to_string(), &tid.to_string()])
                .stdout(Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        });
        assert!(pinned, "could not pin the load client to CPU {cpu}");
    }
}
