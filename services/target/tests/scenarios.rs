//! Runs Algorithm 5 on every shipped scenario that has a closed-loop task.

use dom_proto::Scenario;
use dom_target::{determine_target, SolveStatus, TargetParams};

#[test]
fn every_shipped_scenario_gets_a_feasible_target() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../sim/scenarios");
    let entries = std::fs::read_dir(dir).expect("sim/scenarios is readable");
    let mut paths: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    let mut checked = 0;
    for path in paths {
        let sc = Scenario::load(&path).unwrap();
        let Ok((object, task)) = sc.closed_loop() else {
            continue;
        };
        checked += 1;
        let r = determine_target(
            &sc.scene(),
            &object.rest_feedback(),
            task,
            &sc.constraints,
            &TargetParams::default(),
        )
        .unwrap();
        eprintln!(
            "{}: {:?} after {} it, residual {:.2e}, violation {:.2e}, pivot {}, S_d {:?}",
            path.display(),
            r.status,
            r.iterations,
            r.residual,
            r.max_violation,
            r.pivot,
            r.s_d
        );
        assert!(
            matches!(
                r.status,
                SolveStatus::Converged | SolveStatus::MaxIterations
            ),
            "{}: {r:?}",
            path.display()
        );
        assert!(
            r.residual < 1e-4 && r.max_violation < 1e-4,
            "{}: {r:?}",
            path.display()
        );
    }
    // the seven task scenarios of the README's table at least: a folder that lost them (or a
    // filter that skips them) must not pass by checking nothing
    assert!(checked >= 7, "only {checked} closed-loop scenarios checked");
}
