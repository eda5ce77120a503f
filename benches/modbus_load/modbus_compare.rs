//! The daemon beside a plain tokio-modbus server (issue 14's speed figure).
//!
//! Both servers run as child processes at the same nice level: the real
//! `crane-planner` binary (default config, its control thread running at
//! 10 ms; its Modbus server on a current-thread runtime of its own thread)
//! and this bench binary re-run as `--plain-tokio-modbus-server` (a default
//! multi-threaded runtime), the shape of tokio-modbus's own
//! `tcp-server` example (`Server::serve`, a `Service` answering from an
//! `Arc<Mutex<…>>` of registers; no guard, no access list, no timeouts) with
//! the same register count as the daemon's map. One load client reads FC3 48
//! registers flat out (each request after the previous reply), in rounds
//! interleaved daemon/plain per connection count, so machine load drifts over
//! both alike.
//!
//! # Method (issue 14, session 5)
//! On a 2-core machine an unpinned client and server share both CPUs and the
//! client, the costlier of the two, sets the pace for either server alike. So
//! by default:
//! - one table with the client and each server on CPU 0, one with the client
//!   on CPU 0 and each server on CPU 1 ([`crate::pinning`], `taskset`; a
//!   server started on one CPU sizes a multi-threaded runtime to one worker);
//! - the client is [`crate::raw_fc3`]: pre-encoded FC3 frames, replies checked
//!   (transaction id, length, byte count), every connection a task of one
//!   current-thread runtime;
//! - the headline is the median of the per-round-pair ratios (a pair runs
//!   back to back under the same machine load), over 7 rounds.
//!
//! `COMPARE_CLIENT=tokio-modbus COMPARE_PIN=none COMPARE_ROUNDS=5` is the
//! method of the runs before (tokio-modbus's client, unpinned).
//!
//! Reported per server and connection count, over all rounds: requests/s,
//! server CPU per request (utime + stime of the server process from
//! /proc/<pid>/stat, so the daemon's control thread is included: its idle
//! rate is printed too), latency p50/p99, and the daemon / plain ratio: the
//! median and range of the per-round-pair ratios, and the ratio of the
//! totals. The header gives the client, the pinning and the load average
//! before and after.
//!
//! Env: `COMPARE_CONNECTIONS=1,4,16`, `COMPARE_ROUNDS=7`, `COMPARE_ROUND_S=2`,
//! `COMPARE_CLIENT=raw|tokio-modbus`, `COMPARE_PIN=0:0,0:1` (a list of `C:S`
//! or `none`); `LOAD_DAEMON_BIN` (another daemon binary, for an A/B).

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
use crate::pinning::Pinning;
use crate::raw_fc3;

/// The argument that makes this binary the plain server (its port on stdout).
pub const PLAIN_SERVER_ARG: &str = "--plain-tokio-modbus-server";
/// Registers per FC3 request.
const QUANTITY: u16 = 48;
const WARM_UP: Duration = Duration::from_millis(300);
/// How long a connection may take to finish once its round ended.
const JOIN_TIMEOUT: Duration = Duration::from_secs(5);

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

/// The load client of the rounds (`COMPARE_CLIENT`).
#[derive(Clone, Copy, PartialEq)]
enum Client {
    /// [`raw_fc3`]: pre-encoded frames, all connections on one current-thread runtime.
    Raw,
    /// tokio-modbus's TCP client, one task per connection on a multi-threaded
    /// runtime (the client of the runs before issue 14's session 5).
    TokioModbus,
}

impl Client {
    fn from_env() -> Client {
        match std::env::var("COMPARE_CLIENT").as_deref().map(str::trim) {
            Ok("tokio-modbus") => Client::TokioModbus,
            Ok("raw") | Err(_) => Client::Raw,
            Ok(other) => panic!("COMPARE_CLIENT={other}: expected raw or tokio-modbus"),
        }
    }
    fn name(self) -> &'static str {
        match self {
            Client::Raw => "raw FC3 frames, one current-thread runtime",
            Client::TokioModbus => "tokio-modbus client, multi-threaded runtime",
        }
    }
    fn runtime(self) -> tokio::runtime::Runtime {
        match self {
            Client::Raw => tokio::runtime::Builder::new_current_thread(),
            Client::TokioModbus => tokio::runtime::Builder::new_multi_thread(),
        }
        .enable_all()
        .build()
        .expect("client runtime")
    }
}

/// One tokio-modbus client connection reading flat out until `stop`: its
/// latencies while `measuring`, and its errors then.
async fn tokio_modbus_connection(
    addr: SocketAddr,
    start: u16,
    measuring: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
) -> (Vec<u32>, u64) {
    let mut ctx = match tcp::connect_slave(addr, Slave(1)).await {
        Ok(ctx) => ctx,
        Err(_) => return (Vec::new(), 1),
    };
    let (mut lat, mut errors) = (Vec::with_capacity(100_000), 0u64);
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
}

/// One round: `n` connections reading flat out for `dur` (after a warm-up).
async fn round(server: &Proc, client: Client, n: usize, dur: Duration, t: &mut Tally) {
    let (start, _) = span();
    let addr = server.addr;
    let measuring = Arc::new(AtomicBool::new(false));
    let stop = Arc::new(AtomicBool::new(false));
    let tasks: Vec<_> = (0..n)
        .map(|_| {
            let (measuring, stop) = (measuring.clone(), stop.clone());
            match client {
                Client::Raw => {
                    tokio::spawn(raw_fc3::connection(addr, start, QUANTITY, measuring, stop))
                }
                Client::TokioModbus => {
                    tokio::spawn(tokio_modbus_connection(addr, start, measuring, stop))
                }
            }
        })
        .collect();
    tokio::time::sleep(WARM_UP).await;
    let (cpu0, t0) = (server.cpu_us(), Instant::now());
    measuring.store(true, Ordering::Relaxed);
    tokio::time::sleep(dur).await;
    stop.store(true, Ordering::Relaxed);
    let (cpu1, t1) = (server.cpu_us(), Instant::now());
    let before = t.requests;
    for task in tasks {
        // A connection stuck on an unanswered request is an error.
        let (lat, errors) = tokio::time::timeout(JOIN_TIMEOUT, task)
            .await
            .map_or((Vec::new(), 1), |r| r.expect("client task"));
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

/// The section: one table per placement in `COMPARE_PIN`.
pub fn section(daemon_bin: &str) {
    for pinning in Pinning::all_from_env() {
        table(daemon_bin, &pinning);
    }
}

/// Both servers placed as `pinning` says, interleaved rounds, one table.
fn table(daemon_bin: &str, pinning: &Pinning) {
    let conns: Vec<usize> = std::env::var("COMPARE_CONNECTIONS")
        .unwrap_or_else(|_| "1,4,16".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let rounds: usize = env_or("COMPARE_ROUNDS", 7);
    let dur = Duration::from_secs_f64(env_or("COMPARE_ROUND_S", 2.0));
    let client = Client::from_env();
    let mut daemon_cmd = pinning.server_command(daemon_bin);
    daemon_cmd
        .args(["run", "--listen", "127.0.0.1:0"])
        .env("RUST_LOG", "warn,crane_planner::daemon=info")
        .env("CRANE_PLANNER__SERVER__MAX_CONNECTIONS", "64");
    let daemon = Proc::spawn(daemon_cmd, true);
    let me = std::env::current_exe().expect("bench binary");
    let mut plain_cmd = pinning.server_command(me.to_str().expect("bench path"));
    plain_cmd.arg(PLAIN_SERVER_ARG);
    let plain = Proc::spawn(plain_cmd, false);
    // The daemon's own background CPU (control thread at 10 ms), for reference.
    let idle0 = daemon.cpu_us();
    std::thread::sleep(Duration::from_secs(1));
    let idle_us_per_s = daemon.cpu_us().saturating_sub(idle0);
    let load_before = load_average();
    // The client runs on its own thread, pinned; this thread only waits.
    let mut tallies: Vec<[Tally; 2]> = std::thread::scope(|scope| {
        scope
            .spawn(|| {
                pinning.pin_client_thread();
                let rt = client.runtime();
                let mut tallies: Vec<[Tally; 2]> =
                    conns.iter().map(|_| Default::default()).collect();
                for r in 0..rounds {
                    for (i, &n) in conns.iter().enumerate() {
                        // Alternate which server goes first, so neither always follows the other.
                        let order = if r % 2 == 0 { [0, 1] } else { [1, 0] };
                        for s in order {
                            let server = if s == 0 { &daemon } else { &plain };
                            rt.block_on(round(server, client, n, dur, &mut tallies[i][s]));
                        }
                    }
                }
                tallies
            })
            .join()
            .expect("load client thread")
    });
    println!(
        "\n## Daemon vs plain tokio-modbus (FC3 × {QUANTITY} registers, {rounds} interleaved rounds × {:.1} s; load client: {}; {}; daemon idle CPU {idle_us_per_s} µs/s; load average {load_before} before, {} after)\n",
        dur.as_secs_f64(),
        client.name(),
        pinning.describe(),
        load_average()
    );
    println!("| connections | server | requests | req/s | CPU µs/request | p50 µs | p99 µs | errors | daemon/plain req/s: median of round pairs (min–max) | ratio of totals |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut headline = Vec::new();
    for (i, &n) in conns.iter().enumerate() {
        let ratio = tallies[i][0].rps() / tallies[i][1].rps().max(1e-9);
        let (median, range) = round_ratios(&tallies[i][0].round_rps, &tallies[i][1].round_rps);
        headline.push(format!("{n} conn {median:.3}×"));
        for (s, name) in ["daemon", "plain tokio-modbus"].iter().enumerate() {
            let t = &mut tallies[i][s];
            let (p50, p99) = (t.quantile(0.5), t.quantile(0.99));
            let (per_round, ratio) = if s == 0 {
                (format!("**{median:.2}×** {range}"), format!("{ratio:.2}×"))
            } else {
                (String::new(), String::new())
            };
            println!(
                "| {n} | {name} | {} | {:.0} | {:.1} | {p50} | {p99} | {} | {per_round} | {ratio} |",
                t.requests,
                t.rps(),
                t.cpu_per_request(),
                t.errors,
            );
        }
    }
    println!(
        "\nheadline (median of round-pair ratios): {}",
        headline.join(", ")
    );
}

/// Daemon/plain ratio of each round pair (run back to back, so under the
/// same machine load): the median, and the range as "(min–max)". Load that
/// drifts between pairs moves the ratio of the totals; a disturbed pair moves
/// the median little.
fn round_ratios(daemon: &[f64], plain: &[f64]) -> (f64, String) {
    let mut r: Vec<f64> = daemon
        .iter()
        .zip(plain)
        .map(|(d, p)| d / p.max(1e-9))
        .collect();
    if r.is_empty() {
        return (f64::NAN, String::new());
    }
    r.sort_by(f64::total_cmp);
    let n = r.len();
    let median = if n % 2 == 1 {
        r[n / 2]
    } else {
        0.5 * (r[n / 2 - 1] + r[n / 2])
    };
    (median, format!("({:.2}–{:.2})", r[0], r[n - 1]))
}

/// The 1-minute load average (`/proc/loadavg`), for the record.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(String::from))
        .unwrap_or_else(|| "?".into())
}
