//! placeholder
pub struct BenchFigure;
pub fn bench_sim() {}
