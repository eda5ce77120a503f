//! The register field table: every field the daemon serves, in layout order,
//! with its wire type, who writes it, its unit and its one-line description.
//! The layout (addresses), the typed views' encoders/decoders, the map export
//! and crane-sim iterate over [`BLOCKS`]; nothing else lists the fields.
//!
//! New fields go into a new block at the end (or at the end of the last
//! block) so that no default address moves: PLC programs hard-code them.
//! Adding one: a [`FieldId`] variant, a [`FieldSpec`] in [`BLOCKS`], the
//! member in its view and the `get`/`set` arms in `registers::views` (the
//! views' unit test fails until every field has them), then regenerate the
//! docs (`UPDATE_DOCS=1 cargo test --test docs_register_table`).

use super::codes::{Command, CommandResult, FaultCode, Mode, Stage, StatusBit, SwaySource};

/// Wire type of a field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FieldType {
    U16,
    I16,
    U32,
    I32,
    F32,
}

impl FieldType {
    /// Registers the value takes.
    pub const fn words(self) -> u16 {
        match self {
            FieldType::U16 | FieldType::I16 => 1,
            FieldType::U32 | FieldType::I32 | FieldType::F32 => 2,
        }
    }
    /// Name as printed in the map (`u16`, `f32`, ...).
    pub const fn as_str(self) -> &'static str {
        match self {
            FieldType::U16 => "u16",
            FieldType::I16 => "i16",
            FieldType::U32 => "u32",
            FieldType::I32 => "i32",
            FieldType::F32 => "f32",
        }
    }
}

/// Who writes a field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Access {
    /// Written by the PLC (clients may write it).
    Plc,
    /// Written by the daemon; read-only to clients.
    Controller,
}

impl Access {
    pub const fn as_str(self) -> &'static str {
        match self {
            Access::Plc => "plc",
            Access::Controller => "controller",
        }
    }
}

/// Which value a field carries (the typed views map each to a struct member).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FieldId {
    PlcHeartbeat,
    RopeLength,
    Position,
    Target,
    Command,
    CommandSeq,
    Heartbeat,
    Status,
    Overruns,
    CycleMaxUs,
    Connections,
    UptimeS,
    CommandAck,
    CommandResult,
    SpeedRef,
    Stage,
    Fault,
    Remaining,
    Sway,
    FaultValue,
    LearnedDelayS,
    LearnedSpeedRatio,
    LearnedMoves,
    Mode,
    ManualSpeed,
    Destination,
    SwaySensor,
    SwaySensorSeq,
    SwaySource,
}

/// A field's description: plain text, or text built from the contract codes
/// (so the map never restates a code list by hand).
#[derive(Debug, Clone, Copy)]
pub enum Doc {
    Text(&'static str),
    Codes(fn() -> String),
}

impl Doc {
    /// One line, never a comma (the CSV has no quoting).
    pub fn text(self) -> String {
        match self {
            Doc::Text(s) => s.to_string(),
            Doc::Codes(f) => f(),
        }
    }
}

/// One field of the table.
#[derive(Debug, Clone, Copy)]
pub struct FieldSpec {
    pub id: FieldId,
    /// The full name for a global field (`plc.heartbeat`), the part after
    /// `<axis>.` for a per-axis one (`position`).
    pub name: &'static str,
    pub ty: FieldType,
    pub access: Access,
    /// Physical unit; empty when the value has none.
    pub unit: &'static str,
    pub doc: Doc,
}

impl FieldSpec {
    /// The register map name: `name`, or `<axis>.name` for a per-axis field.
    pub fn full_name(&self, axis: Option<&str>) -> String {
        match axis {
            Some(a) => format!("{a}.{}", self.name),
            None => self.name.to_string(),
        }
    }
}

/// Whether a block's fields exist once or once per axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    Global,
    /// Repeated for every axis, in config order (the whole block per axis).
    PerAxis,
}

/// Consecutive fields of the automatic layout.
#[derive(Debug, Clone, Copy)]
pub struct Block {
    pub scope: Scope,
    pub fields: &'static [FieldSpec],
}

const fn f(
    id: FieldId,
    name: &'static str,
    ty: FieldType,
    access: Access,
    unit: &'static str,
    doc: Doc,
) -> FieldSpec {
    FieldSpec {
        id,
        name,
        ty,
        access,
        unit,
        doc,
    }
}

use Access::{Controller, Plc};
use Doc::{Codes, Text};
use FieldType::{F32, U16, U32};

/// Every field in automatic-layout order (one line per field: a table).
#[rustfmt::skip]
pub const BLOCKS: &[Block] = &[
    Block {
        scope: Scope::Global,
        fields: &[
            f(FieldId::PlcHeartbeat, "plc.heartbeat", U16, Plc, "", Codes(plc_heartbeat_doc)),
            f(FieldId::RopeLength, "hoist.rope_length", F32, Plc, "m", Text("pivot to load centre of mass from the hoist's absolute encoder")),
        ],
    },
    Block {
        scope: Scope::PerAxis,
        fields: &[
            f(FieldId::Position, "position", F32, Plc, "m", Text("laser-measured position along the axis")),
            f(FieldId::Target, "target", F32, Plc, "m", Text("where to go (taken with the command)")),
            f(FieldId::Command, "command", U16, Plc, "", Codes(command_doc)),
            f(FieldId::CommandSeq, "command_seq", U16, Plc, "", Text("the command (with the target) is taken when this value changes")),
        ],
    },
    Block {
        scope: Scope::Global,
        fields: &[
            f(FieldId::Heartbeat, "controller.heartbeat", U16, Controller, "", Text("+1 every control cycle so the PLC can watch the daemon")),
            f(FieldId::Status, "controller.status", U16, Controller, "bits", Codes(status_doc)),
            f(FieldId::Overruns, "controller.overruns", U32, Controller, "cycles", Text("control cycles missed or late since start")),
            f(FieldId::CycleMaxUs, "controller.cycle_max_us", U32, Controller, "us", Text("longest control cycle computation since start")),
            f(FieldId::Connections, "controller.connections", U16, Controller, "", Text("open Modbus/TCP connections")),
            f(FieldId::UptimeS, "controller.uptime_s", U32, Controller, "s", Text("seconds since the daemon started")),
        ],
    },
    Block {
        scope: Scope::PerAxis,
        fields: &[
            f(FieldId::CommandAck, "command_ack", U16, Controller, "", Text("the last command_seq taken (accepted or rejected)")),
            f(FieldId::CommandResult, "command_result", U16, Controller, "", Codes(command_result_doc)),
            f(FieldId::SpeedRef, "speed_ref", F32, Controller, "m/s", Text("speed reference for the drive; + towards larger positions")),
            f(FieldId::Stage, "stage", U16, Controller, "", Codes(stage_doc)),
            f(FieldId::Fault, "fault", U16, Controller, "", Codes(fault_doc)),
            f(FieldId::Remaining, "remaining", F32, Controller, "m", Text("target - position")),
            f(FieldId::Sway, "sway", F32, Controller, "deg", Text("the load sway estimate: the planner's model or fused with the sway sensor (see sway_source)")),
            f(FieldId::FaultValue, "fault_value", F32, Controller, "", Text("the value that caused the latched fault (for diagnosis)")),
        ],
    },
    // Learning (issue 9), appended after every other field.
    Block {
        scope: Scope::PerAxis,
        fields: &[
            f(FieldId::LearnedDelayS, "learned_delay_s", F32, Controller, "s", Text("effective drive delay in use (the config's dead_time_s until learned)")),
            f(FieldId::LearnedSpeedRatio, "learned_speed_ratio", F32, Controller, "", Text("measured / commanded speed in use (1.0 until learned)")),
            f(FieldId::LearnedMoves, "learned_moves", U16, Controller, "", Codes(learned_moves_doc)),
        ],
    },
    // Manual mode (issue 11), appended after every other field: a second PLC block.
    Block {
        scope: Scope::PerAxis,
        fields: &[
            f(FieldId::Mode, "mode", U16, Plc, "", Codes(mode_doc)),
            f(FieldId::ManualSpeed, "manual_speed", F32, Plc, "m/s", Text("the operator's speed request (joystick) in manual mode; signed: + towards larger positions")),
        ],
    },
    // Destinations (issue 24), appended after every other field.
    Block {
        scope: Scope::PerAxis,
        fields: &[
            f(FieldId::Destination, "destination", U16, Plc, "", Codes(destination_doc)),
        ],
    },
    // Sway sensor (issue 22), appended after every other field: a PLC block, then
    // a controller block.
    Block {
        scope: Scope::PerAxis,
        fields: &[
            f(FieldId::SwaySensor, "sway_sensor", F32, Plc, "m", Text("sway sensor: the load's horizontal offset from the point below the trolley along the axis (+ towards larger positions); NaN = no valid reading")),
            f(FieldId::SwaySensorSeq, "sway_sensor_seq", U16, Plc, "", Text("changes with every new sway sensor sample")),
        ],
    },
    Block {
        scope: Scope::PerAxis,
        fields: &[
            f(FieldId::SwaySource, "sway_source", U16, Controller, "", Codes(sway_source_doc)),
        ],
    },
];

fn destination_doc() -> String {
    format!(
        "[[destinations]] id taken with command {} (0 none; the map lists the ids)",
        Command::Destination.code()
    )
}

fn sway_source_doc() -> String {
    joined(&SwaySource::ALL, " / ", |s| {
        format!("{} {}", s.code(), s.name())
    })
}

/// `entry` of each of `items`, joined by `sep`: a code listing in a field's doc.
fn joined<T: Copy>(items: &[T], sep: &str, entry: impl Fn(T) -> String) -> String {
    let v: Vec<String> = items.iter().map(|&t| entry(t)).collect();
    v.join(sep)
}

fn mode_doc() -> String {
    let modes = joined(&Mode::ALL, " / ", |m| format!("{} {}", m.code(), m.name()));
    format!("{modes}; a change is taken at standstill")
}

fn plc_heartbeat_doc() -> String {
    format!(
        "the PLC changes it every cycle; unchanged for control.heartbeat_timeout_ms means fault {} on every axis",
        FaultCode::HeartbeatLost.code()
    )
}

fn command_doc() -> String {
    joined(&Command::ALL, " / ", |c| {
        format!("{} {}", c.code(), c.name())
    })
}

fn status_doc() -> String {
    joined(&StatusBit::ALL, " / ", |b| {
        format!("bit {} {}", b.bit(), b.name())
    })
}

fn command_result_doc() -> String {
    format!(
        "{} accepted; else the fault code why the last command was rejected; {} not run (daemon restarted)",
        CommandResult::Accepted.code(),
        CommandResult::NotRunAfterRestart.code()
    )
}

fn stage_doc() -> String {
    joined(&Stage::ALL, " ", |s| format!("{} {}", s.code(), s.name()))
}

fn fault_doc() -> String {
    format!(
        "0 none; else the latched fault code ({}); cleared by command {}",
        joined(&FaultCode::ALL, " ", |c| format!(
            "{} {}",
            c.code(),
            c.name()
        )),
        Command::Reset.code()
    )
}

fn learned_moves_doc() -> String {
    format!(
        "completed moves learned from since the last reset (command {})",
        Command::Forget.code()
    )
}

/// Call `each(axis, spec)` for every field instance in layout order (`axis`
/// is the axis index of a per-axis field). Allocates nothing.
pub fn for_each_field(axes: usize, mut each: impl FnMut(Option<usize>, &'static FieldSpec)) {
    for b in BLOCKS {
        match b.scope {
            Scope::Global => b.fields.iter().for_each(|s| each(None, s)),
            Scope::PerAxis => {
                for a in 0..axes {
                    b.fields.iter().for_each(|s| each(Some(a), s));
                }
            }
        }
    }
}

/// Registers taken by the fields with `access` of `axes` axes.
pub fn words(axes: usize, access: Access) -> usize {
    let mut n = 0;
    for_each_field(axes, |_, s| {
        if s.access == access {
            n += usize::from(s.ty.words());
        }
    });
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_and_names_are_unique_and_descriptions_have_no_commas() {
        let mut ids = Vec::new();
        let mut names = Vec::new();
        for_each_field(1, |a, s| {
            ids.push(s.id);
            names.push(s.full_name(a.map(|_| "x")));
            let d = s.doc.text();
            assert!(!d.contains(',') && !d.contains('\n'), "{}: {d}", s.name);
        });
        let n = ids.len();
        ids.sort_by_key(|i| format!("{i:?}"));
        ids.dedup();
        names.sort();
        names.dedup();
        assert_eq!((ids.len(), names.len()), (n, n));
    }

    #[test]
    fn the_default_blocks_have_the_documented_sizes() {
        // 0–14 PLC block, 15–57 controller block, 58–63 manual PLC block, 64–65
        // destination block, 66–71 sway sensor PLC block and 72–73 sway source for
        // two axes (docs/PLC.md).
        assert_eq!(words(2, Access::Plc), 15 + 6 + 2 + 6);
        assert_eq!(words(2, Access::Controller), 43 + 2);
    }
}
