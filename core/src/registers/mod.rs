//! The register map (layout derived from the config), the word codecs and the
//! shared register image the server and the control cycle exchange data through.
//!
//! - [`map`]: the [`RegisterMap`] of a config: the fields of
//!   [`crate::contract::BLOCKS`] placed by [`crate::contract::layout`] (the
//!   one place addresses are computed; config validation uses it too).
//! - [`codec`]: values ↔ registers per [`WordOrder`](crate::config::WordOrder).
//! - [`views`]: typed per-cycle views ([`PlcInputs`], [`ControllerOutputs`]).
//! - [`image`]: [`SharedImage`], the [`RegisterBank`] the server calls.
//! - [`protocol`]: the Modbus protocol limits (quantities, PDU/ADU sizes).

pub mod bank;
pub mod codec;
pub mod image;
pub mod map;
pub mod protocol;
pub mod views;

pub use bank::{RegisterBank, RequestError};
pub use codec::Value;
pub use image::SharedImage;
pub use map::{Access, Field, FieldType, MovedField, RegisterMap};
pub use views::{AxisInputs, AxisOutputs, ControllerOutputs, PlcInputs};

#[cfg(test)]
mod tests;
