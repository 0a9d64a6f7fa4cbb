//! Timing figures of path-set generation (the `pathset_k{K}` benchmarks).
//!
//! The case is the Fig. 13(a) scene (640×480, two columns of three obstacles, 120 px passages)
//! with K feedback points on a grid over a 60×40 px patch of the object, the pivot at the grid
//! point nearest the patch centre, and a hand-made pivot path through the passages (E2, E3) and
//! (E5, E6). No δ_p pivot path is given, so the general procedure (repositioning, deformable
//! transfer, resolution, smoothing, homotopy check) is timed, after the pivot path is given.

use crate::fixtures::{crossings, rect, valid_passages};
use crate::{generate_path_set, MethodChoice, TransferInput};
pub use dom_proto::bench::BenchFigure;
use dom_proto::scenario::PlannerParams;
use dom_proto::{Obstacle, Path, Point, Scene};

/// Timed runs for K < [`BENCH_LARGE_K`].
pub const BENCH_RUNS: usize = 21;

/// Timed runs for K ≥ [`BENCH_LARGE_K`] (a run takes much longer: K² homotopy pairs).
pub const BENCH_RUNS_LARGE: usize = 3;

/// From this K on, [`BENCH_RUNS_LARGE`] runs are timed.
pub const BENCH_LARGE_K: usize = 64;

/// Size of the patch the feedback points are spread over, px.
pub const BENCH_PATCH_PX: [f64; 2] = [60.0, 40.0];

/// The benchmark input for K feedback points (K ≥ 1).
pub fn bench_input(k: usize) -> TransferInput {
    let k = k.max(1);
    let names = ["E1", "E2", "E3", "E4", "E5", "E6"];
    let rects = [
        rect(220.0, 0.0, 260.0, 60.0),
        rect(220.0, 100.0, 260.0, 240.0),
        rect(220.0, 360.0, 260.0, 480.0),
        rect(400.0, 0.0, 440.0, 60.0),
        rect(400.0, 100.0, 440.0, 240.0),
        rect(400.0, 360.0, 440.0, 480.0),
    ];
    let scene = Scene::new(
        640.0,
        480.0,
        names
            .iter()
            .zip(rects)
            .map(|(n, p)| Obstacle {
                name: (*n).to_string(),
                polygon: p,
            })
            .collect(),
    );
    // grid of K points over the patch
    let cols = ((k as f64 * BENCH_PATCH_PX[0] / BENCH_PATCH_PX[1])
        .sqrt()
        .ceil() as usize)
        .max(1);
    let rows = k.div_ceil(cols);
    let origin = Point::new(90.0, 270.0);
    let target_shift = Point::new(420.0, 0.0);
    let cell = |n: usize, len: f64| if n > 1 { len / (n - 1) as f64 } else { 0.0 };
    let (dx, dy) = (cell(cols, BENCH_PATCH_PX[0]), cell(rows, BENCH_PATCH_PX[1]));
    let mut s0 = Vec::with_capacity(k);
    for i in 0..k {
        let (c, r) = (i % cols, i / cols);
        s0.push(origin + Point::new(c as f64 * dx, r as f64 * dy));
    }
    let centre = origin + Point::new(0.5 * BENCH_PATCH_PX[0], 0.5 * BENCH_PATCH_PX[1]);
    let pivot = (0..k)
        .min_by(|&a, &b| s0[a].dist(centre).total_cmp(&s0[b].dist(centre)))
        .unwrap_or(0);
    // targets: translated and slightly spread out (so the set deforms)
    let sd: Vec<Point> = s0
        .iter()
        .map(|&p| centre + target_shift + (p - centre) * 1.2)
        .collect();
    let (a, b) = (s0[pivot], sd[pivot]);
    let pivot_path = Path::new(vec![
        a,
        Point::new(200.0, 335.0),
        Point::new(280.0, 335.0),
        Point::new(380.0, 335.0),
        Point::new(460.0, 335.0),
        b,
    ])
    .expect("constant, finite points make a valid path");
    let passages = valid_passages(&scene);
    let cr = crossings(&pivot_path, &passages);
    TransferInput {
        scene,
        passages,
        ids: (1..=k).map(|i| format!("s{i}")).collect(),
        s0,
        sd,
        pivot: format!("s{}", pivot + 1),
        pivot_path,
        crossings: cr,
        pivot_path_delta_p: None,
        params: PlannerParams::default(),
        method: MethodChoice::Auto,
    }
}

/// Times [`generate_path_set`] for K feedback points (see the module docs) after one untimed
/// warm-up and returns the median and minimum wall-clock time in ms, named `pathset_k{K}`
/// (the shared [`BenchFigure`] shape of `dom bench --json`).
pub fn bench_pathset(k: usize) -> BenchFigure {
    let input = bench_input(k);
    let runs = if k >= BENCH_LARGE_K {
        BENCH_RUNS_LARGE
    } else {
        BENCH_RUNS
    };
    dom_proto::bench::time_runs(&format!("pathset_k{k}"), runs, |_| {
        let _ = std::hint::black_box(generate_path_set(&input));
    })
}

/// The K values of the `pathset_k{K}` benchmarks.
pub const BENCH_KS: [usize; 4] = [2, 8, 32, 128];

/// Runs the `pathset_k{K}` benchmarks (K in [`BENCH_KS`]) whose name contains `filter` (all
/// with `None`), for `dom bench`.
pub fn bench_transfer(filter: Option<&str>) -> Vec<BenchFigure> {
    BENCH_KS
        .iter()
        .filter(|k| filter.is_none_or(|f| format!("pathset_k{k}").contains(f)))
        .map(|&k| bench_pathset(k))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_names_and_filter() {
        let figs = bench_transfer(Some("pathset_k2"));
        assert_eq!(figs.len(), 1);
        assert_eq!(figs[0].name, "pathset_k2");
        assert_eq!(figs[0].runs, BENCH_RUNS);
        assert!(figs[0].min_ms <= figs[0].median_ms);
        // a bench input is a valid problem for every K
        for k in [1, 3, 5] {
            let inp = bench_input(k);
            assert_eq!(inp.ids.len(), k);
            assert!(generate_path_set(&inp).is_ok());
        }
    }
}
