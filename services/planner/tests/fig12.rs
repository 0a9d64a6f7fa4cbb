//! Fig. 12 of the paper: a wall of obstacles across a 640×480 image, two columns of three
//! obstacles (E1–E3 and E4–E6) with vertical gaps, start on the left, goal on the right.
//! The length cost takes the narrow, shorter passage; the composite cost (eq. 10–11) takes
//! the wider of two vertically aligned passages, and of two equally wide ones the one giving
//! the shorter path.

mod common;

use common::{assert_path_respects_clearance, crosses, rect};
use dom_planner::{plan_pivot, CostKind, NearKind, PivotPlan, PlannerParams};
use dom_proto::{Point, Scene};

const W: f64 = 640.0;
const H: f64 = 480.0;
const DELTA: f64 = 2.0;

/// A column of three boxes between x0 and x1 leaving the gaps `(top0, bottom0)` and
/// `(top1, bottom1)` (y ranges); the first and last box touch the top and bottom walls, so
/// the only ways through are the two gaps.
fn column(names: [&str; 3], x0: f64, x1: f64, gaps: [(f64, f64); 2]) -> Vec<dom_proto::Obstacle> {
    vec![
        rect(names[0], x0, 0.0, x1, gaps[0].0),
        rect(names[1], x0, gaps[0].1, x1, gaps[1].0),
        rect(names[2], x0, gaps[1].1, x1, H),
    ]
}

fn scene(col1: [(f64, f64); 2], col2: [(f64, f64); 2]) -> Scene {
    let mut obs = column(["E1", "E2", "E3"], 200.0, 240.0, col1);
    obs.extend(column(["E4", "E5", "E6"], 400.0, 440.0, col2));
    Scene::new(W, H, obs)
}

fn plan(scene: &Scene, cost: CostKind, seed: u64) -> PivotPlan {
    let params = PlannerParams {
        seed,
        iterations: 6000,
        time_budget_ms: 1e9, // iteration-bounded: deterministic
        ..PlannerParams::default()
    };
    let p = plan_pivot(
        scene,
        Point::new(60.0, 240.0),
        Point::new(580.0, 240.0),
        &params,
        cost,
        DELTA,
    )
    .expect("a path exists");
    assert_eq!(p.path.start(), Point::new(60.0, 240.0));
    assert_eq!(p.path.end(), Point::new(580.0, 240.0));
    assert_path_respects_clearance(scene, &p, DELTA);
    p
}

/// Fig. 12(a)/(b): narrow gaps (40 px) on the straight line, wide gaps (80 px) below.
fn scene_b() -> Scene {
    scene(
        [(220.0, 260.0), (330.0, 410.0)],
        [(220.0, 260.0), (330.0, 410.0)],
    )
}

#[test]
fn length_cost_takes_the_narrow_short_passages() {
    let s = scene_b();
    for seed in [1, 2] {
        let p = plan(&s, CostKind::Length, seed);
        assert!(crosses(&p, "E1", "E2"), "seed {seed}: {:?}", p.crossings);
        assert!(crosses(&p, "E4", "E5"), "seed {seed}: {:?}", p.crossings);
        assert!(!crosses(&p, "E2", "E3") && !crosses(&p, "E5", "E6"));
        assert_eq!(p.min_passage_width, Some(40.0));
        // near the straight-line length 520 px
        assert!(p.length < 540.0, "length {}", p.length);
    }
}

#[test]
fn composite_cost_takes_the_wider_aligned_passages() {
    let s = scene_b();
    for seed in [1, 2] {
        let p = plan(&s, CostKind::Composite, seed);
        assert!(crosses(&p, "E2", "E3"), "seed {seed}: {:?}", p.crossings);
        assert!(crosses(&p, "E5", "E6"), "seed {seed}: {:?}", p.crossings);
        assert!(!crosses(&p, "E1", "E2") && !crosses(&p, "E4", "E5"));
        assert_eq!(p.min_passage_width, Some(80.0));
        assert!((p.cost - p.length / 80.0).abs() < 1e-9 * p.cost);
    }
}

#[test]
fn composite_cost_takes_the_shorter_of_equal_passages() {
    // Fig. 12(c): column 1 as before (the wide gap is low), column 2 has two 60 px gaps, one
    // high and one low; the low one continues the path through column 1's wide gap.
    let s = scene(
        [(220.0, 260.0), (330.0, 410.0)],
        [(100.0, 160.0), (340.0, 400.0)],
    );
    let p = plan(&s, CostKind::Composite, 1);
    assert!(crosses(&p, "E2", "E3"), "{:?}", p.crossings);
    assert!(crosses(&p, "E5", "E6"), "{:?}", p.crossings);
    assert!(!crosses(&p, "E4", "E5"));
    assert_eq!(p.min_passage_width, Some(60.0));

    // Mirrored: column 1's wide gap is high, so the high 60 px gap of column 2 is shorter.
    let s = scene(
        [(70.0, 150.0), (220.0, 260.0)],
        [(80.0, 140.0), (320.0, 380.0)],
    );
    let p = plan(&s, CostKind::Composite, 1);
    assert!(crosses(&p, "E1", "E2"), "{:?}", p.crossings);
    assert!(crosses(&p, "E4", "E5"), "{:?}", p.crossings);
    assert!(!crosses(&p, "E5", "E6"));
    assert_eq!(p.min_passage_width, Some(60.0));
}

#[test]
fn same_seed_same_plan() {
    let s = scene_b();
    let a = plan(&s, CostKind::Composite, 7);
    let b = plan(&s, CostKind::Composite, 7);
    assert_eq!(a.path, b.path);
    assert_eq!(a.cost, b.cost);
    assert_eq!(a.crossings, b.crossings);
    assert_eq!(a.nodes, b.nodes);
}

#[test]
fn crossings_are_ordered_and_on_the_path() {
    let s = scene_b();
    let p = plan(&s, CostKind::Composite, 3);
    assert!(p.crossings.len() >= 2);
    for w in p.crossings.windows(2) {
        assert!(w[0].tau <= w[1].tau);
    }
    for c in &p.crossings {
        let passage = &p.passages[c.passage];
        assert_eq!(c.width, passage.width);
        assert_eq!(c.obstacles, [passage.a.clone(), passage.b.clone()]);
        // the crossing point is on the path at τ and on the passage segment
        assert!(p.path.point_at(c.tau).dist(c.point) < 1e-6, "{c:?}");
        assert!(passage.segment.dist_to_point(c.point) < 1e-9);
    }
    // the column-1 gap is crossed before the column-2 gap
    let tau = |a: &str, b: &str| {
        p.crossings
            .iter()
            .find(|c| c.obstacles == [a.to_string(), b.to_string()])
            .map(|c| c.tau)
            .unwrap()
    };
    assert!(tau("E2", "E3") < tau("E5", "E6"));
    // ≈ x = 200..240 is about a third of the way
    let t = tau("E2", "E3");
    let x = p.path.point_at(t).x;
    assert!((200.0..=240.0).contains(&x), "crossing at x = {x}");
}

#[test]
fn the_radius_near_makes_the_same_choices() {
    // Fig. 12(b) with the radius variant of Near instead of the default k-nearest one
    let s = scene_b();
    for (cost, pair, width) in [
        (CostKind::Composite, ("E2", "E3"), 80.0),
        (CostKind::Length, ("E1", "E2"), 40.0),
    ] {
        let params = PlannerParams {
            seed: 1,
            iterations: 6000,
            time_budget_ms: 1e9,
            near: NearKind::Radius,
            ..PlannerParams::default()
        };
        let p = plan_pivot(
            &s,
            Point::new(60.0, 240.0),
            Point::new(580.0, 240.0),
            &params,
            cost,
            DELTA,
        )
        .expect("a path exists");
        assert_path_respects_clearance(&s, &p, DELTA);
        assert!(crosses(&p, pair.0, pair.1), "{cost:?}: {:?}", p.crossings);
        assert_eq!(p.min_passage_width, Some(width));
    }
}
