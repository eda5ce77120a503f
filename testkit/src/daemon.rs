//! The real `crane-planner` binary on a loopback port, the register map read
//! from its own `map --format csv` output (the contract a PLC programmer
//! sees), and a tokio-modbus client that reads and writes fields by name.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::process::{Child, Command};
use std::sync::mpsc;
use std::time::Duration;

use tokio_modbus::client::{Context, Reader, Writer};
use tokio_modbus::prelude::*;

use crate::plc;
use crate::Bin;

/// One row of `crane-planner map --format csv`.
#[derive(Debug, Clone)]
pub struct Field {
    pub address: u16,
    pub ty: String,
    pub access: String,
}

#[derive(Debug, Clone)]
pub struct Map(pub HashMap<String, Field>);

impl Map {
    /// `bin map --format csv [--config config]`.
    pub fn from_binary(bin: Bin, config: Option<&std::path::Path>) -> Map {
        let mut cmd = Command::new(bin);
        cmd.args(["map", "--format", "csv"]);
        if let Some(c) = config {
            cmd.arg("--config").arg(c);
        }
        let out = cmd.output().expect("run crane-planner map");
        assert!(out.status.success(), "map failed: {out:?}");
        let text = String::from_utf8(out.stdout).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
        let (name, addr, ty, access) = (col("name"), col("address"), col("type"), col("access"));
        let mut m = HashMap::new();
        for l in lines.filter(|l| !l.is_empty()) {
            let c: Vec<&str> = l.split(',').collect();
            m.insert(
                c[name].to_string(),
                Field {
                    address: c[addr].parse().unwrap(),
                    ty: c[ty].to_string(),
                    access: c[access].to_string(),
                },
            );
        }
        Map(m)
    }

    /// The field `name` (an unknown name fails the test).
    pub fn get(&self, name: &str) -> &Field {
        self.0
            .get(name)
            .unwrap_or_else(|| panic!("no field {name}"))
    }

    /// The address of `name`.
    pub fn addr(&self, name: &str) -> u16 {
        self.get(name).address
    }

    /// Lowest and one-past-highest address of the map.
    pub fn span(&self) -> (u16, u16) {
        let lo = self.0.values().map(|f| f.address).min().unwrap();
        let hi = self
            .0
            .values()
            .map(|f| {
                f.address
                    + if f.ty == "f32" || f.ty.ends_with("32") {
                        2
                    } else {
                        1
                    }
            })
            .max()
            .unwrap();
        (lo, hi)
    }
}

/// The daemon as a child process; killed on drop.
pub struct Daemon {
    pub child: Child,
    /// Where its Modbus server listens (from its log).
    pub addr: SocketAddr,
    /// Its stderr (the log), line by line, after the `listening on` line.
    pub stderr: mpsc::Receiver<String>,
}

impl Daemon {
    /// `bin run --listen 127.0.0.1:0 <args>` (no `--listen` of its own in
    /// `args`), once it logs where it listens.
    pub fn start(bin: Bin, args: &[&str]) -> Daemon {
        Self::start_with_env(bin, args, &[])
    }

    /// [`Daemon::start`] with `env` set.
    // The child is owned by the returned `Daemon`, whose `Drop` kills and waits.
    #[allow(clippy::zombie_processes)]
    pub fn start_with_env(bin: Bin, args: &[&str], env: &[(&str, &str)]) -> Daemon {
        let mut cmd = Command::new(bin);
        cmd.arg("run");
        if !args.contains(&"--listen") {
            cmd.args(["--listen", "127.0.0.1:0"]);
        }
        cmd.args(args).envs(env.iter().copied());
        let (child, rx) = crate::log::spawn(&mut cmd);
        let deadline = std::time::Instant::now() + Duration::from_secs(20);
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            let line = rx
                .recv_timeout(left)
                .expect("daemon did not say where it listens");
            if let Some(rest) = line.split("listening on ").nth(1) {
                let addr: SocketAddr = rest.split_whitespace().next().unwrap().parse().unwrap();
                return Daemon {
                    child,
                    addr,
                    stderr: rx,
                };
            }
        }
    }

    /// SIGTERM and wait for the exit status.
    pub fn terminate(mut self) -> std::process::ExitStatus {
        let pid = self.child.id().to_string();
        Command::new("kill").args(["-TERM", &pid]).status().unwrap();
        let deadline = std::time::Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                return st;
            }
            assert!(std::time::Instant::now() < deadline, "daemon did not exit");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Stderr lines received so far.
    pub fn log_lines(&self) -> Vec<String> {
        self.stderr.try_iter().collect()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A tokio-modbus client of `addr` for `unit`.
pub async fn connect(addr: SocketAddr, unit: u8) -> Context {
    tokio_modbus::client::tcp::connect_slave(addr, Slave(unit))
        .await
        .expect("connect")
}

/// High word first, as docs/PLC.md's default.
pub use plc::{f32_words, words_f32};

impl plc::Fields for Map {
    fn address(&self, name: &str) -> u16 {
        self.addr(name)
    }
    fn span(&self) -> (u16, u16) {
        Map::span(self)
    }
}

/// A PLC's view of the daemon: named reads and writes.
pub struct Plc {
    pub ctx: Context,
    pub map: Map,
}

impl Plc {
    /// Connected to `addr` (unit 255), with `bin`'s default map.
    pub async fn new(bin: Bin, addr: SocketAddr) -> Plc {
        Plc {
            ctx: connect(addr, 255).await,
            map: Map::from_binary(bin, None),
        }
    }

    /// FC3 of `quantity` registers from `address` (a link error or an
    /// exception fails the test).
    pub async fn read_words(&mut self, address: u16, quantity: u16) -> Vec<u16> {
        self.ctx
            .read_holding_registers(address, quantity)
            .await
            .unwrap()
            .unwrap()
    }

    /// The u16 field `name` (one FC3).
    pub async fn read_u16(&mut self, name: &str) -> u16 {
        let a = self.map.addr(name);
        self.read_words(a, 1).await[0]
    }

    /// The f32 field `name` (one FC3).
    pub async fn read_f32(&mut self, name: &str) -> f32 {
        let a = self.map.addr(name);
        words_f32(&self.read_words(a, 2).await)
    }

    /// Wait (at most 2 s) until `controller.heartbeat` changes: a control
    /// cycle has published its outputs since this call.
    pub async fn next_cycle(&mut self) {
        let h0 = self.read_u16("controller.heartbeat").await;
        let deadline = std::time::Instant::now() + Duration::from_secs(2);
        while self.read_u16("controller.heartbeat").await == h0 {
            assert!(
                std::time::Instant::now() < deadline,
                "no control cycle in 2 s"
            );
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    }

    /// Write the u16 field `name` (one FC6).
    pub async fn write_u16(&mut self, name: &str, v: u16) {
        let a = self.map.addr(name);
        self.ctx.write_single_register(a, v).await.unwrap().unwrap();
    }

    /// Write the f32 field `name` (one FC16).
    pub async fn write_f32(&mut self, name: &str, v: f32) {
        let a = self.map.addr(name);
        self.ctx
            .write_multiple_registers(a, &f32_words(v))
            .await
            .unwrap()
            .unwrap();
    }
}
/// Write `toml` as `config.toml` in `dir`; its path.
pub fn config_file(dir: &tempfile::TempDir, toml: &str) -> std::path::PathBuf {
    let p = dir.path().join("config.toml");
    std::fs::write(&p, toml).unwrap();
    p
}

/// A current-thread tokio runtime for a test's Modbus client.
pub fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

/// The control cycle runs: `controller.heartbeat` advances by at least 10 in 300 ms.
pub fn assert_control_cycles_run(bin: Bin, addr: SocketAddr) {
    rt().block_on(async {
        let mut plc = Plc::new(bin, addr).await;
        let h0 = plc.read_u16("controller.heartbeat").await;
        tokio::time::sleep(Duration::from_millis(300)).await;
        let h1 = plc.read_u16("controller.heartbeat").await;
        assert!(h1.wrapping_sub(h0) >= 10, "cycles stopped: {h0} → {h1}");
    });
}

/// A reference change between two reads `dt_s` apart, per control cycle
/// (`crane_sim::ramp_step::per_cycle`, in the f32 the registers carry).
pub fn step_per_cycle(dv_mps: f32, dt_s: f32) -> f32 {
    crane_sim::ramp_step::per_cycle(f64::from(dv_mps), f64::from(dt_s)) as f32
}
