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
