//! Property tests: over random scenes, seeds, costs and iteration counts, the RRT* tree stays
//! a tree (rewiring never closes a parent cycle), every node's stored length, minimum passage
//! width and cost equal their recomputation from the root (subtree costs propagate), and the
//! path found keeps clearance δ.

mod common;

use common::assert_path_respects_clearance;
use dom_planner::{
    plan_pivot, random_scene, CostKind, NearKind, PlanError, PlannerParams, RrtStar, SceneGenConfig,
};
use dom_proto::Point;
use proptest::prelude::*;

fn small_scene_config() -> SceneGenConfig {
    SceneGenConfig {
        width: 240.0,
        height: 160.0,
        count: 14,
        side_px: 20.0,
        min_gap_px: 1.0,
        start: Point::new(2.0, 2.0),
        goal: Point::new(238.0, 158.0),
        keep_free_radius_px: 8.0,
        max_attempts: 50_000,
    }
}

fn cost_kind() -> impl Strategy<Value = CostKind> {
    prop_oneof![
        Just(CostKind::Composite),
        Just(CostKind::Length),
        Just(CostKind::Clearance)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn tree_stays_acyclic_and_consistent(
        scene_seed in 0u64..1000,
        seed in 0u64..1000,
        iterations in 50usize..1500,
        cost in cost_kind(),
        delta in 0.0f64..3.0,
        min_passage in 0.0f64..25.0,
        eps_open in prop_oneof![Just(None), (5.0f64..60.0).prop_map(Some)],
        step in 8.0f64..30.0,
        near in prop_oneof![Just(NearKind::KNearest), Just(NearKind::Radius)],
    ) {
        let cfg = small_scene_config();
        let scene = random_scene(scene_seed, &cfg).unwrap();
        let params = PlannerParams {
            seed,
            iterations,
            time_budget_ms: 1e9,
            step_px: step,
            near_radius_px: 40.0,
            min_passage_px: Some(min_passage),
            eps_open_px: eps_open,
            near,
            ..PlannerParams::default()
        };
        let planner = RrtStar::new(&scene, &params, cost, delta).unwrap();
        let run = planner.run(cfg.start, cfg.goal).unwrap();
        prop_assert!(run.iterations == iterations);
        let check = run.tree.check_invariants(Some(planner.passage_index()));
        prop_assert!(check.is_ok(), "{:?}", check);
        // every tree edge keeps the clearance it had to keep
        let nodes = run.tree.nodes();
        for (i, n) in nodes.iter().enumerate().skip(1) {
            let p = &nodes[n.parent.unwrap()];
            let seg = dom_proto::Segment::new(p.point, n.point);
            let c = scene.obstacles().iter().map(|o| o.polygon.dist_to_segment(&seg)).fold(f64::INFINITY, f64::min);
            let req = n.required_clearance.min(p.required_clearance);
            prop_assert!(c >= req - 1e-9, "edge to node {} has clearance {} < {}", i, c, req);
        }
        if let Some(best) = &run.best {
            prop_assert_eq!(best.path.start(), cfg.start);
            prop_assert_eq!(best.path.end(), cfg.goal);
        }
        // the public plan agrees with the run and respects δ
        match plan_pivot(&scene, cfg.start, cfg.goal, &params, cost, delta) {
            Ok(plan) => {
                let best = run.best.as_ref().unwrap();
                prop_assert_eq!(&plan.path, &best.path);
                prop_assert_eq!(plan.cost, best.cost);
                assert_path_respects_clearance(&scene, &plan, delta);
            }
            Err(PlanError::NoPath { .. }) => prop_assert!(run.best.is_none()),
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }
}

#[test]
fn rewiring_happens_and_improves_the_path() {
    // with more iterations the best cost does not get worse, and rewiring has changed parents
    let cfg = small_scene_config();
    let scene = random_scene(3, &cfg).unwrap();
    let mut last = f64::INFINITY;
    for iterations in [800, 3000] {
        let params = PlannerParams {
            seed: 5,
            iterations,
            time_budget_ms: 1e9,
            step_px: 15.0,
            ..PlannerParams::default()
        };
        let planner = RrtStar::new(&scene, &params, CostKind::Length, 1.0).unwrap();
        let run = planner.run(cfg.start, cfg.goal).unwrap();
        run.tree.check_invariants(None).unwrap();
        let best = run.best.expect("reaches the goal");
        // the straight line is a lower bound of the length
        assert!(best.cost >= cfg.start.dist(cfg.goal) - 1e-9);
        assert!(best.cost <= last + 1e-9, "{} then {}", last, best.cost);
        last = best.cost;
        // some node's parent is not the node it was steered from: some edges are longer than
        // a step only if rewiring/choose-parent connected them, which the Near radius allows
        let long = run
            .tree
            .nodes()
            .iter()
            .filter(|n| n.edge_len > params.step_px + 1e-9)
            .count();
        assert!(long > 0, "choose-parent/rewire never used a near node");
    }
}
