//! Bad input gives typed errors, never a panic.

mod common;

use common::rect;
use dom_planner::{plan_pivot, CostKind, Endpoint, PlanError, PlannerParams};
use dom_proto::{Point, Scene};

fn scene() -> Scene {
    Scene::new(200.0, 100.0, vec![rect("A", 80.0, 20.0, 120.0, 80.0)])
}

fn plan(
    start: Point,
    goal: Point,
    params: &PlannerParams,
    clearance: f64,
) -> Result<dom_planner::PivotPlan, PlanError> {
    plan_pivot(
        &scene(),
        start,
        goal,
        params,
        CostKind::Composite,
        clearance,
    )
}

fn quick() -> PlannerParams {
    PlannerParams {
        iterations: 300,
        time_budget_ms: 1e9,
        ..PlannerParams::default()
    }
}

#[test]
fn start_or_goal_in_an_obstacle() {
    let e = plan(
        Point::new(100.0, 50.0),
        Point::new(190.0, 50.0),
        &quick(),
        2.0,
    )
    .unwrap_err();
    assert!(
        matches!(e, PlanError::NotFree { which: Endpoint::Start, ref obstacle, .. } if obstacle == "A"),
        "{e}"
    );
    let e = plan(
        Point::new(10.0, 50.0),
        Point::new(80.0, 50.0),
        &quick(),
        2.0,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            PlanError::NotFree {
                which: Endpoint::Goal,
                ..
            }
        ),
        "{e}"
    );
    // on the image border: touching a wall
    let e = plan(
        Point::new(0.0, 50.0),
        Point::new(190.0, 50.0),
        &quick(),
        2.0,
    )
    .unwrap_err();
    assert!(
        matches!(e, PlanError::NotFree { which: Endpoint::Start, ref obstacle, .. } if obstacle == "wall_left"),
        "{e}"
    );
}

#[test]
fn non_finite_and_outside_points() {
    let e = plan(
        Point::new(f64::NAN, 50.0),
        Point::new(190.0, 50.0),
        &quick(),
        2.0,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            PlanError::NotFinite {
                which: Endpoint::Start,
                ..
            }
        ),
        "{e}"
    );
    let e = plan(
        Point::new(10.0, 50.0),
        Point::new(190.0, f64::INFINITY),
        &quick(),
        2.0,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            PlanError::NotFinite {
                which: Endpoint::Goal,
                ..
            }
        ),
        "{e}"
    );
    let e = plan(
        Point::new(10.0, 50.0),
        Point::new(250.0, 50.0),
        &quick(),
        2.0,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            PlanError::OutsideImage {
                which: Endpoint::Goal,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn bad_parameters() {
    let (s, g) = (Point::new(10.0, 50.0), Point::new(190.0, 50.0));
    let e = plan(s, g, &quick(), f64::NAN).unwrap_err();
    assert!(
        matches!(
            e,
            PlanError::BadParameter {
                name: "clearance",
                ..
            }
        ),
        "{e}"
    );
    let e = plan(s, g, &quick(), -1.0).unwrap_err();
    assert!(
        matches!(
            e,
            PlanError::BadParameter {
                name: "clearance",
                ..
            }
        ),
        "{e}"
    );
    let p = PlannerParams {
        step_px: f64::NAN,
        ..quick()
    };
    assert!(matches!(
        plan(s, g, &p, 2.0),
        Err(PlanError::BadParameter {
            name: "step_px",
            ..
        })
    ));
    let p = PlannerParams {
        goal_bias: 1.5,
        ..quick()
    };
    assert!(matches!(
        plan(s, g, &p, 2.0),
        Err(PlanError::BadParameter {
            name: "goal_bias",
            ..
        })
    ));
    let p = PlannerParams {
        iterations: 0,
        ..quick()
    };
    assert!(matches!(
        plan(s, g, &p, 2.0),
        Err(PlanError::BadParameter {
            name: "iterations",
            ..
        })
    ));
    let p = PlannerParams {
        eps_open_px: Some(0.0),
        ..quick()
    };
    assert!(matches!(
        plan(s, g, &p, 2.0),
        Err(PlanError::BadParameter {
            name: "eps_open_px",
            ..
        })
    ));
    // (Scene::new itself panics on a non-finite size, so the field is spoiled afterwards)
    let mut bad = Scene::new(200.0, 100.0, vec![]);
    bad.width = f64::NAN;
    let e = plan_pivot(&bad, s, g, &quick(), CostKind::Length, 2.0).unwrap_err();
    assert!(matches!(e, PlanError::BadScene { .. }), "{e}");
}

#[test]
fn unreachable_goal_is_no_path() {
    // the goal sits inside a closed ring of four boxes
    let ring = vec![
        rect("N", 140.0, 20.0, 190.0, 30.0),
        rect("S", 140.0, 70.0, 190.0, 80.0),
        rect("Wst", 140.0, 20.0, 150.0, 80.0),
        rect("E", 180.0, 20.0, 190.0, 80.0),
    ];
    let s = Scene::new(200.0, 100.0, ring);
    let e = plan_pivot(
        &s,
        Point::new(10.0, 50.0),
        Point::new(165.0, 50.0),
        &quick(),
        CostKind::Composite,
        1.0,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            PlanError::NoPath {
                iterations: 300,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn a_delta_larger_than_the_gap_blocks_it() {
    // a 20 px slot through a wall: passable with δ = 5, not with δ = 12 (needs 24 px)
    let s = Scene::new(
        200.0,
        100.0,
        vec![
            rect("T", 90.0, 0.0, 110.0, 40.0),
            rect("B", 90.0, 60.0, 110.0, 100.0),
        ],
    );
    let (a, b) = (Point::new(20.0, 50.0), Point::new(180.0, 50.0));
    let params = PlannerParams {
        iterations: 3000,
        time_budget_ms: 1e9,
        ..PlannerParams::default()
    };
    assert!(plan_pivot(&s, a, b, &params, CostKind::Length, 5.0).is_ok());
    let e = plan_pivot(&s, a, b, &params, CostKind::Length, 12.0).unwrap_err();
    assert!(matches!(e, PlanError::NoPath { .. }), "{e}");
}
