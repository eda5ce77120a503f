//! Where the compare section's load client and servers run (`COMPARE_PIN`,
//! default `0:0,0:1`: a table for each).
//!
//! `C:S` puts the client's threads on CPU C and each server's on CPU S, with
//! `taskset` (a process started on one CPU sizes its tokio runtime to one
//! worker); `none` leaves both to the scheduler.
//! - `0:0`, client and server on one CPU: a request is two context switches
//!   on that CPU, so the rate is set by the client's and the server's CPU per
//!   request (the server's share is about half), at every connection count.
//! - `0:1`, on two CPUs: with many connections the server's CPU is the
//!   bottleneck; with one, each request is two cross-CPU wake-ups of an idle
//!   (on a VM: halted) CPU, about 80 µs against 7 µs on one CPU, the same for
//!   any server, so the figure there says little about the server.
//! - `none`: the scheduler moves both over both CPUs; a server's share of CPU
//!   then also depends on how many threads it has against the client's.

use std::process::{Command, Stdio};

/// Where the load client and the servers run: the client's threads on CPU
/// `client`, each server's on CPU `server` (with `taskset`), or unpinned.
pub struct Pinning {
    client: Option<usize>,
    server: Option<usize>,
}

impl Pinning {
    /// The placements of `COMPARE_PIN`, a comma-separated list of `C:S` or
    /// `none` (default `0:0,0:1`: one table each). A placement the machine
    /// cannot give (too few CPUs, no `taskset`) runs unpinned, and says so.
    pub fn all_from_env() -> Vec<Pinning> {
        let specs = std::env::var("COMPARE_PIN").unwrap_or_else(|_| "0:0,0:1".into());
        specs.split(',').map(|s| Pinning::parse(s.trim())).collect()
    }

    fn parse(spec: &str) -> Pinning {
        let none = Pinning {
            client: None,
            server: None,
        };
        if spec == "none" {
            return none;
        }
        let (c, s): (usize, usize) = spec
            .split_once(':')
            .and_then(|(c, s)| Some((c.trim().parse().ok()?, s.trim().parse().ok()?)))
            .unwrap_or_else(|| panic!("COMPARE_PIN: {spec}: expected C:S (CPU numbers) or none"));
        let cpus = std::thread::available_parallelism().map_or(1, usize::from);
        let taskset = Command::new("taskset")
            .args(["-c", "0", "true"])
            .status()
            .is_ok_and(|s| s.success());
        if cpus <= c.max(s) || !taskset {
            eprintln!(
                "compare: {spec} not possible, unpinned ({cpus} CPUs, taskset works: {taskset})"
            );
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
