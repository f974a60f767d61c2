//! The rules of the JSON-Schema parser of the open-source Foxglove Studio /
//! Lichtblick, as a check: a channel whose schema breaks one is dropped by
//! the player ("Failed to parse channel schema").
//!
//! Source: lichtblick-suite/lichtblick,
//! `packages/mcap-support/src/parseJsonSchema.ts` (function
//! `parseJsonSchema`, called from `parseChannel.ts` for `json` messages
//! with a `jsonschema` schema). The same file exists in Foxglove Studio's
//! last open-source release. Rules, as that function applies them:
//!
//! - the root and every nested object has `"type": "object"`;
//! - every property is either `oneOf` alternatives that all have a numeric
//!   `const` (an enum), or has one `type` among `boolean`, `string`,
//!   `number`, `integer`, `object`, `array` (a type list such as
//!   `["number", "null"]`, and `"null"`, are refused);
//! - a `string` has no `contentEncoding` or `base64`;
//! - an `array` has `items` whose single `type` is `boolean`, `string`
//!   (without `contentEncoding`), `number`, `integer` or `object` (an
//!   array of arrays is refused).

use serde_json::Value;

/// Checks `schema` against the parser's rules; the error names the field.
pub fn check(schema: &Value) -> Result<(), String> {
    object(schema, "<root>")
}

fn object(schema: &Value, path: &str) -> Result<(), String> {
    if schema.get("type") != Some(&Value::String("object".into())) {
        return Err(format!(
            "{path}: expected \"type\": \"object\", got {}",
            schema.get("type").unwrap_or(&Value::Null)
        ));
    }
    let Some(props) = schema.get("properties") else {
        return Ok(());
    };
    let props = props
        .as_object()
        .ok_or_else(|| format!("{path}: properties is not an object"))?;
    for (name, field) in props {
        let at = if path == "<root>" {
            name.clone()
        } else {
            format!("{path}.{name}")
        };
        property(field, &at)?;
    }
    Ok(())
}

fn property(field: &Value, at: &str) -> Result<(), String> {
    if let Some(alternatives) = field.get("oneOf") {
        let all_numeric = alternatives.as_array().is_some_and(|a| {
            a.iter()
                .all(|x| x.get("const").is_some_and(Value::is_number))
        });
        return if all_numeric {
            Ok(())
        } else {
            Err(format!("{at}: oneOf alternatives must have number values"))
        };
    }
    match field.get("type").and_then(Value::as_str) {
        Some("boolean" | "number" | "integer") => Ok(()),
        Some("string") => match field.get("contentEncoding") {
            None => Ok(()),
            Some(Value::String(e)) if e == "base64" => Ok(()),
            Some(e) => Err(format!("{at}: unsupported contentEncoding {e}")),
        },
        Some("object") => object(field, at),
        Some("array") => {
            let items = field
                .get("items")
                .ok_or_else(|| format!("{at}: array without items"))?;
            match items.get("type").and_then(Value::as_str) {
                Some("boolean" | "number" | "integer") => Ok(()),
                Some("string") if items.get("contentEncoding").is_none() => Ok(()),
                Some("object") => object(items, at),
                _ => Err(format!(
                    "{at}: unsupported type {} for array item",
                    items.get("type").unwrap_or(&Value::Null)
                )),
            }
        }
        _ => Err(format!(
            "{at}: unsupported type {}",
            field.get("type").unwrap_or(&Value::Null)
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn with(field: Value) -> Value {
        json!({"type": "object", "properties": {"f": field}})
    }

    #[test]
    fn the_parser_rules_refuse_unions_nulls_and_arrays_of_arrays() {
        let refused = [
            json!({"type": ["number", "null"]}),
            json!({"type": "null"}),
            json!({"type": "array", "items": {"type": "array", "items": {"type": "number"}}}),
            json!({"type": "array", "items": {"type": ["number", "null"]}}),
            json!({"type": "string", "contentEncoding": "hex"}),
            json!({"oneOf": [{"const": "a"}]}),
            json!({"type": "object", "properties": {"g": {"type": ["string", "null"]}}}),
        ];
        for f in refused {
            assert!(check(&with(f.clone())).is_err(), "must be refused: {f}");
        }
        assert!(
            check(&json!({"type": "array"})).is_err(),
            "root must be an object"
        );
    }

    #[test]
    fn the_parser_rules_accept_what_the_parser_reads() {
        let accepted = [
            json!({"type": "number"}),
            json!({"type": "integer", "minimum": 0}),
            json!({"type": "string", "contentEncoding": "base64"}),
            json!({"type": "array", "items": {"type": "object", "properties": {"u": {"type": "number"}}}}),
            json!({"oneOf": [{"title": "A", "const": 0}, {"title": "B", "const": 1}]}),
        ];
        for f in accepted {
            assert!(check(&with(f.clone())).is_ok(), "must be accepted: {f}");
        }
    }
}
