//! # dom-runtime — the Zenoh plumbing every dom service shares
//!
//! * [`args`] — one [`CommonArgs`] for every binary, turned into a `zenoh::Config`, and the
//!   [`embedded_config`] of `dom run` (peer mode, no scouting, no listening: nothing touches
//!   the network).
//! * [`node`] — a [`Node`]: a service's handle on a session, with its liveliness token, its
//!   key builder and the counters of the input it rejected.
//! * [`typed`] — publishers, subscribers, queries and queryables of dom-proto messages, using
//!   the one encode/decode pair of `dom_proto::wire`. A subscriber never hands out a payload
//!   that does not decode, has non-finite numbers, an unknown schema version or a stale seq:
//!   it counts it, logs it with its key and goes on.
//! * [`faults`] — fault injection (drop, delay, duplicate, reorder, corrupt, truncate per key
//!   expression, deterministic for a seed), off unless `DOM_FAULTS` or [`faults::install`]
//!   configures it.
//! * [`shutdown`] — a shutdown token and the SIGINT/SIGTERM listener.
//!
//! Every service is an `async fn serve(node, [scenario, options,] shutdown)` on a [`Node`]; the
//! same code runs embedded (all services on one in-process session) and distributed
//! (`dom serve <service>`), started through dom-cli's one registry of the closed loop.

pub mod args;
pub mod clock;
pub mod error;
pub mod faults;
pub mod node;
pub mod shutdown;
pub mod typed;

pub use args::{embedded_config, CommonArgs, Mode};
pub use clock::PlantClock;
pub use error::{QueryError, RuntimeError, ServeError};
pub use faults::{Fate, FaultHandle, FaultSpec};
pub use node::{wait_alive, Node, Stats};
pub use shutdown::Shutdown;
pub use typed::{Publisher, Qos, Received, RpcFailure, Sent, Subscriber};
