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
            kind: dom_proto::msg::RpcFailureKind::BadRequest,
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
    // The chord of eq. (19) is that of the translated shape Σ_t (the object as it arrives),
    // not only that of the finished set: a general transfer compresses the set to fit the
    // passage, and a passage the set had to be squeezed into is narrow all the same.
    let pivot_at = input.ids.iter().position(|id| *id == input.pivot);
    let chords_px = crossings
        .iter()
        .map(|c| {
            let passage = &input.passages[c.passage];
            let set = chord_at(&paths, passage, c.point);
            let rigid = pivot_at.map_or(0.0, |p| formation_chord(&input.s0, p, passage));
            set.max(rigid)
        })
        .collect();
    TaskPlan {
        ids: input.ids.clone(),
        s0: input.s0.clone(),
        sd: input.sd.clone(),
        path_set: set.clone(),
        passages: input.passages.clone(),
        crossings,
        chords_px,
        exit_run_px: input.params.exit_run(),
        method: match out.method {
            Method::Forward => dom_proto::msg::PlanMethod::Forward,
            Method::General => dom_proto::msg::PlanMethod::General,
        },
        feasible: out.feasible,
        strong_homotopic_like: out.strong_homotopic_like,
    }
}

/// The extent along the passage line of the formation `s0` translated rigidly (eq. 17), px:
/// the spread of the offsets s₀,ᵢ − s₀,ₚ projected on the passage direction (0 for a
/// degenerate passage).
pub fn formation_chord(
    s0: &[dom_proto::Point],
    pivot: usize,
    passage: &dom_proto::passage::Passage,
) -> f64 {
    let line = passage.segment;
    let (Some(dir), Some(&sp)) = ((line.b - line.a).normalized(), s0.get(pivot)) else {
        return 0.0;
    };
    let proj = s0.iter().map(|&p| (p - sp).dot(dir));
    let lo = proj.clone().fold(f64::INFINITY, f64::min);
    let hi = proj.fold(f64::NEG_INFINITY, f64::max);
    if hi >= lo {
        hi - lo
    } else {
        0.0
    }
}

fn failure(e: TransferError) -> RpcFailure {
    RpcFailure {
        kind: dom_proto::msg::RpcFailureKind::BadRequest,
        message: e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::formation_chord;
    use dom_proto::geom::Segment;
    use dom_proto::passage::Passage;
    use dom_proto::Point;

    #[test]
    fn the_formation_chord_is_the_spread_of_offsets_along_the_passage() {
        // a vertical passage line (obstacles above and below), 110 px wide
        let passage = Passage {
            a: "E2".into(),
            b: "E3".into(),
            a_index: 0,
            b_index: 1,
            segment: Segment::new(Point::new(330.0, 290.0), Point::new(330.0, 400.0)),
            width: 110.0,
        };
        let s0 = [Point::new(190.0, 175.0), Point::new(190.0, 305.0)];
        assert!((formation_chord(&s0, 0, &passage) - 130.0).abs() < 1e-12);
        // a formation across the flow direction only: no extent along the passage line
        let along = [Point::new(190.0, 175.0), Point::new(260.0, 175.0)];
        assert!(formation_chord(&along, 1, &passage).abs() < 1e-12);
        assert_eq!(formation_chord(&s0, 5, &passage), 0.0);
    }
}
