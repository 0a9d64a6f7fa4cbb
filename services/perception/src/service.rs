//! The perception service: `plant/observation` in, `perception/state` out, one state per
//! camera frame.

use crate::Perception;
use dom_proto::keys::Service;
use dom_proto::msg::{Observation, PerceptionState};
use dom_proto::{Point, Scenario};
use dom_runtime::{Node, Qos, ServeError, Shutdown};

/// Serves until `shutdown` fires. A frame perception cannot use (wrong sizes, a degenerate
/// feature configuration, an out-of-order frame) is counted as rejected under the kind
/// `perception` and logged with its key; nothing is published for it.
pub async fn serve(node: &Node, scenario: &Scenario, shutdown: Shutdown) -> Result<(), ServeError> {
    let mut perception =
        Perception::new(scenario).map_err(|e| ServeError::setup(Service::Perception, e))?;
    let keys = node.keys();
    let mut obs = node.subscriber::<Observation>(keys.observation()).await?;
    let out = node
        .publisher::<PerceptionState>(keys.perception_state(), Qos::Command)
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
        let ee: Vec<(dom_proto::scenario::ArmName, Point)> =
            o.ee.iter().map(|e| (e.arm, e.px)).collect();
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
