//! The perception service: one `perception/state` per camera frame, from
//! `plant/observation` (`--source tracked`) or from `plant/camera` and the arm states
//! (`--source pixels`).

use crate::pixels::PixelTracker;
use crate::{Perception, PerceptionError, Source};
use dom_proto::keys::Service;
use dom_proto::msg::{ArmState, CameraImage, Observation, PerceptionState};
use dom_proto::scenario::ArmName;
use dom_proto::{Point, Scenario};
use dom_runtime::{Node, Publisher, Qos, ServeError, Shutdown};

/// Serves `--source tracked` until `shutdown` fires (see [`serve_source`]).
pub async fn serve(node: &Node, scenario: &Scenario, shutdown: Shutdown) -> Result<(), ServeError> {
    serve_source(node, scenario, Source::Tracked, shutdown).await
}

/// Serves until `shutdown` fires. A frame perception cannot use (wrong sizes, a corrupt or
/// truncated image, a degenerate feature configuration, an out-of-order frame) is counted
/// as rejected under the kind `perception` and logged with its key; nothing is published
/// for it.
pub async fn serve_source(
    node: &Node,
    scenario: &Scenario,
    source: Source,
    shutdown: Shutdown,
) -> Result<(), ServeError> {
    let perception =
        Perception::new(scenario).map_err(|e| ServeError::setup(Service::Perception, e))?;
    let out = node
        .publisher::<PerceptionState>(node.keys().perception_state(), Qos::Command)
        .await?;
    match source {
        Source::Tracked => serve_tracked(node, perception, out, shutdown).await,
        Source::Pixels => serve_pixels(node, scenario, perception, out, shutdown).await,
    }
}

async fn serve_tracked(
    node: &Node,
    mut perception: Perception,
    out: Publisher<PerceptionState>,
    shutdown: Shutdown,
) -> Result<(), ServeError> {
    let mut obs = node
        .subscriber::<Observation>(node.keys().observation())
        .await?;
    node.announce().await?;
    loop {
        let r = tokio::select! {
            _ = shutdown.wait() => return Ok(()),
            r = obs.recv() => match r {
                Some(r) => r,
                None => return Ok(()),
            },
        };
        let o = &r.msg.body;
        let feedback: Vec<Option<Point>> = o.feedback.iter().map(|f| f.px).collect();
        let ee: Vec<(ArmName, Point)> = o.ee.iter().map(|e| (e.arm, e.px)).collect();
        match perception.update(o.seq, o.stamp_ns, &feedback, &o.contour, &ee) {
            Ok(state) => {
                out.put(o.stamp_ns, &state).await?;
            }
            Err(e) => {
                node.stats().reject(&r.key, "perception");
                tracing::warn!(key = %r.key, frame = o.seq, error = %e, "frame not usable");
            }
        }
    }
}

/// The arms' latest states as image positions: (stamp ns, px) per arm seen.
#[derive(Default)]
struct ArmPixels {
    latest: Vec<(ArmName, u64, Point)>,
}

impl ArmPixels {
    fn update(&mut self, scenario: &Scenario, stamp_ns: u64, s: &ArmState) {
        let px = scenario
            .arm(s.arm)
            .base_to_image(s.ee_base_m, scenario.workspace.px_per_m);
        self.latest.retain(|e| e.0 != s.arm);
        self.latest.push((s.arm, stamp_ns, px));
        self.latest.sort_by_key(|e| e.0);
    }
    /// Whether every arm in `needed` has reported, and every arm seen has reported at or
    /// after `stamp_ns`.
    fn caught_up(&self, needed: &[ArmName], stamp_ns: u64) -> bool {
        needed.iter().all(|a| self.latest.iter().any(|e| e.0 == *a))
            && self.latest.iter().all(|e| e.1 >= stamp_ns)
    }
    fn ee(&self) -> Vec<(ArmName, Point)> {
        self.latest.iter().map(|e| (e.0, e.2)).collect()
    }
}

async fn serve_pixels(
    node: &Node,
    scenario: &Scenario,
    mut perception: Perception,
    out: Publisher<PerceptionState>,
    shutdown: Shutdown,
) -> Result<(), ServeError> {
    let mut tracker =
        PixelTracker::new(scenario).map_err(|e| ServeError::setup(Service::Perception, e))?;
    let keys = node.keys().clone();
    let mut images = node.subscriber::<CameraImage>(keys.camera()).await?;
    let mut arms = node.subscriber::<ArmState>(keys.arm_state_all()).await?;
    node.announce().await?;
    let mut seen = ArmPixels::default();
    // the grasping arms: d(r, E) of each is part of every state
    let needed: Vec<ArmName> = scenario
        .object
        .as_ref()
        .map(|o| o.arms())
        .unwrap_or_default();
    // an image waits for the arm states of its instant (they travel on other keys)
    let mut pending: Option<(String, CameraImage)> = None;
    loop {
        tokio::select! {
            _ = shutdown.wait() => return Ok(()),
            r = images.recv() => {
                let Some(r) = r else { return Ok(()) };
                if let Some((key, img)) = pending.take() {
                    process(node, &mut tracker, &mut perception, &out, &seen, &key, &img).await?;
                }
                pending = Some((r.key, r.msg.body));
            }
            r = arms.recv() => {
                let Some(r) = r else { return Ok(()) };
                seen.update(scenario, r.msg.stamp_ns, &r.msg.body);
            }
        }
        if pending
            .as_ref()
            .is_some_and(|(_, img)| seen.caught_up(&needed, img.stamp_ns))
        {
            if let Some((key, img)) = pending.take() {
                process(node, &mut tracker, &mut perception, &out, &seen, &key, &img).await?;
            }
        }
    }
}

async fn process(
    node: &Node,
    tracker: &mut PixelTracker,
    perception: &mut Perception,
    out: &Publisher<PerceptionState>,
    arms: &ArmPixels,
    key: &str,
    img: &CameraImage,
) -> Result<(), ServeError> {
    let ee = arms.ee();
    let f = match tracker.process(img, &ee) {
        Ok(f) => f,
        Err(e) => {
            node.stats().reject(key, "perception");
            tracing::warn!(key, frame = img.seq, error = %e, "camera frame refused");
            return Ok(());
        }
    };
    let mut state = perception.update(img.seq, img.stamp_ns, &f.feedback, &f.contour, &ee);
    if matches!(state, Err(PerceptionError::Contour(_))) {
        // a silhouette that is no polygon: the frame still gives the points
        state = perception.update(img.seq, img.stamp_ns, &f.feedback, &[], &ee);
    }
    match state {
        Ok(state) => {
            out.put(img.stamp_ns, &state).await?;
        }
        Err(e) => {
            node.stats().reject(key, "perception");
            tracing::warn!(key, frame = img.seq, error = %e, "frame not usable");
        }
    }
    Ok(())
}
