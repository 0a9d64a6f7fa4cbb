//! `dom serve <service>`: one service on a Zenoh network, the same code as the embedded run.
//!
//! ```text
//! dom serve planner --zenoh deploy/zenoh/client.json5
//! dom serve plant --scenario sim/scenarios/narrow-passage.toml --connect tcp/127.0.0.1:7447
//! dom serve recorder --out out/cell1.mcap --connect tcp/127.0.0.1:7447
//! dom serve dashboard --http 127.0.0.1:8090 --connect tcp/127.0.0.1:7447
//! dom serve foxglove --port 8765 --connect tcp/127.0.0.1:7447
//! dom serve router --zenoh deploy/zenoh/router.json5
//! ```

use crate::registry::LoopOptions;
use clap::Args;
use dom_proto::keys::Service;
use dom_proto::msg::SceneSpec;
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_proto::Scenario;
use dom_runtime::{CommonArgs, Node, Qos, ServeError, Shutdown};
use std::path::PathBuf;
use std::process::ExitCode;

/// What `dom serve` runs: one service of the stack, or the Zenoh router of a deployment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Served {
    Service(Service),
    /// A router-mode Zenoh session (see [`crate::router`]).
    Router,
    /// A camera from a PNG sequence (see [`crate::camera`]).
    Camera,
}

impl std::str::FromStr for Served {
    type Err = dom_proto::keys::KeyError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == crate::router::ROUTER_TOKEN {
            return Ok(Served::Router);
        }
        if s == "camera" {
            return Ok(Served::Camera);
        }
        s.parse().map(Served::Service)
    }
}

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// plant, perception, target, planner, transfer, regulation, actuation, recorder,
    /// dashboard, foxglove (the live Foxglove WebSocket bridge), camera (a PNG sequence on
    /// plant/camera, `--frames`), or router (a router-mode Zenoh session for the distributed deployment).
    pub service: Served,
    /// The scenario (needed by plant, perception, regulation and actuation).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Clock of the run (plant, regulation, actuation); default from the scenario.
    #[arg(long)]
    pub clock: Option<ClockKind>,
    /// Regulation's controller; default from the scenario.
    #[arg(long)]
    pub controller: Option<ControllerKind>,
    /// Plant seed; default from the scenario.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Perception's source: `tracked` (the plant's tracker) or `pixels` (the camera image,
    /// segmented and tracked). For the plant, `pixels` turns its rendered camera on
    /// (`plant/camera`).
    #[arg(long, default_value = "tracked")]
    pub source: dom_perception::Source,
    /// The recorder's MCAP file (finished on SIGINT / SIGTERM).
    #[arg(long, default_value = "recording.mcap")]
    pub out: PathBuf,
    /// The dashboard's HTTP address.
    #[arg(long, default_value = "127.0.0.1:8090")]
    pub http: std::net::SocketAddr,
    /// The Foxglove bridge's WebSocket port.
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// The Foxglove bridge's listening address.
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: std::net::IpAddr,
    /// camera: the directory of PNG frames (published in name order).
    #[arg(long)]
    pub frames: Option<PathBuf>,
    /// camera: frames a second.
    #[arg(long, default_value_t = crate::camera::DEFAULT_RATE_HZ)]
    pub rate: f64,
    /// camera: publish the sequence once instead of looping.
    #[arg(long)]
    pub once: bool,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// Runs the service until SIGINT/SIGTERM.
pub async fn serve(a: &ServeArgs) -> anyhow::Result<()> {
    let service = match a.service {
        Served::Router => return crate::router::serve_router(&a.common).await,
        Served::Camera => return serve_camera(a).await,
        Served::Service(s) => s,
    };
    let scenario = match &a.scenario {
        Some(p) => Some(crate::load_scenario(p)?),
        None => None,
    };
    let node = Node::open(a.common.config()?, a.common.keys()?, service).await?;
    let shutdown = Shutdown::new();
    shutdown.on_signals();
    let stop = shutdown.clone();
    tracing::info!(
        service = service.as_str(),
        rig = node.keys().rig(),
        "serving"
    );
    // On a stop request the liveliness token goes first, before the service winds down:
    // actuation zeroes the arms on regulation's withdrawal, and the time a service takes to
    // finish what it was doing (a step, a planning query) must not delay that.
    if service == Service::Plant {
        if let Some(s) = &scenario {
            spawn_scene_publisher(&node, s, shutdown.clone()).await?;
        }
    }
    let withdraw = async {
        shutdown.wait().await;
        node.withdraw().await;
    };
    let run = async {
        let r: Result<(), ServeError> = match service {
            s if crate::registry::in_loop(s) => {
                let opts = LoopOptions {
                    scenario: scenario.clone(),
                    clock: a.clock,
                    controller: a.controller,
                    seed: a.seed,
                    // a distributed plant is not ended by a driver: once the task is over it
                    // must not spin the whole stack
                    idle_pacing: true,
                    lockstep_timeout: None,
                    perception: a.source,
                };
                crate::registry::serve_loop(&node, &opts, stop).await
            }
            Service::Recorder => {
                let opts = dom_recorder::RecorderOptions {
                    path: a.out.clone(),
                };
                dom_recorder::serve(&node, &opts, stop).await.map(|s| {
                    eprintln!(
                        "recorded {} messages on {} keys into {}",
                        s.messages,
                        s.per_key.len(),
                        a.out.display()
                    );
                })
            }
            Service::Dashboard => {
                let listener = dom_dashboard::bind(a.http).await?;
                eprintln!("dashboard: http://{}/", listener.local_addr()?);
                let opts = dom_dashboard::DashboardOptions {
                    scene: scenario.as_ref().map(SceneSpec::of),
                };
                dom_dashboard::serve(&node, listener, opts, stop).await
            }
            Service::Foxglove => {
                let l = dom_recorder::bridge::bind((a.bind, a.port).into())?;
                eprintln!(
                    "foxglove: ws://{}/ (open it in the Foxglove app)",
                    l.local_addr()?
                );
                dom_recorder::bridge::serve(&node, l, stop).await
            }
            other => anyhow::bail!("`dom serve {other}` is not available in this build"),
        };
        Ok::<_, anyhow::Error>(r)
    };
    let served = async {
        let r = run.await;
        // ended on its own (an error, a closed input): the withdrawal must not wait on a
        // signal that may never come
        shutdown.trigger();
        r
    };
    let (r, ()) = tokio::join!(served, withdraw);
    r??;
    Ok(())
}

/// `dom serve camera --frames DIR`: the PNG sequence on `plant/camera` until SIGINT/SIGTERM.
async fn serve_camera(a: &ServeArgs) -> anyhow::Result<()> {
    let dir = a
        .frames
        .as_ref()
        .ok_or_else(|| anyhow::anyhow!("`dom serve camera` needs --frames DIR"))?;
    let files = crate::camera::frame_files(dir)?;
    let node = Node::open(a.common.config()?, a.common.keys()?, Service::Cli).await?;
    let shutdown = Shutdown::new();
    shutdown.on_signals();
    eprintln!(
        "camera: {} frames of {} at {} Hz on {}",
        files.len(),
        dir.display(),
        a.rate,
        node.keys().camera()
    );
    let n = crate::camera::publish_frames(&node, &files, a.rate, a.once, shutdown).await?;
    eprintln!("camera: {n} frames sent");
    Ok(())
}

/// How often `dom serve plant` repeats the scene for viewers that join late, s.
pub const SCENE_REPEAT_S: f64 = 2.0;

/// Publishes the scenario's scene on `plant/scene` now and every [`SCENE_REPEAT_S`] until
/// `shutdown` (the plant service itself does not send it; viewers draw it).
async fn spawn_scene_publisher(
    node: &Node,
    s: &Scenario,
    shutdown: Shutdown,
) -> anyhow::Result<()> {
    let scene = SceneSpec::of(s);
    let publisher = node
        .publisher::<SceneSpec>(node.keys().scene(), Qos::Telemetry)
        .await?;
    publisher.put(0, &scene).await?;
    tokio::spawn(async move {
        loop {
            tokio::select! {
                _ = shutdown.wait() => break,
                _ = tokio::time::sleep(std::time::Duration::from_secs_f64(SCENE_REPEAT_S)) => {}
            }
            if let Err(e) = publisher.put(0, &scene).await {
                tracing::warn!("cannot publish the scene: {e}");
            }
        }
    });
    Ok(())
}

pub fn run(a: &ServeArgs) -> anyhow::Result<ExitCode> {
    crate::init_logging();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    rt.block_on(serve(a))?;
    Ok(ExitCode::SUCCESS)
}
