//! `dom serve recorder`: every message under `dom/@v1/**` (every rig) and the liveliness
//! tokens of the node's own rig, into one MCAP file, finished cleanly when `shutdown` fires
//! (end of a `dom run`, SIGINT / SIGTERM of `dom serve recorder`).
//!
//! Samples are handed from Zenoh's callback to a writer thread through an unbounded queue, so
//! recording never makes a publisher wait (in a lockstep run the loop goes as fast as without
//! it); the writer decodes each sample with the one wire decode, writes it, and on shutdown
//! drains the queue before it finishes the file: a sample published before the shutdown is in
//! the file.

use crate::writer::{wall_ns, RecordError, RecordSummary, Recording};
use dom_proto::keys::{Keys, Service};
use dom_runtime::{Node, RuntimeError, ServeError, Shutdown};
use std::path::PathBuf;
use std::sync::mpsc;
use zenoh::sample::SampleKind;

/// Where and what to record.
#[derive(Clone, Debug)]
pub struct RecorderOptions {
    /// The MCAP file to write (created or truncated; its directory is created).
    pub path: PathBuf,
}

enum Item {
    Sample {
        key: String,
        schema: Option<String>,
        bytes: Vec<u8>,
        wall_ns: u64,
    },
    Alive {
        key: String,
        alive: bool,
        wall_ns: u64,
    },
    Stop,
}

/// The schema name of a dom encoding `application/json;<schema>`.
pub fn schema_of_encoding(encoding: &str) -> Option<String> {
    encoding
        .split_once(';')
        .map(|(_, s)| s.to_string())
        .filter(|s| !s.is_empty())
}

fn zenoh_err(e: zenoh::Error) -> ServeError {
    ServeError::Runtime(RuntimeError::Zenoh(e))
}

/// Records until `shutdown` fires, then finishes the file and returns what it holds.
///
/// Fails when the file cannot be created (`Setup`) or written (`Failed`), or the subscribers
/// cannot be declared. Samples that do not decode are counted in the summary, not errors.
pub async fn serve(
    node: &Node,
    opts: &RecorderOptions,
    shutdown: Shutdown,
) -> Result<RecordSummary, ServeError> {
    let rec = Recording::create(&opts.path).map_err(|e| ServeError::setup(Service::Recorder, e))?;
    let (tx, rx) = mpsc::channel::<Item>();
    let writer = std::thread::Builder::new()
        .name("dom-recorder".into())
        .spawn({
            let rig = node.keys().rig().to_string();
            move || write_loop(rec, rx, &rig)
        })
        .map_err(|e| ServeError::setup(Service::Recorder, e))?;

    let data_tx = tx.clone();
    let data = node
        .session()
        .declare_subscriber(Keys::all_rigs())
        .callback(move |s| {
            let _ = data_tx.send(Item::Sample {
                key: s.key_expr().as_str().to_string(),
                schema: schema_of_encoding(&s.encoding().to_string()),
                bytes: s.payload().to_bytes().into_owned(),
                wall_ns: wall_ns(),
            });
        })
        .await
        .map_err(zenoh_err)?;
    let alive_tx = tx.clone();
    let alive = node
        .session()
        .liveliness()
        .declare_subscriber(node.keys().alive_all())
        .history(true)
        .callback(move |s| {
            let _ = alive_tx.send(Item::Alive {
                key: s.key_expr().as_str().to_string(),
                alive: s.kind() == SampleKind::Put,
                wall_ns: wall_ns(),
            });
        })
        .await
        .map_err(zenoh_err)?;
    node.announce().await?;
    tracing::info!(path = %opts.path.display(), "recording");

    let mut write_failed = false;
    tokio::select! {
        _ = shutdown.wait() => {}
        // the writer only stops early when the file cannot be written
        _ = wait_finished(&writer) => { write_failed = true; }
    }
    // no sample arrives after the subscribers are gone; everything before is queued
    let _ = data.undeclare().await;
    let _ = alive.undeclare().await;
    let _ = tx.send(Item::Stop);
    let joined = tokio::task::spawn_blocking(move || writer.join())
        .await
        .map_err(|e| ServeError::failed(Service::Recorder, e))?;
    let result = match joined {
        Ok(r) => r,
        Err(_) => {
            return Err(ServeError::failed(
                Service::Recorder,
                std::io::Error::other("the writer thread panicked"),
            ))
        }
    };
    match result {
        Ok(s) => {
            tracing::info!(
                path = %opts.path.display(),
                messages = s.messages,
                refused = s.refused.values().sum::<u64>(),
                "recording finished"
            );
            Ok(s)
        }
        Err(e) => {
            if write_failed {
                tracing::error!("recording stopped early: {e}");
            }
            Err(ServeError::failed(Service::Recorder, e))
        }
    }
}

async fn wait_finished(t: &std::thread::JoinHandle<Result<RecordSummary, RecordError>>) {
    while !t.is_finished() {
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
}

fn write_loop(
    mut rec: Recording<std::io::BufWriter<std::fs::File>>,
    rx: mpsc::Receiver<Item>,
    rig: &str,
) -> Result<RecordSummary, RecordError> {
    let mut logged_refusal = std::collections::HashSet::new();
    while let Ok(item) = rx.recv() {
        match item {
            Item::Sample {
                key,
                schema,
                bytes,
                wall_ns,
            } => {
                if let crate::writer::Outcome::Refused(r) =
                    rec.record(&key, schema.as_deref(), &bytes, wall_ns)?
                {
                    // one warning per key and kind; every refusal is counted
                    if logged_refusal.insert((key.clone(), r.kind())) {
                        tracing::warn!(%key, "not recorded: {r}");
                    }
                }
            }
            Item::Alive {
                key,
                alive,
                wall_ns,
            } => rec.record_liveliness(&key, alive, wall_ns)?,
            Item::Stop => break,
        }
    }
    rec.finish(rig)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_names_come_from_the_encoding() {
        assert_eq!(
            schema_of_encoding("application/json;dom.TaskPlan").as_deref(),
            Some("dom.TaskPlan")
        );
        assert_eq!(schema_of_encoding("application/json"), None);
        assert_eq!(schema_of_encoding("application/json;"), None);
    }
}
