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

/// Compute every field's address. Every field has its *default address*: the
/// automatic layout, contiguous from `base_address` in layout order (what
/// `crane-planner map` prints without `[registers.addresses]`). A field named
/// in `explicit` is at the address given there; every other field keeps its
/// default address, so moving one field never moves another (a PLC program
/// mapped to yesterday's addresses must not end up writing targets into
/// other fields). Fields that would then overlap are refused, naming both.
/// Errors are `(config key, problem)` pairs.
pub fn layout(
    axes: &[String],
    base_address: u16,
    explicit: &BTreeMap<String, u16>,
) -> Result<Vec<Field>, Vec<(String, String)>> {
    let specs = specs(axes);
    let mut errors = Vec::new();
    let key = |n: &str| format!("registers.addresses.\"{n}\"");

    for name in explicit.keys() {
        if !specs.iter().any(|(n, _)| n == name) {
            let names: Vec<&str> = specs.iter().map(|(n, _)| n.as_str()).collect();
            let hint = did_you_mean(name, names.iter().copied())
                .map_or_else(String::new, |m| format!("did you mean `{m}`? "));
            errors.push((
                key(name),
                format!("no such field ({hint}see `crane-planner map`)"),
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
    let defaults = match default_addresses(&specs, base_address) {
        Ok(d) => d,
        Err(name) => {
            errors.push((
                "registers.base_address".into(),
                format!("the automatic layout from {base_address} runs past 65535 at {name:?}"),
            ));
            return Err(errors);
        }
    };
    let mut placed: Vec<Field> = Vec::with_capacity(specs.len());
    for ((name, s), default) in specs.iter().zip(&defaults) {
        let addr = explicit.get(name).copied().unwrap_or(*default);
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
        placed.push(f);
    }
    // Every pair that overlaps, reported once, under the key of a moved field
    // (a field left at its default address only overlaps a moved one): one
    // problem per moved field, naming every field it lands on.
    let mut hits: BTreeMap<&str, (&Field, Vec<String>)> = BTreeMap::new();
    for (i, a) in placed.iter().enumerate() {
        for b in &placed[i + 1..] {
            if !overlaps(&a.range(), &b.range()) {
                continue;
            }
            let moved = |f: &Field| explicit.contains_key(&f.name);
            let (mine, other) = if moved(b) { (b, a) } else { (a, b) };
            let how = if moved(other) {
                ", moved there too"
            } else {
                ""
            };
            hits.entry(mine.name.as_str())
                .or_insert((mine, Vec::new()))
                .1
                .push(format!(
                    "{:?} at {}..={}{how}",
                    other.name,
                    other.address,
                    other.range().end - 1,
                ));
        }
    }
    for (name, (f, others)) in hits {
        errors.push((
            key(name),
            format!(
                "{}..={} overlaps {}: choose a free address, or move the other field too",
                f.address,
                f.range().end - 1,
                others.join(" and ")
            ),
        ));
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    placed.sort_by_key(|f| f.address);
    Ok(placed)
}

/// The default address of every field of `specs` (same order): contiguous
/// from `base`. `Err` names the first field that would run past 65535.
fn default_addresses(
    specs: &[(String, &'static FieldSpec)],
    base: u16,
) -> Result<Vec<u16>, String> {
    let mut cursor = u32::from(base);
    let mut out = Vec::with_capacity(specs.len());
    for (name, s) in specs {
        let w = u32::from(s.ty.words());
        match u16::try_from(cursor) {
            Ok(a) if cursor + w <= 65536 => out.push(a),
            _ => return Err(name.clone()),
        }
        cursor += w;
    }
    Ok(out)
}

/// The fields of `fields` whose address differs from their default address
/// (the automatic layout of the same axes from `base_address`), by name:
/// `(name, default address, address)`, in map order.
pub fn moved_fields(
    axes: &[String],
    base_address: u16,
    fields: &[Field],
) -> Vec<(String, u16, u16)> {
    let specs = specs(axes);
    let Ok(defaults) = default_addresses(&specs, base_address) else {
        return Vec::new();
    };
    fields
        .iter()
        .filter_map(|f| {
            let i = specs.iter().position(|(n, _)| *n == f.name)?;
            let d = *defaults.get(i)?;
            (d != f.address).then(|| (f.name.clone(), d, f.address))
        })
        .collect()
}

/// The candidate closest to a mistyped `word`, if one is close enough to be
/// what was meant (a letter or two off, or the same words in another case):
/// the hint after "unknown field" and "no such field". Also used by config
/// validation for unknown keys.
pub fn did_you_mean<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    let lower = word.to_lowercase();
    candidates
        .into_iter()
        .map(|c| (c, strsim::damerau_levenshtein(&lower, &c.to_lowercase())))
        // A third of the word may be off, at least one letter and at most three.
        .filter(|&(c, d)| d <= (c.chars().count() / 3).clamp(1, 3))
        .min_by_key(|&(_, d)| d)
        .map(|(c, _)| c)
}

fn overlaps(a: &Range<u32>, b: &Range<u32>) -> bool {
    a.start < b.end && b.start < a.end
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::Access;

    fn axes() -> Vec<String> {
        vec!["bridge".into(), "trolley".into()]
    }

    fn explicit(pairs: &[(&str, u16)]) -> BTreeMap<String, u16> {
        pairs.iter().map(|&(n, a)| (n.to_string(), a)).collect()
    }

    fn by_name(fields: &[Field]) -> BTreeMap<String, u16> {
        fields.iter().map(|f| (f.name.clone(), f.address)).collect()
    }

    #[test]
    fn moving_one_field_moves_that_field_only() {
        let default = by_name(&layout(&axes(), 0, &BTreeMap::new()).unwrap());
        assert_eq!(default["controller.heartbeat"], 15);
        for (field, to) in [
            ("trolley.position", 100),
            ("plc.heartbeat", 74),
            ("bridge.speed_ref", 1000),
        ] {
            let moved = by_name(&layout(&axes(), 0, &explicit(&[(field, to)])).unwrap());
            assert_eq!(moved.len(), default.len());
            for (name, &addr) in &default {
                let want = if name == field { to } else { addr };
                assert_eq!(moved[name], want, "{name} after moving {field}");
            }
        }
    }

    #[test]
    fn a_field_moved_onto_another_is_refused_naming_both() {
        // Onto fields at their default address: one problem naming each.
        let e = layout(&axes(), 0, &explicit(&[("trolley.position", 15)])).unwrap_err();
        assert_eq!(
            e,
            [(
                "registers.addresses.\"trolley.position\"".to_string(),
                "15..=16 overlaps \"controller.heartbeat\" at 15..=15 and \"controller.status\" \
                 at 16..=16: choose a free address, or move the other field too"
                    .to_string()
            )]
        );
        // Two moved fields onto each other: once, naming both.
        let e = layout(
            &axes(),
            0,
            &explicit(&[("trolley.position", 100), ("trolley.target", 101)]),
        )
        .unwrap_err();
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(
            e[0].0.contains("trolley.") && e[0].1.contains("moved there too"),
            "{e:?}"
        );
        assert!(
            e[0].1.contains("100..=101") && e[0].1.contains("101..=102"),
            "{e:?}"
        );
        // Moving both fields of a swap is fine.
        let swapped = layout(
            &axes(),
            0,
            &explicit(&[("bridge.command", 8), ("bridge.command_seq", 7)]),
        )
        .unwrap();
        let m = by_name(&swapped);
        assert_eq!((m["bridge.command"], m["bridge.command_seq"]), (8, 7));
    }

    #[test]
    fn moved_fields_are_the_ones_named_with_their_default_address() {
        let ex = explicit(&[("trolley.position", 100), ("bridge.mode", 2000)]);
        let fields = layout(&axes(), 10, &ex).unwrap();
        // Defaults are counted from base_address: bridge.mode's is 10 + 58.
        assert_eq!(
            moved_fields(&axes(), 10, &fields),
            [
                ("trolley.position".to_string(), 19, 100),
                ("bridge.mode".to_string(), 68, 2000)
            ]
        );
        // A field placed at its own default address has not moved.
        let fields = layout(&axes(), 0, &explicit(&[("trolley.position", 9)])).unwrap();
        assert!(moved_fields(&axes(), 0, &fields).is_empty());
    }

    /// docs/PLC.md, "Manual mode": `base_address = 6` and the four manual
    /// fields at 0–5 make every PLC-written register but the destinations one
    /// block, 0–20 (the destinations stay a block of their own at the end).
    #[test]
    fn the_documented_manual_block_placement_gives_one_plc_block() {
        let ex = explicit(&[
            ("bridge.mode", 0),
            ("bridge.manual_speed", 1),
            ("trolley.mode", 3),
            ("trolley.manual_speed", 4),
        ]);
        let fields = layout(&axes(), 6, &ex).unwrap();
        // The sway sensor's registers (appended later) are placed on their own.
        let mut plc: Vec<u32> = fields
            .iter()
            .filter(|f| {
                f.access == Access::Plc
                    && !f.name.ends_with(".destination")
                    && !f.name.contains(".sway_sensor")
            })
            .flat_map(|f| f.range())
            .collect();
        plc.sort_unstable();
        assert_eq!(plc, (0..21).collect::<Vec<u32>>());
        let m = by_name(&fields);
        assert_eq!(m["controller.heartbeat"], 21, "15 above base 6");
    }

    #[test]
    fn unknown_fields_get_a_suggestion() {
        let e = layout(&axes(), 0, &explicit(&[("trolley.positon", 100)])).unwrap_err();
        assert!(e[0].1.contains("did you mean `trolley.position`?"), "{e:?}");
        let e = layout(&axes(), 0, &explicit(&[("crane.speed", 100)])).unwrap_err();
        assert!(!e[0].1.contains("did you mean"), "{e:?}");
        assert_eq!(
            did_you_mean("cycle_mss", ["cycle_ms", "heartbeat_timeout_ms"]),
            Some("cycle_ms")
        );
        assert_eq!(did_you_mean("Cycle_MS", ["cycle_ms"]), Some("cycle_ms"));
        assert_eq!(did_you_mean("zz", ["cycle_ms", "cpu"]), None);
    }
}
