//! The shared register image: one `Mutex<Vec<u16>>` the Modbus server and the
//! control cycle exchange data through. The lock is held only to copy words
//! (microseconds) and never across an `.await` (all methods are sync).
//!
//! Request rules (docs/PLC.md), checked before anything is touched:
//! - quantity outside the protocol's limits ([`super::protocol`]: 1..=125 read,
//!   1..=123 write, 1..=121 FC23 write) → IllegalDataValue. The server's frame
//!   parser refuses such frames first; the image applies the same rule (the
//!   same constants) for every other caller of its public API;
//! - address + quantity beyond 65536, or any address not in a field (gaps between
//!   explicitly placed fields included) → IllegalDataAddress;
//! - a write touching a `controller` register → IllegalDataAddress, nothing changes;
//! - a write covering only part of a 32-bit field → IllegalDataAddress: a REAL is
//!   never half-updated, so a PLC must write it with one FC16 (FC6 can write
//!   only 16-bit fields). Reading part of a 32-bit field is harmless and allowed.
//!
//! Who may write at all is the server's business, not the image's.
//!
//! Arrival stamps: a write handed in with its arrival instant
//! ([`RegisterBank::write_stamped`], FC16; [`RegisterBank::write_read_into_stamped`],
//! FC23) that covers an axis's `<axis>.position` records that instant for the axis,
//! under the same lock as the words, unless it leaves the value's words as they were
//! (the PLC rewrote the laser's last value: the same sample, which keeps the stamp of
//! its first arrival). A refused write records nothing, a read nothing. The image only
//! carries the instants it is given; it never reads a clock. The snapshot hands them
//! out with the inputs ([`SharedImage::snapshot_inputs_stamped_into`]).

use std::ops::Range;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use super::bank::{RegisterBank, RequestError};
use super::codec::Value;
use super::map::{Access, RegisterMap};
use super::views::{ControllerOutputs, InputSlots, OutputSlots, PlcInputs};

pub use super::protocol::{MAX_READ_QUANTITY, MAX_WRITE_QUANTITY};
use super::protocol::{READ_QUANTITY, READ_WRITE_QUANTITY, WRITE_QUANTITY};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct WordKind {
    /// `None`: a gap, not part of the map.
    access: Option<Access>,
    /// First / last register of its field (both for 16-bit fields).
    first: bool,
    last: bool,
}

const GAP: WordKind = WordKind {
    access: None,
    first: false,
    last: false,
};

#[derive(Debug)]
pub struct SharedImage {
    map: RegisterMap,
    /// Address of `words[0]` (the map's span start).
    base: u32,
    kinds: Vec<WordKind>,
    input_idx: Vec<usize>,
    output_idx: Vec<usize>,
    /// Per axis (map order): the indices in `words` of `<axis>.position`.
    position_idx: Vec<Range<usize>>,
    words: Mutex<Words>,
}

/// What the lock guards: the words and, per axis, when its `<axis>.position` value
/// arrived (`None`: never written with a stamp).
#[derive(Debug)]
struct Words {
    words: Vec<u16>,
    position_arrived: Vec<Option<Instant>>,
}

impl Words {
    /// Copy `src` to the word indices `dst` (checked by `check_write`), stamping
    /// `arrived` on each axis whose position it covers and changes (or that has no
    /// stamp yet).
    fn write(
        &mut self,
        dst: Range<usize>,
        src: &[u16],
        arrived: Option<Instant>,
        position_idx: &[Range<usize>],
    ) -> Result<(), RequestError> {
        if dst.len() != src.len() || dst.end > self.words.len() {
            return Err(RequestError::IllegalDataAddress);
        }
        if let Some(at) = arrived {
            for (p, stamp) in position_idx.iter().zip(self.position_arrived.iter_mut()) {
                // A write covers a 32-bit field whole or was refused before this.
                if p.is_empty() || p.start < dst.start || p.end > dst.end {
                    continue;
                }
                let new = src.get(p.start - dst.start..p.end - dst.start);
                if stamp.is_none() || new != self.words.get(p.clone()) {
                    *stamp = Some(at);
                }
            }
        }
        if let Some(d) = self.words.get_mut(dst) {
            d.copy_from_slice(src);
        }
        Ok(())
    }
}

impl SharedImage {
    /// An all-zero image of `map`.
    pub fn new(map: RegisterMap) -> Arc<SharedImage> {
        let span = map.span();
        let len = (span.end - span.start) as usize;
        let mut kinds = vec![GAP; len];
        for f in map.fields() {
            let r = f.range();
            for a in r.clone() {
                if let Some(k) = kinds.get_mut((a - span.start) as usize) {
                    *k = WordKind {
                        access: Some(f.access),
                        first: a == r.start,
                        last: a + 1 == r.end,
                    };
                }
            }
        }
        let idx = |addrs: &[u16]| -> Vec<usize> {
            addrs
                .iter()
                .map(|&a| (u32::from(a) - span.start) as usize)
                .collect()
        };
        let input_idx = idx(&InputSlots::of(&map).0);
        let output_idx = idx(&OutputSlots::of(&map).0);
        let position_idx: Vec<Range<usize>> = map
            .axes()
            .iter()
            .map(|a| {
                map.field(&format!("{a}.position")).map_or(0..0, |f| {
                    let r = f.range();
                    (r.start - span.start) as usize..(r.end - span.start) as usize
                })
            })
            .collect();
        Arc::new(SharedImage {
            base: span.start,
            kinds,
            input_idx,
            output_idx,
            words: Mutex::new(Words {
                words: vec![0; len],
                position_arrived: vec![None; position_idx.len()],
            }),
            position_idx,
            map,
        })
    }

    pub fn map(&self) -> &RegisterMap {
        &self.map
    }

    /// Poisoning cannot leave the words inconsistent (every update is a plain
    /// copy of checked words), so a poisoned lock is simply taken over.
    fn lock(&self) -> MutexGuard<'_, Words> {
        self.words.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Everything the PLC wrote, as of one instant: one lock to copy, decode after.
    pub fn snapshot_inputs(&self) -> PlcInputs {
        let mut out = PlcInputs::default();
        self.snapshot_inputs_into(&mut Vec::new(), &mut out);
        out
    }

    /// As [`snapshot_inputs`](Self::snapshot_inputs), reusing `packed` and
    /// `out`: no allocation once they have grown (the control cycle's way).
    pub fn snapshot_inputs_into(&self, packed: &mut Vec<u16>, out: &mut PlcInputs) {
        self.snapshot(packed, out, None);
    }

    /// As [`snapshot_inputs_into`](Self::snapshot_inputs_into), and per axis (map
    /// order) when its `<axis>.position` value arrived, as of the same lock
    /// (`arrived` is cleared first; no allocation once it has grown).
    pub fn snapshot_inputs_stamped_into(
        &self,
        packed: &mut Vec<u16>,
        out: &mut PlcInputs,
        arrived: &mut Vec<Option<Instant>>,
    ) {
        self.snapshot(packed, out, Some(arrived));
    }

    fn snapshot(
        &self,
        packed: &mut Vec<u16>,
        out: &mut PlcInputs,
        arrived: Option<&mut Vec<Option<Instant>>>,
    ) {
        packed.clear();
        {
            let w = self.lock();
            packed.extend(
                self.input_idx
                    .iter()
                    .map(|&i| w.words.get(i).copied().unwrap_or(0)),
            );
            if let Some(a) = arrived {
                a.clear();
                a.extend_from_slice(&w.position_arrived);
            }
        }
        out.decode_into(packed, self.map.axes().len(), self.map.word_order());
    }

    /// Publish all controller outputs at once (encoded before the lock).
    pub fn publish(&self, outputs: &ControllerOutputs) {
        self.publish_with(outputs, &mut Vec::new());
    }

    /// As [`publish`](Self::publish), encoding into `packed` (reused: no
    /// allocation once it has grown).
    pub fn publish_with(&self, outputs: &ControllerOutputs, packed: &mut Vec<u16>) {
        outputs.encode_into(self.map.axes().len(), self.map.word_order(), packed);
        let mut w = self.lock();
        for (&i, &v) in self.output_idx.iter().zip(packed.iter()) {
            if let Some(slot) = w.words.get_mut(i) {
                *slot = v;
            }
        }
    }

    /// The controller outputs as currently published (tests, diagnostics).
    pub fn snapshot_outputs(&self) -> ControllerOutputs {
        let packed: Vec<u16> = {
            let w = self.lock();
            self.output_idx
                .iter()
                .map(|&i| w.words.get(i).copied().unwrap_or(0))
                .collect()
        };
        ControllerOutputs::decode(&packed, self.map.axes().len(), self.map.word_order())
    }

    /// One field's current value by name (tools and tests; not for the cycle).
    pub fn field_value(&self, name: &str) -> Option<Value> {
        let f = self.map.field(name)?;
        let words = self.read(f.address, f.ty.words()).ok()?;
        Value::decode(f.ty, &words, self.map.word_order())
    }

    /// Index range in `words` for a request, after the quantity check.
    fn range(&self, address: u16, quantity: usize) -> Result<std::ops::Range<usize>, RequestError> {
        let start = u32::from(address);
        let end = start + quantity as u32;
        if end > 65536 || start < self.base {
            return Err(RequestError::IllegalDataAddress);
        }
        let (s, e) = ((start - self.base) as usize, (end - self.base) as usize);
        if e > self.kinds.len() {
            return Err(RequestError::IllegalDataAddress);
        }
        Ok(s..e)
    }

    fn check_read(
        &self,
        address: u16,
        quantity: u16,
    ) -> Result<std::ops::Range<usize>, RequestError> {
        if !READ_QUANTITY.contains(&quantity) {
            return Err(RequestError::IllegalDataValue);
        }
        let r = self.range(address, quantity.into())?;
        match self.kinds.get(r.clone()) {
            Some(k) if k.iter().all(|k| k.access.is_some()) => Ok(r),
            _ => Err(RequestError::IllegalDataAddress),
        }
    }

    fn check_write(
        &self,
        address: u16,
        len: usize,
        limits: std::ops::RangeInclusive<u16>,
    ) -> Result<std::ops::Range<usize>, RequestError> {
        if !u16::try_from(len).is_ok_and(|n| limits.contains(&n)) {
            return Err(RequestError::IllegalDataValue);
        }
        let r = self.range(address, len)?;
        let kinds = self
            .kinds
            .get(r.clone())
            .ok_or(RequestError::IllegalDataAddress)?;
        let plc_only = kinds.iter().all(|k| k.access == Some(Access::Plc));
        let whole = kinds.first().is_some_and(|k| k.first) && kinds.last().is_some_and(|k| k.last);
        if plc_only && whole {
            Ok(r)
        } else {
            Err(RequestError::IllegalDataAddress)
        }
    }
}

impl RegisterBank for SharedImage {
    fn read(&self, address: u16, quantity: u16) -> Result<Vec<u16>, RequestError> {
        let r = self.check_read(address, quantity)?;
        let w = self.lock();
        w.words
            .get(r)
            .map(<[u16]>::to_vec)
            .ok_or(RequestError::IllegalDataAddress)
    }

    fn write(&self, address: u16, words: &[u16]) -> Result<(), RequestError> {
        self.write_arrived(address, words, None)
    }

    fn write_stamped(
        &self,
        address: u16,
        words: &[u16],
        arrived: Instant,
    ) -> Result<(), RequestError> {
        self.write_arrived(address, words, Some(arrived))
    }

    fn write_read(
        &self,
        write_address: u16,
        words: &[u16],
        read_address: u16,
        read_quantity: u16,
    ) -> Result<Vec<u16>, RequestError> {
        let mut out = vec![0; usize::from(read_quantity)];
        self.write_read_into(write_address, words, read_address, &mut out)?;
        Ok(out)
    }

    fn read_into(&self, address: u16, out: &mut [u16]) -> Result<(), RequestError> {
        let quantity = u16::try_from(out.len()).map_err(|_| RequestError::IllegalDataValue)?;
        let r = self.check_read(address, quantity)?;
        let w = self.lock();
        out.copy_from_slice(w.words.get(r).ok_or(RequestError::IllegalDataAddress)?);
        Ok(())
    }

    fn write_read_into(
        &self,
        write_address: u16,
        words: &[u16],
        read_address: u16,
        out: &mut [u16],
    ) -> Result<(), RequestError> {
        self.write_read_arrived(write_address, words, read_address, out, None)
    }

    fn write_read_into_stamped(
        &self,
        write_address: u16,
        words: &[u16],
        read_address: u16,
        out: &mut [u16],
        arrived: Instant,
    ) -> Result<(), RequestError> {
        self.write_read_arrived(write_address, words, read_address, out, Some(arrived))
    }
}

impl SharedImage {
    fn write_arrived(
        &self,
        address: u16,
        words: &[u16],
        arrived: Option<Instant>,
    ) -> Result<(), RequestError> {
        let r = self.check_write(address, words.len(), WRITE_QUANTITY)?;
        self.lock().write(r, words, arrived, &self.position_idx)
    }

    fn write_read_arrived(
        &self,
        write_address: u16,
        words: &[u16],
        read_address: u16,
        out: &mut [u16],
        arrived: Option<Instant>,
    ) -> Result<(), RequestError> {
        // Quantities first (exception 03 outranks 02, as the spec orders them).
        let read_quantity = u16::try_from(out.len())
            .ok()
            .filter(|q| READ_QUANTITY.contains(q))
            .ok_or(RequestError::IllegalDataValue)?;
        let wr = self.check_write(write_address, words.len(), READ_WRITE_QUANTITY)?;
        let rr = self.check_read(read_address, read_quantity)?;
        let mut w = self.lock();
        w.write(wr, words, arrived, &self.position_idx)?;
        out.copy_from_slice(w.words.get(rr).ok_or(RequestError::IllegalDataAddress)?);
        Ok(())
    }
}
