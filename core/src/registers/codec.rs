//! Values ↔ 16-bit registers. 32-bit values take two registers; which comes
//! first is the [`WordOrder`] (high first = Siemens S7 REAL/DINT). Within a
//! register the bytes are big-endian as Modbus defines, so that needs no option.
//!
//! f32 is carried bit-exactly, NaN payloads included: decoding can yield NaN
//! or infinity, and callers validate (a PLC may send anything).

use crate::config::WordOrder;

use crate::contract::FieldType;

/// Two registers of a 32-bit value, in wire order.
pub fn encode_u32(v: u32, order: WordOrder) -> [u16; 2] {
    let hi = (v >> 16) as u16;
    let lo = (v & 0xFFFF) as u16;
    match order {
        WordOrder::HighFirst => [hi, lo],
        WordOrder::LowFirst => [lo, hi],
    }
}

/// The 32-bit value of two registers in wire order.
pub fn decode_u32(w: [u16; 2], order: WordOrder) -> u32 {
    let (hi, lo) = match order {
        WordOrder::HighFirst => (w[0], w[1]),
        WordOrder::LowFirst => (w[1], w[0]),
    };
    (u32::from(hi) << 16) | u32::from(lo)
}

pub fn encode_i32(v: i32, order: WordOrder) -> [u16; 2] {
    encode_u32(v as u32, order)
}
pub fn decode_i32(w: [u16; 2], order: WordOrder) -> i32 {
    decode_u32(w, order) as i32
}
pub fn encode_f32(v: f32, order: WordOrder) -> [u16; 2] {
    encode_u32(v.to_bits(), order)
}
pub fn decode_f32(w: [u16; 2], order: WordOrder) -> f32 {
    f32::from_bits(decode_u32(w, order))
}
pub fn encode_i16(v: i16) -> u16 {
    v as u16
}
pub fn decode_i16(w: u16) -> i16 {
    w as i16
}

/// A typed value of any field type (for tools that handle fields generically).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    U16(u16),
    I16(i16),
    U32(u32),
    I32(i32),
    F32(f32),
}

impl Value {
    pub fn ty(self) -> FieldType {
        match self {
            Value::U16(_) => FieldType::U16,
            Value::I16(_) => FieldType::I16,
            Value::U32(_) => FieldType::U32,
            Value::I32(_) => FieldType::I32,
            Value::F32(_) => FieldType::F32,
        }
    }

    /// The registers of this value (1 or 2), in wire order.
    pub fn encode(self, order: WordOrder) -> Vec<u16> {
        match self {
            Value::U16(v) => vec![v],
            Value::I16(v) => vec![encode_i16(v)],
            Value::U32(v) => encode_u32(v, order).to_vec(),
            Value::I32(v) => encode_i32(v, order).to_vec(),
            Value::F32(v) => encode_f32(v, order).to_vec(),
        }
    }

    /// Decode a value of type `ty` from the start of `words`; `None` if too short.
    pub fn decode(ty: FieldType, words: &[u16], order: WordOrder) -> Option<Value> {
        let two = || -> Option<[u16; 2]> { Some([*words.first()?, *words.get(1)?]) };
        Some(match ty {
            FieldType::U16 => Value::U16(*words.first()?),
            FieldType::I16 => Value::I16(decode_i16(*words.first()?)),
            FieldType::U32 => Value::U32(decode_u32(two()?, order)),
            FieldType::I32 => Value::I32(decode_i32(two()?, order)),
            FieldType::F32 => Value::F32(decode_f32(two()?, order)),
        })
    }

    /// The value as f64 (for display and tests).
    pub fn as_f64(self) -> f64 {
        match self {
            Value::U16(v) => v.into(),
            Value::I16(v) => v.into(),
            Value::U32(v) => v.into(),
            Value::I32(v) => v.into(),
            Value::F32(v) => v.into(),
        }
    }
}

/// Sequential writer into a word buffer (the typed views use it).
pub(crate) struct WordWriter<'a> {
    pub(crate) out: &'a mut Vec<u16>,
    pub(crate) order: WordOrder,
}

impl WordWriter<'_> {
    pub(crate) fn u16(&mut self, v: u16) {
        self.out.push(v);
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.out.extend(encode_u32(v, self.order));
    }
    pub(crate) fn f32(&mut self, v: f32) {
        self.out.extend(encode_f32(v, self.order));
    }
    /// Append `v` as a field of type `ty` (`None`, or another type: zeros).
    pub(crate) fn value(&mut self, ty: FieldType, v: Option<Value>) {
        match (ty, v) {
            (FieldType::U16, Some(Value::U16(x))) => self.u16(x),
            (FieldType::I16, Some(Value::I16(x))) => self.u16(encode_i16(x)),
            (FieldType::U32, Some(Value::U32(x))) => self.u32(x),
            (FieldType::I32, Some(Value::I32(x))) => self.out.extend(encode_i32(x, self.order)),
            (FieldType::F32, Some(Value::F32(x))) => self.f32(x),
            (ty, _) => (0..ty.words()).for_each(|_| self.u16(0)),
        }
    }
}

/// Sequential reader from a word buffer; reads past the end yield 0 so a
/// short buffer can never panic (the views check lengths up front).
pub(crate) struct WordReader<'a> {
    pub(crate) words: &'a [u16],
    pub(crate) pos: usize,
    pub(crate) order: WordOrder,
}

impl WordReader<'_> {
    pub(crate) fn u16(&mut self) -> u16 {
        let v = self.words.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        v
    }
    pub(crate) fn u32(&mut self) -> u32 {
        let w = [self.u16(), self.u16()];
        decode_u32(w, self.order)
    }
    pub(crate) fn f32(&mut self) -> f32 {
        f32::from_bits(self.u32())
    }
    /// The next field of type `ty`.
    pub(crate) fn value(&mut self, ty: FieldType) -> Value {
        match ty {
            FieldType::U16 => Value::U16(self.u16()),
            FieldType::I16 => Value::I16(decode_i16(self.u16())),
            FieldType::U32 => Value::U32(self.u32()),
            FieldType::I32 => Value::I32(self.u32() as i32),
            FieldType::F32 => Value::F32(self.f32()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::proptest_config;
    use proptest::prelude::*;

    const ORDERS: [WordOrder; 2] = [WordOrder::HighFirst, WordOrder::LowFirst];

    #[test]
    fn high_first_is_big_endian_like_s7() {
        // 1.0f32 = 0x3F80_0000
        assert_eq!(encode_f32(1.0, WordOrder::HighFirst), [0x3F80, 0x0000]);
        assert_eq!(encode_f32(1.0, WordOrder::LowFirst), [0x0000, 0x3F80]);
        assert_eq!(
            encode_u32(0x1234_5678, WordOrder::HighFirst),
            [0x1234, 0x5678]
        );
        assert_eq!(encode_i32(-2, WordOrder::HighFirst), [0xFFFF, 0xFFFE]);
        assert_eq!(decode_i16(0xFFFF), -1);
    }

    #[test]
    fn nan_payload_and_infinities_survive() {
        for bits in [
            0x7FC0_0001u32,
            0xFFBF_FFFF,
            0x7F80_0000,
            0xFF80_0000,
            0x8000_0000,
        ] {
            for o in ORDERS {
                let w = encode_f32(f32::from_bits(bits), o);
                assert_eq!(decode_f32(w, o).to_bits(), bits);
            }
        }
    }

    #[test]
    fn decode_of_a_short_buffer_is_none() {
        assert_eq!(
            Value::decode(FieldType::F32, &[1], WordOrder::HighFirst),
            None
        );
        assert_eq!(
            Value::decode(FieldType::U16, &[], WordOrder::HighFirst),
            None
        );
    }

    proptest! {
        #![proptest_config(proptest_config(2000, 0x5EED_C0DEC))]
        #[test]
        fn roundtrip_every_type_and_order(a: u16, b: i16, c: u32, d: i32, bits: u32, hi: bool) {
            let o = if hi { WordOrder::HighFirst } else { WordOrder::LowFirst };
            for v in [Value::U16(a), Value::I16(b), Value::U32(c), Value::I32(d)] {
                let w = v.encode(o);
                prop_assert_eq!(w.len(), usize::from(v.ty().words()));
                prop_assert_eq!(Value::decode(v.ty(), &w, o), Some(v));
            }
            let w = Value::F32(f32::from_bits(bits)).encode(o);
            match Value::decode(FieldType::F32, &w, o) {
                Some(Value::F32(f)) => prop_assert_eq!(f.to_bits(), bits),
                other => prop_assert!(false, "{:?}", other),
            }
        }

        #[test]
        fn the_two_orders_are_word_swaps(c: u32) {
            let h = encode_u32(c, WordOrder::HighFirst);
            let l = encode_u32(c, WordOrder::LowFirst);
            prop_assert_eq!([h[1], h[0]], l);
        }
    }
}
