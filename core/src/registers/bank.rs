//! The synchronous request handler the Modbus server calls (rodbus style):
//! plain functions, no `.await`, answering Modbus exceptions.

/// Why a request is refused; maps 1:1 onto Modbus exception codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// Exception 01: function not supported, or the client may not write.
    #[error("illegal function")]
    IllegalFunction,
    /// Exception 02: an address outside the map, or a write to a controller register.
    #[error("illegal data address")]
    IllegalDataAddress,
    /// Exception 03: quantity outside the protocol's limits.
    #[error("illegal data value")]
    IllegalDataValue,
    /// Exception 04: the bank answered a read with the wrong number of words.
    #[error("register bank failure")]
    BankFailure,
}

impl RequestError {
    /// The Modbus exception code answering this refusal.
    #[must_use]
    pub fn exception_code(self) -> u8 {
        use super::protocol::exception;
        match self {
            Self::IllegalFunction => exception::ILLEGAL_FUNCTION,
            Self::IllegalDataAddress => exception::ILLEGAL_DATA_ADDRESS,
            Self::IllegalDataValue => exception::ILLEGAL_DATA_VALUE,
            Self::BankFailure => exception::SERVER_DEVICE_FAILURE,
        }
    }
}

/// Register storage as the server sees it. Implementations must apply a write
/// whole or not at all, and must never hold a lock across an `.await`.
pub trait RegisterBank: Send + Sync + 'static {
    /// Read `quantity` holding registers starting at `address` (FC3/FC4).
    fn read(&self, address: u16, quantity: u16) -> Result<Vec<u16>, RequestError>;
    /// Write `words` starting at `address` (FC6/FC16), atomically w.r.t. a control cycle's snapshot.
    fn write(&self, address: u16, words: &[u16]) -> Result<(), RequestError>;
    /// FC23: write then read, as one atomic operation. The default refuses a bad
    /// read range before it writes (a read of it), then writes and reads back: one
    /// operation only for a bank nothing else writes meanwhile (an in-memory test
    /// bank); a bank shared with the control cycle overrides it.
    fn write_read(
        &self,
        write_address: u16,
        words: &[u16],
        read_address: u16,
        read_quantity: u16,
    ) -> Result<Vec<u16>, RequestError> {
        self.read(read_address, read_quantity)?;
        self.write(write_address, words)?;
        self.read(read_address, read_quantity)
    }

    /// As [`write`](Self::write), the request having arrived (its frame complete)
    /// at `arrived`. A bank that stamps values (the register image: when each
    /// `<axis>.position` arrived) overrides it; the default ignores the instant.
    fn write_stamped(
        &self,
        address: u16,
        words: &[u16],
        arrived: std::time::Instant,
    ) -> Result<(), RequestError> {
        let _ = arrived;
        self.write(address, words)
    }

    /// As [`write_read_into`](Self::write_read_into), the request having arrived
    /// at `arrived` (see [`write_stamped`](Self::write_stamped)).
    fn write_read_into_stamped(
        &self,
        write_address: u16,
        words: &[u16],
        read_address: u16,
        out: &mut [u16],
        arrived: std::time::Instant,
    ) -> Result<(), RequestError> {
        let _ = arrived;
        self.write_read_into(write_address, words, read_address, out)
    }

    /// As [`read`](Self::read) into `out` (`out.len()` registers): the
    /// server's path. Override it to avoid the allocation of the default.
    fn read_into(&self, address: u16, out: &mut [u16]) -> Result<(), RequestError> {
        let quantity = u16::try_from(out.len()).map_err(|_| RequestError::IllegalDataValue)?;
        copy_exact(&self.read(address, quantity)?, out)
    }

    /// As [`write_read`](Self::write_read) into `out` (`out.len()` registers
    /// read back): the server's path. Override it to avoid the allocation.
    fn write_read_into(
        &self,
        write_address: u16,
        words: &[u16],
        read_address: u16,
        out: &mut [u16],
    ) -> Result<(), RequestError> {
        let quantity = u16::try_from(out.len()).map_err(|_| RequestError::IllegalDataValue)?;
        copy_exact(
            &self.write_read(write_address, words, read_address, quantity)?,
            out,
        )
    }
}

/// A bank that answered the wrong number of words is refused (the server
/// answers 04, [`RequestError::BankFailure`]), never encoded short or long.
fn copy_exact(words: &[u16], out: &mut [u16]) -> Result<(), RequestError> {
    if words.len() == out.len() {
        out.copy_from_slice(words);
        Ok(())
    } else {
        Err(RequestError::BankFailure)
    }
}
