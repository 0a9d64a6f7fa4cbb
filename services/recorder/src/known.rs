//! The message types the recorder knows: every [`Message`] of dom-proto and dom-runtime, each
//! decoded with the one `dom_proto::wire::decode` before it is written.
//!
//! A sample is identified by the schema name of its Zenoh encoding
//! (`application/json;<schema>`, set by every dom publisher). Unknown schema names and
//! payloads that do not decode are refused and counted, never written: every message in a
//! recording passed the same validation a service applies.

use dom_proto::msg::plant::{ClearFaultRequest, EstopRequest, PlantReply};
use dom_proto::msg::{
    ActuationReport, ArmCommand, ArmState, ControlReply, ControlRequest, EePathPlan, Observation,
    PathSetRequest, PerceptionState, PivotPlanReply, PivotPlanRequest, RegulationStatus, SceneSpec,
    TargetReply, TargetRequest, TaskPlan, Truth, VelocityCommand,
};
use dom_proto::wire::{decode, DecodeError, Envelope, Message};
use dom_runtime::RpcFailure;
use serde_json::Value;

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

/// A sample that decoded.
#[derive(Clone, Debug, PartialEq)]
pub struct Checked {
    /// The schema name (a dom-proto `Message::SCHEMA`).
    pub schema: &'static str,
    /// The envelope's sequence number.
    pub seq: u64,
    /// The envelope's stamp: plant time, ns.
    pub stamp_ns: u64,
    /// The body, when the recorder draws this type.
    pub drawable: Drawable,
    /// The whole envelope as a JSON value, when asked for (to infer the type's JSON schema).
    pub value: Option<Value>,
}

fn checked<T: Message>(
    env: Envelope<T>,
    want_value: bool,
    draw: impl FnOnce(T) -> Drawable,
) -> Checked {
    // serialising a decoded dom message to a JSON value cannot fail (string keys only)
    let value = if want_value {
        serde_json::to_value(&env).ok()
    } else {
        None
    };
    Checked {
        schema: T::SCHEMA,
        seq: env.seq,
        stamp_ns: env.stamp_ns,
        value,
        drawable: draw(env.body),
    }
}

fn plain<T: Message>(bytes: &[u8], want_value: bool) -> Result<Checked, Refusal> {
    Ok(checked(decode::<T>(bytes)?, want_value, |_| {
        Drawable::Nothing
    }))
}

type CheckFn = fn(&[u8], bool) -> Result<Checked, Refusal>;

fn scene(b: &[u8], w: bool) -> Result<Checked, Refusal> {
    Ok(checked(decode::<SceneSpec>(b)?, w, Drawable::Scene))
}
fn plan(b: &[u8], w: bool) -> Result<Checked, Refusal> {
    Ok(checked(decode::<TaskPlan>(b)?, w, |p| {
        Drawable::Plan(Box::new(p))
    }))
}
fn observation(b: &[u8], w: bool) -> Result<Checked, Refusal> {
    Ok(checked(decode::<Observation>(b)?, w, Drawable::Observation))
}
fn perception(b: &[u8], w: bool) -> Result<Checked, Refusal> {
    Ok(checked(decode::<PerceptionState>(b)?, w, |p| {
        Drawable::Perception(Box::new(p))
    }))
}

fn ee_path(b: &[u8], w: bool) -> Result<Checked, Refusal> {
    Ok(checked(decode::<EePathPlan>(b)?, w, Drawable::EePath))
}

/// Every known schema and its check.
const KNOWN: &[(&str, CheckFn)] = &[
    (SceneSpec::SCHEMA, scene),
    (TaskPlan::SCHEMA, plan),
    (Observation::SCHEMA, observation),
    (PerceptionState::SCHEMA, perception),
    (EePathPlan::SCHEMA, ee_path),
    (ArmState::SCHEMA, plain::<ArmState>),
    (Truth::SCHEMA, plain::<Truth>),
    (ArmCommand::SCHEMA, plain::<ArmCommand>),
    (VelocityCommand::SCHEMA, plain::<VelocityCommand>),
    (RegulationStatus::SCHEMA, plain::<RegulationStatus>),
    (ActuationReport::SCHEMA, plain::<ActuationReport>),
    (TargetRequest::SCHEMA, plain::<TargetRequest>),
    (TargetReply::SCHEMA, plain::<TargetReply>),
    (PivotPlanRequest::SCHEMA, plain::<PivotPlanRequest>),
    (PivotPlanReply::SCHEMA, plain::<PivotPlanReply>),
    (PathSetRequest::SCHEMA, plain::<PathSetRequest>),
    (ControlRequest::SCHEMA, plain::<ControlRequest>),
    (ControlReply::SCHEMA, plain::<ControlReply>),
    (EstopRequest::SCHEMA, plain::<EstopRequest>),
    (ClearFaultRequest::SCHEMA, plain::<ClearFaultRequest>),
    (PlantReply::SCHEMA, plain::<PlantReply>),
    (RpcFailure::SCHEMA, plain::<RpcFailure>),
];

/// The schema names the recorder accepts.
pub fn known_schemas() -> impl Iterator<Item = &'static str> {
    KNOWN.iter().map(|(s, _)| *s)
}

/// Decodes `bytes` as the message type named `schema` (from the sample's encoding) with the
/// one wire decode; `want_value` also returns the envelope as a JSON value.
///
/// Fails when the schema is missing or unknown, or the payload does not decode or validate.
pub fn check(schema: Option<&str>, bytes: &[u8], want_value: bool) -> Result<Checked, Refusal> {
    let schema = schema.ok_or(Refusal::NoSchema)?;
    let (_, f) = KNOWN
        .iter()
        .find(|(s, _)| *s == schema)
        .ok_or_else(|| Refusal::UnknownSchema(schema.to_string()))?;
    f(bytes, want_value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::scenario::ArmName;
    use dom_proto::wire::encode;

    #[test]
    fn known_types_decode_and_the_rest_is_refused() {
        let cmd = ArmCommand {
            arm: ArmName::Left,
            vel_m_s: [0.01, 0.0],
            frame: 3,
        };
        let bytes = encode(9, 40, &cmd);
        let c = check(Some(ArmCommand::SCHEMA), &bytes, true).unwrap();
        assert_eq!((c.schema, c.seq, c.stamp_ns), ("dom.ArmCommand", 9, 40));
        assert_eq!(c.drawable, Drawable::Nothing);
        assert_eq!(c.value.unwrap()["body"]["frame"], 3);
        assert_eq!(check(None, &bytes, false).unwrap_err().kind(), "no_schema");
        assert_eq!(
            check(Some("dom.Nope"), &bytes, false).unwrap_err().kind(),
            "unknown_schema"
        );
        // the encoding says one type, the payload is another: the wire decode refuses it
        assert_eq!(
            check(Some(Truth::SCHEMA), &bytes, false)
                .unwrap_err()
                .kind(),
            "schema"
        );
        assert_eq!(
            check(Some(ArmCommand::SCHEMA), b"{oops", false)
                .unwrap_err()
                .kind(),
            "not_json"
        );
    }

    #[test]
    fn every_schema_name_is_listed_once() {
        let mut names: Vec<_> = known_schemas().collect();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n);
        assert!(names.contains(&"dom.SceneSpec"));
    }
}
