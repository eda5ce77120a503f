//! The S7-1200/1500 example addresses the default register map (`crane-planner
//! map`): the SCL source docs/s7/CranePlannerLink.scl (imported into TIA
//! Portal) makes three MB_CLIENT requests that cover the blocks they claim, and
//! every offset it uses lands on the field it names; docs/S7.md (which the S7
//! section of docs/PLC.md links) declares the global DB's arrays to match and
//! links the source.
//! A map change that moves a field, or an edit of the SCL, fails here.

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

/// name → (address, registers) of the default map.
fn default_map() -> HashMap<String, (u32, u32)> {
    let out = Command::new(env!("CARGO_BIN_EXE_crane-planner"))
        .args(["map", "--format", "csv"])
        .output()
        .expect("run crane-planner map");
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8(out.stdout).expect("utf-8");
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let words = if c[2] == "u16" { 1 } else { 2 };
            (c[0].to_string(), (c[1].parse().expect("address"), words))
        })
        .collect()
}

/// A file of the repository, as text.
fn read(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel))
        .unwrap_or_else(|e| panic!("read {rel}: {e}"))
}

/// The SCL source of the example.
const SCL: &str = "docs/s7/CranePlannerLink.scl";

/// The example's reference, docs/S7.md (its MB_CLIENT parameters and the
/// global DB), and the S7 section of docs/PLC.md that points to it.
fn s7_docs() -> String {
    let plc = read("docs/PLC.md");
    let start = plc
        .find("## Siemens S7-1200/1500 example")
        .expect("S7 section of docs/PLC.md");
    let section = &plc[start..];
    let section = &section[..section.find("\n## Commissioning").expect("next section")];
    assert!(
        section.contains("[S7.md](S7.md)"),
        "the S7 section of docs/PLC.md does not link docs/S7.md"
    );
    read("docs/S7.md")
}

#[test]
fn s7_function_block_addresses_the_default_map() {
    let map = default_map();
    let at = |name: &str| {
        map.get(name)
            .unwrap_or_else(|| panic!("{name} not in the map"))
            .0
    };
    let end = |name: &str| {
        let (a, n) = map[name];
        a + n - 1
    };
    let doc = s7_docs();
    let scl = read(SCL);
    let has = |s: &str| assert!(scl.contains(s), "{SCL} lacks `{s}`");
    let doc_has = |s: &str| assert!(doc.contains(s), "docs/S7.md lacks `{s}`");
    doc_has(&format!("({})", SCL.trim_start_matches("docs/")));

    // The three requests: PLC block, controller block, manual block.
    let (plc0, plc1) = (at("plc.heartbeat"), end("trolley.command_seq"));
    let (ctl0, ctl1) = (at("controller.heartbeat"), end("trolley.learned_moves"));
    let (man0, man1) = (at("bridge.mode"), end("trolley.manual_speed"));
    for (a, b, array) in [(plc0, plc1, "Tx"), (ctl0, ctl1, "Rx"), (man0, man1, "Tx2")] {
        let len = b - a + 1;
        has(&format!(
            "MB_DATA_ADDR := {}, MB_DATA_LEN := {len}",
            40001 + a
        ));
        doc_has(&format!("`{array} : Array[0..{}] of Word`", len - 1));
        // Every field in the range is covered, none beyond it is needed.
        for (name, &(addr, _)) in &map {
            if addr >= a && addr <= b {
                assert!(end(name) <= b, "{name} straddles the end of {array}");
            }
        }
    }
    assert_eq!(
        (plc1 + 1, ctl1 + 1),
        (ctl0, man0),
        "the blocks are not contiguous"
    );

    // Per-axis offsets the SCL uses, for both axes.
    let (pos_b, pos_t) = (at("bridge.position"), at("trolley.position"));
    has(&format!("#o := {} + {} * #i;", pos_b, pos_t - pos_b));
    let (ack_b, ack_t) = (at("bridge.command_ack"), at("trolley.command_ack"));
    has(&format!("#o := {} + {} * #i;", ack_b - ctl0, ack_t - ack_b));
    let (ld_b, ld_t) = (at("bridge.learned_delay_s"), at("trolley.learned_delay_s"));
    has(&format!("#o := {} + {} * #i;", ld_b - ctl0, ld_t - ld_b));
    has(&format!("#o := {} * #i;", at("trolley.mode") - man0));
    for axis in ["bridge", "trolley"] {
        let f = |field: &str| at(&format!("{axis}.{field}"));
        let p = f("position");
        assert_eq!(
            [f("target"), f("command"), f("command_seq")].map(|a| a - p),
            [2, 4, 5],
            "{axis}: PLC fields (Tx[#o + 2], + 4, + 5)"
        );
        let a = f("command_ack");
        assert_eq!(
            [
                f("command_result"),
                f("speed_ref"),
                f("stage"),
                f("fault"),
                f("remaining"),
                f("sway"),
                f("fault_value")
            ]
            .map(|x| x - a),
            [1, 2, 4, 5, 6, 8, 10],
            "{axis}: controller fields (Rx[#o + 1], + 2, + 4, + 5, + 6, + 8, + 10)"
        );
        assert_eq!(
            f("learned_moves") - f("learned_delay_s"),
            4,
            "{axis}: Rx[#o + 4]"
        );
        assert_eq!(f("manual_speed") - f("mode"), 1, "{axis}: Tx2[#o + 1]");
    }
    for (s, name) in [
        ("Rx[0]", "controller.heartbeat"),
        ("Rx[1]", "controller.status"),
    ] {
        has(s);
        assert_eq!(
            at(name) - ctl0,
            s[3..4].parse::<u32>().expect("index"),
            "{name}"
        );
    }
    has("Rx[#o + 10], lo := \"CraneMb\".Rx[#o + 11]");
    has("Rx[#o + 4]);");
}
