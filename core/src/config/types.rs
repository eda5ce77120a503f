//! Typed values only: a value in the file must have the TOML type its key
//! takes. The `config` crate converts leniently (`cycle_ms = "10"` is read as
//! 10, `enabled = 0` as false, `level = 3` as "3"), which is right for
//! environment variables, all text, but in a file it hides a mistake: a
//! quoted number is text in TOML, and a user who quoted one may have quoted
//! the wrong thing. So the file's own TOML tree is checked here, beside the
//! `config` crate.
//!
//! What each key takes is asked of serde itself: [`schema`] runs the raw
//! type's `Deserialize` against a recording deserializer, which notes the
//! kind of value requested at every path. Nothing here names a key, so
//! whatever a raw type gains is covered.

use std::cell::RefCell;
use std::collections::BTreeMap;

use serde::de::{
    self, value::Error as DeError, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor,
};
use serde::Deserialize;

use super::error::Problem;

/// What a key takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    Int,
    Float,
    Bool,
    Str,
    /// A list; its elements are at the path + [`ELEMENT`].
    Seq,
    /// A table; its keys are at the path + the key, or + [`ENTRY`] for a
    /// table of any keys (`[axes]`, `[registers.addresses]`).
    Table,
    /// A list or a single element (the raw type's `one_or_many`): the
    /// element's kind is at the path + [`ELEMENT`].
    OneOrMany,
}

const ELEMENT: &str = "[]";
const ENTRY: &str = "*";

type Paths = BTreeMap<Vec<String>, Kind>;

/// The kind of value `T` takes at every path.
pub(super) fn schema<'de, T: Deserialize<'de>>() -> Paths {
    let out = RefCell::new(Paths::new());
    // The recorder gives every visitor a value it takes; an error would only
    // mean a shorter schema (fewer checks), never a wrong one.
    let _ = T::deserialize(Recorder {
        path: Vec::new(),
        out: &out,
    });
    out.into_inner()
}

/// Every value of `file` whose TOML type is not the one its key takes, as a
/// problem under its dotted key. Keys the schema does not know are left to
/// the deserialiser (unknown keys are its problem).
pub(super) fn problems(file: &toml::Table, schema: &Paths) -> Vec<Problem> {
    let mut out = Vec::new();
    for (k, v) in file {
        check(
            v,
            std::slice::from_ref(k),
            std::slice::from_ref(k),
            &[],
            schema,
            &mut out,
        );
    }
    out
}

/// `keys`: the user's path (map keys as written); `at`: the schema's path;
/// `indices`: list positions below the last key.
fn check(
    v: &toml::Value,
    keys: &[String],
    at: &[String],
    indices: &[usize],
    schema: &Paths,
    out: &mut Vec<Problem>,
) {
    let Some(&kind) = schema.get(at) else { return };
    let elem = |p: &[String]| [p, &[ELEMENT.to_string()]].concat();
    use toml::Value as V;
    let wrong = |expected: &str, out: &mut Vec<Problem>| {
        let hint = match v {
            V::String(s) if s.trim().parse::<f64>().is_ok() => {
                format!(
                    " (a number in quotes is text in TOML: write {} without the quotes)",
                    s.trim()
                )
            }
            V::String(s) if matches!(s.trim(), "true" | "false") => {
                format!(" (write {} without the quotes)", s.trim())
            }
            _ => String::new(),
        };
        out.push(Problem::new(
            dotted(keys),
            format!(
                "{}must be {expected}, got {}{hint}",
                position(indices),
                describe(v)
            ),
        ));
    };
    match (kind, v) {
        (Kind::Int | Kind::Float, V::Integer(_) | V::Float(_)) => {}
        (Kind::Int, _) => wrong("an integer", out),
        (Kind::Float, _) => wrong("a number", out),
        (Kind::Bool, V::Boolean(_)) | (Kind::Str, V::String(_)) => {}
        (Kind::Bool, _) => wrong("true or false", out),
        (Kind::Str, _) => wrong("a string (in quotes)", out),
        (Kind::Seq, V::Array(a)) => {
            for (i, x) in a.iter().enumerate() {
                let idx = [indices, &[i]].concat();
                check(x, keys, &elem(at), &idx, schema, out);
            }
        }
        (Kind::Seq, _) => wrong("a list [..]", out),
        (Kind::OneOrMany, V::Array(a)) => {
            for (i, x) in a.iter().enumerate() {
                let idx = [indices, &[i]].concat();
                check(x, keys, &elem(at), &idx, schema, out);
            }
        }
        (Kind::OneOrMany, _) => check(v, keys, &elem(at), indices, schema, out),
        (Kind::Table, V::Table(t)) => {
            for (k, x) in t {
                let mut next = [at, std::slice::from_ref(k)].concat();
                if !schema.contains_key(&next) {
                    next = [at, &[ENTRY.to_string()]].concat();
                }
                check(
                    x,
                    &[keys, std::slice::from_ref(k)].concat(),
                    &next,
                    &[],
                    schema,
                    out,
                );
            }
        }
        (Kind::Table, _) => wrong("a table", out),
    }
}

/// `a.b."c.d"`: the dotted key as the other problems print it.
fn dotted(keys: &[String]) -> String {
    keys.iter()
        .map(|k| {
            if k.contains('.') {
                format!("\"{k}\"")
            } else {
                k.clone()
            }
        })
        .collect::<Vec<_>>()
        .join(".")
}

/// Where in a list, counted from 1 as a person counts: `item 2: `, or for a
/// list of lists (the braking table) `row 1, value 2: `.
fn position(indices: &[usize]) -> String {
    match indices {
        [] => String::new(),
        [i] => format!("item {}: ", i + 1),
        [r, c] => format!("row {}, value {}: ", r + 1, c + 1),
        more => format!(
            "item {}: ",
            more.iter()
                .map(|i| (i + 1).to_string())
                .collect::<Vec<_>>()
                .join(".")
        ),
    }
}

fn describe(v: &toml::Value) -> String {
    use toml::Value as V;
    match v {
        V::String(s) => format!("the string {s:?}"),
        V::Integer(i) => format!("the integer {i}"),
        V::Float(f) => format!("the number {f:?}"),
        V::Boolean(b) => format!("{b}"),
        V::Datetime(d) => format!("the date {d}"),
        V::Array(_) => "a list".into(),
        V::Table(_) => "a table".into(),
    }
}

/// A deserializer that records what it is asked for and answers with a
/// neutral value of that kind (0, "", false, one element, one entry).
struct Recorder<'a> {
    path: Vec<String>,
    out: &'a RefCell<Paths>,
}

impl<'a> Recorder<'a> {
    fn note(&self, kind: Kind) {
        self.out.borrow_mut().insert(self.path.clone(), kind);
    }
    fn child(&self, key: &str) -> Recorder<'a> {
        Recorder {
            path: [&self.path[..], &[key.to_string()]].concat(),
            out: self.out,
        }
    }
    /// A table with `keys` (a map's one entry, a struct's fields), each value
    /// recorded under its key.
    fn table<'de, V: Visitor<'de>>(
        self,
        keys: Vec<&'static str>,
        v: V,
    ) -> Result<V::Value, DeError> {
        self.note(Kind::Table);
        v.visit_map(Entries {
            keys,
            next: 0,
            parent: self,
        })
    }
}

/// Methods that answer as another one does: `method(its other parameters) => the other`.
macro_rules! forward {
    ($($m:ident($($ignored:ty),*) => $to:ident,)*) => {$(
        fn $m<V: Visitor<'de>>(self, $(_: $ignored,)* v: V) -> Result<V::Value, DeError> {
            self.$to(v)
        }
    )*};
}

macro_rules! ints {
    ($($m:ident),*) => {$(
        fn $m<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
            self.note(Kind::Int);
            v.visit_u8(0)
        }
    )*};
}

impl<'de> Deserializer<'de> for Recorder<'_> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.note(Kind::OneOrMany);
        v.visit_seq(One(Some(self.child(ELEMENT))))
    }
    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.note(Kind::Bool);
        v.visit_bool(false)
    }
    ints!(
        deserialize_i8,
        deserialize_i16,
        deserialize_i32,
        deserialize_i64,
        deserialize_u8,
        deserialize_u16,
        deserialize_u32,
        deserialize_u64
    );
    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.note(Kind::Float);
        v.visit_f64(0.0)
    }
    fn deserialize_char<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.note(Kind::Str);
        v.visit_char('x')
    }
    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.note(Kind::Str);
        v.visit_str("")
    }
    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        v.visit_some(self)
    }
    fn deserialize_unit<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        v.visit_unit()
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        v: V,
    ) -> Result<V::Value, DeError> {
        v.visit_newtype_struct(self)
    }
    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.note(Kind::Seq);
        v.visit_seq(One(Some(self.child(ELEMENT))))
    }
    fn deserialize_map<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.table(vec![ENTRY], v)
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, DeError> {
        self.table(fields.to_vec(), v)
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, DeError> {
        Err(de::Error::custom("enums are not recorded"))
    }
    fn deserialize_identifier<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        v.visit_str("")
    }
    forward! {
        deserialize_f32() => deserialize_f64,
        deserialize_string() => deserialize_str,
        deserialize_bytes() => deserialize_str,
        deserialize_byte_buf() => deserialize_str,
        deserialize_unit_struct(&'static str) => deserialize_unit,
        deserialize_tuple(usize) => deserialize_seq,
        deserialize_tuple_struct(&'static str, usize) => deserialize_seq,
        deserialize_ignored_any() => deserialize_unit,
    }
}

/// A list of one element.
struct One<'a>(Option<Recorder<'a>>);

impl<'de> SeqAccess<'de> for One<'_> {
    type Error = DeError;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, DeError> {
        self.0.take().map(|r| seed.deserialize(r)).transpose()
    }
}

/// A table with `keys`, each value recorded under its key.
struct Entries<'a> {
    keys: Vec<&'static str>,
    next: usize,
    parent: Recorder<'a>,
}

impl<'de> MapAccess<'de> for Entries<'_> {
    type Error = DeError;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, DeError> {
        let Some(k) = self.keys.get(self.next) else {
            return Ok(None);
        };
        seed.deserialize(de::value::StrDeserializer::<DeError>::new(k))
            .map(Some)
    }
    fn next_value_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<T::Value, DeError> {
        let key = self.keys.get(self.next).copied().unwrap_or(ENTRY);
        self.next += 1;
        seed.deserialize(self.parent.child(key))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::raw::RawConfig;

    fn path(p: &[&str]) -> Vec<String> {
        p.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_schema_knows_every_kind_of_key() {
        let s = schema::<RawConfig>();
        let kind = |p: &[&str]| s.get(&path(p)).copied();
        assert_eq!(kind(&["control", "cycle_ms"]), Some(Kind::Int));
        assert_eq!(kind(&["control", "cpu"]), Some(Kind::Int), "Option<i64>");
        assert_eq!(kind(&["learning", "enabled"]), Some(Kind::Bool));
        assert_eq!(kind(&["learning", "state_dir"]), Some(Kind::Str));
        assert_eq!(kind(&["learning", "state_dir_from_env"]), None, "skipped");
        assert_eq!(kind(&["server", "unit_ids"]), Some(Kind::OneOrMany));
        assert_eq!(kind(&["server", "unit_ids", "[]"]), Some(Kind::Int));
        assert_eq!(kind(&["server", "writers", "[]"]), Some(Kind::Str));
        assert_eq!(kind(&["axes", "*", "v_max"]), Some(Kind::Float));
        assert_eq!(kind(&["axes", "*", "a_max"]), Some(Kind::Float));
        assert_eq!(
            kind(&["axes", "*", "braking_table", "[]", "[]"]),
            Some(Kind::Float)
        );
        assert_eq!(kind(&["registers", "addresses", "*"]), Some(Kind::Int));
    }

    fn lines(toml: &str) -> Vec<String> {
        let t: toml::Table = toml.parse().unwrap();
        problems(&t, &schema::<RawConfig>())
            .iter()
            .map(|p| p.to_string())
            .collect()
    }

    #[test]
    fn a_value_of_the_wrong_toml_type_is_named() {
        assert_eq!(
            lines("[control]\ncycle_ms = \"10\""),
            ["control.cycle_ms: must be an integer, got the string \"10\" (a number in quotes is text in TOML: write 10 without the quotes)"]
        );
        assert_eq!(
            lines("[learning]\nenabled = 0"),
            ["learning.enabled: must be true or false, got the integer 0"]
        );
        assert_eq!(
            lines("[log]\nlevel = 3"),
            ["log.level: must be a string (in quotes), got the integer 3"]
        );
        assert_eq!(
            lines("[axes.t]\nbraking_table = [[0.1, \"0.02\"]]\nv_max = \"1\""),
            [
                "axes.t.braking_table: row 1, value 2: must be a number, got the string \"0.02\" (a number in quotes is text in TOML: write 0.02 without the quotes)",
                "axes.t.v_max: must be a number, got the string \"1\" (a number in quotes is text in TOML: write 1 without the quotes)",
            ]
        );
        assert_eq!(
            lines("[server]\nunit_ids = [1, \"2\"]\nclients = 7"),
            [
                "server.clients: must be a string (in quotes), got the integer 7",
                "server.unit_ids: item 2: must be an integer, got the string \"2\" (a number in quotes is text in TOML: write 2 without the quotes)",
            ]
        );
        assert_eq!(
            lines("[registers.addresses]\n\"trolley.position\" = \"100\""),
            ["registers.addresses.\"trolley.position\": must be an integer, got the string \"100\" (a number in quotes is text in TOML: write 100 without the quotes)"]
        );
    }

    #[test]
    fn right_types_and_unknown_keys_raise_nothing_here() {
        assert!(lines(include_str!("default.toml")).is_empty());
        assert!(
            lines("[control]\ncycle_ms = 10.0\ncycle_mss = \"x\"\n[server]\nunit_ids = 255")
                .is_empty()
        );
    }
}
