//! The PLC contract in code: the numeric codes ([`codes`]), the register
//! field table ([`fields`]), the automatic layout that gives every field its
//! address ([`layout`]) and the Markdown tables docs/PLC.md carries
//! ([`docs`]). Pure: depends on nothing else in the crate, so config
//! validation, the register image, the control cycle and crane-sim all read
//! the same definitions.

pub mod codes;
pub mod docs;
pub mod fields;
pub mod layout;

pub use codes::{
    command, status, Command, CommandResult, FaultCode, FaultInfo, Mode, Stage, StatusBit,
    SwaySource,
};
pub use fields::{
    for_each_field, Access, Block, Doc, FieldId, FieldSpec, FieldType, Scope, BLOCKS,
};
pub use layout::{layout, Field};
