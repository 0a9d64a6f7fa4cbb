//! Planner benchmarks as a pure function: the CLI prints them as `{"benchmarks": [...]}`.
//! Speed goals are read from these figures, never asserted in tests.

use crate::scenes::{random_scene, SceneGenConfig};
use crate::{find_passages, plan_pivot, BARE_PIVOT_CLEARANCE_PX};
use dom_proto::scenario::{CostKind, NearKind, PlannerParams};
use std::time::Instant;

/// Random scenes per benchmark (seeds 1..=BENCH_SCENES).
pub const BENCH_SCENES: u64 = 3;
/// Planner seeds per scene.
pub const BENCH_SEEDS: u64 = 3;
/// RRT* iterations of the `_10k` benchmarks.
pub const BENCH_ITERATIONS: usize = 10_000;
/// Repetitions of the passage-finding benchmark per scene.
pub const BENCH_PASSAGE_REPEATS: usize = 5;

pub use dom_proto::bench::BenchFigure;

fn figure(name: &str, times: Vec<f64>) -> BenchFigure {
    BenchFigure::from_samples(name, &times)
}

/// The planner parameters of one benchmark RRT* run: `BENCH_ITERATIONS` iterations with no
/// wall-clock budget (so a run ends on iterations on any machine), planner seed `seed`, cost
/// `cost` and Near set `near`, everything else the defaults.
pub fn bench_params(seed: u64, cost: CostKind, near: NearKind) -> PlannerParams {
    PlannerParams {
        seed,
        cost,
        iterations: BENCH_ITERATIONS,
        time_budget_ms: 1e9,
        near,
        ..PlannerParams::default()
    }
}

/// Runs the planner benchmarks whose name contains `filter` (all with `None`) and returns
/// their figures:
///
/// * `passages_60` — [`find_passages`] on a random 500×300 scene with 60 obstacles;
/// * `rrt_composite_10k` — a whole [`plan_pivot`] (passages, clearance map, 10,000 RRT*
///   iterations with the composite cost, crossings) from (1, 1) to (499, 299) on such a scene,
///   δ = 2 px, time budget off;
/// * `rrt_composite_radius_10k` — the same with the radius Near ([`NearKind::Radius`]) instead
///   of the default k-nearest one;
/// * `rrt_length_10k` — the composite benchmark with the length cost.
///
/// Each RRT benchmark runs [`BENCH_SCENES`] scenes × [`BENCH_SEEDS`] seeds. A run that finds
/// no path is still timed (the work was done).
pub fn bench_plan(filter: Option<&str>) -> Vec<BenchFigure> {
    let wanted = |name: &str| filter.is_none_or(|f| name.contains(f));
    let cfg = SceneGenConfig::default();
    let scenes: Vec<_> = (1..=BENCH_SCENES)
        .filter_map(|s| random_scene(s, &cfg).ok())
        .collect();
    let mut out = Vec::new();
    if wanted("passages_60") {
        let mut times = Vec::new();
        for scene in &scenes {
            for _ in 0..BENCH_PASSAGE_REPEATS {
                let t = Instant::now();
                let ps = find_passages(scene);
                times.push(t.elapsed().as_secs_f64() * 1e3);
                std::hint::black_box(ps);
            }
        }
        out.push(figure("passages_60", times));
    }
    for (name, cost, near) in [
        ("rrt_composite_10k", CostKind::Composite, NearKind::KNearest),
        (
            "rrt_composite_radius_10k",
            CostKind::Composite,
            NearKind::Radius,
        ),
        ("rrt_length_10k", CostKind::Length, NearKind::KNearest),
    ] {
        if !wanted(name) {
            continue;
        }
        let mut times = Vec::new();
        for scene in &scenes {
            for seed in 1..=BENCH_SEEDS {
                let params = bench_params(seed, cost, near);
                let t = Instant::now();
                let plan = plan_pivot(
                    scene,
                    cfg.start,
                    cfg.goal,
                    &params,
                    cost,
                    BARE_PIVOT_CLEARANCE_PX,
                );
                times.push(t.elapsed().as_secs_f64() * 1e3);
                std::hint::black_box(plan.ok());
            }
        }
        out.push(figure(name, times));
    }
    out
}
