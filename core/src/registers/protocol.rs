//! The Modbus protocol's limits (Modbus Application Protocol v1.1b3 and
//! Modbus Messaging on TCP/IP v1.0b): the one definition the server's frame
//! parser, the register image and the client side read. Pure constants and
//! checks, no I/O.

use std::ops::RangeInclusive;

/// Bytes in the MBAP header (transaction id, protocol id, length, unit id).
pub const MBAP_HEADER_LEN: usize = 7;
/// The largest PDU the spec allows (256-byte serial ADU minus address and CRC).
pub const MAX_PDU_LEN: usize = 253;
/// The largest Modbus/TCP ADU: MBAP header + the largest PDU (260 bytes).
pub const MAX_ADU_LEN: usize = MBAP_HEADER_LEN + MAX_PDU_LEN;
/// The MBAP length field counts the unit id plus the PDU: 1 + 1..=253.
pub const MBAP_LENGTH_RANGE: RangeInclusive<u16> = 2..=254;

/// FC3/FC4 and the FC23 read part: at most 125 registers (250 data bytes).
pub const MAX_READ_QUANTITY: u16 = 125;
/// FC16: at most 123 registers (246 data bytes).
pub const MAX_WRITE_QUANTITY: u16 = 123;
/// FC23 write part: at most 121 registers (242 data bytes).
pub const MAX_READ_WRITE_QUANTITY: u16 = 121;

/// Registers a read may ask for (FC3/FC4, FC23's read part).
pub const READ_QUANTITY: RangeInclusive<u16> = 1..=MAX_READ_QUANTITY;
/// Registers an FC16 may write.
pub const WRITE_QUANTITY: RangeInclusive<u16> = 1..=MAX_WRITE_QUANTITY;
/// Registers an FC23 may write.
pub const READ_WRITE_QUANTITY: RangeInclusive<u16> = 1..=MAX_READ_WRITE_QUANTITY;

/// Function codes the daemon serves.
pub mod function {
    /// Read holding registers.
    pub const READ_HOLDING: u8 = 0x03;
    /// Read input registers (the same table as FC3 here).
    pub const READ_INPUT: u8 = 0x04;
    /// Write single register.
    pub const WRITE_SINGLE: u8 = 0x06;
    /// Write multiple registers.
    pub const WRITE_MULTIPLE: u8 = 0x10;
    /// Read/write multiple registers.
    pub const READ_WRITE: u8 = 0x17;
}

/// Modbus exception codes the daemon answers.
pub mod exception {
    /// 01: function not served, or a write from a peer that may not write.
    pub const ILLEGAL_FUNCTION: u8 = 0x01;
    /// 02: an address outside the map, or a write to a controller register.
    pub const ILLEGAL_DATA_ADDRESS: u8 = 0x02;
    /// 03: bad quantity, byte count or PDU length.
    pub const ILLEGAL_DATA_VALUE: u8 = 0x03;
    /// 04: the register bank failed to answer what was asked.
    pub const SERVER_DEVICE_FAILURE: u8 = 0x04;
    /// 0x0B, "gateway target device failed to respond": a unit id not served.
    pub const GATEWAY_TARGET: u8 = 0x0B;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_fit_the_largest_pdu() {
        // FC3 response: function + byte count + 2 per register.
        assert!(2 + 2 * usize::from(MAX_READ_QUANTITY) <= MAX_PDU_LEN);
        // FC16 request: function + address + quantity + byte count + data.
        assert!(6 + 2 * usize::from(MAX_WRITE_QUANTITY) <= MAX_PDU_LEN);
        // FC23 request: 10 bytes of fields + data.
        assert!(10 + 2 * usize::from(MAX_READ_WRITE_QUANTITY) <= MAX_PDU_LEN);
        assert_eq!(usize::from(*MBAP_LENGTH_RANGE.end()), MAX_PDU_LEN + 1);
        assert_eq!(MAX_ADU_LEN, 260);
    }
}
