//! JSON Schemas of the wire messages, generated from their Rust types, and the *Foxglove form*
//! of a message: the same envelope in a shape that Foxglove's JSON Schema parser accepts.
//!
//! [`wire_schema`] is what `schemars` derives from a message type (serde attributes honoured,
//! every subschema inlined). It describes the JSON exactly as it travels, so it has shapes
//! Foxglove refuses: a point is `[x, y]` (a list of points is a list of lists), an `Option`
//! may be `null`, and an enum with data (`ArmMode::Fault(code)`) is a string or a one-key
//! object. [`foxglove_schema`] rewrites it under the rules of Foxglove's `parseJsonSchema`
//! (mcap-support), which [`foxglove_refusal`] checks:
//!
//! * a point is an object `{x, y}` (px);
//! * an `Option` is its inner type, and an empty one is left out of the message;
//! * an enum whose variants are all objects (internally tagged) is one object with the union
//!   of their properties; an enum with data variants is a string: a unit variant is its name,
//!   a variant with data is `name:data` (data: a string as it is, anything else as compact
//!   JSON of its wire form), e.g. `fault:obstacle_collision`; a property whose type differs
//!   between the variants of an enum (`target`: a point or a number) is the compact JSON
//!   text of its wire value;
//! * every `type` is one of boolean, string, number, integer, object, array; objects have
//!   `properties`, arrays `items`, and no item is an array.
//!
//! The rewritten subschemas carry [`WIRE_FORM`] (`point` or `tagged`), so [`to_foxglove`] and
//! [`from_foxglove`] convert a value between the two forms guided by the schema alone;
//! [`from_foxglove`] of [`to_foxglove`] gives back the wire value. [`conforms`] checks a value
//! against a schema of either form.
//!
//! [`crate::for_each_message!`] is the one list of message types; [`message_types`] gives each
//! with its schema name, its Foxglove-form schema and the conversions of whole payloads.

use crate::geom::{Point, Polygon};
use crate::path::Path;
use crate::wire::{decode, encode, DecodeError, Envelope, Message, SCHEMA_VERSION};
use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde_json::{json, Map, Value};
use std::any::Any;
use std::borrow::Cow;

/// The key marking a rewritten subschema: `"point"` (wire `[x, y]`, Foxglove `{x, y}`),
/// `"tagged"` (wire string or one-key object, Foxglove string) or `"json"` (any wire value,
/// Foxglove its compact JSON text). Foxglove ignores it.
pub const WIRE_FORM: &str = "dom.wire";

impl JsonSchema for Point {
    fn inline_schema() -> bool {
        true
    }
    fn schema_name() -> Cow<'static, str> {
        "Point".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "description": "A point in image space, px (x right, y down), written [x, y]",
            "type": "array",
            "items": {"type": "number"},
            "minItems": 2,
            "maxItems": 2,
            WIRE_FORM: "point",
        })
    }
}

fn points_schema(g: &mut SchemaGenerator, what: &str) -> Schema {
    let mut s = g.subschema_for::<Vec<Point>>();
    s.insert("description".into(), json!(what));
    s
}

impl JsonSchema for Path {
    fn inline_schema() -> bool {
        true
    }
    fn schema_name() -> Cow<'static, str> {
        "Path".into()
    }
    fn json_schema(g: &mut SchemaGenerator) -> Schema {
        points_schema(g, "A polyline of at least one point, px")
    }
}

impl JsonSchema for Polygon {
    fn inline_schema() -> bool {
        true
    }
    fn schema_name() -> Cow<'static, str> {
        "Polygon".into()
    }
    fn json_schema(g: &mut SchemaGenerator) -> Schema {
        points_schema(g, "A simple polygon's vertices (at least three), px")
    }
}

/// The JSON Schema of `T` as serialised on the wire (draft 2020-12, all subschemas inline).
pub fn wire_schema<T: JsonSchema>() -> Value {
    schemars::generate::SchemaSettings::draft2020_12()
        .for_serialize()
        .with(|s| s.inline_subschemas = true)
        .into_generator()
        .into_root_schema_for::<T>()
        .to_value()
}

/// The wire schema of the envelope `{v, schema, seq, stamp_ns, body}` of message type `T`.
pub fn envelope_wire_schema<T: Message + JsonSchema>() -> Value {
    let mut body = wire_schema::<T>();
    if let Some(b) = body.as_object_mut() {
        b.remove("$schema");
    }
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": T::SCHEMA,
        "description": format!(
            "{} in dom's wire envelope: v (schema version), schema (name), seq (per key), \
             stamp_ns (plant time, ns), body",
            T::SCHEMA
        ),
        "type": "object",
        "properties": {
            "v": {"type": "integer", "const": SCHEMA_VERSION},
            "schema": {"type": "string", "const": T::SCHEMA},
            "seq": {"type": "integer", "minimum": 0},
            "stamp_ns": {"type": "integer", "minimum": 0, "description": "plant time, ns"},
            "body": body,
        },
        "required": ["v", "schema", "seq", "stamp_ns", "body"],
    })
}

/// The Foxglove-form schema of the envelope of `T` (see the module docs).
///
/// Fails (naming the JSON path) when a part of the wire schema has no Foxglove form: a map,
/// a tuple, a union of unrelated kinds. The registry test holds every message type to it.
pub fn foxglove_schema<T: Message + JsonSchema>() -> Result<Value, String> {
    to_foxglove_schema(&envelope_wire_schema::<T>(), "$")
}

/// Keys of a wire subschema kept in its Foxglove form.
const KEPT: [&str; 10] = [
    "title",
    "description",
    "enum",
    "const",
    "minimum",
    "maximum",
    "format",
    "minItems",
    "maxItems",
    "$schema",
];

fn kept(o: &Map<String, Value>) -> Map<String, Value> {
    KEPT.iter()
        .filter_map(|k| o.get(*k).map(|v| (k.to_string(), v.clone())))
        .collect()
}

/// Rewrites one wire subschema into its Foxglove form.
pub fn to_foxglove_schema(s: &Value, path: &str) -> Result<Value, String> {
    let o = s
        .as_object()
        .ok_or_else(|| format!("{path}: a schema that is not an object ({s})"))?;
    if o.get(WIRE_FORM).and_then(Value::as_str) == Some("point") {
        let mut out = kept(o);
        out.remove("minItems");
        out.remove("maxItems");
        out.insert("type".into(), json!("object"));
        out.insert(
            "properties".into(),
            json!({"x": {"type": "number"}, "y": {"type": "number"}}),
        );
        out.insert("required".into(), json!(["x", "y"]));
        out.insert(WIRE_FORM.into(), json!("point"));
        return Ok(Value::Object(out));
    }
    if let Some(alts) = o.get("oneOf").or_else(|| o.get("anyOf")) {
        return union_schema(o, alts, path);
    }
    let kind = single_type(o.get("type"), path)?;
    let mut out = kept(o);
    out.insert("type".into(), json!(kind));
    match kind.as_str() {
        "object" => {
            let props = o
                .get("properties")
                .and_then(Value::as_object)
                .ok_or_else(|| format!("{path}: an object without properties (a map?)"))?;
            let mut fp = Map::new();
            for (k, v) in props {
                fp.insert(k.clone(), to_foxglove_schema(v, &format!("{path}.{k}"))?);
            }
            // an Option is left out when empty: required only when it cannot be null
            let req: Vec<&Value> = o
                .get("required")
                .and_then(Value::as_array)
                .into_iter()
                .flatten()
                .filter(|r| {
                    r.as_str()
                        .and_then(|r| props.get(r))
                        .is_some_and(|p| !nullable(p))
                })
                .collect();
            out.insert("required".into(), json!(req));
            out.insert("properties".into(), Value::Object(fp));
        }
        "array" => {
            let items = o
                .get("items")
                .filter(|i| i.is_object())
                .ok_or_else(|| format!("{path}: an array without one item schema (a tuple?)"))?;
            let fi = to_foxglove_schema(items, &format!("{path}[]"))?;
            if fi["type"] == "array" {
                return Err(format!("{path}: an array of arrays"));
            }
            out.insert("items".into(), fi);
        }
        _ => {}
    }
    Ok(Value::Object(out))
}

/// A wire subschema that admits `null` (an `Option`).
fn nullable(s: &Value) -> bool {
    let null = |t: &Value| t == "null" || t.as_array().is_some_and(|a| a.contains(&json!("null")));
    s.get("type").is_some_and(null)
        || ["oneOf", "anyOf"].iter().any(|k| {
            s.get(*k)
                .and_then(Value::as_array)
                .is_some_and(|a| a.iter().any(|x| x.get("type").is_some_and(null)))
        })
}

/// The one JSON type of a wire subschema: `null` dropped (an `Option` is its inner type).
fn single_type(t: Option<&Value>, path: &str) -> Result<String, String> {
    match t {
        Some(Value::String(k)) if k != "null" => Ok(k.clone()),
        Some(Value::Array(ks)) => {
            let ks: Vec<&str> = ks
                .iter()
                .filter_map(Value::as_str)
                .filter(|k| *k != "null")
                .collect();
            match ks.as_slice() {
                [k] => Ok(k.to_string()),
                _ => Err(format!("{path}: more than one type {ks:?}")),
            }
        }
        other => Err(format!("{path}: no single type ({other:?})")),
    }
}

/// `oneOf` / `anyOf`: an `Option` (one alternative besides `null`), an internally tagged enum
/// (objects only: one object with the union of their properties), or an enum with data
/// variants (a string, [`WIRE_FORM`] `tagged`).
fn union_schema(o: &Map<String, Value>, alts: &Value, path: &str) -> Result<Value, String> {
    let alts: Vec<&Value> = alts
        .as_array()
        .ok_or_else(|| format!("{path}: oneOf/anyOf is not a list"))?
        .iter()
        .filter(|a| a.get("type").and_then(Value::as_str) != Some("null"))
        .collect();
    let mut out = kept(o);
    if let [one] = alts.as_slice() {
        let mut inner = to_foxglove_schema(one, path)?;
        if let (Some(d), Some(io)) = (o.get("description"), inner.as_object_mut()) {
            io.insert("description".into(), d.clone());
        }
        return Ok(inner);
    }
    let fox: Vec<Value> = alts
        .iter()
        .map(|a| to_foxglove_schema(a, path))
        .collect::<Result<_, _>>()?;
    if fox.iter().all(|a| a["type"] == "object") {
        let mut props = Map::new();
        for a in &fox {
            for (k, v) in a["properties"].as_object().into_iter().flatten() {
                let merged = match props.get(k) {
                    Some(prev) if prev != v => merge_kinds(prev, v),
                    _ => v.clone(),
                };
                props.insert(k.clone(), merged);
            }
        }
        // required: what every variant requires (the tag)
        let req: Vec<&Value> = fox[0]["required"]
            .as_array()
            .into_iter()
            .flatten()
            .filter(|r| {
                fox.iter()
                    .all(|a| a["required"].as_array().is_some_and(|q| q.contains(r)))
            })
            .collect();
        out.insert("type".into(), json!("object"));
        out.insert("properties".into(), Value::Object(props));
        out.insert("required".into(), json!(req));
        return Ok(Value::Object(out));
    }
    let names: Vec<String> = alts.iter().flat_map(|a| variant_names(a)).collect();
    out.insert("type".into(), json!("string"));
    out.insert(
        "description".into(),
        json!(format!(
            "{}one of: {} (a variant with data is name:data)",
            o.get("description")
                .and_then(Value::as_str)
                .map(|d| format!("{}; ", d.trim_end_matches('.')))
                .unwrap_or_default(),
            names.join(", ")
        )),
    );
    out.insert(WIRE_FORM.into(), json!("tagged"));
    Ok(Value::Object(out))
}

/// Two Foxglove-form schemas of one property of different enum variants: the same simple
/// kind without the constants (the tag), or else JSON text ([`WIRE_FORM`] `json`).
fn merge_kinds(a: &Value, b: &Value) -> Value {
    let simple =
        |s: &Value| s.get(WIRE_FORM).is_none() && s["type"] != "object" && s["type"] != "array";
    if a["type"] == b["type"] && simple(a) && simple(b) {
        let mut m = a.as_object().cloned().unwrap_or_default();
        m.remove("const");
        m.remove("enum");
        m.remove("description");
        return Value::Object(m);
    }
    json!({
        "type": "string",
        "description": "the compact JSON text of the value (its type differs between variants)",
        WIRE_FORM: "json",
    })
}

fn variant_names(alt: &Value) -> Vec<String> {
    if let Some(e) = alt.get("enum").and_then(Value::as_array) {
        return e
            .iter()
            .filter_map(Value::as_str)
            .map(String::from)
            .collect();
    }
    if let Some(c) = alt.get("const").and_then(Value::as_str) {
        return vec![c.to_string()];
    }
    alt.get("properties")
        .and_then(Value::as_object)
        .map(|p| p.keys().map(|k| format!("{k}:…")).collect())
        .unwrap_or_default()
}

fn form(schema: &Value) -> Option<&str> {
    schema.get(WIRE_FORM).and_then(Value::as_str)
}

/// The Foxglove form of the wire value `v`, guided by the Foxglove-form schema `schema`:
/// points become `{x, y}`, `null` properties are left out, enums with data become strings.
/// Parts the schema does not describe are copied as they are.
pub fn to_foxglove(schema: &Value, v: &Value) -> Value {
    match (form(schema), v) {
        (Some("json"), _) => json!(v.to_string()),
        (Some("point"), Value::Array(a)) if a.len() == 2 => json!({"x": a[0], "y": a[1]}),
        (Some("tagged"), Value::Object(o)) if o.len() == 1 => {
            let Some((name, data)) = o.iter().next() else {
                return v.clone();
            };
            match data {
                Value::String(s) => json!(format!("{name}:{s}")),
                other => json!(format!("{name}:{other}")),
            }
        }
        (_, Value::Object(o)) => {
            let props = schema.get("properties");
            let out: Map<String, Value> = o
                .iter()
                .filter(|(_, x)| !x.is_null())
                .map(|(k, x)| {
                    let s = props.and_then(|p| p.get(k)).unwrap_or(&Value::Null);
                    (k.clone(), to_foxglove(s, x))
                })
                .collect();
            Value::Object(out)
        }
        (_, Value::Array(a)) => {
            let items = schema.get("items").unwrap_or(&Value::Null);
            Value::Array(a.iter().map(|x| to_foxglove(items, x)).collect())
        }
        _ => v.clone(),
    }
}

/// The wire value of the Foxglove-form value `v` (the inverse of [`to_foxglove`]).
///
/// Fails when a point is not `{x, y}` or a `name:data` string's data is not its wire form.
pub fn from_foxglove(schema: &Value, v: &Value) -> Result<Value, String> {
    match (form(schema), v) {
        (Some("json"), Value::String(s)) => serde_json::from_str(s).map_err(|e| e.to_string()),
        (Some("point"), Value::Object(o)) => match (o.get("x"), o.get("y")) {
            (Some(x), Some(y)) => Ok(json!([x, y])),
            _ => Err(format!("{v} is not a point {{x, y}}")),
        },
        (Some("tagged"), Value::String(s)) => Ok(match s.split_once(':') {
            None => v.clone(),
            Some((name, data)) => {
                let data = serde_json::from_str::<Value>(data)
                    .ok()
                    .filter(|d| d.is_object() || d.is_array() || d.is_number())
                    .unwrap_or_else(|| json!(data));
                json!({ name: data })
            }
        }),
        (_, Value::Object(o)) => {
            let props = schema.get("properties");
            let mut out = Map::new();
            for (k, x) in o {
                let s = props.and_then(|p| p.get(k)).unwrap_or(&Value::Null);
                out.insert(k.clone(), from_foxglove(s, x)?);
            }
            Ok(Value::Object(out))
        }
        (_, Value::Array(a)) => {
            let items = schema.get("items").unwrap_or(&Value::Null);
            a.iter()
                .map(|x| from_foxglove(items, x))
                .collect::<Result<Vec<_>, _>>()
                .map(Value::Array)
        }
        _ => Ok(v.clone()),
    }
}

/// Why Foxglove's `parseJsonSchema` (mcap-support) would throw on `schema`, the schema of a
/// `json` channel; `Ok` when it parses. The rules are that parser's, checked in its order:
/// the root and every nested object has `"type": "object"` and `properties`; a property with
/// `oneOf` is accepted only when every alternative has a numeric `const`; otherwise its
/// `type` is one of boolean, string (no `contentEncoding` but `base64`), number, integer,
/// object (checked the same way) or array, whose `items` is a schema of type boolean, string
/// (no `contentEncoding`), number, integer or object.
pub fn foxglove_refusal(schema: &Value) -> Result<(), String> {
    refusal_object(schema, "$")
}

fn refusal_object(s: &Value, path: &str) -> Result<(), String> {
    if s.get("type") != Some(&json!("object")) {
        return Err(format!(
            "{path}: expected \"type\": \"object\", got {}",
            s.get("type")
                .map(Value::to_string)
                .unwrap_or("undefined".into())
        ));
    }
    let props = s
        .get("properties")
        .and_then(Value::as_object)
        .ok_or_else(|| format!("{path}: an object schema without properties"))?;
    for (name, f) in props {
        let at = format!("{path}.{name}");
        if let Some(alts) = f.get("oneOf").and_then(Value::as_array) {
            if alts
                .iter()
                .all(|a| a.get("const").is_some_and(Value::is_number))
            {
                continue;
            }
            return Err(format!("{at}: oneOf alternatives must have number values"));
        }
        let enc = f.get("contentEncoding");
        match f.get("type").and_then(Value::as_str) {
            Some("boolean" | "number" | "integer") => {}
            Some("string") if enc.is_none() || enc == Some(&json!("base64")) => {}
            Some("object") => refusal_object(f, &at)?,
            Some("array") => {
                let items = f
                    .get("items")
                    .filter(|i| i.is_object())
                    .ok_or_else(|| format!("{at}: an array schema without items"))?;
                match items.get("type").and_then(Value::as_str) {
                    Some("boolean" | "number" | "integer") => {}
                    Some("string") if items.get("contentEncoding").is_none() => {}
                    Some("object") => refusal_object(items, &format!("{at}[]"))?,
                    _ => {
                        return Err(format!(
                            "{at}: unsupported array item type {}",
                            items.get("type").unwrap_or(&Value::Null)
                        ))
                    }
                }
            }
            _ => {
                return Err(format!(
                    "{at}: unsupported type {}",
                    f.get("type").unwrap_or(&Value::Null)
                ))
            }
        }
    }
    Ok(())
}

/// Checks `value` against `schema` (`type` — one name or a list —, `const`, `enum`,
/// `properties`, `required`, `items`, `oneOf`/`anyOf`): names the first mismatch by its JSON
/// path. Strict about objects: a property the schema does not list is a mismatch, so a
/// schema cannot drift from its messages unnoticed.
pub fn conforms(schema: &Value, value: &Value) -> Result<(), String> {
    conforms_at(schema, value, "$")
}

fn is_kind(kind: &str, v: &Value, path: &str) -> Result<bool, String> {
    Ok(match kind {
        "object" => v.is_object(),
        "array" => v.is_array(),
        "number" => v.is_number(),
        "integer" => v.is_i64() || v.is_u64(),
        "string" => v.is_string(),
        "boolean" => v.is_boolean(),
        "null" => v.is_null(),
        other => return Err(format!("{path}: schema type {other:?} is not supported")),
    })
}

fn same_json(a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

fn conforms_at(schema: &Value, v: &Value, path: &str) -> Result<(), String> {
    if let Some(alts) = schema.get("oneOf").or_else(|| schema.get("anyOf")) {
        let alts = alts.as_array().map(Vec::as_slice).unwrap_or_default();
        if !alts.iter().any(|a| conforms_at(a, v, path).is_ok()) {
            return Err(format!("{path}: {v} matches no alternative"));
        }
    }
    if let Some(c) = schema.get("const") {
        if !same_json(c, v) {
            return Err(format!("{path}: {v} is not the constant {c}"));
        }
    }
    if let Some(e) = schema.get("enum").and_then(Value::as_array) {
        if !e.iter().any(|c| same_json(c, v)) {
            return Err(format!("{path}: {v} is not one of {e:?}"));
        }
    }
    let ok = match schema.get("type") {
        None => true,
        Some(Value::String(k)) => is_kind(k, v, path)?,
        Some(Value::Array(ks)) => {
            let mut any = false;
            for k in ks {
                let k = k
                    .as_str()
                    .ok_or(format!("{path}: type {k} is not a name"))?;
                any |= is_kind(k, v, path)?;
            }
            any
        }
        Some(other) => return Err(format!("{path}: schema type {other} is not supported")),
    };
    if !ok {
        return Err(format!("{path}: {v} is not of type {}", schema["type"]));
    }
    if let (Some(props), Some(obj)) = (schema.get("properties"), v.as_object()) {
        let props = props.as_object().ok_or(format!("{path}: bad properties"))?;
        for (k, x) in obj {
            let s = props
                .get(k)
                .ok_or_else(|| format!("{path}: property {k:?} is not in the schema"))?;
            conforms_at(s, x, &format!("{path}.{k}"))?;
        }
        for r in schema["required"].as_array().into_iter().flatten() {
            if let Some(r) = r.as_str().filter(|r| !obj.contains_key(*r)) {
                return Err(format!("{path}: required property {r:?} is missing"));
            }
        }
    }
    if let (Some(items), Some(arr)) = (schema.get("items"), v.as_array()) {
        for (i, x) in arr.iter().enumerate() {
            conforms_at(items, x, &format!("{path}[{i}]"))?;
        }
    }
    Ok(())
}

/// A payload that passed the one wire decode, in its Foxglove form.
pub struct Decoded {
    pub seq: u64,
    /// Plant time, ns.
    pub stamp_ns: u64,
    /// The envelope in its Foxglove form (conforms to the type's [`foxglove_schema`]).
    pub foxglove: Value,
    /// The decoded body (a `T`, for `Any::downcast_ref`).
    pub body: Box<dyn Any + Send>,
}

/// One message type of the registry.
#[derive(Clone, Copy)]
pub struct MessageType {
    /// [`Message::SCHEMA`].
    pub schema: &'static str,
    /// The Foxglove-form schema of its envelope ([`foxglove_schema`]).
    pub foxglove_schema: fn() -> Result<Value, String>,
    /// The wire schema of its envelope ([`envelope_wire_schema`]).
    pub wire_schema: fn() -> Value,
    /// Decodes a payload with the one wire decode, and converts it to the Foxglove form
    /// guided by the given Foxglove-form schema.
    pub decode: fn(&[u8], &Value) -> Result<Decoded, DecodeError>,
    /// The wire payload of a Foxglove-form envelope (guided by the given schema): decoded,
    /// validated and encoded again, so it is the payload [`encode`] wrote.
    pub encode_foxglove: fn(&Value, &Value) -> Result<Vec<u8>, String>,
}

fn decode_as<T: Message + Send + 'static>(
    bytes: &[u8],
    fox_schema: &Value,
) -> Result<Decoded, DecodeError> {
    let env: Envelope<T> = decode(bytes)?;
    // a decoded dom message serialises to JSON (string keys only)
    let wire = serde_json::to_value(&env).unwrap_or(Value::Null);
    Ok(Decoded {
        seq: env.seq,
        stamp_ns: env.stamp_ns,
        foxglove: to_foxglove(fox_schema, &wire),
        body: Box::new(env.body),
    })
}

fn encode_as<T: Message>(fox: &Value, fox_schema: &Value) -> Result<Vec<u8>, String> {
    let wire = from_foxglove(fox_schema, fox)?;
    let bytes = serde_json::to_vec(&wire).map_err(|e| e.to_string())?;
    let env: Envelope<T> = decode(&bytes).map_err(|e| e.to_string())?;
    Ok(encode(env.seq, env.stamp_ns, &env.body))
}

/// The registry entry of `T`.
pub fn message_type<T: Message + JsonSchema + Send + 'static>() -> MessageType {
    MessageType {
        schema: T::SCHEMA,
        foxglove_schema: foxglove_schema::<T>,
        wire_schema: envelope_wire_schema::<T>,
        decode: decode_as::<T>,
        encode_foxglove: encode_as::<T>,
    }
}

/// Calls the macro `$m` with the list of every wire message type (`$crate::msg::…` paths):
/// the one list the fuzzers, the recorder and the schema generation use.
///
/// ```
/// macro_rules! count { ($($t:ty),* $(,)?) => { [$(<$t as dom_proto::wire::Message>::SCHEMA),*].len() } }
/// assert_eq!(dom_proto::for_each_message!(count), dom_proto::schema::message_types().len());
/// ```
#[macro_export]
macro_rules! for_each_message {
    ($m:ident) => {
        $m! {
            $crate::msg::Observation,
            $crate::msg::CameraImage,
            $crate::msg::ArmState,
            $crate::msg::Truth,
            $crate::msg::plant::EstopRequest,
            $crate::msg::plant::ClearFaultRequest,
            $crate::msg::plant::PlantReply,
            $crate::msg::VelocityCommand,
            $crate::msg::ArmCommand,
            $crate::msg::PerceptionState,
            $crate::msg::RegulationStatus,
            $crate::msg::TaskPlan,
            $crate::msg::SceneSpec,
            $crate::msg::TargetRequest,
            $crate::msg::TargetReply,
            $crate::msg::PivotPlanRequest,
            $crate::msg::PivotPlanReply,
            $crate::msg::PathSetRequest,
            $crate::msg::ActuationReport,
            $crate::msg::ControlRequest,
            $crate::msg::ControlReply,
            $crate::msg::EePathPlan,
            $crate::msg::RpcFailure,
        }
    };
}

macro_rules! registry {
    ($($t:ty),* $(,)?) => { vec![$(message_type::<$t>()),*] };
}

/// Every wire message type ([`crate::for_each_message!`]), in that order.
pub fn message_types() -> Vec<MessageType> {
    crate::for_each_message!(registry)
}

#[cfg(test)]
mod tests;
