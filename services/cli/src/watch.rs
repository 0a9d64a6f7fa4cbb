//! `dom watch [--rig R]`: a terminal view of a rig for people on a robot cell over ssh — the
//! live services (from liveliness, printed whenever they change) and one status line per
//! control update of the rig's running task. Read-only: it declares no liveliness token and
//! publishes nothing.
//!
//! ```text
//! $ dom watch --rig cell1 --connect tcp/10.0.0.2:7447
//! services: plant perception target planner transfer regulation actuation
//! t=  12.40s tracking   a=[110] e_y   35.2 pivot  33.1px e_S   4.2px τ 0.412 μ  62.0px stuck 0  frame 372
//! ```

use clap::Args;
use dom_proto::keys::{Keys, Service};
use dom_proto::msg::RegulationStatus;
use dom_runtime::{CommonArgs, Node, Shutdown};
use std::collections::BTreeSet;
use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;
use zenoh::sample::SampleKind;

#[derive(Args, Debug)]
pub struct WatchArgs {
    /// Exit after this many status lines.
    #[arg(long)]
    pub count: Option<u64>,
    /// Exit after this many seconds.
    #[arg(long = "for", value_name = "SECONDS")]
    pub for_s: Option<f64>,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// One status line (plant time `stamp_ns`).
pub fn status_line(st: &RegulationStatus, stamp_ns: u64) -> String {
    let a = |b: bool| if b { '1' } else { '0' };
    format!(
        "t={:7.2}s {:<10} a=[{}{}{}] e_y {:6.1} pivot {:5.1}px e_S {:5.1}px τ {:.3} μ {:5.1}px stuck {} frame {}{}",
        stamp_ns as f64 * 1e-9,
        format!("{:?}", st.phase).to_lowercase(),
        a(st.activation[0]),
        a(st.activation[1]),
        a(st.activation[2]),
        st.feature_error,
        st.pivot_error_px,
        st.tracking_error_px,
        st.tau_pivot,
        st.local_path_width_px,
        st.stuck_events,
        st.frame,
        if st.phase.is_final() {
            format!("  — {}", st.message)
        } else {
            String::new()
        }
    )
}

/// Watches `keys`' rig on `session`, writing lines to `out`, until `shutdown` fires or
/// `count` status lines were written; returns the number of status lines.
///
/// Fails when the subscribers cannot be declared or `out` cannot be written.
pub async fn watch(
    session: &zenoh::Session,
    keys: &Keys,
    out: &mut (dyn Write + Send),
    count: Option<u64>,
    shutdown: Shutdown,
) -> anyhow::Result<u64> {
    let node = Node::on_session(session.clone(), keys.clone(), Service::Cli).await?;
    let mut status = node
        .subscriber::<RegulationStatus>(keys.regulation_status())
        .await?;
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let alive = session
        .liveliness()
        .declare_subscriber(keys.alive_all())
        .history(true)
        .callback(move |s| {
            let _ = tx.send((
                s.key_expr().as_str().to_string(),
                s.kind() == SampleKind::Put,
            ));
        })
        .await
        .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?;
    writeln!(out, "watching rig {} (Ctrl-C to quit)", keys.rig())?;
    let mut services = BTreeSet::new();
    let mut lines = 0;
    let mut printed: Option<BTreeSet<Service>> = None;
    loop {
        tokio::select! {
            _ = shutdown.wait() => break,
            ev = rx.recv() => {
                let Some((key, up)) = ev else { break };
                if let Some(s) = keys.service_of_alive(&key) {
                    if up { services.insert(s); } else { services.remove(&s); }
                }
                // print once the burst of history has arrived
                while let Ok((key, up)) = rx.try_recv() {
                    if let Some(s) = keys.service_of_alive(&key) {
                        if up { services.insert(s); } else { services.remove(&s); }
                    }
                }
                if printed.as_ref() != Some(&services) {
                    let names: Vec<_> = services.iter().map(|s| s.as_str()).collect();
                    writeln!(out, "services: {}", if names.is_empty() { "(none)".to_string() } else { names.join(" ") })?;
                    printed = Some(services.clone());
                }
            }
            r = status.recv() => {
                let Some(r) = r else { break };
                writeln!(out, "{}", status_line(&r.msg.body, r.msg.stamp_ns))?;
                out.flush()?;
                lines += 1;
                if count.is_some_and(|c| lines >= c) {
                    break;
                }
            }
            _ = tokio::time::sleep(Duration::from_secs(2)) => {
                if printed.is_none() {
                    writeln!(out, "services: (none)")?;
                    printed = Some(BTreeSet::new());
                }
            }
        }
    }
    let _ = alive.undeclare().await;
    Ok(lines)
}

pub fn run(a: &WatchArgs) -> anyhow::Result<ExitCode> {
    crate::init_logging();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    rt.block_on(async {
        let session = zenoh::open(a.common.config()?)
            .await
            .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?;
        let keys = a.common.keys()?;
        let stop = Shutdown::new();
        stop.on_signals();
        if let Some(s) = a.for_s {
            let t = stop.clone();
            tokio::spawn(async move {
                tokio::time::sleep(Duration::from_secs_f64(s.max(0.0))).await;
                t.trigger();
            });
        }
        let mut out = std::io::stdout();
        watch(&session, &keys, &mut out, a.count, stop).await
    })?;
    Ok(ExitCode::SUCCESS)
}
