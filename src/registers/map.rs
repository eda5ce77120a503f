//! The register map: every field's name, address, type and access, derived
//! from the config. [`layout`] is the single place the addresses are computed;
//! config validation calls it too, so a validated config always has a map.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::ops::Range;

use crate::config::{Config, WordOrder};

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
    pub fn words(self) -> u16 {
        match self {
            FieldType::U16 | FieldType::I16 => 1,
            FieldType::U32 | FieldType::I32 | FieldType::F32 => 2,
        }
    }
    /// Name as printed in the map (`u16`, `f32`, ...).
    pub fn as_str(self) -> &'static str {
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
    pub fn as_str(self) -> &'static str {
        match self {
            Access::Plc => "plc",
            Access::Controller => "controller",
        }
    }
}

/// One field of the map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    pub name: String,
    /// 0-based Modbus address of the first register.
    pub address: u16,
    pub ty: FieldType,
    pub access: Access,
    /// Physical unit; empty when the value has none.
    pub unit: &'static str,
    /// One line, never a comma (the CSV has no quoting).
    pub description: String,
}

impl Field {
    /// Addresses the field occupies (end exclusive; u32 so 65535 + 1 fits).
    pub fn range(&self) -> Range<u32> {
        let a = u32::from(self.address);
        a..a + u32::from(self.ty.words())
    }
}

struct Spec {
    name: String,
    ty: FieldType,
    access: Access,
    unit: &'static str,
    description: String,
}

fn spec(name: String, ty: FieldType, access: Access, unit: &'static str, d: &str) -> Spec {
    Spec {
        name,
        ty,
        access,
        unit,
        description: d.to_string(),
    }
}

/// Per-axis PLC fields in layout order (the typed views follow the same order).
pub(crate) const AXIS_INPUTS: &[(&str, FieldType)] = &[
    ("position", FieldType::F32),
    ("target", FieldType::F32),
    ("command", FieldType::U16),
    ("command_seq", FieldType::U16),
];
/// Global controller fields in layout order.
pub(crate) const CONTROLLER_OUTPUTS: &[(&str, FieldType)] = &[
    ("heartbeat", FieldType::U16),
    ("status", FieldType::U16),
    ("overruns", FieldType::U32),
    ("cycle_max_us", FieldType::U32),
    ("connections", FieldType::U16),
    ("uptime_s", FieldType::U32),
];
/// Per-axis controller fields in layout order.
pub(crate) const AXIS_OUTPUTS: &[(&str, FieldType)] = &[
    ("command_ack", FieldType::U16),
    ("command_result", FieldType::U16),
    ("speed_ref", FieldType::F32),
    ("stage", FieldType::U16),
    ("fault", FieldType::U16),
    ("remaining", FieldType::F32),
    ("sway", FieldType::F32),
    ("fault_value", FieldType::F32),
];

/// Per-axis learning fields, appended after every other field (issue 9) so
/// that no address of the earlier layout moves.
pub(crate) const AXIS_LEARNED: &[(&str, FieldType)] = &[
    ("learned_delay_s", FieldType::F32),
    ("learned_speed_ratio", FieldType::F32),
    ("learned_moves", FieldType::U16),
];

fn axis_learned_doc(field: &str) -> (&'static str, &'static str) {
    match field {
        "learned_delay_s" => (
            "s",
            "effective drive delay in use (the config's dead_time_s until learned)",
        ),
        "learned_speed_ratio" => ("", "measured / commanded speed in use (1.0 until learned)"),
        _ => (
            "",
            "completed moves learned from since the last reset (command 4)",
        ),
    }
}

fn axis_input_doc(field: &str) -> (&'static str, &'static str) {
    match field {
        "position" => ("m", "laser-measured position along the axis"),
        "target" => ("m", "where to go (taken with the command)"),
        "command" => (
            "",
            "0 none / 1 move to target / 2 controlled stop / 3 reset fault / 4 forget what was learned",
        ),
        _ => (
            "",
            "the command (with the target) is taken when this value changes",
        ),
    }
}

fn controller_doc(field: &str) -> (&'static str, &'static str) {
    match field {
        "heartbeat" => ("", "+1 every control cycle so the PLC can watch the daemon"),
        "status" => (
            "bits",
            "bit 0 running / bit 1 PLC heartbeat alive / bit 2 any axis faulted",
        ),
        "overruns" => ("cycles", "control cycles missed or late since start"),
        "cycle_max_us" => ("us", "longest control cycle computation since start"),
        "connections" => ("", "open Modbus/TCP connections"),
        _ => ("s", "seconds since the daemon started"),
    }
}

fn axis_output_doc(field: &str) -> (&'static str, &'static str) {
    match field {
        "command_ack" => ("", "the last command_seq taken (accepted or rejected)"),
        "command_result" => ("", "0 accepted; else the fault code why the last command was rejected; 7 not run (daemon restarted)"),
        "speed_ref" => ("m/s", "speed reference for the drive; + towards larger positions"),
        "stage" => ("", "0 idle 1 accelerate 2 cruise 3 decelerate 4 creep 5 brake 6 arrived 7 stopping 8 faulted"),
        "fault" => ("", "0 none; else the latched fault code (1 PLC heartbeat lost 2 position implausible 3 position stale or out of range 4 target outside limits 5 rope length 6 command not allowed); cleared by command 3"),
        "remaining" => ("m", "target - position"),
        "sway" => ("deg", "the planner's model estimate of the load sway"),
        _ => ("", "the value that caused the latched fault (for diagnosis)"),
    }
}

/// All fields in automatic-layout order: the PLC block, then the controller block.
fn specs(axes: &[String]) -> Vec<Spec> {
    use Access::*;
    let mut v = vec![
        spec("plc.heartbeat".into(), FieldType::U16, Plc, "", "the PLC changes it every cycle; unchanged for control.heartbeat_timeout_ms means fault 1 on every axis"),
        spec("hoist.rope_length".into(), FieldType::F32, Plc, "m", "pivot to load centre of mass from the hoist's absolute encoder"),
    ];
    for a in axes {
        for &(f, ty) in AXIS_INPUTS {
            let (unit, d) = axis_input_doc(f);
            v.push(spec(format!("{a}.{f}"), ty, Plc, unit, d));
        }
    }
    for &(f, ty) in CONTROLLER_OUTPUTS {
        let (unit, d) = controller_doc(f);
        v.push(spec(format!("controller.{f}"), ty, Controller, unit, d));
    }
    for a in axes {
        for &(f, ty) in AXIS_OUTPUTS {
            let (unit, d) = axis_output_doc(f);
            v.push(spec(format!("{a}.{f}"), ty, Controller, unit, d));
        }
    }
    for a in axes {
        for &(f, ty) in AXIS_LEARNED {
            let (unit, d) = axis_learned_doc(f);
            v.push(spec(format!("{a}.{f}"), ty, Controller, unit, d));
        }
    }
    v
}

/// Compute every field's address: explicitly placed fields where asked, the
/// rest contiguous from `base_address` in layout order, skipping addresses
/// already taken. Errors are `(config key, problem)` pairs.
pub fn layout(
    axes: &[String],
    base_address: u16,
    explicit: &BTreeMap<String, u16>,
) -> Result<Vec<Field>, Vec<(String, String)>> {
    let specs = specs(axes);
    let mut errors = Vec::new();
    let mut placed: Vec<Field> = Vec::with_capacity(specs.len());
    let key = |n: &str| format!("registers.addresses.\"{n}\"");

    for name in explicit.keys() {
        if !specs.iter().any(|s| &s.name == name) {
            errors.push((
                key(name),
                "no such field (see `crane-planner map`)".to_string(),
            ));
        }
    }
    let make = |s: &Spec, address: u16| Field {
        name: s.name.clone(),
        address,
        ty: s.ty,
        access: s.access,
        unit: s.unit,
        description: s.description.clone(),
    };
    for s in &specs {
        let Some(&addr) = explicit.get(&s.name) else {
            continue;
        };
        let f = make(s, addr);
        if f.range().end > 65536 {
            errors.push((
                key(&s.name),
                format!(
                    "{} needs {} registers from {addr}, past 65535",
                    s.ty.as_str(),
                    s.ty.words()
                ),
            ));
            continue;
        }
        if let Some(o) = placed.iter().find(|o| overlaps(&o.range(), &f.range())) {
            errors.push((
                key(&s.name),
                format!(
                    "{addr}..{} overlaps {:?} at {}",
                    f.range().end - 1,
                    o.name,
                    o.address
                ),
            ));
            continue;
        }
        placed.push(f);
    }

    let mut cursor = u32::from(base_address);
    for s in specs.iter().filter(|s| !explicit.contains_key(&s.name)) {
        let w = u32::from(s.ty.words());
        while let Some(o) = placed
            .iter()
            .find(|o| overlaps(&o.range(), &(cursor..cursor + w)))
        {
            cursor = o.range().end;
        }
        let Ok(addr) = u16::try_from(cursor) else {
            errors.push((
                "registers.base_address".into(),
                format!(
                    "the automatic layout from {base_address} runs past 65535 at {:?}",
                    s.name
                ),
            ));
            break;
        };
        if cursor + w > 65536 {
            errors.push((
                "registers.base_address".into(),
                format!(
                    "the automatic layout from {base_address} runs past 65535 at {:?}",
                    s.name
                ),
            ));
            break;
        }
        placed.push(make(s, addr));
        cursor += w;
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    placed.sort_by_key(|f| f.address);
    Ok(placed)
}

fn overlaps(a: &Range<u32>, b: &Range<u32>) -> bool {
    a.start < b.end && b.start < a.end
}

/// The register map the daemon serves.
#[derive(Debug, Clone, PartialEq)]
pub struct RegisterMap {
    /// Sorted by address.
    fields: Vec<Field>,
    word_order: WordOrder,
    axes: Vec<String>,
    span: Range<u32>,
}

impl RegisterMap {
    /// The map of a validated config.
    ///
    /// # Panics
    /// Only if `config` was not produced by validation (validation runs the
    /// same [`layout`] and refuses what it cannot place).
    pub fn from_config(config: &Config) -> RegisterMap {
        #[allow(clippy::expect_used)]
        Self::try_from_config(config).expect("validated config has a valid register layout")
    }

    /// As [`RegisterMap::from_config`], for configs not known to be validated.
    pub fn try_from_config(config: &Config) -> Result<RegisterMap, Vec<(String, String)>> {
        let axes: Vec<String> = config.axes.iter().map(|a| a.name.clone()).collect();
        let fields = layout(
            &axes,
            config.registers.base_address,
            &config.registers.addresses,
        )?;
        let start = fields.iter().map(|f| f.range().start).min().unwrap_or(0);
        let end = fields.iter().map(|f| f.range().end).max().unwrap_or(0);
        Ok(RegisterMap {
            fields,
            word_order: config.registers.word_order,
            axes,
            span: start..end,
        })
    }

    /// All fields, sorted by address.
    pub fn fields(&self) -> &[Field] {
        &self.fields
    }
    pub fn field(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }
    /// From the lowest address used to one past the highest (may contain
    /// gaps between explicitly placed fields, which are not part of the map).
    pub fn span(&self) -> Range<u32> {
        self.span.clone()
    }
    pub fn word_order(&self) -> WordOrder {
        self.word_order
    }
    /// Axis names in map order (= config order, by name).
    pub fn axes(&self) -> &[String] {
        &self.axes
    }

    /// Word addresses of `names`' fields, in order (missing names skipped).
    pub(crate) fn word_addresses<'a>(&self, names: impl Iterator<Item = String> + 'a) -> Vec<u16> {
        let mut out = Vec::new();
        for n in names {
            if let Some(f) = self.field(&n) {
                // Validated layouts never exceed 65535, so range() fits u16.
                out.extend(f.range().filter_map(|a| u16::try_from(a).ok()));
            }
        }
        out
    }

    /// `name,address,type,access,unit,description`, one row per field.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("name,address,type,access,unit,description\n");
        for f in &self.fields {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{}",
                f.name,
                f.address,
                f.ty.as_str(),
                f.access.as_str(),
                f.unit,
                f.description.replace(',', ";")
            );
        }
        s
    }

    /// The same columns as a Markdown table.
    pub fn to_markdown(&self) -> String {
        let mut s = String::from(
            "| name | address | type | access | unit | description |\n|---|---|---|---|---|---|\n",
        );
        for f in &self.fields {
            let unit = if f.unit.is_empty() { "—" } else { f.unit };
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} |",
                f.name,
                f.address,
                f.ty.as_str(),
                f.access.as_str(),
                unit,
                f.description.replace('|', "/")
            );
        }
        s
    }
}
