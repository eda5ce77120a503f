//! The PLC's side of the Modbus contract as the tests and the benchmarks play
//! it: the whole register block read with one FC3 and its fields looked up by
//! name, `plc.heartbeat` counted up, inputs written with FC16, and a command
//! written the way docs/PLC.md asks (target first, then `command` and the new
//! `command_seq` in one FC16).
//!
//! Free of the test binaries' environment so that the load bench uses it too;
//! the field addresses come from any [`Fields`] (the tests' map from
//! `crane-planner map`, the library's map).

use tokio_modbus::client::{Context, Reader, Writer};

/// Where the contract's fields are.
pub trait Fields {
    /// Address of `name` (panics on an unknown name: a harness bug).
    fn address(&self, name: &str) -> u16;
    /// Lowest and one-past-highest address of the map.
    fn span(&self) -> (u16, u16);
}

/// The library's map (the bench's PLC, which has no test binary's `map` output).
impl Fields for crane_core::registers::RegisterMap {
    fn address(&self, name: &str) -> u16 {
        self.field(name)
            .map(|f| f.address)
            .unwrap_or_else(|| panic!("no field {name}"))
    }
    fn span(&self) -> (u16, u16) {
        let s = crane_core::registers::RegisterMap::span(self);
        (s.start as u16, s.end as u16)
    }
}

/// The PLC end of one Modbus connection.
pub struct PlcBlock<F> {
    pub ctx: Context,
    pub map: F,
    /// The block as last read, from the map's lowest address on.
    pub regs: Vec<u16>,
    /// The last `plc.heartbeat` written.
    pub heartbeat: u16,
}

/// `v` as two registers, high word first (docs/PLC.md's default).
pub fn f32_words(v: f32) -> [u16; 2] {
    let b = v.to_bits();
    [(b >> 16) as u16, b as u16]
}

/// The f32 of two registers, high word first (NaN from fewer than two).
pub fn words_f32(w: &[u16]) -> f32 {
    match w {
        [hi, lo, ..] => f32::from_bits((u32::from(*hi) << 16) | u32::from(*lo)),
        _ => f32::NAN,
    }
}

impl<F: Fields> PlcBlock<F> {
    /// On `ctx`, with the fields of `map`; nothing read yet.
    pub fn new(ctx: Context, map: F) -> Self {
        Self {
            ctx,
            map,
            regs: Vec::new(),
            heartbeat: 0,
        }
    }

    /// Index of `name` in [`Self::regs`].
    pub fn at(&self, name: &str) -> usize {
        usize::from(self.map.address(name) - self.map.span().0)
    }

    /// From the last read of the whole block (0 before the first).
    pub fn u16(&self, name: &str) -> u16 {
        self.regs.get(self.at(name)).copied().unwrap_or(0)
    }

    /// From the last read of the whole block (NaN before the first).
    pub fn f32(&self, name: &str) -> f32 {
        words_f32(self.regs.get(self.at(name)..).unwrap_or(&[]))
    }

    /// Read the whole block (one FC3).
    pub async fn read_all(&mut self) {
        let (lo, hi) = self.map.span();
        self.regs = self
            .ctx
            .read_holding_registers(lo, hi - lo)
            .await
            .expect("PLC link lost (read)")
            .expect("PLC read refused");
    }

    /// Write the f32 field `name` (one FC16).
    pub async fn write_f32(&mut self, name: &str, v: f32) {
        let a = self.map.address(name);
        self.ctx
            .write_multiple_registers(a, &f32_words(v))
            .await
            .expect("PLC link lost (write)")
            .expect("PLC write refused");
    }

    /// `plc.heartbeat` + 1 (one FC6).
    pub async fn beat(&mut self) {
        self.heartbeat = self.heartbeat.wrapping_add(1);
        let a = self.map.address("plc.heartbeat");
        self.ctx
            .write_single_register(a, self.heartbeat)
            .await
            .expect("PLC link lost (heartbeat)")
            .expect("PLC heartbeat refused");
    }

    /// Write `<axis>.target`, then `command` and `seq` in one FC16 (they are adjacent).
    pub async fn command(&mut self, axis: &str, command: u16, target_m: f32, seq: u16) {
        self.write_f32(&format!("{axis}.target"), target_m).await;
        let a = self.map.address(&format!("{axis}.command"));
        assert_eq!(self.map.address(&format!("{axis}.command_seq")), a + 1);
        self.ctx
            .write_multiple_registers(a, &[command, seq])
            .await
            .expect("PLC link lost (command)")
            .expect("PLC command refused");
    }
}
