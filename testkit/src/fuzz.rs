//! Fuzz harness bodies, shared by the cargo-fuzz targets (`fuzz/fuzz_targets/`)
//! and the corpus replay under plain `cargo test` (`tests/fuzz_replay.rs`), so
//! CI replays every kept input through exactly what the fuzzer ran. Outside
//! the `harness` feature: fuzz/ builds it with crane-core and the daemon's
//! library only.
//!
//! Each body takes arbitrary bytes, must never panic on its own, and asserts
//! the properties that must hold for *any* input (round trips, atomic writes,
//! the writer check), so a wrong answer is found as well as a crash.

use std::sync::{Arc, OnceLock};

use crane_core::config::{from_toml_str, Config, WordOrder};
use crane_core::control::cycle::Diagnostics;
use crane_core::control::ControlCycle;
use crane_core::registers::codec::{
    decode_f32, decode_i16, decode_i32, decode_u32, encode_f32, encode_i16, encode_i32, encode_u32,
};
use crane_core::registers::views::InputSlots;
use crane_core::registers::{
    ControllerOutputs, FieldType, PlcInputs, RegisterBank, RegisterMap, SharedImage, Value,
};
use crane_planner::server::frame::{
    encode_pdu, parse_header, parse_pdu, Request, MAX_PDU_LEN, MBAP_HEADER_LEN, MBAP_LENGTH_RANGE,
};
use crane_planner::server::BankService;

/// A harness body: arbitrary bytes in, a panic on a broken property.
pub type Body = fn(&[u8]);

/// Every target by name: the corpus directory `fuzz/corpus/<name>/` holds its inputs.
pub const TARGETS: &[(&str, Body)] = &[
    ("frame", frame),
    ("request", request),
    ("codec", codec),
    ("config", config),
];

/// One ADU as the guard sees it: the header, then the PDU of the length the
/// header gives. Checks that a parsed request re-encodes to the same bytes and
/// that every refusal has the exception the guard will send.
pub fn frame(data: &[u8]) {
    let Some((head, rest)) = data.split_first_chunk::<MBAP_HEADER_LEN>() else {
        return;
    };
    match parse_header(head) {
        Ok(h) => {
            assert!(MBAP_LENGTH_RANGE.contains(&h.length));
            assert!((1..=253).contains(&h.pdu_len()));
            let pdu = rest.get(..h.pdu_len()).unwrap_or(rest);
            check_pdu(pdu);
        }
        Err(_) => {
            // Also feed the same bytes as a bare PDU: the parser is the same
            // code whatever framing delivered it.
            check_pdu(data);
        }
    }
}

fn check_pdu(pdu: &[u8]) -> Option<Request> {
    match parse_pdu(pdu) {
        Ok(req) => {
            assert_eq!(encode_pdu(&req), pdu, "accepted PDU does not re-encode");
            Some(req)
        }
        Err(e) => {
            assert_eq!(e.exception().is_none(), pdu.is_empty(), "{e:?}");
            if let Some((function, code)) = e.exception() {
                assert_eq!(Some(&function), pdu.first());
                assert!(matches!(code, 0x01 | 0x03));
            }
            None
        }
    }
}

struct Maps {
    high: RegisterMap,
    low: RegisterMap,
}

fn maps() -> &'static Maps {
    static MAPS: OnceLock<Maps> = OnceLock::new();
    MAPS.get_or_init(|| {
        let high = RegisterMap::from_config(&Config::default());
        let mut cfg = Config::default();
        cfg.registers.word_order = WordOrder::LowFirst;
        let low = RegisterMap::from_config(&cfg);
        Maps { high, low }
    })
}

/// Every field's words (all fields are readable), as the state to compare.
fn dump(image: &SharedImage) -> Vec<Vec<u16>> {
    image
        .map()
        .fields()
        .iter()
        .map(|f| {
            image
                .read(f.address, f.ty.words())
                .expect("every field is readable")
        })
        .collect()
}

/// The words of a read reply PDU (function, byte count, data), or `None` if
/// the reply is not one, or its byte count disagrees with its length.
fn reply_words(pdu: &[u8], function: u8) -> Option<Vec<u16>> {
    let (&f, rest) = pdu.split_first()?;
    let (&count, data) = rest.split_first()?;
    (f == function && usize::from(count) == data.len()).then(|| {
        data.chunks_exact(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect()
    })
}

/// A connection's worth of requests through the guard parser and
/// [`BankService::answer`] into a fresh [`SharedImage`] of the default map. First
/// byte: bit 0 = the peer may write, bit 1 = low-word-first map. Then ADUs
/// back to back until one is garbage or truncated (the guard closes there).
pub fn request(data: &[u8]) {
    let Some((&flags, mut rest)) = data.split_first() else {
        return;
    };
    let may_write = flags & 1 != 0;
    let map = if flags & 2 != 0 {
        maps().low.clone()
    } else {
        maps().high.clone()
    };
    let order = map.word_order();
    let image = SharedImage::new(map);
    let bank: Arc<dyn RegisterBank> = image.clone();
    let svc = BankService::new(bank, may_write);
    let slots = InputSlots::of(image.map());
    while let Some((head, tail)) = rest.split_first_chunk::<MBAP_HEADER_LEN>() {
        let Ok(h) = parse_header(head) else { return };
        let Some(pdu) = tail.get(..h.pdu_len()) else {
            return;
        };
        rest = tail.get(h.pdu_len()..).unwrap_or(&[]);
        let Some(req) = check_pdu(pdu) else { continue };
        let before = dump(&image);
        let mut body = [0u8; MAX_PDU_LEN];
        let result = svc
            .answer(&req, std::time::Instant::now(), &mut body)
            .map(|n| &body[..n]);
        let after = dump(&image);
        let function = req.function_code();
        match (&req, result) {
            (_, Err(_)) => assert_eq!(before, after, "a refused request changed registers"),
            (r, Ok(_)) if r.is_write() && !may_write => panic!("non-writer wrote: {r:?}"),
            (
                Request::ReadHolding { quantity, .. } | Request::ReadInput { quantity, .. },
                Ok(pdu),
            ) => {
                let w = reply_words(pdu, function).expect("a read reply");
                assert_eq!(w.len(), usize::from(*quantity));
                assert_eq!(before, after, "a read changed registers");
            }
            (Request::WriteSingle { address, value }, Ok(pdu)) => {
                assert_eq!(pdu, encode_pdu(&req), "FC6 reply echoes the request");
                assert_eq!(image.read(*address, 1).ok(), Some(vec![*value]));
            }
            (Request::WriteMultiple { address, words }, Ok(pdu)) => {
                let n = u16::try_from(words.len()).unwrap_or(u16::MAX);
                let [a0, a1] = address.to_be_bytes();
                let [n0, n1] = n.to_be_bytes();
                assert_eq!(pdu, [function, a0, a1, n0, n1], "FC16 reply");
                assert_eq!(image.read(*address, n).ok().as_ref(), Some(words));
            }
            (
                Request::ReadWrite {
                    read_quantity,
                    write_address,
                    words,
                    ..
                },
                Ok(pdu),
            ) => {
                let read = reply_words(pdu, function).expect("an FC23 reply");
                assert_eq!(read.len(), usize::from(*read_quantity));
                let n = u16::try_from(words.len()).unwrap_or(u16::MAX);
                assert_eq!(image.read(*write_address, n).ok().as_ref(), Some(words));
            }
        }
        if req.is_write() && result.is_err() {
            assert_eq!(before, after);
        }
        // The control cycle's snapshot decodes exactly what the PLC wrote.
        let snap = image.snapshot_inputs();
        let raw: Vec<u16> = slots
            .0
            .iter()
            .map(|&a| {
                image
                    .read(a, 1)
                    .map_or(0, |w| w.first().copied().unwrap_or(0))
            })
            .collect();
        assert_eq!(snap.encode(order), raw);
    }
}

const TYPES: [FieldType; 5] = [
    FieldType::U16,
    FieldType::I16,
    FieldType::U32,
    FieldType::I32,
    FieldType::F32,
];

/// Register codecs and the typed views on arbitrary words. First byte: bit 0 =
/// word order, bits 1.. = axis count (mod 5).
pub fn codec(data: &[u8]) {
    let Some((&flags, rest)) = data.split_first() else {
        return;
    };
    let order = if flags & 1 == 0 {
        WordOrder::HighFirst
    } else {
        WordOrder::LowFirst
    };
    let axes = usize::from(flags >> 1) % 5;
    let words: Vec<u16> = rest
        .chunks_exact(2)
        .map(|c| u16::from_be_bytes([c[0], c[1]]))
        .collect();
    for ty in TYPES {
        let n = usize::from(ty.words());
        match Value::decode(ty, &words, order) {
            Some(v) => {
                assert_eq!(v.ty(), ty);
                assert_eq!(Some(v.encode(order).as_slice()), words.get(..n));
                let _ = v.as_f64();
            }
            None => assert!(words.len() < n),
        }
    }
    if let (Some(&a), Some(&b)) = (words.first(), words.get(1)) {
        let pair = [a, b];
        assert_eq!(encode_u32(decode_u32(pair, order), order), pair);
        assert_eq!(encode_i32(decode_i32(pair, order), order), pair);
        assert_eq!(encode_f32(decode_f32(pair, order), order), pair);
        assert_eq!(encode_i16(decode_i16(a)), a);
    }
    // Views: decode pads missing words with zeros; encode gives them back.
    let padded = |len: usize| -> Vec<u16> {
        (0..len)
            .map(|i| words.get(i).copied().unwrap_or(0))
            .collect()
    };
    let inputs = PlcInputs::decode(&words, axes, order);
    assert_eq!(inputs.axes.len(), axes);
    assert_eq!(
        inputs.encode(order),
        padded(PlcInputs::packed_len(axes)),
        "PlcInputs round trip"
    );
    let outputs = ControllerOutputs::decode(&words, axes, order);
    assert_eq!(
        outputs.encode(axes, order),
        padded(ControllerOutputs::packed_len(axes)),
        "ControllerOutputs round trip"
    );
}

/// The config loader on arbitrary text. An accepted config must give a map, an
/// image whose every field is readable, and a control cycle that runs one
/// cycle on all-zero inputs; a refused one must name at least one problem.
pub fn config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match from_toml_str(text) {
        Ok(cfg) => {
            let map = RegisterMap::try_from_config(&cfg).expect("validated config lays out");
            assert!(map.span().end <= 65536);
            let axes = map.axes().len();
            assert_eq!(axes, cfg.axes.len());
            let image = SharedImage::new(map);
            let _ = dump(&image);
            let mut cycle = ControlCycle::new(&cfg);
            let mut events = Vec::new();
            let inputs = image.snapshot_inputs();
            let out = cycle.run(0.0, &inputs, Diagnostics::default(), &mut events);
            assert_eq!(out.axes.len(), axes);
            image.publish(&out);
            assert_eq!(image.snapshot_outputs().axes.len(), axes);
        }
        Err(e) => {
            assert!(!e.problems.is_empty());
            assert!(!e.to_string().is_empty());
        }
    }
}
