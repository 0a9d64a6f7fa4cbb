//! The MCAP file of a recording.
//!
//! * one channel per Zenoh key (topic = the key, message encoding `json`): each message in
//!   its Foxglove form (points `{x, y}`, enums strings, empty options left out; see
//!   [`dom_proto::schema`]), under its type's schema generated from the Rust type (encoding
//!   `jsonschema`, named by the type: `dom.TaskPlan`, …); channel metadata
//!   `dom.channel = wire`. [`crate::known::Known::to_wire`] gives back the payload as sent;
//! * [`crate::foxglove::SCENE_TOPIC`] with `foxglove.SceneUpdate` messages derived from the
//!   drawn types, [`crate::foxglove::TRANSFORM_TOPIC`] with the `foxglove.FrameTransform`
//!   placing their frame, and [`crate::foxglove::LOG_TOPIC`] with `foxglove.Log` events
//!   (phase changes, arm faults and e-stops, failed queries) (`dom.channel = foxglove`);
//! * [`LIVELINESS_TOPIC`]: the rig's liveliness tokens appearing and going away
//!   (`dom.channel = liveliness`), so a replay can announce the same services;
//! * zstd-compressed chunks, message and chunk indexes, statistics and a summary;
//!   a metadata record `dom.recording` with the refusal counts.
//!
//! Log time is the run's wall-clock epoch plus the envelope's stamp (plant time, ns), so the
//! timeline shows the date of the run and its messages in plant-time order; the epoch is the
//! wall-clock time of arrival of the first recorded sample minus its stamp. Publish time is
//! the wall-clock time of arrival (ns since the Unix epoch). Plant time stays the envelope's
//! `stamp_ns` field. The file is valid once [`Recording::finish`] ran; a
//! chunk is closed at least every [`FLUSH_EVERY`] so that a killed process loses at most that
//! much of the run.

use crate::foxglove;
use crate::known::Refusal;
use crate::transcode::{Kind, Out, Transcoder};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

pub use crate::transcode::{LIVELINESS_SCHEMA, LIVELINESS_TOPIC};
/// Channel metadata key telling what a channel holds (`wire`, `foxglove`, `liveliness`).
pub const CHANNEL_KIND: &str = "dom.channel";
/// Name of the recording's metadata record.
pub const RECORDING_METADATA: &str = "dom.recording";
/// Longest wall time between two closed chunks.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// Why a recording cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create {path}: {source}")]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("writing the MCAP file: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("the recording has more than 65535 channels")]
    TooManyChannels,
    #[error("a message type has no Foxglove-form schema: {0}")]
    Schema(String),
}

/// What a finished recording holds.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RecordSummary {
    /// Messages written on wire channels (the dom keys).
    pub messages: u64,
    /// Messages per key.
    pub per_key: BTreeMap<String, u64>,
    /// Derived `foxglove.SceneUpdate` messages.
    pub scene_updates: u64,
    /// Derived `foxglove.Log` events.
    pub log_events: u64,
    /// Liveliness events.
    pub liveliness_events: u64,
    /// Samples refused, by kind (`unknown_schema`, `not_json`, …).
    pub refused: BTreeMap<String, u64>,
}

/// Whether a sample was written.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Recorded,
    Refused(Refusal),
}

struct Channel {
    id: u16,
    sequence: u32,
}

/// An MCAP recording being written.
pub struct Recording<W: Write + Seek> {
    w: Writer<W>,
    schemas: HashMap<&'static str, u16>,
    channels: HashMap<String, Channel>,
    summary: RecordSummary,
    last_flush: Instant,
    transcoder: Transcoder,
}

impl Recording<BufWriter<File>> {
    /// Creates (or truncates) the file at `path`, creating its directory.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let io = |source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        Recording::new(BufWriter::new(File::create(path).map_err(io)?))
    }
}

impl<W: Write + Seek> Recording<W> {
    /// Starts a recording on `w` (zstd chunks, single-threaded compression).
    ///
    /// Fails when `w` cannot be written, or (never in a tested build) a message type has no
    /// Foxglove-form schema.
    pub fn new(w: W) -> Result<Self, RecordError> {
        let transcoder = Transcoder::new().map_err(RecordError::Schema)?;
        let w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_threads(0)
            .library(format!("dom-recorder {}", env!("CARGO_PKG_VERSION")))
            .create(w)?;
        Ok(Recording {
            w,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            summary: RecordSummary::default(),
            transcoder,
            last_flush: Instant::now(),
        })
    }

    fn channel(
        &mut self,
        topic: &str,
        schema_id: u16,
        kind: &str,
    ) -> Result<&mut Channel, RecordError> {
        if !self.channels.contains_key(topic) {
            let meta = BTreeMap::from([(CHANNEL_KIND.to_string(), kind.to_string())]);
            let id = self.w.add_channel(schema_id, topic, "json", &meta)?;
            self.channels
                .insert(topic.to_string(), Channel { id, sequence: 0 });
        }
        self.channels
            .get_mut(topic)
            .ok_or(RecordError::TooManyChannels)
    }

    fn write(
        &mut self,
        topic: &str,
        schema_id: u16,
        kind: &str,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let ch = self.channel(topic, schema_id, kind)?;
        ch.sequence = ch.sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id: ch.id,
            sequence: ch.sequence,
            log_time,
            publish_time,
        };
        self.w.write_to_known_channel(&header, data)?;
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.w.flush()?;
            self.last_flush = Instant::now();
        }
        Ok(())
    }

    /// Records one sample that arrived on `key` with the schema named by its encoding, at
    /// wall time `publish_time_ns`, with what it derives ([`crate::transcode`]). A sample that
    /// does not pass the wire decode is refused and counted (the result says so); errors are
    /// I/O errors of the file only.
    pub fn record(
        &mut self,
        key: &str,
        schema_name: Option<&str>,
        bytes: &[u8],
        publish_time_ns: u64,
    ) -> Result<Outcome, RecordError> {
        let outs = match self
            .transcoder
            .sample(key, schema_name, bytes, publish_time_ns)
        {
            Ok(o) => o,
            Err(r) => {
                *self
                    .summary
                    .refused
                    .entry(r.kind().to_string())
                    .or_insert(0) += 1;
                return Ok(Outcome::Refused(r));
            }
        };
        for o in outs {
            match (o.kind, o.topic.as_str()) {
                (Kind::Wire, _) => {
                    self.summary.messages += 1;
                    *self.summary.per_key.entry(o.topic.clone()).or_insert(0) += 1;
                }
                (_, foxglove::SCENE_TOPIC) => self.summary.scene_updates += 1,
                (_, foxglove::LOG_TOPIC) => self.summary.log_events += 1,
                _ => {}
            }
            self.write_out(o, publish_time_ns)?;
        }
        Ok(Outcome::Recorded)
    }

    fn write_out(&mut self, o: Out, publish_time_ns: u64) -> Result<(), RecordError> {
        let schema_id = match self.schemas.get(o.schema) {
            Some(&id) => id,
            None => {
                let s = self.transcoder.schema(o.schema).unwrap_or_default();
                let id = self
                    .w
                    .add_schema(o.schema, "jsonschema", s.to_string().as_bytes())?;
                self.schemas.insert(o.schema, id);
                id
            }
        };
        self.write(
            &o.topic,
            schema_id,
            o.kind.as_str(),
            o.log_time,
            publish_time_ns,
            &o.data,
        )
    }

    /// Records that the liveliness token `key` appeared (`alive`) or went away, at the log
    /// time of the last recorded plant time.
    pub fn record_liveliness(
        &mut self,
        key: &str,
        alive: bool,
        publish_time_ns: u64,
    ) -> Result<(), RecordError> {
        for o in self.transcoder.liveliness(key, alive, publish_time_ns) {
            if o.kind == Kind::Liveliness {
                self.summary.liveliness_events += 1;
            }
            self.write_out(o, publish_time_ns)?;
        }
        Ok(())
    }

    /// What was written so far.
    pub fn summary(&self) -> &RecordSummary {
        &self.summary
    }

    /// Writes the metadata record `dom.recording` (the recorder's `rig`, the refusal counts,
    /// the schema version), the last chunk, the indexes, the summary and the footer.
    pub fn finish(mut self, rig: &str) -> Result<RecordSummary, RecordError> {
        let refused = serde_json::to_string(&self.summary.refused).unwrap_or_default();
        self.w.write_metadata(&Metadata {
            name: RECORDING_METADATA.into(),
            metadata: BTreeMap::from([
                ("rig".to_string(), rig.to_string()),
                ("refused".to_string(), refused),
                (
                    "schema_version".to_string(),
                    dom_proto::wire::SCHEMA_VERSION.to_string(),
                ),
            ]),
        })?;
        self.w.finish()?;
        let mut inner = self.w.into_inner();
        inner.flush().map_err(mcap::McapError::from)?;
        Ok(self.summary)
    }
}

/// Wall-clock time now, ns since the Unix epoch (0 if the clock is before it).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::msg::{ArmCommand, SceneSpec};
    use dom_proto::scenario::ArmName;
    use dom_proto::wire::{encode, Message};
    use serde_json::{json, Value};
    use std::io::Cursor;

    #[test]
    fn a_recording_reads_back_with_schemas_counts_and_a_summary() {
        let mut r = Recording::new(Cursor::new(Vec::new())).unwrap();
        let cmd = |f| ArmCommand {
            arm: ArmName::Left,
            vel_m_s: [0.0, 0.0],
            frame: f,
        };
        for f in 0..5 {
            let o = r
                .record(
                    "dom/@v1/t/a",
                    Some(ArmCommand::SCHEMA),
                    &encode(f, f * 10, &cmd(f)),
                    1,
                )
                .unwrap();
            assert_eq!(o, Outcome::Recorded);
        }
        let scene = SceneSpec {
            width: 10.0,
            height: 10.0,
            obstacles: vec![],
        };
        r.record(
            "dom/@v1/t/s",
            Some(SceneSpec::SCHEMA),
            &encode(1, 0, &scene),
            2,
        )
        .unwrap();
        let refused = r
            .record("dom/@v1/t/a", Some(ArmCommand::SCHEMA), b"nope", 3)
            .unwrap();
        assert!(matches!(refused, Outcome::Refused(_)));
        r.record_liveliness("dom/@v1/t/@alive/plant", true, 4)
            .unwrap();
        let s = r.summary().clone();
        assert_eq!(
            (s.messages, s.scene_updates, s.liveliness_events),
            (6, 1, 1)
        );
        assert_eq!(s.refused.get("not_json"), Some(&1));
        let mut w = r.w;
        w.finish().unwrap();
        let buf = w.into_inner().into_inner();
        let summary = mcap::Summary::read(&buf)
            .unwrap()
            .expect("a summary section");
        let stats = summary.stats.expect("statistics");
        // + the frame transform written with the first message
        assert_eq!(stats.message_count, 9);
        assert_eq!(summary.channels.len(), 5);
        for ch in summary.channels.values() {
            let sc = ch.schema.as_ref().expect("every channel has a schema");
            assert_eq!(sc.encoding, "jsonschema");
            let schema: Value = serde_json::from_slice(&sc.data).unwrap();
            crate::schema::foxglove_refusal(&schema).unwrap_or_else(|e| panic!("{}: {e}", sc.name));
        }
        let msgs: Vec<_> = mcap::MessageStream::new(&buf)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(msgs.len(), 9);
        assert_eq!(msgs[0].channel.topic, foxglove::TRANSFORM_TOPIC);
        for m in &msgs {
            let schema: Value =
                serde_json::from_slice(&m.channel.schema.as_ref().unwrap().data).unwrap();
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            crate::schema::conforms(&schema, &v)
                .unwrap_or_else(|e| panic!("{}: {e}", m.channel.topic));
        }
        // log time: the epoch (first arrival 1 ns − stamp 0) plus the stamp (40 ns)
        assert_eq!(msgs[5].log_time, 41);
        assert_eq!(msgs[5].channel.topic, "dom/@v1/t/a");
        let v: Value = serde_json::from_slice(&msgs[5].data).unwrap();
        assert_eq!(v["stamp_ns"], 40);
        assert_eq!(v["body"]["vel_m_s"], json!([0.0, 0.0]));
    }
}
