//! `dom suite` on a shipped scenario: the rows it reports are the runs it made, and with
//! `--out` every run leaves its report behind.

use dom_cli::suite::{jittered, suite};
use dom_proto::scenario::ControllerKind;
use dom_proto::Scenario;

fn scenario(name: &str) -> Scenario {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../sim/scenarios/{name}.toml"));
    Scenario::load(&p).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn seed_zero_keeps_the_pose_and_other_seeds_move_it_clear_of_obstacles() {
    let s = scenario("box-insertion");
    let o = s.object.as_ref().unwrap();
    let same = jittered(&s, 0);
    assert_eq!(same.object.as_ref().unwrap().origin, o.origin);
    let moved = jittered(&s, 3);
    assert_eq!((moved.run.seed, moved.planner.seed), (3, 3));
    let m = moved.object.as_ref().unwrap();
    assert!(m.origin != o.origin || m.rotation_deg != o.rotation_deg);
    // the same seed, the same pose
    assert_eq!(jittered(&s, 3).object, moved.object);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_suite_row_per_scenario_and_controller_with_every_report_written() {
    let s = scenario("box-insertion");
    let out = std::env::temp_dir().join(format!("dom-suite-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let rows = suite(
        std::slice::from_ref(&s),
        &[ControllerKind::Pathset, ControllerKind::Baseline],
        2,
        Some(&out),
    )
    .await
    .unwrap();
    assert_eq!(rows.len(), 2);
    for (row, c) in rows
        .iter()
        .zip([ControllerKind::Pathset, ControllerKind::Baseline])
    {
        assert_eq!(
            (row.scenario.as_str(), row.controller, row.runs),
            ("box-insertion", c, 2)
        );
        // both controllers put the object into the box on these seeds (README table)
        assert_eq!(row.success_rate, 1.0, "{row:?}");
        assert_eq!(row.ee_obstacle_contacts, 0);
        assert!(row.mean_duration_s > 0.0 && row.mean_duration_s < 60.0);
        let mut durations = Vec::new();
        for seed in 1..=2 {
            let dir = out.join(format!("box-insertion-{}-seed{seed}", c.as_str()));
            let report: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap())
                    .unwrap();
            assert_eq!(report["seed"], seed);
            assert_eq!(report["controller"], c.as_str());
            assert_eq!(report["success"], true);
            durations.push(report["duration_s"].as_f64().unwrap());
            // the run's own scenario, seed and pose included
            let again = Scenario::load(dir.join("scenario.toml")).unwrap();
            assert_eq!(again, jittered(&s, seed));
            let svg = std::fs::read_to_string(dir.join("report.svg")).unwrap();
            assert!(
                svg.starts_with("<svg") || svg.starts_with("<?xml"),
                "{}",
                &svg[..40]
            );
        }
        // the row is the mean of the runs it reports
        let mean = durations.iter().sum::<f64>() / 2.0;
        assert!(
            (row.mean_duration_s - mean).abs() < 1e-9,
            "{row:?} vs {durations:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
