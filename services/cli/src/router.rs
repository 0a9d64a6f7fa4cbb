//! `dom serve router`: a Zenoh session in router mode, the hub of the distributed deployment.
//!
//! It is the same binary as every service (so the one image of deploy/ runs it too): the
//! config file (`--zenoh deploy/zenoh/router.json5`) carries the listen endpoint, the
//! username/password dictionary and the access-control rules; the session is forced into
//! router mode. Once open it declares the liveliness token `dom/@v1/<rig>/@alive/router`, so
//! `dom health alive router` (and every other tool that watches `@alive/*`) sees it.
//!
//! Why not `zenohd`: building it from crates.io recompiles zenoh with all its default features
//! (≈10+ min on 2 cores, a second copy of zenoh in the target dir); the router is zenoh's own
//! routing code either way, and this one reuses the binary the services already ship.

use dom_runtime::{CommonArgs, Mode, Shutdown};

/// The name of the router's liveliness token chunk (`dom/@v1/<rig>/@alive/router`).
pub const ROUTER_TOKEN: &str = "router";

/// The router's liveliness key of `keys`' rig. dom-proto's `Service` has no router (it is not
/// a service of the stack), so the key is the rig's `@alive/*` wildcard with the name filled in.
pub fn router_alive_key(keys: &dom_proto::keys::Keys) -> String {
    let all = keys.alive_all();
    format!("{}{ROUTER_TOKEN}", all.trim_end_matches('*'))
}

/// Runs the router until SIGINT / SIGTERM.
pub async fn serve_router(common: &CommonArgs) -> anyhow::Result<()> {
    let mut common = common.clone();
    common.mode = Some(Mode::Router);
    let config = common.config()?;
    let keys = common.keys()?;
    let session = zenoh::open(config)
        .await
        .map_err(|e| anyhow::anyhow!("zenoh router: {e}"))?;
    let key = router_alive_key(&keys);
    let token = session
        .liveliness()
        .declare_token(&key)
        .await
        .map_err(|e| anyhow::anyhow!("declaring {key}: {e}"))?;
    tracing::info!(zid = %session.zid(), rig = keys.rig(), "router serving");
    eprintln!("router {} up ({key})", session.zid());
    let shutdown = Shutdown::new();
    shutdown.on_signals();
    shutdown.wait().await;
    drop(token);
    let _ = session.close().await;
    Ok(())
}
