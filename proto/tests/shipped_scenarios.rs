//! Every scenario shipped in sim/scenarios/ loads, and its start configuration and targets are
//! free of obstacles.

use dom_proto::scenario::Problem;
use dom_proto::{Point, Scenario};

fn scenarios() -> Vec<(String, Scenario)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/scenarios");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("sim/scenarios exists") {
        let path = entry.expect("readable dir entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            out.push((path.file_name().unwrap().to_string_lossy().into_owned(), s));
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn free(s: &Scenario, p: Point) -> bool {
    s.obstacles.iter().all(|o| !o.polygon.contains(p))
}

#[test]
fn every_shipped_scenario_loads_and_is_consistent() {
    let all = scenarios();
    assert!(
        all.len() >= 16,
        "expected the paper's cases, found {}",
        all.len()
    );
    for (file, s) in &all {
        match s.problem().unwrap_or_else(|e| panic!("{file}: {e}")) {
            Problem::Pivot { start, goal } => {
                assert!(free(s, start) && free(s, goal), "{file}");
            }
            Problem::Object { object, task } => {
                // the whole rest shape is in the image and clear of every obstacle
                let corners = [
                    Point::new(0.0, 0.0),
                    Point::new(object.size[0], 0.0),
                    Point::new(object.size[0], object.size[1]),
                    Point::new(0.0, object.size[1]),
                ];
                let rest = dom_proto::Polygon::new(
                    corners.iter().map(|&c| object.rest_to_image(c)).collect(),
                )
                .unwrap();
                for o in &s.obstacles {
                    assert!(
                        rest.dist_to_polygon(&o.polygon) > 0.0,
                        "{file}: object overlaps {}",
                        o.name
                    );
                }
                for c in corners {
                    let p = object.rest_to_image(c);
                    assert!(
                        s.scene().in_image(p),
                        "{file}: object corner {p:?} outside the image"
                    );
                }
                for f in &task.features {
                    if let dom_proto::scenario::FeatureSpec::Point { target, .. } = f {
                        assert!(
                            free(s, *target),
                            "{file}: target {target:?} inside an obstacle"
                        );
                    }
                }
            }
        }
    }
}

/// The task scenarios (every closed-loop scenario but the paper's planning figures fig*)
/// carry the scene, the object's physics and the task only: no `[planner]` or `[control]`
/// table, since what the algorithm needs it derives (dom_proto::scenario::derive).
#[test]
fn shipped_task_scenarios_set_no_algorithm_parameters() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/scenarios");
    let mut tasks = 0;
    for (file, s) in scenarios() {
        if file.starts_with("fig") || s.closed_loop().is_err() {
            continue;
        }
        tasks += 1;
        let text = std::fs::read_to_string(dir.join(&file)).expect("readable");
        let table: toml::Table = text.parse().expect("valid TOML");
        for key in ["planner", "control"] {
            assert!(
                !table.contains_key(key),
                "{file} sets [{key}]: a task scenario carries no algorithm parameters"
            );
        }
        assert_eq!(s.planner, Default::default(), "{file}");
        assert_eq!(s.control, Default::default(), "{file}");
    }
    assert!(tasks >= 7, "expected the task scenarios, found {tasks}");
}
