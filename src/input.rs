//! Where an input file's error is (a scene, an instrument definition, a campaign): the
//! file, line, column, key path and value as written; and a quantity as written
//! ([`Quantity`]: a number in SI or a string with a unit).
//!
//! A [`Source`] keeps a scene file's text with a [`SpanIndex`] of the parsed document: the
//! byte spans of every key and value, by key path (`wall[2].motion.frequency`, array
//! indices from 0). Errors found after parsing name a key path, and the index finds its
//! line, column and value; serde's errors carry a byte span, and the index finds the
//! innermost key or value that holds it, hence the key path. Serde's messages are reworded
//! in the scene file's terms: "unknown key; allowed keys: ...", "unknown value; allowed
//! values: ...", "missing; this key is required", "expected a number, found ...".

use std::fmt;
use std::ops::Range;

use serde::de::{self, Deserializer, Visitor};
use serde::Deserialize;

use crate::math::Real;
use crate::units::{self, Dimension, UnitError};

/// A scene file that could not be used: where, which key, which value, and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct InputError {
    /// The file as the user named it.
    pub file: String,
    /// Line and column (from 1), where known.
    pub location: Option<(usize, usize)>,
    /// Key path, e.g. `wall[2].motion.frequency`; empty for syntax errors.
    pub path: String,
    /// The value as written, where there is a short one.
    pub value: Option<String>,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some((line, column)) = self.location {
            write!(f, ":{line}:{column}")?;
        }
        write!(f, ": ")?;
        if !self.path.is_empty() {
            write!(f, "{}", self.path)?;
            if let Some(v) = &self.value {
                write!(f, " = {v}")?;
            }
            write!(f, ": ")?;
        }
        write!(f, "{}", self.message)
    }
}

/// The spans of every key and value of a document, by key path.
#[derive(Clone, Debug, Default)]
pub struct SpanIndex {
    entries: Vec<SpanEntry>,
}

#[derive(Clone, Debug)]
struct SpanEntry {
    path: String,
    key: Option<Range<usize>>,
    value: Range<usize>,
    /// Tables (whose "value" span is their header) have no value to show.
    table: bool,
}

impl SpanIndex {
    /// Indexes a parsed document.
    pub fn build(root: &toml::de::DeTable<'_>) -> SpanIndex {
        let mut index = SpanIndex::default();
        index.table(root, "");
        index
    }

    fn table(&mut self, t: &toml::de::DeTable<'_>, prefix: &str) {
        for (k, v) in t.iter() {
            let path = if prefix.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{prefix}.{}", k.get_ref())
            };
            let table = matches!(v.get_ref(), toml::de::DeValue::Table(_));
            self.entries.push(SpanEntry {
                path: path.clone(),
                key: Some(k.span()),
                value: v.span(),
                table,
            });
            self.value(v.get_ref(), &path);
        }
    }

    fn value(&mut self, v: &toml::de::DeValue<'_>, path: &str) {
        match v {
            toml::de::DeValue::Table(t) => self.table(t, path),
            toml::de::DeValue::Array(a) => {
                for (i, item) in a.iter().enumerate() {
                    let p = format!("{path}[{i}]");
                    let table = matches!(item.get_ref(), toml::de::DeValue::Table(_));
                    self.entries.push(SpanEntry {
                        path: p.clone(),
                        key: None,
                        value: item.span(),
                        table,
                    });
                    self.value(item.get_ref(), &p);
                }
            }
            _ => {}
        }
    }

    /// The key path of the innermost key or value whose span holds `span`.
    fn path_at(&self, span: &Range<usize>) -> Option<&str> {
        let holds = |r: &Range<usize>| r.start <= span.start && span.end <= r.end.max(r.start + 1);
        let mut best: Option<(&SpanEntry, usize)> = None;
        for e in &self.entries {
            for r in e.key.iter().chain(std::iter::once(&e.value)) {
                if holds(r) {
                    let len = r.end - r.start;
                    let better = match best {
                        None => true,
                        Some((b, blen)) => {
                            len < blen || (len == blen && e.path.len() > b.path.len())
                        }
                    };
                    if better {
                        best = Some((e, len));
                    }
                }
            }
        }
        best.map(|(e, _)| e.path.as_str())
    }

    /// The value span of a key path (none for a table).
    fn value_span(&self, path: &str) -> Option<Range<usize>> {
        self.entries
            .iter()
            .find(|e| e.path == path && !e.table)
            .map(|e| e.value.clone())
    }

    /// Whether `span` is the header of a table.
    fn is_table(&self, span: &Range<usize>) -> bool {
        self.entries.iter().any(|e| e.table && e.value == *span)
    }

    /// The key span of a key path (the header of an array-of-tables entry).
    fn key_span(&self, path: &str) -> Option<Range<usize>> {
        self.entries
            .iter()
            .find(|e| e.path == path)
            .map(|e| e.key.clone().unwrap_or(e.value.clone()))
    }
}

/// The text of a scene file, with what is needed to point errors into it.
#[derive(Clone, Debug)]
pub struct Source {
    /// The file as the user named it (for messages).
    pub name: String,
    /// The text.
    pub text: String,
    index: SpanIndex,
}

impl Source {
    /// The source of a parsed document.
    pub fn new(name: &str, text: &str, doc: &toml::de::DeTable<'_>) -> Source {
        Source {
            name: name.to_string(),
            text: text.to_string(),
            index: SpanIndex::build(doc),
        }
    }

    /// An error at `path` (e.g. `wall[2].motion.frequency`): located at the key, with the
    /// value as written; a path that is not in the file (a missing key) is located at the
    /// nearest enclosing table that is.
    pub fn error(&self, path: &str, message: impl Into<String>) -> InputError {
        let mut probe = path.to_string();
        let mut found = None;
        loop {
            if let Some(span) = self.index.key_span(&probe) {
                found = Some((span, probe == path));
                break;
            }
            match parent(&probe) {
                Some(p) => probe = p.to_string(),
                None => break,
            }
        }
        // Point at the value where there is one (as the parser's own errors do), else at the
        // key or table header.
        let value_span = match found {
            Some((_, true)) => self.index.value_span(path),
            _ => None,
        };
        let at = value_span.clone().or(found.map(|(span, _)| span));
        let location = at.map(|span| line_column(&self.text, span.start));
        let value = value_span.and_then(|s| short_value(&self.text, &s));
        InputError {
            file: self.name.clone(),
            location,
            path: path.to_string(),
            value,
            message: message.into(),
        }
    }

    /// Whether the file sets `path`.
    pub fn has(&self, path: &str) -> bool {
        self.index.entries.iter().any(|e| e.path == path)
    }
}

/// Turns a serde error (with its span) into a located error with a key path and a message
/// in the scene file's words ("key", "value", "allowed").
pub fn data_error(source: &Source, e: &toml::de::Error) -> InputError {
    let raw = e.message().trim();
    let span = e.span();
    let at = span
        .as_ref()
        .and_then(|s| source.index.path_at(s))
        .unwrap_or("")
        .to_string();
    let location = span.as_ref().map(|s| line_column(&source.text, s.start));
    let value = span
        .as_ref()
        .filter(|s| !source.index.is_table(s))
        .and_then(|s| short_value(&source.text, s));
    let mk = |path: String, value: Option<String>, message: String| InputError {
        file: source.name.clone(),
        location,
        path,
        value,
        message,
    };
    if let Some(rest) = raw.strip_prefix("unknown field ") {
        let (key, expected) = split_expected(rest);
        let allowed = if expected.is_empty() {
            "this table takes no keys".to_string()
        } else {
            format!("allowed keys: {}", expected.join(", "))
        };
        // The span is the key itself, so `at` already ends with it.
        let path = if at == key || at.ends_with(&format!(".{key}")) {
            at
        } else {
            join(&at, &key)
        };
        return mk(path, None, format!("unknown key; {allowed}"));
    }
    if let Some(rest) = raw.strip_prefix("unknown variant ") {
        let (_, expected) = split_expected(rest);
        return mk(
            at,
            value,
            format!("unknown value; allowed values: {}", expected.join(", ")),
        );
    }
    if let Some(rest) = raw.strip_prefix("missing field ") {
        let key = rest.trim_matches('`');
        return mk(
            join(&at, key),
            None,
            "missing; this key is required".to_string(),
        );
    }
    if let Some(rest) = raw.strip_prefix("invalid type: ") {
        if let Some((found, expected)) = rest.split_once(", expected ") {
            return mk(
                at,
                value,
                format!("expected {}, found {found}", plain_type(expected)),
            );
        }
    }
    if let Some(rest) = raw.strip_prefix("invalid value: ") {
        if let Some((found, expected)) = rest.split_once(", expected ") {
            return mk(
                at,
                value,
                format!("expected {}, found {found}", plain_type(expected)),
            );
        }
    }
    if let Some(rest) = raw.strip_prefix("invalid length ") {
        if let Some((n, expected)) = rest.split_once(", expected ") {
            return mk(
                at,
                value,
                format!("expected {expected}, found {n} elements"),
            );
        }
    }
    if let Some(rest) = raw.strip_prefix("duplicate key") {
        return mk(at, None, format!("duplicate key{rest}"));
    }
    mk(at, value, raw.to_string())
}

/// Serde's type names in words.
fn plain_type(expected: &str) -> String {
    match expected {
        "f64" | "f32" => "a number".to_string(),
        "usize" | "u64" | "u32" | "u16" | "u8" => "a non-negative integer".to_string(),
        "i64" | "i32" => "an integer".to_string(),
        "a boolean" | "bool" => "true or false".to_string(),
        "a string" => "a string".to_string(),
        other => other.to_string(),
    }
}

/// `` `key`, expected one of `a`, `b` `` -> ("key", ["a", "b"]); also "`key`, expected `a`"
/// and "`key`, there are no fields".
fn split_expected(rest: &str) -> (String, Vec<String>) {
    let mut quoted = rest.split('`').skip(1).step_by(2).map(|s| s.to_string());
    let key = quoted.next().unwrap_or_default();
    (key, quoted.collect())
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// The enclosing path: `a.b[2].c` -> `a.b[2]` -> `a.b` -> `a` -> none.
fn parent(path: &str) -> Option<&str> {
    if path.ends_with(']') {
        return path.rfind('[').map(|i| &path[..i]);
    }
    path.rfind('.').map(|i| &path[..i])
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, text[start..offset].chars().count() + 1)
}

/// The source text of a value, if it is short and on one line.
fn short_value(text: &str, span: &Range<usize>) -> Option<String> {
    let v = text.get(span.clone())?.trim();
    let ok = !v.is_empty() && v.len() <= 60 && !v.contains('\n') && !v.starts_with('{');
    ok.then(|| v.to_string())
}

/// Parses a TOML input file into `T`: a syntax error or a data error (unknown key, wrong
/// type, missing key) located and worded as [`data_error`] does. Used for scene files and
/// instrument definitions alike.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    name: &str,
    text: &str,
) -> Result<(T, Source), InputError> {
    let doc = match toml::de::DeTable::parse(text) {
        Ok(doc) => doc,
        Err(e) => {
            let location = e.span().map(|s| line_column(text, s.start));
            let message = e.message().trim().replace('\n', "; ");
            return Err(InputError {
                file: name.to_string(),
                location,
                path: String::new(),
                value: None,
                message: format!("TOML syntax error: {message}"),
            });
        }
    };
    let source = Source::new(name, text, doc.get_ref());
    match toml::from_str::<T>(text) {
        Ok(file) => Ok((file, source)),
        Err(e) => Err(data_error(&source, &e)),
    }
}

/// A quantity as written: a bare number (SI) or a string `"<number> <unit>"`.
#[derive(Clone, Debug, PartialEq)]
pub enum Quantity {
    /// A bare number, in SI.
    Number(Real),
    /// A string with a unit, e.g. `"1.3 mm"`.
    Text(String),
}

impl Quantity {
    /// The value in SI, read as a quantity of `dimension`.
    pub fn to_si(&self, dimension: Dimension) -> Result<Real, UnitError> {
        match self {
            Quantity::Number(x) if x.is_finite() => Ok(*x),
            Quantity::Number(x) => Err(UnitError::NonFinite {
                text: x.to_string(),
            }),
            Quantity::Text(t) => units::parse(t, dimension),
        }
    }
}

impl<'de> Deserialize<'de> for Quantity {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Quantity;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number (SI) or a string with a unit such as \"1.3 mm\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Quantity, E> {
                Ok(Quantity::Number(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Quantity, E> {
                Ok(Quantity::Number(v as Real))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Quantity, E> {
                Ok(Quantity::Number(v as Real))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Quantity, E> {
                Ok(Quantity::Text(v.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source(text: &str) -> Source {
        let doc = toml::de::DeTable::parse(text).unwrap();
        Source::new("t.toml", text, doc.get_ref())
    }

    #[test]
    fn errors_locate_paths_and_show_values() {
        let s = source(
            "[simulation]\nduration = \"2 sx\"\n[[wall]]\nname = \"a\"\n[[wall]]\nname = \"b\"\n",
        );
        let e = s.error("simulation.duration", "bad");
        assert_eq!(
            e.to_string(),
            "t.toml:2:12: simulation.duration = \"2 sx\": bad"
        );
        // A key that is not there is located at its table, with no value.
        assert_eq!(
            s.error("simulation.dt", "missing").to_string(),
            "t.toml:1:2: simulation.dt: missing"
        );
        assert_eq!(
            s.error("wall[1].kind", "missing").to_string(),
            "t.toml:5:1: wall[1].kind: missing"
        );
        assert_eq!(
            s.error("wall[1].name", "x").to_string(),
            "t.toml:6:8: wall[1].name = \"b\": x"
        );
        // The innermost key or value holding a span gives the path.
        let at = s.text.find("\"b\"").unwrap();
        assert_eq!(s.index.path_at(&(at..at + 3)), Some("wall[1].name"));
        let header = s.text.rfind("[[wall]]").unwrap();
        assert_eq!(s.index.path_at(&(header..header + 8)), Some("wall[1]"));
    }

    #[test]
    fn paths_have_parents() {
        assert_eq!(parent("a.b[2].c"), Some("a.b[2]"));
        assert_eq!(parent("a.b[2]"), Some("a.b"));
        assert_eq!(parent("a"), None);
        assert_eq!(line_column("ab\ncd\u{e9}f", 7), (2, 4));
    }

    #[test]
    fn serde_messages_are_split_into_key_and_allowed_values() {
        assert_eq!(
            split_expected("`dtt`, expected one of `duration`, `dt`"),
            (
                "dtt".to_string(),
                vec!["duration".to_string(), "dt".to_string()]
            )
        );
        assert_eq!(
            split_expected("`x`, there are no fields"),
            ("x".to_string(), vec![])
        );
    }
}
