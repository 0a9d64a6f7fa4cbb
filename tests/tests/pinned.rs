//! Pinned results: one seed's exact numbers, which fail loudly when behaviour changes.
//!
//! * `tests/pins/plan-narrow-passage.json`: `dom plan sim/scenarios/narrow-passage.toml` as
//!   `dom plan` plans it (iteration-bounded, the scenario's seed): target, pivot path, path
//!   set, bit for bit (the wall-clock timings, also the transfer's, left out);
//! * `tests/pins/run-box-insertion-baseline.json`: the lockstep `dom run` report of
//!   box-insertion with the baseline controller on the scenario's seed: every figure of the
//!   summary and where each feedback point ended (the wall-clock time and the time series
//!   left out).
//!
//! A change of behaviour (of the planner, the plant, the controller, the RNG, …) changes a
//! pin; the test then names every changed field. When the change is meant, rewrite the pins
//! and give the reason in the commit:
//!
//! ```sh
//! DOM_PIN_WRITE=1 nice -n 10 cargo test --release -p dom-tests --test pinned
//! git diff tests/pins/
//! ```
//!
//! The numbers are this platform's (x86-64 Linux): the planner and the plant use the
//! platform's `sin`/`cos`/`atan2`, whose last bit may differ elsewhere.
use dom_cli::plan::{iteration_bounded, plan_scenario};
use dom_cli::run::{run_embedded, RunConfig};
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_tests::scenario;
use serde_json::Value;
use std::path::PathBuf;

/// The env var that rewrites the pins instead of checking them.
const WRITE_VAR: &str = "DOM_PIN_WRITE";

fn pin_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("pins/{name}.json"))
}

/// Leaf paths where `a` and `b` differ (at most `max`).
fn diffs(at: &str, a: &Value, b: &Value, out: &mut Vec<String>, max: usize) {
    if out.len() >= max || a == b {
        return;
    }
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for k in keys {
                let (u, v) = (
                    x.get(k).unwrap_or(&Value::Null),
                    y.get(k).unwrap_or(&Value::Null),
                );
                diffs(&format!("{at}.{k}"), u, v, out, max);
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                diffs(&format!("{at}[{i}]"), u, v, out, max);
            }
        }
        _ => {
            let short = |v: &Value| {
                let s = v.to_string();
                if s.len() > 80 {
                    format!("{}… ({} chars)", &s[..80], s.len())
                } else {
                    s
                }
            };
            out.push(format!("{at}: pinned {}, now {}", short(a), short(b)));
        }
    }
}

/// Checks `now` against the pin `name`, or rewrites the pin when `DOM_PIN_WRITE=1`.
fn check_pin(name: &str, now: &Value) {
    let path = pin_path(name);
    let text = serde_json::to_string_pretty(now).expect("serialises") + "\n";
    if std::env::var(WRITE_VAR).as_deref() == Ok("1") {
        std::fs::create_dir_all(path.parent().expect("pins dir")).expect("pins dir");
        std::fs::write(&path, &text).expect("pin written");
        eprintln!("{WRITE_VAR}=1: wrote {}", path.display());
        return;
    }
    let how = format!(
        "if the change is meant: {WRITE_VAR}=1 nice -n 10 cargo test --release -p dom-tests \
         --test pinned, and give the reason in the commit"
    );
    let pinned = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("no pin {} ({e}); {how}", path.display()));
    let pinned: Value = serde_json::from_str(&pinned).expect("the pin parses");
    let mut d = Vec::new();
    diffs("", &pinned, now, &mut d, 20);
    assert!(
        d.is_empty(),
        "{name} changed ({}):\n  {}\n{how}",
        path.display(),
        d.join("\n  ")
    );
}

/// `v` with only `keys` kept (an object).
fn only(v: Value, keys: &[&str]) -> Value {
    let Value::Object(m) = v else {
        panic!("not an object: {v}")
    };
    let mut out = serde_json::Map::new();
    for k in keys {
        let x = m.get(*k).unwrap_or_else(|| panic!("no field {k}")).clone();
        out.insert((*k).to_string(), x);
    }
    Value::Object(out)
}

#[test]
fn narrow_passage_plan_is_pinned() {
    let s = iteration_bounded(scenario("narrow-passage"));
    let doc = plan_scenario(&s, s.planner.cost).expect("narrow-passage plans");
    assert_eq!(
        doc.planner_iterations, s.planner.iterations,
        "not cut by a clock"
    );
    let mut v = serde_json::to_value(&doc).expect("serialises");
    // wall-clock times are not behaviour
    if let Value::Object(m) = &mut v {
        m.remove("timings_ms");
        if let Some(Value::Object(t)) = m.get_mut("transfer") {
            t.remove("timings");
        }
    }
    check_pin("plan-narrow-passage", &v);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn box_insertion_baseline_lockstep_run_is_pinned() {
    let s = scenario("box-insertion");
    let seed = s.run.seed;
    let cfg = RunConfig::new(s, ControllerKind::Baseline, ClockKind::Lockstep, seed);
    let r = run_embedded(&cfg).await.expect("box-insertion runs");
    eprintln!("{}", r.summary());
    let ends: Vec<Value> = r
        .feedback_paths
        .iter()
        .map(|(id, pts)| serde_json::json!({ "id": id, "end": pts.last() }))
        .collect();
    let mut v = only(
        serde_json::to_value(&r).expect("serialises"),
        &[
            "scenario",
            "controller",
            "seed",
            "success",
            "duration_s",
            "final_feature_error",
            "final_angle_error_deg",
            "ee_obstacle_contacts",
            "do_obstacle_contact_s",
            "min_do_obstacle_px",
            "min_ee_obstacle_px",
            "max_strain",
            "max_penetration_px",
            "stuck_events",
            "relaxed_s",
            "min_bend_deg",
            "final_phase",
            "message",
            "failure",
            "plan_method",
            "frames",
            "service_errors",
        ],
    );
    if let Value::Object(m) = &mut v {
        m.insert("feedback_ends".into(), Value::Array(ends));
    }
    check_pin("run-box-insertion-baseline", &v);
}
