use super::*;
use dom_proto::scenario::{ArmSpec, ObstacleSpec};

/// Seeds every family is generated for.
const SEEDS: std::ops::RangeInclusive<u64> = 1..=20;

#[test]
fn the_same_seed_gives_the_same_file_and_other_seeds_other_files() {
    for f in Family::ALL {
        let a = to_toml(&generate(f, 7).unwrap());
        let b = to_toml(&generate(f, 7).unwrap());
        assert_eq!(a, b, "{f}");
        let c = to_toml(&generate(f, 8).unwrap());
        assert_ne!(a, c, "{f}");
    }
}

#[test]
fn every_family_and_seed_gives_a_valid_feasible_task_without_algorithm_sections() {
    for f in Family::ALL {
        for seed in SEEDS {
            let s = generate(f, seed).unwrap_or_else(|e| panic!("{f} seed {seed}: {e}"));
            assert_eq!(s.name, format!("{f}-s{seed}"));
            s.validate()
                .unwrap_or_else(|e| panic!("{f} seed {seed}: {e}"));
            check_feasible(&s).unwrap_or_else(|e| panic!("{f} seed {seed}: {e}"));
            let text = task_file(f, seed, &s);
            for section in ["[planner]", "[control]", "[run]", "[camera]", "[[arms]]"] {
                assert!(
                    !text.contains(section),
                    "{f} seed {seed} has {section}:\n{text}"
                );
            }
            // the file is the scenario: it parses back to the same thing, with every
            // algorithm parameter at its default
            let again =
                Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{f} {seed}: {e}"));
            assert_eq!(again, s, "{f} seed {seed}");
            assert_eq!(again.planner, Default::default());
            assert_eq!(again.control, Default::default());
            check_feasible(&again).unwrap();
        }
    }
}

#[test]
fn families_have_their_kind_of_object_arms_and_task() {
    for seed in 1..=5 {
        let o = |f| generate(f, seed).unwrap().object.unwrap();
        let t = |f| generate(f, seed).unwrap().task.unwrap();
        assert_eq!(o(Family::SheetDetour).grasps.len(), 1);
        assert_eq!(o(Family::DualGap).grasps.len(), 2);
        assert_eq!(o(Family::CableSlot).kind, ObjectKind::Cable);
        assert_eq!(o(Family::StripBend).kind, ObjectKind::Strip);
        assert!(t(Family::StripBend)
            .features
            .iter()
            .any(|f| matches!(f, FeatureSpec::Angle { .. })));
        let pose = t(Family::Pose);
        assert!((2..=3).contains(&pose.features.len()));
        let clutter = generate(Family::Clutter, seed).unwrap();
        assert!((3..=8).contains(&clutter.obstacles.len()));
        let rot = clutter.object.unwrap().rotation_deg.abs();
        assert!((20.0..=70.0).contains(&rot), "{rot}");
    }
}

#[test]
fn dual_gap_sheets_are_wider_than_their_gap() {
    for seed in SEEDS {
        let s = generate(Family::DualGap, seed).unwrap();
        let width = s.object.as_ref().unwrap().size[1];
        let a = &s.obstacles[0].polygon;
        let b = &s.obstacles[1].polygon;
        let gap = a.dist_to_polygon(b);
        assert!(gap < width, "seed {seed}: gap {gap} vs sheet {width}");
        assert!(
            gap >= feasible::SHEET_MIN_GAP_FRACTION * width,
            "seed {seed}"
        );
    }
}

#[test]
fn pose_targets_need_a_turn_of_5_to_30_degrees() {
    for seed in SEEDS {
        let s = generate(Family::Pose, seed).unwrap();
        let (o, t) = s.closed_loop().unwrap();
        let pose = feasible::RigidPose::fit(&feasible::point_targets(o, t)).unwrap();
        let deg = pose.rot.to_degrees().abs();
        assert!((4.9..=30.1).contains(&deg), "seed {seed}: {deg}°");
        assert!(pose.residual < 1.0, "seed {seed}: a rigid move fits");
    }
}

#[test]
fn unknown_family_names_are_refused_with_the_list() {
    let e = "sheet".parse::<Family>().unwrap_err();
    assert!(e.contains("sheet-detour") && e.contains("clutter"), "{e}");
    for f in Family::ALL {
        assert_eq!(f.as_str().parse::<Family>().unwrap(), f);
    }
}

// ---- check_feasible refuses one broken scene per check ----

/// A sheet dragged by one arm across an open 640 × 480 table: feasible.
fn base() -> Scenario {
    Scenario::from_toml_str(
        r#"
        name = "base"
        [workspace]
        width = 640
        height = 480
        [object]
        kind = "sheet"
        origin = [80, 190]
        size = [120, 100]
        [[object.grasps]]
        arm = "right"
        at = [110, 50]
        [[object.feedback]]
        id = "s1"
        at = [100, 50]
        [[object.feedback]]
        id = "s2"
        at = [20, 50]
        [task]
        features = [ { kind = "point", point = "s1", target = [480, 240] } ]
        pivot = "s1"
        "#,
    )
    .unwrap()
}

fn with_obstacle(mut s: Scenario, name: &str, poly: &[[f64; 2]]) -> Scenario {
    s.obstacles.push(ObstacleSpec {
        name: name.into(),
        polygon: Polygon::new(poly.iter().map(|&p| p.into()).collect()).unwrap(),
    });
    s
}

#[test]
fn the_base_scene_is_feasible() {
    check_feasible(&base()).unwrap();
}

#[test]
fn refuses_a_scenario_without_a_task() {
    let mut s = base();
    s.task = None;
    assert!(matches!(check_feasible(&s), Err(Infeasible::Invalid(_))));
}

#[test]
fn refuses_a_start_on_an_obstacle() {
    let s = with_obstacle(
        base(),
        "E1",
        &[
            [190.0, 100.0],
            [230.0, 100.0],
            [230.0, 200.0],
            [190.0, 200.0],
        ],
    );
    match check_feasible(&s) {
        Err(Infeasible::StartNotClear {
            obstacle,
            clearance_px,
            required_px,
            ..
        }) => {
            assert_eq!(obstacle, "E1");
            assert!(clearance_px < required_px && required_px == 15.0);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn refuses_a_target_closer_than_c1() {
    // 8 px right of the target
    let s = with_obstacle(
        base(),
        "E1",
        &[
            [488.0, 200.0],
            [520.0, 200.0],
            [520.0, 280.0],
            [488.0, 280.0],
        ],
    );
    match check_feasible(&s) {
        Err(Infeasible::TargetNotClear {
            point,
            clearance_px,
            ..
        }) => {
            assert_eq!(point, "s1");
            assert!((clearance_px - 8.0).abs() < 1e-6, "{clearance_px}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn refuses_a_target_pose_whose_shape_hits_an_obstacle() {
    // the sheet moved onto s1's target reaches back to x = 380; a post at x 400–420 is
    // 60 px below s1's target but inside the moved sheet
    let s = with_obstacle(
        base(),
        "post",
        &[
            [400.0, 270.0],
            [420.0, 270.0],
            [420.0, 290.0],
            [400.0, 290.0],
        ],
    );
    match check_feasible(&s) {
        Err(Infeasible::TargetPoseNotClear {
            obstacle,
            clearance_px,
            ..
        }) => {
            assert_eq!(obstacle, "post");
            assert_eq!(clearance_px, 0.0);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn refuses_a_bent_strip_that_hits_a_wall_on_one_side() {
    let mut s = generate(Family::StripBend, 1).unwrap();
    // a shelf 36 px beside the vertex's target (which keeps c₁ + half the strip width, at
    // most 30 px): the legs turned to that side run into it
    let (o, t) = s.closed_loop().unwrap();
    let v = feasible::point_targets(o, t)[0].target;
    let n = super::dir(o.rotation_deg + 90.0);
    let a = v + n * 36.0;
    let along = n.perp() * 150.0;
    let thick = n * 20.0;
    s.obstacles = vec![ObstacleSpec {
        name: "shelf".into(),
        polygon: Polygon::new(vec![
            a - along,
            a + along,
            a + along + thick,
            a - along + thick,
        ])
        .unwrap(),
    }];
    match check_feasible(&s) {
        Err(Infeasible::TargetPoseNotClear { pose, obstacle, .. }) => {
            assert_eq!(obstacle, "shelf");
            assert!(pose.contains("bent"), "{pose}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn refuses_a_cable_target_in_a_slot_narrower_than_the_cable_and_c1() {
    let mut s = generate(Family::CableSlot, 2).unwrap();
    s.constraints.do_obstacle_px = 15.0;
    match check_feasible(&s) {
        Err(Infeasible::TargetNotClear {
            point, required_px, ..
        }) => {
            assert_eq!(point, "s1");
            assert!(required_px > 15.0);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn refuses_a_grasp_out_of_the_arms_reach() {
    let mut s = base();
    // the right arm reaches only the left 400 px of the image (base at the bottom-right
    // corner, yaw 0: x from −0.64 m)
    let mut arm = ArmSpec::default_for(ArmName::Right, &s.workspace);
    arm.workspace_m = Some([[-0.64, 0.0], [-0.24, 0.48]]);
    s.arms.push(arm);
    match check_feasible(&s) {
        Err(Infeasible::OutOfReach { arm, phase, at }) => {
            assert_eq!((arm, phase), (ArmName::Right, ReachPhase::Target));
            assert!(at.x > 400.0);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn refuses_a_way_that_leaves_the_arms_reach() {
    let mut s = base();
    // a wall across the middle from the top to y = 400: the way goes round its lower end,
    // below the band y ∈ [120, 400] px the arm reaches
    s = with_obstacle(
        s,
        "wall",
        &[
            [300.0, -10.0],
            [340.0, -10.0],
            [340.0, 400.0],
            [300.0, 400.0],
        ],
    );
    let mut arm = ArmSpec::default_for(ArmName::Right, &s.workspace);
    arm.workspace_m = Some([[-0.64, 0.08], [0.0, 0.36]]);
    s.arms.push(arm);
    match check_feasible(&s) {
        Err(Infeasible::OutOfReach { phase, .. }) => assert_eq!(phase, ReachPhase::Path),
        other => panic!("{other:?}"),
    }
}

#[test]
fn refuses_a_target_behind_a_closed_barrier() {
    let s = with_obstacle(
        base(),
        "wall",
        &[
            [300.0, -10.0],
            [340.0, -10.0],
            [340.0, 490.0],
            [300.0, 490.0],
        ],
    );
    match check_feasible(&s) {
        Err(Infeasible::NoCorridor { pivot, .. }) => assert_eq!(pivot, "s1"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn refuses_a_gap_the_sheet_cannot_squeeze_through() {
    // a 40 px gap (y 220–260) for a 100 px sheet: it squeezes to 60 px at most
    let s = with_obstacle(
        base(),
        "upper",
        &[
            [300.0, -10.0],
            [340.0, -10.0],
            [340.0, 220.0],
            [300.0, 220.0],
        ],
    );
    let s = with_obstacle(
        s,
        "lower",
        &[
            [300.0, 260.0],
            [340.0, 260.0],
            [340.0, 490.0],
            [300.0, 490.0],
        ],
    );
    match check_feasible(&s) {
        Err(Infeasible::DoesNotFit {
            cross_section_px,
            required_gap_px,
            narrowest_gap_px,
            ..
        }) => {
            assert!((cross_section_px - 100.0).abs() < 1.0, "{cross_section_px}");
            assert!((required_gap_px - 60.0).abs() < 1.0, "{required_gap_px}");
            let w = narrowest_gap_px;
            assert!((w - 40.0).abs() < 2.0 * corridor::CELL_PX, "{w}");
        }
        other => panic!("{other:?}"),
    }
    // 70 px is enough
    let s = with_obstacle(
        base(),
        "upper",
        &[
            [300.0, -10.0],
            [340.0, -10.0],
            [340.0, 205.0],
            [300.0, 205.0],
        ],
    );
    let s = with_obstacle(
        s,
        "lower",
        &[
            [300.0, 275.0],
            [340.0, 275.0],
            [340.0, 490.0],
            [300.0, 490.0],
        ],
    );
    check_feasible(&s).unwrap();
}

#[test]
fn generation_names_the_check_when_every_draw_fails() {
    let e = TaskGenError::Exhausted {
        family: Family::Pose,
        seed: 3,
        attempts: MAX_ATTEMPTS,
        last: Infeasible::Draw("x"),
    };
    assert!(e.to_string().contains("pose task for seed 3"), "{e}");
}

/// A cable along +x (head `s1` at [235, 223], its grasp 55 px behind) and a U-shaped port
/// at [450, 240] whose mouth faces `opening_deg` (0: +x; image y down), closed at the back;
/// s1's target is the port's middle. c₁ is 5 px so that the 24 px slot holds the cable.
fn cable_and_port(opening_deg: f64) -> Scenario {
    let mut s = Scenario::from_toml_str(
        r#"
        name = "port"
        [workspace]
        width = 640
        height = 480
        [object]
        kind = "cable"
        origin = [40, 220]
        size = [200, 6]
        [[object.grasps]]
        arm = "right"
        at = [140, 3]
        [[object.feedback]]
        id = "s1"
        at = [195, 3]
        [task]
        features = [ { kind = "point", point = "s1", target = [450, 240] } ]
        pivot = "s1"
        "#,
    )
    .unwrap();
    s.constraints.do_obstacle_px = 5.0;
    let c = Point::new(450.0, 240.0);
    let at = |x: f64, y: f64| c + Point::new(x, y).rotated(opening_deg.to_radians());
    let rect = |x0: f64, x1: f64, y0: f64, y1: f64| {
        [[x0, y0], [x1, y0], [x1, y1], [x0, y1]].map(|[x, y]| {
            let p = at(x, y);
            [p.x, p.y]
        })
    };
    for (name, r) in [
        ("jaw_a", rect(-30.0, 30.0, 12.0, 32.0)),
        ("jaw_b", rect(-30.0, 30.0, -32.0, -12.0)),
        ("back", rect(-50.0, -30.0, -32.0, 32.0)),
    ] {
        s = with_obstacle(s, name, &r);
    }
    s
}

#[test]
fn a_port_facing_the_clamped_cable_passes_the_turn_check() {
    // the mouth faces the cable (−x): the head goes in along the clamp's heading
    match check_feasible(&cable_and_port(180.0)) {
        Ok(()) | Err(Infeasible::NoCorridor { .. } | Infeasible::DoesNotFit { .. }) => {}
        Err(e) => panic!("{e}"),
    }
    // 30° off is within what the cable bends
    assert!(!matches!(
        check_feasible(&cable_and_port(150.0)),
        Err(Infeasible::CableMustTurn { .. } | Infeasible::TargetPoseNotClear { .. })
    ));
}

#[test]
fn refuses_a_port_the_clamped_cable_must_turn_into() {
    for (opening, turn) in [(270.0, 90.0), (0.0, 180.0), (90.0, 90.0)] {
        let verdict = check_feasible(&cable_and_port(opening));
        let text = format!("{verdict:?}");
        match verdict {
            Err(e @ Infeasible::CableMustTurn { .. }) => {
                assert!(e.to_string().contains("heading into the port"), "{e}");
                if let Infeasible::CableMustTurn {
                    point, turn_deg, ..
                } = e
                {
                    assert_eq!(point, "s1");
                    assert!((turn_deg - turn).abs() < 15.0, "{opening}°: {text}");
                }
            }
            other => panic!("port opening {opening}°: {other:?}"),
        }
    }
}

#[test]
fn refuses_a_port_without_room_for_the_gripper_behind_its_mouth() {
    // the mouth faces the cable; a block where the gripper must be when the head starts in
    let s = with_obstacle(
        cable_and_port(180.0),
        "block",
        &[
            [300.0, 150.0],
            [372.0, 150.0],
            [372.0, 330.0],
            [300.0, 330.0],
        ],
    );
    match check_feasible(&s) {
        Err(e @ Infeasible::NoRoomBehindPort { .. }) => {
            assert!(e.to_string().contains("room"), "{e}")
        }
        other => panic!("{other:?}"),
    }
}
