//! Typed views of the register image for the control cycle: decoded once per
//! cycle, no string lookups (field addresses are resolved when the image is built).
//!
//! Each view has a fixed *packed* word sequence (the fields of
//! [`crate::contract::BLOCKS`] with its access, in layout order, concatenated); [`InputSlots`]/[`OutputSlots`] say at which register address
//! each packed word lives in a given map. Clients (crane-sim, tests) use the
//! same encode/decode with the map's addresses.

use crate::config::WordOrder;

use crate::contract::fields::{self, for_each_field, Access, FieldId};

use super::codec::{Value, WordReader, WordWriter};
use super::map::RegisterMap;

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
    /// `<axis>.mode` as written ([`crate::contract::Mode`] code; validate).
    pub mode: u16,
    /// `<axis>.manual_speed`, m/s (raw: NaN/inf possible).
    pub manual_speed_mps: f32,
    /// Not a register: when `position_m` arrived, s on the control cycle's clock
    /// (the shell converts the image's arrival instant; `None`: unknown, the cycle
    /// then takes its own time). Decoding leaves it `None`.
    pub position_stamp_s: Option<f64>,
}

/// What the daemon publishes each cycle.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ControllerOutputs {
    pub heartbeat: u16,
    /// [`crate::contract::StatusBit`] masks.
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
    /// [`crate::contract::CommandResult`] code.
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

impl Value {
    fn f32_or_zero(self) -> f32 {
        match self {
            Value::F32(v) => v,
            _ => 0.0,
        }
    }
    fn u16_or_zero(self) -> u16 {
        match self {
            Value::U16(v) => v,
            _ => 0,
        }
    }
    fn u32_or_zero(self) -> u32 {
        match self {
            Value::U32(v) => v,
            _ => 0,
        }
    }
}

impl PlcInputs {
    /// Packed length for `axes` axes.
    pub fn packed_len(axes: usize) -> usize {
        fields::words(axes, Access::Plc)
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
        self.axes.clear();
        self.axes.resize(axes, AxisInputs::default());
        for_each_field(axes, |axis, spec| {
            if spec.access == Access::Plc {
                let v = r.value(spec.ty);
                self.set(axis, spec.id, v);
            }
        });
    }

    /// The packed words (for clients writing the PLC side, and tests).
    pub fn encode(&self, order: WordOrder) -> Vec<u16> {
        let axes = self.axes.len();
        let mut out = Vec::with_capacity(Self::packed_len(axes));
        let mut w = WordWriter {
            out: &mut out,
            order,
        };
        for_each_field(axes, |axis, spec| {
            if spec.access == Access::Plc {
                w.value(spec.ty, self.get(axis, spec.id));
            }
        });
        out
    }

    /// The value of field `id` (of axis `axis`); `None` for a field this view
    /// does not hold.
    pub fn get(&self, axis: Option<usize>, id: FieldId) -> Option<Value> {
        match axis {
            None => match id {
                FieldId::PlcHeartbeat => Some(Value::U16(self.heartbeat)),
                FieldId::RopeLength => Some(Value::F32(self.rope_length_m)),
                _ => None,
            },
            Some(i) => {
                let a = self.axes.get(i)?;
                match id {
                    FieldId::Position => Some(Value::F32(a.position_m)),
                    FieldId::Target => Some(Value::F32(a.target_m)),
                    FieldId::Command => Some(Value::U16(a.command)),
                    FieldId::CommandSeq => Some(Value::U16(a.command_seq)),
                    FieldId::Mode => Some(Value::U16(a.mode)),
                    FieldId::ManualSpeed => Some(Value::F32(a.manual_speed_mps)),
                    _ => None,
                }
            }
        }
    }

    /// Set field `id` (of axis `axis`); false for a field this view does not hold.
    pub fn set(&mut self, axis: Option<usize>, id: FieldId, v: Value) -> bool {
        match axis {
            None => match id {
                FieldId::PlcHeartbeat => self.heartbeat = v.u16_or_zero(),
                FieldId::RopeLength => self.rope_length_m = v.f32_or_zero(),
                _ => return false,
            },
            Some(i) => {
                let Some(a) = self.axes.get_mut(i) else {
                    return false;
                };
                match id {
                    FieldId::Position => a.position_m = v.f32_or_zero(),
                    FieldId::Target => a.target_m = v.f32_or_zero(),
                    FieldId::Command => a.command = v.u16_or_zero(),
                    FieldId::CommandSeq => a.command_seq = v.u16_or_zero(),
                    FieldId::Mode => a.mode = v.u16_or_zero(),
                    FieldId::ManualSpeed => a.manual_speed_mps = v.f32_or_zero(),
                    _ => return false,
                }
            }
        }
        true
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
        fields::words(axes, Access::Controller)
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
        for_each_field(axes, |axis, spec| {
            if spec.access == Access::Controller {
                w.value(spec.ty, self.get(axis, spec.id));
            }
        });
    }

    pub fn decode(words: &[u16], axes: usize, order: WordOrder) -> ControllerOutputs {
        let mut r = WordReader {
            words,
            pos: 0,
            order,
        };
        let mut out = ControllerOutputs::zeroed(axes);
        for_each_field(axes, |axis, spec| {
            if spec.access == Access::Controller {
                let v = r.value(spec.ty);
                out.set(axis, spec.id, v);
            }
        });
        out
    }

    /// The value of field `id` (of axis `axis`); `None` for a field this view
    /// does not hold (an axis beyond the vector reads as zero).
    pub fn get(&self, axis: Option<usize>, id: FieldId) -> Option<Value> {
        match axis {
            None => match id {
                FieldId::Heartbeat => Some(Value::U16(self.heartbeat)),
                FieldId::Status => Some(Value::U16(self.status)),
                FieldId::Overruns => Some(Value::U32(self.overruns)),
                FieldId::CycleMaxUs => Some(Value::U32(self.cycle_max_us)),
                FieldId::Connections => Some(Value::U16(self.connections)),
                FieldId::UptimeS => Some(Value::U32(self.uptime_s)),
                _ => None,
            },
            Some(i) => {
                let zero = AxisOutputs::default();
                let a = self.axes.get(i).unwrap_or(&zero);
                match id {
                    FieldId::CommandAck => Some(Value::U16(a.command_ack)),
                    FieldId::CommandResult => Some(Value::U16(a.command_result)),
                    FieldId::SpeedRef => Some(Value::F32(a.speed_ref_mps)),
                    FieldId::Stage => Some(Value::U16(a.stage)),
                    FieldId::Fault => Some(Value::U16(a.fault)),
                    FieldId::Remaining => Some(Value::F32(a.remaining_m)),
                    FieldId::Sway => Some(Value::F32(a.sway_deg)),
                    FieldId::FaultValue => Some(Value::F32(a.fault_value)),
                    FieldId::LearnedDelayS => Some(Value::F32(a.learned_delay_s)),
                    FieldId::LearnedSpeedRatio => Some(Value::F32(a.learned_speed_ratio)),
                    FieldId::LearnedMoves => Some(Value::U16(a.learned_moves)),
                    _ => None,
                }
            }
        }
    }

    /// Set field `id` (of axis `axis`); false for a field this view does not hold.
    pub fn set(&mut self, axis: Option<usize>, id: FieldId, v: Value) -> bool {
        match axis {
            None => match id {
                FieldId::Heartbeat => self.heartbeat = v.u16_or_zero(),
                FieldId::Status => self.status = v.u16_or_zero(),
                FieldId::Overruns => self.overruns = v.u32_or_zero(),
                FieldId::CycleMaxUs => self.cycle_max_us = v.u32_or_zero(),
                FieldId::Connections => self.connections = v.u16_or_zero(),
                FieldId::UptimeS => self.uptime_s = v.u32_or_zero(),
                _ => return false,
            },
            Some(i) => {
                let Some(a) = self.axes.get_mut(i) else {
                    return false;
                };
                match id {
                    FieldId::CommandAck => a.command_ack = v.u16_or_zero(),
                    FieldId::CommandResult => a.command_result = v.u16_or_zero(),
                    FieldId::SpeedRef => a.speed_ref_mps = v.f32_or_zero(),
                    FieldId::Stage => a.stage = v.u16_or_zero(),
                    FieldId::Fault => a.fault = v.u16_or_zero(),
                    FieldId::Remaining => a.remaining_m = v.f32_or_zero(),
                    FieldId::Sway => a.sway_deg = v.f32_or_zero(),
                    FieldId::FaultValue => a.fault_value = v.f32_or_zero(),
                    FieldId::LearnedDelayS => a.learned_delay_s = v.f32_or_zero(),
                    FieldId::LearnedSpeedRatio => a.learned_speed_ratio = v.f32_or_zero(),
                    FieldId::LearnedMoves => a.learned_moves = v.u16_or_zero(),
                    _ => return false,
                }
            }
        }
        true
    }
}

/// Register address of every packed input word, for one map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputSlots(pub Vec<u16>);
/// Register address of every packed output word, for one map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputSlots(pub Vec<u16>);

/// Map names of the fields with `access`, in packed order.
fn packed_names(map: &RegisterMap, access: Access) -> Vec<String> {
    let axes = map.axes();
    let mut names = Vec::new();
    for_each_field(axes.len(), |axis, spec| {
        if spec.access == access {
            names.push(spec.full_name(axis.and_then(|i| axes.get(i)).map(String::as_str)));
        }
    });
    names
}

impl InputSlots {
    pub fn of(map: &RegisterMap) -> InputSlots {
        InputSlots(map.word_addresses(packed_names(map, Access::Plc).into_iter()))
    }
}

impl OutputSlots {
    pub fn of(map: &RegisterMap) -> OutputSlots {
        OutputSlots(map.word_addresses(packed_names(map, Access::Controller).into_iter()))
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
    fn every_table_field_has_a_view_member() {
        let mut i = PlcInputs {
            axes: vec![AxisInputs::default(); 2],
            ..PlcInputs::default()
        };
        let mut o = ControllerOutputs::zeroed(2);
        for_each_field(2, |axis, spec| {
            let v = match spec.ty {
                crate::contract::FieldType::F32 => Value::F32(1.5),
                crate::contract::FieldType::U32 => Value::U32(70_000),
                _ => Value::U16(3),
            };
            let held = match spec.access {
                Access::Plc => i.set(axis, spec.id, v) && i.get(axis, spec.id) == Some(v),
                Access::Controller => o.set(axis, spec.id, v) && o.get(axis, spec.id) == Some(v),
            };
            assert!(held, "{:?} has no member in its view", spec.id);
        });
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
                    command_seq: 9,
                    mode: 1,
                    manual_speed_mps: -0.75,
                    position_stamp_s: None,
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
