//! End-to-end tests of Algorithm 5.

use super::*;
use dom_proto::scenario::{FeatureSpec, ShapeConstraint};
use dom_proto::{Obstacle, Polygon, Scenario};

fn p(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

fn rect(name: &str, x: f64, y: f64, w: f64, h: f64) -> Obstacle {
    Obstacle {
        name: name.into(),
        polygon: Polygon::rect(p(x, y), p(w, h)),
    }
}

/// A ⊔-shaped box of three wall rectangles: interior x ∈ (260, 440), bottom wall at y = 390,
/// open at the top.
fn box_scene() -> Scene {
    Scene::new(
        640.0,
        480.0,
        vec![
            rect("left", 245.0, 200.0, 15.0, 205.0),
            rect("right", 440.0, 200.0, 15.0, 205.0),
            rect("bottom", 245.0, 390.0, 210.0, 15.0),
        ],
    )
}

fn named(v: &[(&str, Point)]) -> Vec<(String, Point)> {
    v.iter().map(|(i, q)| (i.to_string(), *q)).collect()
}

fn get(r: &[(String, Point)], id: &str) -> Point {
    r.iter().find(|(i, _)| i == id).unwrap().1
}

/// The bending-move task of §VI-D: strip s2 — s1 — s3 (straight, sides 80 px), s1 complete
/// with a target inside the box, α_d = 100°, side length change ≤ 2 %.
fn bending() -> (Vec<(String, Point)>, TaskSpec, Constraints) {
    let s0 = named(&[
        ("s1", p(120.0, 100.0)),
        ("s2", p(40.0, 100.0)),
        ("s3", p(200.0, 100.0)),
    ]);
    let task = TaskSpec {
        features: vec![
            FeatureSpec::Point {
                point: "s1".into(),
                target: p(350.0, 320.0),
            },
            FeatureSpec::Angle {
                vertex: "s1".into(),
                a: "s2".into(),
                b: "s3".into(),
                target_deg: 100.0,
            },
        ],
        pivot: None,
    };
    let constraints = Constraints {
        shape: vec![
            ShapeConstraint::LengthRatio {
                a: "s1".into(),
                b: "s2".into(),
                max_change: 0.02,
            },
            ShapeConstraint::LengthRatio {
                a: "s1".into(),
                b: "s3".into(),
                max_change: 0.02,
            },
        ],
        ..Constraints::default()
    };
    (s0, task, constraints)
}

fn angle_at(v: Point, a: Point, b: Point) -> f64 {
    let (u, w) = (a - v, b - v);
    (u.dot(w) / (u.norm() * w.norm())).acos()
}

fn mean_clearance(scene: &Scene, r: &TargetResult, ids: &[&str]) -> f64 {
    ids.iter()
        .map(|i| scene.clearance(get(&r.s_d, i)).0)
        .sum::<f64>()
        / ids.len() as f64
}

fn check_bending_solution(scene: &Scene, r: &TargetResult, clearance: f64) {
    assert_eq!(r.status, SolveStatus::Converged, "{r:?}");
    assert_eq!(r.pivot, "s1");
    let (s1, s2, s3) = (get(&r.s_d, "s1"), get(&r.s_d, "s2"), get(&r.s_d, "s3"));
    assert_eq!(s1, p(350.0, 320.0));
    let alpha = angle_at(s1, s2, s3);
    assert!(
        (alpha - 100f64.to_radians()).abs() < 1e-4,
        "angle {}°",
        alpha.to_degrees()
    );
    for s in [s2, s3] {
        let ratio = s.dist(s1) / 80.0;
        assert!(
            (0.98 - 1e-6..=1.02 + 1e-6).contains(&ratio),
            "ratio {ratio}"
        );
    }
    for s in [s1, s2, s3] {
        let (d, _) = scene.clearance(s);
        assert!(d >= clearance - 1e-5, "point {s:?} clearance {d}");
        assert!(scene.obstacles().iter().all(|o| !o.polygon.contains(s)));
    }
    assert!(r.residual < 1e-4 && r.max_violation < 1e-5, "{r:?}");
}

#[test]
fn bending_move_satisfies_angle_lengths_and_clearance() {
    let scene = box_scene();
    let (s0, task, constraints) = bending();
    let r = determine_target(&scene, &s0, &task, &constraints, &TargetParams::default()).unwrap();
    check_bending_solution(&scene, &r, constraints.do_obstacle_px);
    // S_ref is S₀ translated by v (one complete point → R = I): the straight strip at the
    // target, whose ends are only 10 px from the side walls (infeasible for c₁ = 15 px).
    assert_eq!(r.rotation_rad, 0.0);
    assert_eq!(get(&r.s_ref, "s2"), p(270.0, 320.0));
    assert_eq!(get(&r.s_ref, "s3"), p(430.0, 320.0));
    // The strip bends towards the open top of the box, away from the bottom wall.
    let (s1, s2, s3) = (get(&r.s_d, "s1"), get(&r.s_d, "s2"), get(&r.s_d, "s3"));
    assert!(s2.y < s1.y && s3.y < s1.y, "{s2:?} {s3:?}");
    assert!(r.iterations > 0);
    // The reported objective matches its definition.
    let d = (s2.dist(p(270.0, 320.0)) + s3.dist(p(430.0, 320.0))) / 2.0;
    let c = (scene.clearance(s2).0 + scene.clearance(s3).0) / 2.0;
    assert!((r.objective - (0.5 * d - 0.5 * c)).abs() < 1e-9);
    // And it serialises.
    let json = serde_json::to_string(&r).unwrap();
    assert!(json.contains("\"pivot\":\"s1\"") && json.contains("converged"));
}

#[test]
fn bending_move_with_larger_clearance_override() {
    let scene = box_scene();
    let (s0, task, constraints) = bending();
    let params = TargetParams {
        clearance_px: Some(20.0),
        ..TargetParams::default()
    };
    let r = determine_target(&scene, &s0, &task, &constraints, &params).unwrap();
    check_bending_solution(&scene, &r, 20.0);
}

#[test]
fn lambda_towards_one_moves_bending_points_no_closer_to_obstacles() {
    let scene = box_scene();
    let (s0, task, constraints) = bending();
    let run = |lambda| {
        let params = TargetParams {
            lambda,
            ..TargetParams::default()
        };
        determine_target(&scene, &s0, &task, &constraints, &params).unwrap()
    };
    let (lo, hi) = (run(0.05), run(0.95));
    check_bending_solution(&scene, &lo, 15.0);
    check_bending_solution(&scene, &hi, 15.0);
    let (clo, chi) = (
        mean_clearance(&scene, &lo, &["s2", "s3"]),
        mean_clearance(&scene, &hi, &["s2", "s3"]),
    );
    assert!(chi >= clo - 1e-6, "λ=0.95: {chi}, λ=0.05: {clo}");
}

#[test]
fn lambda_towards_one_pushes_incomplete_points_away_from_the_obstacle() {
    // s1 is fixed; s2 must stay 100 px from it. Its reference (400, 240) lies 18 px from the
    // corner (410, 255) of a block below-right of it, so moving up along the circle gains
    // clearance at 5/6 of the rate at which it leaves the reference.
    let scene = Scene::new(640.0, 480.0, vec![rect("block", 410.0, 255.0, 40.0, 40.0)]);
    let s0 = named(&[("s1", p(100.0, 100.0)), ("s2", p(200.0, 100.0))]);
    let task = TaskSpec {
        features: vec![
            FeatureSpec::Point {
                point: "s1".into(),
                target: p(300.0, 240.0),
            },
            FeatureSpec::Distance {
                a: "s1".into(),
                b: "s2".into(),
                target: 100.0,
            },
        ],
        pivot: None,
    };
    let constraints = Constraints::default();
    let mut last = f64::NEG_INFINITY;
    for lambda in [0.05, 0.5, 0.95] {
        let params = TargetParams {
            lambda,
            ..TargetParams::default()
        };
        let r = determine_target(&scene, &s0, &task, &constraints, &params).unwrap();
        assert_eq!(r.status, SolveStatus::Converged, "{r:?}");
        let s2 = get(&r.s_d, "s2");
        assert!((s2.dist(p(300.0, 240.0)) - 100.0).abs() < 1e-6);
        let c = scene.clearance(s2).0;
        assert!(c >= last - 1e-6, "λ = {lambda}: clearance {c} < {last}");
        if lambda == 0.05 {
            // Nearly no obstacle weight: s2 stays at its reference (400, 240).
            assert!(s2.dist(p(400.0, 240.0)) < 1.0, "{s2:?}");
        }
        if lambda == 0.95 {
            assert!(c > 100.0, "λ = 0.95 keeps s2 only {c} px from obstacles");
        }
        last = c;
    }
}

#[test]
fn every_point_complete_gives_the_targets_without_a_solve() {
    let scene = box_scene();
    let s0 = named(&[("a", p(10.0, 10.0)), ("b", p(50.0, 10.0))]);
    let task = TaskSpec {
        features: vec![
            FeatureSpec::Point {
                point: "a".into(),
                target: p(100.0, 100.0),
            },
            FeatureSpec::Point {
                point: "b".into(),
                target: p(100.0, 140.0),
            },
        ],
        pivot: None,
    };
    let r = determine_target(
        &scene,
        &s0,
        &task,
        &Constraints::default(),
        &TargetParams::default(),
    )
    .unwrap();
    assert_eq!(
        r.s_d,
        named(&[("a", p(100.0, 100.0)), ("b", p(100.0, 140.0))])
    );
    assert_eq!(r.iterations, 0);
    assert_eq!(r.objective, 0.0);
    assert_eq!(r.status, SolveStatus::Converged);
    // Two complete points rotated by 90° (clockwise on screen).
    assert!((r.rotation_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
}

#[test]
fn centroid_feature_determines_the_free_point() {
    let scene = Scene::new(640.0, 480.0, vec![]);
    let s0 = named(&[("s1", p(100.0, 100.0)), ("s2", p(160.0, 100.0))]);
    let task = TaskSpec {
        features: vec![
            FeatureSpec::Point {
                point: "s1".into(),
                target: p(300.0, 200.0),
            },
            FeatureSpec::Centroid {
                points: vec!["s1".into(), "s2".into()],
                target: p(320.0, 230.0),
            },
        ],
        pivot: None,
    };
    let r = determine_target(
        &scene,
        &s0,
        &task,
        &Constraints::default(),
        &TargetParams::default(),
    )
    .unwrap();
    assert_eq!(r.status, SolveStatus::Converged);
    assert!(get(&r.s_d, "s2").dist(p(340.0, 260.0)) < 1e-6, "{r:?}");
}

#[test]
fn impossible_task_is_reported_infeasible() {
    // The distance target needs a 100 % stretch but the length may change by 2 % only.
    let scene = Scene::new(640.0, 480.0, vec![]);
    let s0 = named(&[("s1", p(100.0, 100.0)), ("s2", p(200.0, 100.0))]);
    let task = TaskSpec {
        features: vec![
            FeatureSpec::Point {
                point: "s1".into(),
                target: p(300.0, 240.0),
            },
            FeatureSpec::Distance {
                a: "s1".into(),
                b: "s2".into(),
                target: 200.0,
            },
        ],
        pivot: None,
    };
    let constraints = Constraints {
        shape: vec![ShapeConstraint::LengthRatio {
            a: "s1".into(),
            b: "s2".into(),
            max_change: 0.02,
        }],
        ..Constraints::default()
    };
    let r = determine_target(&scene, &s0, &task, &constraints, &TargetParams::default()).unwrap();
    assert!(
        matches!(
            r.status,
            SolveStatus::Infeasible | SolveStatus::MaxIterations
        ),
        "{r:?}"
    );
    // The ℓ1 merit trades the two off; what is left is clearly not feasible.
    assert!(r.residual + r.max_violation > 0.5, "{r:?}");

    // A complete target inside an obstacle is the task's choice: reported, not solved.
    let scene = Scene::new(640.0, 480.0, vec![rect("b", 280.0, 220.0, 40.0, 40.0)]);
    let task = TaskSpec {
        features: vec![FeatureSpec::Point {
            point: "s1".into(),
            target: p(300.0, 240.0),
        }],
        pivot: None,
    };
    let r = determine_target(
        &scene,
        &s0,
        &task,
        &Constraints::default(),
        &TargetParams::default(),
    )
    .unwrap();
    // The free point s2 is unconstrained and λ = 0.5 makes its objective flat along the ray
    // away from the nearest wall, so it may stop on the iteration limit.
    assert!(
        matches!(
            r.status,
            SolveStatus::Converged | SolveStatus::MaxIterations
        ),
        "{r:?}"
    );
    assert!(r.complete_clearance_violation >= 15.0, "{r:?}");
    assert_eq!(r.max_violation, 0.0);

    // Two point targets that contradict a distance term between them: inconsistent task.
    let task = TaskSpec {
        features: vec![
            FeatureSpec::Point {
                point: "s1".into(),
                target: p(100.0, 100.0),
            },
            FeatureSpec::Point {
                point: "s2".into(),
                target: p(150.0, 100.0),
            },
            FeatureSpec::Distance {
                a: "s1".into(),
                b: "s2".into(),
                target: 80.0,
            },
        ],
        pivot: None,
    };
    let r = determine_target(
        &scene,
        &s0,
        &task,
        &Constraints::default(),
        &TargetParams::default(),
    )
    .unwrap();
    assert_eq!(r.status, SolveStatus::Infeasible);
    assert!((r.residual - 30.0).abs() < 1e-9);
}

#[test]
fn explicit_pivot_is_used() {
    let scene = Scene::new(640.0, 480.0, vec![]);
    let s0 = named(&[
        ("s1", p(100.0, 100.0)),
        ("s2", p(200.0, 100.0)),
        ("s3", p(150.0, 150.0)),
    ]);
    let task = TaskSpec {
        features: vec![
            FeatureSpec::Point {
                point: "s1".into(),
                target: p(300.0, 300.0),
            },
            FeatureSpec::Point {
                point: "s2".into(),
                target: p(400.0, 300.0),
            },
        ],
        pivot: Some("s2".into()),
    };
    // λ = 0.3: D dominates (with λ = 0.5 the objective of an unconstrained free point is
    // flat along the ray away from the nearest wall).
    let params = TargetParams {
        lambda: 0.3,
        ..TargetParams::default()
    };
    let r = determine_target(&scene, &s0, &task, &Constraints::default(), &params).unwrap();
    assert_eq!(r.pivot, "s2");
    // Pure translation by v = s_d,2 − s_0,2 = (200, 200).
    assert!(get(&r.s_ref, "s3").dist(p(350.0, 350.0)) < 1e-9);
    // s3 is free and unconstrained by features: it stays (nearly) at its reference.
    assert_eq!(r.status, SolveStatus::Converged, "{r:?}");
    assert!(get(&r.s_d, "s3").dist(p(350.0, 350.0)) < 1.0, "{r:?}");
}

#[test]
fn bad_input_is_a_typed_error() {
    let scene = box_scene();
    let (s0, task, constraints) = bending();
    let params = TargetParams::default();

    let mut t = task.clone();
    t.features.push(FeatureSpec::Point {
        point: "s9".into(),
        target: p(0.0, 0.0),
    });
    assert!(matches!(
        determine_target(&scene, &s0, &t, &constraints, &params),
        Err(TargetError::UnknownId { ref id, .. }) if id == "s9"
    ));

    let mut bad = s0.clone();
    bad[1].1.x = f64::NAN;
    assert!(matches!(
        determine_target(&scene, &bad, &task, &constraints, &params),
        Err(TargetError::NonFinite { .. })
    ));

    let mut t = task.clone();
    t.features[0] = FeatureSpec::Point {
        point: "s1".into(),
        target: p(f64::INFINITY, 0.0),
    };
    assert!(matches!(
        determine_target(&scene, &s0, &t, &constraints, &params),
        Err(TargetError::NonFinite { .. })
    ));

    let p_bad = TargetParams {
        lambda: 1.5,
        ..TargetParams::default()
    };
    assert!(matches!(
        determine_target(&scene, &s0, &task, &constraints, &p_bad),
        Err(TargetError::InvalidParam { name: "lambda", .. })
    ));
    let p_nan = TargetParams {
        lambda: f64::NAN,
        ..TargetParams::default()
    };
    assert!(matches!(
        determine_target(&scene, &s0, &task, &constraints, &p_nan),
        Err(TargetError::InvalidParam { .. })
    ));

    let mut c = constraints.clone();
    c.shape.push(ShapeConstraint::LengthRatio {
        a: "s1".into(),
        b: "nope".into(),
        max_change: 0.02,
    });
    assert!(matches!(
        determine_target(&scene, &s0, &task, &c, &params),
        Err(TargetError::UnknownId { .. })
    ));

    let angle_only = TaskSpec {
        features: vec![task.features[1].clone()],
        pivot: None,
    };
    assert_eq!(
        determine_target(&scene, &s0, &angle_only, &constraints, &params),
        Err(TargetError::NotComplete)
    );

    let mut dup = s0.clone();
    dup[2].0 = "s1".into();
    assert!(matches!(
        determine_target(&scene, &dup, &task, &constraints, &params),
        Err(TargetError::DuplicateId { .. })
    ));
}

#[test]
fn shipped_bending_move_scenario() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../sim/scenarios/bending-move.toml"
    );
    let Ok(sc) = Scenario::load(path) else {
        // The scenario belongs to dom-sim; without it there is nothing to check here.
        return;
    };
    let (object, task) = sc.closed_loop().unwrap();
    let scene = sc.scene();
    let s0 = object.rest_feedback();
    let r = determine_target(&scene, &s0, task, &sc.constraints, &TargetParams::default()).unwrap();
    assert_eq!(r.status, SolveStatus::Converged, "{r:?}");
    assert_eq!(r.pivot, "s1");
    let (s1, s2, s3) = (get(&r.s_d, "s1"), get(&r.s_d, "s2"), get(&r.s_d, "s3"));
    assert!((angle_at(s1, s2, s3) - 100f64.to_radians()).abs() < 1e-4);
    for s in [s1, s2, s3] {
        assert!(scene.clearance(s).0 >= sc.constraints.do_obstacle_px - 1e-5);
    }
}

mod props {
    use super::*;
    use proptest::prelude::*;

    fn coord() -> impl Strategy<Value = f64> {
        prop_oneof![
            8 => 0.0..640.0f64,
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

        /// Arbitrary (possibly non-finite) input never panics: it gives a result or a typed
        /// error, and a result always has S_d finite and complete points at their targets.
        #[test]
        fn never_panics(
            pts in proptest::collection::vec((coord(), coord()), 3),
            target in (coord(), coord()),
            deg in prop_oneof![0.0..180.0f64, Just(f64::NAN), Just(270.0)],
            lambda in prop_oneof![0.0..=1.0f64, Just(-0.1), Just(f64::NAN)],
        ) {
            let scene = box_scene();
            let s0: Vec<(String, Point)> = pts
                .iter()
                .enumerate()
                .map(|(i, (x, y))| (format!("s{}", i + 1), p(*x, *y)))
                .collect();
            let task = TaskSpec {
                features: vec![
                    FeatureSpec::Point { point: "s1".into(), target: p(target.0, target.1) },
                    FeatureSpec::Angle {
                        vertex: "s1".into(),
                        a: "s2".into(),
                        b: "s3".into(),
                        target_deg: deg,
                    },
                ],
                pivot: None,
            };
            let (_, _, constraints) = bending();
            let params = TargetParams { lambda, max_iterations: 30, ..TargetParams::default() };
            if let Ok(r) = determine_target(&scene, &s0, &task, &constraints, &params) {
                prop_assert!(r.s_d.iter().all(|(_, q)| q.is_finite()));
                prop_assert_eq!(get(&r.s_d, "s1"), p(target.0, target.1));
            }
        }
    }
}
