//! The daemon beside a plain tokio-modbus server (issue 14's speed figure).
//!
//! Both servers run as child processes at the same nice level, each with a
//! default multi-threaded tokio runtime: the real `crane-planner` binary
//! (default config, its control thread running at 10 ms) and this bench binary
//! re-run as `--plain-tokio-modbus-server`, the shape of tokio-modbus's own
//! `tcp-server` example (`Server::serve`, a `Service` answering from an
//! `Arc<Mutex<…>>` of registers; no guard, no access list, no timeouts) with
//! the same register count as the daemon's map. One load client (tokio-modbus's
//! TCP client, one task per connection, each request after the previous reply)
//! reads FC3 48 registers flat out, in rounds interleaved daemon/plain per
//! connection count, so machine load drifts over both alike.
//!
//! Reported per server and connection count, over all rounds: requests/s,
//! server CPU per request (utime + stime of the server process from
//! /proc/<pid>/stat, so the daemon's control thread is included: its idle
//! rate is printed too), latency p50/p99, and the daemon / plain ratio: of the
//! totals, and the median and range of the per-round-pair ratios (a pair runs
//! back to back, so both see the same machine load). The header gives the load
//! average before and after.
//!
//! Env: `COMPARE_CONNECTIONS=1,4,16`, `COMPARE_ROUNDS=5`, `COMPARE_ROUND_S=2`.

use std::future::{ready, Ready};
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crane_core::config::Config;
use crane_core::registers::RegisterMap;
use tokio_modbus::prelude::*;
use tokio_modbus::server::tcp::Server;

// The same timed request as the daemon's load clients (2 s timeout).
use super::timed_read;

/// The argument that makes this binary the plain server (its port on stdout).
pub const PLAIN_SERVER_ARG: &str = "--plain-tokio-modbus-server";
/// Registers per FC3 request.
const QUANTITY: u16 = 48;
const WARM_UP: Duration = Duration::from_millis(300);

/// The plain server's registers: the daemon's span, all readable.
struct Plain {
    start: u16,
    words: Arc<Mutex<Vec<u16>>>,
}

impl tokio_modbus::server::Service for Plain {
    type Request = Request<'static>;
    type Response = Response;
    type Exception = ExceptionCode;
    type Future = Ready<Result<Response, ExceptionCode>>;

    fn call(&self, req: Self::Request) -> Self::Future {
        let words = self.words.lock().unwrap();
        let read = |address: u16, quantity: u16| {
            let a = usize::from(address.wrapping_sub(self.start));
            words
                .get(a..a + usize::from(quantity))
                .map(<[u16]>::to_vec)
                .ok_or(ExceptionCode::IllegalDataAddress)
        };
        ready(match req {
            Request::ReadHoldingRegisters(a, q) => read(a, q).map(Response::ReadHoldingRegisters),
            Request::ReadInputRegisters(a, q) => read(a, q).map(Response::ReadInputRegisters),
            _ => Err(ExceptionCode::IllegalFunction),
        })
    }
}

fn span() -> (u16, u16) {
    let span = RegisterMap::from_config(&Config::default()).span();
    let (start, len) = (span.start as u16, (span.end - span.start) as u16);
    assert!(len >= QUANTITY, "the default map has {len} registers");
    (start, len)
}

/// Run the plain server until killed (the child process's whole life).
pub fn plain_server_main() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("runtime");
    rt.block_on(async {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind");
        println!("listening on {}", listener.local_addr().expect("addr"));
        let (start, len) = span();
        let words = Arc::new(Mutex::new((0..len).collect::<Vec<u16>>()));
        let server = Server::new(listener);
        let on_connected = |stream: tokio::net::TcpStream, _peer: SocketAddr| {
            let service = Plain {
                start,
                words: Arc::clone(&words),
            };
            let _ = stream.set_nodelay(true);
            async move { Ok(Some((service, stream))) }
        };
        let on_process_error = |e: std::io::Error| eprintln!("plain server: {e}");
        server
            .serve(&on_connected, on_process_error)
            .await
            .expect("serve");
    });
}

struct Proc {
    child: Child,
    addr: SocketAddr,
}

impl Proc {
    /// Spawn and wait for "listening on <addr>" on `stderr` (daemon) or stdout (plain).
    fn spawn(mut cmd: Command, on_stderr: bool) -> Proc {
        if on_stderr {
            cmd.stderr(Stdio::piped()).stdout(Stdio::null());
        } else {
            cmd.stdout(Stdio::piped()).stderr(Stdio::inherit());
        }
        let mut child = cmd.spawn().expect("spawn server");
        let out: Box<dyn std::io::Read + Send> = if on_stderr {
            Box::new(child.stderr.take().expect("stderr"))
        } else {
            Box::new(child.stdout.take().expect("stdout"))
        };
        let mut lines = BufReader::new(out).lines();
        let addr = super::listening_addr(&mut lines, "server");
        // Keep draining the pipe so the server never blocks on logging.
        std::thread::spawn(move || for _ in lines.map_while(Result::ok) {});
        Proc { child, addr }
    }

    /// utime + stime of the process (all threads), in µs.
    fn cpu_us(&self) -> u64 {
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.child.id()))
            .expect("/proc/<pid>/stat");
        // Fields after the parenthesised command: state is field 3, utime 14, stime 15.
        let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
        let f: Vec<u64> = after
            .split_whitespace()
            .skip(11)
            .take(2)
            .filter_map(|s| s.parse().ok())
            .collect();
        let ticks = f.iter().sum::<u64>();
        ticks * 1_000_000 / clock_ticks_per_s()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn clock_ticks_per_s() -> u64 {
    Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(100)
}

#[derive(Default)]
struct Tally {
    requests: u64,
    seconds: f64,
    cpu_us: u64,
    errors: u64,
    lat_us: Vec<u32>,
    /// requests/s of each round, in order (paired with the other server's).
    round_rps: Vec<f64>,
}

impl Tally {
    fn rps(&self) -> f64 {
        self.requests as f64 / self.seconds.max(1e-9)
    }
    fn cpu_per_request(&self) -> f64 {
        self.cpu_us as f64 / (self.requests.max(1)) as f64
    }
    fn quantile(&mut self, p: f64) -> u32 {
        self.lat_us.sort_unstable();
        let i = ((self.lat_us.len() as f64 * p) as usize).min(self.lat_us.len().saturating_sub(1));
        self.lat_us.get(i).copied().unwrap_or(0)
    }
}

/// One round: `n` connections reading flat out for `dur` (after a warm-up).
fn round(rt: &tokio::runtime::Runtime, server: &Proc, n: usize, dur: Duration, t: &mut Tally) {
    let (start, _) = span();
    let addr = server.addr;
    let measuring = Arc::new(AtomicBool::new(false));
    let stop = Arc::new(AtomicBool::new(false));
    let tasks: Vec<_> = (0..n)
        .map(|_| {
            let (measuring, stop) = (measuring.clone(), stop.clone());
            rt.spawn(async move {
                let mut lat = Vec::with_capacity(100_000);
                let mut errors = 0u64;
                let mut ctx = tcp::connect_slave(addr, Slave(1)).await.expect("connect");
                while !stop.load(Ordering::Relaxed) {
                    let (us, reply) = timed_read(&mut ctx, start, QUANTITY).await;
                    let ok = reply == Ok(true);
                    if measuring.load(Ordering::Relaxed) && !stop.load(Ordering::Relaxed) {
                        lat.push(u32::try_from(us).unwrap_or(u32::MAX));
                        errors += u64::from(!ok);
                    }
                    if !ok {
                        break;
                    }
                }
                (lat, errors)
            })
        })
        .collect();
    std::thread::sleep(WARM_UP);
    let (cpu0, t0) = (server.cpu_us(), Instant::now());
    measuring.store(true, Ordering::Relaxed);
    std::thread::sleep(dur);
    stop.store(true, Ordering::Relaxed);
    let (cpu1, t1) = (server.cpu_us(), Instant::now());
    let before = t.requests;
    for task in tasks {
        let (lat, errors) = rt.block_on(task).expect("client task");
        t.requests += lat.len() as u64;
        t.errors += errors;
        t.lat_us.extend(lat);
    }
    t.seconds += (t1 - t0).as_secs_f64();
    t.round_rps
        .push((t.requests - before) as f64 / (t1 - t0).as_secs_f64().max(1e-9));
    t.cpu_us += cpu1.saturating_sub(cpu0);
}

fn env_or<T: std::str::FromStr>(key: &str, default: T) -> T {
    std::env::var(key)
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(default)
}

/// The section: both servers, interleaved rounds, one table.
pub fn section(daemon_bin: &str) {
    let conns: Vec<usize> = std::env::var("COMPARE_CONNECTIONS")
        .unwrap_or_else(|_| "1,4,16".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let rounds: usize = env_or("COMPARE_ROUNDS", 5);
    let dur = Duration::from_secs_f64(env_or("COMPARE_ROUND_S", 2.0));
    let mut daemon_cmd = Command::new(daemon_bin);
    daemon_cmd
        .args(["run", "--listen", "127.0.0.1:0"])
        .env("RUST_LOG", "warn,crane_planner::daemon=info")
        .env("CRANE_PLANNER__SERVER__MAX_CONNECTIONS", "64");
    let daemon = Proc::spawn(daemon_cmd, true);
    let mut plain_cmd = Command::new(std::env::current_exe().expect("bench binary"));
    plain_cmd.arg(PLAIN_SERVER_ARG);
    let plain = Proc::spawn(plain_cmd, false);
    // The daemon's own background CPU (control thread at 10 ms), for reference.
    let idle0 = daemon.cpu_us();
    std::thread::sleep(Duration::from_secs(1));
    let idle_us_per_s = daemon.cpu_us().saturating_sub(idle0);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("client runtime");
    let mut tallies: Vec<[Tally; 2]> = conns.iter().map(|_| Default::default()).collect();
    let load_before = load_average();
    for r in 0..rounds {
        for (i, &n) in conns.iter().enumerate() {
            // Alternate which server goes first, so neither always follows the other.
            let order = if r % 2 == 0 { [0, 1] } else { [1, 0] };
            for s in order {
                let server = if s == 0 { &daemon } else { &plain };
                round(&rt, server, n, dur, &mut tallies[i][s]);
            }
        }
    }
    println!(
        "\n## Daemon vs plain tokio-modbus (FC3 × {QUANTITY} registers, {rounds} interleaved rounds × {:.1} s; daemon idle CPU {idle_us_per_s} µs/s; load average {load_before} before, {} after)\n",
        dur.as_secs_f64(),
        load_average()
    );
    println!("| connections | server | requests | req/s | CPU µs/request | p50 µs | p99 µs | errors | req/s ratio daemon/plain | per-round ratios: median (min–max) |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (i, &n) in conns.iter().enumerate() {
        let ratio = tallies[i][0].rps() / tallies[i][1].rps().max(1e-9);
        let per_round = round_ratios(&tallies[i][0].round_rps, &tallies[i][1].round_rps);
        for (s, name) in ["daemon", "plain tokio-modbus"].iter().enumerate() {
            let t = &mut tallies[i][s];
            let (p50, p99) = (t.quantile(0.5), t.quantile(0.99));
            let (ratio, per_round) = if s == 0 {
                (format!("**{ratio:.2}×**"), per_round.clone())
            } else {
                (String::new(), String::new())
            };
            println!(
                "| {n} | {name} | {} | {:.0} | {:.1} | {p50} | {p99} | {} | {ratio} | {per_round} |",
                t.requests,
                t.rps(),
                t.cpu_per_request(),
                t.errors,
            );
        }
    }
}

/// Daemon/plain ratio of each round pair (run back to back, so under the
/// same machine load): median and range. Load that drifts between pairs moves
/// the ratio of the totals; a disturbed pair moves the median little.
fn round_ratios(daemon: &[f64], plain: &[f64]) -> String {
    let mut r: Vec<f64> = daemon
        .iter()
        .zip(plain)
        .map(|(d, p)| d / p.max(1e-9))
        .collect();
    if r.is_empty() {
        return String::new();
    }
    r.sort_by(f64::total_cmp);
    let n = r.len();
    let median = if n % 2 == 1 {
        r[n / 2]
    } else {
        0.5 * (r[n / 2 - 1] + r[n / 2])
    };
    format!("{median:.2}× ({:.2}–{:.2})", r[0], r[n - 1])
}

/// The 1-minute load average (`/proc/loadavg`), for the record.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(String::from))
        .unwrap_or_else(|| "?".into())
}
