//! The one shape of benchmark figures printed by `dom bench … --json`:
//! `{"benchmarks": [{"name", "median_ms", "min_ms", "runs", …}, …]}`.

use serde::{Deserialize, Serialize};
use std::time::Instant;

/// One benchmark's figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchFigure {
    pub name: String,
    /// Median wall time of one run, ms.
    pub median_ms: f64,
    /// Fastest run, ms.
    pub min_ms: f64,
    pub runs: usize,
    /// Simulated seconds per wall second (plant benchmarks only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realtime_factor: Option<f64>,
    /// Latency percentiles (loop benchmarks only), ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p50_ms: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p99_ms: Option<f64>,
}

/// The `--json` document.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchReport {
    pub benchmarks: Vec<BenchFigure>,
}

impl BenchFigure {
    /// Figures from per-run wall times in ms (empty input gives zeros).
    pub fn from_samples(name: &str, samples_ms: &[f64]) -> BenchFigure {
        let mut s: Vec<f64> = samples_ms
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        s.sort_by(f64::total_cmp);
        BenchFigure {
            name: name.to_string(),
            median_ms: percentile(&s, 0.5),
            min_ms: s.first().copied().unwrap_or(0.0),
            runs: s.len(),
            realtime_factor: None,
            p50_ms: None,
            p99_ms: None,
        }
    }
}

/// Runs `f` `runs` times (after one untimed warm-up) and returns its figures.
pub fn time_runs(name: &str, runs: usize, mut f: impl FnMut(usize)) -> BenchFigure {
    f(usize::MAX);
    let samples: Vec<f64> = (0..runs)
        .map(|i| {
            let t = Instant::now();
            f(i);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    BenchFigure::from_samples(name, &samples)
}

/// The `q`-quantile (0..=1) of sorted samples, nearest-rank; 0 for no samples.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() as f64 - 1.0) * q.clamp(0.0, 1.0)).round() as usize;
    sorted[i]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_from_samples() {
        let f = BenchFigure::from_samples("x", &[3.0, 1.0, 2.0, f64::NAN]);
        assert_eq!((f.median_ms, f.min_ms, f.runs), (2.0, 1.0, 3));
        let j = serde_json::to_string(&f).unwrap();
        assert!(!j.contains("realtime_factor"), "{j}");
        assert_eq!(percentile(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.99), 5.0);
    }

    #[test]
    fn time_runs_counts_runs() {
        let mut calls = 0;
        let f = time_runs("y", 4, |_| calls += 1);
        assert_eq!(f.runs, 4);
        assert_eq!(calls, 5);
    }
}
