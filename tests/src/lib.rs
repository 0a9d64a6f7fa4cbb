//! Helpers shared by the contract and end-to-end tests: an embedded session per test, a rig
//! name per test (so tests never see each other's traffic), and the shipped scenarios.

use dom_proto::keys::Keys;
use dom_proto::Scenario;
use std::sync::atomic::{AtomicU64, Ordering};

/// A fresh embedded session (peer, no network).
pub async fn session() -> zenoh::Session {
    zenoh::open(dom_runtime::embedded_config().expect("the embedded config is valid"))
        .await
        .expect("an embedded session opens")
}

/// Keys of a rig no other test uses.
pub fn fresh_keys(prefix: &str) -> Keys {
    static N: AtomicU64 = AtomicU64::new(0);
    Keys::new(&format!(
        "{prefix}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ))
    .expect("test rig names are valid")
}

/// A scenario of sim/scenarios by file stem.
pub fn scenario(name: &str) -> Scenario {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../sim/scenarios/{name}.toml"));
    Scenario::load(&p).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A scenario from TOML text (a test's own scene).
pub fn scenario_toml(text: &str) -> Scenario {
    Scenario::from_toml_str(text).unwrap_or_else(|e| panic!("test scenario: {e}"))
}

/// A raw subscriber of one key that checks every sample as any client would: its Zenoh
/// encoding is `application/json;<schema>` and its payload decodes, with the one decoder of
/// dom-proto, as a valid `T`. A sample that fails either check fails the test.
pub struct Probe<T> {
    key: String,
    sub: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    _t: std::marker::PhantomData<fn() -> T>,
}

impl<T: dom_proto::wire::Message> Probe<T> {
    /// Subscribes to `key` (wildcards allowed).
    pub async fn new(session: &zenoh::Session, key: String) -> Probe<T> {
        let sub = session
            .declare_subscriber(key.clone())
            .await
            .unwrap_or_else(|e| panic!("subscribing to {key}: {e}"));
        Probe {
            key,
            sub,
            _t: std::marker::PhantomData,
        }
    }

    fn check(&self, s: &zenoh::sample::Sample) -> dom_proto::wire::Envelope<T> {
        let expected = dom_runtime::typed::encoding_of::<T>();
        assert_eq!(
            s.encoding(),
            &expected,
            "{}: encoding of a {} sample",
            s.key_expr(),
            T::SCHEMA
        );
        let env = dom_proto::wire::decode::<T>(&s.payload().to_bytes()).unwrap_or_else(|e| {
            panic!(
                "{}: a published {} does not decode: {e}",
                s.key_expr(),
                T::SCHEMA
            )
        });
        assert_eq!(env.schema, T::SCHEMA);
        assert_eq!(env.v, dom_proto::wire::SCHEMA_VERSION);
        env
    }

    /// The next sample within `timeout` (`None` when nothing came).
    pub async fn next_within(
        &self,
        timeout: std::time::Duration,
    ) -> Option<dom_proto::wire::Envelope<T>> {
        match tokio::time::timeout(timeout, self.sub.recv_async()).await {
            Ok(Ok(s)) => Some(self.check(&s)),
            Ok(Err(e)) => panic!("{}: subscriber closed: {e}", self.key),
            Err(_) => None,
        }
    }

    /// The next sample, failing the test when none comes within `timeout`.
    pub async fn next(&self, timeout: std::time::Duration) -> dom_proto::wire::Envelope<T> {
        self.next_within(timeout)
            .await
            .unwrap_or_else(|| panic!("{}: no {} within {timeout:?}", self.key, T::SCHEMA))
    }

    /// The next sample with its key.
    pub async fn next_keyed(
        &self,
        timeout: std::time::Duration,
    ) -> (String, dom_proto::wire::Envelope<T>) {
        match tokio::time::timeout(timeout, self.sub.recv_async()).await {
            Ok(Ok(s)) => (s.key_expr().as_str().to_string(), self.check(&s)),
            Ok(Err(e)) => panic!("{}: subscriber closed: {e}", self.key),
            Err(_) => panic!("{}: no {} within {timeout:?}", self.key, T::SCHEMA),
        }
    }

    /// Every sample already queued.
    pub fn drain(&self) -> Vec<dom_proto::wire::Envelope<T>> {
        let mut out = Vec::new();
        while let Ok(Some(s)) = self.sub.try_recv() {
            out.push(self.check(&s));
        }
        out
    }
}

/// Publishes raw bytes on `key`, as a careless or hostile client could.
pub async fn put_raw(session: &zenoh::Session, key: &str, bytes: Vec<u8>) {
    session
        .put(key, bytes)
        .await
        .unwrap_or_else(|e| panic!("put on {key}: {e}"));
}

/// Publishes `body` in a well-formed envelope with the given seq and stamp, with the
/// encoding of `T`.
pub async fn put_msg<T: dom_proto::wire::Message>(
    session: &zenoh::Session,
    key: &str,
    seq: u64,
    stamp_ns: u64,
    body: &T,
) {
    session
        .put(key, dom_proto::wire::encode(seq, stamp_ns, body))
        .encoding(dom_runtime::typed::encoding_of::<T>())
        .await
        .unwrap_or_else(|e| panic!("put on {key}: {e}"));
}

/// A valid envelope of `body` with its schema version replaced by `v`.
pub fn with_version<T: dom_proto::wire::Message>(v: u32, seq: u64, body: &T) -> Vec<u8> {
    let mut j: serde_json::Value =
        serde_json::from_slice(&dom_proto::wire::encode(seq, 0, body)).expect("our own JSON");
    j["v"] = serde_json::Value::from(v);
    serde_json::to_vec(&j).expect("JSON re-encodes")
}

/// Sends raw bytes to a queryable and returns whether the first reply is a success (`true`)
/// or an error (`false`); fails the test when nothing answers.
pub async fn raw_query(session: &zenoh::Session, key: &str, payload: Vec<u8>) -> bool {
    let replies = session
        .get(key)
        .payload(payload)
        .timeout(std::time::Duration::from_secs(20))
        .await
        .unwrap_or_else(|e| panic!("query on {key}: {e}"));
    let reply = replies
        .recv_async()
        .await
        .unwrap_or_else(|_| panic!("{key}: the service answers even bad requests"));
    reply.result().is_ok()
}

/// The rejection counters of a node's stats, by kind, as `(kind, count)` pairs (for
/// readable assertions).
pub fn rejects(stats: &dom_runtime::Stats) -> Vec<(String, u64)> {
    stats.rejected_by_kind().into_iter().collect()
}

/// `(kind, count)` pairs from literals.
pub fn kinds(pairs: &[(&str, u64)]) -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = pairs.iter().map(|(k, n)| (k.to_string(), *n)).collect();
    v.sort();
    v
}
