//! Prints the path of every `bench_plan` RRT* run (scene × seed × cost): its cost, length,
//! narrowest crossed passage and a hash of its point bits, so that two builds can be compared
//! (`cargo run --release -p dom-planner --example bench_paths`). The length-cost rows must be
//! bit-identical across changes of the composite-cost code.

use dom_planner::bench::{bench_params, BENCH_SCENES, BENCH_SEEDS};
use dom_planner::{
    plan_pivot, random_scene, CostKind, NearKind, SceneGenConfig, BARE_PIVOT_CLEARANCE_PX,
};
use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};

fn main() {
    let cfg = SceneGenConfig::default();
    for (name, cost, near) in [
        ("composite", CostKind::Composite, NearKind::KNearest),
        ("composite_radius", CostKind::Composite, NearKind::Radius),
        ("length", CostKind::Length, NearKind::KNearest),
    ] {
        for s in 1..=BENCH_SCENES {
            let Ok(scene) = random_scene(s, &cfg) else {
                println!("{name:<17} scene {s} not generated");
                continue;
            };
            for seed in 1..=BENCH_SEEDS {
                let params = bench_params(seed, cost, near);
                match plan_pivot(
                    &scene,
                    cfg.start,
                    cfg.goal,
                    &params,
                    cost,
                    BARE_PIVOT_CLEARANCE_PX,
                ) {
                    Ok(plan) => {
                        let mut h = DefaultHasher::new();
                        for p in plan.path.points() {
                            p.x.to_bits().hash(&mut h);
                            p.y.to_bits().hash(&mut h);
                        }
                        println!(
                            "{name:<17} scene {s} seed {seed}  cost {:12.6}  length {:9.3}  \
                             w_min {:>8}  points {:3}  nodes {:6}  hash {:016x}",
                            plan.cost,
                            plan.length,
                            plan.min_passage_width
                                .map_or("-".into(), |w| format!("{w:.2}")),
                            plan.path.points().len(),
                            plan.nodes,
                            h.finish()
                        );
                    }
                    Err(e) => println!("{name:<17} scene {s} seed {seed}  no plan: {e}"),
                }
            }
        }
    }
}
