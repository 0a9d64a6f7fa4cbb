//! Speed figures of the plant. Measured, never asserted in tests.

use crate::arm::ArmCommand;
use crate::plant::Plant;
pub use dom_proto::bench::BenchFigure;
use dom_proto::scenario::ArmName;
use dom_proto::Scenario;
use std::time::Instant;

/// Timed runs per figure (after one warm-up run).
pub const BENCH_RUNS: usize = 7;
/// Command rate of the benchmark's scripted arms, Hz.
pub const BENCH_COMMAND_HZ: f64 = 25.0;

/// The benchmark scene: a 20 × 10-node sheet held by both arms among 10 obstacles, one of
/// which it rubs against.
pub fn bench_scenario() -> Scenario {
    let mut text =
        String::from("name = \"bench-sheet-20x10\"\n[workspace]\nwidth = 640\nheight = 480\n");
    // Ten obstacles: a row above, a row below, and one the sheet is pushed against.
    let rects = [
        (20.0, 20.0),
        (140.0, 30.0),
        (260.0, 20.0),
        (380.0, 30.0),
        (500.0, 20.0),
        (20.0, 400.0),
        (140.0, 410.0),
        (260.0, 400.0),
        (380.0, 410.0),
    ];
    for (k, (x, y)) in rects.iter().enumerate() {
        text.push_str(&format!(
            "[[obstacles]]\nname = \"o{k}\"\npolygon = [[{x}, {y}], [{}, {y}], [{}, {}], [{x}, {}]]\n",
            x + 60.0,
            x + 60.0,
            y + 40.0,
            y + 40.0
        ));
    }
    text.push_str(
        "[[obstacles]]\nname = \"post\"\npolygon = [[300, 300], [330, 300], [315, 330]]\n\
         [object]\nkind = \"sheet\"\norigin = [200, 180]\nsize = [190, 90]\n\
         [object.material]\nresolution = [20, 10]\n\
         [[object.grasps]]\narm = \"left\"\nat = [0, 20]\n\
         [[object.grasps]]\narm = \"right\"\nat = [190, 20]\n\
         [[object.feedback]]\nid = \"s1\"\nat = [95, 45]\n\
         [[object.feedback]]\nid = \"s2\"\nat = [190, 90]\n\
         [task]\nfeatures = [{ kind = \"point\", point = \"s1\", target = [300, 250] }]\n",
    );
    Scenario::from_toml_str(&text).expect("the benchmark scenario is valid")
}

/// Simulates one second of the benchmark scene (arms sweeping the sheet down onto the post
/// and back), commands at [`BENCH_COMMAND_HZ`], camera on. Returns the wall time, ms.
fn one_second(s: &Scenario) -> f64 {
    let mut p = Plant::new(s, 1).expect("the benchmark plant builds");
    let dt = 1.0 / BENCH_COMMAND_HZ;
    let t0 = Instant::now();
    let n = BENCH_COMMAND_HZ as u64;
    for k in 1..=n {
        let phase = k as f64 * dt * std::f64::consts::TAU;
        let v = [0.03 * phase.cos(), -0.06 * phase.sin()];
        for arm in ArmName::ALL {
            let _ = p.command(
                arm,
                ArmCommand {
                    seq: k,
                    stamp_ns: p.time_ns(),
                    velocity_m_s: v,
                },
            );
        }
        p.step(dt).expect("a valid step");
    }
    t0.elapsed().as_secs_f64() * 1e3
}

fn figure(name: &str, ms: Vec<f64>, per_second: bool) -> BenchFigure {
    let mut f = BenchFigure::from_samples(name, &ms);
    f.realtime_factor = (per_second && f.median_ms > 0.0).then(|| 1e3 / f.median_ms);
    f
}

/// Runs the plant benchmarks: `sim_sheet_20x10` (ms per simulated second at 1 kHz
/// substeps, and the realtime factor) and `truth_sheet_20x10` (ms per [`Plant::truth`]).
pub fn bench_sim() -> Vec<BenchFigure> {
    let s = bench_scenario();
    one_second(&s);
    let sim: Vec<f64> = (0..BENCH_RUNS).map(|_| one_second(&s)).collect();
    let mut p = Plant::new(&s, 1).expect("the benchmark plant builds");
    p.step(0.5).expect("a valid step");
    let truth: Vec<f64> = (0..BENCH_RUNS)
        .map(|_| {
            let t0 = Instant::now();
            let t = p.truth();
            std::hint::black_box(t);
            t0.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    vec![
        figure("sim_sheet_20x10", sim, true),
        figure("truth_sheet_20x10", truth, false),
    ]
}
