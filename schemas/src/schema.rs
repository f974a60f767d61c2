//! Builders of the JSON Schemas the channels are advertised and recorded
//! with. They only build what the Foxglove / Lichtblick parser reads
//! ([`crate::rules`]): one type per field, arrays of numbers, strings,
//! booleans or objects, never arrays of arrays, never `null`.

use serde_json::{json, Map, Value};

/// A float field (`float64` for the viewers).
pub fn number(description: &str) -> Value {
    json!({"type": "number", "description": description})
}

/// A signed integer field.
pub fn integer(description: &str) -> Value {
    json!({"type": "integer", "description": description})
}

/// An unsigned integer field (`minimum: 0`, `uint32` for the viewers).
pub fn unsigned(description: &str) -> Value {
    json!({"type": "integer", "minimum": 0, "description": description})
}

pub fn string(description: &str) -> Value {
    json!({"type": "string", "description": description})
}

pub fn boolean(description: &str) -> Value {
    json!({"type": "boolean", "description": description})
}

/// Bytes, base64 in the JSON text (`uint8[]` for the viewers).
pub fn bytes(description: &str) -> Value {
    json!({"type": "string", "contentEncoding": "base64", "description": description})
}

/// An array of `items` (numbers, strings, booleans or objects).
pub fn array(items: Value, description: &str) -> Value {
    json!({"type": "array", "items": items, "description": description})
}

/// An array of floats.
pub fn numbers(description: &str) -> Value {
    array(json!({"type": "number"}), description)
}

/// An enum as Foxglove's schemas spell it: `oneOf` numeric constants.
pub fn enumeration(description: &str, values: &[(&str, u32)]) -> Value {
    let one_of: Vec<Value> = values
        .iter()
        .map(|(title, v)| json!({"title": title, "const": v}))
        .collect();
    json!({"description": description, "oneOf": one_of})
}

/// A nested object; `optional` lists the properties that may be absent (a
/// missing value: the field is left out rather than `null`).
pub fn object(description: &str, properties: &[(&str, Value)], optional: &[&str]) -> Value {
    let mut props = Map::new();
    for (k, v) in properties {
        props.insert((*k).to_string(), v.clone());
    }
    let required: Vec<&str> = properties
        .iter()
        .map(|(k, _)| *k)
        .filter(|k| !optional.contains(k))
        .collect();
    json!({
        "type": "object",
        "description": description,
        "properties": props,
        "required": required,
    })
}

/// A top-level schema: an object with a `title` (the schema name).
pub fn root(
    title: &str,
    description: &str,
    properties: &[(&str, Value)],
    optional: &[&str],
) -> Value {
    let mut v = object(description, properties, optional);
    let o = v.as_object_mut().expect("object() builds an object");
    o.insert(
        "$schema".into(),
        json!("https://json-schema.org/draft/2020-12/schema"),
    );
    o.insert("title".into(), json!(title));
    v
}

/// `tick` and `stamp_ns`, which every servod message starts with.
pub fn stamped(mut properties: Vec<(&'static str, Value)>) -> Vec<(&'static str, Value)> {
    properties.insert(0, ("tick", unsigned("loop tick")));
    properties.insert(
        1,
        (
            "stamp_ns",
            unsigned("loop time of the tick, CLOCK_MONOTONIC ns"),
        ),
    );
    properties
}

/// `Some(v)` when finite: a missing value is an absent field, never `null`.
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}
