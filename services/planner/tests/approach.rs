//! A pivot path with a straight last stretch ([`with_final_approach`]): a head pushed into a
//! port arrives along the port's axis.

mod common;

use common::rect;
use dom_planner::{plan_pivot, with_final_approach, CostKind, PlanError, PlannerParams};
use dom_proto::{Point, Scene};

/// A 400 × 300 image with a slot between two jaws, 150–250 × 100–140 and 150–250 × 160–200
/// (20 px wide inside, its axis y = 150, open at both ends).
fn scene() -> Scene {
    Scene::new(
        400.0,
        300.0,
        vec![
            rect("upper", 150.0, 100.0, 250.0, 140.0),
            rect("lower", 150.0, 160.0, 250.0, 200.0),
        ],
    )
}

fn params() -> PlannerParams {
    PlannerParams {
        iterations: 3000,
        time_budget_ms: 1e9,
        ..PlannerParams::default()
    }
}

#[test]
fn the_path_ends_with_the_straight_stretch() {
    let scene = scene();
    let goal = Point::new(200.0, 150.0);
    // the head comes from below; the port must be entered from its right end
    let start = Point::new(200.0, 260.0);
    let via = goal + Point::new(90.0, 0.0);
    let plan = plan_pivot(&scene, start, via, &params(), CostKind::Composite, 4.0).unwrap();
    let to_via = plan.length;
    let plan = with_final_approach(&scene, plan, goal).unwrap();
    let pts = plan.path.points();
    assert_eq!(pts.last(), Some(&goal));
    assert_eq!(pts[pts.len() - 2], via);
    assert!(
        (plan.length - (to_via + 90.0)).abs() < 1e-9,
        "{}",
        plan.length
    );
}

#[test]
fn a_stretch_through_an_obstacle_is_refused() {
    let scene = scene();
    let goal = Point::new(200.0, 150.0);
    let via = Point::new(200.0, 250.0); // straight up through the lower jaw
    let plan = plan_pivot(
        &scene,
        Point::new(60.0, 260.0),
        via,
        &params(),
        CostKind::Composite,
        4.0,
    )
    .unwrap();
    let e = with_final_approach(&scene, plan, goal).unwrap_err();
    assert!(matches!(e, PlanError::ApproachBlocked { .. }), "{e}");
}
