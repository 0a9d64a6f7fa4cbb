//! JSON Schemas of the recorded channels.
//!
//! dom-proto's types carry no schema description of their own, so the recorder derives the
//! JSON Schema of a message type from the first message of that type it records (the
//! envelope serialised from the decoded, validated value): objects list their properties,
//! arrays their item schema (merged over all items), numbers are `number`, and a `null`
//! (an empty `Option`) or a mix of kinds allows any value. Nothing is `required` and extra
//! properties are allowed, so every later message of the type conforms unless a field
//! changes its JSON kind. A string may also be an object: serde writes an externally tagged
//! enum's unit variant as a string and a variant with data as a one-key object (an arm's
//! `mode` is `"operational"`, then `{"fault": "obstacle_collision"}`). [`conforms`]
//! checks a value against such a schema; the tests use it on every message of a run.

use serde_json::{json, Map, Value};

/// The JSON Schema of `value`, as described in the module docs.
pub fn infer(value: &Value) -> Value {
    match value {
        Value::Null => json!({}),
        Value::Bool(_) => json!({"type": "boolean"}),
        Value::Number(_) => json!({"type": "number"}),
        Value::String(_) => json!({"type": ["string", "object"]}),
        Value::Array(items) => {
            let mut out = Map::new();
            out.insert("type".into(), json!("array"));
            let mut it = items.iter().map(infer);
            if let Some(first) = it.next() {
                out.insert("items".into(), it.fold(first, |a, b| merge(&a, &b)));
            }
            Value::Object(out)
        }
        Value::Object(fields) => {
            let props: Map<String, Value> =
                fields.iter().map(|(k, v)| (k.clone(), infer(v))).collect();
            json!({"type": "object", "properties": props})
        }
    }
}

/// The least schema of this module's kind that accepts what `a` or `b` accepts.
pub fn merge(a: &Value, b: &Value) -> Value {
    if a == b {
        return a.clone();
    }
    let kind = |s: &Value| s.get("type").and_then(Value::as_str).map(str::to_string);
    match (kind(a).as_deref(), kind(b).as_deref()) {
        (Some("object"), Some("object")) => {
            let mut props = a
                .get("properties")
                .and_then(Value::as_object)
                .cloned()
                .unwrap_or_default();
            if let Some(pb) = b.get("properties").and_then(Value::as_object) {
                for (k, v) in pb {
                    let merged = match props.get(k) {
                        Some(pa) => merge(pa, v),
                        None => v.clone(),
                    };
                    props.insert(k.clone(), merged);
                }
            }
            json!({"type": "object", "properties": props})
        }
        (Some("array"), Some("array")) => match (a.get("items"), b.get("items")) {
            (Some(ia), Some(ib)) => json!({"type": "array", "items": merge(ia, ib)}),
            (Some(i), None) | (None, Some(i)) => json!({"type": "array", "items": i}),
            (None, None) => json!({"type": "array"}),
        },
        _ => json!({}),
    }
}

/// The schema of a dom envelope type: the inferred schema of its first message, titled with
/// the schema name, with the envelope's `v` and `schema` fixed.
pub fn envelope_schema(schema_name: &str, first: &Value) -> Value {
    let mut s = infer(first);
    if let Some(obj) = s.as_object_mut() {
        obj.insert(
            "$schema".into(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
        obj.insert("title".into(), json!(schema_name));
        obj.insert(
            "description".into(),
            json!(format!(
                "{schema_name} in dom's wire envelope {{v, schema, seq, stamp_ns (plant time, ns), body}}; \
                 derived from the first recorded message of the type"
            )),
        );
        if let Some(props) = obj.get_mut("properties").and_then(Value::as_object_mut) {
            props.insert(
                "v".into(),
                json!({"type": "number", "const": dom_proto::wire::SCHEMA_VERSION}),
            );
            props.insert(
                "schema".into(),
                json!({"type": "string", "const": schema_name}),
            );
        }
    }
    s
}

/// Checks `value` against a schema built from `type`, `properties`, `items`, `required` and
/// `const` (the subset this crate and [`crate::foxglove`] write); names the first mismatch
/// by its JSON path.
pub fn conforms(schema: &Value, value: &Value) -> Result<(), String> {
    conforms_at(schema, value, "$")
}

fn conforms_at(schema: &Value, value: &Value, path: &str) -> Result<(), String> {
    if let Some(c) = schema.get("const") {
        if !same_json(c, value) {
            return Err(format!("{path}: {value} is not the constant {c}"));
        }
    }
    let is = |kind: &str| -> Result<bool, String> {
        Ok(match kind {
            "object" => value.is_object(),
            "array" => value.is_array(),
            "number" => value.is_number(),
            "integer" => value.is_i64() || value.is_u64(),
            "string" => value.is_string(),
            "boolean" => value.is_boolean(),
            "null" => value.is_null(),
            other => return Err(format!("{path}: schema type {other:?} is not supported")),
        })
    };
    let ok = match schema.get("type") {
        None => true,
        Some(Value::String(k)) => is(k)?,
        Some(Value::Array(kinds)) => {
            let mut any = false;
            for k in kinds {
                let k = k
                    .as_str()
                    .ok_or_else(|| format!("{path}: schema type {k} is not a name"))?;
                any |= is(k)?;
            }
            any
        }
        Some(other) => return Err(format!("{path}: schema type {other} is not supported")),
    };
    if !ok {
        return Err(format!("{path}: {value} is not of type {}", schema["type"]));
    }
    if let (Some(props), Some(obj)) = (
        schema.get("properties").and_then(Value::as_object),
        value.as_object(),
    ) {
        for (k, s) in props {
            if let Some(v) = obj.get(k) {
                conforms_at(s, v, &format!("{path}.{k}"))?;
            }
        }
        if let Some(req) = schema.get("required").and_then(Value::as_array) {
            for r in req.iter().filter_map(Value::as_str) {
                if !obj.contains_key(r) {
                    return Err(format!("{path}: required property {r:?} is missing"));
                }
            }
        }
    }
    if let (Some(items), Some(arr)) = (schema.get("items"), value.as_array()) {
        for (i, v) in arr.iter().enumerate() {
            conforms_at(items, v, &format!("{path}[{i}]"))?;
        }
    }
    Ok(())
}

fn same_json(a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inferred_schemas_accept_their_sample_and_its_kin() {
        let first = json!({"v": 1, "schema": "dom.X", "seq": 3, "stamp_ns": 0,
            "body": {"a": [1.0, 2.0], "o": null, "pts": [{"id": "s1"}, {"id": "s2", "at": [1.0, 2.0]}],
                     "empty": [], "ok": true}});
        let s = envelope_schema("dom.X", &first);
        assert_eq!(s["title"], "dom.X");
        assert_eq!(
            s["properties"]["body"]["properties"]["a"]["items"]["type"],
            "number"
        );
        // items merged over the array: both properties are known
        let pts = &s["properties"]["body"]["properties"]["pts"]["items"]["properties"];
        assert_eq!(pts["at"]["type"], "array");
        assert_eq!(pts["id"]["type"], json!(["string", "object"]));
        conforms(&s, &first).unwrap();
        // an enum field: a unit variant first, a variant with data later
        let unit = json!({"v": 1, "schema": "dom.X", "seq": 1, "stamp_ns": 0,
            "body": {"mode": "operational"}});
        let s2 = envelope_schema("dom.X", &unit);
        let data = json!({"v": 1, "schema": "dom.X", "seq": 2, "stamp_ns": 1,
            "body": {"mode": {"fault": "obstacle_collision"}}});
        conforms(&s2, &data).unwrap();
        let num = json!({"v": 1, "schema": "dom.X", "seq": 3, "stamp_ns": 2, "body": {"mode": 3}});
        assert!(conforms(&s2, &num).unwrap_err().starts_with("$.body.mode"));
        // a later message: the Option is set, the empty list has items, numbers change
        let later = json!({"v": 1, "schema": "dom.X", "seq": 4, "stamp_ns": 5,
            "body": {"a": [], "o": {"x": 1}, "pts": [], "empty": ["z"], "ok": false}});
        conforms(&s, &later).unwrap();
        // a type change and a wrong schema name are caught, with the path
        let bad = json!({"v": 1, "schema": "dom.X", "seq": 4, "stamp_ns": 5, "body": {"a": ["x"]}});
        assert_eq!(
            conforms(&s, &bad).unwrap_err(),
            "$.body.a[0]: \"x\" is not of type \"number\""
        );
        let other = json!({"v": 1, "schema": "dom.Y", "seq": 4, "stamp_ns": 5, "body": {}});
        assert!(conforms(&s, &other).unwrap_err().starts_with("$.schema"));
    }

    #[test]
    fn merging_different_kinds_allows_anything() {
        assert_eq!(
            merge(&json!({"type": "string"}), &json!({"type": "number"})),
            json!({})
        );
        assert_eq!(
            merge(
                &json!({"type": "array"}),
                &json!({"type": "array", "items": {"type": "number"}})
            ),
            json!({"type": "array", "items": {"type": "number"}})
        );
    }
}
