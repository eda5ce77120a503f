//! The per-connection task: owns the TCP stream, cuts the byte stream into
//! frames, checks each header and PDU once ([`super::frame`]), has the
//! register bank's handler ([`BankService`]) answer it and writes the reply.
//!
//! Hot path, per request: one `read` (into a reusable buffer; a client that
//! pipelines gets several frames per read), one parse, one bank call (one
//! short lock), the reply encoded in place into a reusable buffer, one
//! `write` (replies to frames that arrived together go out in one write).
//! No allocation except for the words of FC16/FC23 writes, no timer: the
//! idle/frame deadline is published to the registry (one atomic store) and
//! checked off the runtime by [`super::sweeper`], which signals `kill`.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::time::{timeout, Instant};

use super::frame::{
    exception_adu, parse_header, parse_pdu, HeaderError, MbapHeader, EXCEPTION_GATEWAY_TARGET,
    EXCEPTION_ILLEGAL_FUNCTION, MAX_ADU_LEN, MBAP_HEADER_LEN,
};
use super::registry::Connection;
use super::service::{BankService, PduBuf};
use super::stats::bump;
use super::Shared;
use crane_core::registers::protocol::MAX_PDU_LEN;

/// Longest time the rest of a frame may take once its first byte arrived.
const FRAME_TIMEOUT: Duration = Duration::from_secs(2);
/// Longest time writing a response may block on a client that does not read.
const WRITE_TIMEOUT: Duration = Duration::from_secs(5);
/// Receive buffer: room for a few pipelined frames per read, and always for
/// one whole frame after a partial one is moved to the front.
const READ_BUF: usize = 4 * MAX_ADU_LEN;
/// Replies gathered from one read before they are written (a bound on what a
/// pipelining client can make the server buffer).
const WRITE_BUF: usize = 4 * MAX_ADU_LEN;

/// Why a connection ended (logged once per connection).
#[derive(Debug, thiserror::Error)]
pub(crate) enum Close {
    #[error("closed by peer")]
    PeerClosed,
    #[error("idle timeout")]
    Idle,
    #[error("frame not completed within the frame timeout")]
    FrameTimeout,
    #[error("stream ended inside a frame")]
    Truncated,
    #[error("garbage frame: {0}")]
    Garbage(#[from] HeaderError),
    #[error("displaced by a newer connection")]
    Displaced,
    #[error("server shutting down or listener restarted")]
    ServerGone,
    #[error("i/o error: {0}")]
    Io(std::io::ErrorKind),
}

impl From<std::io::Error> for Close {
    fn from(e: std::io::Error) -> Self {
        match e.kind() {
            std::io::ErrorKind::UnexpectedEof => Self::Truncated,
            kind => Self::Io(kind),
        }
    }
}

/// The byte stream a guard serves: plain TCP or TLS over TCP.
pub(crate) trait ModbusStream: AsyncRead + AsyncWrite + Unpin + Send + 'static {
    /// Write what fits without waiting (`WouldBlock`: nothing). Plain TCP
    /// writes straight to the socket; TLS says `WouldBlock` and takes the
    /// `write_all` + `flush` path.
    fn try_write_now(&self, buf: &[u8]) -> std::io::Result<usize>;
}

impl ModbusStream for TcpStream {
    fn try_write_now(&self, buf: &[u8]) -> std::io::Result<usize> {
        self.try_write(buf)
    }
}

impl ModbusStream for super::tls::TlsConn {
    fn try_write_now(&self, _: &[u8]) -> std::io::Result<usize> {
        Err(std::io::ErrorKind::WouldBlock.into())
    }
}

pub(crate) struct Guard<S> {
    pub(crate) stream: S,
    pub(crate) service: BankService,
    pub(crate) peer: SocketAddr,
    pub(crate) conn: Connection,
    pub(crate) shared: Arc<Shared>,
    /// The certificate's role on the TLS listener (`None`: plain Modbus/TCP).
    pub(crate) role: Option<super::tls::Role>,
}

/// Bytes received and not yet answered: `buf[start..end]`.
struct Inbox {
    buf: Box<[u8; READ_BUF]>,
    start: usize,
    end: usize,
}

/// What the front of the inbox holds.
enum Next {
    /// A whole frame: its header; the PDU is `buf[start + 7..][..pdu_len]`.
    Frame(MbapHeader),
    /// Part of a frame (or nothing): read more.
    Partial,
}

impl Inbox {
    fn pending(&self) -> &[u8] {
        self.buf.get(self.start..self.end).unwrap_or_default()
    }

    /// The next frame, if whole. A bad header is an error at once: the
    /// header is checked before any of its PDU is waited for.
    fn next(&self) -> Result<Next, HeaderError> {
        let Some(head) = self.pending().first_chunk::<MBAP_HEADER_LEN>() else {
            return Ok(Next::Partial);
        };
        let header = parse_header(head)?;
        if self.pending().len() >= MBAP_HEADER_LEN + header.pdu_len() {
            Ok(Next::Frame(header))
        } else {
            Ok(Next::Partial)
        }
    }

    fn pdu(&self, header: &MbapHeader) -> &[u8] {
        let pending = self.pending();
        pending
            .get(MBAP_HEADER_LEN..MBAP_HEADER_LEN + header.pdu_len())
            .unwrap_or_default()
    }

    fn consume(&mut self, header: &MbapHeader) {
        self.start = (self.start + MBAP_HEADER_LEN + header.pdu_len()).min(self.end);
    }

    /// Move a partial frame to the front, so a whole frame always fits after it.
    fn compact(&mut self) {
        if self.start == self.end {
            self.start = 0;
            self.end = 0;
        } else if self.start > 0 {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
        }
    }

    fn free(&mut self) -> &mut [u8] {
        self.buf.get_mut(self.end..).unwrap_or_default()
    }
}

impl<S: ModbusStream> Guard<S> {
    pub(crate) async fn run(mut self) {
        let reason = self.serve_frames().await;
        match reason {
            // already logged (rate-limited) as a rejected frame
            Close::Garbage(_) => tracing::debug!(peer = %self.peer, %reason, "connection closed"),
            Close::FrameTimeout | Close::Truncated => {
                tracing::warn!(peer = %self.peer, %reason, "connection closed");
            }
            _ => tracing::info!(peer = %self.peer, %reason, "connection closed"),
        }
    }

    async fn serve_frames(&mut self) -> Close {
        let idle = self.shared.idle_timeout;
        let frame_timeout = FRAME_TIMEOUT.min(idle);
        let mut inbox = Inbox {
            buf: Box::new([0; READ_BUF]),
            start: 0,
            end: 0,
        };
        let mut out: Vec<u8> = Vec::with_capacity(WRITE_BUF + MAX_ADU_LEN);
        // The deadline the connection must see its next byte by: `idle` after
        // the last answered frame, or `frame_timeout` after a frame's first
        // byte while it is incomplete. Published to the registry whenever it
        // moves; the sweeper signals `kill` (flagged timed out) once it passed.
        let mut deadline = Instant::now() + idle;
        let mut published = deadline;
        self.conn.publish_deadline(deadline.into_std());
        let kill_signal = Arc::clone(&self.conn.kill);
        let kill = kill_signal.notified();
        tokio::pin!(kill);
        let mut replies = 0u64;
        // When the bytes that completed the frames now in the inbox arrived
        // (taken once per read; the frames' writes carry it to the bank).
        let mut arrived = std::time::Instant::now();
        loop {
            // Answer every whole frame received, gathering the replies.
            let mut answered_any = false;
            loop {
                let header = match inbox.next() {
                    Ok(Next::Frame(h)) => h,
                    Ok(Next::Partial) => break,
                    Err(e) => {
                        // Replies to earlier frames of the same read still go out.
                        let _ = self.send(&mut out, &mut replies).await;
                        self.reject(&e);
                        return Close::Garbage(e);
                    }
                };
                self.answer(&header, inbox.pdu(&header), arrived, &mut out);
                inbox.consume(&header);
                replies += 1;
                answered_any = true;
                if out.len() >= WRITE_BUF {
                    if let Err(close) = self.send(&mut out, &mut replies).await {
                        return close;
                    }
                }
            }
            if let Err(close) = self.send(&mut out, &mut replies).await {
                return close;
            }
            let now = Instant::now();
            let partial = !inbox.pending().is_empty();
            if answered_any {
                self.conn.touch_at(now.into_std());
                // The next frame's first byte within `idle`, or, if some of
                // it came with the last one, the rest within `frame_timeout`.
                deadline = now + if partial { frame_timeout } else { idle };
            } else if partial && deadline > now + frame_timeout {
                deadline = now + frame_timeout; // a frame's first bytes arrived
            }
            inbox.compact();
            if deadline != published {
                self.conn.publish_deadline(deadline.into_std());
                published = deadline;
            }
            let read = tokio::select! {
                biased;
                () = &mut kill => {
                    if self.conn.server_gone() {
                        return Close::ServerGone;
                    }
                    if !self.conn.take_timed_out() {
                        return Close::Displaced;
                    }
                    if Instant::now() >= deadline {
                        return if inbox.pending().is_empty() { Close::Idle } else { Close::FrameTimeout };
                    }
                    // A frame came as the sweeper looked: the deadline moved on.
                    kill.set(kill_signal.notified());
                    continue;
                }
                r = self.stream.read(inbox.free()) => r,
            };
            match read {
                Ok(0) if inbox.pending().is_empty() => return Close::PeerClosed,
                Ok(0) => return Close::Truncated,
                Ok(n) => {
                    arrived = std::time::Instant::now();
                    inbox.end += n;
                }
                Err(e) => return e.into(),
            }
        }
    }

    /// Append the reply to one frame to `out`: the guard's own exception for
    /// a unit id not served or an invalid PDU, else the bank's answer.
    fn answer(
        &self,
        header: &MbapHeader,
        pdu: &[u8],
        arrived: std::time::Instant,
        out: &mut Vec<u8>,
    ) {
        let function = pdu.first().copied().unwrap_or(0);
        let reply_start = out.len();
        if !self.shared.unit_ids.contains(&header.unit_id) {
            self.reject(&format_args!("unit id {} not served", header.unit_id));
            out.extend_from_slice(&exception_adu(header, function, EXCEPTION_GATEWAY_TARGET));
        } else {
            match parse_pdu(pdu) {
                Ok(request) if !self.service.allows(&request) => {
                    self.deny(function);
                    out.extend_from_slice(&exception_adu(
                        header,
                        function,
                        EXCEPTION_ILLEGAL_FUNCTION,
                    ));
                }
                Ok(request) => {
                    let mut body: PduBuf = [0; MAX_PDU_LEN];
                    match self.service.answer(&request, arrived, &mut body) {
                        Ok(len) => push_adu(out, header, body.get(..len).unwrap_or_default()),
                        Err(e) => out.extend_from_slice(&exception_adu(
                            header,
                            function,
                            e.exception_code(),
                        )),
                    }
                }
                Err(e) => {
                    self.reject(&e);
                    // A valid header holds at least the function code, so
                    // every refusal here has an exception to send.
                    let (function, code) = e.exception().unwrap_or((function, 0x03));
                    out.extend_from_slice(&exception_adu(header, function, code));
                }
            }
        }
        let stats = &self.shared.stats;
        let reply = out.get(reply_start + MBAP_HEADER_LEN..).unwrap_or_default();
        if reply.first().is_some_and(|&f| f >= 0x80) {
            bump(&stats.exceptions_sent);
        }
        stats.responses.record(reply);
    }

    /// Write the gathered replies (one `write` when the socket has room, the
    /// usual case) and count them.
    async fn send(&mut self, out: &mut Vec<u8>, replies: &mut u64) -> Result<(), Close> {
        if out.is_empty() {
            return Ok(());
        }
        let written = match self.stream.try_write_now(out) {
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => 0,
            Err(e) => return Err(e.into()),
        };
        if let Some(rest) = out.get(written..).filter(|r| !r.is_empty()) {
            let stream = &mut self.stream;
            let write = async move {
                stream.write_all(rest).await?;
                stream.flush().await
            };
            match timeout(WRITE_TIMEOUT, write).await {
                Err(_) => return Err(Close::Io(std::io::ErrorKind::TimedOut)),
                Ok(Err(e)) => return Err(e.into()),
                Ok(Ok(())) => {}
            }
        }
        out.clear();
        self.shared.stats.requests_answered.fetch_add(
            std::mem::take(replies),
            std::sync::atomic::Ordering::Relaxed,
        );
        Ok(())
    }

    /// A request the connection's role (or address) does not allow: counted
    /// by role and function, logged (rate-limited); answered 01 by the caller.
    fn deny(&self, function: u8) {
        let role = self.role.as_ref().map_or("plain", super::tls::Role::label);
        self.shared.stats.denied.record(role, function);
        if let Some(suppressed) = self.shared.deny_log.allow() {
            tracing::warn!(peer = %self.peer, role, function, suppressed, "request denied: the role (or server.writers) does not allow it; answered exception 01");
        }
    }

    fn reject(&self, what: &dyn std::fmt::Display) {
        bump(&self.shared.stats.frames_rejected);
        if let Some(suppressed) = self.shared.reject_log.allow() {
            tracing::warn!(peer = %self.peer, suppressed, "rejected frame: {what}");
        }
    }
}

/// Header (transaction id and unit id echoed) and PDU of one response.
fn push_adu(out: &mut Vec<u8>, header: &MbapHeader, pdu: &[u8]) {
    let length = u16::try_from(pdu.len() + 1).unwrap_or(u16::MAX);
    out.extend_from_slice(&header.transaction_id.to_be_bytes());
    out.extend_from_slice(&[0, 0]);
    out.extend_from_slice(&length.to_be_bytes());
    out.push(header.unit_id);
    out.extend_from_slice(pdu);
}
