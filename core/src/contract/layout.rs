//! The automatic register layout: every field of [`BLOCKS`](super::BLOCKS)
//! gets its address from plain data (axis names, base address, explicit
//! placements). The one place addresses are computed; config validation and
//! the register map both call [`layout`].

use std::collections::BTreeMap;
use std::ops::Range;

use super::fields::{for_each_field, Access, FieldSpec, FieldType};

/// One placed field of the map.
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

/// All fields in automatic-layout order, with their map names.
fn specs(axes: &[String]) -> Vec<(String, &'static FieldSpec)> {
    let mut v = Vec::new();
    for_each_field(axes.len(), |a, s| {
        v.push((
            s.full_name(a.and_then(|i| axes.get(i)).map(String::as_str)),
            s,
        ));
    });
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
        if !specs.iter().any(|(n, _)| n == name) {
            errors.push((
                key(name),
                "no such field (see `crane-planner map`)".to_string(),
            ));
        }
    }
    let make = |name: &str, s: &FieldSpec, address: u16| Field {
        name: name.to_string(),
        address,
        ty: s.ty,
        access: s.access,
        unit: s.unit,
        description: s.doc.text(),
    };
    for (name, s) in &specs {
        let Some(&addr) = explicit.get(name) else {
            continue;
        };
        let f = make(name, s, addr);
        if f.range().end > 65536 {
            errors.push((
                key(name),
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
                key(name),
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
    for (name, s) in specs.iter().filter(|(n, _)| !explicit.contains_key(n)) {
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
                format!("the automatic layout from {base_address} runs past 65535 at {name:?}"),
            ));
            break;
        };
        if cursor + w > 65536 {
            errors.push((
                "registers.base_address".into(),
                format!("the automatic layout from {base_address} runs past 65535 at {name:?}"),
            ));
            break;
        }
        placed.push(make(name, s, addr));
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
