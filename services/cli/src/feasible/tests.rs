use super::*;
use crate::plan::plan_scenario;
use dom_proto::scenario::CostKind;

/// A one-arm sheet task with `extra` TOML appended (obstacles, a task).
fn scenario(object: &str, extra: &str) -> Scenario {
    let text = format!(
        r#"
name = "t"
[workspace]
width = 640
height = 480
{object}
{extra}
"#
    );
    Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

const SHEET: &str = r#"
[object]
kind = "sheet"
origin = [60, 200]
size = [80, 60]
[[object.grasps]]
arm = "right"
at = [70, 30]
[[object.feedback]]
id = "s1"
at = [70, 30]
"#;

fn task(x: f64, y: f64) -> String {
    format!("[task]\nfeatures = [{{ kind = \"point\", point = \"s1\", target = [{x}, {y}] }}]\n")
}

const BLOCK: &str = r#"
[[obstacles]]
name = "B"
polygon = [[300, 150], [400, 150], [400, 350], [300, 350]]
"#;

#[test]
fn a_target_outside_the_image_is_refused() {
    // a scenario file cannot say so (it is refused on load); a program building one can
    let mut s = scenario(SHEET, &task(300.0, 240.0));
    if let Some(t) = s.task.as_mut() {
        t.features = vec![FeatureSpec::Point {
            point: "s1".into(),
            target: Point::new(700.0, 240.0),
        }];
    }
    let e = check_task(&s).unwrap_err();
    assert!(matches!(e, Infeasible::TargetOutsideImage { .. }), "{e}");
    assert!(e.to_string().contains("(700, 240)"), "{e}");
}

#[test]
fn a_target_inside_an_obstacle_is_refused_with_its_name() {
    let s = scenario(SHEET, &format!("{BLOCK}{}", task(350.0, 240.0)));
    let e = check_task(&s).unwrap_err();
    assert!(
        matches!(&e, Infeasible::TargetInObstacle { obstacle, .. } if obstacle == "B"),
        "{e}"
    );
}

#[test]
fn a_target_inside_c1_in_a_wide_gap_is_refused_with_the_numbers() {
    // 9 px left of the block, with the whole table beside it: c₁ (15 px) could be met
    let s = scenario(SHEET, &format!("{BLOCK}{}", task(291.0, 240.0)));
    let e = check_task(&s).unwrap_err();
    match &e {
        Infeasible::TargetWithinC1 {
            clearance_px,
            c1_px,
            obstacle,
            ..
        } => {
            assert!((clearance_px - 9.0).abs() < 1e-9, "{e}");
            assert_eq!(*c1_px, 15.0);
            assert_eq!(obstacle, "B");
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("9.0 px from `B`"), "{e}");
    // clear by c₁: accepted
    let s = scenario(SHEET, &format!("{BLOCK}{}", task(280.0, 240.0)));
    check_task(&s).unwrap();
}

#[test]
fn a_target_in_a_slot_narrower_than_two_c1_is_accepted() {
    // a 16 px slot: no point in it meets c₁, which regulation relaxes there by design
    let slot = r#"
[[obstacles]]
name = "top"
polygon = [[300, 100], [400, 100], [400, 232], [300, 232]]
[[obstacles]]
name = "bottom"
polygon = [[300, 248], [400, 248], [400, 400], [300, 400]]
"#;
    let s = scenario(SHEET, &format!("{slot}{}", task(350.0, 240.0)));
    check_task(&s).unwrap();
}

#[test]
fn grasps_out_of_reach_are_refused_at_the_start_and_carried_to_the_target() {
    // the right arm reaches x in [0, 0.3] m of its base at the image's left edge: 300 px
    let arms = r#"
[[arms]]
name = "right"
base_px = [0, 240]
workspace_m = [[0.0, -0.24], [0.3, 0.24]]
"#;
    let s = scenario(SHEET, &format!("{arms}{}", task(250.0, 240.0)));
    check_task(&s).unwrap();
    let s = scenario(SHEET, &format!("{arms}{}", task(500.0, 240.0)));
    match check_task(&s).unwrap_err() {
        Infeasible::OutOfReach {
            arm,
            when,
            outside_px,
            ..
        } => {
            assert_eq!(arm, ArmName::Right);
            assert_eq!(when, "carried to the target");
            assert!((outside_px - 200.0).abs() < 1.0, "{outside_px}");
        }
        other => panic!("{other}"),
    }
    let far = SHEET.replace("origin = [60, 200]", "origin = [400, 200]");
    let s = scenario(&far, &format!("{arms}{}", task(250.0, 240.0)));
    let e = check_task(&s).unwrap_err();
    assert!(
        matches!(
            e,
            Infeasible::OutOfReach {
                when: "at the start",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn a_strip_through_a_slot_narrower_than_itself_is_refused_after_planning() {
    // a wall across the table with one 16 px slot; the strip is 24 px wide
    let strip = r#"
[object]
kind = "strip"
origin = [60, 228]
size = [160, 24]
[[object.grasps]]
arm = "right"
at = [150, 12]
[[object.feedback]]
id = "s1"
at = [150, 12]
"#;
    let wall = r#"
[[obstacles]]
name = "upper"
polygon = [[300, 0], [340, 0], [340, 232], [300, 232]]
[[obstacles]]
name = "lower"
polygon = [[300, 248], [340, 248], [340, 480], [300, 480]]
"#;
    let s = scenario(strip, &format!("{wall}{}", task(500.0, 240.0)));
    check_task(&s).unwrap();
    let doc = plan_scenario(&s, CostKind::Composite).expect("a pivot path exists");
    match check_plan(&s, &doc).unwrap_err() {
        Infeasible::PassageTooNarrow {
            obstacles,
            width_px,
            needs_px,
        } => {
            assert_eq!(obstacles, ["upper".to_string(), "lower".to_string()]);
            assert!((width_px - 16.0).abs() < 1e-6, "{width_px}");
            assert_eq!(needs_px, 24.0);
        }
        other => panic!("{other}"),
    }
    // a cable 6 px thick goes through the same slot
    let cable = strip
        .replace("kind = \"strip\"", "kind = \"cable\"")
        .replace("size = [160, 24]", "size = [160, 6]")
        .replace("origin = [60, 228]", "origin = [60, 237]")
        .replace("at = [150, 12]", "at = [150, 3]");
    let s = scenario(&cable, &format!("{wall}{}", task(500.0, 240.0)));
    let doc = plan_scenario(&s, CostKind::Composite).expect("a pivot path exists");
    check_plan(&s, &doc).unwrap();
}

#[test]
fn every_shipped_task_scenario_passes_the_checks() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sim/scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !name.ends_with(".toml") || name.starts_with("fig") {
            continue;
        }
        let s = Scenario::load(&path).unwrap();
        if s.closed_loop().is_err() {
            continue;
        }
        check_task(&s).unwrap_or_else(|e| panic!("{name}: {e}"));
        let doc = plan_scenario(&s, s.planner.cost).unwrap_or_else(|e| panic!("{name}: {e}"));
        check_plan(&s, &doc).unwrap_or_else(|e| panic!("{name}: {e}"));
        n += 1;
    }
    assert!(n >= 7, "{n}");
}

#[test]
fn the_preflight_verdict_does_not_depend_on_the_wall_clock_budget() {
    // a budget no planner can plan in: the preflight plans on iterations all the same
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../sim/scenarios/narrow-passage.toml");
    let mut s = Scenario::load(&path).unwrap();
    s.planner.time_budget_ms = 1e-6;
    preflight(&s).unwrap_or_else(|e| panic!("refused on a wall-clock budget: {e}"));
}

const CABLE: &str = r#"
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
"#;

/// A U-shaped port round [450, 240], 16 px wide inside, its back wall at `back_x`.
fn port(back_x: f64) -> String {
    let rect = |name: &str, x0: f64, x1: f64, y0: f64, y1: f64| {
        format!(
            "[[obstacles]]\nname = \"{name}\"\npolygon = [[{x0}, {y0}], [{x1}, {y0}], [{x1}, {y1}], [{x0}, {y1}]]\n"
        )
    };
    [
        rect("jaw_a", 420.0, 480.0, 248.0, 268.0),
        rect("jaw_b", 420.0, 480.0, 212.0, 232.0),
        rect("back", back_x, back_x + 20.0, 212.0, 268.0),
    ]
    .concat()
}

#[test]
fn a_port_facing_away_from_the_clamped_cable_is_refused() {
    let facing = scenario(CABLE, &format!("{}{}", port(480.0), task(450.0, 240.0)));
    check_task(&facing).unwrap();
    let away = scenario(CABLE, &format!("{}{}", port(400.0), task(450.0, 240.0)));
    let e = check_task(&away).unwrap_err();
    assert!(matches!(e, Infeasible::CableMustTurn { .. }), "{e}");
    assert!(e.to_string().contains("heading into the port"), "{e}");
}

#[test]
fn a_port_without_room_for_the_gripper_behind_its_mouth_is_refused() {
    // a block 300–372 px: the gripper keeps its room at the target (x = 395), but not a
    // grasp distance behind the head at the mouth
    let block = "[[obstacles]]\nname = \"block\"\npolygon = [[300, 150], [372, 150], [372, 330], [300, 330]]\n";
    let s = scenario(
        CABLE,
        &format!("{}{block}{}", port(480.0), task(450.0, 240.0)),
    );
    let e = check_task(&s).unwrap_err();
    assert!(
        matches!(e, Infeasible::NoRoomBehindPort { ref point, shortfall_px } if point == "s1" && shortfall_px > 0.0),
        "{e}"
    );
    assert!(e.to_string().contains("lacks"), "{e}");
}
