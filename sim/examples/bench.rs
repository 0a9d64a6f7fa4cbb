//! Prints the plant's benchmark figures as JSON: `cargo run -p dom-sim --release --example bench`.
fn main() {
    let figs = dom_sim::bench_sim();
    println!(
        "{}",
        serde_json::to_string_pretty(&figs).expect("figures serialise")
    );
}
