//! The register bank's request handler (rodbus style): a plain synchronous
//! function from a parsed [`Request`] to the response PDU, with the writer
//! check in front of the bank. The guard calls it with the request it parsed
//! (the frame is parsed once, in [`super::frame::parse_pdu`], which also
//! checked the quantities); addresses are the bank's to check. The bank call
//! is synchronous, so a write is applied whole before the guard's next await
//! and cannot be torn by the connection task being cancelled.
//!
//! The reply is encoded straight into the caller's buffer: no allocation per
//! request (reads copy at most 125 words through a stack buffer).

use std::sync::Arc;
use std::time::Instant;

use super::frame::Request;
use crane_core::registers::protocol::{MAX_PDU_LEN, MAX_READ_QUANTITY};
use crane_core::registers::{RegisterBank, RequestError};

/// What a connection may do: decided once, from its address
/// (`server.writers`) and, on the TLS listener, its certificate's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Permission {
    ReadWrite,
    ReadOnly,
    /// A TLS role in neither `writer_roles` nor `reader_roles`.
    Nothing,
}

/// One per connection: the bank plus what this peer may do.
#[derive(Clone)]
pub struct BankService {
    bank: Arc<dyn RegisterBank>,
    permission: Permission,
}

impl std::fmt::Debug for BankService {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BankService")
            .field("permission", &self.permission)
            .finish_non_exhaustive()
    }
}

/// A response PDU buffer: the largest PDU the protocol allows.
pub type PduBuf = [u8; MAX_PDU_LEN];

impl BankService {
    #[must_use]
    pub fn new(bank: Arc<dyn RegisterBank>, may_write: bool) -> Self {
        let permission = if may_write {
            Permission::ReadWrite
        } else {
            Permission::ReadOnly
        };
        Self::with_permission(bank, permission)
    }

    #[must_use]
    pub fn with_permission(bank: Arc<dyn RegisterBank>, permission: Permission) -> Self {
        Self { bank, permission }
    }

    /// Whether this connection may send `request` at all (else exception 01).
    #[must_use]
    pub fn allows(&self, request: &Request) -> bool {
        match self.permission {
            Permission::ReadWrite => true,
            Permission::ReadOnly => !request.is_write(),
            Permission::Nothing => false,
        }
    }

    /// Answer `request`, whose frame was complete at `arrived`: the response PDU
    /// is written to the start of `pdu` and its length returned; a refusal is the
    /// exception to send ([`RequestError::exception_code`]), and then nothing
    /// changed. Writes reach the bank with `arrived` (FC16 and FC23, the ones that
    /// can carry a REAL: the image stamps `<axis>.position` with it).
    pub fn answer(
        &self,
        request: &Request,
        arrived: Instant,
        pdu: &mut PduBuf,
    ) -> Result<usize, RequestError> {
        if !self.allows(request) {
            return Err(RequestError::IllegalFunction);
        }
        let function = request.function_code();
        let mut words = [0u16; MAX_READ_QUANTITY as usize];
        match request {
            Request::ReadHolding { address, quantity }
            | Request::ReadInput { address, quantity } => {
                let out = words
                    .get_mut(..usize::from(*quantity))
                    .ok_or(RequestError::IllegalDataValue)?;
                self.bank.read_into(*address, out)?;
                encode_words(pdu, function, out)
            }
            Request::WriteSingle { address, value } => {
                self.bank.write(*address, &[*value])?;
                Ok(encode_echo(pdu, function, *address, *value))
            }
            Request::WriteMultiple { address, words } => {
                let quantity =
                    u16::try_from(words.len()).map_err(|_| RequestError::IllegalDataValue)?;
                self.bank.write_stamped(*address, words, arrived)?;
                Ok(encode_echo(pdu, function, *address, quantity))
            }
            Request::ReadWrite {
                read_address,
                read_quantity,
                write_address,
                words: written,
            } => {
                let out = words
                    .get_mut(..usize::from(*read_quantity))
                    .ok_or(RequestError::IllegalDataValue)?;
                self.bank.write_read_into_stamped(
                    *write_address,
                    written,
                    *read_address,
                    out,
                    arrived,
                )?;
                encode_words(pdu, function, out)
            }
        }
    }
}

/// FC3/FC4/FC23 response: function, byte count, the words big-endian.
fn encode_words(pdu: &mut PduBuf, function: u8, words: &[u16]) -> Result<usize, RequestError> {
    let [f, count, data @ ..] = pdu;
    let bytes = words.len() * 2;
    *count = u8::try_from(bytes).map_err(|_| RequestError::BankFailure)?;
    *f = function;
    let data = data.get_mut(..bytes).ok_or(RequestError::BankFailure)?;
    for (slot, w) in data.chunks_exact_mut(2).zip(words) {
        slot.copy_from_slice(&w.to_be_bytes());
    }
    Ok(2 + bytes)
}

/// FC6/FC16 response: function, address, then value (FC6) or quantity (FC16).
fn encode_echo(pdu: &mut PduBuf, function: u8, address: u16, value: u16) -> usize {
    let [f, a0, a1, v0, v1, ..] = pdu;
    *f = function;
    [*a0, *a1] = address.to_be_bytes();
    [*v0, *v1] = value.to_be_bytes();
    5
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// 10 registers at 0..10.
    struct Mem(Mutex<Vec<u16>>);

    impl RegisterBank for Mem {
        fn read(&self, address: u16, quantity: u16) -> Result<Vec<u16>, RequestError> {
            let v = self.0.lock().unwrap();
            let (a, q) = (usize::from(address), usize::from(quantity));
            v.get(a..a + q)
                .map(<[u16]>::to_vec)
                .ok_or(RequestError::IllegalDataAddress)
        }
        fn write(&self, address: u16, words: &[u16]) -> Result<(), RequestError> {
            let mut v = self.0.lock().unwrap();
            let a = usize::from(address);
            let slot = v
                .get_mut(a..a + words.len())
                .ok_or(RequestError::IllegalDataAddress)?;
            slot.copy_from_slice(words);
            Ok(())
        }
    }

    /// A bank that answers one word too many.
    struct Long;

    impl RegisterBank for Long {
        fn read(&self, _: u16, quantity: u16) -> Result<Vec<u16>, RequestError> {
            Ok(vec![0; usize::from(quantity) + 1])
        }
        fn write(&self, _: u16, _: &[u16]) -> Result<(), RequestError> {
            Ok(())
        }
    }

    fn svc(may_write: bool) -> (Arc<Mem>, BankService) {
        let mem = Arc::new(Mem(Mutex::new(vec![0; 10])));
        (mem.clone(), BankService::new(mem, may_write))
    }

    fn answer(s: &BankService, r: Request) -> Result<Vec<u8>, RequestError> {
        let mut pdu = [0; MAX_PDU_LEN];
        let n = s.answer(&r, Instant::now(), &mut pdu)?;
        Ok(pdu[..n].to_vec())
    }

    #[test]
    fn reads_and_writes_reach_the_bank() {
        let (mem, s) = svc(true);
        let write = Request::WriteMultiple {
            address: 2,
            words: vec![5, 6],
        };
        assert_eq!(answer(&s, write), Ok(vec![0x10, 0, 2, 0, 2]));
        assert_eq!(mem.0.lock().unwrap()[2..4], [5, 6]);
        let single = Request::WriteSingle {
            address: 7,
            value: 0x1234,
        };
        assert_eq!(answer(&s, single), Ok(vec![0x06, 0, 7, 0x12, 0x34]));
        let read = Request::ReadInput {
            address: 1,
            quantity: 3,
        };
        assert_eq!(answer(&s, read), Ok(vec![0x04, 6, 0, 0, 0, 5, 0, 6]));
        let rw = Request::ReadWrite {
            read_address: 0,
            read_quantity: 2,
            write_address: 0,
            words: vec![9],
        };
        assert_eq!(answer(&s, rw), Ok(vec![0x17, 4, 0, 9, 0, 0]));
        let beyond = Request::ReadHolding {
            address: 9,
            quantity: 2,
        };
        assert_eq!(answer(&s, beyond), Err(RequestError::IllegalDataAddress));
    }

    #[test]
    fn a_full_read_fits_the_pdu() {
        let mem = Arc::new(Mem(Mutex::new((0..200).collect())));
        let s = BankService::new(mem, false);
        let read = Request::ReadHolding {
            address: 0,
            quantity: MAX_READ_QUANTITY,
        };
        let pdu = answer(&s, read).unwrap();
        assert_eq!(pdu.len(), 2 + 250);
        assert_eq!(pdu[1], 250);
        assert_eq!(pdu[250..], [0, 124]);
    }

    #[test]
    fn a_non_writer_gets_illegal_function_and_nothing_changes() {
        let (mem, s) = svc(false);
        for req in [
            Request::WriteSingle {
                address: 0,
                value: 1,
            },
            Request::WriteMultiple {
                address: 0,
                words: vec![1],
            },
            Request::ReadWrite {
                read_address: 0,
                read_quantity: 1,
                write_address: 0,
                words: vec![1],
            },
        ] {
            assert_eq!(answer(&s, req), Err(RequestError::IllegalFunction));
        }
        assert!(mem.0.lock().unwrap().iter().all(|&w| w == 0));
        let read = Request::ReadHolding {
            address: 0,
            quantity: 1,
        };
        assert!(answer(&s, read).is_ok());
    }

    #[test]
    fn a_bank_answering_the_wrong_length_is_a_device_failure() {
        let s = BankService::new(Arc::new(Long), true);
        let read = Request::ReadHolding {
            address: 0,
            quantity: 2,
        };
        assert_eq!(answer(&s, read), Err(RequestError::BankFailure));
        assert_eq!(RequestError::BankFailure.exception_code(), 0x04);
    }
}
