//! `dom suite --generated`: one row per family with its generated tasks, the task files
//! written with `--out`, progress on stderr.

use dom_proto::Scenario;
use dom_sim::tasks::{generate, Family};
use std::path::Path;
use std::process::{Command, Output};

/// `dom suite ARGS --json --out OUT` from the repository root.
fn suite_json(args: &[&str], out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dom"))
        .arg("suite")
        .args(args)
        .args(["--json", "--out"])
        .arg(out)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .output()
        .unwrap()
}

#[test]
fn suite_generated_runs_a_familys_tasks_and_writes_their_files() {
    let out = std::env::temp_dir().join(format!("dom-suite-gen-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = suite_json(
        &[
            "--generated",
            "1",
            "--family",
            "pose",
            "--controller",
            "pathset",
        ],
        &out,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // progress: done/total, successes, time left
    assert!(err.contains("suite: 1/1 runs"), "{err}");
    assert!(err.contains("left"), "{err}");
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 1, "{doc}");
    let row = &rows[0];
    assert_eq!(row["family"], "pose");
    assert_eq!(row["scenario"], "pose");
    assert_eq!(row["controller"], "pathset");
    assert_eq!(row["runs"], 1);
    let success = row["success_rate"].as_f64().unwrap();
    let failed: u64 = row["failures"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    // every failed run is counted under some failure kind
    assert_eq!(failed, if success == 1.0 { 0 } else { 1 }, "{row}");
    let dir = out.join("pose-s1-pathset");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["scenario"], "pose-s1");
    assert_eq!(report["success"].as_bool().unwrap(), success == 1.0);
    // the task file as `dom gen task` writes it: `dom run` on it repeats the run
    let text = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
    assert!(!text.contains("[planner]") && !text.contains("[control]"));
    assert_eq!(
        Scenario::from_toml_str(&text).unwrap(),
        generate(Family::Pose, 1).unwrap()
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn suite_refuses_family_without_generated() {
    let o = Command::new(env!("CARGO_BIN_EXE_dom"))
        .args(["suite", "--family", "pose"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--generated"));
}

#[test]
fn suite_ablation_runs_every_departure_switched_off_in_its_own_row() {
    let out = std::env::temp_dir().join(format!("dom-suite-abl-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = suite_json(
        &["--ablation", "--generated", "1", "--family", "strip-bend"],
        &out,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = doc["rows"].as_array().unwrap();
    let all = dom_proto::scenario::Departure::ALL;
    assert_eq!(rows.len(), all.len() + 1, "{doc}");
    assert!(rows[0]["off"].is_null());
    assert_eq!(rows[0]["scenario"], "all on");
    assert_eq!(rows[0]["success_change"], 0.0);
    for (row, d) in rows[1..].iter().zip(all) {
        assert_eq!(row["off"], d.as_str(), "{row}");
        assert_eq!(row["runs"], 1);
        assert_eq!(row["controller"], "pathset");
    }
    // the run's scenario has the switch in its stage's section, and says nothing else
    let f = out.join("no_weighted_fine-strip-bend-s1-pathset-seed1/scenario.toml");
    let s = Scenario::load(&f).unwrap();
    assert_eq!(
        s.control.off,
        vec![dom_proto::scenario::Departure::WeightedFine]
    );
    assert!(s.planner.off.is_empty());
    let _ = std::fs::remove_dir_all(&out);
}
