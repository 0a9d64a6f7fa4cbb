//! Replays the Near queries of one composite plan (scene 2, seed 1) against a fresh
//! [`dom_planner::NodeGrid`] and times them: `cargo run --release -p dom-planner --example
//! knn_replay [repeats]`. The query for node i is its own position in the grid of nodes
//! 0..i with k = k(i + 1), as in the planner.

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let cfg = dom_planner::SceneGenConfig::default();
    let scene = dom_planner::random_scene(2, &cfg).expect("the default scene fits");
    let params = dom_planner::PlannerParams {
        seed: 1,
        iterations: 10_000,
        time_budget_ms: 1e9,
        ..dom_planner::PlannerParams::default()
    };
    let planner = dom_planner::RrtStar::new(&scene, &params, dom_planner::CostKind::Composite, 2.0)
        .expect("valid parameters");
    let run = planner.run(cfg.start, cfg.goal).expect("free end points");
    // the tree points in order of insertion (a point may have several label nodes)
    let mut at = vec![None; run.tree.points()];
    for n in run.tree.nodes() {
        at[n.vertex].get_or_insert(n.point);
    }
    let pts: Vec<_> = at.into_iter().flatten().collect();
    let free_area = scene.width * scene.height * planner.clearance_map().free_fraction();
    let mut out = Vec::new();
    let mut best = f64::INFINITY;
    let mut sum = 0usize;
    for _ in 0..reps {
        let mut g =
            dom_planner::NodeGrid::new(scene.width, scene.height, params.iterations + 1, free_area);
        g.add(pts[0], 0);
        let t = std::time::Instant::now();
        for (i, &p) in pts.iter().enumerate().skip(1) {
            g.k_nearest(
                p,
                dom_planner::k_nearest(i + 1),
                params.near_radius_px,
                &mut out,
            );
            sum += out.len();
            g.add(p, i as u32);
        }
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
    }
    let mut best_add = f64::INFINITY;
    for _ in 0..reps {
        let mut g =
            dom_planner::NodeGrid::new(scene.width, scene.height, params.iterations + 1, free_area);
        let t = std::time::Instant::now();
        for (i, &p) in pts.iter().enumerate() {
            g.add(p, i as u32);
        }
        best_add = best_add.min(t.elapsed().as_secs_f64() * 1e3);
    }
    println!("adds alone: {best_add:.3} ms");
    println!(
        "{} queries: best {:.3} ms ({:.0} ns/query), {} neighbours/rep",
        pts.len() - 1,
        best,
        best * 1e6 / (pts.len() - 1) as f64,
        sum / reps
    );
}
