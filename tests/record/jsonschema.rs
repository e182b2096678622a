//! A small JSON-schema checker, enough for the keywords our schemas and Foxglove's use
//! (`type`, `properties`, `required`, `additionalProperties: false`, `items`, `minItems`,
//! `maxItems`, `minimum`, `maximum`, `oneOf`, `const`), so the round-trip test can check
//! every recorded message against its channel's schema without a Python module.

use serde_json::Value;

fn type_matches(t: &str, v: &Value) -> bool {
    match t {
        "object" => v.is_object(),
        "array" => v.is_array(),
        "string" => v.is_string(),
        "boolean" => v.is_boolean(),
        "null" => v.is_null(),
        "number" => v.is_number(),
        "integer" => v.is_i64() || v.is_u64(),
        _ => false,
    }
}

/// Checks `v` against `schema`; the error names the JSON path that does not fit.
pub fn validate(schema: &Value, v: &Value, at: &str) -> Result<(), String> {
    if let Some(t) = schema.get("type") {
        let ok = match t {
            Value::String(t) => type_matches(t, v),
            Value::Array(ts) => ts
                .iter()
                .any(|t| t.as_str().is_some_and(|t| type_matches(t, v))),
            _ => false,
        };
        if !ok {
            return Err(format!("{at}: {v} is not of type {t}"));
        }
    }
    if let Some(c) = schema.get("const") {
        if c != v {
            return Err(format!("{at}: {v} is not {c}"));
        }
    }
    if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
        let n = options
            .iter()
            .filter(|o| validate(o, v, at).is_ok())
            .count();
        if n != 1 {
            return Err(format!("{at}: {v} matches {n} of the oneOf options"));
        }
    }
    if let Some(x) = v.as_f64() {
        if schema
            .get("minimum")
            .and_then(Value::as_f64)
            .is_some_and(|m| x < m)
        {
            return Err(format!("{at}: {x} below the minimum"));
        }
        if schema
            .get("maximum")
            .and_then(Value::as_f64)
            .is_some_and(|m| x > m)
        {
            return Err(format!("{at}: {x} above the maximum"));
        }
    }
    if let Some(object) = v.as_object() {
        let properties = schema.get("properties").and_then(Value::as_object);
        for r in schema
            .get("required")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            let r = r.as_str().unwrap_or_default();
            if !object.contains_key(r) {
                return Err(format!("{at}: required {r:?} missing"));
            }
        }
        for (k, value) in object {
            match properties.and_then(|p| p.get(k)) {
                Some(s) => validate(s, value, &format!("{at}.{k}"))?,
                None if schema.get("additionalProperties") == Some(&Value::Bool(false)) => {
                    return Err(format!("{at}: {k:?} is not a property of the schema"));
                }
                None => {}
            }
        }
    }
    if let Some(items) = v.as_array() {
        let n = items.len() as u64;
        if schema
            .get("minItems")
            .and_then(Value::as_u64)
            .is_some_and(|m| n < m)
        {
            return Err(format!("{at}: {n} items, fewer than allowed"));
        }
        if schema
            .get("maxItems")
            .and_then(Value::as_u64)
            .is_some_and(|m| n > m)
        {
            return Err(format!("{at}: {n} items, more than allowed"));
        }
        if let Some(s) = schema.get("items") {
            for (i, item) in items.iter().enumerate() {
                validate(s, item, &format!("{at}[{i}]"))?;
            }
        }
    }
    Ok(())
}

#[test]
fn the_checker_rejects_what_does_not_fit() {
    let schema: Value = serde_json::from_str(granlab::record::schema::FOXGLOVE_LOG).unwrap();
    let good = serde_json::json!({"timestamp": {"sec": 1, "nsec": 2}, "level": 2,
        "message": "m", "name": "n", "file": "f", "line": 1});
    assert_eq!(validate(&schema, &good, "$"), Ok(()));
    for (key, bad) in [
        ("level", serde_json::json!(9)),
        ("line", serde_json::json!(-1)),
        ("message", serde_json::json!(null)),
        (
            "timestamp",
            serde_json::json!({"sec": 1, "nsec": 1_000_000_000}),
        ),
    ] {
        let mut v = good.clone();
        v[key] = bad;
        assert!(validate(&schema, &v, "$").is_err(), "{key}");
    }
    let mut v = good.clone();
    v.as_object_mut().unwrap().remove("file");
    assert!(validate(&schema, &v, "$")
        .unwrap_err()
        .contains("\"file\" missing"));
    let strict = serde_json::json!({"type": "object", "properties": {"a": {"type": "integer"}},
        "additionalProperties": false});
    assert!(validate(&strict, &serde_json::json!({"a": 1, "b": 2}), "$").is_err());
    assert!(validate(&strict, &serde_json::json!({"a": 1.5}), "$").is_err());
}
