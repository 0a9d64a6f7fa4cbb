//! A service's handle on a Zenoh session.

use crate::error::RuntimeError;
use crate::typed::{Publisher, Qos, Subscriber};
use dom_proto::keys::{Keys, Service};
use dom_proto::wire::Message;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use zenoh::liveliness::LivelinessToken;
use zenoh::{Config, Session};

/// Counters of rejected input, by key and by kind (`not_json`, `version`, `schema`, `body`,
/// `invalid`, `stale`, …). Shared by every subscriber of a node.
#[derive(Debug, Default)]
pub struct Stats {
    rejected: Mutex<BTreeMap<(String, String), u64>>,
}

impl Stats {
    /// Count one rejected sample of `key` for reason `kind`.
    pub fn reject(&self, key: &str, kind: &str) {
        let mut m = self.rejected.lock().unwrap_or_else(|p| p.into_inner());
        *m.entry((key.to_string(), kind.to_string())).or_insert(0) += 1;
    }
    /// Total rejected samples.
    pub fn rejected_total(&self) -> u64 {
        self.rejected
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .values()
            .sum()
    }
    /// Rejected samples by kind, summed over keys.
    pub fn rejected_by_kind(&self) -> BTreeMap<String, u64> {
        let m = self.rejected.lock().unwrap_or_else(|p| p.into_inner());
        let mut out = BTreeMap::new();
        for ((_, kind), n) in m.iter() {
            *out.entry(kind.clone()).or_insert(0) += n;
        }
        out
    }
}

/// One service on a session: its keys, liveliness token and rejection counters.
///
/// Several nodes may share one session (the embedded `dom run`); each declares its own
/// liveliness token `dom/@v1/<rig>/@alive/<service>`, undeclared when the node is dropped.
pub struct Node {
    session: Session,
    keys: Keys,
    service: Service,
    stats: Arc<Stats>,
    _token: LivelinessToken,
}

impl Node {
    /// Opens a new session with `config` and declares the service on it.
    pub async fn open(config: Config, keys: Keys, service: Service) -> Result<Node, RuntimeError> {
        let session = zenoh::open(config).await.map_err(RuntimeError::zenoh)?;
        Node::on_session(session, keys, service).await
    }

    /// Declares the service on an existing session (cloning a session is cheap and shares it).
    pub async fn on_session(
        session: Session,
        keys: Keys,
        service: Service,
    ) -> Result<Node, RuntimeError> {
        let token = session
            .liveliness()
            .declare_token(keys.alive(service))
            .await
            .map_err(RuntimeError::zenoh)?;
        tracing::debug!(service = service.as_str(), rig = keys.rig(), "node up");
        Ok(Node {
            session,
            keys,
            service,
            stats: Arc::new(Stats::default()),
            _token: token,
        })
    }

    pub fn keys(&self) -> &Keys {
        &self.keys
    }
    pub fn service(&self) -> Service {
        self.service
    }
    pub fn session(&self) -> &Session {
        &self.session
    }
    pub fn stats(&self) -> &Arc<Stats> {
        &self.stats
    }

    /// A typed publisher on `key`.
    pub async fn publisher<T: Message>(
        &self,
        key: String,
        qos: Qos,
    ) -> Result<Publisher<T>, RuntimeError> {
        Publisher::declare(&self.session, key, qos).await
    }

    /// A typed subscriber on `key` (may contain wildcards); rejected input is counted in
    /// this node's [`Stats`].
    pub async fn subscriber<T: Message>(&self, key: String) -> Result<Subscriber<T>, RuntimeError> {
        Subscriber::declare(&self.session, key, self.stats.clone()).await
    }
}
