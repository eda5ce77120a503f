//! The compare section's lean load client: one connection reading FC3 flat
//! out with a pre-encoded request frame, on whatever runtime spawned it (the
//! section runs it on one current-thread runtime, all connections as tasks).
//!
//! Per request: the 12-byte request (only the transaction id changes) in one
//! `write`, the reply read into a reused buffer (one `read` in the usual case)
//! and checked: transaction id echoed, protocol id 0, MBAP length 3 + 2 × q,
//! unit id echoed, function 3, byte count 2 × q. Anything else (an exception,
//! a short or stray frame, a closed socket) counts as one error and ends the
//! connection, as the byte stream can no longer be trusted. It does less work
//! per request than tokio-modbus's client (no codec, no `Vec` per reply, no
//! timer per request), so more of a shared machine's CPU goes to the server
//! under test.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// The unit id the requests address (served by the daemon's default config).
const UNIT_ID: u8 = 1;
const MBAP_LEN: usize = 7;

/// An FC3 request ADU: MBAP header (protocol 0, length 6) + PDU.
fn request(transaction_id: u16, start: u16, quantity: u16) -> [u8; 12] {
    let [t0, t1] = transaction_id.to_be_bytes();
    let [s0, s1] = start.to_be_bytes();
    let [q0, q1] = quantity.to_be_bytes();
    [t0, t1, 0, 0, 0, 6, UNIT_ID, 3, s0, s1, q0, q1]
}

/// Whether `reply` is exactly the FC3 answer to `transaction_id` for `quantity` words.
fn reply_ok(reply: &[u8], transaction_id: u16, quantity: u16) -> bool {
    let bytes = 2 * usize::from(quantity);
    let [t0, t1] = transaction_id.to_be_bytes();
    let [l0, l1] = u16::try_from(3 + bytes).unwrap_or(u16::MAX).to_be_bytes();
    reply.len() == MBAP_LEN + 2 + bytes
        && reply.get(..MBAP_LEN + 2) == Some(&[t0, t1, 0, 0, l0, l1, UNIT_ID, 3, bytes as u8][..])
}

/// Read one whole ADU (as its MBAP length says) into `buf`; its length, or
/// `None` when the stream ended, failed or announced a frame too long for `buf`.
async fn read_adu(stream: &mut TcpStream, buf: &mut [u8]) -> Option<usize> {
    let mut got = 0;
    loop {
        if got >= 6 {
            let len = 6 + usize::from(u16::from_be_bytes([buf[4], buf[5]]));
            if len > buf.len() {
                return None;
            }
            if got >= len {
                // A reply is only ever sent after its request: nothing may follow it.
                return (got == len).then_some(len);
            }
        }
        match stream.read(buf.get_mut(got..)?).await {
            Ok(0) | Err(_) => return None,
            Ok(n) => got += n,
        }
    }
}

/// One connection's life: read `quantity` registers from `start` until
/// `stop`; the latencies (µs) of the requests answered while `measuring`, and
/// the errors (at most one: an error ends the connection).
pub async fn connection(
    addr: SocketAddr,
    start: u16,
    quantity: u16,
    measuring: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
) -> (Vec<u32>, u64) {
    let mut lat = Vec::with_capacity(200_000);
    let Ok(mut stream) = TcpStream::connect(addr).await else {
        return (lat, 1);
    };
    let _ = stream.set_nodelay(true);
    let mut buf = [0u8; 260];
    let mut transaction_id = 0u16;
    while !stop.load(Ordering::Relaxed) {
        transaction_id = transaction_id.wrapping_add(1);
        let t = Instant::now();
        let ok = stream
            .write_all(&request(transaction_id, start, quantity))
            .await
            .is_ok()
            && read_adu(&mut stream, &mut buf)
                .await
                .is_some_and(|n| reply_ok(&buf[..n], transaction_id, quantity));
        let us = t.elapsed().as_micros();
        if !ok {
            // Before the round ends, a failed request is the server's error.
            return (lat, u64::from(!stop.load(Ordering::Relaxed)));
        }
        if measuring.load(Ordering::Relaxed) && !stop.load(Ordering::Relaxed) {
            lat.push(u32::try_from(us).unwrap_or(u32::MAX));
        }
    }
    (lat, 0)
}
