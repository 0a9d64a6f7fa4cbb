//! Repeats the `rrt_composite_10k` benchmark plans (3 scenes × 3 seeds) `R` times and prints
//! the median plan time (for profiling and quick timing):
//! `cargo run --release -p dom-planner --example plan_loop [R] [composite|length] [k_nearest|radius]`.

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let cost = match std::env::args().nth(2).as_deref() {
        Some("length") => dom_planner::CostKind::Length,
        _ => dom_planner::CostKind::Composite,
    };
    let near = match std::env::args().nth(3).as_deref() {
        Some("radius") => dom_planner::NearKind::Radius,
        _ => dom_planner::NearKind::KNearest,
    };
    let cfg = dom_planner::SceneGenConfig::default();
    let scenes: Vec<_> = (1..=3)
        .filter_map(|s| dom_planner::random_scene(s, &cfg).ok())
        .collect();
    let mut times = Vec::new();
    let mut check = 0.0;
    for _ in 0..reps {
        for scene in &scenes {
            for seed in 1..=3 {
                let params = dom_planner::PlannerParams {
                    seed,
                    cost,
                    iterations: 10_000,
                    time_budget_ms: 1e9,
                    near,
                    ..dom_planner::PlannerParams::default()
                };
                let t = std::time::Instant::now();
                let plan = dom_planner::plan_pivot(scene, cfg.start, cfg.goal, &params, cost, 2.0);
                times.push(t.elapsed().as_secs_f64() * 1e3);
                if let Ok(p) = plan {
                    check += p.cost;
                }
            }
        }
    }
    let cpu_ms = process_cpu_ms();
    times.sort_by(f64::total_cmp);
    println!(
        "median {:.2} ms  min {:.2} ms  runs {}  cpu/run {:.2} ms  cost checksum {:.6}",
        times[times.len() / 2],
        times[0],
        times.len(),
        cpu_ms / times.len() as f64,
        check / reps as f64
    );
}

/// User + system CPU time of this process so far, ms (Linux `/proc/self/stat`, 100 ticks/s
/// assumed; NaN elsewhere).
fn process_cpu_ms() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // fields after the parenthesised command name: state is field 3, utime 14, stime 15
    let Some(rest) = stat.rsplit(')').next() else {
        return f64::NAN;
    };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        f.get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (ticks(11) + ticks(12)) * 10.0
}
