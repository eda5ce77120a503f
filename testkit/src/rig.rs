//! A PLC with an ideal crane (positions integrate the speed references), as
//! the fault-injection and connection tests drive it: it can connect from a
//! chosen loopback source address, reconnect, and lie about any input.

use std::net::{IpAddr, SocketAddr};
use std::time::{Duration, Instant};

use tokio_modbus::client::Context;
use tokio_modbus::prelude::*;

use crate::daemon::{rt, step_per_cycle, Daemon, Map};
use crate::plc::PlcBlock;
use crate::Bin;

/// A ramp at a0 = v_max/t1 ≈ 0.25 m/s² changes by ≈ 0.0025 m/s per 10 ms
/// cycle; with the PLC's own jitter a step above this is a jump, not a ramp.
pub const MAX_RAMP_STEP_MPS: f32 = 0.03;
/// `controller.status` bit 1.
pub const STATUS_PLC_ALIVE: u16 = crane_core::contract::status::PLC_ALIVE;

/// The axes of the default config, in map order.
pub const AXES: [&str; 2] = ["bridge", "trolley"];
/// The trolley's index in [`AXES`].
pub const TROLLEY: usize = 1;

/// A TCP connection to `addr` from `local` (any port); Linux routes all of
/// 127/8 to loopback, so 127.0.0.2 is a second "host".
pub async fn connect_from(
    local: IpAddr,
    addr: SocketAddr,
) -> std::io::Result<tokio::net::TcpStream> {
    let sock = tokio::net::TcpSocket::new_v4()?;
    sock.bind(SocketAddr::new(local, 0))?;
    sock.connect(addr).await
}

/// A Modbus client (unit 255) of `addr` from the local address `local`.
pub async fn modbus_from(local: IpAddr, addr: SocketAddr) -> std::io::Result<Context> {
    let s = connect_from(local, addr).await?;
    Ok(tokio_modbus::client::tcp::attach_slave(s, Slave(255)))
}

/// A test against `bin` started with `args`: a [`Rig`] from 127.0.0.1
/// (after its 10 cycles) runs `test`. Returns the daemon (for its log); it
/// stops when dropped.
pub fn with_rig(bin: Bin, args: &[&str], test: impl AsyncFnOnce(&mut Rig)) -> Daemon {
    let d = Daemon::start(bin, args);
    rt().block_on(async {
        let mut r = Rig::new(bin, d.addr).await;
        test(&mut r).await;
    });
    d
}

/// The PLC ([`PlcBlock`], which it derefs to) and its ideal crane.
pub struct Rig {
    pub plc: PlcBlock<Map>,
    pub addr: SocketAddr,
    pub local: IpAddr,
    /// True positions of the ideal crane, per axis.
    pub pos: [f32; 2],
    /// Written as `trolley.position` instead of the true position.
    pub trolley_position: Option<f32>,
    pub rope_m: f32,
    pub seq: [u16; 2],
    pub last: Instant,
    pub refs: [f32; 2],
    /// Largest |Δ speed_ref| between two PLC cycles on the trolley.
    pub max_step: f32,
    /// Largest |speed_ref| seen on any axis.
    pub max_abs_ref: f32,
}

impl Rig {
    /// Connect from 127.0.0.1 and run 10 cycles.
    pub async fn new(bin: Bin, addr: SocketAddr) -> Rig {
        Self::from(bin, IpAddr::from([127, 0, 0, 1]), addr).await
    }

    /// Connect from `local` (with `bin`'s default map) and run 10 cycles.
    pub async fn from(bin: Bin, local: IpAddr, addr: SocketAddr) -> Rig {
        let ctx = modbus_from(local, addr).await.expect("PLC connect");
        let mut r = Rig {
            plc: PlcBlock::new(ctx, Map::from_binary(bin, None)),
            addr,
            local,
            pos: [3.0, 5.0],
            trolley_position: None,
            rope_m: 4.0,
            seq: [0; 2],
            last: Instant::now(),
            refs: [0.0; 2],
            max_step: 0.0,
            max_abs_ref: 0.0,
        };
        for _ in 0..10 {
            r.tick().await;
        }
        r.seq = [r.u16("bridge.command_ack"), r.u16("trolley.command_ack")];
        r
    }

    /// Close the connection and open a new one from the same address.
    pub async fn reconnect(&mut self) {
        let _ = self.ctx.disconnect().await;
        self.ctx = modbus_from(self.local, self.addr)
            .await
            .expect("PLC reconnect");
    }

    /// `fault` of axis `axis` from the last read.
    pub fn fault(&self, axis: usize) -> u16 {
        self.u16(&format!("{}.fault", AXES[axis]))
    }

    /// `stage` of axis `axis` from the last read.
    pub fn stage(&self, axis: usize) -> u16 {
        self.u16(&format!("{}.stage", AXES[axis]))
    }

    /// One PLC cycle: read everything, integrate, write heartbeat, rope and
    /// positions, sleep 10 ms.
    pub async fn tick(&mut self) {
        let dt = self.last.elapsed().as_secs_f32();
        self.last = Instant::now();
        self.read_all().await;
        for (i, axis) in AXES.iter().enumerate() {
            let v = self.f32(&format!("{axis}.speed_ref"));
            assert!(v.is_finite(), "{axis}.speed_ref = {v}");
            self.pos[i] += v * dt;
            if i == TROLLEY {
                self.max_step = self.max_step.max(step_per_cycle(v - self.refs[i], dt));
            }
            self.max_abs_ref = self.max_abs_ref.max(v.abs());
            self.refs[i] = v;
        }
        self.plc.beat().await;
        let rope = self.rope_m;
        self.write_f32("hoist.rope_length", rope).await;
        let bridge = self.pos[0];
        self.write_f32("bridge.position", bridge).await;
        let trolley = self.trolley_position.unwrap_or(self.pos[TROLLEY]);
        self.write_f32("trolley.position", trolley).await;
        tokio::time::sleep(Duration::from_millis(10)).await;
    }

    /// `n` PLC cycles.
    pub async fn ticks(&mut self, n: usize) {
        for _ in 0..n {
            self.tick().await;
        }
    }

    /// Write target, command and the next command_seq (command and seq in
    /// one FC16: they are adjacent).
    pub async fn send(&mut self, axis: usize, command: u16, target_m: f32) -> u16 {
        self.seq[axis] = self.seq[axis].wrapping_add(1);
        let seq = self.seq[axis];
        self.plc.command(AXES[axis], command, target_m, seq).await;
        seq
    }

    /// Send a command and wait for its acknowledgement: (result, stage, fault).
    pub async fn command(&mut self, axis: usize, command: u16, target_m: f32) -> (u16, u16, u16) {
        let seq = self.send(axis, command, target_m).await;
        let name = AXES[axis];
        for _ in 0..100 {
            self.tick().await;
            if self.u16(&format!("{name}.command_ack")) == seq {
                return (
                    self.u16(&format!("{name}.command_result")),
                    self.u16(&format!("{name}.stage")),
                    self.u16(&format!("{name}.fault")),
                );
            }
        }
        panic!("command {command} (seq {seq}) on {name} never acknowledged");
    }

    /// `n` cycles during which neither axis may have a speed reference.
    pub async fn assert_still(&mut self, n: usize, what: &str) {
        for _ in 0..n {
            self.tick().await;
            assert_eq!(self.refs, [0.0, 0.0], "{what}: the crane moved");
        }
    }

    /// Reset the trolley's fault and check it cleared.
    pub async fn reset_ok(&mut self, what: &str) {
        let (result, stage, fault) = self.command(TROLLEY, 3, 0.0).await;
        assert_eq!((result, fault), (0, 0), "{what}: reset refused");
        assert_ne!(stage, 8, "{what}: still faulted after reset");
    }

    /// The fault's cause is gone: two cycles for the daemon to see it, then
    /// [`Rig::reset_ok`].
    pub async fn reset_once_cleared(&mut self, what: &str) {
        self.ticks(2).await;
        self.reset_ok(what).await;
    }

    /// Tick until the trolley reports `stage` (or `limit` passes).
    pub async fn until_stage(&mut self, stage: u16, limit: Duration) -> bool {
        let end = Instant::now() + limit;
        while self.stage(TROLLEY) != stage && Instant::now() < end {
            self.tick().await;
        }
        self.stage(TROLLEY) == stage
    }
}

impl std::ops::Deref for Rig {
    type Target = PlcBlock<Map>;
    fn deref(&self) -> &PlcBlock<Map> {
        &self.plc
    }
}

impl std::ops::DerefMut for Rig {
    fn deref_mut(&mut self) -> &mut PlcBlock<Map> {
        &mut self.plc
    }
}
