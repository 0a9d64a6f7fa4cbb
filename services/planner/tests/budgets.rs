//! Iteration and time budgets, goal bias and the goal region.

mod common;

use common::rect;
use dom_planner::rrt::TIME_CHECK_EVERY;
use dom_planner::{plan_pivot, CostKind, PlannerParams, RrtStar};
use dom_proto::{Point, Scene};

fn scene() -> Scene {
    Scene::new(300.0, 200.0, vec![rect("A", 130.0, 40.0, 170.0, 160.0)])
}

#[test]
fn the_time_budget_stops_the_run() {
    let s = scene();
    let params = PlannerParams {
        iterations: 1_000_000,
        time_budget_ms: 1e-6, // already spent at the first clock reading
        ..PlannerParams::default()
    };
    let planner = RrtStar::new(&s, &params, CostKind::Composite, 2.0).unwrap();
    let run = planner
        .run(Point::new(20.0, 100.0), Point::new(280.0, 100.0))
        .unwrap();
    assert_eq!(run.iterations, TIME_CHECK_EVERY);
    run.tree.check_invariants(None).unwrap();
}

#[test]
fn the_iteration_budget_stops_the_run() {
    let s = scene();
    let params = PlannerParams {
        iterations: 777,
        time_budget_ms: 1e9,
        ..PlannerParams::default()
    };
    let planner = RrtStar::new(&s, &params, CostKind::Length, 2.0).unwrap();
    let run = planner
        .run(Point::new(20.0, 100.0), Point::new(280.0, 100.0))
        .unwrap();
    assert_eq!(run.iterations, 777);
    assert!(run.tree.nodes().len() <= 778);
}

#[test]
fn without_goal_bias_the_goal_region_ends_the_path_exactly_at_the_goal() {
    let s = scene();
    let goal = Point::new(280.0, 100.0);
    let params = PlannerParams {
        iterations: 4000,
        time_budget_ms: 1e9,
        goal_bias: 0.0,
        goal_radius_px: 12.0,
        ..PlannerParams::default()
    };
    let plan = plan_pivot(
        &s,
        Point::new(20.0, 100.0),
        goal,
        &params,
        CostKind::Length,
        2.0,
    )
    .unwrap();
    assert_eq!(plan.path.end(), goal);
    let pts = plan.path.points();
    let last_node = pts[pts.len() - 2];
    // the goal itself is never sampled, so the path leaves the tree inside the goal region
    assert!(last_node.dist(goal) <= 12.0 + 1e-9, "{last_node:?}");
    // around the obstacle: above or below it
    assert!(plan.length > 260.0);
    assert!(pts.iter().any(|p| p.y < 40.0 || p.y > 160.0));
}
