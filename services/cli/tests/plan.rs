//! `dom plan` on the shipped paper scenarios: the behaviour the paper reports, from the files
//! users run, through the same pipeline as the command, iteration-bounded as `dom plan` plans
//! (no wall-clock budget: the same on a loaded machine).

use dom_cli::plan::{iteration_bounded, plan_scenario, PlanArgs, PlanDoc};
use dom_proto::scenario::CostKind;
use dom_proto::{Point, Scenario};

fn scenario(name: &str) -> Scenario {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../sim/scenarios/{name}.toml"));
    iteration_bounded(Scenario::load(&p).unwrap_or_else(|e| panic!("{name}: {e}")))
}

fn plan(name: &str, cost: Option<CostKind>) -> PlanDoc {
    let s = scenario(name);
    let cost = cost.unwrap_or(s.planner.cost);
    plan_scenario(&s, cost).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The user-obstacle pairs the pivot path crosses, as sorted name pairs, walls left out.
fn crossed(doc: &PlanDoc) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = doc
        .pivot_passages
        .iter()
        .filter(|c| !c.obstacles.iter().any(|o| o.starts_with("wall_")))
        .map(|c| {
            let mut o = c.obstacles.clone();
            o.sort();
            (o[0].clone(), o[1].clone())
        })
        .collect();
    v.sort();
    v.dedup();
    v
}

fn pair(a: &str, b: &str) -> (String, String) {
    (a.to_string(), b.to_string())
}

#[test]
fn fig12_length_cost_takes_the_narrow_passages() {
    let d = plan("fig12a", None);
    let c = crossed(&d);
    assert!(
        c.contains(&pair("E2", "E3")) && c.contains(&pair("E5", "E6")),
        "{c:?}"
    );
    assert!(d.pivot_min_passage_px.unwrap() < 40.0);
}

#[test]
fn fig12_composite_cost_takes_the_wider_of_aligned_passages() {
    {
        let name = "fig12b";
        let d = plan(name, None);
        let c = crossed(&d);
        assert!(
            c.contains(&pair("E1", "E2")) && c.contains(&pair("E4", "E5")),
            "{name}: {c:?}"
        );
        assert!(
            !c.contains(&pair("E2", "E3")) && !c.contains(&pair("E5", "E6")),
            "{name}: {c:?}"
        );
        // and the length cost on the same file does not
        let l = plan(name, Some(CostKind::Length));
        assert!(
            l.pivot_length_px < d.pivot_length_px,
            "the wide route is the longer one"
        );
    }
    let d = plan("fig12d", None);
    let c = crossed(&d);
    assert!(
        c.contains(&pair("E1", "E2")) && c.contains(&pair("E5", "E6")),
        "fig12d: {c:?}"
    );
}

#[test]
fn fig12_equal_widths_take_the_shorter_path() {
    let d = plan("fig12c", None);
    let c = crossed(&d);
    // (E4,E5) and (E5,E6) are both 60 px; (E5,E6) gives the shorter path
    assert!(
        c.contains(&pair("E5", "E6")) && !c.contains(&pair("E4", "E5")),
        "{c:?}"
    );
}

#[test]
fn fig13a_assumptions_fail_and_the_general_procedure_is_feasible() {
    let d = plan("fig13a", None);
    assert_eq!(d.method, dom_proto::msg::PlanMethod::General);
    assert!((d.delta_p.unwrap() - 70.0).abs() < 1e-9);
    let t = d.transfer.as_ref().unwrap();
    assert!(!t.assumptions.holds);
    assert!(d.feasible && d.strong_homotopic_like);
}

#[test]
fn narrow_passage_direct_transfer_collides_and_general_fixes_it() {
    let d = plan("narrow-passage", None);
    let t = d.transfer.as_ref().unwrap();
    assert_eq!(d.method, dom_proto::msg::PlanMethod::General);
    assert_eq!(t.direct_transfer_colliding, vec!["s2".to_string()]);
    assert!(d.feasible, "{:?}", t.paths);
    // the pivot takes the wider (E2,E3) passage although the path is longer
    assert!(crossed(&d).contains(&pair("E2", "E3")), "{:?}", crossed(&d));
    assert!(!crossed(&d).contains(&pair("E1", "E2")));
}

#[test]
fn every_path_set_scenario_is_feasible_and_ends_at_the_targets() {
    for name in [
        "fig13a",
        "fig13b",
        "fig13c",
        "fig13d",
        "fig14-k4",
        "fig14-k8",
        "narrow-passage",
        "bending-move",
        "foam-block",
        "box-insertion",
        "cable-insertion",
        "single-point",
    ] {
        let d = plan(name, None);
        assert!(d.feasible, "{name} is not feasible");
        assert_eq!(d.path_set.len(), d.s0.len(), "{name}");
        for (pp, (s0, sd)) in d.path_set.paths.iter().zip(d.s0.iter().zip(&d.sd)) {
            assert_eq!(pp.point, s0.id);
            assert!(pp.path.start().dist(s0.at) < 1e-6, "{name} {}", pp.point);
            assert!(pp.path.end().dist(sd.at) < 1e-6, "{name} {}", pp.point);
        }
    }
    assert_eq!(plan("fig14-k8", None).path_set.len(), 8);
    assert_eq!(plan("fig14-k4", None).path_set.len(), 4);
}

#[test]
fn same_seed_same_plan_other_seed_other_tree() {
    let a = plan("fig13b", None);
    let b = plan("fig13b", None);
    let n = scenario("fig13b").planner.iterations;
    assert_eq!(
        a.planner_iterations, n,
        "every iteration ran: not cut by a clock"
    );
    assert_eq!(b.planner_iterations, n);
    assert_eq!(a.pivot_path, b.pivot_path);
    assert_eq!(a.path_set, b.path_set);
    let mut s = scenario("fig13b");
    s.planner.seed += 1;
    let c = plan_scenario(&s, s.planner.cost).unwrap();
    assert_ne!(a.pivot_path, c.pivot_path);
}

#[test]
fn plan_json_has_the_documented_keys() {
    let d = plan("narrow-passage", None);
    let v = serde_json::to_value(&d).unwrap();
    for key in [
        "pivot_path",
        "pivot_path_repositioned",
        "passages",
        "pivot_passages",
        "path_set",
        "feasible",
        "strong_homotopic_like",
        "timings_ms",
    ] {
        assert!(v.get(key).is_some(), "plan.json lacks {key}");
    }
    let first = &v["path_set"]["paths"][0];
    assert!(
        first["point"].is_string() && first["path"][0].is_array(),
        "{first}"
    );
    let start: Point = serde_json::from_value(v["pivot_path"][0].clone()).unwrap();
    assert_eq!(start, d.s0[0].at);
    assert!(v["passages"][0]["obstacles"].is_array() && v["passages"][0]["width"].is_number());
}

#[test]
fn bare_pivot_problem_plans_only_the_pivot() {
    let d = plan("fig12b", None);
    assert_eq!(d.method, dom_proto::msg::PlanMethod::PivotOnly);
    assert!(d.path_set.is_empty());
    assert_eq!(d.pivot_path.first().copied(), Some(Point::new(60.0, 240.0)));
    assert_eq!(d.pivot_path.last().copied(), Some(Point::new(580.0, 240.0)));
}

/// planner_iterations of the plan.json `dom plan` writes for `name` with `time_budget_ms`.
fn dom_plan_iterations(name: &str, time_budget_ms: Option<f64>) -> u64 {
    let out = std::env::temp_dir().join(format!(
        "dom-plan-budget-{name}-{}-{}",
        std::process::id(),
        time_budget_ms.is_some()
    ));
    let args = PlanArgs {
        scenario: std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../../sim/scenarios/{name}.toml")),
        cost: None,
        seed: None,
        out: Some(out.clone()),
        json: false,
        time_budget_ms,
    };
    dom_cli::plan::run(&args).expect("dom plan runs");
    let text = std::fs::read_to_string(out.join("plan.json")).expect("plan.json written");
    let _ = std::fs::remove_dir_all(&out);
    let doc: serde_json::Value = serde_json::from_str(&text).expect("plan.json parses");
    doc["planner_iterations"]
        .as_u64()
        .expect("planner_iterations")
}

/// `dom plan` ends on iterations, not on the scenario's 2 s wall-clock budget, unless
/// `--time-budget-ms` asks for one (then a 1 ms budget cuts the plan short).
#[test]
fn dom_plan_is_iteration_bounded_unless_a_time_budget_is_given() {
    let n = scenario("fig13b").planner.iterations as u64;
    assert_eq!(dom_plan_iterations("fig13b", None), n);
    let cut = dom_plan_iterations("fig13b", Some(1.0));
    assert!(cut < n, "a 1 ms budget ran {cut} of {n} iterations");
}
