//! Reading a recording back: `dom replay FILE [--speed X]` publishes every wire message of an
//! MCAP file written by [`crate::writer`] on its key, with its original payload (converted
//! back from the recorded Foxglove form, [`crate::known::Known::to_wire`]) and encoding, in
//! file order, paced by the log times (the run's epoch plus plant time) divided by the speed;
//! liveliness tokens recorded for the rig are declared and undeclared at the same points, so a
//! dashboard watching the replay sees the services of the original run.

use crate::known::Known;
use crate::writer::{CHANNEL_KIND, LIVELINESS_TOPIC};
use dom_proto::wire::MIME_JSON;
use dom_runtime::Shutdown;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::time::Duration;
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::Session;

/// Why a replay failed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a readable MCAP file: {source}")]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("speed must be a positive number or 0 (as fast as possible), got {0}")]
    BadSpeed(f64),
    #[error("zenoh: {0}")]
    Zenoh(#[source] zenoh::Error),
    #[error("{path}: a message on {topic} is not its type's recorded form: {reason}")]
    NotWire {
        path: PathBuf,
        topic: String,
        reason: String,
    },
    #[error("the message types have no schemas: {0}")]
    Schema(String),
}

/// How to replay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayOptions {
    /// Plant seconds per wall second (1: as recorded); 0 publishes as fast as possible.
    pub speed: f64,
}

/// What a replay published.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ReplaySummary {
    /// Messages published, per key.
    pub per_key: BTreeMap<String, u64>,
    pub messages: u64,
    /// Liveliness events replayed.
    pub liveliness_events: u64,
    /// The replay was stopped before the end of the file.
    pub stopped_early: bool,
}

/// The recording's wire messages, in file order: `(key, schema name, log time ns, payload)`.
pub type WireMessage = (String, String, u64, Vec<u8>);

/// The rig the recorder of `path` ran on (from the `dom.recording` metadata written when the
/// file was finished); `None` for a file without it.
pub fn recorded_rig(path: &Path) -> Result<Option<String>, ReplayError> {
    let buf = std::fs::read(path).map_err(|source| ReplayError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mcap_err = |source| ReplayError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let Some(summary) = mcap::Summary::read(&buf).map_err(mcap_err)? else {
        return Ok(None);
    };
    for idx in &summary.metadata_indexes {
        if idx.name == crate::writer::RECORDING_METADATA {
            let m = mcap::read::metadata(&buf, idx).map_err(mcap_err)?;
            return Ok(m.metadata.get("rig").cloned());
        }
    }
    Ok(None)
}

/// Reads every wire message of `path` (for tests and tools), as its wire payload.
///
/// Fails when the file cannot be read, is not MCAP, or holds a wire message that does not
/// convert back to its type's payload.
pub fn read_wire_messages(path: &Path) -> Result<Vec<WireMessage>, ReplayError> {
    let buf = std::fs::read(path).map_err(|source| ReplayError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let stream = mcap::MessageStream::new(&buf).map_err(|source| ReplayError::Mcap {
        path: path.to_path_buf(),
        source,
    })?;
    let known = Known::new().map_err(ReplayError::Schema)?;
    let mut out = Vec::new();
    for m in stream {
        let m = m.map_err(|source| ReplayError::Mcap {
            path: path.to_path_buf(),
            source,
        })?;
        if m.channel.metadata.get(CHANNEL_KIND).map(String::as_str) == Some("wire") {
            let (schema, data) = wire_payload(&known, path, &m)?;
            out.push((m.channel.topic.clone(), schema, m.log_time, data));
        }
    }
    Ok(out)
}

/// Publishes the recording at `path` on `session` until it ends or `shutdown` fires.
///
/// Fails when the file cannot be read or is not MCAP, or a publication fails.
pub async fn replay(
    session: &Session,
    path: &Path,
    opts: ReplayOptions,
    shutdown: &Shutdown,
) -> Result<ReplaySummary, ReplayError> {
    if !(opts.speed.is_finite() && opts.speed >= 0.0) {
        return Err(ReplayError::BadSpeed(opts.speed));
    }
    let buf = std::fs::read(path).map_err(|source| ReplayError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mcap_err = |source| ReplayError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let stream = mcap::MessageStream::new(&buf).map_err(mcap_err)?;
    let known = Known::new().map_err(ReplayError::Schema)?;
    let mut summary = ReplaySummary::default();
    let mut tokens: HashMap<String, LivelinessToken> = HashMap::new();
    let start = tokio::time::Instant::now();
    let mut t0: Option<u64> = None;
    for m in stream {
        if shutdown.is_triggered() {
            summary.stopped_early = true;
            break;
        }
        let m = m.map_err(mcap_err)?;
        let kind = m.channel.metadata.get(CHANNEL_KIND).map(String::as_str);
        if opts.speed > 0.0 && kind == Some("wire") {
            let t0 = *t0.get_or_insert(m.log_time);
            let due =
                Duration::from_secs_f64(m.log_time.saturating_sub(t0) as f64 * 1e-9 / opts.speed);
            tokio::select! {
                _ = tokio::time::sleep_until(start + due) => {}
                _ = shutdown.wait() => { summary.stopped_early = true; break; }
            }
        }
        match kind {
            Some("wire") => {
                let (schema, data) = wire_payload(&known, path, &m)?;
                let enc = Encoding::from(MIME_JSON).with_schema(schema);
                session
                    .put(m.channel.topic.as_str(), data)
                    .encoding(enc)
                    .await
                    .map_err(ReplayError::Zenoh)?;
                summary.messages += 1;
                *summary.per_key.entry(m.channel.topic.clone()).or_insert(0) += 1;
            }
            Some("liveliness") if m.channel.topic == LIVELINESS_TOPIC => {
                let Ok(ev) = serde_json::from_slice::<serde_json::Value>(&m.data) else {
                    continue;
                };
                let (Some(key), Some(alive)) = (ev["key"].as_str(), ev["alive"].as_bool()) else {
                    continue;
                };
                summary.liveliness_events += 1;
                if alive {
                    if !tokens.contains_key(key) {
                        let t = session
                            .liveliness()
                            .declare_token(key)
                            .await
                            .map_err(ReplayError::Zenoh)?;
                        tokens.insert(key.to_string(), t);
                    }
                } else if let Some(t) = tokens.remove(key) {
                    let _ = t.undeclare().await;
                }
            }
            _ => {}
        }
    }
    for (_, t) in tokens {
        let _ = t.undeclare().await;
    }
    Ok(summary)
}

/// The schema name of a wire channel's message and its wire payload (the Foxglove form the
/// recording holds, converted back). Fails with [`ReplayError::NotWire`] naming the file and
/// the topic when the message does not convert.
fn wire_payload(
    known: &Known,
    path: &std::path::Path,
    m: &mcap::Message,
) -> Result<(String, Vec<u8>), ReplayError> {
    let schema = m
        .channel
        .schema
        .as_ref()
        .map(|s| s.name.clone())
        .unwrap_or_default();
    let data = known
        .to_wire(&schema, &m.data)
        .map_err(|reason| ReplayError::NotWire {
            path: path.to_path_buf(),
            topic: m.channel.topic.clone(),
            reason,
        })?;
    Ok((schema, data))
}
