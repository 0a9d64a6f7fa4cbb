//! The composite cost Len/f_P has no optimal substructure: the cheapest path to a point need
//! not be the best prefix for the points beyond it. A planner keeping one (the cheapest) label
//! per tree point loses the better goal path in a scene built for it; the Pareto labels of
//! (length, narrowest width) keep it.

mod common;

use common::rect;
use dom_planner::{plan_pivot, CostKind, PlannerParams, RrtStar};
use dom_proto::{Point, Scene};

/// 640 × 300 px. A wall at x = 300–320 with an open doorway O (y = 130–175, 45 px: wider
/// than ε̄_P = 40 px, so no passage) leads to the goal room on the right. A divider
/// (x = 150–288, y = 118–142) splits the approach: from the start, just above it, the short
/// way A goes down the 12 px slot between the divider and the wall's upper part (a passage
/// of 12 px) into O; the long way B goes round the divider's left end and back under it,
/// entering O past the 35 px gap between the divider and the wall's lower part.
///
/// At O, A costs about (50 + 40) / 12 ≈ 7.5 and B about 340 / 35 ≈ 9.7: every point in and
/// just around O is cheapest through A, so one label per point carries A into the goal room.
/// But the goal is 300 px further on, where A costs about 380 / 12 ≈ 32 and B
/// about 670 / 35 ≈ 19.
fn scene() -> Scene {
    Scene::new(
        640.0,
        300.0,
        vec![
            rect("Wtop", 300.0, 0.0, 320.0, 130.0),
            rect("Wbot", 300.0, 175.0, 320.0, 300.0),
            rect("Div", 150.0, 118.0, 288.0, 142.0),
        ],
    )
}

fn params(seed: u64) -> PlannerParams {
    PlannerParams {
        seed,
        iterations: 6000,
        time_budget_ms: 1e9,
        min_passage_px: Some(5.0),
        eps_open_px: Some(40.0),
        ..PlannerParams::default()
    }
}

const START: Point = Point { x: 294.0, y: 90.0 };
const GOAL: Point = Point { x: 620.0, y: 152.0 };

#[test]
fn the_composite_plan_takes_the_wide_way_that_is_cheaper_at_the_goal() {
    let s = scene();
    for seed in 1..=3 {
        let plan = plan_pivot(&s, START, GOAL, &params(seed), CostKind::Composite, 1.0).unwrap();
        let w = plan.min_passage_width.unwrap_or(f64::INFINITY);
        // through the slot the narrowest passage is 12 px; the long way keeps 35 px
        assert!(
            w > 30.0,
            "seed {seed}: took the narrow way (w = {w:.2}, cost {:.3}, length {:.1})",
            plan.cost,
            plan.length
        );
        assert!(plan.cost < 22.0, "seed {seed}: cost {:.3}", plan.cost);
    }
}

#[test]
fn one_label_per_point_loses_it() {
    // the same runs with one label per point: the plain RRT* rewiring keeps the cheapest
    // prefix at O and so the narrow way
    let s = scene();
    for seed in 1..=3 {
        let planner = RrtStar::new(&s, &params(seed), CostKind::Composite, 1.0)
            .unwrap()
            .with_labels(1);
        let one = planner.run(START, GOAL).unwrap().best.unwrap();
        let planner = RrtStar::new(&s, &params(seed), CostKind::Composite, 1.0).unwrap();
        let run = planner.run(START, GOAL).unwrap();
        run.tree
            .check_invariants(Some(planner.passage_index()))
            .unwrap();
        let many = run.best.unwrap();
        assert!(one.min_passage_width < 15.0, "seed {seed}: {one:?}");
        assert!(
            many.cost < 0.8 * one.cost,
            "seed {seed}: {} vs {}",
            many.cost,
            one.cost
        );
    }
}
