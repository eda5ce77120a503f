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
    /// `<axis>.destination`: the `[[destinations]]` id command 6 takes (0 none).
    pub destination: u16,
    /// `<axis>.sway_sensor`, m (raw: NaN = no valid reading).
    pub sway_sensor_m: f32,
    /// `<axis>.sway_sensor_seq`: changes with every new sensor sample.
    pub sway_sensor_seq: u16,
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
    /// [`crate::contract::SwaySource`] code (`<axis>.sway_source`).
    pub sway_source: u16,
}

/// A register type a view member holds: to a [`Value`] and back (a value of
/// another type reads as zero).
trait Member: Sized {
    fn value(self) -> Value;
    fn or_zero(v: Value) -> Self;
}

macro_rules! member {
    ($($t:ty => $variant:ident, $zero:expr;)+) => {$(
        impl Member for $t {
            fn value(self) -> Value {
                Value::$variant(self)
            }
            fn or_zero(v: Value) -> Self {
                match v {
                    Value::$variant(x) => x,
                    _ => $zero,
                }
            }
        }
    )+};
}

member! {
    f32 => F32, 0.0;
    u16 => U16, 0;
    u32 => U32, 0;
}

/// A view's `get` and `set`, from its table of fields: `FieldId => member` for
/// the global fields and for each axis's. `beyond_reads_zero`: `get` of an axis
/// beyond the vector reads as a default axis (else `None`); `set` of one is
/// refused.
macro_rules! view_fields {
    (
        $view:ident, $axis:ident, beyond_reads_zero: $beyond_zero:literal;
        global { $($g:ident => $gm:ident,)+ }
        axis { $($a:ident => $am:ident,)+ }
    ) => {
        impl $view {
            /// The value of field `id` (of axis `axis`); `None` for a field this
            /// view does not hold.
            pub fn get(&self, axis: Option<usize>, id: FieldId) -> Option<Value> {
                match axis {
                    None => match id {
                        $(FieldId::$g => Some(self.$gm.value()),)+
                        _ => None,
                    },
                    Some(i) => {
                        let zero = $axis::default();
                        let a = match self.axes.get(i) {
                            Some(a) => a,
                            None if $beyond_zero => &zero,
                            None => return None,
                        };
                        match id {
                            $(FieldId::$a => Some(a.$am.value()),)+
                            _ => None,
                        }
                    }
                }
            }

            /// Set field `id` (of axis `axis`); false for a field this view does
            /// not hold.
            pub fn set(&mut self, axis: Option<usize>, id: FieldId, v: Value) -> bool {
                match axis {
                    None => match id {
                        $(FieldId::$g => self.$gm = Member::or_zero(v),)+
                        _ => return false,
                    },
                    Some(i) => {
                        let Some(a) = self.axes.get_mut(i) else {
                            return false;
                        };
                        match id {
                            $(FieldId::$a => a.$am = Member::or_zero(v),)+
                            _ => return false,
                        }
                    }
                }
                true
            }
        }
    };
}

view_fields! {
    PlcInputs, AxisInputs, beyond_reads_zero: false;
    global {
        PlcHeartbeat => heartbeat,
        RopeLength => rope_length_m,
    }
    axis {
        Position => position_m,
        Target => target_m,
        Command => command,
        CommandSeq => command_seq,
        Mode => mode,
        ManualSpeed => manual_speed_mps,
        Destination => destination,
        SwaySensor => sway_sensor_m,
        SwaySensorSeq => sway_sensor_seq,
    }
}

view_fields! {
    ControllerOutputs, AxisOutputs, beyond_reads_zero: true;
    global {
        Heartbeat => heartbeat,
        Status => status,
        Overruns => overruns,
        CycleMaxUs => cycle_max_us,
        Connections => connections,
        UptimeS => uptime_s,
    }
    axis {
        CommandAck => command_ack,
        CommandResult => command_result,
        SpeedRef => speed_ref_mps,
        Stage => stage,
        Fault => fault,
        Remaining => remaining_m,
        Sway => sway_deg,
        FaultValue => fault_value,
        LearnedDelayS => learned_delay_s,
        LearnedSpeedRatio => learned_speed_ratio,
        LearnedMoves => learned_moves,
        SwaySource => sway_source,
    }
}

/// Decode the packed words of the fields with `access` for `axes` axes, each
/// into `set` (missing words read as 0).
fn decode_fields(
    words: &[u16],
    axes: usize,
    order: WordOrder,
    access: Access,
    mut set: impl FnMut(Option<usize>, FieldId, Value),
) {
    let mut r = WordReader {
        words,
        pos: 0,
        order,
    };
    for_each_field(axes, |axis, spec| {
        if spec.access == access {
            set(axis, spec.id, r.value(spec.ty));
        }
    });
}

/// Append the packed words of the fields with `access` for `axes` axes, each
/// as `get` answers it (a field it does not hold as zeros).
fn encode_fields(
    out: &mut Vec<u16>,
    axes: usize,
    order: WordOrder,
    access: Access,
    get: impl Fn(Option<usize>, FieldId) -> Option<Value>,
) {
    let mut w = WordWriter { out, order };
    for_each_field(axes, |axis, spec| {
        if spec.access == access {
            w.value(spec.ty, get(axis, spec.id));
        }
    });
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
        self.axes.clear();
        self.axes.resize(axes, AxisInputs::default());
        decode_fields(words, axes, order, Access::Plc, |axis, id, v| {
            self.set(axis, id, v);
        });
    }

    /// The packed words (for clients writing the PLC side, and tests).
    pub fn encode(&self, order: WordOrder) -> Vec<u16> {
        let axes = self.axes.len();
        let mut out = Vec::with_capacity(Self::packed_len(axes));
        encode_fields(&mut out, axes, order, Access::Plc, |axis, id| {
            self.get(axis, id)
        });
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
        encode_fields(out, axes, order, Access::Controller, |axis, id| {
            self.get(axis, id)
        });
    }

    pub fn decode(words: &[u16], axes: usize, order: WordOrder) -> ControllerOutputs {
        let mut out = ControllerOutputs::zeroed(axes);
        decode_fields(words, axes, order, Access::Controller, |axis, id, v| {
            out.set(axis, id, v);
        });
        out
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
                    destination: 12,
                    sway_sensor_m: 0.03,
                    sway_sensor_seq: 41,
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
            out.axes[1].sway_source = 2;
            let d = ControllerOutputs::decode(&out.encode(2, o), 2, o);
            assert_eq!(d.axes[0].learned_delay_s, 0.2);
            assert_eq!(d.axes[1].sway_source, 2);
            assert_eq!(d.axes[1].learned_speed_ratio, 0.985);
            assert_eq!(d.axes[1].learned_moves, 3);
            assert_eq!(d.overruns, 0x1_0002);
            assert_eq!(d.axes[1].sway_deg, -0.5);
            assert!(d.axes[1].fault_value.is_nan());
        }
    }
}
