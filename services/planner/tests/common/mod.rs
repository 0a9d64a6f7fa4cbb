//! Shared helpers of the planner's integration tests.
#![allow(dead_code)]

use dom_planner::PivotPlan;
use dom_proto::{Obstacle, Point, Polygon, Scene};

/// An axis-aligned box obstacle from its corners.
pub fn rect(name: &str, x0: f64, y0: f64, x1: f64, y1: f64) -> Obstacle {
    Obstacle {
        name: name.into(),
        polygon: Polygon::rect(Point::new(x0, y0), Point::new(x1 - x0, y1 - y0)),
    }
}

/// Whether the plan crosses the passage between obstacles `a` and `b`.
pub fn crosses(plan: &PivotPlan, a: &str, b: &str) -> bool {
    plan.crossings.iter().any(|c| {
        (c.obstacles[0] == a && c.obstacles[1] == b) || (c.obstacles[0] == b && c.obstacles[1] == a)
    })
}

/// Checks that every edge of the plan's path keeps clearance δ (edges at the start or goal:
/// the smaller of δ and that end point's own clearance), with the exact polygon distances of
/// dom-proto. Returns the smallest edge clearance found.
pub fn assert_path_respects_clearance(scene: &Scene, plan: &PivotPlan, delta: f64) -> f64 {
    let pts = plan.path.points();
    let (start, goal) = (pts[0], *pts.last().unwrap());
    let c_start = scene.clearance(start).0;
    let c_goal = scene.clearance(goal).0;
    let mut min_c = f64::INFINITY;
    for (k, seg) in plan.path.segments().enumerate() {
        let mut req = delta;
        if k == 0 {
            req = req.min(c_start);
        }
        if k + 2 == pts.len() {
            req = req.min(c_goal);
        }
        let c = scene
            .obstacles()
            .iter()
            .map(|o| o.polygon.dist_to_segment(&seg))
            .fold(f64::INFINITY, f64::min);
        assert!(c > 0.0, "edge {k} {seg:?} touches an obstacle");
        assert!(
            c >= req - 1e-9,
            "edge {k} {seg:?} has clearance {c} < {req}"
        );
        for p in [seg.a, seg.b] {
            assert!(scene.in_image(p), "vertex {p:?} outside the image");
        }
        min_c = min_c.min(c);
    }
    min_c
}
