//! `crane-planner commission --axis A`: follow a guided commissioning run of a
//! running daemon over its read-only console (`GET /api/commission/<axis>`), print
//! its progress, and hand back the config snippet when it finishes.
//!
//! The console cannot start anything (it is read-only by design): the run starts
//! with the PLC's command 7 on that axis, so the PLC keeps the consent. This
//! follower waits for a run that starts after it did (or, with `--last`, takes the
//! last finished one).

use std::io::{Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use serde_json::Value;

/// Why following failed.
#[derive(Debug, thiserror::Error)]
pub enum FollowError {
    #[error("console {url}: {why}")]
    Console { url: String, why: String },
    #[error("commissioning of axis {axis} ended without a snippet: {reason} (fault 12 value {code}, see docs/PLC.md)")]
    Failed {
        axis: String,
        reason: String,
        code: u64,
    },
    #[error("no axis {0:?} on this daemon's console")]
    NoSuchAxis(String),
    #[error("no commissioning run started on axis {axis} within {wait_s} s (the PLC starts it with command 7)")]
    Timeout { axis: String, wait_s: u64 },
}

/// `http://HOST:PORT` (or `HOST:PORT`) → `HOST:PORT`.
fn authority(url: &str) -> &str {
    let rest = url.strip_prefix("http://").unwrap_or(url);
    rest.split('/').next().unwrap_or(rest)
}

/// One `GET` on its own connection: (status, body).
pub fn get(console: &str, path: &str) -> Result<(u16, String), FollowError> {
    let err = |why: String| FollowError::Console {
        url: console.to_owned(),
        why,
    };
    let host = authority(console);
    let addr = host
        .to_socket_addrs()
        .map_err(|e| err(format!("address {host:?}: {e}")))?
        .next()
        .ok_or_else(|| err(format!("address {host:?} resolves to nothing")))?;
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(5))
        .map_err(|e| err(format!("connect: {e}")))?;
    s.set_read_timeout(Some(Duration::from_secs(10)))
        .map_err(|e| err(e.to_string()))?;
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
    )
    .map_err(|e| err(format!("request: {e}")))?;
    let mut raw = Vec::new();
    s.take(4 << 20)
        .read_to_end(&mut raw)
        .map_err(|e| err(format!("response: {e}")))?;
    let text = String::from_utf8_lossy(&raw);
    let (head, body) = text
        .split_once("\r\n\r\n")
        .ok_or_else(|| err("malformed response".into()))?;
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .ok_or_else(|| err("malformed status line".into()))?;
    Ok((status, body.to_owned()))
}

fn status(console: &str, axis: &str) -> Result<Value, FollowError> {
    let (code, body) = get(console, &format!("/api/commission/{axis}"))?;
    match code {
        200 => serde_json::from_str(&body).map_err(|e| FollowError::Console {
            url: console.to_owned(),
            why: format!("bad JSON: {e}"),
        }),
        404 => Err(FollowError::NoSuchAxis(axis.to_owned())),
        c => Err(FollowError::Console {
            url: console.to_owned(),
            why: format!("HTTP {c}"),
        }),
    }
}

/// Follow the run on `axis` until it finishes; the snippet. `progress` gets one
/// line per change.
pub fn follow(
    console: &str,
    axis: &str,
    last: bool,
    wait: Duration,
    mut progress: impl FnMut(&str),
) -> Result<String, FollowError> {
    let first = status(console, axis)?;
    let first_gen = first["generation"].as_u64().unwrap_or(0);
    let started = Instant::now();
    let mut seen_gen = None;
    let mut v = first;
    let mut following = last || v["state"] == "running" || v["state"] == "ending";
    if !following {
        progress(&format!(
            "waiting for the PLC's command 7 on axis {axis} (state {})",
            v["state"].as_str().unwrap_or("?")
        ));
    }
    loop {
        let gen = v["generation"].as_u64().unwrap_or(0);
        following |= gen != first_gen;
        if following && seen_gen != Some(gen) {
            seen_gen = Some(gen);
            let p = &v["progress"];
            match v["state"].as_str().unwrap_or("") {
                "running" => progress(&format!(
                    "step {} of {}: {} ({})",
                    p["step"],
                    p["of"],
                    p["run"].as_str().unwrap_or("?"),
                    if p["direction"].as_f64().unwrap_or(1.0) > 0.0 {
                        "+"
                    } else {
                        "-"
                    }
                )),
                "ending" => progress(&format!("ending: {}", v["reason"].as_str().unwrap_or("?"))),
                "finished" => {
                    let r = &v["report"];
                    progress(&format!(
                        "finished: dead_time_s {:.4}, {} braking rows",
                        r["dead_time_s"].as_f64().unwrap_or(f64::NAN),
                        r["braking_table"].as_array().map_or(0, Vec::len)
                    ));
                    return r["toml"].as_str().map(str::to_owned).ok_or_else(|| {
                        FollowError::Console {
                            url: console.to_owned(),
                            why: "a finished run without its snippet".into(),
                        }
                    });
                }
                "failed" => {
                    return Err(FollowError::Failed {
                        axis: axis.to_owned(),
                        reason: v["reason"].as_str().unwrap_or("?").to_owned(),
                        code: v["reason_code"].as_u64().unwrap_or(0),
                    })
                }
                _ => {}
            }
        }
        if !following && started.elapsed() > wait {
            return Err(FollowError::Timeout {
                axis: axis.to_owned(),
                wait_s: wait.as_secs(),
            });
        }
        std::thread::sleep(Duration::from_millis(200));
        v = status(console, axis)?;
    }
}

#[cfg(test)]
mod tests {
    use super::authority;

    #[test]
    fn the_console_url_may_carry_a_scheme_and_a_path() {
        assert_eq!(authority("http://127.0.0.1:9020/"), "127.0.0.1:9020");
        assert_eq!(authority("127.0.0.1:9020"), "127.0.0.1:9020");
        assert_eq!(authority("http://localhost:9020/x"), "localhost:9020");
    }
}
