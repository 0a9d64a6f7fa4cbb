//! The target service: the queryable `dom/@v1/<rig>/target/rpc/determine` answering
//! [`TargetRequest`] with [`TargetReply`] (Algorithm 5, eq. 12).

use crate::{determine_target, SolveStatus, TargetError, TargetParams};
use dom_proto::msg::{NamedPoint, TargetReply, TargetRequest, TargetStatus};
use dom_proto::wire::Envelope;
use dom_runtime::typed::serve_rpc;
use dom_runtime::{Node, RpcFailure, RuntimeError, Shutdown};

/// Serves target requests until `shutdown` fires.
pub async fn serve(node: &Node, shutdown: Shutdown) -> Result<(), RuntimeError> {
    serve_rpc::<TargetRequest, TargetReply, _>(
        node,
        node.keys().target_rpc(),
        shutdown,
        |req: Envelope<TargetRequest>| handle(&req.body),
    )
    .await
}

/// Answers one request (the pure part of the service).
pub fn handle(req: &TargetRequest) -> Result<TargetReply, RpcFailure> {
    let scene = req.scene.scene();
    let s0: Vec<(String, dom_proto::Point)> = req.s0.iter().map(|p| (p.id.clone(), p.at)).collect();
    let r = determine_target(
        &scene,
        &s0,
        &req.task,
        &req.constraints,
        &TargetParams::default(),
    )
    .map_err(failure)?;
    let status = match r.status {
        SolveStatus::Converged => TargetStatus::Converged,
        SolveStatus::MaxIterations => TargetStatus::MaxIterations,
        SolveStatus::Infeasible => TargetStatus::Infeasible,
        SolveStatus::SolverFailed { .. } => TargetStatus::SolverFailed,
    };
    Ok(TargetReply {
        pivot: r.pivot,
        s_d: r
            .s_d
            .into_iter()
            .map(|(id, at)| NamedPoint { id, at })
            .collect(),
        residual: r.residual,
        max_violation: r.max_violation,
        iterations: r.iterations,
        status,
    })
}

fn failure(e: TargetError) -> RpcFailure {
    RpcFailure {
        kind: dom_proto::msg::RpcFailureKind::BadRequest,
        message: e.to_string(),
    }
}
