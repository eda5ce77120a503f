//! The per-connection guard task: owns the real TCP stream, lets exactly one
//! validated frame at a time through to tokio-modbus (over an in-memory
//! duplex) and relays its single response back.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt, DuplexStream};
use tokio::net::TcpStream;
use tokio::time::timeout;

use super::frame::{
    exception_adu, parse_header, parse_pdu, HeaderError, MbapHeader, EXCEPTION_GATEWAY_TARGET,
    MAX_PDU_LEN, MBAP_HEADER_LEN,
};
use super::registry::Connection;
use super::stats::bump;
use super::Shared;

/// Longest time the rest of a frame may take once its first byte arrived.
const FRAME_TIMEOUT: Duration = Duration::from_secs(2);
/// Longest time tokio-modbus may take to answer (the bank is synchronous, so
/// this only trips if something is badly wrong).
const RESPONSE_TIMEOUT: Duration = Duration::from_secs(5);
/// Longest time writing a response may block on a client that does not read.
const WRITE_TIMEOUT: Duration = Duration::from_secs(5);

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
    #[error("internal: {0}")]
    Internal(&'static str),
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

pub(crate) struct Guard {
    pub(crate) stream: TcpStream,
    pub(crate) modbus: DuplexStream,
    pub(crate) peer: SocketAddr,
    pub(crate) conn: Connection,
    pub(crate) shared: Arc<Shared>,
}

/// One request: header + PDU, in fixed buffers (no allocation per frame).
struct Frame {
    head: [u8; MBAP_HEADER_LEN],
    pdu: [u8; MAX_PDU_LEN],
}

impl Frame {
    fn pdu(&self, header: &MbapHeader) -> &[u8] {
        self.pdu.get(..header.pdu_len()).unwrap_or(&self.pdu)
    }
}

impl Guard {
    pub(crate) async fn run(mut self) {
        let reason = self.serve_frames().await;
        match reason {
            // already logged (rate-limited) as a rejected frame
            Close::Garbage(_) => tracing::debug!(peer = %self.peer, %reason, "connection closed"),
            Close::FrameTimeout | Close::Truncated | Close::Internal(_) => {
                tracing::warn!(peer = %self.peer, %reason, "connection closed");
            }
            _ => tracing::info!(peer = %self.peer, %reason, "connection closed"),
        }
    }

    async fn serve_frames(&mut self) -> Close {
        let idle = self.shared.idle_timeout;
        let frame_timeout = FRAME_TIMEOUT.min(idle);
        let mut frame = Frame {
            head: [0; MBAP_HEADER_LEN],
            pdu: [0; MAX_PDU_LEN],
        };
        let mut response = Vec::with_capacity(MBAP_HEADER_LEN + MAX_PDU_LEN);
        loop {
            let Self {
                stream,
                modbus,
                conn,
                ..
            } = self;
            let read = tokio::select! {
                biased;
                () = conn.kill.notified() => return Close::Displaced,
                () = closed(modbus) => return Close::ServerGone,
                r = read_frame(stream, &mut frame, idle, frame_timeout) => r,
            };
            let header = match read {
                Ok(h) => h,
                Err(close) => {
                    if let Close::Garbage(e) = &close {
                        self.reject(e);
                    }
                    return close;
                }
            };
            if let Err(close) = self.answer(&header, &frame, &mut response).await {
                return close;
            }
            let write = timeout(WRITE_TIMEOUT, self.stream.write_all(&response)).await;
            match write {
                Err(_) => return Close::Io(std::io::ErrorKind::TimedOut),
                Ok(Err(e)) => return e.into(),
                Ok(Ok(())) => {}
            }
            bump(&self.shared.stats.requests_answered);
            if response.get(MBAP_HEADER_LEN).is_some_and(|&f| f >= 0x80) {
                bump(&self.shared.stats.exceptions_sent);
            }
            let pdu = response.get(MBAP_HEADER_LEN..).unwrap_or_default();
            self.shared.stats.responses.record(pdu);
            self.conn.touch();
        }
    }

    /// Fill `response` with the reply: the guard's own exception for an
    /// invalid request, else tokio-modbus's answer.
    async fn answer(
        &mut self,
        header: &MbapHeader,
        frame: &Frame,
        response: &mut Vec<u8>,
    ) -> Result<(), Close> {
        let pdu = frame.pdu(header);
        let function = pdu.first().copied().unwrap_or(0);
        response.clear();
        if !self.shared.unit_ids.contains(&header.unit_id) {
            self.reject(&format_args!("unit id {} not served", header.unit_id));
            response.extend_from_slice(&exception_adu(header, function, EXCEPTION_GATEWAY_TARGET));
            return Ok(());
        }
        match parse_pdu(pdu) {
            Ok(_) => self.forward(frame, header, response).await,
            Err(e) => {
                self.reject(&e);
                let (function, code) = e.exception().ok_or(Close::Internal("empty PDU"))?;
                response.extend_from_slice(&exception_adu(header, function, code));
                Ok(())
            }
        }
    }

    /// Pass one valid frame to tokio-modbus and read back its one response.
    async fn forward(
        &mut self,
        frame: &Frame,
        header: &MbapHeader,
        response: &mut Vec<u8>,
    ) -> Result<(), Close> {
        let modbus = &mut self.modbus;
        let exchange = async {
            modbus.write_all(&frame.head).await?;
            modbus.write_all(frame.pdu(header)).await?;
            let mut head = [0u8; MBAP_HEADER_LEN];
            modbus.read_exact(&mut head).await?;
            let rh = parse_header(&head).map_err(|_| Close::Internal("bad response header"))?;
            if rh.transaction_id != header.transaction_id {
                return Err(Close::Internal("response transaction id mismatch"));
            }
            response.extend_from_slice(&head);
            response.resize(MBAP_HEADER_LEN + rh.pdu_len(), 0);
            let body = response
                .get_mut(MBAP_HEADER_LEN..)
                .ok_or(Close::Internal("response buffer"))?;
            modbus.read_exact(body).await?;
            Ok(())
        };
        match timeout(RESPONSE_TIMEOUT, exchange).await {
            Err(_) => Err(Close::Internal("tokio-modbus did not answer")),
            // EOF here: tokio-modbus dropped the connection (restart/shutdown,
            // or it refused a frame the guard passed — a guard bug).
            Ok(Err(Close::Truncated | Close::Io(_))) => Err(Close::ServerGone),
            Ok(r) => r,
        }
    }

    fn reject(&self, what: &dyn std::fmt::Display) {
        bump(&self.shared.stats.frames_rejected);
        if let Some(suppressed) = self.shared.reject_log.allow() {
            tracing::warn!(peer = %self.peer, suppressed, "rejected frame: {what}");
        }
    }
}

/// Completes when tokio-modbus's end of the duplex closes (or, which never
/// happens, sends something unasked). Cancel-safe.
async fn closed(modbus: &mut DuplexStream) {
    let mut byte = [0u8; 1];
    let _ = modbus.read(&mut byte).await;
}

/// Read one frame: the first byte within the idle timeout, the rest within the
/// frame timeout. The header is checked before the PDU is read, so a huge
/// length field closes the connection without buffering anything.
async fn read_frame(
    stream: &mut TcpStream,
    frame: &mut Frame,
    idle: Duration,
    frame_timeout: Duration,
) -> Result<MbapHeader, Close> {
    let mut first = [0u8; 1];
    match timeout(idle, stream.read(&mut first)).await {
        Err(_) => return Err(Close::Idle),
        Ok(Ok(0)) => return Err(Close::PeerClosed),
        Ok(Ok(_)) => {}
        Ok(Err(e)) => return Err(e.into()),
    }
    let [byte] = first;
    frame.head[0] = byte;
    let body = async {
        stream.read_exact(&mut frame.head[1..]).await?;
        let header = parse_header(&frame.head)?;
        let pdu = frame
            .pdu
            .get_mut(..header.pdu_len())
            .ok_or(Close::Internal("pdu length"))?;
        stream.read_exact(pdu).await?;
        Ok(header)
    };
    timeout(frame_timeout, body)
        .await
        .unwrap_or(Err(Close::FrameTimeout))
}
