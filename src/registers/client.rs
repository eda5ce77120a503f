//! The client side of the map (crane-sim, integration tests, commissioning
//! tools): which Modbus requests write every PLC field and read every
//! controller field, and how to decode the answers into the typed views.
//!
//! Requests are merged over contiguous fields, never split a 32-bit field and
//! never cross a gap, so the daemon accepts each one whole.

use std::collections::BTreeMap;
use std::ops::Range;

use super::image::{MAX_READ_QUANTITY, MAX_WRITE_QUANTITY};
use super::map::{Access, RegisterMap};
use super::views::{ControllerOutputs, InputSlots, OutputSlots, PlcInputs};

/// Address ranges covering every field with `access`, merged over contiguous
/// fields up to `max_words` registers each (a field is never split).
pub fn runs(map: &RegisterMap, access: Access, max_words: u16) -> Vec<Range<u32>> {
    let mut out: Vec<Range<u32>> = Vec::new();
    for f in map.fields().iter().filter(|f| f.access == access) {
        let r = f.range();
        match out.last_mut() {
            Some(cur) if cur.end == r.start && r.end - cur.start <= u32::from(max_words) => {
                cur.end = r.end;
            }
            _ => out.push(r),
        }
    }
    out
}

/// FC16 requests `(address, words)` writing all of `inputs`.
pub fn plc_write_requests(map: &RegisterMap, inputs: &PlcInputs) -> Vec<(u16, Vec<u16>)> {
    let words = inputs.encode(map.word_order());
    let by_addr: BTreeMap<u16, u16> = InputSlots::of(map).0.into_iter().zip(words).collect();
    runs(map, Access::Plc, MAX_WRITE_QUANTITY)
        .into_iter()
        .filter_map(|r| {
            let start = u16::try_from(r.start).ok()?;
            let words = r
                .filter_map(|a| u16::try_from(a).ok())
                .map(|a| by_addr.get(&a).copied().unwrap_or(0))
                .collect();
            Some((start, words))
        })
        .collect()
}

/// FC3 requests `(address, quantity)` reading every controller field.
pub fn controller_read_requests(map: &RegisterMap) -> Vec<(u16, u16)> {
    runs(map, Access::Controller, MAX_READ_QUANTITY)
        .into_iter()
        .filter_map(|r| {
            Some((
                u16::try_from(r.start).ok()?,
                u16::try_from(r.end - r.start).ok()?,
            ))
        })
        .collect()
}

/// Decode the answers `(address, words)` to [`controller_read_requests`];
/// registers not covered read as 0.
pub fn decode_controller_reads(
    map: &RegisterMap,
    answers: &[(u16, Vec<u16>)],
) -> ControllerOutputs {
    let mut by_addr = BTreeMap::new();
    for (start, words) in answers {
        for (i, &w) in words.iter().enumerate() {
            if let Ok(a) = u16::try_from(usize::from(*start) + i) {
                by_addr.insert(a, w);
            }
        }
    }
    let packed: Vec<u16> = OutputSlots::of(map)
        .0
        .iter()
        .map(|a| by_addr.get(a).copied().unwrap_or(0))
        .collect();
    ControllerOutputs::decode(&packed, map.axes().len(), map.word_order())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{from_toml_str, Config};
    use crate::registers::{AxisInputs, RegisterBank, SharedImage};

    fn roundtrip(cfg: &Config) {
        let map = RegisterMap::from_config(cfg);
        let img = SharedImage::new(map.clone());
        let n = map.axes().len();
        let inputs = PlcInputs {
            heartbeat: 9,
            rope_length_m: 4.5,
            axes: (0..n)
                .map(|i| AxisInputs {
                    position_m: i as f32,
                    target_m: 8.0,
                    command: 1,
                    command_seq: 3,
                })
                .collect(),
        };
        for (a, w) in plc_write_requests(&map, &inputs) {
            img.write(a, &w).unwrap();
        }
        assert_eq!(img.snapshot_inputs(), inputs);
        let mut out = ControllerOutputs::zeroed(n);
        out.heartbeat = 5;
        out.uptime_s = 70_000;
        out.axes[n - 1].sway_deg = 1.25;
        img.publish(&out);
        let answers: Vec<(u16, Vec<u16>)> = controller_read_requests(&map)
            .into_iter()
            .map(|(a, q)| (a, img.read(a, q).unwrap()))
            .collect();
        assert_eq!(decode_controller_reads(&map, &answers), out);
    }

    #[test]
    fn requests_roundtrip_through_the_image() {
        roundtrip(&Config::default());
        roundtrip(&from_toml_str("[registers]\nword_order = \"low_first\"\nbase_address = 400\n[registers.addresses]\n\"trolley.target\" = 9000\n\"controller.status\" = 401\n").unwrap());
    }

    #[test]
    fn default_map_needs_one_request_each_way() {
        let map = RegisterMap::from_config(&Config::default());
        assert_eq!(controller_read_requests(&map), vec![(15, 43)]);
        let w = plc_write_requests(&map, &PlcInputs::default());
        assert_eq!(w.len(), 1);
        assert_eq!((w[0].0, w[0].1.len()), (0, 15));
    }
}
