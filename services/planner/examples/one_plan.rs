//! One composite plan on random scene 2 (for profiling and instruction counts):
//! `cargo run --release -p dom-planner --example one_plan [composite|length] [k_nearest|radius]`.

fn main() {
    let cost = match std::env::args().nth(1).as_deref() {
        Some("length") => dom_planner::CostKind::Length,
        _ => dom_planner::CostKind::Composite,
    };
    let near = match std::env::args().nth(2).as_deref() {
        Some("radius") => dom_planner::NearKind::Radius,
        _ => dom_planner::NearKind::KNearest,
    };
    let cfg = dom_planner::SceneGenConfig::default();
    let scene = dom_planner::random_scene(2, &cfg).expect("the default scene fits");
    let params = dom_planner::PlannerParams {
        seed: 1,
        iterations: 10_000,
        time_budget_ms: 1e9,
        near,
        ..dom_planner::PlannerParams::default()
    };
    match dom_planner::plan_pivot(&scene, cfg.start, cfg.goal, &params, cost, 2.0) {
        Ok(p) => println!(
            "cost {:.4} length {:.1} nodes {} crossings {} elapsed {:.1} ms",
            p.cost,
            p.length,
            p.nodes,
            p.crossings.len(),
            p.elapsed_ms
        ),
        Err(e) => println!("no plan: {e}"),
    }
}
