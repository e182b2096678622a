//! Procedure parameters: what a script declares in its `params()` function, and the
//! `--set key=value` overrides checked against it.
//!
//! A procedure declares its parameters by returning a map from `fn params()`. Each entry is
//! either a plain default (its type is the parameter's type) or a map with the default
//! (`value`; `default` is a reserved word in Rhai) and its limits:
//!
//! ```text
//! fn params() {
//!     #{
//!         seed: 1,
//!         eps0: #{ value: 0.03, min: 0.0, max: 0.3, doc: "pre-strain (fraction)" },
//!         shape: #{ value: "Z", choices: ["Z", "U", "Z90", "ROD", "SPHERE"] },
//!     }
//! }
//! ```
//!
//! Types: integer, number (a float; an integer given for it is taken as a number), text,
//! `true`/`false`. `min`/`max` bound numbers and integers, `choices` lists the allowed
//! texts (matched without regard to case, stored as spelled in `choices`).

use std::collections::BTreeMap;
use std::fmt;

use rhai::{Dynamic, Map};

/// A parameter's value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// An integer.
    Int(i64),
    /// A number.
    Number(f64),
    /// A text.
    Text(String),
    /// A flag.
    Bool(bool),
}

impl Value {
    fn kind(&self) -> &'static str {
        match self {
            Value::Int(_) => "an integer",
            Value::Number(_) => "a number",
            Value::Text(_) => "a text",
            Value::Bool(_) => "true or false",
        }
    }

    /// The value as Rhai sees it.
    pub fn to_dynamic(&self) -> Dynamic {
        match self {
            Value::Int(v) => Dynamic::from_int(*v),
            Value::Number(v) => Dynamic::from_float(*v),
            Value::Text(v) => Dynamic::from(v.clone()),
            Value::Bool(v) => Dynamic::from_bool(*v),
        }
    }

    fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(v) => Some(*v as f64),
            Value::Number(v) => Some(*v),
            _ => None,
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Int(v) => write!(f, "{v}"),
            Value::Number(v) => write!(f, "{v}"),
            Value::Text(v) => write!(f, "{v}"),
            Value::Bool(v) => write!(f, "{v}"),
        }
    }
}

/// One declared parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSpec {
    /// Name (the key of `params()`).
    pub name: String,
    /// Default value; its type is the parameter's.
    pub default: Value,
    /// What it is.
    pub doc: String,
    /// Smallest allowed value (numbers, integers).
    pub min: Option<f64>,
    /// Largest allowed value (numbers, integers).
    pub max: Option<f64>,
    /// Allowed texts (empty: any).
    pub choices: Vec<String>,
}

impl ParamSpec {
    /// The allowed values, in words: `0 to 0.3`, `one of Z, U`, `a text`.
    pub fn allowed(&self) -> String {
        if !self.choices.is_empty() {
            return format!("one of {}", self.choices.join(", "));
        }
        match (self.min, self.max) {
            (Some(lo), Some(hi)) => format!("{} from {lo} to {hi}", self.default.kind()),
            (Some(lo), None) => format!("{} >= {lo}", self.default.kind()),
            (None, Some(hi)) => format!("{} <= {hi}", self.default.kind()),
            (None, None) => self.default.kind().to_string(),
        }
    }

    /// Checks a value of the right type against the limits.
    fn check(&self, value: Value) -> Result<Value, String> {
        if let Value::Text(text) = &value {
            if !self.choices.is_empty() {
                return self
                    .choices
                    .iter()
                    .find(|c| c.eq_ignore_ascii_case(text))
                    .map(|c| Value::Text(c.clone()))
                    .ok_or_else(|| format!("`{text}` is not {}", self.allowed()));
            }
        }
        if let Some(x) = value.as_f64() {
            let out = self.min.is_some_and(|lo| x < lo) || self.max.is_some_and(|hi| x > hi);
            if out || !x.is_finite() {
                return Err(format!("{x} is out of range: {}", self.allowed()));
            }
        }
        Ok(value)
    }

    /// Parses `text` as this parameter's type and checks it.
    fn parse(&self, text: &str) -> Result<Value, String> {
        let t = text.trim();
        let value = match &self.default {
            Value::Int(_) => t
                .parse::<i64>()
                .map(Value::Int)
                .map_err(|_| format!("`{t}` is not an integer"))?,
            Value::Number(_) => t
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .map(Value::Number)
                .ok_or_else(|| format!("`{t}` is not a number"))?,
            Value::Bool(_) => match t.to_ascii_lowercase().as_str() {
                "true" | "on" | "yes" | "1" => Value::Bool(true),
                "false" | "off" | "no" | "0" => Value::Bool(false),
                _ => return Err(format!("`{t}` is not true or false")),
            },
            Value::Text(_) => Value::Text(t.to_string()),
        };
        self.check(value)
    }
}

/// The value of a declaration entry, as a [`Value`].
fn value_of(d: &Dynamic) -> Option<Value> {
    if let Some(v) = d.clone().try_cast::<i64>() {
        Some(Value::Int(v))
    } else if let Some(v) = d.clone().try_cast::<f64>() {
        Some(Value::Number(v))
    } else if let Some(v) = d.clone().try_cast::<bool>() {
        Some(Value::Bool(v))
    } else if d.is_string() {
        Some(Value::Text(d.to_string()))
    } else {
        None
    }
}

/// Reads the map `params()` returned. Errors say which entry is wrong and why.
pub fn declared(map: &Map) -> Result<Vec<ParamSpec>, String> {
    let mut out = Vec::new();
    for (name, entry) in map {
        let name = name.to_string();
        let spec = if let Some(fields) = entry.clone().try_cast::<Map>() {
            let mut spec = ParamSpec {
                name: name.clone(),
                default: Value::Int(0),
                doc: String::new(),
                min: None,
                max: None,
                choices: Vec::new(),
            };
            let mut default = None;
            for (key, v) in &fields {
                let number = || {
                    value_of(v)
                        .and_then(|x| x.as_f64())
                        .ok_or_else(|| format!("parameter `{name}`: `{key}` must be a number"))
                };
                match key.as_str() {
                    "value" => default = value_of(v),
                    "doc" => spec.doc = v.to_string(),
                    "min" => spec.min = Some(number()?),
                    "max" => spec.max = Some(number()?),
                    "choices" => {
                        let list = v.clone().try_cast::<rhai::Array>().ok_or_else(|| {
                            format!("parameter `{name}`: `choices` must be an array of texts")
                        })?;
                        spec.choices = list.iter().map(|c| c.to_string()).collect();
                    }
                    other => {
                        return Err(format!(
                            "parameter `{name}`: unknown field `{other}` (fields: value, doc, min, max, choices)"
                        ))
                    }
                }
            }
            spec.default = default.ok_or_else(|| {
                format!("parameter `{name}`: needs a `value` (its default) that is an integer, number, text or bool")
            })?;
            spec
        } else {
            ParamSpec {
                name: name.clone(),
                default: value_of(entry).ok_or_else(|| {
                    format!(
                        "parameter `{name}`: a default must be an integer, number, text or bool, not {}",
                        entry.type_name()
                    )
                })?,
                doc: String::new(),
                min: None,
                max: None,
                choices: Vec::new(),
            }
        };
        let default = spec.default.clone();
        spec.check(default)
            .map_err(|e| format!("parameter `{name}`: its default {e}"))?;
        out.push(spec);
    }
    Ok(out)
}

/// Resolves `--set key=value` overrides against the declaration: every parameter's value,
/// by name. Errors name the override and say what is allowed.
pub fn resolve(
    specs: &[ParamSpec],
    procedure: &str,
    sets: &[String],
) -> Result<BTreeMap<String, Value>, String> {
    let mut values: BTreeMap<String, Value> = specs
        .iter()
        .map(|s| (s.name.clone(), s.default.clone()))
        .collect();
    let mut given: Vec<String> = Vec::new();
    for set in sets {
        let Some((key, text)) = set.split_once('=') else {
            return Err(format!("--set {set}: expected key=value"));
        };
        let key = key.trim();
        let Some(spec) = specs.iter().find(|s| s.name == key) else {
            let names: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
            return Err(format!(
                "--set {set}: {procedure} has no parameter `{key}`; its parameters are: {}",
                names.join(", ")
            ));
        };
        if given.iter().any(|g| g == key) {
            return Err(format!("--set {set}: `{key}` is set twice"));
        }
        given.push(key.to_string());
        let value = spec.parse(text).map_err(|e| {
            format!(
                "--set {set}: {e} (`{key}` is {}; default {})",
                spec.allowed(),
                spec.default
            )
        })?;
        values.insert(key.to_string(), value);
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn specs() -> Vec<ParamSpec> {
        let engine = rhai::Engine::new();
        let map: Map = engine
            .eval(
                r#"#{ seed: 1, eps0: #{ value: 0.03, min: 0.0, max: 0.3 },
                      shape: #{ value: "Z", choices: ["Z", "U"] }, fast: false }"#,
            )
            .unwrap();
        declared(&map).unwrap()
    }

    #[test]
    fn defaults_and_overrides_resolve_by_type() {
        let s = specs();
        let v = resolve(&s, "p", &[]).unwrap();
        assert_eq!(v["seed"], Value::Int(1));
        assert_eq!(v["eps0"], Value::Number(0.03));
        let v = resolve(
            &s,
            "p",
            &["eps0=0.1".into(), "shape=u".into(), "fast=on".into()],
        )
        .unwrap();
        assert_eq!(v["eps0"], Value::Number(0.1));
        assert_eq!(v["shape"], Value::Text("U".into()));
        assert_eq!(v["fast"], Value::Bool(true));
    }

    #[test]
    fn bad_overrides_say_what_is_allowed() {
        let s = specs();
        let e = resolve(&s, "compression", &["eps=0.1".into()]).unwrap_err();
        assert!(
            e.contains("no parameter `eps`") && e.contains("eps0"),
            "{e}"
        );
        let e = resolve(&s, "p", &["eps0=0.5".into()]).unwrap_err();
        assert!(
            e.contains("out of range") && e.contains("from 0 to 0.3"),
            "{e}"
        );
        let e = resolve(&s, "p", &["seed=x".into()]).unwrap_err();
        assert!(e.contains("`x` is not an integer"), "{e}");
        let e = resolve(&s, "p", &["shape=W".into()]).unwrap_err();
        assert!(e.contains("one of Z, U"), "{e}");
        let e = resolve(&s, "p", &["seed".into()]).unwrap_err();
        assert!(e.contains("key=value"), "{e}");
        let e = resolve(&s, "p", &["seed=1".into(), "seed=2".into()]).unwrap_err();
        assert!(e.contains("twice"), "{e}");
    }

    #[test]
    fn bad_declarations_are_refused() {
        let engine = rhai::Engine::new();
        for (text, want) in [
            ("#{ a: [1] }", "a default must be"),
            ("#{ a: #{ min: 1 } }", "needs a `value`"),
            ("#{ a: #{ value: 5, max: 1 } }", "its default"),
            ("#{ a: #{ value: 5, unit: 1 } }", "unknown field `unit`"),
        ] {
            let map: Map = engine.eval(text).unwrap();
            let e = declared(&map).unwrap_err();
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
