//! Typed views of the register image for the control cycle: decoded once per
//! cycle, no string lookups (field addresses are resolved when the image is built).
//!
//! Each view has a fixed *packed* word sequence (the fields in layout order,
//! concatenated); [`InputSlots`]/[`OutputSlots`] say at which register address
//! each packed word lives in a given map. Clients (crane-sim, tests) use the
//! same encode/decode with the map's addresses.

use crate::config::WordOrder;

use super::codec::{WordReader, WordWriter};
use super::map::{RegisterMap, AXIS_INPUTS, AXIS_LEARNED, AXIS_OUTPUTS, CONTROLLER_OUTPUTS};

/// What the PLC wrote, decoded. Floats are raw: NaN/inf possible, validate.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlcInputs {
    pub heartbeat: u16,
    pub rope_length_m: f32,
    /// One per axis, in map (= config, by name) order.
    pub axes: Vec<AxisInputs>,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisInputs {
    pub position_m: f32,
    pub target_m: f32,
    pub command: u16,
    pub command_seq: u16,
}

/// What the daemon publishes each cycle.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ControllerOutputs {
    pub heartbeat: u16,
    /// bit 0 running, bit 1 PLC heartbeat alive, bit 2 any axis faulted.
    pub status: u16,
    /// Missed or late control cycles since start.
    pub overruns: u32,
    pub cycle_max_us: u32,
    pub connections: u16,
    pub uptime_s: u32,
    /// One per axis, in map order.
    pub axes: Vec<AxisOutputs>,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisOutputs {
    /// The last `command_seq` taken.
    pub command_ack: u16,
    /// 0 accepted, else the rejection (fault) code.
    pub command_result: u16,
    pub speed_ref_mps: f32,
    pub stage: u16,
    pub fault: u16,
    pub remaining_m: f32,
    pub sway_deg: f32,
    /// The value that caused the latched fault (diagnosis).
    pub fault_value: f32,
    /// Effective drive delay in use, s (`<axis>.learned_delay_s`).
    pub learned_delay_s: f32,
    /// Measured / commanded speed in use (`<axis>.learned_speed_ratio`).
    pub learned_speed_ratio: f32,
    /// Moves learned from since the last reset (`<axis>.learned_moves`).
    pub learned_moves: u16,
}

/// `controller.status` bits.
pub const STATUS_RUNNING: u16 = 1 << 0;
pub const STATUS_PLC_HEARTBEAT_ALIVE: u16 = 1 << 1;
pub const STATUS_ANY_AXIS_FAULTED: u16 = 1 << 2;

const INPUT_GLOBAL_WORDS: usize = 3;
const INPUT_AXIS_WORDS: usize = 6;
const OUTPUT_GLOBAL_WORDS: usize = 9;
const OUTPUT_AXIS_WORDS: usize = 12;
/// The learning block, after every axis's outputs (see [`AXIS_LEARNED`]).
const OUTPUT_AXIS_LEARNED_WORDS: usize = 5;

impl PlcInputs {
    /// Packed length for `axes` axes.
    pub fn packed_len(axes: usize) -> usize {
        INPUT_GLOBAL_WORDS + INPUT_AXIS_WORDS * axes
    }

    /// Decode the packed words of `axes` axes (missing words read as 0).
    pub fn decode(words: &[u16], axes: usize, order: WordOrder) -> PlcInputs {
        let mut out = PlcInputs::default();
        out.decode_into(words, axes, order);
        out
    }

    /// As [`decode`](Self::decode), into `self`, reusing its axis vector (the
    /// control cycle calls this so it does not allocate).
    pub fn decode_into(&mut self, words: &[u16], axes: usize, order: WordOrder) {
        let mut r = WordReader {
            words,
            pos: 0,
            order,
        };
        self.heartbeat = r.u16();
        self.rope_length_m = r.f32();
        self.axes.clear();
        self.axes.extend((0..axes).map(|_| AxisInputs {
            position_m: r.f32(),
            target_m: r.f32(),
            command: r.u16(),
            command_seq: r.u16(),
        }));
    }

    /// The packed words (for clients writing the PLC side, and tests).
    pub fn encode(&self, order: WordOrder) -> Vec<u16> {
        let mut out = Vec::with_capacity(Self::packed_len(self.axes.len()));
        let mut w = WordWriter {
            out: &mut out,
            order,
        };
        w.u16(self.heartbeat);
        w.f32(self.rope_length_m);
        for a in &self.axes {
            w.f32(a.position_m);
            w.f32(a.target_m);
            w.u16(a.command);
            w.u16(a.command_seq);
        }
        out
    }
}

impl ControllerOutputs {
    /// All-zero outputs for `axes` axes.
    pub fn zeroed(axes: usize) -> ControllerOutputs {
        ControllerOutputs {
            axes: vec![AxisOutputs::default(); axes],
            ..ControllerOutputs::default()
        }
    }

    pub fn packed_len(axes: usize) -> usize {
        OUTPUT_GLOBAL_WORDS + (OUTPUT_AXIS_WORDS + OUTPUT_AXIS_LEARNED_WORDS) * axes
    }

    /// The packed words. Exactly `packed_len(axes)` long: a vector with more
    /// or fewer axes than the map is cut or padded with zeros.
    pub fn encode(&self, axes: usize, order: WordOrder) -> Vec<u16> {
        let mut out = Vec::with_capacity(Self::packed_len(axes));
        self.encode_into(axes, order, &mut out);
        out
    }

    /// As [`encode`](Self::encode), into `out` (cleared first; no allocation
    /// once `out` has the capacity).
    pub fn encode_into(&self, axes: usize, order: WordOrder, out: &mut Vec<u16>) {
        out.clear();
        let mut w = WordWriter { out, order };
        w.u16(self.heartbeat);
        w.u16(self.status);
        w.u32(self.overruns);
        w.u32(self.cycle_max_us);
        w.u16(self.connections);
        w.u32(self.uptime_s);
        let zero = AxisOutputs::default();
        for i in 0..axes {
            let a = self.axes.get(i).unwrap_or(&zero);
            w.u16(a.command_ack);
            w.u16(a.command_result);
            w.f32(a.speed_ref_mps);
            w.u16(a.stage);
            w.u16(a.fault);
            w.f32(a.remaining_m);
            w.f32(a.sway_deg);
            w.f32(a.fault_value);
        }
        for i in 0..axes {
            let a = self.axes.get(i).unwrap_or(&zero);
            w.f32(a.learned_delay_s);
            w.f32(a.learned_speed_ratio);
            w.u16(a.learned_moves);
        }
    }

    pub fn decode(words: &[u16], axes: usize, order: WordOrder) -> ControllerOutputs {
        let mut r = WordReader {
            words,
            pos: 0,
            order,
        };
        let mut out = ControllerOutputs {
            heartbeat: r.u16(),
            status: r.u16(),
            overruns: r.u32(),
            cycle_max_us: r.u32(),
            connections: r.u16(),
            uptime_s: r.u32(),
            axes: (0..axes)
                .map(|_| AxisOutputs {
                    command_ack: r.u16(),
                    command_result: r.u16(),
                    speed_ref_mps: r.f32(),
                    stage: r.u16(),
                    fault: r.u16(),
                    remaining_m: r.f32(),
                    sway_deg: r.f32(),
                    fault_value: r.f32(),
                    ..AxisOutputs::default()
                })
                .collect(),
        };
        for a in &mut out.axes {
            a.learned_delay_s = r.f32();
            a.learned_speed_ratio = r.f32();
            a.learned_moves = r.u16();
        }
        out
    }
}

/// Register address of every packed input word, for one map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputSlots(pub Vec<u16>);
/// Register address of every packed output word, for one map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputSlots(pub Vec<u16>);

impl InputSlots {
    pub fn of(map: &RegisterMap) -> InputSlots {
        let mut names = vec!["plc.heartbeat".to_string(), "hoist.rope_length".to_string()];
        for a in map.axes() {
            names.extend(AXIS_INPUTS.iter().map(|(f, _)| format!("{a}.{f}")));
        }
        InputSlots(map.word_addresses(names.into_iter()))
    }
}

impl OutputSlots {
    pub fn of(map: &RegisterMap) -> OutputSlots {
        let mut names: Vec<String> = CONTROLLER_OUTPUTS
            .iter()
            .map(|(f, _)| format!("controller.{f}"))
            .collect();
        for a in map.axes() {
            names.extend(AXIS_OUTPUTS.iter().map(|(f, _)| format!("{a}.{f}")));
        }
        for a in map.axes() {
            names.extend(AXIS_LEARNED.iter().map(|(f, _)| format!("{a}.{f}")));
        }
        OutputSlots(map.word_addresses(names.into_iter()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn packed_lengths_match_the_map_field_lists() {
        let map = RegisterMap::from_config(&Config::default());
        assert_eq!(InputSlots::of(&map).0.len(), PlcInputs::packed_len(2));
        assert_eq!(
            OutputSlots::of(&map).0.len(),
            ControllerOutputs::packed_len(2)
        );
    }

    #[test]
    fn views_roundtrip() {
        let i = PlcInputs {
            heartbeat: 7,
            rope_length_m: 4.0,
            axes: vec![
                AxisInputs {
                    position_m: 1.5,
                    target_m: -2.0,
                    command: 1,
                    command_seq: 9
                };
                3
            ],
        };
        for o in [WordOrder::HighFirst, WordOrder::LowFirst] {
            assert_eq!(PlcInputs::decode(&i.encode(o), 3, o), i);
            let mut out = ControllerOutputs::zeroed(2);
            out.overruns = 0x1_0002;
            out.axes[1].sway_deg = -0.5;
            out.axes[1].fault_value = f32::NAN;
            out.axes[0].learned_delay_s = 0.2;
            out.axes[1].learned_speed_ratio = 0.985;
            out.axes[1].learned_moves = 3;
            let d = ControllerOutputs::decode(&out.encode(2, o), 2, o);
            assert_eq!(d.axes[0].learned_delay_s, 0.2);
            assert_eq!(d.axes[1].learned_speed_ratio, 0.985);
            assert_eq!(d.axes[1].learned_moves, 3);
            assert_eq!(d.overruns, 0x1_0002);
            assert_eq!(d.axes[1].sway_deg, -0.5);
            assert!(d.axes[1].fault_value.is_nan());
        }
    }
}
