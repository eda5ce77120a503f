//! Section of the load bench: a flood of console HTTP requests during the 8 m
//! move. The same PLC, plant and commissioned daemon as the Modbus table; on
//! top, `rps` HTTP GETs per second (one connection each, paced on a fixed
//! grid over 4 threads, cycling `/metrics`, `/api/status`, `/api/moves`, `/`)
//! from the move's start to the PLC's measurement.
//!
//! Reports per run: requests sent/answered/s, errors, HTTP latency p50/p99,
//! the daemon's own cycle lateness and overruns, the move's final error on
//! the plant (and the console's `crane_last_move_error_meters`), so a flood
//! run can be set beside a run without one. Env `LOAD_HTTP_RPS=0,1000`
//! (rates; empty = skip the section), `LOAD_HTTP_RUNS=3` (runs per rate,
//! interleaved).

use std::io::{Read, Write as _};
use std::net::TcpStream;
use std::path::Path;
use std::sync::Mutex;

use super::*;

const PATHS: [&str; 4] = ["/metrics", "/api/status", "/api/moves", "/"];
const FLOOD_THREADS: u32 = 4;

pub(crate) fn section(config: &Path) {
    let rates: Vec<u32> = std::env::var("LOAD_HTTP_RPS")
        .unwrap_or_else(|_| "0,1000".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    if rates.is_empty() {
        return;
    }
    let runs: usize = std::env::var("LOAD_HTTP_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    println!("\nconsole HTTP flood during the 8 m move (one connection per request):");
    println!("| HTTP req/s | requests | answered/s | errors | p50 µs | p99 µs | cycle late p50 µs | p99 µs | max µs | overruns | final error mm | console error mm | fault |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for _ in 0..runs {
        for &rps in &rates {
            one(rps, config);
        }
    }
}

fn get(addr: SocketAddr, path: &str) -> std::io::Result<String> {
    let mut s = TcpStream::connect_timeout(&addr, REQUEST_TIMEOUT)?;
    s.set_read_timeout(Some(REQUEST_TIMEOUT))?;
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: console\r\nConnection: close\r\n\r\n"
    )?;
    let mut raw = String::new();
    s.read_to_string(&mut raw)?;
    match raw.split_once("\r\n\r\n") {
        Some((head, body)) if head.starts_with("HTTP/1.1 200") => Ok(body.to_string()),
        _ => Err(std::io::Error::other("not 200")),
    }
}

fn one(rps: u32, config: &Path) {
    let mut cmd = daemon_command();
    let mut child = cmd
        .args([
            "run",
            "--listen",
            "127.0.0.1:0",
            "--http",
            "127.0.0.1:0",
            "--config",
        ])
        .arg(config)
        .env("RUST_LOG", "info")
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn daemon (cargo bench builds it)");
    let mut lines = BufReader::new(child.stderr.take().expect("stderr")).lines();
    let (mut modbus, mut http) = (None::<SocketAddr>, None::<SocketAddr>);
    while modbus.is_none() || http.is_none() {
        let l = lines.next().expect("daemon exited").expect("log line");
        let grab = |marker: &str, end: char| {
            l.split(marker)
                .nth(1)
                .and_then(|r| r.split(end).next())
                .and_then(|a| a.trim().parse().ok())
        };
        modbus = modbus.or_else(|| grab("listening on ", ' '));
        http = http.or_else(|| grab("console at http://", '/'));
    }
    let (modbus, http) = (modbus.expect("modbus"), http.expect("console"));
    let map = RegisterMap::from_config(&Config::default());
    let stop = Arc::new(AtomicBool::new(false));
    let plc = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            renice_this_thread(PLC_NICE);
            tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .expect("PLC runtime")
                .block_on(plc(modbus, map, stop))
        })
    };
    let latencies = Arc::new(Mutex::new(Vec::<u64>::new()));
    let errors = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let t0 = Instant::now();
    let flood: Vec<_> = (0..if rps > 0 { FLOOD_THREADS } else { 0 })
        .map(|k| {
            let (stop, latencies, errors) = (stop.clone(), latencies.clone(), errors.clone());
            let period = Duration::from_secs_f64(f64::from(FLOOD_THREADS) / f64::from(rps));
            std::thread::spawn(move || {
                let mut next = Instant::now() + period.mul_f64(f64::from(k) / 4.0);
                let mut mine = Vec::new();
                let mut i = k as usize;
                while !stop.load(Ordering::Relaxed) {
                    let now = Instant::now();
                    if now < next {
                        std::thread::sleep(next - now);
                    }
                    next += period;
                    let t = Instant::now();
                    if get(http, PATHS[i % PATHS.len()]).is_err() {
                        errors.fetch_add(1, Ordering::Relaxed);
                    }
                    mine.push(t.elapsed().as_micros() as u64);
                    i += 1;
                }
                latencies.lock().expect("lock").extend(mine);
            })
        })
        .collect();
    let report = plc.join().expect("PLC thread");
    for f in flood {
        let _ = f.join();
    }
    let seconds = t0.elapsed().as_secs_f64();
    let console_error_mm = get(http, "/metrics")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("crane_last_move_error_meters{axis=\"trolley\"}"))
                .and_then(|l| l.split_whitespace().last())
                .and_then(|v| v.parse::<f64>().ok())
        })
        .map_or("?".to_string(), |e| format!("{:+.2}", e * 1000.0));
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill");
    let summary = lines
        .map_while(Result::ok)
        .filter(|l| l.contains("stopped"))
        .last()
        .unwrap_or_default();
    let _ = child.wait();
    let field = |k: &str| log_field(&summary, k);
    let mut lat = std::mem::take(&mut *latencies.lock().expect("lock"));
    lat.sort_unstable();
    println!(
        "| {rps} | {} | {:.0} | {} | {} | {} | {} | {} | {} | {} | {:+.2} | {console_error_mm} | {} |",
        lat.len(),
        lat.len() as f64 / seconds,
        errors.load(Ordering::Relaxed),
        quantile(&lat, 0.5),
        quantile(&lat, 0.99),
        field("late_p50_us"),
        field("late_p99_us"),
        field("late_max_us"),
        field("overruns"),
        report.final_error_m * 1000.0,
        report.fault,
    );
}
