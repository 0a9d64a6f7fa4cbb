//! Points carried with the pivot (the grasping end-effectors) keep their clearance.

mod common;

use common::rect;
use dom_planner::{plan_pivot, plan_pivot_carrying, CarriedPoints, CostKind, PlanError};
use dom_planner::{Endpoint, PlannerParams};
use dom_proto::{Point, Scene};

/// A 400 × 300 image with one block in the middle, 160–240 × 100–200.
fn scene() -> Scene {
    Scene::new(
        400.0,
        300.0,
        vec![rect("block", 160.0, 100.0, 240.0, 200.0)],
    )
}

fn params() -> PlannerParams {
    PlannerParams {
        iterations: 3000,
        time_budget_ms: 1e9,
        ..PlannerParams::default()
    }
}

/// A plan from `start` to `goal` carrying `offset` at 12 px, unchecked within `free_near_goal_px`
/// of the goal.
fn carrying(
    start: Point,
    goal: Point,
    offset: Point,
    free_near_goal_px: f64,
) -> Result<dom_planner::PivotPlan, PlanError> {
    let carried = CarriedPoints {
        offsets: vec![offset],
        clearance_px: 12.0,
        free_near_goal_px,
    };
    plan_pivot_carrying(
        &scene(),
        start,
        goal,
        &params(),
        CostKind::Length,
        5.0,
        Some(&carried),
    )
}

/// Distance from `p` to the block, px (0 inside).
fn to_block(p: Point) -> f64 {
    let dx = (160.0 - p.x).max(p.x - 240.0).max(0.0);
    let dy = (100.0 - p.y).max(p.y - 200.0).max(0.0);
    dx.hypot(dy)
}

/// The closest any point `offset` from the path comes to the block, px.
fn carried_clearance(path: &[Point], offset: Point) -> f64 {
    let mut least = f64::INFINITY;
    for w in path.windows(2) {
        for k in 0..=20 {
            let p = w[0].lerp(w[1], k as f64 / 20.0) + offset;
            least = least.min(to_block(p));
        }
    }
    least
}

#[test]
fn the_pivot_passes_above_the_block_but_the_carried_point_would_hit_it() {
    // the pivot goes left to right just above the block; a grasp 60 px below it would run
    // through the block, so a carried plan goes round the other way
    let (start, goal) = (Point::new(60.0, 70.0), Point::new(340.0, 70.0));
    let offset = Point::new(0.0, 60.0);
    let bare = plan_pivot(&scene(), start, goal, &params(), CostKind::Length, 5.0).unwrap();
    assert!(
        carried_clearance(bare.path.points(), offset) < 1.0,
        "the bare plan should carry the point through the block"
    );
    let plan = carrying(start, goal, offset, 0.0).unwrap();
    let d = carried_clearance(plan.path.points(), offset);
    assert!(
        d >= 12.0 - 1e-6,
        "the carried point came {d:.2} px from the block"
    );
    assert!(
        plan.length > bare.length,
        "the carried path is the longer one"
    );
}

#[test]
fn a_carried_point_that_starts_close_keeps_its_own_clearance_there() {
    // the grasp starts 6 px left of the block, less than the 12 px asked for
    let start = Point::new(60.0, 150.0);
    let offset = Point::new(94.0, 0.0);
    let plan = carrying(start, Point::new(60.0, 40.0), offset, 0.0).unwrap();
    let d = carried_clearance(plan.path.points(), offset);
    assert!(d >= 6.0 - 1e-6, "came {d:.2} px from the block");
}

#[test]
fn a_carried_point_in_an_obstacle_at_the_goal_is_refused() {
    let e = carrying(
        Point::new(60.0, 40.0),
        Point::new(200.0, 90.0),
        Point::new(0.0, 60.0),
        0.0,
    )
    .unwrap_err();
    assert!(
        matches!(&e, PlanError::CarriedNotFree { which: Endpoint::Goal, obstacle, .. } if obstacle == "block"),
        "{e}"
    );
}

#[test]
fn near_the_goal_the_carried_point_is_free() {
    // the same goal as above, whose carried point lies in the block: within 70 px of the
    // goal the carried point is not checked, so the plan reaches it
    let (start, goal) = (Point::new(60.0, 40.0), Point::new(200.0, 90.0));
    let offset = Point::new(0.0, 60.0);
    let plan = carrying(start, goal, offset, 70.0).unwrap();
    // every path point farther than 70 px from the goal carries the point clear
    for w in plan.path.points().windows(2) {
        for k in 0..=20 {
            let p = w[0].lerp(w[1], k as f64 / 20.0);
            if p.dist(goal) > 70.0 + 1e-6 {
                let d = to_block(p + offset);
                assert!(
                    d >= 12.0 - 1e-6,
                    "{p:?} carries the point {d:.2} px from the block"
                );
            }
        }
    }
}
