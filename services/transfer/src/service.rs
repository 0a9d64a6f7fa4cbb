//! The transfer service: the queryable `dom/@v1/<rig>/transfer/rpc/path_set` answering
//! [`PathSetRequest`] with the [`TaskPlan`] regulation tracks.

use crate::{generate_path_set, Method, MethodChoice, TransferError, TransferInput};
use dom_proto::msg::{PathSetRequest, TaskPlan};
use dom_proto::passage::{chord_at, path_crossings};
use dom_proto::wire::Envelope;
use dom_runtime::typed::serve_rpc;
use dom_runtime::{Node, RpcFailure, RuntimeError, Shutdown};

/// Serves path-set requests until `shutdown` fires.
pub async fn serve(node: &Node, shutdown: Shutdown) -> Result<(), RuntimeError> {
    serve_rpc::<PathSetRequest, TaskPlan, _>(
        node,
        node.keys().transfer_rpc(),
        shutdown,
        |req: Envelope<PathSetRequest>| handle(&req.body),
    )
    .await
}

/// Answers one request (the pure part of the service): generates the path set, then lists
/// the passage crossings of the pivot's *smoothed* path (the one regulation tracks) with the
/// chord of the set at each (eq. 19), so regulation can find the narrow passages (eq. 25)
/// without recomputing anything.
pub fn handle(req: &PathSetRequest) -> Result<TaskPlan, RpcFailure> {
    let ids: Vec<String> = req.s0.iter().map(|p| p.id.clone()).collect();
    let sd_ids: Vec<&str> = req.sd.iter().map(|p| p.id.as_str()).collect();
    if ids.iter().map(String::as_str).ne(sd_ids.iter().copied()) {
        return Err(RpcFailure {
            kind: "bad_request".into(),
            message: "s0 and sd must list the same ids in the same order".into(),
        });
    }
    let input = TransferInput {
        scene: req.scene.scene(),
        passages: req.passages.clone(),
        ids: ids.clone(),
        s0: req.s0.iter().map(|p| p.at).collect(),
        sd: req.sd.iter().map(|p| p.at).collect(),
        pivot: req.pivot.clone(),
        pivot_path: req.pivot_path.clone(),
        crossings: req.crossings.clone(),
        pivot_path_delta_p: req.pivot_path_delta_p.clone(),
        params: req.params.clone(),
        method: MethodChoice::Auto,
    };
    let out = generate_path_set(&input).map_err(failure)?;
    Ok(task_plan(&input, &out))
}

/// The [`TaskPlan`] of a generated path set.
pub fn task_plan(input: &TransferInput, out: &crate::TransferOutput) -> TaskPlan {
    let set = &out.smoothed;
    let pivot_path = set.pivot_path().unwrap_or(&out.pivot_path_repositioned);
    let crossings = path_crossings(pivot_path, &input.passages);
    let paths: Vec<&dom_proto::Path> = set.paths.iter().map(|p| &p.path).collect();
    let chords_px = crossings
        .iter()
        .map(|c| chord_at(&paths, &input.passages[c.passage], c.point))
        .collect();
    TaskPlan {
        ids: input.ids.clone(),
        s0: input.s0.clone(),
        sd: input.sd.clone(),
        path_set: set.clone(),
        passages: input.passages.clone(),
        crossings,
        chords_px,
        method: match out.method {
            Method::Forward => "forward".into(),
            Method::General => "general".into(),
        },
        feasible: out.feasible,
        strong_homotopic_like: out.strong_homotopic_like,
    }
}

fn failure(e: TransferError) -> RpcFailure {
    RpcFailure {
        kind: "bad_request".into(),
        message: e.to_string(),
    }
}
