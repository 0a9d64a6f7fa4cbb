//! `dom replay FILE [--speed X] [--dashboard [ADDR]] [--local]`: publishes a recording
//! (`recording.mcap` of `dom run`, or the file of `dom serve recorder`) back onto Zenoh, on
//! its original keys and paced by its plant time; with `--dashboard` a dashboard of the
//! recorded rig watches the replay on the same session.
//!
//! ```text
//! dom replay out/np/recording.mcap --speed 2 --dashboard --local
//! dom replay out/np/recording.mcap --connect tcp/127.0.0.1:7447
//! ```

use anyhow::Context;
use clap::Args;
use dom_proto::keys::{Keys, Service};
use dom_recorder::replay::recorded_rig;
use dom_recorder::ReplayOptions;
use dom_runtime::{embedded_config, wait_alive, CommonArgs, Node, Shutdown};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// The MCAP file.
    pub file: PathBuf,
    /// Plant seconds per wall second (1: as recorded; 0: as fast as possible).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Serve a dashboard of the recorded rig on this address (default 127.0.0.1:8090) and
    /// keep it up after the replay until Ctrl-C.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8090")]
    pub dashboard: Option<std::net::SocketAddr>,
    /// Replay onto an in-process session only (nothing touches the network); for --dashboard.
    #[arg(long)]
    pub local: bool,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// Replays the file; returns the number of messages published.
pub async fn replay(a: &ReplayArgs) -> anyhow::Result<u64> {
    let config = if a.local {
        embedded_config()?
    } else {
        a.common.config()?
    };
    let session = zenoh::open(config)
        .await
        .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?;
    let stop = Shutdown::new();
    stop.on_signals();
    let viewers = Shutdown::new();
    let mut dashboard = None;
    if let Some(addr) = a.dashboard {
        let rig = recorded_rig(&a.file)?.unwrap_or_else(|| a.common.rig.clone());
        let keys = Keys::new(&rig)?;
        let listener = dom_dashboard::bind(addr).await?;
        eprintln!("dashboard of rig {rig}: http://{}/", listener.local_addr()?);
        let node = Node::on_session(session.clone(), keys.clone(), Service::Dashboard).await?;
        let v = viewers.clone();
        dashboard = Some(tokio::spawn(async move {
            dom_dashboard::serve(&node, listener, Default::default(), v).await
        }));
        anyhow::ensure!(
            wait_alive(&session, &keys, Service::Dashboard, Duration::from_secs(20)).await,
            "the dashboard did not come up"
        );
    }
    let summary = dom_recorder::replay(&session, &a.file, ReplayOptions { speed: a.speed }, &stop)
        .await
        .with_context(|| format!("replaying {}", a.file.display()))?;
    eprintln!(
        "replayed {} messages on {} keys{}",
        summary.messages,
        summary.per_key.len(),
        if summary.stopped_early {
            " (stopped early)"
        } else {
            ""
        }
    );
    if let Some(t) = dashboard {
        if !stop.is_triggered() {
            eprintln!("the replay has ended; the dashboard stays up until Ctrl-C");
        }
        stop.wait().await;
        viewers.trigger();
        t.await??;
    }
    Ok(summary.messages)
}

pub fn run(a: &ReplayArgs) -> anyhow::Result<ExitCode> {
    crate::init_logging();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    rt.block_on(replay(a))?;
    Ok(ExitCode::SUCCESS)
}
