//! The Modbus link to the daemon: (re)connect with backoff, the PLC block
//! written with FC16, the controller block read with FC3 and decoded.

use std::time::{Duration, Instant};

use tokio::time::timeout;
use tokio_modbus::client::{Client, Context, Reader, Writer};
use tokio_modbus::Slave;

use super::axis::sway_state;
use super::{Sim, ACK_TIMEOUT_S, BACKOFF_MAX, BACKOFF_MIN, CONNECT_TIMEOUT, REQUEST_TIMEOUT};
use crate::report::Learned;

/// Why an exchange failed.
pub(super) enum ExchangeError {
    /// Transport error or timeout: the connection is dropped and re-made.
    Broken(String),
    /// The daemon answered with a Modbus exception: the link is fine, the
    /// request was refused (e.g. a layout that is not the daemon's).
    Exception(String),
}

pub(super) struct Link {
    pub(super) ctx: Option<Context>,
    pub(super) next_attempt: Instant,
    pub(super) backoff: Duration,
    /// `drop_connection` keeps the link down until then.
    pub(super) down_until: Option<Instant>,
    pub(super) connects: u32,
    pub(super) exceptions: u32,
}

impl Sim<'_> {
    pub(super) async fn disconnect(&mut self, now: Instant, t_s: f64, why: &str) {
        if let Some(mut ctx) = self.link.ctx.take() {
            let _ = timeout(REQUEST_TIMEOUT, ctx.disconnect()).await;
            self.event(t_s, why.to_string());
        }
        for a in &mut self.axes {
            a.prev_ref_mps = None;
            a.speed_ref_mps = 0.0;
        }
        self.link.next_attempt = now + self.link.backoff;
        self.link.backoff = (self.link.backoff * 2).min(BACKOFF_MAX);
    }

    pub(super) async fn connect(&mut self, now: Instant, t_s: f64) {
        if self.link.down_until.is_some_and(|u| now < u) || now < self.link.next_attempt {
            return;
        }
        self.link.down_until = None;
        let attempt = timeout(
            CONNECT_TIMEOUT,
            tokio_modbus::client::tcp::connect_slave(self.opts.connect, Slave(self.opts.unit_id)),
        )
        .await;
        match attempt {
            Ok(Ok(ctx)) => {
                self.link.ctx = Some(ctx);
                self.link.connects += 1;
                self.link.backoff = BACKOFF_MIN;
                if self.link.connects > 1 {
                    self.event(t_s, format!("reconnected to {}", self.opts.connect));
                }
            }
            _ => {
                self.link.next_attempt = now + self.link.backoff;
                self.link.backoff = (self.link.backoff * 2).min(BACKOFF_MAX);
            }
        }
    }

    /// Read every controller block into the read image. `Err` = link broken.
    pub(super) async fn read_all(&mut self) -> Result<(), ExchangeError> {
        let blocks: Vec<_> = self.layout.read_blocks.clone();
        for (i, b) in blocks.iter().enumerate() {
            let Some(ctx) = self.link.ctx.as_mut() else {
                return Err(ExchangeError::Broken("not connected".into()));
            };
            match timeout(REQUEST_TIMEOUT, ctx.read_holding_registers(b.start, b.len)).await {
                Ok(Ok(Ok(words))) => self.read.set_block(i, &words),
                Ok(Ok(Err(exc))) => {
                    self.link.exceptions += 1;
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

    pub(super) async fn write_all(&mut self) -> Result<(), ExchangeError> {
        let blocks: Vec<(u16, Vec<u16>)> = self
            .write
            .blocks()
            .map(|(b, w)| (b.start, w.to_vec()))
            .collect();
        for (start, words) in blocks {
            let Some(ctx) = self.link.ctx.as_mut() else {
                return Err(ExchangeError::Broken("not connected".into()));
            };
            match timeout(REQUEST_TIMEOUT, ctx.write_multiple_registers(start, &words)).await {
                Ok(Ok(Ok(()))) => {}
                Ok(Ok(Err(exc))) => {
                    self.link.exceptions += 1;
                    return Err(ExchangeError::Exception(format!(
                        "FC16 {start}+{}: exception {exc:?}",
                        words.len()
                    )));
                }
                Ok(Err(e)) => return Err(ExchangeError::Broken(format!("FC16: {e}"))),
                Err(_) => return Err(ExchangeError::Broken("FC16: timeout".into())),
            }
        }
        Ok(())
    }

    pub(super) async fn exchange_failed(&mut self, e: ExchangeError, now: Instant, t_s: f64) {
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
        if self.link.ctx.is_none() {
            self.connect(now, t_s).await;
            if self.link.ctx.is_none() {
                return;
            }
        }
        if !self.synced {
            // A PLC coming up reads back the acks so that its first write
            // does not look like a new command.
            if let Err(e) = self.read_all().await {
                self.exchange_failed(e, now, t_s).await;
                return;
            }
            for a in &mut self.axes {
                a.seq = self.read.u16(a.slots.command_ack);
                a.ack = a.seq;
            }
            self.synced = true;
        }

        // Compose the PLC block.
        if !self.heartbeat_stopped {
            self.plc_heartbeat = self.plc_heartbeat.wrapping_add(1);
        }
        self.write.set_u16(self.heartbeat, self.plc_heartbeat);
        self.write
            .set_f32(self.rope, self.scenario.rope_length_m as f32);
        let t_opt = Some(t_s);
        for i in 0..self.axes.len() {
            if let Some(a) = self.axes.get_mut(i) {
                let laser = a.laser_m(t_opt) as f32;
                let (p, tg, c, s) = (
                    a.slots.position,
                    a.slots.target,
                    a.slots.command,
                    a.slots.command_seq,
                );
                let (target, command, seq) = (a.target_m as f32, a.command, a.seq);
                self.write.set_f32(p, laser);
                self.write.set_f32(tg, target);
                self.write.set_u16(c, command);
                self.write.set_u16(s, seq);
            }
        }
        let r = match self.write_all().await {
            Ok(()) => self.read_all().await,
            Err(e) => Err(e),
        };
        if let Err(e) = r {
            self.exchange_failed(e, now, t_s).await;
            return;
        }

        // Decode.
        let hb = self.read.u16(self.ctl_heartbeat);
        if self.ctl_hb != Some(hb) {
            self.ctl_hb = Some(hb);
            self.ctl_hb_changed = now;
            self.hb_changes = self.hb_changes.saturating_add(1);
        }
        let mut events = Vec::new();
        for a in &mut self.axes {
            let r = &self.read;
            let speed_ref = f64::from(r.f32(a.slots.speed_ref));
            // A non-finite reference would be a daemon bug; a PLC takes it as 0.
            let speed_ref = if speed_ref.is_finite() {
                speed_ref
            } else {
                0.0
            };
            if let Some(prev) = a.prev_ref_mps {
                a.max_ref_step_mps = a.max_ref_step_mps.max((speed_ref - prev).abs());
            }
            a.prev_ref_mps = Some(speed_ref);
            a.speed_ref_mps = speed_ref;
            a.max_speed_ref_mps = a.max_speed_ref_mps.max(speed_ref.abs());
            let stage = r.u16(a.slots.stage);
            let fault = r.u16(a.slots.fault);
            if fault != 0 && fault != a.fault {
                events.push(format!("{}: fault {fault} latched (stage {stage})", a.name));
                if !a.faults_seen.contains(&fault) {
                    a.faults_seen.push(fault);
                }
            }
            a.stage = stage;
            a.fault = fault;
            a.remaining_m = f64::from(r.f32(a.slots.remaining));
            a.sway_deg = f64::from(r.f32(a.slots.sway));
            a.ack = r.u16(a.slots.command_ack);
            a.result = r.u16(a.slots.command_result);
            a.learned = Learned {
                delay_s: f64::from(r.f32(a.slots.learned_delay)),
                speed_ratio: f64::from(r.f32(a.slots.learned_speed_ratio)),
                moves: r.u16(a.slots.learned_moves),
            };
            if let Some(p) = &a.pending {
                if a.ack == p.seq {
                    let result = a.result;
                    if let Some(rec) = a.commands.get_mut(p.record) {
                        rec.result = Some(result);
                        if result == 0 && rec.command == 1 {
                            a.move_target_m = Some(rec.target_m);
                            a.move_started_s = Some(p.issued_t_s);
                            a.move_time_s = None;
                            a.learned_at_start = a.learned;
                            let (th, w) = sway_state(&a.plant);
                            a.sway_at_start = (th, w, a.plant.time_s());
                        }
                    }
                    events.push(format!(
                        "{}: seq {} acknowledged, result {result}{}",
                        a.name,
                        p.seq,
                        if result == 0 {
                            " (accepted)"
                        } else {
                            " (rejected)"
                        }
                    ));
                    if let Some(want) = p.expect_result {
                        if want != result {
                            self.failures.push(format!(
                                "{}: command seq {} answered {result}, expected {want}",
                                a.name, p.seq
                            ));
                        }
                    }
                    a.pending = None;
                } else if t_s - p.issued_t_s > ACK_TIMEOUT_S && self.synced {
                    self.failures.push(format!(
                        "{}: no command_ack for seq {} within {ACK_TIMEOUT_S} s",
                        a.name, p.seq
                    ));
                    events.push(format!("{}: seq {} never acknowledged", a.name, p.seq));
                    a.pending = None;
                }
            }
        }
        for e in events {
            self.event(t_s, e);
        }
    }
}
