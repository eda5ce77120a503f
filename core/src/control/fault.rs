//! A latched fault and its value; the codes are [`crate::contract::FaultCode`].

pub use crate::contract::FaultCode;

/// A latched fault with the value that caused it (for `<axis>.fault_value`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    pub code: FaultCode,
    /// The offending measurement (m, m/s, or the command value); NaN when none.
    pub value: f64,
}
