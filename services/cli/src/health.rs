//! `dom health`: probes of a deployed stack, for container health checks and the deploy test.
//!
//! ```text
//! dom health alive planner --zenoh /etc/dom/zenoh/planner.json5   # exit 0 when its token is seen
//! dom health alive --all --zenoh …                                 # every service and the router
//! dom health put KEY --payload '{…}' --zenoh …                     # one raw put (ACL tests)
//! dom health listen KEY --for-s 3 --zenoh …                        # count samples on KEY
//! ```
//!
//! `alive` exits 0 when every named liveliness token (`dom/@v1/<rig>/@alive/<name>`) is
//! visible, 1 when one is missing after `--timeout-s`, and 2 when no session could be opened
//! (the router is down, or the credentials were refused). A session is opened per call with
//! the same client config as the service, so a health check also proves that the service's
//! credentials are still accepted.

use clap::{Args, Subcommand};
use dom_proto::keys::Service;
use dom_runtime::CommonArgs;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct HealthArgs {
    #[command(subcommand)]
    pub cmd: HealthCmd,
}

#[derive(Subcommand, Debug)]
pub enum HealthCmd {
    /// Exit 0 when the liveliness tokens of the named services (or `router`) are visible.
    Alive {
        /// Service names (plant, …, dashboard, cli, router).
        names: Vec<String>,
        /// Every service of the stack and the router.
        #[arg(long)]
        all: bool,
        /// How long to wait for the tokens, s.
        #[arg(long, default_value_t = 3.0)]
        timeout_s: f64,
        #[command(flatten)]
        common: CommonArgs,
    },
    /// Put one raw payload on a key (to check what access control lets through).
    Put {
        key: String,
        #[arg(long, default_value = "{}")]
        payload: String,
        /// How many times (10 ms apart).
        #[arg(long, default_value_t = 1)]
        count: u32,
        #[command(flatten)]
        common: CommonArgs,
    },
    /// Count the samples arriving on a key expression for a while; prints `received N`,
    /// and with --contains, prints each sample containing that text and how many did.
    Listen {
        key: String,
        #[arg(long, default_value_t = 3.0)]
        for_s: f64,
        #[arg(long)]
        contains: Option<String>,
        #[command(flatten)]
        common: CommonArgs,
    },
}

/// How long opening a session may take before the probe gives up, s.
pub const OPEN_TIMEOUT_S: f64 = 5.0;

async fn open(common: &CommonArgs) -> anyhow::Result<zenoh::Session> {
    let config = common.config()?;
    match tokio::time::timeout(Duration::from_secs_f64(OPEN_TIMEOUT_S), zenoh::open(config)).await {
        Ok(Ok(s)) => Ok(s),
        Ok(Err(e)) => anyhow::bail!("cannot open a zenoh session: {e}"),
        Err(_) => anyhow::bail!("cannot open a zenoh session within {OPEN_TIMEOUT_S} s"),
    }
}

fn alive_key(keys: &dom_proto::keys::Keys, name: &str) -> anyhow::Result<String> {
    if name == crate::router::ROUTER_TOKEN {
        return Ok(crate::router::router_alive_key(keys));
    }
    let s: Service = name.parse()?;
    Ok(keys.alive(s))
}

async fn token_visible(session: &zenoh::Session, key: &str) -> bool {
    let Ok(replies) = session
        .liveliness()
        .get(key)
        .timeout(Duration::from_millis(500))
        .await
    else {
        return false;
    };
    while let Ok(r) = replies.recv_async().await {
        if r.result().is_ok() {
            return true;
        }
    }
    false
}

async fn alive(names: &[String], all: bool, timeout_s: f64, common: &CommonArgs) -> ExitCode {
    let keys = match common.keys() {
        Ok(k) => k,
        Err(e) => {
            eprintln!("dom health: {e}");
            return ExitCode::from(2);
        }
    };
    let mut names: Vec<String> = names.to_vec();
    if all {
        names.push(crate::router::ROUTER_TOKEN.into());
        for s in Service::ALL {
            if s != Service::Cli && s != Service::Foxglove {
                names.push(s.as_str().into());
            }
        }
    }
    let mut wanted = Vec::new();
    for n in &names {
        match alive_key(&keys, n) {
            Ok(k) => wanted.push((n.clone(), k)),
            Err(e) => {
                eprintln!("dom health: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let session = match open(common).await {
        Ok(s) => s,
        Err(e) => {
            eprintln!("dom health: {e}");
            return ExitCode::from(2);
        }
    };
    let deadline = Instant::now() + Duration::from_secs_f64(timeout_s);
    let mut missing = wanted.clone();
    loop {
        let mut still = Vec::new();
        for (n, k) in missing {
            if !token_visible(&session, &k).await {
                still.push((n, k));
            }
        }
        missing = still;
        if missing.is_empty() || Instant::now() >= deadline {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let _ = session.close().await;
    if missing.is_empty() {
        println!("alive: {}", names.join(" "));
        ExitCode::SUCCESS
    } else {
        let m: Vec<&str> = missing.iter().map(|(n, _)| n.as_str()).collect();
        println!("missing: {}", m.join(" "));
        ExitCode::from(1)
    }
}

async fn put(key: &str, payload: &str, count: u32, common: &CommonArgs) -> anyhow::Result<()> {
    let session = open(common).await?;
    for i in 0..count {
        if i > 0 {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        session
            .put(key, payload.to_string())
            .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
            .await
            .map_err(|e| anyhow::anyhow!("put on {key}: {e}"))?;
    }
    // let the samples leave before the session closes
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = session.close().await;
    println!("put {count} on {key}");
    Ok(())
}

async fn listen(
    key: &str,
    for_s: f64,
    contains: Option<&str>,
    common: &CommonArgs,
) -> anyhow::Result<()> {
    let session = open(common).await?;
    let sub = session
        .declare_subscriber(key)
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
    println!("listening");
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(for_s);
    let (mut n, mut hits) = (0u64, 0u64);
    loop {
        tokio::select! {
            _ = tokio::time::sleep_until(deadline) => break,
            s = sub.recv_async() => {
                let Ok(s) = s else { break };
                n += 1;
                if let Some(c) = contains {
                    let text = String::from_utf8_lossy(&s.payload().to_bytes()).into_owned();
                    if text.contains(c) {
                        hits += 1;
                        println!("{} {}", s.key_expr(), text.chars().take(200).collect::<String>());
                    }
                }
            }
        }
    }
    let _ = session.close().await;
    match contains {
        Some(c) => println!("received {n} on {key}, {hits} containing {c:?}"),
        None => println!("received {n} on {key}"),
    }
    Ok(())
}

/// The `dom health` command.
pub fn run(a: &HealthArgs) -> anyhow::Result<ExitCode> {
    crate::init_logging();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    rt.block_on(async {
        match &a.cmd {
            HealthCmd::Alive {
                names,
                all,
                timeout_s,
                common,
            } => Ok(alive(names, *all, *timeout_s, common).await),
            HealthCmd::Put {
                key,
                payload,
                count,
                common,
            } => put(key, payload, *count, common)
                .await
                .map(|_| ExitCode::SUCCESS),
            HealthCmd::Listen {
                key,
                for_s,
                contains,
                common,
            } => listen(key, *for_s, contains.as_deref(), common)
                .await
                .map(|_| ExitCode::SUCCESS),
        }
    })
}
