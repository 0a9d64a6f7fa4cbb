//! Typed publish / subscribe / query over the one encode/decode pair of `dom_proto::wire`.

use crate::error::{QueryError, RuntimeError};
use crate::faults::{Fate, Injector};
use crate::node::Stats;
use dom_proto::msg::RpcFailureKind;
use dom_proto::wire::{decode, encode, Envelope, Message, SeqGuard, MIME_JSON};
use std::collections::HashMap;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::{Query, Queryable};
use zenoh::sample::Sample;
use zenoh::Session;

/// Delivery class of a publisher (docs/design.md: commands are reliable and block under
/// congestion; telemetry may be dropped).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Qos {
    /// Commands and state that must arrive: reliable, congestion control Block, high priority.
    Command,
    /// Telemetry: dropped under congestion. (Both classes use Zenoh's default reliable
    /// transport; per-publisher reliability is an unstable Zenoh API.)
    Telemetry,
}

/// The Zenoh encoding of message type `T`: `application/json;<schema>`.
pub fn encoding_of<T: Message>() -> Encoding {
    Encoding::from(MIME_JSON).with_schema(T::SCHEMA)
}

/// First sequence number of a publisher: microseconds since the Unix epoch at declaration,
/// so that a restarted publisher continues above the seq its subscribers last accepted
/// (they refuse stale or repeated seqs) without any handshake.
fn initial_seq() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0)
}

/// A publisher of `T` on one key, numbering its samples.
pub struct Publisher<T> {
    key: String,
    inner: Arc<zenoh::pubsub::Publisher<'static>>,
    seq: AtomicU64,
    faults: Option<PubFaults>,
    _t: PhantomData<fn(T)>,
}

/// The fault injection of one publisher (see [`crate::faults`]).
struct PubFaults {
    inj: Arc<Injector>,
    rules: Vec<usize>,
    /// Samples put so far.
    n: AtomicU64,
    /// A sample held back for reordering: its number and bytes.
    held: Held,
}

/// The sample a publisher holds back for reordering: its number and bytes.
type Held = Arc<Mutex<Option<(u64, Vec<u8>)>>>;

/// What became of a published sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sent {
    /// The seq it was sent with.
    pub seq: u64,
    /// [`Fate::Delivered`] unless a fault was injected.
    pub fate: Fate,
}

async fn put_bytes(p: &zenoh::pubsub::Publisher<'static>, key: &str, bytes: Vec<u8>) {
    if let Err(e) = p.put(bytes).await {
        tracing::warn!(%key, error = %e, "fault injection: a held or delayed sample was not sent");
    }
}

impl<T: Message> Publisher<T> {
    pub(crate) async fn declare(
        session: &Session,
        key: String,
        qos: Qos,
        faults: Option<Arc<Injector>>,
    ) -> Result<Publisher<T>, RuntimeError> {
        let (cc, prio) = match qos {
            Qos::Command => (CongestionControl::Block, Priority::InteractiveHigh),
            Qos::Telemetry => (CongestionControl::Drop, Priority::Data),
        };
        let inner = session
            .declare_publisher(key.clone())
            .encoding(encoding_of::<T>())
            .congestion_control(cc)
            .priority(prio)
            .await
            .map_err(RuntimeError::zenoh)?;
        let faults = faults.and_then(|inj| {
            let rules = inj.rules_for(&key);
            (!rules.is_empty()).then(|| PubFaults {
                inj,
                rules,
                n: AtomicU64::new(0),
                held: Arc::new(Mutex::new(None)),
            })
        });
        Ok(Publisher {
            key,
            inner: Arc::new(inner),
            seq: AtomicU64::new(initial_seq()),
            faults,
            _t: PhantomData,
        })
    }
    /// The key it publishes on.
    pub fn key(&self) -> &str {
        &self.key
    }
    /// Validates and publishes `body` stamped `stamp_ns`; returns the seq it was sent with.
    /// A body that fails its own validation is not sent.
    pub async fn put(&self, stamp_ns: u64, body: &T) -> Result<u64, RuntimeError> {
        Ok(self.put_traced(stamp_ns, body).await?.seq)
    }

    /// As [`Publisher::put`], and says what the fault injector (if one is active) did with
    /// the sample.
    pub async fn put_traced(&self, stamp_ns: u64, body: &T) -> Result<Sent, RuntimeError> {
        body.validate()
            .map_err(|invalid| RuntimeError::InvalidOutgoing {
                schema: T::SCHEMA,
                invalid,
            })?;
        let seq = self.seq.fetch_add(1, Ordering::Relaxed);
        let bytes = encode(seq, stamp_ns, body);
        let Some(f) = &self.faults else {
            self.inner.put(bytes).await.map_err(RuntimeError::zenoh)?;
            return Ok(Sent {
                seq,
                fate: Fate::Delivered,
            });
        };
        let n = f.n.fetch_add(1, Ordering::Relaxed);
        let plan = f.inj.plan(&f.rules, &self.key, n, &bytes);
        let fate = plan.fate();
        // a sample held back before goes out right after this one
        let held_before = f.held.lock().unwrap_or_else(|e| e.into_inner()).take();
        if !plan.drop {
            let out = plan.mangle.map(|(_, b)| b).unwrap_or(bytes);
            match (plan.reorder, &held_before) {
                (Some(hold), None) => {
                    *f.held.lock().unwrap_or_else(|e| e.into_inner()) = Some((n, out));
                    let (held, p, key) = (f.held.clone(), self.inner.clone(), self.key.clone());
                    tokio::spawn(async move {
                        tokio::time::sleep(hold).await;
                        let mine = {
                            let mut h = held.lock().unwrap_or_else(|e| e.into_inner());
                            match h.as_ref() {
                                Some((id, _)) if *id == n => h.take().map(|(_, b)| b),
                                _ => None,
                            }
                        };
                        if let Some(b) = mine {
                            put_bytes(&p, &key, b).await;
                        }
                    });
                }
                _ => match plan.delay {
                    Some(d) => {
                        let (p, key, dup) = (self.inner.clone(), self.key.clone(), plan.duplicate);
                        tokio::spawn(async move {
                            tokio::time::sleep(d).await;
                            if dup {
                                put_bytes(&p, &key, out.clone()).await;
                            }
                            put_bytes(&p, &key, out).await;
                        });
                    }
                    None => {
                        if plan.duplicate {
                            self.inner
                                .put(out.clone())
                                .await
                                .map_err(RuntimeError::zenoh)?;
                        }
                        self.inner.put(out).await.map_err(RuntimeError::zenoh)?;
                    }
                },
            }
        }
        if let Some((_, b)) = held_before {
            self.inner.put(b).await.map_err(RuntimeError::zenoh)?;
        }
        Ok(Sent { seq, fate })
    }
}

/// A decoded sample and the key it came on.
#[derive(Clone, Debug)]
pub struct Received<T> {
    pub key: String,
    pub msg: Envelope<T>,
}

/// A subscriber of `T`: decodes, validates and orders samples; refuses the rest.
pub struct Subscriber<T> {
    key: String,
    inner: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    guards: HashMap<String, SeqGuard>,
    stats: Arc<Stats>,
    _t: PhantomData<fn() -> T>,
}

impl<T: Message> Subscriber<T> {
    pub(crate) async fn declare(
        session: &Session,
        key: String,
        stats: Arc<Stats>,
    ) -> Result<Subscriber<T>, RuntimeError> {
        let inner = session
            .declare_subscriber(key.clone())
            .await
            .map_err(RuntimeError::zenoh)?;
        Ok(Subscriber {
            key,
            inner,
            guards: HashMap::new(),
            stats,
            _t: PhantomData,
        })
    }
    pub fn key(&self) -> &str {
        &self.key
    }
    /// The next acceptable sample; `None` once the subscriber is closed.
    pub async fn recv(&mut self) -> Option<Received<T>> {
        loop {
            let sample = self.inner.recv_async().await.ok()?;
            if let Some(r) = self.accept(&sample) {
                return Some(r);
            }
        }
    }
    /// The next acceptable sample already queued, without waiting.
    pub fn try_recv(&mut self) -> Option<Received<T>> {
        while let Ok(Some(sample)) = self.inner.try_recv() {
            if let Some(r) = self.accept(&sample) {
                return Some(r);
            }
        }
        None
    }
    /// The newest acceptable sample already queued (older ones are consumed and dropped).
    pub fn latest(&mut self) -> Option<Received<T>> {
        let mut last = None;
        while let Some(r) = self.try_recv() {
            last = Some(r);
        }
        last
    }
    /// Forget the sequence numbers seen (e.g. after the publisher announced a restart).
    pub fn reset_order(&mut self) {
        self.guards.clear();
    }

    fn accept(&mut self, sample: &Sample) -> Option<Received<T>> {
        let key = sample.key_expr().as_str().to_string();
        let bytes = sample.payload().to_bytes();
        match decode::<T>(&bytes) {
            Ok(msg) => {
                if self.guards.entry(key.clone()).or_default().accept(msg.seq) {
                    Some(Received { key, msg })
                } else {
                    self.stats.reject(&key, "stale");
                    tracing::warn!(%key, seq = msg.seq, "stale or repeated seq refused");
                    None
                }
            }
            Err(e) => {
                self.stats.reject(&key, e.kind());
                tracing::warn!(%key, error = %e, "payload refused");
                None
            }
        }
    }
}

/// The error body of a failed query (sent with `reply_err`); a dom-proto message type.
pub use dom_proto::msg::RpcFailure;

/// Sends `req` to the queryable on `key` and decodes the first reply as `Rep`.
pub async fn query<Req: Message, Rep: Message>(
    session: &Session,
    key: &str,
    stamp_ns: u64,
    req: &Req,
    timeout: Duration,
) -> Result<Envelope<Rep>, QueryError> {
    req.validate().map_err(|invalid| {
        QueryError::Runtime(RuntimeError::InvalidOutgoing {
            schema: Req::SCHEMA,
            invalid,
        })
    })?;
    let replies = session
        .get(key)
        .payload(encode(0, stamp_ns, req))
        .encoding(encoding_of::<Req>())
        .timeout(timeout)
        .await
        .map_err(|e| QueryError::Runtime(RuntimeError::zenoh(e)))?;
    match replies.recv_async().await {
        Ok(reply) => match reply.result() {
            Ok(sample) => {
                decode::<Rep>(&sample.payload().to_bytes()).map_err(|source| QueryError::Decode {
                    key: key.to_string(),
                    source,
                })
            }
            Err(err) => {
                let bytes = err.payload().to_bytes();
                match decode::<RpcFailure>(&bytes) {
                    Ok(f) => Err(QueryError::Remote {
                        key: key.to_string(),
                        kind: f.body.kind,
                        message: f.body.message,
                    }),
                    Err(_) => Err(QueryError::Remote {
                        key: key.to_string(),
                        kind: RpcFailureKind::Unknown,
                        message: String::from_utf8_lossy(&bytes).into_owned(),
                    }),
                }
            }
        },
        Err(_) => Err(QueryError::NoReply {
            key: key.to_string(),
            timeout_ms: timeout.as_millis() as u64,
        }),
    }
}

/// Declares a queryable on `key`.
pub async fn queryable(
    session: &Session,
    key: String,
) -> Result<Queryable<FifoChannelHandler<Query>>, RuntimeError> {
    session
        .declare_queryable(key)
        .await
        .map_err(RuntimeError::zenoh)
}

/// Decodes the request carried by a query, counting and logging a bad one.
pub fn request_of<Req: Message>(query: &Query, stats: &Stats) -> Result<Envelope<Req>, RpcFailure> {
    let key = query.key_expr().as_str().to_string();
    let Some(payload) = query.payload() else {
        stats.reject(&key, "empty");
        return Err(RpcFailure {
            kind: RpcFailureKind::BadRequest,
            message: format!("a {} payload is required", Req::SCHEMA),
        });
    };
    decode::<Req>(&payload.to_bytes()).map_err(|e| {
        stats.reject(&key, e.kind());
        tracing::warn!(%key, error = %e, "request refused");
        RpcFailure {
            kind: RpcFailureKind::BadRequest,
            message: e.to_string(),
        }
    })
}

/// Answers a query with `Ok(reply)` or `Err(failure)`.
pub async fn respond<Rep: Message>(
    query: &Query,
    stamp_ns: u64,
    result: Result<Rep, RpcFailure>,
) -> Result<(), RuntimeError> {
    match result {
        Ok(rep) => query
            .reply(query.key_expr().clone(), encode(0, stamp_ns, &rep))
            .encoding(encoding_of::<Rep>())
            .await
            .map_err(RuntimeError::zenoh),
        Err(f) => query
            .reply_err(encode(0, stamp_ns, &f))
            .encoding(encoding_of::<RpcFailure>())
            .await
            .map_err(RuntimeError::zenoh),
    }
}

/// Serves the queryable `key` for `node` until `shutdown` fires, announcing the node alive
/// once the queryable is declared. Each request is decoded (bad ones are answered
/// `bad_request` and counted in the node's stats), handed to `handler` on a blocking thread
/// (planning is CPU work and must not stall the async runtime) and answered with its result.
/// A handler that panics is answered `internal` and the service keeps serving.
pub async fn serve_rpc<Req, Rep, F>(
    node: &crate::Node,
    key: String,
    shutdown: crate::Shutdown,
    handler: F,
) -> Result<(), RuntimeError>
where
    Req: Message + Send + 'static,
    Rep: Message + Send + 'static,
    F: Fn(Envelope<Req>) -> Result<Rep, RpcFailure> + Send + Sync + 'static,
{
    let q = queryable(node.session(), key.clone()).await?;
    node.announce().await?;
    let stats = node.stats().clone();
    let handler = Arc::new(handler);
    loop {
        let query = tokio::select! {
            _ = shutdown.wait() => return Ok(()),
            r = q.recv_async() => match r {
                Ok(query) => query,
                Err(_) => return Ok(()),
            },
        };
        let result = match request_of::<Req>(&query, &stats) {
            Ok(req) => {
                let stamp = req.stamp_ns;
                let h = handler.clone();
                let r = tokio::task::spawn_blocking(move || h(req))
                    .await
                    .unwrap_or_else(|e| {
                        tracing::error!(%key, "handler panicked: {e}");
                        Err(RpcFailure {
                            kind: RpcFailureKind::Internal,
                            message: "the service failed on this request".into(),
                        })
                    });
                (stamp, r)
            }
            Err(f) => (0, Err(f)),
        };
        if let Err(e) = respond(&query, result.0, result.1).await {
            tracing::warn!(%key, error = %e, "could not send the reply");
        }
    }
}
