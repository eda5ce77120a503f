//! The register layout as the simulated PLC sees it: names → addresses, taken
//! from the daemon's own [`RegisterMap`] (built from the same config), never
//! hard-coded. Also groups fields into contiguous blocks so that one FC16 /
//! FC3 request covers as much as the layout allows, and encodes/decodes
//! values per the configured word order.

use std::collections::BTreeMap;

use crane_core::config::WordOrder;
use crane_core::contract::for_each_field;
use crane_core::registers::codec::{decode_u32, encode_u32};
use crane_core::registers::{Access, Field, FieldType, RegisterMap};

/// Protocol limits of FC16 and FC3: the one definition in the core library.
pub use crane_core::registers::protocol::{
    MAX_READ_QUANTITY as MAX_READ_WORDS, MAX_WRITE_QUANTITY as MAX_WRITE_WORDS,
};

/// One field, reduced to what the client needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot {
    pub address: u16,
    pub ty: FieldType,
}

impl Slot {
    /// The slot of a field of the daemon's map.
    pub fn of(f: &Field) -> Slot {
        Slot {
            address: f.address,
            ty: f.ty,
        }
    }
    pub fn words(self) -> u16 {
        self.ty.words()
    }
}

/// A run of contiguous registers, read or written with one request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Block {
    pub start: u16,
    pub len: u16,
}

impl Block {
    fn contains(&self, slot: Slot) -> bool {
        let a = u32::from(slot.address);
        let s = u32::from(self.start);
        a >= s && a + u32::from(slot.words()) <= s + u32::from(self.len)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LayoutError {
    #[error("the register map has no field {0:?} (is the daemon's config the same as the sim's?)")]
    Missing(String),
    #[error("field {name:?} is {found}, the sim expects {expected}")]
    Type {
        name: String,
        found: &'static str,
        expected: &'static str,
    },
}

/// The layout plus the blocks the cycle uses.
#[derive(Debug, Clone)]
pub struct Layout {
    slots: BTreeMap<String, Slot>,
    word_order: WordOrder,
    axes: Vec<String>,
    /// Every PLC-written field, grouped into contiguous FC16 requests.
    pub write_blocks: Vec<Block>,
    /// Every controller field, grouped into contiguous FC3 requests.
    pub read_blocks: Vec<Block>,
}

fn blocks(mut slots: Vec<Slot>, max: u16) -> Vec<Block> {
    slots.sort_by_key(|s| s.address);
    let mut out: Vec<Block> = Vec::new();
    for s in slots {
        if let Some(b) = out.last_mut() {
            let end = u32::from(b.start) + u32::from(b.len);
            if end == u32::from(s.address)
                && u32::from(b.len) + u32::from(s.words()) <= u32::from(max)
            {
                b.len += s.words();
                continue;
            }
        }
        out.push(Block {
            start: s.address,
            len: s.words(),
        });
    }
    out
}

impl Layout {
    /// Build from the daemon's map and check every field of the contract's
    /// table exists with the table's type.
    pub fn from_map(map: &RegisterMap) -> Result<Self, LayoutError> {
        let slots: BTreeMap<String, Slot> = map
            .fields()
            .iter()
            .map(|f| (f.name.clone(), Slot::of(f)))
            .collect();
        let with_access = |access: Access| -> Vec<Slot> {
            map.fields()
                .iter()
                .filter(|f| f.access == access)
                .map(Slot::of)
                .collect()
        };
        let plc = with_access(Access::Plc);
        let ctl = with_access(Access::Controller);
        let layout = Layout {
            slots,
            word_order: map.word_order(),
            axes: map.axes().to_vec(),
            write_blocks: blocks(plc, MAX_WRITE_WORDS),
            read_blocks: blocks(ctl, MAX_READ_WORDS),
        };
        // Every field of the contract's table, with the table's type.
        let mut need: Vec<(String, FieldType)> = Vec::new();
        let axes = layout.axes.clone();
        for_each_field(axes.len(), |axis, spec| {
            let axis = axis.and_then(|i| axes.get(i)).map(String::as_str);
            need.push((spec.full_name(axis), spec.ty));
        });
        for (name, ty) in need {
            let slot = layout.slot(&name)?;
            if slot.ty != ty {
                return Err(LayoutError::Type {
                    name,
                    found: slot.ty.as_str(),
                    expected: ty.as_str(),
                });
            }
        }
        Ok(layout)
    }

    pub fn axes(&self) -> &[String] {
        &self.axes
    }

    pub fn slot(&self, name: &str) -> Result<Slot, LayoutError> {
        self.slots
            .get(name)
            .copied()
            .ok_or_else(|| LayoutError::Missing(name.to_string()))
    }

    pub fn word_order(&self) -> WordOrder {
        self.word_order
    }
}

/// Local copy of a set of blocks (the PLC's data block mirrored to the daemon).
#[derive(Debug, Clone)]
pub struct Image {
    blocks: Vec<(Block, Vec<u16>)>,
    word_order: WordOrder,
}

impl Image {
    pub fn new(blocks: &[Block], word_order: WordOrder) -> Self {
        Self {
            blocks: blocks
                .iter()
                .map(|b| (b.clone(), vec![0; usize::from(b.len)]))
                .collect(),
            word_order,
        }
    }

    pub fn blocks(&self) -> impl Iterator<Item = (&Block, &[u16])> {
        self.blocks.iter().map(|(b, w)| (b, w.as_slice()))
    }

    /// Replace a block's words after a read (ignored when the length differs).
    pub fn set_block(&mut self, index: usize, words: &[u16]) {
        if let Some((_, w)) = self.blocks.get_mut(index) {
            if w.len() == words.len() {
                w.copy_from_slice(words);
            }
        }
    }

    fn words_mut(&mut self, slot: Slot) -> Option<&mut [u16]> {
        let (b, w) = self.blocks.iter_mut().find(|(b, _)| b.contains(slot))?;
        let off = usize::from(slot.address - b.start);
        w.get_mut(off..off + usize::from(slot.words()))
    }

    fn words(&self, slot: Slot) -> Option<&[u16]> {
        let (b, w) = self.blocks.iter().find(|(b, _)| b.contains(slot))?;
        let off = usize::from(slot.address - b.start);
        w.get(off..off + usize::from(slot.words()))
    }

    pub fn set_u16(&mut self, slot: Slot, v: u16) {
        if let Some(w) = self.words_mut(slot) {
            if let Some(x) = w.first_mut() {
                *x = v;
            }
        }
    }

    pub fn set_f32(&mut self, slot: Slot, v: f32) {
        let order = self.word_order;
        if let Some(w) = self.words_mut(slot) {
            let pair = encode_u32(v.to_bits(), order);
            if w.len() == 2 {
                w.copy_from_slice(&pair);
            }
        }
    }

    pub fn u16(&self, slot: Slot) -> u16 {
        self.words(slot)
            .and_then(|w| w.first().copied())
            .unwrap_or(0)
    }

    pub fn f32(&self, slot: Slot) -> f32 {
        match self.words(slot) {
            Some(&[a, b]) => f32::from_bits(decode_u32([a, b], self.word_order)),
            _ => f32::NAN,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_layout_writes_the_plc_blocks_in_two_requests() {
        // 0–14, and manual mode's 58–63 with the destinations' 64–65 and the sway
        // sensor's 66–71 (each appended after every other field): one block.
        let cfg = crane_core::config::Config::default();
        let layout = Layout::from_map(&RegisterMap::from_config(&cfg)).expect("layout");
        assert_eq!(
            layout.write_blocks,
            [Block { start: 0, len: 15 }, Block { start: 58, len: 14 }]
        );
        assert!(!layout.read_blocks.is_empty());
        assert_eq!(layout.axes().len(), 2);
    }

    #[test]
    fn image_round_trips_values_in_both_word_orders() {
        for order in [WordOrder::HighFirst, WordOrder::LowFirst] {
            let blocks = vec![Block { start: 10, len: 3 }];
            let mut img = Image::new(&blocks, order);
            let f = Slot {
                address: 11,
                ty: FieldType::F32,
            };
            let u = Slot {
                address: 10,
                ty: FieldType::U16,
            };
            img.set_f32(f, 3.25);
            img.set_u16(u, 7);
            assert_eq!(img.f32(f), 3.25);
            assert_eq!(img.u16(u), 7);
            // Outside every block: ignored, reads as NaN / 0.
            let out = Slot {
                address: 12,
                ty: FieldType::F32,
            };
            img.set_f32(out, 1.0);
            assert!(img.f32(out).is_nan());
        }
        assert_eq!(encode_u32(0x4048_0000, WordOrder::HighFirst), [0x4048, 0]);
        assert_eq!(decode_u32([0, 0x4048], WordOrder::LowFirst), 0x4048_0000);
    }

    /// The sim's layout and the daemon's image agree on every field: what the
    /// sim writes is what the control cycle reads, what the cycle publishes is
    /// what the sim reads (default and moved layouts, both word orders).
    #[test]
    fn the_sim_image_round_trips_through_the_daemon_image() {
        use crane_core::contract::Access;
        use crane_core::registers::{
            AxisInputs, ControllerOutputs, PlcInputs, RegisterBank, SharedImage,
        };
        let moved = "[registers]\nword_order = \"low_first\"\nbase_address = 400\n\
                     [registers.addresses]\n\"trolley.target\" = 9000\n\"controller.status\" = 9010\n";
        for cfg in [
            crane_core::config::Config::default(),
            crane_core::config::from_toml_str(moved).expect("config"),
        ] {
            let map = RegisterMap::from_config(&cfg);
            let layout = Layout::from_map(&map).expect("layout");
            let daemon = SharedImage::new(map.clone());
            let n = layout.axes().len();
            let inputs = PlcInputs {
                heartbeat: 9,
                rope_length_m: 4.5,
                axes: (0..n)
                    .map(|i| AxisInputs {
                        position_m: i as f32 + 0.25,
                        target_m: 8.0,
                        command: 1,
                        command_seq: 3 + i as u16,
                        mode: 1,
                        manual_speed_mps: -0.5 * i as f32,
                        destination: 40 + i as u16,
                        sway_sensor_m: 0.01 * i as f32,
                        sway_sensor_seq: 7 + i as u16,
                        position_stamp_s: None,
                    })
                    .collect(),
            };
            let mut out = ControllerOutputs::zeroed(n);
            out.heartbeat = 5;
            out.status = 0b1011;
            for (i, a) in out.axes.iter_mut().enumerate() {
                a.command_ack = 40 + i as u16;
                a.sway_deg = 1.25 - i as f32;
                a.learned_speed_ratio = 0.98;
            }
            let mut sim_out = Image::new(&layout.write_blocks, layout.word_order());
            let mut sim_in = Image::new(&layout.read_blocks, layout.word_order());
            daemon.publish(&out);
            for (i, b) in layout.read_blocks.clone().iter().enumerate() {
                sim_in.set_block(i, &daemon.read(b.start, b.len).expect("read"));
            }
            let axes = layout.axes().to_vec();
            for_each_field(n, |axis, spec| {
                let name = spec.full_name(axis.and_then(|i| axes.get(i)).map(String::as_str));
                let slot = layout.slot(&name).expect("slot");
                let (view, img) = match spec.access {
                    Access::Plc => (inputs.get(axis, spec.id), &mut sim_out),
                    Access::Controller => (out.get(axis, spec.id), &mut sim_in),
                };
                match (spec.access, view) {
                    (Access::Plc, Some(crane_core::registers::Value::U16(v))) => {
                        img.set_u16(slot, v)
                    }
                    (Access::Plc, Some(crane_core::registers::Value::F32(v))) => {
                        img.set_f32(slot, v)
                    }
                    (Access::Controller, Some(crane_core::registers::Value::U16(v))) => {
                        assert_eq!(img.u16(slot), v, "{name}")
                    }
                    (Access::Controller, Some(crane_core::registers::Value::F32(v))) => {
                        assert_eq!(img.f32(slot), v, "{name}")
                    }
                    _ => assert_eq!(spec.ty, FieldType::U32, "{name}"),
                }
            });
            for (b, words) in sim_out.blocks() {
                daemon.write(b.start, words).expect("write");
            }
            assert_eq!(daemon.snapshot_inputs(), inputs);
        }
    }

    #[test]
    fn blocks_split_at_gaps_and_protocol_limits() {
        let s = |a, ty| Slot { address: a, ty };
        let b = blocks(
            vec![
                s(5, FieldType::U16),
                s(0, FieldType::F32),
                s(2, FieldType::U16),
            ],
            125,
        );
        assert_eq!(
            b,
            vec![Block { start: 0, len: 3 }, Block { start: 5, len: 1 }]
        );
        let many: Vec<Slot> = (0..200).map(|a| s(a, FieldType::U16)).collect();
        let b = blocks(many, 123);
        assert_eq!(b.len(), 2);
        assert_eq!(b[0].len, 123);
    }
}
