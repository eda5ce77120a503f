//! Pure, panic-free validation of Modbus/TCP request frames.
//!
//! The guard parses every frame exactly once, here: this is the one place the
//! protocol's quantities, byte counts and PDU lengths are checked (limits from
//! [`crane_core::registers::protocol`]); the [`Request`] goes straight to the
//! register bank's handler ([`crate::server::BankService`]). Nothing here indexes out of bounds, overflows, or allocates more
//! than the frame itself: it can be fed arbitrary bytes (see the proptest).

use thiserror::Error;

use crane_core::registers::protocol::{
    exception, READ_QUANTITY, READ_WRITE_QUANTITY, WRITE_QUANTITY,
};
pub use crane_core::registers::protocol::{
    MAX_ADU_LEN, MAX_PDU_LEN, MAX_READ_QUANTITY, MAX_READ_WRITE_QUANTITY, MAX_WRITE_QUANTITY,
    MBAP_HEADER_LEN, MBAP_LENGTH_RANGE,
};

/// Modbus exception codes the guard answers itself.
pub const EXCEPTION_ILLEGAL_FUNCTION: u8 = exception::ILLEGAL_FUNCTION;
/// Exception 03.
pub const EXCEPTION_ILLEGAL_DATA_VALUE: u8 = exception::ILLEGAL_DATA_VALUE;
/// Exception 0x0B, "gateway target device failed to respond": the reply to a
/// unit id this server does not serve.
pub const EXCEPTION_GATEWAY_TARGET: u8 = exception::GATEWAY_TARGET;

/// A decoded MBAP header whose protocol id and length are valid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MbapHeader {
    pub transaction_id: u16,
    /// The raw length field, within [`MBAP_LENGTH_RANGE`].
    pub length: u16,
    pub unit_id: u8,
}

impl MbapHeader {
    /// Bytes of PDU following the header (1..=253).
    #[must_use]
    pub fn pdu_len(&self) -> usize {
        usize::from(self.length).saturating_sub(1)
    }
}

/// Why a header is not a Modbus/TCP header: the stream is garbage and the
/// connection is closed (there is no way to resynchronise a TCP byte stream).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum HeaderError {
    #[error("protocol id {0:#06x} is not Modbus (0)")]
    ProtocolId(u16),
    #[error("MBAP length {0} outside 2..=254")]
    Length(u16),
}

/// Parse and check the 7-byte MBAP header.
pub fn parse_header(bytes: &[u8; MBAP_HEADER_LEN]) -> Result<MbapHeader, HeaderError> {
    let [t0, t1, p0, p1, l0, l1, unit_id] = *bytes;
    let protocol_id = u16::from_be_bytes([p0, p1]);
    if protocol_id != 0 {
        return Err(HeaderError::ProtocolId(protocol_id));
    }
    let length = u16::from_be_bytes([l0, l1]);
    if !MBAP_LENGTH_RANGE.contains(&length) {
        return Err(HeaderError::Length(length));
    }
    Ok(MbapHeader {
        transaction_id: u16::from_be_bytes([t0, t1]),
        length,
        unit_id,
    })
}

/// A request the daemon serves, fully validated against the protocol limits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Request {
    /// FC3.
    ReadHolding { address: u16, quantity: u16 },
    /// FC4 (the same table as FC3).
    ReadInput { address: u16, quantity: u16 },
    /// FC6.
    WriteSingle { address: u16, value: u16 },
    /// FC16.
    WriteMultiple { address: u16, words: Vec<u16> },
    /// FC23.
    ReadWrite {
        read_address: u16,
        read_quantity: u16,
        write_address: u16,
        words: Vec<u16>,
    },
}

impl Request {
    /// The function code on the wire.
    #[must_use]
    pub fn function_code(&self) -> u8 {
        match self {
            Self::ReadHolding { .. } => 0x03,
            Self::ReadInput { .. } => 0x04,
            Self::WriteSingle { .. } => 0x06,
            Self::WriteMultiple { .. } => 0x10,
            Self::ReadWrite { .. } => 0x17,
        }
    }

    /// Whether the request changes registers (subject to `server.writers`).
    #[must_use]
    pub fn is_write(&self) -> bool {
        matches!(
            self,
            Self::WriteSingle { .. } | Self::WriteMultiple { .. } | Self::ReadWrite { .. }
        )
    }
}

/// Why a well-framed PDU is refused; each maps to the exception the guard sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum PduError {
    /// Cannot happen behind a valid header (length ≥ 2); no function code to answer.
    #[error("empty PDU")]
    Empty,
    /// Exception 01: coils, discrete inputs, FC22, diagnostics, … are not served.
    #[error("function code {0:#04x} not supported")]
    UnsupportedFunction(u8),
    /// Exception 03: bad quantity, byte count or PDU length.
    #[error("function {function:#04x}: {reason}")]
    InvalidData { function: u8, reason: &'static str },
}

impl PduError {
    /// `(function code, exception code)` for the reply, if one can be sent.
    #[must_use]
    pub fn exception(&self) -> Option<(u8, u8)> {
        match *self {
            Self::Empty => None,
            Self::UnsupportedFunction(function) => Some((function, EXCEPTION_ILLEGAL_FUNCTION)),
            Self::InvalidData { function, .. } => Some((function, EXCEPTION_ILLEGAL_DATA_VALUE)),
        }
    }
}

/// Big-endian u16 at `offset`, or `None` past the end.
fn be16(pdu: &[u8], offset: usize) -> Option<u16> {
    let hi = *pdu.get(offset)?;
    let lo = *pdu.get(offset.checked_add(1)?)?;
    Some(u16::from_be_bytes([hi, lo]))
}

/// `count` big-endian words starting at `offset`, or `None` past the end.
fn words(pdu: &[u8], offset: usize, count: u16) -> Option<Vec<u16>> {
    let bytes = pdu
        .get(offset..)?
        .get(..usize::from(count).checked_mul(2)?)?;
    Some(
        bytes
            .chunks_exact(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect(),
    )
}

/// Validate a request PDU (function code first). Never panics.
pub fn parse_pdu(pdu: &[u8]) -> Result<Request, PduError> {
    let Some(&function) = pdu.first() else {
        return Err(PduError::Empty);
    };
    let bad = |reason| PduError::InvalidData { function, reason };
    let exact_len = |n: usize| {
        if pdu.len() == n {
            Ok(())
        } else {
            Err(bad("wrong PDU length"))
        }
    };
    // The write part of an FC16 or FC23: `quantity` words within the function's
    // limit, `byte_count` bytes of them (2 x quantity) from `at`, where the PDU ends.
    let write_words = |at: usize, quantity: u16, byte_count: u8| {
        let (limit, outside, not_twice) = if function == 0x10 {
            (
                WRITE_QUANTITY,
                "write quantity outside 1..=123",
                "byte count is not 2 x quantity",
            )
        } else {
            (
                READ_WRITE_QUANTITY,
                "write quantity outside 1..=121",
                "byte count is not 2 x write quantity",
            )
        };
        if !limit.contains(&quantity) {
            return Err(bad(outside));
        }
        if u32::from(byte_count) != 2 * u32::from(quantity) {
            return Err(bad(not_twice));
        }
        exact_len(at + usize::from(byte_count))?;
        words(pdu, at, quantity).ok_or(bad("truncated"))
    };
    match function {
        0x03 | 0x04 => {
            exact_len(5)?;
            let (address, quantity) = (be16(pdu, 1), be16(pdu, 3));
            let (Some(address), Some(quantity)) = (address, quantity) else {
                return Err(bad("truncated"));
            };
            if !READ_QUANTITY.contains(&quantity) {
                return Err(bad("read quantity outside 1..=125"));
            }
            Ok(if function == 0x03 {
                Request::ReadHolding { address, quantity }
            } else {
                Request::ReadInput { address, quantity }
            })
        }
        0x06 => {
            exact_len(5)?;
            match (be16(pdu, 1), be16(pdu, 3)) {
                (Some(address), Some(value)) => Ok(Request::WriteSingle { address, value }),
                _ => Err(bad("truncated")),
            }
        }
        0x10 => {
            let (Some(address), Some(quantity), Some(&byte_count)) =
                (be16(pdu, 1), be16(pdu, 3), pdu.get(5))
            else {
                return Err(bad("truncated"));
            };
            let words = write_words(6, quantity, byte_count)?;
            Ok(Request::WriteMultiple { address, words })
        }
        0x17 => {
            let fields = (
                be16(pdu, 1),
                be16(pdu, 3),
                be16(pdu, 5),
                be16(pdu, 7),
                pdu.get(9),
            );
            let (Some(read_address), Some(read_quantity), Some(write_address), Some(wq), Some(&bc)) =
                fields
            else {
                return Err(bad("truncated"));
            };
            if !READ_QUANTITY.contains(&read_quantity) {
                return Err(bad("read quantity outside 1..=125"));
            }
            let words = write_words(10, wq, bc)?;
            Ok(Request::ReadWrite {
                read_address,
                read_quantity,
                write_address,
                words,
            })
        }
        other => Err(PduError::UnsupportedFunction(other)),
    }
}

/// Encode a request PDU (the inverse of [`parse_pdu`] for valid requests);
/// used by tests and tools that talk raw frames.
#[must_use]
pub fn encode_pdu(request: &Request) -> Vec<u8> {
    let mut out = vec![request.function_code()];
    let mut put = |v: u16| out.extend_from_slice(&v.to_be_bytes());
    match request {
        Request::ReadHolding { address, quantity } | Request::ReadInput { address, quantity } => {
            put(*address);
            put(*quantity);
        }
        Request::WriteSingle { address, value } => {
            put(*address);
            put(*value);
        }
        Request::WriteMultiple { address, words } => {
            put(*address);
            put_write_part(&mut out, words);
        }
        Request::ReadWrite {
            read_address,
            read_quantity,
            write_address,
            words,
        } => {
            put(*read_address);
            put(*read_quantity);
            put(*write_address);
            put_write_part(&mut out, words);
        }
    }
    out
}

/// The write part of an FC16 or FC23 request: quantity, byte count, the words.
fn put_write_part(out: &mut Vec<u8>, words: &[u16]) {
    out.extend_from_slice(&u16::try_from(words.len()).unwrap_or(u16::MAX).to_be_bytes());
    out.push(u8::try_from(words.len() * 2).unwrap_or(u8::MAX));
    words
        .iter()
        .for_each(|w| out.extend_from_slice(&w.to_be_bytes()));
}

/// A complete ADU (MBAP header + PDU). A PDU longer than 253 bytes is
/// truncated to keep the length field consistent.
#[must_use]
pub fn encode_adu(transaction_id: u16, unit_id: u8, pdu: &[u8]) -> Vec<u8> {
    let pdu = pdu.get(..MAX_PDU_LEN).unwrap_or(pdu);
    let length = u16::try_from(pdu.len() + 1).unwrap_or(u16::MAX);
    let mut out = Vec::with_capacity(MBAP_HEADER_LEN + pdu.len());
    out.extend_from_slice(&transaction_id.to_be_bytes());
    out.extend_from_slice(&[0, 0]);
    out.extend_from_slice(&length.to_be_bytes());
    out.push(unit_id);
    out.extend_from_slice(pdu);
    out
}

/// The exception ADU answering `function` with `code`. The high bit of a
/// function code ≥ 0x80 is already set, so OR (not add) keeps it in range.
#[must_use]
pub fn exception_adu(header: &MbapHeader, function: u8, code: u8) -> [u8; 9] {
    let [t0, t1] = header.transaction_id.to_be_bytes();
    [t0, t1, 0, 0, 0, 3, header.unit_id, function | 0x80, code]
}

#[cfg(test)]
#[path = "frame_tests.rs"]
mod tests;
