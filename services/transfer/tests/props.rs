//! Property tests: forward transfer in open space is always feasible and strong
//! homotopic-like; the general procedure never panics and always connects S₀ to S_d.

use dom_proto::scenario::PlannerParams;
use dom_proto::{Path, Point, Scene};
use dom_transfer::bench::bench_input;
use dom_transfer::{generate_path_set, Method, MethodChoice, TransferInput};
use proptest::prelude::*;

fn pt() -> impl Strategy<Value = (f64, f64)> {
    (-40.0..40.0f64, -40.0..40.0f64)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn forward_in_open_space(offs in prop::collection::vec((pt(), pt()), 1..6),
                             via in (150.0..490.0f64, 100.0..380.0f64)) {
        let scene = Scene::new(640.0, 480.0, vec![]);
        let a = Point::new(100.0, 240.0);
        let b = Point::new(540.0, 240.0);
        let mut s0 = vec![a];
        let mut sd = vec![b];
        for ((x0, y0), (x1, y1)) in &offs {
            s0.push(a + Point::new(*x0, *y0));
            sd.push(b + Point::new(*x0 + 0.3 * x1, *y0 + 0.3 * y1));
        }
        let pivot = Path::new(vec![a, Point::new(via.0, via.1), b]).unwrap();
        let inp = TransferInput {
            scene,
            passages: vec![],
            ids: (0..s0.len()).map(|i| format!("s{i}")).collect(),
            s0: s0.clone(),
            sd: sd.clone(),
            pivot: "s0".into(),
            pivot_path: pivot.clone(),
            crossings: vec![],
            pivot_path_delta_p: Some(pivot),
            params: PlannerParams::default(),
            method: MethodChoice::Auto,
        };
        let out = generate_path_set(&inp).unwrap();
        prop_assert_eq!(out.method, Method::Forward);
        prop_assert!(out.feasible);
        for (i, pp) in out.smoothed.paths.iter().enumerate() {
            prop_assert!(pp.path.start().dist(s0[i]) < 1e-9);
            prop_assert!(pp.path.end().dist(sd[i]) < 1e-9);
        }
        prop_assert!(out.strong_homotopic_like, "{:?}", out.homotopy);
    }

    #[test]
    fn general_never_panics_and_connects(k in 1usize..10,
                                         jitter in prop::collection::vec(pt(), 10)) {
        let mut inp = bench_input(k);
        let piv = inp.ids.iter().position(|i| *i == inp.pivot).unwrap();
        for (i, (x, y)) in jitter.iter().take(k).enumerate() {
            if i == piv {
                continue;
            }
            inp.sd[i] += Point::new(*x * 0.5, *y * 0.5);
        }
        let out = generate_path_set(&inp).unwrap();
        for (i, pp) in out.raw.paths.iter().enumerate() {
            prop_assert!(pp.path.start().dist(inp.s0[i]) < 1e-9);
            prop_assert!(pp.path.end().dist(inp.sd[i]) < 1e-9);
        }
        prop_assert!(out.feasible, "{:?}", out.paths);
    }
}
