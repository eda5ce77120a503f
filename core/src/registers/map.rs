//! The register map: every field's name, address, type and access, derived
//! from the config. The fields are [`crate::contract::BLOCKS`]; [`layout`]
//! (in the contract, so config validation can call it without this module)
//! is the single place the addresses are computed, so a validated config
//! always has a map.

use std::fmt::Write as _;
use std::ops::Range;

use crate::config::{Config, WordOrder};

pub use crate::contract::{layout, Access, Field, FieldType};

/// A field not at its default address: `check-config` lists these.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MovedField {
    pub name: String,
    /// Its address in the automatic layout from `registers.base_address`.
    pub default_address: u16,
    /// Where `[registers.addresses]` put it.
    pub address: u16,
}

/// The register map the daemon serves.
#[derive(Debug, Clone, PartialEq)]
pub struct RegisterMap {
    /// Sorted by address.
    fields: Vec<Field>,
    word_order: WordOrder,
    axes: Vec<String>,
    span: Range<u32>,
    base_address: u16,
}

impl RegisterMap {
    /// The map of a validated config.
    ///
    /// # Panics
    /// Only if `config` was not produced by validation (validation runs the
    /// same [`layout`] and refuses what it cannot place).
    pub fn from_config(config: &Config) -> RegisterMap {
        #[allow(clippy::expect_used)]
        Self::try_from_config(config).expect("validated config has a valid register layout")
    }

    /// As [`RegisterMap::from_config`], for configs not known to be validated.
    pub fn try_from_config(config: &Config) -> Result<RegisterMap, Vec<(String, String)>> {
        let axes: Vec<String> = config.axes.iter().map(|a| a.name.clone()).collect();
        let fields = layout(
            &axes,
            config.registers.base_address,
            &config.registers.addresses,
        )?;
        let start = fields.iter().map(|f| f.range().start).min().unwrap_or(0);
        let end = fields.iter().map(|f| f.range().end).max().unwrap_or(0);
        Ok(RegisterMap {
            fields,
            word_order: config.registers.word_order,
            axes,
            span: start..end,
            base_address: config.registers.base_address,
        })
    }

    /// All fields, sorted by address.
    pub fn fields(&self) -> &[Field] {
        &self.fields
    }
    pub fn field(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }
    /// From the lowest address used to one past the highest (may contain
    /// gaps between explicitly placed fields, which are not part of the map).
    pub fn span(&self) -> Range<u32> {
        self.span.clone()
    }
    pub fn word_order(&self) -> WordOrder {
        self.word_order
    }
    /// Axis names in map order (= config order, by name).
    pub fn axes(&self) -> &[String] {
        &self.axes
    }

    /// The fields whose address differs from their default address (the
    /// automatic layout of the same axes from `registers.base_address`), in
    /// address order: exactly the fields `[registers.addresses]` moved.
    pub fn moved_fields(&self) -> Vec<MovedField> {
        crate::contract::layout::moved_fields(&self.axes, self.base_address, &self.fields)
            .into_iter()
            .map(|(name, default_address, address)| MovedField {
                name,
                default_address,
                address,
            })
            .collect()
    }

    /// Word addresses of `names`' fields, in order (missing names skipped).
    pub(crate) fn word_addresses<'a>(&self, names: impl Iterator<Item = String> + 'a) -> Vec<u16> {
        let mut out = Vec::new();
        for n in names {
            if let Some(f) = self.field(&n) {
                // Validated layouts never exceed 65535, so range() fits u16.
                out.extend(f.range().filter_map(|a| u16::try_from(a).ok()));
            }
        }
        out
    }

    /// `name,address,type,access,unit,description`, one row per field.
    pub fn to_csv(&self) -> String {
        let mut s = COLUMNS.join(",") + "\n";
        for f in &self.fields {
            let mut row = cells(f);
            let [.., description] = &mut row;
            *description = description.replace(',', ";");
            let _ = writeln!(s, "{}", row.join(","));
        }
        s
    }

    /// The same columns as a Markdown table.
    pub fn to_markdown(&self) -> String {
        let mut s = format!(
            "| {} |\n|{}\n",
            COLUMNS.join(" | "),
            "---|".repeat(COLUMNS.len())
        );
        for f in &self.fields {
            let mut row = cells(f);
            let [name, _, _, _, unit, description] = &mut row;
            *name = format!("`{name}`");
            if unit.is_empty() {
                *unit = "—".into();
            }
            *description = description.replace('|', "/");
            let _ = writeln!(s, "| {} |", row.join(" | "));
        }
        s
    }
}

/// The columns of the map's exports ([`RegisterMap::to_csv`],
/// [`RegisterMap::to_markdown`]), in order.
const COLUMNS: [&str; 6] = ["name", "address", "type", "access", "unit", "description"];

/// A field's [`COLUMNS`], as plain text.
fn cells(f: &Field) -> [String; 6] {
    [
        f.name.clone(),
        f.address.to_string(),
        f.ty.as_str().to_owned(),
        f.access.as_str().to_owned(),
        f.unit.to_owned(),
        f.description.clone(),
    ]
}
