//! A daemon whose stderr nobody reads (journald throttling, a wedged pipe, a
//! supervisor that stopped draining it) keeps serving Modbus and cycling: its logs
//! go through a non-blocking writer (src/main.rs), so a full pipe drops log lines,
//! never control cycles.

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, TcpStream};
use std::process::{ChildStderr, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use crane_testkit::daemon;
use crane_testkit::daemon::Plc;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// Each connection the daemon accepts and sees closed logs a line at `info`: this
/// many are several times a pipe's 64 KiB.
const CONNECTIONS: usize = 2000;

#[test]
fn a_stderr_nobody_reads_never_holds_up_the_server_or_the_control_cycle() {
    let mut child = Command::new(BIN)
        .args(["run", "--listen", "127.0.0.1:0"])
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn crane-planner");
    let stderr = child.stderr.take().expect("stderr piped");
    // Read up to the listen line, then hand the pipe back unread.
    let (tx, rx) = mpsc::channel::<(SocketAddr, BufReader<ChildStderr>)>();
    std::thread::spawn(move || {
        let mut reader = BufReader::new(stderr);
        let mut line = String::new();
        while reader.read_line(&mut line).unwrap_or(0) > 0 {
            if let Some(rest) = line.split("listening on ").nth(1) {
                let addr = rest.split_whitespace().next().unwrap().parse().unwrap();
                let _ = tx.send((addr, reader));
                return;
            }
            line.clear();
        }
    });
    let (addr, _unread) = rx
        .recv_timeout(Duration::from_secs(20))
        .expect("daemon did not say where it listens");

    for i in 0..CONNECTIONS {
        // A server stuck writing a log line stops accepting: the backlog fills and
        // connecting times out.
        let c = TcpStream::connect_timeout(&addr, Duration::from_secs(2));
        assert!(c.is_ok(), "connection {i} not accepted: {c:?}");
    }

    let rt = daemon::rt();
    let checked = rt.block_on(async {
        tokio::time::timeout(Duration::from_secs(10), async {
            let mut plc = Plc::new(BIN, addr).await;
            // A command with no PLC heartbeat is refused, and the control thread
            // logs the refusal into the full pipe.
            plc.write_u16("trolley.command", 1).await;
            plc.write_u16("trolley.command_seq", 1).await;
            let h0 = plc.read_u16("controller.heartbeat").await;
            tokio::time::sleep(Duration::from_millis(500)).await;
            let h1 = plc.read_u16("controller.heartbeat").await;
            let ack = plc.read_u16("trolley.command_ack").await;
            let result = plc.read_u16("trolley.command_result").await;
            (h1.wrapping_sub(h0), ack, result)
        })
        .await
    });
    let _ = child.kill();
    let _ = child.wait();
    let (cycles, ack, result) = checked.expect("the daemon stopped answering");
    assert!(cycles >= 20, "control cycles stopped: {cycles} in 500 ms");
    assert_eq!(ack, 1, "the command was not taken");
    assert_ne!(result, 0, "a move without a PLC heartbeat must be refused");
}
