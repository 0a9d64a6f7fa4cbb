//! Contract tests of the target, transfer and planner services through Zenoh alone: query
//! their inputs, check their outputs and schema, and check that bad payloads are rejected,
//! counted, and leave the service alive.

use dom_proto::keys::Service;
use dom_proto::msg::{
    NamedPoint, PathSetRequest, PivotPlanReply, PivotPlanRequest, SceneSpec, TargetReply,
    TargetRequest, TaskPlan,
};
use dom_proto::wire::{encode, Message};
use dom_proto::{Path, Point};
use dom_runtime::typed::query;
use dom_runtime::QueryError;
use dom_tests::{raw_query, rig, scenario, start_service};
use std::time::Duration;

const T: Duration = Duration::from_secs(20);

fn target_request(name: &str) -> TargetRequest {
    let s = scenario(name);
    let (object, task) = s.closed_loop().unwrap();
    TargetRequest {
        scene: SceneSpec::of(&s),
        s0: object
            .rest_feedback()
            .into_iter()
            .map(|(id, at)| NamedPoint { id, at })
            .collect(),
        task: task.clone(),
        constraints: s.constraints.clone(),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn target_service_contract() {
    let (session, keys) = rig("target").await;
    let served = start_service(&session, &keys, Service::Target, |node, stop| async move {
        dom_target::service::serve(&node, stop).await
    })
    .await;

    let req = target_request("bending-move");
    let rep = query::<TargetRequest, TargetReply>(&session, &keys.target_rpc(), 5, &req, T)
        .await
        .unwrap();
    assert_eq!(rep.schema, TargetReply::SCHEMA);
    assert_eq!(rep.stamp_ns, 5, "the reply carries the request's stamp");
    assert_eq!(rep.body.pivot, "s1");
    assert_eq!(rep.body.status, dom_proto::msg::TargetStatus::Converged);
    assert!(rep.body.residual < 1e-4);
    assert_eq!(rep.body.s_d.len(), 3);

    // bad payloads: garbage, wrong schema, NaN inside, unknown feedback id → refused, counted
    assert!(!raw_query(&session, &keys.target_rpc(), b"garbage".to_vec()).await);
    let wrong_schema = encode(1, 0, &dom_proto::msg::VelocityCommand::zero(&[]));
    assert!(!raw_query(&session, &keys.target_rpc(), wrong_schema).await);
    let mut nan = target_request("bending-move");
    nan.s0[0].at = Point::new(f64::NAN, 0.0);
    assert!(!raw_query(&session, &keys.target_rpc(), encode(1, 0, &nan)).await);
    let mut unknown = target_request("bending-move");
    unknown.s0.retain(|p| p.id != "s3");
    match query::<TargetRequest, TargetReply>(&session, &keys.target_rpc(), 0, &unknown, T).await {
        Err(QueryError::Remote { kind, message, .. }) => {
            assert_eq!(kind, dom_proto::msg::RpcFailureKind::BadRequest);
            assert!(message.contains("s3"), "{message}");
        }
        other => panic!("expected a remote error, got {other:?}"),
    }
    // still alive and answering
    let again = query::<TargetRequest, TargetReply>(&session, &keys.target_rpc(), 6, &req, T)
        .await
        .unwrap();
    assert_eq!(again.body, rep.body, "deterministic answers");

    let stats = served.stats.clone();
    served.stop().await.unwrap();
    assert_eq!(stats.rejected_total(), 3, "{:?}", stats.rejected_by_kind());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn transfer_service_contract() {
    let (session, keys) = rig("transfer").await;
    let served = start_service(
        &session,
        &keys,
        Service::Transfer,
        |node, stop| async move { dom_transfer::service::serve(&node, stop).await },
    )
    .await;

    // an open scene: two points, a straight pivot path, no passages
    let s = scenario("narrow-passage");
    let mut scene = SceneSpec::of(&s);
    scene.obstacles.clear();
    let s0 = vec![
        NamedPoint {
            id: "s1".into(),
            at: Point::new(100.0, 200.0),
        },
        NamedPoint {
            id: "s2".into(),
            at: Point::new(100.0, 260.0),
        },
    ];
    let sd = vec![
        NamedPoint {
            id: "s1".into(),
            at: Point::new(500.0, 200.0),
        },
        NamedPoint {
            id: "s2".into(),
            at: Point::new(500.0, 260.0),
        },
    ];
    let straight = Path::straight(s0[0].at, sd[0].at).unwrap();
    let req = PathSetRequest {
        scene,
        passages: vec![],
        s0,
        sd,
        pivot: "s1".into(),
        pivot_path: straight.clone(),
        crossings: vec![],
        pivot_path_delta_p: Some(straight),
        params: s.planner.clone(),
    };
    let rep = query::<PathSetRequest, TaskPlan>(&session, &keys.transfer_rpc(), 9, &req, T)
        .await
        .unwrap();
    let plan = rep.body;
    assert_eq!(plan.method, dom_proto::msg::PlanMethod::Forward);
    assert!(plan.feasible && plan.strong_homotopic_like);
    assert_eq!(plan.ids, vec!["s1".to_string(), "s2".to_string()]);
    let p2 = plan.path_set.get("s2").unwrap();
    assert!(
        p2.start().dist(Point::new(100.0, 260.0)) < 1e-6
            && p2.end().dist(Point::new(500.0, 260.0)) < 1e-6
    );
    assert_eq!(plan.chords_px.len(), plan.crossings.len());

    // mismatched ids and garbage are refused; the service stays up
    let mut bad = req.clone();
    bad.sd.swap(0, 1);
    assert!(matches!(
        query::<PathSetRequest, TaskPlan>(&session, &keys.transfer_rpc(), 0, &bad, T).await,
        Err(QueryError::Remote { .. })
    ));
    assert!(!raw_query(&session, &keys.transfer_rpc(), b"{\"v\":1}".to_vec()).await);
    assert!(
        query::<PathSetRequest, TaskPlan>(&session, &keys.transfer_rpc(), 9, &req, T)
            .await
            .is_ok()
    );
    let stats = served.stats.clone();
    served.stop().await.unwrap();
    assert_eq!(stats.rejected_total(), 1);
}

/// The bare pivot problem of Fig. 12(b) as a planner request, iteration-bounded (as lockstep
/// regulation asks): the answer is a function of the request, not of the machine's load.
fn pivot_request(name: &str) -> PivotPlanRequest {
    let mut s = scenario(name);
    s.planner.time_budget_ms = dom_regulation::service::LOCKSTEP_PLAN_BUDGET_MS;
    PivotPlanRequest {
        scene: SceneSpec::of(&s),
        start: s.start.expect("a bare pivot problem has a start"),
        goal: s.goal.expect("a bare pivot problem has a goal"),
        clearance_px: s.planner.pivot_clearance(None),
        cost: s.planner.cost,
        params: s.planner.clone(),
        carried: None,
        approach: None,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn planner_service_contract() {
    let (session, keys) = rig("planner").await;
    let served = start_service(&session, &keys, Service::Planner, |node, stop| async move {
        dom_planner::service::serve(&node, stop).await
    })
    .await;

    // Fig. 12(b), composite cost: through the wide (100 px) passages E1–E2 and E4–E5
    let req = pivot_request("fig12b");
    let rep = query::<PivotPlanRequest, PivotPlanReply>(&session, &keys.planner_rpc(), 7, &req, T)
        .await
        .unwrap();
    assert_eq!(rep.schema, PivotPlanReply::SCHEMA);
    assert_eq!(rep.stamp_ns, 7, "the reply carries the request's stamp");
    let plan = &rep.body;
    assert_eq!(plan.path.start(), req.start);
    assert_eq!(plan.path.end(), req.goal);
    assert_eq!(plan.clearance_px, req.clearance_px);
    assert!(plan.iterations > 0 && plan.length >= req.start.dist(req.goal));
    assert!(plan.crossings.len() >= 2, "{:?}", plan.crossings);
    for w in plan.crossings.windows(2) {
        assert!(w[0].tau <= w[1].tau, "crossings in path order");
    }
    for c in &plan.crossings {
        let p = &plan.passages[c.passage];
        assert_eq!(c.obstacles, [p.a.clone(), p.b.clone()]);
        assert_eq!(c.width, p.width);
    }
    let crosses = |a: &str, b: &str| {
        plan.crossings
            .iter()
            .any(|c| c.obstacles.contains(&a.to_string()) && c.obstacles.contains(&b.to_string()))
    };
    assert!(
        crosses("E1", "E2") && crosses("E4", "E5"),
        "{:?}",
        plan.crossings
    );
    assert_eq!(plan.min_passage_width, Some(100.0));
    assert!((plan.cost - plan.length / 100.0).abs() < 1e-9 * plan.cost);

    // bad payloads: garbage and a NaN start are refused at the door (counted); a start inside
    // an obstacle is a remote bad_request
    assert!(!raw_query(&session, &keys.planner_rpc(), b"garbage".to_vec()).await);
    let mut nan = pivot_request("fig12b");
    nan.start = Point::new(f64::NAN, 240.0);
    assert!(!raw_query(&session, &keys.planner_rpc(), encode(1, 0, &nan)).await);
    let mut inside = pivot_request("fig12b");
    inside.start = Point::new(220.0, 50.0); // inside E1
    match query::<PivotPlanRequest, PivotPlanReply>(&session, &keys.planner_rpc(), 0, &inside, T)
        .await
    {
        Err(QueryError::Remote { kind, message, .. }) => {
            assert_eq!(kind, dom_proto::msg::RpcFailureKind::BadRequest);
            assert!(message.contains("E1"), "{message}");
        }
        other => panic!("expected a remote error, got {other:?}"),
    }
    // still alive and answering, deterministically: both ran every iteration (no clock
    // ended them) and gave the same path
    let again =
        query::<PivotPlanRequest, PivotPlanReply>(&session, &keys.planner_rpc(), 8, &req, T)
            .await
            .unwrap();
    assert_eq!(again.stamp_ns, 8);
    assert_eq!(
        plan.iterations, req.params.iterations,
        "every iteration ran"
    );
    assert_eq!(again.body.iterations, plan.iterations);
    assert_eq!(again.body.path, plan.path, "deterministic answers");

    let stats = served.stats.clone();
    served.stop().await.unwrap();
    assert_eq!(stats.rejected_total(), 2, "{:?}", stats.rejected_by_kind());
}
