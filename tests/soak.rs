//! The fault soak of issue 23 (docs/RELIABILITY.md, "Fault soak"): the release
//! daemon, crane-sim as the PLC and crane, moves about every 20 s on both axes,
//! 16 readers polling the whole map, while the test repeatedly
//! (a) kills the PLC's connection (a short kill the PLC reconnects through at
//!     once, and a long one that holds it down for 1.5 s),
//! (b) SIGSTOPs the daemon for 300 ms,
//! (c) fills the state directory's disk (a 1 MiB tmpfs, when it can be
//!     mounted; else the directory is made read-only with chmod),
//! (d) replays every frame of the fuzz corpus (`frame`, `request`) on side
//!     connections.
//! At the end it prints a report and asserts what issue 23 asks: every move
//! arrived or ended in a documented fault, no unexpected fault, the learned
//! state intact (the file parses, matches what the daemon has learned, and a
//! restarted daemon loads it), RSS growth ≤ 1 MB.
//!
//! ```sh
//! cargo build --release --workspace
//! SOAK_S=3600 cargo test --release --test soak -- --ignored --nocapture
//! ```
//! `SOAK_S` (default 3600) is the length of the move script, s. crane-sim
//! connects through a TCP proxy of the test's (so the test can kill the PLC's
//! connection); the proxy connects to the daemon from 127.0.0.2, the only
//! address in `server.writers`, so the readers and the fuzz frames (from
//! 127.0.0.1) can never write.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use crane_planner::learning::{AxisRestore, StateFile};
use crane_testkit::console::try_request;
use crane_testkit::daemon::{words_f32, Map};
use crane_testkit::rig::connect_from;
use serde_json::Value;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::task::JoinHandle;
use tokio_modbus::prelude::*;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// The PLC's address (the proxy's upstream side): the only writer.
const PLC: [u8; 4] = [127, 0, 0, 2];
const LOCAL: [u8; 4] = [127, 0, 0, 1];
const READERS: usize = 16;
const READER_PERIOD: Duration = Duration::from_millis(50);
const AXES: [&str; 2] = ["bridge", "trolley"];
/// One move per axis per slot, targets cycling (m).
const SLOT_S: f64 = 20.0;
const TARGETS: [[f64; 3]; 2] = [[9.0, 6.0, 3.0], [8.0, 5.0, 2.0]];
/// After the trolley's move came to rest, before the next slot.
const SLOT_WAIT_S: f64 = 9.0;
/// One round of injections.
const ROUND_S: f64 = 60.0;
/// No injection this close to the end of the script: the last moves are
/// undisturbed and write the learned state on a writable disk.
const QUIET_END_S: f64 = 35.0;
/// RSS "start": after the first round (every connection open, every
/// injection done once) and once the console's move history is full (it keeps
/// the last `MOVES_KEPT` moves, each with its trace: ≈ 30 kB a move until then).
const WARM_S: f64 = 60.0;
const MOVES_KEPT: f64 = crane_planner::http::MOVES_KEPT as f64;
const STOP_FOR: Duration = Duration::from_millis(300);
const LONG_DOWN: Duration = Duration::from_millis(1500);
const TMPFS_SIZE: &str = "1m";
const RSS_GROWTH_MAX_KB: i64 = 1024;
/// A fault 1 (heartbeat lost) this long after a link/daemon injection is its effect.
const HEARTBEAT_EFFECT_S: f64 = 4.0;

// ---------------------------------------------------------------- scenario

fn scenario_toml(slots: usize, timeout_s: f64) -> String {
    let mut s = format!(
        "name = \"soak\"\n\
         description = \"issue 23 fault soak: a move per axis about every {SLOT_S} s\"\n\
         seed = 23\nrope_length_m = 4.0\ntimeout_s = {timeout_s}\nsettle_s = 1.0\n\n\
         [axes.bridge]\ninitial_position_m = 3.0\n\n[axes.trolley]\ninitial_position_m = 2.0\n"
    );
    for i in 0..slots {
        for axis in AXES {
            s.push_str(&format!(
                "\n[[steps]]\nkind = \"reset\"\naxis = \"{axis}\"\n"
            ));
        }
        for (a, axis) in AXES.iter().enumerate() {
            let wait = a == AXES.len() - 1;
            s.push_str(&format!(
                "\n[[steps]]\nkind = \"move\"\naxis = \"{axis}\"\ntarget_m = {:.1}\nwait = {wait}\n",
                TARGETS[a][i % 3]
            ));
        }
        s.push_str(&format!(
            "\n[[steps]]\nkind = \"wait\"\nwait_s = {SLOT_WAIT_S}\n"
        ));
    }
    s
}

// ---------------------------------------------------------------- the state directory

/// The daemon's state directory, and how (c) is injected on it.
struct StateDir {
    path: PathBuf,
    tmpfs: bool,
}

impl StateDir {
    fn new(path: PathBuf) -> StateDir {
        std::fs::create_dir_all(&path).unwrap();
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o"])
            .arg(format!("size={TMPFS_SIZE},mode=0755"))
            .arg("tmpfs")
            .arg(&path)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        StateDir {
            path,
            tmpfs: mounted,
        }
    }

    fn how(&self) -> String {
        if self.tmpfs {
            format!("disk full: a tmpfs of size={TMPFS_SIZE} filled by a filler file")
        } else {
            "read-only: chmod 0555 on the state directory (no tmpfs could be mounted)".into()
        }
    }

    fn filler(&self) -> PathBuf {
        self.path.join("filler")
    }

    /// Fill the disk (or make it read-only); whether a write now fails.
    fn break_it(&self) -> bool {
        if self.tmpfs {
            use std::io::Write;
            let mut f = std::fs::File::create(self.filler()).unwrap();
            let block = vec![0u8; 4096];
            while f.write_all(&block).is_ok() {}
            let _ = f.flush();
        } else {
            set_mode(&self.path, 0o555);
        }
        let probe = self.path.join("probe");
        let ok = std::fs::write(&probe, vec![0u8; 8192]).is_ok();
        let _ = std::fs::remove_file(&probe);
        !ok
    }

    fn restore(&self) {
        if self.tmpfs {
            let _ = std::fs::remove_file(self.filler());
        } else {
            set_mode(&self.path, 0o755);
        }
    }
}

fn set_mode(p: &Path, mode: u32) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
}

impl Drop for StateDir {
    fn drop(&mut self) {
        self.restore();
        if self.tmpfs {
            let _ = Command::new("umount").arg(&self.path).status();
        }
    }
}

// ---------------------------------------------------------------- the daemon

struct Daemon {
    child: Child,
    modbus: SocketAddr,
    http: Option<SocketAddr>,
    log: Arc<Mutex<Vec<String>>>,
}

fn after(line: &str, marker: &str, end: &[char]) -> Option<SocketAddr> {
    let rest = line.split(marker).nth(1)?;
    let token: String = rest.chars().take_while(|c| !end.contains(c)).collect();
    token.trim().parse().ok()
}

impl Daemon {
    fn start(config: &Path, http: bool) -> Daemon {
        let mut cmd = Command::new(BIN);
        cmd.args(["run", "--listen", "127.0.0.1:0", "--http"])
            .arg(if http { "127.0.0.1:0" } else { "" })
            .arg("--config")
            .arg(config)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let mut child = cmd.spawn().expect("start crane-planner");
        let stderr = child.stderr.take().unwrap();
        let log = Arc::new(Mutex::new(Vec::new()));
        let (tx, rx) = mpsc::channel();
        {
            let log = log.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                    let _ = tx.send(line.clone());
                    log.lock().unwrap().push(line);
                }
            });
        }
        let (mut modbus, mut console) = (None, None);
        while modbus.is_none() || (http && console.is_none()) {
            let line = rx
                .recv_timeout(Duration::from_secs(20))
                .expect("daemon did not log its addresses");
            modbus = modbus.or_else(|| after(&line, "listening on ", &[' ']));
            console = console.or_else(|| after(&line, "console at http://", &['/']));
        }
        Daemon {
            child,
            modbus: modbus.unwrap(),
            http: console,
            log,
        }
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn signal(&self, sig: rustix::process::Signal) {
        let pid = rustix::process::Pid::from_raw(self.pid() as i32).unwrap();
        rustix::process::kill_process(pid, sig).unwrap();
    }

    fn log(&self) -> Vec<String> {
        self.log.lock().unwrap().clone()
    }

    /// SIGTERM, wait for the exit (≤ 30 s).
    fn terminate(&mut self) -> std::process::ExitStatus {
        self.signal(rustix::process::Signal::CONT);
        self.signal(rustix::process::Signal::TERM);
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                // The log thread drains the pipe after the exit.
                std::thread::sleep(Duration::from_millis(200));
                return st;
            }
            assert!(Instant::now() < deadline, "daemon did not exit");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn metrics(&self) -> String {
        self.http
            .and_then(|h| try_request(h, "GET", "/metrics").ok())
            .map(|(_, body)| body)
            .unwrap_or_default()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn rss_kb(pid: u32) -> i64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(-1)
}

fn renice(pid: u32, prio: i32) -> bool {
    rustix::process::Pid::from_raw(pid as i32)
        .is_some_and(|p| rustix::process::setpriority_process(Some(p), prio).is_ok())
}

// ---------------------------------------------------------------- the PLC's link (a proxy)

/// One relayed connection: the task, and duplicates of both sockets (to reset them).
struct Relay {
    task: JoinHandle<()>,
    sockets: [std::net::TcpStream; 2],
}

#[derive(Default)]
struct ProxyState {
    relays: Vec<Relay>,
    /// Connections are reset at accept until then (the long kill).
    down_until: Option<Instant>,
    relayed: u64,
    refused: u64,
    /// When the last relayed connection came up.
    last_up: Option<Instant>,
}

struct Proxy {
    addr: SocketAddr,
    state: Arc<Mutex<ProxyState>>,
    accept: JoinHandle<()>,
}

fn dup(s: &tokio::net::TcpStream) -> std::net::TcpStream {
    use std::os::fd::AsFd;
    std::net::TcpStream::from(s.as_fd().try_clone_to_owned().unwrap())
}

/// Close with RST (SO_LINGER 0), as a cut cable or a rebooted switch looks to a peer.
fn reset(s: std::net::TcpStream) {
    let _ = socket2::SockRef::from(&s).set_linger(Some(Duration::ZERO));
    drop(s);
}

impl Proxy {
    async fn start(daemon: SocketAddr) -> Proxy {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let state = Arc::new(Mutex::new(ProxyState::default()));
        let st = state.clone();
        let accept = tokio::spawn(async move {
            loop {
                let Ok((mut client, _)) = listener.accept().await else {
                    continue;
                };
                let down = st
                    .lock()
                    .unwrap()
                    .down_until
                    .is_some_and(|u| Instant::now() < u);
                if down {
                    st.lock().unwrap().refused += 1;
                    reset(dup(&client));
                    continue;
                }
                let Ok(mut upstream) = connect_from(IpAddr::from(PLC), daemon).await else {
                    continue;
                };
                let _ = client.set_nodelay(true);
                let _ = upstream.set_nodelay(true);
                let sockets = [dup(&client), dup(&upstream)];
                let task = tokio::spawn(async move {
                    let _ = tokio::io::copy_bidirectional(&mut client, &mut upstream).await;
                });
                let mut s = st.lock().unwrap();
                s.relayed += 1;
                s.last_up = Some(Instant::now());
                s.relays.retain(|r| !r.task.is_finished());
                s.relays.push(Relay { task, sockets });
            }
        });
        Proxy {
            addr,
            state,
            accept,
        }
    }

    /// Reset every relayed connection; refuse new ones for `down`.
    fn kill(&self, down: Duration) -> usize {
        let mut s = self.state.lock().unwrap();
        if !down.is_zero() {
            s.down_until = Some(Instant::now() + down);
        }
        let relays = std::mem::take(&mut s.relays);
        let n = relays.iter().filter(|r| !r.task.is_finished()).count();
        for r in relays {
            r.task.abort();
            for sock in r.sockets {
                reset(sock);
            }
        }
        n
    }

    fn last_up(&self) -> Option<Instant> {
        self.state.lock().unwrap().last_up
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.accept.abort();
        self.kill(Duration::ZERO);
    }
}

// ---------------------------------------------------------------- readers and the monitor

#[derive(Debug, Default, Clone, Copy)]
struct ReaderTally {
    reads: u64,
    errors: u64,
    connects: u64,
}

/// What reader 0 watches in every read.
#[derive(Debug, Default)]
struct Monitor {
    /// First change of a `command_ack`: the scenario's first command.
    t0: Option<Instant>,
    acks: Option<[u16; 2]>,
    learned_moves: [u16; 2],
    learned_delay_s: [f32; 2],
    /// A `learned_moves` that went down (learned state lost while running).
    decreases: Vec<String>,
    faults: [u16; 2],
    /// Fault onsets as the reader saw them: (wall, axis, code).
    onsets: Vec<(Instant, usize, u16)>,
}

struct Fields {
    lo: u16,
    n: u16,
    ack: [u16; 2],
    fault: [u16; 2],
    moves: [u16; 2],
    delay: [u16; 2],
}

impl Fields {
    fn new(map: &Map) -> Fields {
        let (lo, hi) = map.span();
        assert!(hi - lo <= 125, "the map does not fit one FC3");
        let a = |f: &str| AXES.map(|x| map.addr(&format!("{x}.{f}")) - lo);
        Fields {
            lo,
            n: hi - lo,
            ack: a("command_ack"),
            fault: a("fault"),
            moves: a("learned_moves"),
            delay: a("learned_delay_s"),
        }
    }
}

fn observe(m: &mut Monitor, f: &Fields, w: &[u16]) {
    let now = Instant::now();
    let acks = f.ack.map(|i| w[usize::from(i)]);
    match m.acks {
        None => m.acks = Some(acks),
        Some(a) if a != acks && m.t0.is_none() => m.t0 = Some(now),
        _ => {}
    }
    for i in 0..2 {
        let moves = w[usize::from(f.moves[i])];
        if moves < m.learned_moves[i] {
            m.decreases.push(format!(
                "{}: learned_moves {} → {moves}",
                AXES[i], m.learned_moves[i]
            ));
        }
        m.learned_moves[i] = moves;
        let d = usize::from(f.delay[i]);
        m.learned_delay_s[i] = words_f32(&w[d..d + 2]);
        let fault = w[usize::from(f.fault[i])];
        if fault != 0 && fault != m.faults[i] {
            m.onsets.push((now, i, fault));
        }
        m.faults[i] = fault;
    }
}

async fn reader(
    daemon: SocketAddr,
    f: Arc<Fields>,
    monitor: Option<Arc<Mutex<Monitor>>>,
    stop: Arc<AtomicBool>,
) -> ReaderTally {
    let mut t = ReaderTally::default();
    let mut ctx = None;
    let mut tick = tokio::time::interval(READER_PERIOD);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    while !stop.load(Ordering::Relaxed) {
        tick.tick().await;
        if ctx.is_none() {
            let c = tokio::time::timeout(
                Duration::from_secs(1),
                crane_testkit::rig::modbus_from(IpAddr::from(LOCAL), daemon),
            )
            .await;
            match c {
                Ok(Ok(c)) => {
                    t.connects += 1;
                    ctx = Some(c);
                }
                _ => {
                    t.errors += 1;
                    continue;
                }
            }
        }
        let Some(c) = ctx.as_mut() else { continue };
        let r = tokio::time::timeout(Duration::from_secs(1), c.read_holding_registers(f.lo, f.n));
        match r.await {
            Ok(Ok(Ok(words))) => {
                t.reads += 1;
                if let Some(m) = &monitor {
                    observe(&mut m.lock().unwrap(), &f, &words);
                }
            }
            _ => {
                t.errors += 1;
                ctx = None;
            }
        }
    }
    t
}

// ---------------------------------------------------------------- the fuzz corpus

/// Every kept input of the `frame` target, and those of `request` without their flag byte.
fn corpus_frames() -> Vec<Vec<u8>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus");
    let mut out = Vec::new();
    for (target, skip) in [("frame", 0), ("request", 1)] {
        let mut files: Vec<PathBuf> = std::fs::read_dir(root.join(target))
            .unwrap()
            .filter_map(Result::ok)
            .map(|e| e.path())
            .collect();
        files.sort();
        for p in files {
            let data = std::fs::read(&p).unwrap();
            if data.len() > skip {
                out.push(data[skip..].to_vec());
            }
        }
    }
    out
}

#[derive(Debug, Default)]
struct FuzzTally {
    passes: AtomicU64,
    frames: AtomicU64,
    answered: AtomicU64,
    closed_by_daemon: AtomicU64,
}

/// Each frame on a fresh connection from a reader's address: write it, read
/// what comes back for 50 ms (or until the daemon closes), close.
async fn fuzz(daemon: SocketAddr, frames: Vec<Vec<u8>>, t: Arc<FuzzTally>, stop: Arc<AtomicBool>) {
    let mut buf = vec![0u8; 512];
    while !stop.load(Ordering::Relaxed) {
        for fr in &frames {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            if let Ok(mut s) = connect_from(IpAddr::from(LOCAL), daemon).await {
                if s.write_all(fr).await.is_ok() {
                    t.frames.fetch_add(1, Ordering::Relaxed);
                    let mut got = false;
                    loop {
                        match tokio::time::timeout(Duration::from_millis(50), s.read(&mut buf))
                            .await
                        {
                            Ok(Ok(0)) | Ok(Err(_)) => {
                                t.closed_by_daemon.fetch_add(1, Ordering::Relaxed);
                                break;
                            }
                            Ok(Ok(_)) => got = true,
                            Err(_) => break,
                        }
                    }
                    if got {
                        t.answered.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        t.passes.fetch_add(1, Ordering::Relaxed);
    }
}

// ---------------------------------------------------------------- injections

#[derive(Debug, Clone, Copy, PartialEq)]
enum Inject {
    KillShort,
    KillLong,
    Stop,
    DiskBreak,
    DiskRestore,
}

/// The schedule on the script's clock (s from its first command).
fn schedule(end_s: f64) -> Vec<(f64, Inject)> {
    let mut v = Vec::new();
    let mut r = 0usize;
    loop {
        let base = r as f64 * ROUND_S;
        let ev = [
            (base + 3.0 + (r % 5) as f64 * 1.5, Inject::KillShort),
            (base + 8.0, Inject::DiskBreak),
            (base + 23.0 + (r % 4) as f64 * 2.0, Inject::Stop),
            (base + 26.0, Inject::DiskRestore),
            (base + 43.0 + (r % 3) as f64 * 2.0, Inject::KillLong),
        ];
        let last = end_s - QUIET_END_S;
        // A break only with its restore: the last moves write the learned state.
        let restored = ev
            .iter()
            .any(|(t, i)| *i == Inject::DiskRestore && *t < last);
        let mut any = false;
        for (t, i) in ev {
            if t < last && (restored || i != Inject::DiskBreak) {
                v.push((t, i));
                any = true;
            }
        }
        if !any {
            break;
        }
        r += 1;
    }
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

#[derive(Debug, Clone)]
struct Done {
    /// On the script's clock.
    t_s: f64,
    what: Inject,
    /// Kills: connections reset; disk: whether a write failed afterwards.
    detail: String,
    /// Kills: until the PLC's link was relayed again, s.
    gap_s: Option<f64>,
}

// ---------------------------------------------------------------- the report of crane-sim

#[derive(Debug, Clone)]
struct MoveOutcome {
    axis: usize,
    t_s: f64,
    target_m: f64,
    /// "arrived", "faulted", "refused", "not acknowledged", or another final stage.
    outcome: String,
    code: Option<u16>,
    error_mm: Option<f64>,
    expected: bool,
    why: String,
}

fn heartbeat_injection(done: &[Done], t: f64, after_s: f64) -> Option<&Done> {
    done.iter().find(|d| {
        let hits = match d.what {
            Inject::KillLong | Inject::Stop => true,
            // A short kill the PLC could not get through at once.
            Inject::KillShort => d.gap_s.is_some_and(|g| g >= 0.4),
            _ => false,
        };
        hits && t >= d.t_s && t - d.t_s <= after_s
    })
}

fn link_injection(done: &[Done], t: f64) -> Option<&Done> {
    done.iter().find(|d| {
        matches!(d.what, Inject::KillLong | Inject::KillShort | Inject::Stop)
            && t >= d.t_s - 0.5
            && t - d.t_s <= HEARTBEAT_EFFECT_S
    })
}

fn describe(d: &Done) -> String {
    format!("{:?} at {:.1} s", d.what, d.t_s)
}

/// Fault events of crane-sim's report: (t_s, axis, code).
fn fault_events(report: &Value) -> Vec<(f64, usize, u16)> {
    let mut v = Vec::new();
    for e in report["events"].as_array().into_iter().flatten() {
        let what = e["what"].as_str().unwrap_or("");
        let t = e["t_s"].as_f64().unwrap_or(0.0);
        for (i, a) in AXES.iter().enumerate() {
            if let Some(rest) = what.strip_prefix(&format!("{a}: fault ")) {
                if let Some(code) = rest.split_whitespace().next().and_then(|c| c.parse().ok()) {
                    v.push((t, i, code));
                }
            }
        }
    }
    v
}

/// Classify each fault onset: (t_s, axis, code, expected, why).
fn classify_faults(
    faults: &[(f64, usize, u16)],
    done: &[Done],
) -> Vec<(f64, usize, u16, bool, String)> {
    faults
        .iter()
        .map(|&(t, a, code)| {
            let (ok, why) = match (code, heartbeat_injection(done, t, HEARTBEAT_EFFECT_S)) {
                (1, Some(d)) => (true, format!("heartbeat lost after {}", describe(d))),
                (1, None) => (false, "heartbeat lost with no link injection before".into()),
                (_, d) => (
                    false,
                    format!(
                        "fault {code}{}",
                        d.map(|d| format!(" near {}", describe(d)))
                            .unwrap_or_default()
                    ),
                ),
            };
            (t, a, code, ok, why)
        })
        .collect()
}

fn classify_moves(
    report: &Value,
    faults: &[(f64, usize, u16, bool, String)],
    done: &[Done],
) -> Vec<MoveOutcome> {
    let mut out = Vec::new();
    for (ai, name) in AXES.iter().enumerate() {
        let axis = report["axes"]
            .as_array()
            .and_then(|a| a.iter().find(|x| x["axis"] == *name))
            .unwrap_or_else(|| panic!("no axis {name} in the report"));
        let records: Vec<&Value> = axis["moves"].as_array().into_iter().flatten().collect();
        let commands: Vec<&Value> = axis["commands"].as_array().into_iter().flatten().collect();
        let mut accepted = 0usize;
        for (ci, c) in commands.iter().enumerate() {
            if c["command"].as_u64() != Some(1) {
                continue;
            }
            let t = c["t_s"].as_f64().unwrap_or(0.0);
            let target = c["target_m"].as_f64().unwrap_or(f64::NAN);
            let result = c["result"].as_u64().map(|r| r as u16);
            // The fault latched on this axis when the move was issued (its reset refused).
            let latched = faults
                .iter()
                .rev()
                .find(|f| f.1 == ai && f.0 <= t)
                .filter(|_| {
                    ci > 0
                        && commands[ci - 1]["command"].as_u64() == Some(3)
                        && commands[ci - 1]["result"].as_u64() != Some(0)
                });
            let mut m = MoveOutcome {
                axis: ai,
                t_s: t,
                target_m: target,
                outcome: String::new(),
                code: None,
                error_mm: None,
                expected: false,
                why: String::new(),
            };
            match result {
                Some(0) => {
                    let rec = records.get(accepted);
                    accepted += 1;
                    let Some(rec) = rec else {
                        m.outcome = "never came to rest".into();
                        m.why = "no record of its end".into();
                        out.push(m);
                        continue;
                    };
                    let stage = rec["final_stage"].as_u64().unwrap_or(0);
                    let end = t + rec["time_s"].as_f64().unwrap_or(0.0);
                    m.error_mm = rec["error_mm"].as_f64();
                    match stage {
                        6 => {
                            m.outcome = "arrived".into();
                            m.expected = true;
                        }
                        8 => {
                            m.outcome = "faulted".into();
                            let f = faults
                                .iter()
                                .find(|f| f.1 == ai && f.0 >= t - 0.05 && f.0 <= end + 0.1);
                            m.code = f.map(|f| f.2);
                            m.expected = f.is_some_and(|f| f.3);
                            m.why = f.map(|f| f.4.clone()).unwrap_or("no fault seen".into());
                        }
                        s => {
                            m.outcome = format!("at rest in stage {s}");
                            m.why = "neither arrived nor faulted".into();
                        }
                    }
                }
                Some(code) => {
                    m.outcome = "refused".into();
                    m.code = Some(code);
                    if let Some(f) = latched.filter(|f| f.2 == code) {
                        m.expected = f.3;
                        m.why = format!("fault {code} still latched ({})", f.4);
                    } else if code == 1 {
                        let d = heartbeat_injection(done, t, HEARTBEAT_EFFECT_S);
                        m.expected = d.is_some();
                        m.why = d
                            .map(|d| format!("heartbeat not alive after {}", describe(d)))
                            .unwrap_or("heartbeat not alive, no injection".into());
                    } else if code == 7 {
                        let d = link_injection(done, t);
                        m.expected = d.is_some();
                        m.why = d
                            .map(|d| {
                                format!("seq changed as the link came up after {}", describe(d))
                            })
                            .unwrap_or("not run, no link injection".into());
                    } else {
                        m.why = format!("refused with {code}");
                    }
                }
                None => {
                    m.outcome = "not acknowledged".into();
                    let d = link_injection(done, t);
                    m.expected = d.is_some();
                    m.why = d
                        .map(|d| format!("link down after {}", describe(d)))
                        .unwrap_or("no ack, no link injection".into());
                }
            }
            out.push(m);
        }
    }
    out
}

// ---------------------------------------------------------------- metrics

/// p99 of the `crane_cycle_lateness_seconds` histogram: the upper edge of its bucket, s.
fn lateness_p99_bucket(metrics: &str) -> Option<(String, f64)> {
    let mut buckets: Vec<(String, f64)> = Vec::new();
    for l in metrics.lines() {
        if let Some(rest) = l.strip_prefix("crane_cycle_lateness_seconds_bucket{le=\"") {
            let (le, count) = rest.split_once("\"}")?;
            buckets.push((le.to_string(), count.trim().parse().ok()?));
        }
    }
    let total = buckets.last()?.1;
    buckets
        .into_iter()
        .find(|(_, c)| *c >= 0.99 * total)
        .map(|(le, _)| (le, total))
}

/// `crane_faults_total` per (axis, code) with a non-zero count.
fn faults_total(metrics: &str) -> BTreeMap<String, u64> {
    metrics
        .lines()
        .filter(|l| l.starts_with("crane_faults_total{"))
        .filter_map(|l| {
            let (labels, v) = l.rsplit_once(' ')?;
            let v: u64 = v.parse().ok()?;
            (v > 0).then(|| {
                (
                    labels.trim_start_matches("crane_faults_total").to_string(),
                    v,
                )
            })
        })
        .collect()
}

/// The sum of every series of `name`.
fn sum_of(metrics: &str, name: &str) -> f64 {
    metrics
        .lines()
        .filter(|l| l.starts_with(name) && l[name.len()..].starts_with([' ', '{']))
        .filter_map(|l| l.rsplit_once(' ')?.1.parse::<f64>().ok())
        .sum()
}

fn metric(metrics: &str, name: &str) -> Option<f64> {
    metrics
        .lines()
        .find(|l| l.starts_with(name) && l[name.len()..].starts_with([' ', '{']))
        .and_then(|l| l.rsplit_once(' '))
        .and_then(|(_, v)| v.parse().ok())
}

fn field_of(line: &str, key: &str) -> Option<u64> {
    let rest = line.split(&format!("{key}=")).nth(1)?;
    rest.chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .ok()
}

// ---------------------------------------------------------------- the soak

fn config(dir: &Path, scenario: &Path, state: &Path) -> PathBuf {
    let out = dir.join("crane.toml");
    let st = Command::new(BIN.sim())
        .args(["commission", "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .status()
        .expect("run crane-sim commission");
    assert!(st.success(), "crane-sim commission failed");
    let mut t: toml::Table = std::fs::read_to_string(&out).unwrap().parse().unwrap();
    let server = t
        .entry("server")
        .or_insert_with(|| toml::Value::Table(Default::default()))
        .as_table_mut()
        .unwrap();
    server.insert("writers".into(), toml::Value::from(vec!["127.0.0.2/32"]));
    server.insert("max_connections".into(), toml::Value::from(32i64));
    let learning = t
        .entry("learning")
        .or_insert_with(|| toml::Value::Table(Default::default()))
        .as_table_mut()
        .unwrap();
    learning.insert(
        "state_dir".into(),
        toml::Value::from(state.to_str().unwrap()),
    );
    std::fs::write(&out, toml::to_string(&t).unwrap()).unwrap();
    out
}

/// The learned registers of a daemon (one FC3 from 127.0.0.1).
async fn learned(addr: SocketAddr, f: &Fields) -> ([u16; 2], [f32; 2]) {
    let mut ctx = crane_testkit::rig::modbus_from(IpAddr::from(LOCAL), addr)
        .await
        .unwrap();
    let w = ctx
        .read_holding_registers(f.lo, f.n)
        .await
        .unwrap()
        .unwrap();
    let d = |i: usize| {
        let a = usize::from(f.delay[i]);
        words_f32(&w[a..a + 2])
    };
    (f.moves.map(|i| w[usize::from(i)]), [d(0), d(1)])
}

#[test]
#[ignore = "the fault soak: SOAK_S seconds (default 3600) with the release build; see the file's header"]
fn fault_soak() {
    let soak_s: f64 = std::env::var("SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3600.0);
    let slots = (soak_s / SLOT_S).round().max(3.0) as usize;
    let script_s = slots as f64 * SLOT_S;
    let dir = tempfile::tempdir().unwrap();
    let state = StateDir::new(dir.path().join("state"));
    let scenario = dir.path().join("soak.toml");
    std::fs::write(&scenario, scenario_toml(slots, script_s * 1.5 + 120.0)).unwrap();
    let cfg_path = config(dir.path(), &scenario, &state.path);
    let cfg_text = std::fs::read_to_string(&cfg_path).unwrap();
    let cfg = crane_core::config::from_toml_str(&cfg_text).expect("the soak's config");
    let map = Map::from_binary(BIN, Some(&cfg_path));
    let fields = Arc::new(Fields::new(&map));
    let frames = corpus_frames();

    let mut d = Daemon::start(&cfg_path, true);
    let pid = d.pid();
    let daemon_niced = renice(pid, -5);
    let rss_spawn = rss_kb(pid);
    eprintln!(
        "soak: {slots} slots of ~{SLOT_S} s, daemon pid {pid} on {}, state dir {} ({}), {} fuzz frames",
        d.modbus,
        state.path.display(),
        state.how(),
        frames.len()
    );

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let monitor = Arc::new(Mutex::new(Monitor::default()));
    let fuzz_tally = Arc::new(FuzzTally::default());
    let mut done: Vec<Done> = Vec::new();
    let mut rss: Vec<(f64, i64)> = Vec::new();
    let mut sim_niced = false;

    let state_how = state.how();
    let (sim_out, tallies, metrics_warm, metrics_end, disk_failed, t0, sim_end_s) =
        rt.block_on(async {
            let proxy = Proxy::start(d.modbus).await;
            let readers: Vec<_> = (0..READERS)
                .map(|i| {
                    tokio::spawn(reader(
                        d.modbus,
                        fields.clone(),
                        (i == 0).then(|| monitor.clone()),
                        stop.clone(),
                    ))
                })
                .collect();
            let fuzzer = tokio::spawn(fuzz(d.modbus, frames, fuzz_tally.clone(), stop.clone()));

            // crane-sim, the PLC and the crane, through the proxy.
            let sim = Command::new(BIN.sim())
                .args(["run", "--quiet", "--json", "--connect"])
                .arg(proxy.addr.to_string())
                .arg("--config")
                .arg(&cfg_path)
                .arg("--scenario")
                .arg(&scenario)
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .expect("start crane-sim");
            sim_niced = renice(sim.id(), -10);
            let (tx, rx) = mpsc::channel::<Output>();
            std::thread::spawn(move || {
                let _ = tx.send(sim.wait_with_output().expect("crane-sim"));
            });

            // The script's clock: its first command.
            let started = Instant::now();
            let t0 = loop {
                if let Some(t) = monitor.lock().unwrap().t0 {
                    break t;
                }
                assert!(
                    started.elapsed() < Duration::from_secs(60),
                    "crane-sim never issued a command"
                );
                tokio::time::sleep(Duration::from_millis(5)).await;
            };
            let at = |s: f64| t0 + Duration::from_secs_f64(s.max(0.0));
            let since = |i: Instant| i.saturating_duration_since(t0).as_secs_f64();

            let mut sim_out = None;
            let mut metrics_warm = None;
            let mut fallback_warm = None;
            let mut next_rss = 0.0;
            let mut disk_failed = 0u32;
            let mut sim_end_s = 0.0;
            let mut plan = schedule(script_s).into_iter().peekable();
            let mut pending_gap: Vec<usize> = Vec::new();
            while sim_out.is_none() {
                let now_s = since(Instant::now());
                if now_s >= next_rss {
                    let kb = rss_kb(pid);
                    rss.push((now_s, kb));
                    next_rss += 10.0;
                    if now_s >= WARM_S {
                        let m = d.metrics();
                        let finished = sum_of(&m, "crane_moves_total");
                        if fallback_warm.is_none() {
                            fallback_warm = Some((kb, m.clone(), now_s, finished));
                        }
                        if metrics_warm.is_none() && finished >= MOVES_KEPT + 2.0 {
                            metrics_warm = Some((kb, m, now_s, finished));
                        }
                    }
                }
                // Kills: when did the PLC get through again?
                if let Some(up) = proxy.last_up() {
                    pending_gap.retain(|&i| {
                        let kill = done[i].t_s;
                        let up_s = since(up);
                        if up_s > kill {
                            done[i].gap_s = Some(up_s - kill);
                            false
                        } else {
                            true
                        }
                    });
                }
                if let Some(&(t, what)) = plan.peek() {
                    if Instant::now() >= at(t) {
                        plan.next();
                        let t_s = since(Instant::now());
                        let detail = match what {
                            Inject::KillShort => format!("{} reset", proxy.kill(Duration::ZERO)),
                            Inject::KillLong => format!("{} reset", proxy.kill(LONG_DOWN)),
                            Inject::Stop => {
                                d.signal(rustix::process::Signal::STOP);
                                std::thread::sleep(STOP_FOR);
                                d.signal(rustix::process::Signal::CONT);
                                format!("{} ms", STOP_FOR.as_millis())
                            }
                            Inject::DiskBreak => {
                                let fails = state.break_it();
                                disk_failed += u32::from(fails);
                                format!("a write fails: {fails}")
                            }
                            Inject::DiskRestore => {
                                state.restore();
                                String::new()
                            }
                        };
                        if matches!(what, Inject::KillShort | Inject::KillLong) {
                            pending_gap.push(done.len());
                        }
                        done.push(Done {
                            t_s,
                            what,
                            detail,
                            gap_s: None,
                        });
                        continue;
                    }
                }
                if let Ok(o) = rx.try_recv() {
                    sim_out = Some(o);
                    sim_end_s = since(Instant::now());
                }
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            state.restore();
            // The writer thread writes the last lesson.
            tokio::time::sleep(Duration::from_secs(2)).await;
            rss.push((since(Instant::now()), rss_kb(pid)));
            let metrics_end = (rss_kb(pid), d.metrics());
            stop.store(true, Ordering::Relaxed);
            let mut tallies = Vec::new();
            for r in readers {
                tallies.push(r.await.unwrap());
            }
            let _ = fuzzer.await;
            drop(proxy);
            let history_full = metrics_warm.is_some();
            (
                sim_out.unwrap(),
                tallies,
                (metrics_warm.or(fallback_warm), history_full),
                metrics_end,
                disk_failed,
                t0,
                sim_end_s,
            )
        });

    // ---- crane-sim's report
    let report: Value = serde_json::from_slice(&sim_out.stdout).unwrap_or_else(|e| {
        panic!(
            "crane-sim: no JSON report ({e})\n{}",
            String::from_utf8_lossy(&sim_out.stderr)
        )
    });
    // The script's clock (t0 = the first ack the monitor saw) against crane-sim's:
    // its first acknowledged command.
    let t_ack_sim = report["events"]
        .as_array()
        .into_iter()
        .flatten()
        .find(|e| {
            e["what"]
                .as_str()
                .is_some_and(|w| w.contains("acknowledged"))
        })
        .and_then(|e| e["t_s"].as_f64())
        .unwrap_or(0.0);
    for x in &mut done {
        x.t_s += t_ack_sim;
    }
    let faults = classify_faults(&fault_events(&report), &done);
    let moves = classify_moves(&report, &faults, &done);

    // ---- the learned state, live and on disk
    let mon = monitor.lock().unwrap();
    let live_moves = mon.learned_moves;
    let live_delay = mon.learned_delay_s;
    let decreases = mon.decreases.clone();
    // Every onset reader 0 saw is one crane-sim saw, or the PLC gone after the script.
    let mut onsets_after_end = 0usize;
    let mut onsets_unmatched = Vec::new();
    for &(w, a, code) in &mon.onsets {
        let t = w.saturating_duration_since(t0).as_secs_f64() + t_ack_sim;
        if faults
            .iter()
            .any(|f| f.1 == a && f.2 == code && (f.0 - t).abs() <= 1.5)
        {
            continue;
        }
        if code == 1 && t >= sim_end_s + t_ack_sim - 0.5 {
            onsets_after_end += 1;
        } else {
            onsets_unmatched.push(format!("{t:.1} s {} fault {code}", AXES[a]));
        }
    }
    let onsets_seen = mon.onsets.len();
    drop(mon);
    let text = std::fs::read_to_string(state.path.join("learned.json")).unwrap_or_default();
    let file = StateFile::parse(&text);
    let file_moves: Vec<Option<u16>> = AXES
        .iter()
        .map(|a| {
            file.as_ref()
                .ok()
                .and_then(|f| f.axes.get(*a).map(|e| e.state.moves))
        })
        .collect();
    let restores: Vec<String> = match &file {
        Ok(f) => f
            .decide(&cfg.axes)
            .iter()
            .map(|r| match r {
                AxisRestore::Restore(s) => format!("restore ({} moves)", s.moves),
                AxisRestore::Missing => "missing".into(),
                AxisRestore::Discard { changed } => format!("discard ({})", changed.join(", ")),
            })
            .collect(),
        Err(e) => vec![format!("unreadable: {e}")],
    };

    // ---- stop the daemon; its own lateness figures
    let status = d.terminate();
    let log = d.log();
    let stopped = log
        .iter()
        .rev()
        .find(|l| l.contains("stopped") && l.contains("late_p99_us"));
    let late = |k: &str| stopped.and_then(|l| field_of(l, k));
    let warn_lines: Vec<&String> = log
        .iter()
        .filter(|l| l.contains(" WARN ") || l.contains(" ERROR ") || l.contains("panicked"))
        .collect();
    let mut warn_kinds: BTreeMap<String, usize> = BTreeMap::new();
    for l in &warn_lines {
        // The message: after the target's "crane_planner...: ", up to the first field.
        // up to the first field (`key=value`).
        let msg = l
            .split_once(": ")
            .map(|(_, m)| m)
            .unwrap_or(l)
            .split(' ')
            .take_while(|w| !w.contains('='))
            .collect::<Vec<_>>()
            .join(" ");
        *warn_kinds.entry(msg).or_default() += 1;
    }
    // A latched fault is logged as an error; the faults are classified above.
    let errors: Vec<&&String> = warn_lines
        .iter()
        .filter(|l| {
            (l.contains(" ERROR ") && !l.contains("fault latched")) || l.contains("panicked")
        })
        .collect();
    drop(d);

    // ---- a restarted daemon loads what the first one learned
    let mut d2 = Daemon::start(&cfg_path, false);
    std::thread::sleep(Duration::from_millis(500));
    let (moves2, delay2) = rt.block_on(learned(d2.modbus, &fields));
    d2.terminate();
    drop(d2);
    drop(state);

    // ---- the report
    let ((rss_warm, m_warm, warm_s, warm_moves), history_full) = match metrics_warm {
        (Some(w), full) => (w, full),
        (None, _) => ((-1, String::new(), 0.0, 0.0), false),
    };
    let (rss_end, m_end) = metrics_end;
    let arrived = moves.iter().filter(|m| m.outcome == "arrived").count();
    let unexpected_moves: Vec<&MoveOutcome> = moves.iter().filter(|m| !m.expected).collect();
    let unexpected_faults: Vec<_> = faults.iter().filter(|f| !f.3).collect();
    let mut by_outcome: BTreeMap<String, usize> = BTreeMap::new();
    for m in &moves {
        let k = match m.code {
            Some(c) => format!("{} {c}", m.outcome),
            None => m.outcome.clone(),
        };
        *by_outcome.entry(k).or_default() += 1;
    }
    let errs: Vec<f64> = moves
        .iter()
        .filter(|m| m.outcome == "arrived")
        .filter_map(|m| m.error_mm)
        .collect();
    let max_err = errs.iter().copied().fold(0.0, f64::max);
    let mut inj: BTreeMap<String, usize> = BTreeMap::new();
    for x in &done {
        *inj.entry(format!("{:?}", x.what)).or_default() += 1;
    }
    let gaps: Vec<f64> = done
        .iter()
        .filter(|x| x.what == Inject::KillShort)
        .filter_map(|x| x.gap_s)
        .collect();
    let long_gaps: Vec<f64> = done
        .iter()
        .filter(|x| x.what == Inject::KillLong)
        .filter_map(|x| x.gap_s)
        .collect();
    let range = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(0.0, f64::max);
        format!("{:.0}–{:.0} ms", lo * 1e3, hi * 1e3)
    };
    let reads: u64 = tallies.iter().map(|t| t.reads).sum();
    let read_errors: u64 = tallies.iter().map(|t| t.errors).sum();
    let reconnects: u64 = tallies.iter().map(|t| t.connects).sum();
    let duration = report["duration_s"].as_f64().unwrap_or(0.0);

    println!("\n==== fault soak report (SOAK_S={soak_s}) ====");
    println!(
        "script: {slots} slots, ran {:.0} s (crane-sim), crane-sim exit {:?}, passed {}, late PLC cycles {}, longest {:.0} ms",
        duration,
        sim_out.status.code(),
        report["passed"],
        report["late_cycles"],
        report["longest_cycle_s"].as_f64().unwrap_or(0.0) * 1e3
    );
    println!(
        "priorities: daemon nice -5 {}, crane-sim nice -10 {}",
        if daemon_niced { "set" } else { "NOT set" },
        if sim_niced { "set" } else { "NOT set" }
    );
    println!("crane-sim failures: {}", report["failures"]);
    println!("injections: {inj:?}");
    for x in &done {
        println!(
            "  {:7.1} s {:11} {}{}",
            x.t_s,
            format!("{:?}", x.what),
            x.detail,
            x.gap_s
                .map(|g| format!(", PLC relayed again after {:.0} ms", g * 1e3))
                .unwrap_or_default()
        );
    }
    println!(
        "  short kills: PLC back after {}; long kills (held {} ms): back after {}",
        range(&gaps),
        LONG_DOWN.as_millis(),
        range(&long_gaps)
    );
    println!(
        "  state dir: {state_how}; a write failed after {disk_failed} of {} breaks",
        inj.get("DiskBreak").copied().unwrap_or(0)
    );
    println!(
        "  fuzz: {} passes, {} frames sent on side connections, {} answered, {} closed by the daemon",
        fuzz_tally.passes.load(Ordering::Relaxed),
        fuzz_tally.frames.load(Ordering::Relaxed),
        fuzz_tally.answered.load(Ordering::Relaxed),
        fuzz_tally.closed_by_daemon.load(Ordering::Relaxed)
    );
    println!(
        "readers: {READERS} × every {} ms: {reads} reads, {read_errors} failed (timeouts during SIGSTOP), {reconnects} connects",
        READER_PERIOD.as_millis()
    );
    println!(
        "moves: {} commanded, {arrived} arrived (max error {max_err:.1} mm), outcomes {by_outcome:?}",
        moves.len()
    );
    println!(
        "faults (crane-sim): {} onsets, {} expected, {} unexpected; reader 0 saw {onsets_seen} \
         ({onsets_after_end} after the script: the PLC gone; not seen by crane-sim: {onsets_unmatched:?}); \
         daemon crane_faults_total {:?}",
        faults.len(),
        faults.len() - unexpected_faults.len(),
        unexpected_faults.len(),
        faults_total(&m_end)
    );
    for f in &faults {
        println!(
            "  {:7.1} s {:7} fault {:2} {} — {}",
            f.0,
            AXES[f.1],
            f.2,
            if f.3 { "expected  " } else { "UNEXPECTED" },
            f.4
        );
    }
    for m in &unexpected_moves {
        println!(
            "  UNEXPECTED move {:.1} s {} → {:.1} m: {} {:?} ({})",
            m.t_s, AXES[m.axis], m.target_m, m.outcome, m.code, m.why
        );
    }
    println!(
        "learned state: live moves {live_moves:?} delay {live_delay:?}; file moves {file_moves:?}, decide {restores:?}; \
         restarted daemon moves {moves2:?} delay {delay2:?}; decreases while running {decreases:?}"
    );
    println!(
        "RSS: {rss_spawn} kB at spawn, {rss_warm} kB at {warm_s:.0} s (start: {warm_moves} moves finished, \
         console history {}), {rss_end} kB at the end: growth {} kB",
        if history_full { "full" } else { "NOT yet full: the growth includes its filling" },
        rss_end - rss_warm
    );
    println!(
        "  samples (s, kB): {:?}",
        rss.iter()
            .step_by((rss.len() / 12).max(1))
            .map(|(t, k)| (t.round() as i64, *k))
            .collect::<Vec<_>>()
    );
    println!(
        "cycle lateness (the daemon's stopped line): p50 {:?} µs, p99 {:?} µs, max {:?} µs; cycles {:?}, overruns {:?}; /metrics p99 bucket le={:?} (warm: {:?})",
        late("late_p50_us"),
        late("late_p99_us"),
        late("late_max_us"),
        late("cycles"),
        late("overruns"),
        lateness_p99_bucket(&m_end).map(|b| b.0),
        lateness_p99_bucket(&m_warm).map(|b| b.0),
    );
    println!(
        "modbus: frames rejected {:?}, exceptions {:?}",
        metric(&m_end, "crane_modbus_frames_rejected_total"),
        metric(&m_end, "crane_modbus_exceptions_total"),
    );
    println!("daemon exit: {status:?}; warnings/errors by message: {warn_kinds:#?}");
    println!("==== end of report ====\n");

    // ---- Done when (issue 23)
    assert!(
        report["started"].as_bool() == Some(true),
        "crane-sim never started"
    );
    assert!(
        moves.len() >= slots,
        "fewer moves than slots: {}",
        moves.len()
    );
    assert!(
        unexpected_moves.is_empty(),
        "moves neither arrived nor ended in an expected fault: {unexpected_moves:#?}"
    );
    assert!(
        unexpected_faults.is_empty(),
        "unexpected faults: {unexpected_faults:#?}"
    );
    assert!(
        onsets_unmatched.is_empty(),
        "faults only reader 0 saw: {onsets_unmatched:?}"
    );
    assert!(errors.is_empty(), "errors in the daemon's log: {errors:#?}");
    assert!(decreases.is_empty(), "learned state lost: {decreases:?}");
    for (i, a) in AXES.iter().enumerate() {
        assert!(live_moves[i] > 0, "{a}: nothing learned in the soak");
        assert_eq!(
            file_moves[i],
            Some(live_moves[i]),
            "{a}: the file does not hold what the daemon learned"
        );
        assert!(restores[i].starts_with("restore"), "{a}: {}", restores[i]);
        assert_eq!(
            moves2[i], live_moves[i],
            "{a}: the restarted daemon lost moves"
        );
        // `learned_delay_s` is the delay in use, derived from the state: a
        // restarted daemon shows it to a few µs (7.5 µs in the 20 min check).
        assert!(
            (delay2[i] - live_delay[i]).abs() <= 1e-4,
            "{a}: the restarted daemon's delay {} against {}",
            delay2[i],
            live_delay[i]
        );
    }
    assert!(status.success(), "daemon exit {status:?}");
    assert!(
        rss_end - rss_warm <= RSS_GROWTH_MAX_KB,
        "RSS grew {} kB",
        rss_end - rss_warm
    );
}
