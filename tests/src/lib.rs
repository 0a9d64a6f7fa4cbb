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
