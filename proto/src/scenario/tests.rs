//! Every kind of bad scenario file fails with the key, the value and what was expected.

use super::*;

const MINIMAL: &str = r#"
name = "minimal"
[workspace]
width = 640
height = 480
"#;

const FULL: &str = r#"
name = "narrow-passage"
[workspace]
width = 640
height = 480.0
px_per_m = 1000.0
[[obstacles]]
name = "E1"
polygon = [[100, 0], [140, 0], [140, 200], [100, 200]]
[object]
kind = "sheet"
origin = [20, 300]
size = [120, 80]
[[object.grasps]]
arm = "left"
at = [0, 40]
[[object.feedback]]
id = "s1"
at = [100, 20]
[[object.feedback]]
id = "s2"
at = [100, 60]
[task]
features = [ { kind = "point", point = "s1", target = [520, 240] } ]
pivot = "s1"
[constraints]
do_obstacle_px = 15
ee_obstacle_px = 10
shape = [ { kind = "length_ratio", a = "s1", b = "s2", max_change = 0.02 } ]
[planner]
seed = 7
cost = "length"
[control]
xi = 0.05
[run]
clock = "realtime"
"#;

fn err(text: &str) -> ScenarioError {
    Scenario::from_toml_str(text).expect_err("the scenario should be refused")
}

fn with(extra: &str) -> String {
    format!("{FULL}\n{extra}")
}

#[test]
fn minimal_file_gets_defaults() {
    let s = Scenario::from_toml_str(MINIMAL).unwrap();
    assert_eq!(s.workspace.px_per_m, 1000.0);
    assert!(s.obstacles.is_empty());
    assert_eq!(s.planner, PlannerParams::default());
    assert_eq!(s.constraints.do_obstacle_px, 15.0);
    assert_eq!(s.run.clock, ClockKind::Lockstep);
    // a minimal file is neither a pivot problem nor a closed-loop run
    assert_eq!(s.problem().unwrap_err().key(), Some("object"));
    assert_eq!(s.scene().obstacles().len(), 4);
}

#[test]
fn full_file_parses_integers_as_floats() {
    let s = Scenario::from_toml_str(FULL).unwrap();
    assert_eq!(s.workspace.height, 480.0);
    assert_eq!(s.obstacles[0].polygon.vertices()[1], Point::new(140.0, 0.0));
    assert_eq!(s.planner.seed, 7);
    assert_eq!(s.planner.cost, CostKind::Length);
    assert_eq!(s.run.clock, ClockKind::Realtime);
    let (obj, task) = s.closed_loop().unwrap();
    assert_eq!(obj.rest_feedback()[0].1, Point::new(120.0, 320.0));
    assert_eq!(task.pivot.as_deref(), Some("s1"));
    // a round trip through TOML gives the same scenario
    let again = Scenario::from_toml_str(&s.to_toml_string()).unwrap();
    assert_eq!(again, s);
}

#[test]
fn bare_pivot_problem() {
    let s =
        Scenario::from_toml_str(&format!("start = [1, 1]\ngoal = [600, 400]\n{MINIMAL}")).unwrap();
    assert_eq!(
        s.problem().unwrap(),
        Problem::Pivot {
            start: Point::new(1.0, 1.0),
            goal: Point::new(600.0, 400.0)
        }
    );
    assert_eq!(s.closed_loop().unwrap_err().key(), Some("object"));
}

#[test]
fn syntax_error_is_reported() {
    let e = err("name = \"x\"\n[workspace\nwidth = 1\n");
    assert!(matches!(e, ScenarioError::Parse { .. }), "{e}");
    assert!(e.to_string().contains("line 2"), "{e}");
}

#[test]
fn missing_required_keys() {
    let e = err("[workspace]\nwidth = 640\nheight = 480\n");
    assert!(e.to_string().contains("missing field `name`"), "{e}");
    let e = err("name = \"x\"\n[workspace]\nwidth = 640\n");
    assert_eq!(e.key(), Some("workspace"));
    assert!(e.to_string().contains("height"), "{e}");
}

#[test]
fn unknown_keys_are_errors() {
    let e = err(&MINIMAL.replace("height = 480", "height = 480\ndepth = 3"));
    assert!(e.to_string().contains("unknown field `depth`"), "{e}");
    assert!(e.to_string().contains("workspace"), "{e}");
    let e = err(&with("[planner.extra]\nx = 1"));
    assert!(e.to_string().contains("unknown field `extra`"), "{e}");
    let e = err(&FULL.replace("pivot = \"s1\"", "pivot = \"s1\"\npivto = 1"));
    assert!(e.to_string().contains("pivto"), "{e}");
}

#[test]
fn wrong_types_name_key_and_value() {
    let e = err(&MINIMAL.replace("width = 640", "width = \"wide\""));
    assert_eq!(e.key(), Some("workspace.width"));
    assert!(e.to_string().contains("wide"), "{e}");
    let e = err(&FULL.replace("cost = \"length\"", "cost = \"shortest\""));
    assert_eq!(e.key(), Some("planner.cost"));
    assert!(
        e.to_string().contains("shortest") && e.to_string().contains("composite"),
        "{e}"
    );
    let e = err(&FULL.replace("kind = \"sheet\"", "kind = \"blob\""));
    assert_eq!(e.key(), Some("object.kind"));
    let e = err(&FULL.replace("kind = \"point\"", "kind = \"curvature\""));
    assert!(e.key().unwrap().starts_with("task.features"), "{e}");
    assert!(e.to_string().contains("curvature"), "{e}");
}

#[test]
fn bad_values_name_key_value_expected() {
    let cases: &[(&str, &str, &str, &str)] = &[
        ("width = 640", "width = -640", "workspace.width", "-640"),
        (
            "px_per_m = 1000.0",
            "px_per_m = 0",
            "workspace.px_per_m",
            "0",
        ),
        ("size = [120, 80]", "size = [120, 0]", "object.size[1]", "0"),
        (
            "at = [0, 40]",
            "at = [0, 400]",
            "object.grasps[0].at",
            "[0, 400]",
        ),
        (
            "at = [100, 20]",
            "at = [-1, 20]",
            "object.feedback[0].at",
            "[-1, 20]",
        ),
        (
            "target = [520, 240]",
            "target = [900, 240]",
            "task.features[0].target",
            "[900, 240]",
        ),
        ("pivot = \"s1\"", "pivot = \"s2\"", "task.pivot", "\"s2\""),
        (
            "do_obstacle_px = 15",
            "do_obstacle_px = -1",
            "constraints.do_obstacle_px",
            "-1",
        ),
        (
            "max_change = 0.02",
            "max_change = -0.5",
            "constraints.shape[0].max_change",
            "-0.5",
        ),
        (
            "b = \"s2\", max_change",
            "b = \"s9\", max_change",
            "constraints.shape[0]",
            "\"s9\"",
        ),
        ("xi = 0.05", "xi = 0", "control.xi", "0"),
        (
            "seed = 7",
            "seed = 7\ngoal_bias = 1.5",
            "planner.goal_bias",
            "1.5",
        ),
        (
            "seed = 7",
            "seed = 7\niterations = 0",
            "planner.iterations",
            "0",
        ),
    ];
    for (from, to, key, value) in cases {
        assert!(FULL.contains(from), "test case {from}");
        let e = err(&FULL.replacen(from, to, 1));
        assert_eq!(e.key(), Some(*key), "{from} -> {to}: {e}");
        let msg = e.to_string();
        assert!(msg.contains(value), "{from} -> {to}: {msg}");
        assert!(msg.contains("expected"), "{msg}");
    }
}

#[test]
fn bad_obstacles() {
    let e = err(&with(
        "[[obstacles]]\nname = \"E1\"\npolygon = [[0,0],[1,0],[1,1]]",
    ));
    assert_eq!(e.key(), Some("obstacles[1].name"));
    assert!(e.to_string().contains("\"E1\""), "{e}");
    let e = err(&with(
        "[[obstacles]]\nname = \"E2\"\npolygon = [[0,0],[1,0]]",
    ));
    assert_eq!(e.key(), Some("obstacles[1].polygon"), "{e}");
    assert!(e.to_string().contains("at least 3 vertices"), "{e}");
    let e = err(&with(
        "[[obstacles]]\nname = \"E2\"\npolygon = [[0,0],[1,0],[2,0]]",
    ));
    assert!(e.to_string().contains("zero area"), "{e}");
    let e = err(&with(
        "[[obstacles]]\nname = \"wall_top\"\npolygon = [[0,0],[1,0],[1,1]]",
    ));
    assert!(e.to_string().contains("reserved"), "{e}");
}

#[test]
fn inconsistent_sections() {
    // start without goal
    let e = err(&format!("start = [1, 1]\n{MINIMAL}"));
    assert_eq!(e.key(), Some("goal"));
    // start inside an obstacle
    let e = err(&format!(
        "start = [120, 100]\ngoal = [600, 400]\n{MINIMAL}\n[[obstacles]]\nname = \"E1\"\npolygon = [[100, 0], [140, 0], [140, 200], [100, 200]]"
    ));
    assert_eq!(e.key(), Some("start"));
    assert!(e.to_string().contains("E1"), "{e}");
    // start/goal together with an object
    let e = err(&format!(
        "start = [1, 1]\ngoal = [2, 2]\n{}",
        FULL.trim_start()
    ));
    assert_eq!(e.key(), Some("start"));
    // a task feature naming an unknown point
    let e = err(&FULL.replace("point = \"s1\"", "point = \"s7\""));
    assert_eq!(e.key(), Some("task.features[0]"));
    assert!(e.to_string().contains("s7"), "{e}");
    // an incomplete task (no point term)
    let e = err(&FULL.replace(
        "features = [ { kind = \"point\", point = \"s1\", target = [520, 240] } ]\npivot = \"s1\"",
        "features = [ { kind = \"distance\", a = \"s1\", b = \"s2\", target = 30 } ]",
    ));
    assert_eq!(e.key(), Some("task.features"));
    assert!(e.to_string().contains("complete"), "{e}");
    // duplicated feedback id
    let e = err(&FULL.replace("id = \"s2\"", "id = \"s1\""));
    assert_eq!(e.key(), Some("object.feedback[1].id"));
    // no grasp
    let e = err(&FULL.replace("[[object.grasps]]\narm = \"left\"\nat = [0, 40]\n", ""));
    assert_eq!(e.key(), Some("object.grasps"));
}

#[test]
fn missing_file_is_an_io_error() {
    let e = Scenario::load("/nonexistent/dom/scenario.toml").unwrap_err();
    assert!(matches!(e, ScenarioError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/dom/scenario.toml"));
}

#[test]
fn a_departure_is_switched_off_in_its_stage_and_refused_in_the_other() {
    use crate::scenario::{Departure, Stage};
    let base =
        Scenario::from_toml_str(include_str!("../../../sim/scenarios/single-point.toml")).unwrap();
    for d in Departure::ALL {
        let mut s = base.clone();
        assert!(s.planner.on(d) && s.control.on(d), "{d} is on by default");
        s.switch_off(d);
        s.switch_off(d);
        let (mine, other) = match d.stage() {
            Stage::Planning => (&s.planner.off, &s.control.off),
            Stage::Control => (&s.control.off, &s.planner.off),
        };
        assert_eq!(mine, &vec![d]);
        assert!(other.is_empty());
        s.validate().unwrap();
        // the file says it, and reads back the same
        let again = Scenario::from_toml_str(&s.to_toml_string()).unwrap();
        assert_eq!(again, s);
        // in the other stage's list it is refused, naming the key and the value
        let mut wrong = base.clone();
        match d.stage() {
            Stage::Planning => wrong.control.off.push(d),
            Stage::Control => wrong.planner.off.push(d),
        }
        let e = wrong.validate().unwrap_err().to_string();
        assert!(e.contains(".off") && e.contains(d.as_str()), "{e}");
    }
}
