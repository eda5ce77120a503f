//! The Modbus link to the daemon: (re)connect with exponential backoff, the
//! PLC block written with FC16, the controller block read with FC3, and the
//! cycle's exchange that composes, sends and decodes them.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use tokio::time::timeout;
use tokio_modbus::client::{Client, Context, Reader, Writer};
use tokio_modbus::Slave;

use super::Sim;
use crate::layout::{Block, Image};

const REQUEST_TIMEOUT: Duration = Duration::from_millis(300);
const CONNECT_TIMEOUT: Duration = Duration::from_millis(300);
const BACKOFF_MIN: Duration = Duration::from_millis(20);
const BACKOFF_MAX: Duration = Duration::from_secs(1);

/// Why an exchange failed.
pub(super) enum ExchangeError {
    /// Transport error or timeout: the connection is dropped and re-made.
    Broken(String),
    /// The daemon answered with a Modbus exception: the link is fine, the
    /// request was refused (e.g. a layout that is not the daemon's).
    Exception(String),
}

/// The PLC's MB_CLIENT connection: one TCP connection at a time, re-made
/// with backoff after a loss.
pub(super) struct Link {
    addr: SocketAddr,
    unit_id: u8,
    tls: Option<super::TlsClient>,
    ctx: Option<Context>,
    next_attempt: Instant,
    backoff: Duration,
    /// `drop_connection` keeps the link down until then.
    down_until: Option<Instant>,
    connects: u32,
    exceptions: u32,
    /// Per write block: sent at least once. A block that has only ever held zeros
    /// (manual mode's block when no manual step ran) is not sent: the daemon's
    /// registers start at 0, and one request less per cycle keeps the laser's
    /// timing what it was before that block existed.
    sent: Vec<bool>,
}

impl Link {
    pub(super) fn new(
        addr: SocketAddr,
        unit_id: u8,
        tls: Option<super::TlsClient>,
        now: Instant,
    ) -> Self {
        Self {
            addr,
            unit_id,
            tls,
            ctx: None,
            next_attempt: now,
            backoff: BACKOFF_MIN,
            down_until: None,
            connects: 0,
            exceptions: 0,
            sent: Vec::new(),
        }
    }

    pub(super) fn is_up(&self) -> bool {
        self.ctx.is_some()
    }

    /// Successful connections so far.
    pub(super) fn connects(&self) -> u32 {
        self.connects
    }

    /// Modbus exceptions the daemon answered so far.
    pub(super) fn exceptions(&self) -> u32 {
        self.exceptions
    }

    /// Close the connection (if any) and schedule the next attempt after the
    /// backoff; `true` when a connection was up.
    pub(super) async fn close(&mut self, now: Instant) -> bool {
        let was_up = self.shutdown().await;
        self.retry_later(now);
        was_up
    }

    /// Close the connection without scheduling anything (end of the run).
    pub(super) async fn shutdown(&mut self) -> bool {
        match self.ctx.take() {
            Some(mut ctx) => {
                let _ = timeout(REQUEST_TIMEOUT, ctx.disconnect()).await;
                true
            }
            None => false,
        }
    }

    /// Keep the link down until `until` (the `drop_connection` fault).
    pub(super) fn hold_down(&mut self, until: Instant) {
        self.down_until = Some(until);
    }

    /// Connect when an attempt is due; `true` when this made a connection.
    pub(super) async fn connect(&mut self, now: Instant) -> bool {
        if self.down_until.is_some_and(|u| now < u) || now < self.next_attempt {
            return false;
        }
        self.down_until = None;
        let (addr, slave) = (self.addr, Slave(self.unit_id));
        let attempt = match &self.tls {
            None => {
                timeout(
                    CONNECT_TIMEOUT,
                    tokio_modbus::client::tcp::connect_slave(addr, slave),
                )
                .await
            }
            // TCP, the TLS handshake, then Modbus over the TLS stream.
            Some(tls) => {
                let tls = tls.clone();
                timeout(CONNECT_TIMEOUT, async move {
                    let tcp = tokio::net::TcpStream::connect(addr).await?;
                    tcp.set_nodelay(true)?;
                    let stream = tls.connect(tcp, addr).await?;
                    Ok(tokio_modbus::client::tcp::attach_slave(stream, slave))
                })
                .await
            }
        };
        match attempt {
            Ok(Ok(ctx)) => {
                self.ctx = Some(ctx);
                self.connects += 1;
                self.backoff = BACKOFF_MIN;
                true
            }
            _ => {
                self.retry_later(now);
                false
            }
        }
    }

    fn retry_later(&mut self, now: Instant) {
        self.next_attempt = now + self.backoff;
        self.backoff = (self.backoff * 2).min(BACKOFF_MAX);
    }

    /// Read every controller block into `image` (built on `blocks`).
    pub(super) async fn read(
        &mut self,
        blocks: &[Block],
        image: &mut Image,
    ) -> Result<(), ExchangeError> {
        for (i, b) in blocks.iter().enumerate() {
            let Some(ctx) = self.ctx.as_mut() else {
                return Err(ExchangeError::Broken("not connected".into()));
            };
            match timeout(REQUEST_TIMEOUT, ctx.read_holding_registers(b.start, b.len)).await {
                Ok(Ok(Ok(words))) => image.set_block(i, &words),
                Ok(Ok(Err(exc))) => {
                    self.exceptions += 1;
                    return Err(ExchangeError::Exception(format!(
                        "FC3 {}+{}: exception {exc:?}",
                        b.start, b.len
                    )));
                }
                Ok(Err(e)) => return Err(ExchangeError::Broken(format!("FC3: {e}"))),
                Err(_) => return Err(ExchangeError::Broken("FC3: timeout".into())),
            }
        }
        Ok(())
    }

    /// Write every block of `image` with one FC16 each.
    pub(super) async fn write(&mut self, image: &Image) -> Result<(), ExchangeError> {
        for (i, (b, words)) in image.blocks().enumerate() {
            if self.sent.len() <= i {
                self.sent.resize(i + 1, false);
            }
            if !self.sent[i] && words.iter().all(|w| *w == 0) {
                continue;
            }
            self.sent[i] = true;
            let Some(ctx) = self.ctx.as_mut() else {
                return Err(ExchangeError::Broken("not connected".into()));
            };
            match timeout(
                REQUEST_TIMEOUT,
                ctx.write_multiple_registers(b.start, words),
            )
            .await
            {
                Ok(Ok(Ok(()))) => {}
                Ok(Ok(Err(exc))) => {
                    self.exceptions += 1;
                    return Err(ExchangeError::Exception(format!(
                        "FC16 {}+{}: exception {exc:?}",
                        b.start,
                        words.len()
                    )));
                }
                Ok(Err(e)) => return Err(ExchangeError::Broken(format!("FC16: {e}"))),
                Err(_) => return Err(ExchangeError::Broken("FC16: timeout".into())),
            }
        }
        Ok(())
    }
}

impl Sim<'_> {
    /// Drop the link: the drives lose their reference until it is back.
    pub(super) async fn disconnect(&mut self, now: Instant, t_s: f64, why: &str) {
        if self.link.close(now).await {
            self.event(t_s, why.to_string());
        }
        for a in &mut self.axes {
            a.reference_lost();
        }
    }

    async fn exchange_failed(&mut self, e: ExchangeError, now: Instant, t_s: f64) {
        match e {
            ExchangeError::Broken(m) => self.disconnect(now, t_s, &format!("link lost: {m}")).await,
            ExchangeError::Exception(m) => {
                // Report each distinct refusal once; the cycle goes on.
                if self.last_exception.as_deref() != Some(m.as_str()) {
                    self.event(t_s, format!("daemon refused a request: {m}"));
                    self.last_exception = Some(m);
                }
            }
        }
    }

    /// One Modbus exchange: (re)connect, write the PLC block, read the
    /// controller block, decode it.
    pub(super) async fn exchange(&mut self, now: Instant, t_s: f64) {
        if !self.link.is_up() {
            if self.link.connect(now).await && self.link.connects() > 1 {
                self.event(t_s, format!("reconnected to {}", self.opts.connect));
            }
            if !self.link.is_up() {
                return;
            }
        }
        if !self.synced {
            // A PLC coming up reads back the acks so that its first write
            // does not look like a new command.
            if let Err(e) = self
                .link
                .read(&self.layout.read_blocks, &mut self.read)
                .await
            {
                self.exchange_failed(e, now, t_s).await;
                return;
            }
            for a in &mut self.axes {
                a.adopt_acks(&self.read);
            }
            self.synced = true;
        }

        // Compose the PLC block.
        if !self.heartbeat_stopped {
            self.plc_heartbeat = self.plc_heartbeat.wrapping_add(1);
        }
        self.write.set_u16(self.heartbeat, self.plc_heartbeat);
        // The hoist is shared: every plant has the same rope (hoisting steps included).
        let rope = self
            .axes
            .first()
            .map_or(self.scenario.rope_length_m, |a| a.rope_length_m());
        self.write.set_f32(self.rope, rope as f32);
        for a in &mut self.axes {
            a.compose(&mut self.write, t_s);
        }
        let r = match self.link.write(&self.write).await {
            Ok(()) => {
                self.link
                    .read(&self.layout.read_blocks, &mut self.read)
                    .await
            }
            Err(e) => Err(e),
        };
        if let Err(e) = r {
            self.exchange_failed(e, now, t_s).await;
            return;
        }

        // Decode.
        self.watch.observe(self.read.u16(self.ctl_heartbeat), now);
        let mut events = Vec::new();
        for a in &mut self.axes {
            a.decode(&self.read, t_s, &mut events, &mut self.failures);
        }
        for e in events {
            self.event(t_s, e);
        }
    }
}
