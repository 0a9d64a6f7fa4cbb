//! The one encode/decode pair of every message on the wire.
//!
//! Each payload is a JSON object (so any Zenoh client — REST, a script, the dashboard — can
//! read it), an [`Envelope`] around the message body:
//!
//! ```json
//! {"v": 1, "schema": "dom.VelocityCommand", "seq": 42, "stamp_ns": 1680000000, "body": {…}}
//! ```
//!
//! [`decode`] checks, in this order: the bytes are JSON; the schema version is
//! [`SCHEMA_VERSION`]; the schema name is the expected one; the body has the right shape; and
//! the body passes [`Message::validate`] (finite numbers, consistent sizes). Any failure is a
//! typed [`DecodeError`]; nothing panics on bad bytes.
//!
//! ```
//! use dom_proto::wire::{decode, encode, Message};
//! use dom_proto::msg::VelocityCommand;
//! let cmd = VelocityCommand::zero(&[dom_proto::scenario::ArmName::Left]);
//! let bytes = encode(7, 1_000, &cmd);
//! let env = decode::<VelocityCommand>(&bytes).unwrap();
//! assert_eq!((env.seq, env.stamp_ns), (7, 1_000));
//! assert!(decode::<VelocityCommand>(b"{not json").is_err());
//! ```

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// Version of every message schema; a payload with another version is refused.
pub const SCHEMA_VERSION: u32 = 1;

/// The JSON encoding's MIME type, as set on every Zenoh sample.
pub const MIME_JSON: &str = "application/json";

/// A wire message type.
pub trait Message: Serialize + DeserializeOwned {
    /// Schema name, also put in the Zenoh encoding (`application/json;<SCHEMA>`).
    const SCHEMA: &'static str;
    /// Checks what the type system cannot: finite numbers, consistent lengths, sane ranges.
    fn validate(&self) -> Result<(), Invalid> {
        Ok(())
    }
}

/// What is wrong with a decoded body.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct Invalid {
    pub field: String,
    pub reason: String,
}

impl Invalid {
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Invalid {
        Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Checks that a number is finite.
pub fn check_finite(field: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Invalid::new(field, format!("{v} is not a finite number")))
    }
}

/// Checks that every number of a slice is finite.
pub fn check_all_finite(field: &str, vs: &[f64]) -> Result<(), Invalid> {
    match vs.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(Invalid::new(format!("{field}[{i}]"), "not a finite number")),
        None => Ok(()),
    }
}

/// Checks that a point is finite and within ±[`crate::geom::MAX_COORD_PX`].
pub fn check_point(field: &str, p: crate::Point) -> Result<(), Invalid> {
    if !p.is_finite() {
        Err(Invalid::new(field, "point is not finite"))
    } else if !p.in_range() {
        Err(Invalid::new(
            field,
            format!(
                "point [{}, {}] is beyond ±{} px",
                p.x,
                p.y,
                crate::geom::MAX_COORD_PX
            ),
        ))
    } else {
        Ok(())
    }
}

/// Why a payload was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("payload is not a dom JSON envelope: {0}")]
    NotJson(String),
    #[error("schema version {got} is not supported (this build speaks {SCHEMA_VERSION})")]
    Version { got: u32 },
    #[error("payload has schema {got:?}, expected {expected:?}")]
    Schema { got: String, expected: &'static str },
    #[error("{schema} body does not decode: {reason}")]
    Body {
        schema: &'static str,
        reason: String,
    },
    #[error("{schema} body is invalid: {invalid}")]
    Invalid {
        schema: &'static str,
        invalid: Invalid,
    },
}

impl DecodeError {
    /// A short stable label for counting rejections by kind.
    pub fn kind(&self) -> &'static str {
        match self {
            DecodeError::NotJson(_) => "not_json",
            DecodeError::Version { .. } => "version",
            DecodeError::Schema { .. } => "schema",
            DecodeError::Body { .. } => "body",
            DecodeError::Invalid { .. } => "invalid",
        }
    }
}

/// A decoded message with its sequence number and stamp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope<T> {
    /// Schema version ([`SCHEMA_VERSION`]).
    pub v: u32,
    /// Schema name ([`Message::SCHEMA`]).
    pub schema: String,
    /// Sequence number of the sender, strictly increasing per key.
    pub seq: u64,
    /// Sim time (lockstep) or time since the run started (realtime), ns.
    pub stamp_ns: u64,
    pub body: T,
}

#[derive(Serialize)]
struct EnvelopeRef<'a, T> {
    v: u32,
    schema: &'static str,
    seq: u64,
    stamp_ns: u64,
    body: &'a T,
}

#[derive(Deserialize)]
struct Header {
    v: u32,
    schema: String,
    seq: u64,
    stamp_ns: u64,
    body: serde_json::Value,
}

/// Encodes a message. Serialising our own message types cannot fail (no maps with non-string
/// keys); a non-finite float is written as `null` and so refused by every decoder, which is
/// why senders validate before sending.
pub fn encode<T: Message>(seq: u64, stamp_ns: u64, body: &T) -> Vec<u8> {
    serde_json::to_vec(&EnvelopeRef {
        v: SCHEMA_VERSION,
        schema: T::SCHEMA,
        seq,
        stamp_ns,
        body,
    })
    .expect("dom messages always serialise to JSON")
}

/// Decodes and validates a message of type `T`.
pub fn decode<T: Message>(bytes: &[u8]) -> Result<Envelope<T>, DecodeError> {
    let h: Header =
        serde_json::from_slice(bytes).map_err(|e| DecodeError::NotJson(e.to_string()))?;
    if h.v != SCHEMA_VERSION {
        return Err(DecodeError::Version { got: h.v });
    }
    if h.schema != T::SCHEMA {
        return Err(DecodeError::Schema {
            got: h.schema,
            expected: T::SCHEMA,
        });
    }
    let body: T = serde_json::from_value(h.body).map_err(|e| DecodeError::Body {
        schema: T::SCHEMA,
        reason: e.to_string(),
    })?;
    body.validate().map_err(|invalid| DecodeError::Invalid {
        schema: T::SCHEMA,
        invalid,
    })?;
    Ok(Envelope {
        v: h.v,
        schema: h.schema,
        seq: h.seq,
        stamp_ns: h.stamp_ns,
        body,
    })
}

/// Tracks the last accepted sequence number of one stream and refuses stale or repeated ones.
#[derive(Clone, Debug, Default)]
pub struct SeqGuard {
    last: Option<u64>,
}

impl SeqGuard {
    /// Accepts `seq` if it is newer than every accepted one.
    pub fn accept(&mut self, seq: u64) -> bool {
        match self.last {
            Some(l) if seq <= l => false,
            _ => {
                self.last = Some(seq);
                true
            }
        }
    }
    /// Forget the stream (e.g. after the sender restarted and announced it).
    pub fn reset(&mut self) {
        self.last = None;
    }
    pub fn last(&self) -> Option<u64> {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{ArmCommand, VelocityCommand};
    use crate::scenario::ArmName;

    fn cmd(v: [f64; 2]) -> ArmCommand {
        ArmCommand {
            arm: ArmName::Left,
            vel_m_s: v,
            frame: 0,
        }
    }

    #[test]
    fn round_trip() {
        let c = cmd([0.01, -0.02]);
        let env = decode::<ArmCommand>(&encode(3, 99, &c)).unwrap();
        assert_eq!(env.body, c);
        assert_eq!((env.v, env.seq, env.stamp_ns), (SCHEMA_VERSION, 3, 99));
        assert_eq!(env.schema, ArmCommand::SCHEMA);
    }

    #[test]
    fn every_kind_of_bad_payload_is_refused() {
        let good = String::from_utf8(encode(1, 2, &cmd([0.0, 0.0]))).unwrap();
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (b"".to_vec(), "not_json"),
            (good.as_bytes()[..good.len() / 2].to_vec(), "not_json"),
            (vec![0xff, 0xfe, 0x00], "not_json"),
            (good.replace("\"v\":1", "\"v\":2").into_bytes(), "version"),
            (
                good.replace("dom.ArmCommand", "dom.Other").into_bytes(),
                "schema",
            ),
            (good.replace("\"left\"", "\"middle\"").into_bytes(), "body"),
            (good.replace("[0.0,0.0]", "[0.0]").into_bytes(), "body"),
            (good.replace("[0.0,0.0]", "[null,0.0]").into_bytes(), "body"),
            (
                good.replace("[0.0,0.0]", "[1e400,0.0]").into_bytes(),
                "not_json",
            ),
            (
                good.replace("[0.0,0.0]", "[50.0,0.0]").into_bytes(),
                "invalid",
            ),
        ];
        for (bytes, kind) in cases {
            let e = decode::<ArmCommand>(&bytes).expect_err(&String::from_utf8_lossy(&bytes));
            assert_eq!(e.kind(), kind, "{e}");
        }
        // a NaN written by a careless sender arrives as null and is refused
        let nan = encode(1, 2, &cmd([f64::NAN, 0.0]));
        assert!(decode::<ArmCommand>(&nan).is_err());
        let mut twice = VelocityCommand::zero(&[ArmName::Left, ArmName::Left]);
        twice.hold = false;
        assert_eq!(
            decode::<VelocityCommand>(&encode(1, 1, &twice))
                .unwrap_err()
                .kind(),
            "invalid"
        );
    }

    #[test]
    fn seq_guard_refuses_stale_and_repeated() {
        let mut g = SeqGuard::default();
        assert!(g.accept(5));
        assert!(!g.accept(5));
        assert!(!g.accept(4));
        assert!(g.accept(6));
        g.reset();
        assert!(g.accept(1));
    }
}
