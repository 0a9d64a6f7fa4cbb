//! The message types the recorder knows: every type of dom-proto's one registry
//! ([`dom_proto::schema::message_types`]), each decoded with the one `dom_proto::wire::decode`
//! before it is written, and written in its Foxglove form ([`dom_proto::schema`]): points as
//! `{x, y}`, enums as strings, empty options left out, under the type's generated schema.
//!
//! A sample is identified by the schema name of its Zenoh encoding
//! (`application/json;<schema>`, set by every dom publisher). Unknown schema names and
//! payloads that do not decode are refused and counted, never written: every message in a
//! recording passed the same validation a service applies.

use dom_proto::msg::{EePathPlan, Observation, PerceptionState, SceneSpec, TaskPlan};
use dom_proto::schema::{message_types, MessageType};
use dom_proto::wire::DecodeError;
use serde_json::Value;
use std::any::Any;

/// Why a sample was not recorded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// The sample's encoding names no schema (not sent by a dom publisher).
    #[error("the sample's encoding names no schema")]
    NoSchema,
    /// The schema is not a dom message type of this build.
    #[error("unknown schema {0:?}")]
    UnknownSchema(String),
    /// The payload failed the wire decode.
    #[error(transparent)]
    Decode(#[from] DecodeError),
}

impl Refusal {
    /// A short stable label for counting refusals by kind.
    pub fn kind(&self) -> &'static str {
        match self {
            Refusal::NoSchema => "no_schema",
            Refusal::UnknownSchema(_) => "unknown_schema",
            Refusal::Decode(e) => e.kind(),
        }
    }
}

/// The decoded bodies the recorder draws for Foxglove; everything else is only recorded.
#[derive(Clone, Debug, PartialEq)]
pub enum Drawable {
    Scene(SceneSpec),
    Plan(Box<TaskPlan>),
    Observation(Observation),
    Perception(Box<PerceptionState>),
    EePath(EePathPlan),
    Nothing,
}

impl Drawable {
    /// What of a decoded body is drawn (by its type).
    pub fn of(body: &dyn Any) -> Drawable {
        if let Some(s) = body.downcast_ref::<SceneSpec>() {
            Drawable::Scene(s.clone())
        } else if let Some(p) = body.downcast_ref::<TaskPlan>() {
            Drawable::Plan(Box::new(p.clone()))
        } else if let Some(o) = body.downcast_ref::<Observation>() {
            Drawable::Observation(o.clone())
        } else if let Some(p) = body.downcast_ref::<PerceptionState>() {
            Drawable::Perception(Box::new(p.clone()))
        } else if let Some(p) = body.downcast_ref::<EePathPlan>() {
            Drawable::EePath(p.clone())
        } else {
            Drawable::Nothing
        }
    }
}

/// A sample that decoded.
pub struct Checked {
    /// The schema name (a dom-proto `Message::SCHEMA`).
    pub schema: &'static str,
    /// The envelope's sequence number.
    pub seq: u64,
    /// The envelope's stamp: plant time, ns.
    pub stamp_ns: u64,
    /// The body, when the recorder draws this type.
    pub drawable: Drawable,
    /// The decoded body (for the events the recorder logs).
    pub body: Box<dyn Any + Send>,
    /// The envelope in its Foxglove form, as written.
    pub foxglove: Value,
}

struct Entry {
    ty: MessageType,
    schema: Value,
}

/// The registry with each type's Foxglove-form schema, generated once.
pub struct Known {
    entries: Vec<Entry>,
}

impl Known {
    /// Every message type of dom-proto's registry with its schema.
    ///
    /// Fails when a type's schema has no Foxglove form (dom-proto's tests hold every type
    /// to it, so a build of dom does not fail here).
    pub fn new() -> Result<Known, String> {
        let entries = message_types()
            .into_iter()
            .map(|ty| {
                (ty.foxglove_schema)()
                    .map(|schema| Entry { ty, schema })
                    .map_err(|e| format!("{}: {e}", ty.schema))
            })
            .collect::<Result<_, _>>()?;
        Ok(Known { entries })
    }

    fn entry(&self, schema: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.ty.schema == schema)
    }

    /// The schema names the recorder accepts.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.entries.iter().map(|e| e.ty.schema)
    }

    /// The Foxglove-form JSON Schema of the envelope of the type named `schema`.
    pub fn schema(&self, schema: &str) -> Option<&Value> {
        self.entry(schema).map(|e| &e.schema)
    }

    /// Decodes `bytes` as the message type named `schema` (from the sample's encoding) with
    /// the one wire decode, and converts it to its Foxglove form.
    ///
    /// Fails when the schema is missing or unknown, or the payload does not decode or
    /// validate.
    pub fn check(&self, schema: Option<&str>, bytes: &[u8]) -> Result<Checked, Refusal> {
        let schema = schema.ok_or(Refusal::NoSchema)?;
        let e = self
            .entry(schema)
            .ok_or_else(|| Refusal::UnknownSchema(schema.to_string()))?;
        let d = (e.ty.decode)(bytes, &e.schema)?;
        Ok(Checked {
            schema: e.ty.schema,
            seq: d.seq,
            stamp_ns: d.stamp_ns,
            drawable: Drawable::of(d.body.as_ref()),
            body: d.body,
            foxglove: d.foxglove,
        })
    }

    /// The wire payload of a recorded (Foxglove-form) message of the type named `schema`:
    /// the payload the publisher sent.
    ///
    /// Fails when the type is unknown or the message is not its Foxglove form.
    pub fn to_wire(&self, schema: &str, recorded: &[u8]) -> Result<Vec<u8>, String> {
        let e = self
            .entry(schema)
            .ok_or_else(|| format!("unknown schema {schema:?}"))?;
        let v: Value = serde_json::from_slice(recorded).map_err(|e| e.to_string())?;
        (e.ty.encode_foxglove)(&v, &e.schema)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::msg::{ArmCommand, Truth};
    use dom_proto::scenario::ArmName;
    use dom_proto::wire::{encode, Message};

    #[test]
    fn known_types_decode_and_the_rest_is_refused() {
        let k = Known::new().unwrap();
        let cmd = ArmCommand {
            arm: ArmName::Left,
            vel_m_s: [0.01, 0.0],
            frame: 3,
        };
        let bytes = encode(9, 40, &cmd);
        let c = k.check(Some(ArmCommand::SCHEMA), &bytes).unwrap();
        assert_eq!((c.schema, c.seq, c.stamp_ns), ("dom.ArmCommand", 9, 40));
        assert_eq!(c.drawable, Drawable::Nothing);
        assert_eq!(c.foxglove["body"]["frame"], 3);
        assert_eq!(c.foxglove["body"]["arm"], "left");
        // the recorded form gives back the payload as sent
        let recorded = c.foxglove.to_string();
        assert_eq!(
            k.to_wire(ArmCommand::SCHEMA, recorded.as_bytes()).unwrap(),
            bytes
        );
        assert!(k.to_wire("dom.Nope", recorded.as_bytes()).is_err());
        let check = |s: Option<&str>, b: &[u8]| k.check(s, b).err().map(|e| e.kind());
        assert_eq!(check(None, &bytes), Some("no_schema"));
        assert_eq!(check(Some("dom.Nope"), &bytes), Some("unknown_schema"));
        // the encoding says one type, the payload is another: the wire decode refuses it
        assert_eq!(check(Some(Truth::SCHEMA), &bytes), Some("schema"));
        assert_eq!(check(Some(ArmCommand::SCHEMA), b"{oops"), Some("not_json"));
    }

    #[test]
    fn every_registry_type_is_known_with_a_schema() {
        let k = Known::new().unwrap();
        let names: Vec<_> = k.names().collect();
        assert_eq!(names.len(), message_types().len());
        assert!(names.contains(&"dom.SceneSpec") && names.contains(&"dom.RpcFailure"));
        for n in names {
            dom_proto::schema::foxglove_refusal(k.schema(n).unwrap()).unwrap();
        }
    }
}
