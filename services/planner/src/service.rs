//! The planner service: the queryable `dom/@v1/<rig>/planner/rpc/plan` answering
//! [`PivotPlanRequest`] with [`PivotPlanReply`] (Algorithms 1–2).

use crate::{plan_pivot_carrying, with_final_approach, PlanError};
use dom_proto::msg::{PivotPlanReply, PivotPlanRequest};
use dom_proto::wire::Envelope;
use dom_proto::Point;
use dom_runtime::typed::serve_rpc;
use dom_runtime::{Node, RpcFailure, RuntimeError, Shutdown};

/// Serves pivot-plan requests until `shutdown` fires.
pub async fn serve(node: &Node, shutdown: Shutdown) -> Result<(), RuntimeError> {
    serve_rpc::<PivotPlanRequest, PivotPlanReply, _>(
        node,
        node.keys().planner_rpc(),
        shutdown,
        |req: Envelope<PivotPlanRequest>| handle(&req.body),
    )
    .await
}

/// Answers one request (the pure part of the service). No path within the budgets, or a
/// carried point that cannot be carried, is the failure kind `no_path`; every other refusal
/// is `bad_request`.
pub fn handle(req: &PivotPlanRequest) -> Result<PivotPlanReply, RpcFailure> {
    let scene = req.scene.scene();
    let via = req.goal + req.approach.unwrap_or(Point::ZERO);
    let plan = plan_pivot_carrying(
        &scene,
        req.start,
        via,
        &req.params,
        req.cost,
        req.clearance_px,
        req.carried.as_ref(),
    )
    .and_then(|plan| match req.approach {
        Some(_) => with_final_approach(&scene, plan, req.goal),
        None => Ok(plan),
    })
    .map_err(|e| RpcFailure {
        kind: match e {
            PlanError::NoPath { .. }
            | PlanError::CarriedNotFree { .. }
            | PlanError::ApproachBlocked { .. } => dom_proto::msg::RpcFailureKind::NoPath,
            _ => dom_proto::msg::RpcFailureKind::BadRequest,
        },
        message: e.to_string(),
    })?;
    Ok(PivotPlanReply {
        path: plan.path,
        cost: plan.cost,
        length: plan.length,
        min_passage_width: plan.min_passage_width,
        clearance_px: plan.clearance,
        passages: plan.passages,
        crossings: plan.crossings,
        iterations: plan.iterations,
        elapsed_ms: plan.elapsed_ms,
    })
}
