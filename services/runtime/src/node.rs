//! A service's handle on a Zenoh session.

use crate::error::RuntimeError;
use crate::faults::Injector;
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
    /// Rejected samples of keys matching the key expression `key_expr`, by kind.
    pub fn rejected_on(&self, key_expr: &str) -> BTreeMap<String, u64> {
        let Ok(ke) = zenoh::key_expr::KeyExpr::try_from(key_expr) else {
            return BTreeMap::new();
        };
        let m = self.rejected.lock().unwrap_or_else(|p| p.into_inner());
        let mut out = BTreeMap::new();
        for ((key, kind), n) in m.iter() {
            if zenoh::key_expr::KeyExpr::try_from(key.as_str()).is_ok_and(|k| ke.intersects(&k)) {
                *out.entry(kind.clone()).or_insert(0) += n;
            }
        }
        out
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
/// Several nodes may share one session (the embedded `dom run`). A service calls
/// [`Node::announce`] once its subscribers and queryables are declared: that declares its
/// liveliness token `dom/@v1/<rig>/@alive/<service>`, so "alive" means "ready to answer";
/// the token is undeclared when the node is dropped.
pub struct Node {
    session: Session,
    keys: Keys,
    service: Service,
    stats: Arc<Stats>,
    token: Mutex<Option<LivelinessToken>>,
    faults: Option<Arc<Injector>>,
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
        let stats = Arc::new(Stats::default());
        // fault injection, when configured (crate::faults): loud, and the node's rejection
        // counters are registered with it so that a fault test can read them
        let faults = crate::faults::for_session(&session);
        if let Some(f) = &faults {
            f.announce(service.as_str());
            f.register(service, &stats);
        }
        Ok(Node {
            session,
            keys,
            service,
            stats,
            token: Mutex::new(None),
            faults,
        })
    }

    /// The fault injector this node's publishers use, if one is configured.
    pub fn faults(&self) -> Option<&Arc<Injector>> {
        self.faults.as_ref()
    }

    /// Declares this service's liveliness token (idempotent): call it when the service is
    /// ready to receive.
    pub async fn announce(&self) -> Result<(), RuntimeError> {
        if self.is_announced() {
            return Ok(());
        }
        let token = self
            .session
            .liveliness()
            .declare_token(self.keys.alive(self.service))
            .await
            .map_err(RuntimeError::zenoh)?;
        *self.token.lock().unwrap_or_else(|p| p.into_inner()) = Some(token);
        tracing::debug!(
            service = self.service.as_str(),
            rig = self.keys.rig(),
            "alive"
        );
        Ok(())
    }

    /// Undeclares this service's liveliness token (idempotent): the service is going away
    /// and must no longer be counted on. A stopping service calls it first, before it winds
    /// down, so that whoever depends on it (actuation on regulation: zero velocity at once)
    /// reacts to the stop request and not to the end of the process. Dropping the node does
    /// the same, later.
    pub async fn withdraw(&self) {
        let token = self.token.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(t) = token {
            if let Err(e) = t.undeclare().await {
                tracing::warn!(error = %e, "liveliness token not undeclared; it goes with the session");
            }
            tracing::debug!(service = self.service.as_str(), "withdrawn");
        }
    }

    /// Whether the liveliness token is declared.
    pub fn is_announced(&self) -> bool {
        self.token
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .is_some()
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
        Publisher::declare(&self.session, key, qos, self.faults.clone()).await
    }

    /// A typed subscriber on `key` (may contain wildcards); rejected input is counted in
    /// this node's [`Stats`].
    pub async fn subscriber<T: Message>(&self, key: String) -> Result<Subscriber<T>, RuntimeError> {
        Subscriber::declare(&self.session, key, self.stats.clone()).await
    }
}

/// Waits until `service` of `keys`' rig is alive (its liveliness token is visible), polling
/// every 20 ms; `false` after `timeout`.
pub async fn wait_alive(
    session: &Session,
    keys: &Keys,
    service: Service,
    timeout: std::time::Duration,
) -> bool {
    let deadline = tokio::time::Instant::now() + timeout;
    loop {
        if let Ok(replies) = session.liveliness().get(keys.alive(service)).await {
            while let Ok(r) = replies.recv_async().await {
                if r.result().is_ok() {
                    return true;
                }
            }
        }
        if tokio::time::Instant::now() >= deadline {
            return false;
        }
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
}
