//! From the rig's samples to Foxglove messages: what a recording writes and the live bridge
//! sends, each with its topic, schema and log time.
//!
//! Per sample (decoded with the one wire decode, [`crate::known`]): the message in its
//! Foxglove form on its key, the `foxglove.SceneUpdate` that draws it (if its type is drawn),
//! and `foxglove.Log` events (phase changes, arm faults and e-stops, failed queries). The
//! first sample also gives the `foxglove.FrameTransform` placing the scene's frame.
//!
//! Log time is the run's wall-clock epoch plus the envelope's stamp (plant time, ns); the
//! epoch is the wall-clock time of arrival of the first sample minus its stamp.

use crate::foxglove::{self, Level};
use crate::known::{Checked, Known, Refusal};
use serde_json::{json, Value};
use std::collections::HashMap;

/// Topic of the liveliness channel.
pub const LIVELINESS_TOPIC: &str = "/dom/liveliness";
/// Schema of the liveliness channel's messages: `{"key": <token key>, "alive": bool}`.
pub const LIVELINESS_SCHEMA: &str = "dom.recorder.Liveliness";

/// What an output message is (the recording's channel metadata `dom.channel`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A dom message on its key, in its Foxglove form.
    Wire,
    /// A message of a Foxglove well-known schema derived from the dom messages.
    Foxglove,
    /// A liveliness token of the rig appearing or going away.
    Liveliness,
}

impl Kind {
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Wire => "wire",
            Kind::Foxglove => "foxglove",
            Kind::Liveliness => "liveliness",
        }
    }
}

/// One output message.
#[derive(Clone, Debug, PartialEq)]
pub struct Out {
    pub topic: String,
    pub kind: Kind,
    /// The schema's name ([`Transcoder::schema`] gives the schema).
    pub schema: &'static str,
    /// Wall-clock epoch of the run plus plant time, ns.
    pub log_time: u64,
    /// The JSON message.
    pub data: Vec<u8>,
}

/// The state of the conversion: the epoch, the last logged states.
pub struct Transcoder {
    known: Known,
    epoch_ns: Option<u64>,
    last_stamp_ns: u64,
    /// Per key, the last logged state (phase, arm mode, e-stop) of its messages.
    logged: HashMap<String, String>,
}

impl Transcoder {
    /// A transcoder over dom-proto's registry of message types.
    ///
    /// Fails when (never in a tested build) a message type has no Foxglove-form schema.
    pub fn new() -> Result<Transcoder, String> {
        Ok(Transcoder {
            known: Known::new()?,
            epoch_ns: None,
            last_stamp_ns: 0,
            logged: HashMap::new(),
        })
    }

    /// The JSON Schema named `name` of an output message.
    pub fn schema(&self, name: &str) -> Option<Value> {
        match name {
            foxglove::SCENE_SCHEMA => Some(foxglove::scene_update_schema()),
            foxglove::TRANSFORM_SCHEMA => Some(foxglove::frame_transform_schema()),
            foxglove::LOG_SCHEMA => Some(foxglove::log_schema()),
            foxglove::IMAGE_SCHEMA => Some(foxglove::raw_image_schema()),
            LIVELINESS_SCHEMA => Some(json!({
                "title": LIVELINESS_SCHEMA,
                "description": "A liveliness token of the rig appeared (alive) or went away",
                "type": "object",
                "properties": {"key": {"type": "string"}, "alive": {"type": "boolean"}},
                "required": ["key", "alive"],
            })),
            other => self.known.schema(other).cloned(),
        }
    }

    /// The registry of message types.
    pub fn known(&self) -> &Known {
        &self.known
    }

    /// The log time of plant time `stamp_ns` for a sample arriving at wall time `wall_ns`;
    /// the first call sets the epoch and adds the frame transform to `out`.
    fn log_time(&mut self, stamp_ns: u64, wall_ns: u64, out: &mut Vec<Out>) -> u64 {
        let epoch = match self.epoch_ns {
            Some(e) => e,
            None => {
                let e = wall_ns.saturating_sub(stamp_ns);
                self.epoch_ns = Some(e);
                out.push(Out {
                    topic: foxglove::TRANSFORM_TOPIC.into(),
                    kind: Kind::Foxglove,
                    schema: foxglove::TRANSFORM_SCHEMA,
                    log_time: e,
                    data: foxglove::frame_transform(e).to_string().into_bytes(),
                });
                e
            }
        };
        epoch.saturating_add(stamp_ns)
    }

    /// The output messages of one sample that arrived on `key` with the schema named by its
    /// encoding at wall time `wall_ns`.
    ///
    /// Fails when the sample does not pass the wire decode (nothing is output).
    pub fn sample(
        &mut self,
        key: &str,
        schema: Option<&str>,
        bytes: &[u8],
        wall_ns: u64,
    ) -> Result<Vec<Out>, Refusal> {
        let c = self.known.check(schema, bytes)?;
        let mut out = Vec::new();
        let t = self.log_time(c.stamp_ns, wall_ns, &mut out);
        self.last_stamp_ns = self.last_stamp_ns.max(c.stamp_ns);
        out.push(Out {
            topic: key.into(),
            kind: Kind::Wire,
            schema: c.schema,
            log_time: t,
            data: c.foxglove.to_string().into_bytes(),
        });
        if c.schema == <dom_proto::msg::CameraImage as dom_proto::wire::Message>::SCHEMA {
            if let Some(img) = foxglove::raw_image(t, &c.foxglove["body"]) {
                out.push(Out {
                    topic: foxglove::IMAGE_TOPIC.into(),
                    kind: Kind::Foxglove,
                    schema: foxglove::IMAGE_SCHEMA,
                    log_time: t,
                    data: img.to_string().into_bytes(),
                });
            }
        }
        if let Some(update) = foxglove::scene_update(key, t, &c.drawable) {
            out.push(Out {
                topic: foxglove::SCENE_TOPIC.into(),
                kind: Kind::Foxglove,
                schema: foxglove::SCENE_SCHEMA,
                log_time: t,
                data: update.to_string().into_bytes(),
            });
        }
        for (level, message) in self.events(key, &c) {
            out.push(Out {
                topic: foxglove::LOG_TOPIC.into(),
                kind: Kind::Foxglove,
                schema: foxglove::LOG_SCHEMA,
                log_time: t,
                data: foxglove::log(t, level, key, &message)
                    .to_string()
                    .into_bytes(),
            });
        }
        Ok(out)
    }

    /// The output messages of the liveliness token `key` appearing (`alive`) or going away,
    /// at the log time of the last plant time seen.
    pub fn liveliness(&mut self, key: &str, alive: bool, wall_ns: u64) -> Vec<Out> {
        let mut out = Vec::new();
        let t = self.log_time(self.last_stamp_ns, wall_ns, &mut out);
        out.push(Out {
            topic: LIVELINESS_TOPIC.into(),
            kind: Kind::Liveliness,
            schema: LIVELINESS_SCHEMA,
            log_time: t,
            data: json!({"key": key, "alive": alive}).to_string().into_bytes(),
        });
        out
    }

    /// The events of a message worth a log line: a regulation phase change, an arm's mode or
    /// e-stop change, a failed query.
    fn events(&mut self, key: &str, c: &Checked) -> Vec<(Level, String)> {
        let body = &c.foxglove["body"];
        let text = |v: &Value| v.as_str().unwrap_or_default().to_string();
        let (state, level, message) = match c.schema {
            "dom.RegulationStatus" => {
                let phase = text(&body["phase"]);
                let level = match phase.as_str() {
                    "failed" | "timed_out" => Level::Warning,
                    _ => Level::Info,
                };
                let msg = format!("phase {phase}: {}", text(&body["message"]));
                (phase, level, msg)
            }
            "dom.ArmState" => {
                let (arm, mode) = (text(&body["arm"]), text(&body["mode"]));
                let estop = body["estop"].as_bool().unwrap_or(false);
                let level = if mode.starts_with("fault") {
                    Level::Error
                } else if estop {
                    Level::Warning
                } else {
                    Level::Info
                };
                let state = format!("{mode} estop={estop}");
                (state.clone(), level, format!("arm {arm}: {state}"))
            }
            "dom.RpcFailure" => {
                let msg = format!("{}: {}", text(&body["kind"]), text(&body["message"]));
                return vec![(Level::Warning, msg)];
            }
            _ => return Vec::new(),
        };
        if self.logged.get(key) == Some(&state) {
            return Vec::new();
        }
        self.logged.insert(key.to_string(), state);
        vec![(level, message)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::msg::plant::{ArmState, RejectCounters};
    use dom_proto::msg::ArmMode;
    use dom_proto::scenario::ArmName;
    use dom_proto::wire::{encode, Message};
    use dom_proto::Point;

    fn arm(mode: ArmMode, estop: bool) -> ArmState {
        ArmState {
            arm: ArmName::Left,
            mode,
            estop,
            ee_px: Point::new(1.0, 2.0),
            ee_base_m: [0.0, 0.0],
            velocity_m_s: [0.0, 0.0],
            commanded_m_s: [0.0, 0.0],
            pull_limited: false,
            last_seq: Some(3),
            accepted: 0,
            rejects: RejectCounters::default(),
            last_reject: None,
        }
    }

    #[test]
    fn camera_images_are_also_written_as_foxglove_raw_images() {
        use dom_proto::msg::plant::{CameraImage, ImageEncoding};
        let mut t = Transcoder::new().unwrap();
        let k = "dom/@v1/r/plant/camera";
        let img = CameraImage {
            seq: 3,
            stamp_ns: 40,
            frame_id: "camera".into(),
            width: 2,
            height: 1,
            encoding: ImageEncoding::Rgb8,
            step: 6,
            data: vec![1, 2, 3, 4, 5, 6],
        };
        let out = t
            .sample(k, Some(CameraImage::SCHEMA), &encode(1, 40, &img), 1_000)
            .unwrap();
        let topics: Vec<_> = out.iter().map(|o| o.topic.as_str()).collect();
        assert_eq!(
            topics,
            [foxglove::TRANSFORM_TOPIC, k, foxglove::IMAGE_TOPIC]
        );
        let raw: Value = serde_json::from_slice(&out[2].data).unwrap();
        assert_eq!(raw["encoding"], "rgb8");
        assert_eq!(raw["data"], dom_proto::msg::base64::encode(&img.data));
        assert_eq!(raw["timestamp"], foxglove::time(1_000));
        for o in &out {
            let s = t.schema(o.schema).unwrap();
            dom_proto::schema::foxglove_refusal(&s).unwrap();
            let v: Value = serde_json::from_slice(&o.data).unwrap();
            dom_proto::schema::conforms(&s, &v).unwrap_or_else(|e| panic!("{}: {e}", o.topic));
        }
    }

    #[test]
    fn samples_become_foxglove_messages_on_the_run_epoch_with_events_on_change() {
        let mut t = Transcoder::new().unwrap();
        let k = "dom/@v1/r/plant/arm/left/state";
        let send = |t: &mut Transcoder, stamp, a: &ArmState, wall| {
            t.sample(k, Some(ArmState::SCHEMA), &encode(1, stamp, a), wall)
                .unwrap()
        };
        let first = send(&mut t, 500, &arm(ArmMode::Operational, false), 10_000);
        // the frame transform at the epoch, the message, the log of its state
        let topics: Vec<_> = first.iter().map(|o| o.topic.as_str()).collect();
        assert_eq!(topics, [foxglove::TRANSFORM_TOPIC, k, foxglove::LOG_TOPIC]);
        assert_eq!(first[0].log_time, 9_500);
        assert_eq!(first[1].log_time, 10_000);
        // the same state again: no event; a fault: an error event at epoch + stamp
        let same = send(&mut t, 600, &arm(ArmMode::Operational, false), 99_999);
        assert_eq!(same.len(), 1);
        assert_eq!(same[0].log_time, 10_100);
        let fault = arm(
            ArmMode::Fault(dom_proto::msg::FaultCode::CommandTimeout),
            false,
        );
        let f = send(&mut t, 700, &fault, 0);
        let log: Value = serde_json::from_slice(&f[1].data).unwrap();
        assert_eq!(log["level"], Level::Error as u8);
        assert_eq!(
            log["message"],
            "arm left: fault:command_timeout estop=false"
        );
        assert_eq!(log["timestamp"], foxglove::time(10_200));
        for o in first.iter().chain(&f) {
            let s = t.schema(o.schema).unwrap();
            dom_proto::schema::foxglove_refusal(&s).unwrap();
            let v: Value = serde_json::from_slice(&o.data).unwrap();
            dom_proto::schema::conforms(&s, &v).unwrap_or_else(|e| panic!("{}: {e}", o.topic));
        }
        let l = t.liveliness("dom/@v1/r/@alive/plant", true, 5);
        assert_eq!((l.len(), l[0].log_time), (1, 10_200));
        assert!(t.sample(k, Some(ArmState::SCHEMA), b"{", 0).is_err());
    }
}
