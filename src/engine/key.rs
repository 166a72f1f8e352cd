//! Stage keys: a SHA-256 over a versioned, canonical text encoding of typed values.
//!
//! The encoding never sees YAML: a stage's parameters are typed values (integers, floats by
//! their bit pattern, strings), written one per line in name order after the stage kind,
//! the stage's own version number and the parent's key. Formatting, comments or field order
//! in a pipeline file therefore change no key. A parameter equal to its `legacy` default is
//! left out, so adding a parameter whose default is the old behaviour keeps every
//! existing key.

use sha2::{Digest, Sha256};
use std::fmt;

/// Version of the encoding itself (the first line of every encoding).
const ENCODING: &str = "jampipe-stage-key/1";

/// A SHA-256 digest: a stage key or a payload digest.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Key(pub [u8; 32]);

impl Key {
    /// The SHA-256 of `bytes`.
    pub fn digest(bytes: &[u8]) -> Key {
        Key(Sha256::digest(bytes).into())
    }

    /// Lower-case hex, 64 characters.
    pub fn hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// The first 12 hex characters, for tables and logs.
    pub fn short(&self) -> String {
        self.hex()[..12].to_string()
    }

    /// Parses 64 hex characters.
    pub fn from_hex(s: &str) -> Option<Key> {
        if s.len() != 64 || !s.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        let mut k = [0u8; 32];
        for (i, byte) in k.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
        }
        Some(Key(k))
    }

    /// A seed for a random generator, derived from the key (its first 8 bytes): every
    /// branch of a pipeline gets its own stream, fixed by what the branch is.
    pub fn seed(&self) -> u64 {
        u64::from_le_bytes(self.0[..8].try_into().expect("8 bytes"))
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.hex())
    }
}

impl fmt::Debug for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Key({})", self.short())
    }
}

/// A typed parameter value.
#[derive(Clone, Debug, PartialEq)]
pub enum Param {
    U64(u64),
    F64(f64),
    Str(String),
}

impl Param {
    /// The canonical text: a type tag and the exact value (floats by their bits, so 0.1
    /// written as 1.0e-1 or 0.10 is the same key).
    fn canonical(&self) -> String {
        match self {
            Param::U64(v) => format!("u64:{v}"),
            Param::F64(v) => format!("f64:{:016x}", v.to_bits()),
            Param::Str(s) => format!("str:{}", serde_json::to_string(s).expect("a string serializes")),
        }
    }

    /// A human-readable value, for manifests and `jampipe show`.
    pub fn to_json(&self) -> serde_json::Value {
        match self {
            Param::U64(v) => (*v).into(),
            Param::F64(v) => (*v).into(),
            Param::Str(s) => s.clone().into(),
        }
    }
}

/// What a key is computed from.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyInput {
    pub kind: &'static str,
    pub version: u32,
    parents: Vec<Key>,
    params: Vec<(&'static str, Param)>,
}

impl KeyInput {
    /// A stage with at most one parent.
    pub fn new(kind: &'static str, version: u32, parent: Option<Key>) -> KeyInput {
        KeyInput::with_parents(kind, version, parent.into_iter().collect())
    }

    /// A stage computed from several parents, in this order (an analysis of many stages).
    pub fn with_parents(kind: &'static str, version: u32, parents: Vec<Key>) -> KeyInput {
        KeyInput {
            kind,
            version,
            parents,
            params: Vec::new(),
        }
    }

    /// The stages this one is computed from, in order.
    pub fn parents(&self) -> &[Key] {
        &self.parents
    }

    /// Adds a parameter. Panics on a repeated name (a programming error).
    pub fn param(mut self, name: &'static str, value: Param) -> KeyInput {
        assert!(
            self.params.iter().all(|(n, _)| *n != name),
            "parameter {name} given twice"
        );
        assert!(name.bytes().all(|b| b.is_ascii_lowercase() || b == b'_'));
        self.params.push((name, value));
        self
    }

    /// Adds a parameter unless it equals `legacy`, the behaviour from before the parameter
    /// existed: old keys stay valid.
    pub fn param_unless(self, name: &'static str, value: Param, legacy: Param) -> KeyInput {
        if value == legacy { self } else { self.param(name, value) }
    }

    /// The parameters in name order.
    pub fn params(&self) -> Vec<(&'static str, Param)> {
        let mut p = self.params.clone();
        p.sort_by_key(|(n, _)| *n);
        p
    }

    /// The canonical encoding that is hashed.
    pub fn encoding(&self) -> String {
        let mut out = format!("{ENCODING}\nkind {}\nversion {}\n", self.kind, self.version);
        // One line per parent; a stage with none says so (the encoding of a single parent
        // is the one every key had before stages could have several).
        if self.parents.is_empty() {
            out += "parent none\n";
        }
        for p in &self.parents {
            out += &format!("parent {}\n", p.hex());
        }
        for (name, value) in self.params() {
            out += &format!("param {name} {}\n", value.canonical());
        }
        out
    }

    pub fn key(&self) -> Key {
        Key::digest(self.encoding().as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_of_parameters_does_not_matter() {
        let a = KeyInput::new("x", 1, None)
            .param("a", Param::U64(1))
            .param("b", Param::F64(0.1));
        let b = KeyInput::new("x", 1, None)
            .param("b", Param::F64(0.1))
            .param("a", Param::U64(1));
        assert_eq!(a.key(), b.key());
    }

    #[test]
    fn a_legacy_default_is_left_out() {
        let old = KeyInput::new("x", 1, None).param("a", Param::U64(1));
        let new = old.clone().param_unless("skin", Param::F64(0.3), Param::F64(0.3));
        assert_eq!(old.key(), new.key());
        let changed = old.clone().param_unless("skin", Param::F64(0.4), Param::F64(0.3));
        assert_ne!(old.key(), changed.key());
    }

    #[test]
    fn parents_are_keyed_in_order() {
        let (a, b) = (Key::digest(b"a"), Key::digest(b"b"));
        let one = KeyInput::new("x", 1, Some(a));
        assert_eq!(one.key(), KeyInput::with_parents("x", 1, vec![a]).key());
        let ab = KeyInput::with_parents("x", 1, vec![a, b]).key();
        assert_ne!(ab, one.key());
        assert_ne!(ab, KeyInput::with_parents("x", 1, vec![b, a]).key());
    }

    #[test]
    fn hex_round_trip() {
        let k = Key::digest(b"abc");
        assert_eq!(
            k.hex(),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(Key::from_hex(&k.hex()), Some(k));
        assert_eq!(Key::from_hex("zz"), None);
    }
}
