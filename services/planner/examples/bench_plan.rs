//! Prints the planner benchmarks: `cargo run --release -p dom-planner --example bench_plan [filter]`.

fn main() {
    let filter = std::env::args().nth(1);
    for f in dom_planner::bench_plan(filter.as_deref()) {
        println!(
            "{:<20} median {:8.2} ms  min {:8.2} ms  runs {}",
            f.name, f.median_ms, f.min_ms, f.runs
        );
    }
}
