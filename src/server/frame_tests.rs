use super::*;
use crane_core::test_support::proptest_config;
use proptest::prelude::*;

fn hdr(tid: u16, protocol: u16, length: u16, unit: u8) -> [u8; 7] {
    let [t0, t1] = tid.to_be_bytes();
    let [p0, p1] = protocol.to_be_bytes();
    let [l0, l1] = length.to_be_bytes();
    [t0, t1, p0, p1, l0, l1, unit]
}

#[test]
fn header_accepts_spec_lengths_and_protocol_zero() {
    let h = parse_header(&hdr(0x1234, 0, 6, 255)).unwrap();
    assert_eq!(h.transaction_id, 0x1234);
    assert_eq!(h.unit_id, 255);
    assert_eq!(h.pdu_len(), 5);
    assert!(parse_header(&hdr(0, 0, 2, 0)).is_ok());
    assert!(parse_header(&hdr(0, 0, 254, 0)).is_ok());
}

#[test]
fn header_refuses_uncapped_length_and_foreign_protocol() {
    for length in [0, 1, 255, 0x0100, 0xFFFF] {
        assert_eq!(
            parse_header(&hdr(0, 0, length, 1)),
            Err(HeaderError::Length(length))
        );
    }
    assert_eq!(
        parse_header(&hdr(0, 1, 6, 1)),
        Err(HeaderError::ProtocolId(1))
    );
}

#[test]
fn read_quantity_limits() {
    assert_eq!(
        parse_pdu(&[0x03, 0, 10, 0, 125]),
        Ok(Request::ReadHolding {
            address: 10,
            quantity: 125
        })
    );
    assert!(matches!(
        parse_pdu(&[0x04, 0, 0, 0, 126]),
        Err(PduError::InvalidData { function: 4, .. })
    ));
    assert!(matches!(
        parse_pdu(&[0x03, 0, 0, 0, 0]),
        Err(PduError::InvalidData { .. })
    ));
    // trailing or missing bytes are data-value errors, not panics
    assert!(matches!(
        parse_pdu(&[0x03, 0, 0, 0, 1, 0]),
        Err(PduError::InvalidData { .. })
    ));
    assert!(matches!(
        parse_pdu(&[0x03, 0, 0]),
        Err(PduError::InvalidData { .. })
    ));
}

#[test]
fn fc16_quantity_0x8000_is_a_data_value_error_not_an_overflow() {
    // tokio-modbus 0.17.0 computes `quantity * 2` in u16 here.
    let e = parse_pdu(&[0x10, 0, 0, 0x80, 0x00, 0x00]).unwrap_err();
    assert_eq!(e.exception(), Some((0x10, EXCEPTION_ILLEGAL_DATA_VALUE)));
    let e = parse_pdu(&[0x17, 0, 0, 0, 1, 0, 0, 0x80, 0, 0]).unwrap_err();
    assert_eq!(e.exception(), Some((0x17, EXCEPTION_ILLEGAL_DATA_VALUE)));
}

#[test]
fn fc16_byte_count_must_match_quantity_and_length() {
    assert_eq!(
        parse_pdu(&[0x10, 0, 1, 0, 2, 4, 0, 7, 0, 8]),
        Ok(Request::WriteMultiple {
            address: 1,
            words: vec![7, 8]
        })
    );
    for bad in [
        &[0x10, 0, 1, 0, 2, 3, 0, 7, 0][..],       // byte count odd
        &[0x10, 0, 1, 0, 2, 4, 0, 7, 0][..],       // short
        &[0x10, 0, 1, 0, 2, 4, 0, 7, 0, 8, 9][..], // long
        &[0x10, 0, 1, 0, 124, 248][..],            // quantity > 123
    ] {
        assert!(
            matches!(parse_pdu(bad), Err(PduError::InvalidData { .. })),
            "{bad:?}"
        );
    }
}

#[test]
fn coils_and_other_functions_are_illegal_function() {
    // The malformed FC15 that panics tokio-modbus: quantity 0xFFFF, 1 byte.
    let fc15 = [0x0F, 0, 0, 0xFF, 0xFF, 1, 0xFF];
    assert_eq!(parse_pdu(&fc15), Err(PduError::UnsupportedFunction(0x0F)));
    for fc in [
        0x01, 0x02, 0x05, 0x08, 0x11, 0x16, 0x2B, 0x00, 0x7F, 0x80, 0xFF,
    ] {
        assert_eq!(
            parse_pdu(&[fc, 0, 0, 0, 1]).unwrap_err().exception(),
            Some((fc, EXCEPTION_ILLEGAL_FUNCTION))
        );
    }
    assert_eq!(parse_pdu(&[]), Err(PduError::Empty));
    assert_eq!(PduError::Empty.exception(), None);
}

#[test]
fn exception_adu_echoes_header_and_sets_high_bit() {
    let h = parse_header(&hdr(0xBEEF, 0, 6, 7)).unwrap();
    assert_eq!(
        exception_adu(&h, 0x10, 3),
        [0xBE, 0xEF, 0, 0, 0, 3, 7, 0x90, 3]
    );
    assert_eq!(exception_adu(&h, 0xFF, 1)[7], 0xFF);
}

fn valid_request() -> impl Strategy<Value = Request> {
    prop_oneof![
        (any::<u16>(), 1..=MAX_READ_QUANTITY)
            .prop_map(|(address, quantity)| Request::ReadHolding { address, quantity }),
        (any::<u16>(), 1..=MAX_READ_QUANTITY)
            .prop_map(|(address, quantity)| Request::ReadInput { address, quantity }),
        (any::<u16>(), any::<u16>())
            .prop_map(|(address, value)| Request::WriteSingle { address, value }),
        (
            any::<u16>(),
            prop::collection::vec(any::<u16>(), 1..=MAX_WRITE_QUANTITY as usize)
        )
            .prop_map(|(address, words)| Request::WriteMultiple { address, words }),
        (
            any::<u16>(),
            1..=MAX_READ_QUANTITY,
            any::<u16>(),
            prop::collection::vec(any::<u16>(), 1..=MAX_READ_WRITE_QUANTITY as usize)
        )
            .prop_map(|(read_address, read_quantity, write_address, words)| {
                Request::ReadWrite {
                    read_address,
                    read_quantity,
                    write_address,
                    words,
                }
            }),
    ]
}

proptest! {
    #![proptest_config(proptest_config(2000, 0x5EED_F00D))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        let result = parse_pdu(&bytes);
        if let Ok(req) = &result {
            // anything accepted re-encodes to exactly the bytes given
            prop_assert_eq!(encode_pdu(req), bytes.clone());
            prop_assert!(bytes.len() <= MAX_PDU_LEN);
        }
        let mut head = [0u8; MBAP_HEADER_LEN];
        for (d, s) in head.iter_mut().zip(bytes.iter()) {
            *d = *s;
        }
        if let Ok(h) = parse_header(&head) {
            prop_assert!((1..=MAX_PDU_LEN).contains(&h.pdu_len()));
        }
    }

    #[test]
    fn arbitrary_valid_shaped_pdus_never_panic(
        fc in prop::sample::select(vec![0x03u8, 0x04, 0x06, 0x10, 0x17, 0x0F]),
        rest in prop::collection::vec(any::<u8>(), 0..260),
    ) {
        let mut pdu = vec![fc];
        pdu.extend(rest);
        let _ = parse_pdu(&pdu);
    }

    #[test]
    fn valid_encodings_are_accepted(req in valid_request()) {
        let pdu = encode_pdu(&req);
        prop_assert!(pdu.len() <= MAX_PDU_LEN);
        prop_assert_eq!(parse_pdu(&pdu), Ok(req.clone()));
        let adu = encode_adu(9, 1, &pdu);
        let head: [u8; MBAP_HEADER_LEN] = adu[..MBAP_HEADER_LEN].try_into().unwrap();
        prop_assert_eq!(parse_header(&head).map(|h| h.pdu_len()), Ok(pdu.len()));
    }
}
