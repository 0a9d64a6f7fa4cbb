//! `dom run` and `dom plan` refuse a task that cannot work at once, naming the problem and
//! its numbers; the report says why (`failure.kind = infeasible`) and nothing moves.

mod common;

use common::{dom_bin, root};
use std::process::Command;

/// single-point with its target moved 9 px beside obstacle E1's face: c₁ (15 px) cannot
/// be met there, while the gap is wide enough to meet it elsewhere.
fn target_inside_c1() -> String {
    let text = std::fs::read_to_string(root().join("sim/scenarios/single-point.toml")).unwrap();
    let s = dom_proto::Scenario::from_toml_str(&text).unwrap();
    let e1 = s.obstacles.iter().find(|o| o.name == "E1").expect("E1");
    let aabb = e1.polygon.aabb();
    let target = format!("[{}, {}]", aabb.min.x - 9.0, aabb.center().y);
    let re = first_target(&text);
    text.replace(&re, &format!("target = {target}"))
}

/// The first `target = [..]` of a scenario text.
fn first_target(text: &str) -> String {
    let a = text.find("target = [").expect("a point target");
    let b = a + text[a..].find(']').expect("closing bracket") + 1;
    text[a..b].to_string()
}

#[test]
fn dom_run_refuses_an_infeasible_task_at_once_and_says_why() {
    let dir = std::env::temp_dir().join(format!("dom-feasibility-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(&file, target_inside_c1()).unwrap();
    let out = Command::new(dom_bin())
        .args([
            "run",
            file.to_str().unwrap(),
            "--no-record",
            "--quiet",
            "--out",
        ])
        .arg(dir.join("run"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("FAILED (infeasible at 0.0 s"), "{stdout}");
    assert!(
        stdout.contains("px from `E1`, inside c₁'s 15 px"),
        "{stdout}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run/report.json")).unwrap())
            .unwrap();
    assert_eq!(report["failure"]["kind"], "infeasible");
    assert_eq!(report["frames"], 0, "nothing ran");
    let out = Command::new(dom_bin())
        .args(["plan", file.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("infeasible task"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}
