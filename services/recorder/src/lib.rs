//! # dom-recorder — every message of a run in an MCAP file that opens in Foxglove
//!
//! * [`known`] — the dom message types and the one wire decode each sample passes;
//! * [`schema`] — the JSON Schema of each message type (and a checker for it);
//! * [`foxglove`] — the scene geometry as `foxglove.SceneUpdate`, drawn by Foxglove's 3D panel,
//!   its `foxglove.FrameTransform`, events as `foxglove.Log`;
//! * [`transcode`] — from a sample to the Foxglove messages a recording and the bridge carry;
//! * [`writer`] — the MCAP file: zstd chunks, one channel per key, indexes and summary;
//! * [`service`] — `dom serve recorder` (and the recorder of `dom run`): Zenoh → file,
//!   finished cleanly on shutdown;
//! * [`replay`](mod@replay) — `dom replay`: a file back onto Zenoh;
//! * [`bridge`] — `dom serve foxglove`: a live, read-only Foxglove WebSocket view of a rig.

pub mod bridge;
pub mod foxglove;
pub mod known;
pub mod replay;
pub mod schema;
pub mod service;
pub mod transcode;
pub mod writer;

pub use replay::{replay, ReplayError, ReplayOptions, ReplaySummary};
pub use service::{serve, RecorderOptions};
pub use writer::{RecordError, RecordSummary, Recording};
