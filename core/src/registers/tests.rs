//! Map layout, docs/PLC.md fields, and the image's request rules.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use super::*;
use crate::config::{from_toml_str, Config, WordOrder};

fn default_image() -> Arc<SharedImage> {
    SharedImage::new(RegisterMap::from_config(&Config::default()))
}

#[test]
fn default_layout_golden() {
    let map = RegisterMap::from_config(&Config::default());
    let got: Vec<(String, u16)> = map
        .fields()
        .iter()
        .map(|f| (f.name.clone(), f.address))
        .collect();
    let want = [
        ("plc.heartbeat", 0),
        ("hoist.rope_length", 1),
        ("bridge.position", 3),
        ("bridge.target", 5),
        ("bridge.command", 7),
        ("bridge.command_seq", 8),
        ("trolley.position", 9),
        ("trolley.target", 11),
        ("trolley.command", 13),
        ("trolley.command_seq", 14),
        ("controller.heartbeat", 15),
        ("controller.status", 16),
        ("controller.overruns", 17),
        ("controller.cycle_max_us", 19),
        ("controller.connections", 21),
        ("controller.uptime_s", 22),
        ("bridge.command_ack", 24),
        ("bridge.command_result", 25),
        ("bridge.speed_ref", 26),
        ("bridge.stage", 28),
        ("bridge.fault", 29),
        ("bridge.remaining", 30),
        ("bridge.sway", 32),
        ("bridge.fault_value", 34),
        ("trolley.command_ack", 36),
        ("trolley.command_result", 37),
        ("trolley.speed_ref", 38),
        ("trolley.stage", 40),
        ("trolley.fault", 41),
        ("trolley.remaining", 42),
        ("trolley.sway", 44),
        ("trolley.fault_value", 46),
        // Appended with the learning issue: nothing above moved.
        ("bridge.learned_delay_s", 48),
        ("bridge.learned_speed_ratio", 50),
        ("bridge.learned_moves", 52),
        ("trolley.learned_delay_s", 53),
        ("trolley.learned_speed_ratio", 55),
        ("trolley.learned_moves", 57),
        // Appended with manual mode (a second PLC block): nothing above moved.
        ("bridge.mode", 58),
        ("bridge.manual_speed", 59),
        ("trolley.mode", 61),
        ("trolley.manual_speed", 62),
        // Appended with destinations (a third PLC block): nothing above moved.
        ("bridge.destination", 64),
        ("trolley.destination", 65),
        // Appended with the sway sensor (a PLC block, then the source): nothing above
        // moved.
        ("bridge.sway_sensor", 66),
        ("bridge.sway_sensor_seq", 68),
        ("trolley.sway_sensor", 69),
        ("trolley.sway_sensor_seq", 71),
        ("bridge.sway_source", 72),
        ("trolley.sway_source", 73),
    ];
    let want: Vec<(String, u16)> = want.iter().map(|&(n, a)| (n.to_string(), a)).collect();
    assert_eq!(got, want);
    assert_eq!(map.span(), 0..74);
    assert_eq!(map.word_order(), WordOrder::HighFirst);
    assert_eq!(map.axes(), ["bridge", "trolley"]);
}

#[test]
fn every_interface_field_is_present_with_its_type_access_and_unit() {
    use Access::*;
    use FieldType::*;
    let map = RegisterMap::from_config(&Config::default());
    let mut want = vec![
        ("plc.heartbeat".to_string(), U16, Plc, ""),
        ("hoist.rope_length".into(), F32, Plc, "m"),
        ("controller.heartbeat".into(), U16, Controller, ""),
        ("controller.status".into(), U16, Controller, "bits"),
    ];
    for a in ["bridge", "trolley"] {
        for (f, ty, acc, unit) in [
            ("position", F32, Plc, "m"),
            ("target", F32, Plc, "m"),
            ("command", U16, Plc, ""),
            ("command_seq", U16, Plc, ""),
            ("command_ack", U16, Controller, ""),
            ("speed_ref", F32, Controller, "m/s"),
            ("stage", U16, Controller, ""),
            ("fault", U16, Controller, ""),
            ("remaining", F32, Controller, "m"),
            ("sway", F32, Controller, "deg"),
            ("learned_delay_s", F32, Controller, "s"),
            ("learned_speed_ratio", F32, Controller, ""),
            ("learned_moves", U16, Controller, ""),
        ] {
            want.push((format!("{a}.{f}"), ty, acc, unit));
        }
    }
    for (name, ty, access, unit) in want {
        let f = map.field(&name).unwrap_or_else(|| panic!("{name} missing"));
        assert_eq!((f.ty, f.access, f.unit), (ty, access, unit), "{name}");
    }
}

#[test]
fn explicit_addresses_move_only_the_fields_they_name() {
    let c = from_toml_str("[registers]\nbase_address = 1000\n[registers.addresses]\n\"controller.heartbeat\" = 2000\n\"trolley.position\" = 40000\n").unwrap();
    let map = RegisterMap::from_config(&c);
    let addr = |n: &str| map.field(n).unwrap().address;
    assert_eq!(addr("plc.heartbeat"), 1000);
    assert_eq!(addr("controller.heartbeat"), 2000);
    assert_eq!(addr("bridge.position"), 1003, "keeps its default address");
    assert_eq!(addr("trolley.position"), 40000);
    assert_eq!(addr("trolley.target"), 1011, "keeps its default address");
    assert_eq!(
        addr("controller.status"),
        1016,
        "the field after a moved one stays"
    );
    let moved: Vec<_> = map
        .moved_fields()
        .into_iter()
        .map(|m| (m.name, m.default_address, m.address))
        .collect();
    assert_eq!(
        moved,
        [
            ("controller.heartbeat".to_string(), 1015, 2000),
            ("trolley.position".to_string(), 1009, 40000)
        ]
    );
    assert!(RegisterMap::from_config(&Config::default())
        .moved_fields()
        .is_empty());
    let fields = map.fields();
    for (i, a) in fields.iter().enumerate() {
        for b in &fields[i + 1..] {
            assert!(
                a.range().end <= b.range().start,
                "{} overlaps {}",
                a.name,
                b.name
            );
        }
    }
    assert_eq!(map.span(), 1000..40002);
    // The gap between the blocks is not part of the map.
    let img = SharedImage::new(map);
    assert_eq!(img.read(20000, 1), Err(RequestError::IllegalDataAddress));
    assert_eq!(img.read(999, 1), Err(RequestError::IllegalDataAddress));
    // Where a moved field was is a hole, not part of the map.
    assert_eq!(img.read(1009, 1), Err(RequestError::IllegalDataAddress));
    assert!(img.read(40000, 2).is_ok());
    assert_eq!(img.read(39999, 2), Err(RequestError::IllegalDataAddress));
    img.write(40000, &super::codec::encode_f32(12.5, WordOrder::HighFirst))
        .unwrap();
    assert_eq!(img.snapshot_inputs().axes[1].position_m, 12.5);
}

#[test]
fn csv_and_markdown() {
    let map = RegisterMap::from_config(&Config::default());
    let csv = map.to_csv();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("name,address,type,access,unit,description")
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), map.fields().len());
    for (row, f) in rows.iter().zip(map.fields()) {
        let cols: Vec<&str> = row.split(',').collect();
        assert_eq!(cols.len(), 6, "{row}");
        assert_eq!(cols[0], f.name);
        assert_eq!(cols[1], f.address.to_string());
        assert!(
            !f.description.contains(',') && !f.description.is_empty(),
            "{}",
            f.name
        );
    }
    assert!(csv.contains("\ntrolley.speed_ref,38,f32,controller,m/s,"));
    let md = map.to_markdown();
    assert!(md.starts_with("| name | address | type | access | unit | description |"));
    assert_eq!(md.lines().count(), map.fields().len() + 2);
}

#[test]
fn quantity_limits_answer_illegal_data_value() {
    let img = default_image();
    assert_eq!(img.read(0, 0), Err(RequestError::IllegalDataValue));
    assert_eq!(img.read(0, 126), Err(RequestError::IllegalDataValue));
    assert_eq!(img.write(0, &[]), Err(RequestError::IllegalDataValue));
    assert_eq!(img.write(0, &[0; 124]), Err(RequestError::IllegalDataValue));
    assert_eq!(
        img.write_read(0, &[0; 122], 0, 1),
        Err(RequestError::IllegalDataValue)
    );
    assert_eq!(
        img.write_read(0, &[1], 0, 126),
        Err(RequestError::IllegalDataValue)
    );
    assert_eq!(
        img.write_read(0, &[1], 0, 0),
        Err(RequestError::IllegalDataValue)
    );
}

#[test]
fn addresses_outside_the_map_answer_illegal_data_address() {
    let img = default_image();
    assert_eq!(img.read(74, 1), Err(RequestError::IllegalDataAddress));
    assert_eq!(img.read(73, 2), Err(RequestError::IllegalDataAddress));
    assert_eq!(img.read(0, 125), Err(RequestError::IllegalDataAddress));
    assert_eq!(
        img.read(65535, 2),
        Err(RequestError::IllegalDataAddress),
        "u16 overflow"
    );
    assert_eq!(img.read(65535, 1), Err(RequestError::IllegalDataAddress));
    assert_eq!(
        img.write(65535, &[1, 2]),
        Err(RequestError::IllegalDataAddress)
    );
    assert_eq!(img.read(0, 48).map(|w| w.len()), Ok(48));
    assert!(img.read(2, 1).is_ok(), "reading half a REAL is harmless");
}

#[test]
fn writes_to_controller_registers_are_refused_and_change_nothing() {
    let img = default_image();
    assert_eq!(img.write(15, &[1]), Err(RequestError::IllegalDataAddress));
    assert_eq!(
        img.write(13, &[7, 8, 9]),
        Err(RequestError::IllegalDataAddress)
    );
    assert_eq!(
        img.write_read(13, &[7, 8, 9], 0, 1),
        Err(RequestError::IllegalDataAddress)
    );
    assert_eq!(img.read(0, 48).unwrap(), vec![0; 48], "nothing changed");
}

#[test]
fn half_written_reals_are_refused() {
    let img = default_image();
    assert_eq!(
        img.write(1, &[0x4080]),
        Err(RequestError::IllegalDataAddress)
    );
    assert_eq!(img.write(2, &[0]), Err(RequestError::IllegalDataAddress));
    assert_eq!(img.write(2, &[0, 0]), Err(RequestError::IllegalDataAddress));
    assert_eq!(
        img.write(0, &[1, 0x4080]),
        Err(RequestError::IllegalDataAddress)
    );
    assert_eq!(img.read(0, 3).unwrap(), vec![0; 3]);
    img.write(0, &[1, 0x4080, 0]).unwrap();
    let s = img.snapshot_inputs();
    assert_eq!((s.heartbeat, s.rope_length_m), (1, 4.0));
    img.write(7, &[1]).unwrap(); // FC6 on a u16 field
    assert_eq!(img.snapshot_inputs().axes[0].command, 1);
}

#[test]
fn write_read_writes_then_reads() {
    let img = default_image();
    let r = img.write_read(13, &[1, 42], 13, 2).unwrap();
    assert_eq!(r, vec![1, 42]);
    assert_eq!(img.snapshot_inputs().axes[1].command_seq, 42);
    // A bad read part refuses the whole request: the write is not applied.
    assert_eq!(
        img.write_read(0, &[9], 74, 1),
        Err(RequestError::IllegalDataAddress)
    );
    assert_eq!(img.read(0, 1).unwrap(), vec![0]);
}

#[test]
fn publish_and_low_first_order() {
    let c = from_toml_str("[registers]\nword_order = \"low_first\"").unwrap();
    let img = SharedImage::new(RegisterMap::from_config(&c));
    let mut out = ControllerOutputs::zeroed(2);
    out.heartbeat = 3;
    out.status = 0b011;
    out.uptime_s = 0x0001_0002;
    out.axes[1].speed_ref_mps = 1.0;
    out.axes[1].stage = 2;
    img.publish(&out);
    assert_eq!(img.read(22, 2).unwrap(), vec![0x0002, 0x0001]);
    assert_eq!(img.read(38, 2).unwrap(), vec![0x0000, 0x3F80]);
    assert_eq!(img.snapshot_outputs(), out);
    assert_eq!(img.field_value("trolley.stage"), Some(Value::U16(2)));
    assert_eq!(img.read(0, 15).unwrap(), vec![0; 15], "PLC block untouched");
}

/// A writer floods FC16 writes of the whole PLC block, every word the same
/// value k; a reader snapshots concurrently. A snapshot mixing two writes
/// would show two different words.
#[test]
fn multi_register_writes_are_never_seen_half_applied() {
    let img = default_image();
    let n = img.map().axes().len();
    let stop = Arc::new(AtomicBool::new(false));
    let writer = {
        let (img, stop) = (img.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut k: u16 = 0;
            while !stop.load(Ordering::Relaxed) {
                k = k.wrapping_add(1);
                img.write(0, &[k; 15]).unwrap();
            }
            k
        })
    };
    let mut distinct = std::collections::BTreeSet::new();
    for _ in 0..2_000_000 {
        if distinct.len() >= 1000 {
            break;
        }
        let all = img.snapshot_inputs().encode(WordOrder::HighFirst);
        assert_eq!(all.len(), PlcInputs::packed_len(n));
        // The block at 0–14 (the manual-mode PLC block at 58–63 is another write).
        let words = &all[..15];
        assert!(
            words.iter().all(|&w| w == words[0]),
            "mixed snapshot {words:?}"
        );
        distinct.insert(words[0]);
    }
    stop.store(true, Ordering::Relaxed);
    let last = writer.join().unwrap();
    assert!(last > 0);
    assert!(
        distinct.len() >= 2,
        "the writer never interleaved: the test proved nothing"
    );
}

mod layout_props {
    use super::super::map::layout;
    use crate::test_support::proptest_config;
    use proptest::prelude::*;
    use std::collections::BTreeMap;

    proptest! {
        #![proptest_config(proptest_config(500, 0x1A70_0017))]
        /// Any base and explicit placement either fails with a reason or
        /// yields every field once, in u16 space, without overlaps, explicit
        /// fields where asked and every other field at its default address.
        #[test]
        fn layout_is_complete_and_disjoint_or_refused(
            base in prop_oneof![0u16..200, 65_400u16..=65_535],
            picks in proptest::collection::vec((0usize..32, prop_oneof![0u16..120, 65_500u16..=65_535]), 0..6),
        ) {
            let axes = vec!["bridge".to_string(), "trolley".to_string()];
            let all = layout(&axes, 0, &BTreeMap::new()).unwrap();
            let mut explicit = BTreeMap::new();
            for (i, a) in picks {
                explicit.insert(all[i % all.len()].name.clone(), a);
            }
            match layout(&axes, base, &explicit) {
                Err(e) => prop_assert!(!e.is_empty()),
                Ok(fields) => {
                    prop_assert_eq!(fields.len(), all.len());
                    for f in &all {
                        prop_assert_eq!(fields.iter().filter(|g| g.name == f.name).count(), 1);
                    }
                    for w in fields.windows(2) {
                        prop_assert!(w[0].range().end <= w[1].range().start);
                    }
                    for f in &fields {
                        prop_assert!(f.range().end <= 65_536);
                        if let Some(&a) = explicit.get(&f.name) {
                            prop_assert_eq!(f.address, a);
                        } else {
                            // Not named: at its default address (from `base`).
                            let d = all.iter().find(|g| g.name == f.name).map(|g| g.address);
                            prop_assert_eq!(d.map(|d| u32::from(d) + u32::from(base)), Some(u32::from(f.address)));
                        }
                    }
                }
            }
        }
    }
}

/// The arrival stamps of `<axis>.position` as the snapshot hands them out.
fn arrivals(img: &SharedImage) -> Vec<Option<std::time::Instant>> {
    let (mut packed, mut out, mut arrived) = (Vec::new(), PlcInputs::default(), Vec::new());
    img.snapshot_inputs_stamped_into(&mut packed, &mut out, &mut arrived);
    arrived
}

#[test]
fn a_position_write_records_its_arrival_and_nothing_else_does() {
    use std::time::{Duration, Instant};
    let img = default_image();
    // Any instant will do: the image only carries the ones it is handed.
    #[allow(clippy::disallowed_methods)]
    let t0 = Instant::now();
    let at = |ms| t0 + Duration::from_millis(ms);
    let real = |v| super::codec::encode_f32(v, WordOrder::HighFirst);
    assert_eq!(arrivals(&img), vec![None, None], "never written");
    // FC16 over heartbeat + rope + bridge.position: the bridge's stamp only.
    let mut words = vec![1, 0, 0];
    words.extend(real(2.5));
    img.write_stamped(0, &words, at(1)).unwrap();
    assert_eq!(arrivals(&img), vec![Some(at(1)), None]);
    // A read, an unstamped write and a refused write stamp nothing.
    img.read(0, 15).unwrap();
    img.write(9, &real(4.0)).unwrap();
    assert_eq!(
        img.write_stamped(10, &real(5.0), at(2)),
        Err(RequestError::IllegalDataAddress),
        "half a REAL"
    );
    assert_eq!(
        img.write_stamped(9, &[0; 7], at(2)),
        Err(RequestError::IllegalDataAddress),
        "into the controller's registers"
    );
    assert_eq!(arrivals(&img), vec![Some(at(1)), None]);
    assert_eq!(img.snapshot_inputs().axes[1].position_m, 4.0);
    // FC23 stamps as FC16; a write of other fields leaves the stamp.
    let mut out = [0u16; 2];
    img.write_read_into_stamped(9, &real(4.5), 9, &mut out, at(3))
        .unwrap();
    img.write_stamped(11, &real(7.0), at(4)).unwrap();
    assert_eq!(arrivals(&img), vec![Some(at(1)), Some(at(3))]);
    // The same value written again is the same sample: its first arrival stays.
    img.write_stamped(9, &real(4.5), at(5)).unwrap();
    assert_eq!(arrivals(&img), vec![Some(at(1)), Some(at(3))]);
    img.write_stamped(9, &real(4.6), at(6)).unwrap();
    assert_eq!(arrivals(&img), vec![Some(at(1)), Some(at(6))]);
    // FC6 cannot write a REAL, so it never stamps.
    assert_eq!(
        img.write_stamped(9, &[0], at(7)),
        Err(RequestError::IllegalDataAddress)
    );
    assert_eq!(arrivals(&img), vec![Some(at(1)), Some(at(6))]);
}
