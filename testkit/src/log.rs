//! A child process's log (its stderr), read on a thread of its own so the pipe
//! never fills and stalls the child's logging.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read};
use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::sync::{mpsc, Arc, Mutex};

/// The lines a [`follow_kept`] keeps, oldest first.
pub type Kept = Arc<Mutex<VecDeque<String>>>;

/// Every line of `pipe`, in order, on the returned channel. The pipe is
/// drained to its end even when the receiver is dropped: a pipe left full
/// would stall the child's logging.
pub fn follow(pipe: impl Read + Send + 'static) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(pipe).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    rx
}

/// [`follow`], and every line also kept in the returned buffer: the last
/// `keep` lines, or all of them with `None`.
pub fn follow_kept(
    pipe: impl Read + Send + 'static,
    keep: Option<usize>,
) -> (Kept, mpsc::Receiver<String>) {
    let kept: Kept = Arc::default();
    let (tx, rx) = mpsc::channel();
    let buffer = kept.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(pipe).lines().map_while(Result::ok) {
            let _ = tx.send(line.clone());
            if let Ok(mut b) = buffer.lock() {
                if keep.is_some_and(|n| b.len() >= n) {
                    b.pop_front();
                }
                b.push_back(line);
            }
        }
    });
    (kept, rx)
}

/// The socket address a log line names after `marker`, up to the first of
/// `end` (e.g. `listening on 127.0.0.1:5020 …`, `console at http://…/`).
pub fn addr_after(line: &str, marker: &str, end: &[char]) -> Option<SocketAddr> {
    let rest = line.split(marker).nth(1)?;
    let token: String = rest.chars().take_while(|c| !end.contains(c)).collect();
    token.trim().parse().ok()
}

/// Start `cmd` (with `RUST_LOG=info` unless it sets its own) with stdin and
/// stdout closed and its stderr [`follow`]ed.
pub fn spawn(cmd: &mut Command) -> (Child, mpsc::Receiver<String>) {
    let mut child = spawn_piped(cmd);
    let log = follow(child.stderr.take().expect("stderr piped"));
    (child, log)
}

/// [`spawn`], the log also kept as [`follow_kept`] keeps it.
pub fn spawn_kept(cmd: &mut Command, keep: Option<usize>) -> (Child, Kept, mpsc::Receiver<String>) {
    let mut child = spawn_piped(cmd);
    let (kept, log) = follow_kept(child.stderr.take().expect("stderr piped"), keep);
    (child, kept, log)
}

fn spawn_piped(cmd: &mut Command) -> Child {
    if !cmd.get_envs().any(|(k, _)| k == "RUST_LOG") {
        cmd.env("RUST_LOG", "info");
    }
    cmd.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("start {:?}: {e}", cmd.get_program()))
}
