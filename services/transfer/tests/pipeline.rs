//! End-to-end tests of path-set generation on the paper's cases.

use dom_proto::scenario::PlannerParams;
use dom_proto::{Obstacle, Path, Point, Scene};
use dom_transfer::bench::bench_input;
use dom_transfer::collide::path_is_free;
use dom_transfer::fixtures::{crossings, rect, valid_passages};
use dom_transfer::forward::forward_transfer;
use dom_transfer::{
    generate_path_set, Method, MethodChoice, RepositionAction, TransferError, TransferInput,
    TransferOutput,
};

fn p(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

fn scene(obs: &[(&str, [f64; 4])]) -> Scene {
    Scene::new(
        640.0,
        480.0,
        obs.iter()
            .map(|(n, r)| Obstacle {
                name: (*n).to_string(),
                polygon: rect(r[0], r[1], r[2], r[3]),
            })
            .collect(),
    )
}

fn input(
    scene: Scene,
    ids: &[&str],
    s0: Vec<Point>,
    sd: Vec<Point>,
    pivot_path: Path,
    delta_p_path: Option<Path>,
) -> TransferInput {
    let passages = valid_passages(&scene);
    let cr = crossings(&pivot_path, &passages);
    TransferInput {
        scene,
        passages,
        ids: ids.iter().map(|s| s.to_string()).collect(),
        s0,
        sd,
        pivot: ids[0].to_string(),
        pivot_path,
        crossings: cr,
        pivot_path_delta_p: delta_p_path,
        params: PlannerParams::default(),
        method: MethodChoice::Auto,
    }
}

fn assert_ends(out: &TransferOutput, inp: &TransferInput) {
    for (set, name) in [(&out.raw, "raw"), (&out.smoothed, "smoothed")] {
        for (i, id) in inp.ids.iter().enumerate() {
            let path = set.get(id).expect("every id has a path");
            assert!(path.start().dist(inp.s0[i]) < 1e-9, "{name} {id} start");
            assert!(path.end().dist(inp.sd[i]) < 1e-9, "{name} {id} end");
        }
    }
}

fn assert_all_free(out: &TransferOutput, inp: &TransferInput) {
    for (set, name) in [(&out.raw, "raw"), (&out.smoothed, "smoothed")] {
        for pp in &set.paths {
            assert!(
                path_is_free(&inp.scene, &pp.path),
                "{name} path of {} collides: {:?}",
                pp.point,
                pp.path.points()
            );
        }
    }
    assert!(out.feasible);
}

#[test]
fn forward_transfer_on_an_open_scene() {
    let sc = scene(&[("far", [560.0, 20.0, 620.0, 60.0])]);
    let s0 = vec![p(100.0, 200.0), p(100.0, 240.0), p(140.0, 220.0)];
    let sd = vec![p(500.0, 250.0), p(495.0, 300.0), p(545.0, 262.0)];
    let pivot = Path::new(vec![s0[0], p(300.0, 150.0), sd[0]]).unwrap();
    let inp = input(
        sc,
        &["s1", "s2", "s3"],
        s0,
        sd,
        pivot.clone(),
        Some(pivot.clone()),
    );
    let out = generate_path_set(&inp).unwrap();
    assert!(out.assumptions.holds, "{:?}", out.assumptions.reasons);
    assert_eq!(out.method, Method::Forward);
    assert!(out.fallback_reason.is_none());
    assert_ends(&out, &inp);
    assert_all_free(&out, &inp);
    assert!(out.strong_homotopic_like, "{:?}", out.homotopy);
    assert_eq!(out.homotopy.len(), 3);
    // δ_p = max(Θ(S0), Θ(Sd)) = max(40, |(45,12)|·... ) computed independently
    let expect = inp.sd[1].dist(inp.sd[0]).max(inp.s0[1].dist(inp.s0[0]));
    assert!((out.delta_p - expect).abs() < 1e-9);
    // the pivot path is kept; the others are translated copies up to the truncation point
    assert_eq!(out.raw.get("s1").unwrap(), &pivot);
    let s2 = out.raw.get("s2").unwrap();
    assert!(s2.points()[1].dist(p(300.0, 190.0)) < 1e-9);
    assert!(serde_json::to_string(&out).is_ok());
}

/// The Fig. 13(a) scene (sim/scenarios/fig13a.toml).
fn fig13a() -> Scene {
    scene(&[
        ("E1", [220.0, 0.0, 260.0, 60.0]),
        ("E2", [220.0, 100.0, 260.0, 240.0]),
        ("E3", [220.0, 360.0, 260.0, 480.0]),
        ("E4", [400.0, 0.0, 440.0, 60.0]),
        ("E5", [400.0, 100.0, 440.0, 240.0]),
        ("E6", [400.0, 360.0, 440.0, 480.0]),
    ])
}

#[test]
fn fig13a_assumptions_fail_but_general_procedure_is_feasible() {
    let sc = fig13a();
    let s0 = vec![p(120.0, 205.0), p(120.0, 275.0)];
    let sd = vec![p(540.0, 205.0), p(540.0, 275.0)];
    // small-δ pivot path through (E2, E3) and (E5, E6), low in both passages
    let pivot = Path::new(vec![s0[0], p(240.0, 320.0), p(420.0, 320.0), sd[0]]).unwrap();
    let inp = input(sc, &["s1", "s2"], s0, sd, pivot, None);
    // the narrow passages crossed (the diagonal, wider ones between the columns too)
    let narrow = |o: &[String; 2]| o == &["E2", "E3"] || o == &["E5", "E6"];
    let widths: Vec<f64> = inp
        .crossings
        .iter()
        .filter(|c| narrow(&c.obstacles))
        .map(|c| c.width)
        .collect();
    assert_eq!(widths.len(), 2, "{:?}", inp.crossings);
    assert!(widths.iter().all(|w| (w - 120.0).abs() < 1e-9));
    let out = generate_path_set(&inp).unwrap();
    assert!((out.delta_p - 70.0).abs() < 1e-9);
    assert!(120.0 < 2.0 * out.delta_p);
    assert!(!out.assumptions.holds);
    assert!(!out.assumptions.pivot_path_in_interior);
    assert!(!out.assumptions.reasons.is_empty());
    assert_eq!(out.method, Method::General);
    // the direct transfer of s2 runs into E3
    assert_eq!(out.direct_transfer_colliding, vec!["s2".to_string()]);
    // the chord fits the 120 px passages but sticks out of them: translated
    let adj: Vec<_> = out
        .repositioning
        .iter()
        .filter(|a| narrow(&a.obstacles))
        .collect();
    assert_eq!(adj.len(), 2);
    assert!(adj.iter().all(|a| a.action == RepositionAction::Translated));
    assert!(adj.iter().all(|a| (a.chord - 70.0).abs() < 1.0));
    assert_ends(&out, &inp);
    assert_all_free(&out, &inp);
    assert!(out.strong_homotopic_like, "{:?}", out.homotopy);
    // the repositioned pivot moved up, away from E3 and E6
    assert!(adj.iter().all(|a| a.shift.y < 0.0), "{adj:?}");
}

#[test]
fn k_2_4_8_sets_are_feasible_in_a_multi_passage_scene() {
    for k in [2usize, 4, 8] {
        let inp = bench_input(k);
        assert!(inp.crossings.len() >= 2, "K={k}: {:?}", inp.crossings);
        let out = generate_path_set(&inp).unwrap();
        assert_eq!(out.raw.len(), k);
        assert_ends(&out, &inp);
        assert_all_free(&out, &inp);
        assert!(out.strong_homotopic_like, "K={k}: {:?}", out.homotopy);
        assert_eq!(out.homotopy.len(), k * (k - 1) / 2);
    }
}

#[test]
fn narrow_passage_case_of_section_vi_f() {
    // three obstacles, passages (E1,E2) 80 px and (E2,E3) 110 px; s1 and s2 130 px apart
    let sc = scene(&[
        ("E1", [300.0, 0.0, 360.0, 130.0]),
        ("E2", [300.0, 210.0, 360.0, 290.0]),
        ("E3", [300.0, 400.0, 360.0, 480.0]),
    ]);
    let s0 = vec![p(190.0, 175.0), p(190.0, 305.0)];
    let sd = vec![p(520.0, 175.0), p(520.0, 305.0)];
    let pivot = Path::new(vec![s0[0], p(290.0, 345.0), p(370.0, 345.0), sd[0]]).unwrap();
    assert!(path_is_free(&sc, &pivot));
    let inp = input(sc, &["s1", "s2"], s0, sd, pivot.clone(), None);
    let ci = inp
        .crossings
        .iter()
        .position(|c| c.obstacles == ["E2", "E3"])
        .expect("crosses (E2, E3)");
    assert!((inp.crossings[ci].width - 110.0).abs() < 1e-9);

    // direct forward transfer: σ_t,2 collides
    let direct = forward_transfer(&pivot, &inp.s0, &inp.sd, 0).unwrap();
    assert!(path_is_free(&inp.scene, &direct[0]));
    assert!(!path_is_free(&inp.scene, &direct[1]));

    let out = generate_path_set(&inp).unwrap();
    assert_eq!(out.method, Method::General);
    assert_eq!(out.direct_transfer_colliding, vec!["s2".to_string()]);
    // chord 130 > width 110: centring (eq. 20), then compression (eq. 22)
    let adj = out.repositioning.iter().find(|a| a.crossing == ci).unwrap();
    assert_eq!(adj.action, RepositionAction::Centered);
    assert!((adj.chord - 130.0).abs() < 1e-6);
    let comp = out.compression.iter().find(|c| c.crossing == ci).unwrap();
    assert!(comp.applied);
    assert!(comp.ratio < 1.0);
    assert_eq!(comp.colliding, vec![1]);
    let s2 = out.paths.iter().find(|r| r.id == "s2").unwrap();
    assert!(s2.direct_collides);
    assert!(s2.compressed_at.contains(&ci));
    assert_ends(&out, &inp);
    assert_all_free(&out, &inp);
    // s2 is squeezed through the same passage: it crosses x = 330 between E2 and E3
    let path2 = out.raw.get("s2").unwrap();
    let cross = path2
        .segments()
        .find_map(|s| {
            let line = dom_proto::Segment::new(p(330.0, 0.0), p(330.0, 480.0));
            s.intersection_params(&line).map(|(t, _)| s.a.lerp(s.b, t))
        })
        .unwrap();
    assert!(cross.y > 290.0 && cross.y < 400.0, "{cross:?}");
    assert!(out.strong_homotopic_like, "{:?}", out.homotopy);
}

/// The narrow-passage scenario's pivot path as the planner gives it: through (E2, E3), then up
/// across the line of the (E2, right wall) passage to the goal above E2's bottom.
fn narrow_passage_turning_up(params: PlannerParams) -> (TransferInput, TransferOutput) {
    let sc = scene(&[
        ("E1", [300.0, 0.0, 360.0, 130.0]),
        ("E2", [300.0, 210.0, 360.0, 290.0]),
        ("E3", [300.0, 400.0, 360.0, 480.0]),
    ]);
    let s0 = vec![p(190.0, 175.0), p(190.0, 305.0)];
    let sd = vec![p(555.0, 175.0), p(555.0, 305.0)];
    let pivot = Path::new(vec![
        s0[0],
        p(290.0, 310.0),
        p(370.0, 310.0),
        p(436.0, 210.0),
        sd[0],
    ])
    .unwrap();
    assert!(path_is_free(&sc, &pivot));
    let mut inp = input(sc, &["s1", "s2"], s0, sd, pivot, None);
    inp.params = params;
    let out = generate_path_set(&inp).unwrap();
    (inp, out)
}

#[test]
fn a_path_that_never_meets_a_passage_line_takes_no_part_in_it() {
    let (inp, out) = narrow_passage_turning_up(PlannerParams {
        reposition_clearance_px: Some(20.0),
        ..PlannerParams::default()
    });
    assert_eq!(out.method, Method::General);
    // σ_p crosses the (E2, right wall) line at y = 210 on its way up; s2's transferred path
    // (130 px lower) never reaches that line, so nothing is compressed or moved there
    let up = inp
        .crossings
        .iter()
        .position(|c| c.obstacles == ["E2", "wall_right"])
        .expect("σ_p crosses the (E2, right wall) line");
    let comp = out.compression.iter().find(|c| c.crossing == up).unwrap();
    assert!(!comp.applied, "{comp:?}");
    assert!(comp.colliding.is_empty(), "{comp:?}");
    let adj = out.repositioning.iter().find(|a| a.crossing == up).unwrap();
    assert_eq!(adj.action, RepositionAction::Discarded, "{adj:?}");
    // and s2's path goes forward all the way: it never folds back across the scene (it did,
    // by 300 px, when its tangent-line point 500 px outside the image was compressed)
    let s2 = out.raw.get("s2").unwrap();
    let back = s2
        .points()
        .windows(2)
        .map(|w| w[0].x - w[1].x)
        .fold(0.0f64, f64::max);
    assert!(back < 1.0, "s2 steps back {back} px: {:?}", s2.points());
    // s2 keeps δ̲ from E3 at the passage line (x = 360) and the compression is held on to the
    // passage's exit (x ≈ 362–368, where σ_p turns up), not released at once after the line
    let at_line = y_at(s2, 360.0);
    assert!(
        at_line <= 400.0 - 20.0 + 1e-6,
        "s2 at the line: y = {at_line}"
    );
    let after = y_at(s2, 364.0);
    let pivot_after = y_at(out.raw.get("s1").unwrap(), 364.0);
    let at_line_pivot = y_at(out.raw.get("s1").unwrap(), 360.0);
    assert!(
        ((after - pivot_after) - (at_line - at_line_pivot)).abs() < 0.5,
        "the offset changes within the passage: {} → {}",
        at_line - at_line_pivot,
        after - pivot_after
    );
    assert!(out.exit_runs.is_empty());
    assert_ends(&out, &inp);
    assert_all_free(&out, &inp);
}

/// y of the first point of `path` at abscissa `x` (the path crosses x once).
fn y_at(path: &Path, x: f64) -> f64 {
    let line = dom_proto::Segment::new(p(x, -1000.0), p(x, 1000.0));
    path.segments()
        .find_map(|s| {
            s.intersection_params(&line)
                .map(|(t, _)| s.a.lerp(s.b, t).y)
        })
        .unwrap_or_else(|| panic!("the path does not cross x = {x}"))
}

#[test]
fn an_exit_run_draws_the_set_straight_through_before_it_turns() {
    let (inp, out) = narrow_passage_turning_up(PlannerParams {
        reposition_clearance_px: Some(20.0),
        passage_exit_run_px: Some(160.0),
        ..PlannerParams::default()
    });
    let through = inp
        .crossings
        .iter()
        .position(|c| c.obstacles == ["E2", "E3"])
        .unwrap();
    assert_eq!(out.exit_runs.len(), 1, "{:?}", out.exit_runs);
    assert_eq!(out.exit_runs[0].crossing, through);
    assert!((out.exit_runs[0].length_px - 160.0).abs() < 1e-6);
    // both points go straight on at their compressed heights from the line to the run's end
    let s1 = out.raw.get("s1").unwrap();
    let s2 = out.raw.get("s2").unwrap();
    let (y1, y2) = (y_at(s1, 360.0), y_at(s2, 360.0));
    assert!((y1 - 310.0).abs() < 1e-6, "eq. 20 puts s1 δ̲ below E2: {y1}");
    for x in [400.0, 460.0, 515.0] {
        assert!((y_at(s1, x) - y1).abs() < 1e-6, "s1 at x = {x}");
        assert!((y_at(s2, x) - y2).abs() < 1e-6, "s2 at x = {x}");
    }
    assert!(y2 - y1 < 130.0, "s2 stays compressed over the run");
    assert_ends(&out, &inp);
    assert_all_free(&out, &inp);
}

#[test]
fn foam_block_is_gone_round_on_the_pivot_side() {
    let sc = scene(&[("foam", [230.0, 170.0, 300.0, 230.0])]);
    let s0 = vec![p(180.0, 132.0), p(80.0, 132.0), p(280.0, 132.0)];
    let sd = vec![p(420.0, 300.0), p(320.0, 300.0), p(471.5, 214.3)];
    let pivot = Path::new(vec![s0[0], p(320.0, 150.0), sd[0]]).unwrap();
    assert!(path_is_free(&sc, &pivot));
    let mut inp = input(sc, &["s1", "s2", "s3"], s0, sd, pivot, None);
    // a single obstacle: no passage encoding (§VI-E)
    inp.passages.clear();
    inp.crossings.clear();
    let out = generate_path_set(&inp).unwrap();
    assert_eq!(out.method, Method::General);
    assert!(out.direct_transfer_colliding.contains(&"s2".to_string()));
    let s2 = out.paths.iter().find(|r| r.id == "s2").unwrap();
    assert_eq!(s2.resolve.detours, vec!["foam".to_string()]);
    assert_ends(&out, &inp);
    assert_all_free(&out, &inp);
    assert!(out.strong_homotopic_like, "{:?}", out.homotopy);
    // round the right-hand (pivot) side: some point of s2 passes right of the block
    let path2 = out.raw.get("s2").unwrap();
    assert!(path2.points().iter().any(|q| q.x > 300.0 && q.y < 230.0));
}

#[test]
fn bad_input_is_a_typed_error() {
    let sc = scene(&[]);
    let s0 = vec![p(100.0, 100.0), p(100.0, 140.0)];
    let sd = vec![p(400.0, 100.0), p(400.0, 140.0)];
    let pivot = Path::straight(s0[0], sd[0]).unwrap();
    let good = input(sc, &["s1", "s2"], s0, sd, pivot, None);
    assert!(generate_path_set(&good).is_ok());

    let mut bad = good.clone();
    bad.pivot = "s9".into();
    assert_eq!(
        generate_path_set(&bad),
        Err(TransferError::UnknownPivot("s9".into()))
    );
    let mut bad = good.clone();
    bad.sd.pop();
    assert!(matches!(
        generate_path_set(&bad),
        Err(TransferError::LengthMismatch { .. })
    ));
    let mut bad = good.clone();
    bad.ids[1] = "s1".into();
    assert!(matches!(
        generate_path_set(&bad),
        Err(TransferError::DuplicateId(_))
    ));
    let mut bad = good.clone();
    bad.s0[1] = p(f64::NAN, 0.0);
    assert!(matches!(
        generate_path_set(&bad),
        Err(TransferError::NotFinite { .. })
    ));
    let mut bad = good.clone();
    bad.pivot_path = Path::straight(p(200.0, 200.0), p(400.0, 100.0)).unwrap();
    assert!(matches!(
        generate_path_set(&bad),
        Err(TransferError::PivotPathEndpoint { which: "start", .. })
    ));
    let mut bad = good.clone();
    bad.params.densify_px = 0.0;
    assert!(matches!(
        generate_path_set(&bad),
        Err(TransferError::InvalidParam { .. })
    ));
    let mut bad = good.clone();
    bad.crossings.push(dom_proto::PassageCrossing {
        passage: 99,
        obstacles: ["a".into(), "b".into()],
        tau: 0.5,
        point: p(0.0, 0.0),
        width: 1.0,
    });
    assert!(matches!(
        generate_path_set(&bad),
        Err(TransferError::BadPassageIndex { .. })
    ));
    let mut bad = good;
    bad.ids.clear();
    bad.s0.clear();
    bad.sd.clear();
    assert_eq!(
        generate_path_set(&bad),
        Err(TransferError::NoFeedbackPoints)
    );
}

#[test]
fn pivot_path_within_goal_radius_is_completed() {
    let sc = scene(&[]);
    let s0 = vec![p(100.0, 100.0)];
    let sd = vec![p(400.0, 100.0)];
    let pivot = Path::straight(s0[0], p(397.0, 101.0)).unwrap();
    let inp = input(sc, &["s1"], s0, sd, pivot, None);
    let out = generate_path_set(&inp).unwrap();
    assert_eq!(out.raw.get("s1").unwrap().end(), p(400.0, 100.0));
    assert!(out.strong_homotopic_like);
    assert!(out.homotopy.is_empty());
}

#[test]
fn fig14_k8_set_is_feasible_with_pivot_s7() {
    // sim/scenarios/fig14-k8.toml
    let mut obs: Vec<Obstacle> = [
        ("E1", [200.0, 0.0, 240.0, 110.0]),
        ("E2", [200.0, 230.0, 240.0, 250.0]),
        ("E3", [200.0, 380.0, 240.0, 480.0]),
        ("E5", [450.0, 0.0, 490.0, 90.0]),
        ("E6", [450.0, 220.0, 490.0, 480.0]),
    ]
    .iter()
    .map(|(n, r)| Obstacle {
        name: (*n).to_string(),
        polygon: rect(r[0], r[1], r[2], r[3]),
    })
    .collect();
    obs.insert(
        3,
        Obstacle {
            name: "E4".into(),
            polygon: dom_proto::Polygon::new(vec![
                p(330.0, 140.0),
                p(380.0, 120.0),
                p(400.0, 170.0),
                p(350.0, 190.0),
            ])
            .unwrap(),
        },
    );
    let sc = Scene::new(640.0, 480.0, obs);
    let at = [
        (90.0, 20.0),
        (90.0, 50.0),
        (90.0, 80.0),
        (60.0, 20.0),
        (60.0, 80.0),
        (30.0, 20.0),
        (30.0, 50.0),
        (30.0, 80.0),
    ];
    let tg = [
        (570.0, 180.0),
        (570.0, 210.0),
        (570.0, 240.0),
        (540.0, 180.0),
        (540.0, 240.0),
        (510.0, 180.0),
        (510.0, 210.0),
        (510.0, 240.0),
    ];
    let s0: Vec<Point> = at.iter().map(|&(x, y)| p(40.0 + x, 200.0 + y)).collect();
    let sd: Vec<Point> = tg.iter().map(|&(x, y)| p(x, y)).collect();
    // pivot s7 first
    let order = [6usize, 0, 1, 2, 3, 4, 5, 7];
    let ids: Vec<String> = order.iter().map(|i| format!("s{}", i + 1)).collect();
    let s0: Vec<Point> = order.iter().map(|&i| s0[i]).collect();
    let sd: Vec<Point> = order.iter().map(|&i| sd[i]).collect();
    let pivot = Path::new(vec![
        s0[0],
        p(220.0, 300.0),
        p(420.0, 250.0),
        p(470.0, 160.0),
        sd[0],
    ])
    .unwrap();
    assert!(path_is_free(&sc, &pivot));
    let id_refs: Vec<&str> = ids.iter().map(String::as_str).collect();
    let inp = input(sc, &id_refs, s0, sd, pivot, None);
    let out = generate_path_set(&inp).unwrap();
    assert_eq!(out.method, Method::General);
    assert!(!out.direct_transfer_colliding.is_empty());
    assert_ends(&out, &inp);
    assert_all_free(&out, &inp);
    assert_eq!(out.homotopy.len(), 28);
    assert!(
        out.strong_homotopic_like,
        "{:?}",
        out.homotopy.iter().filter(|h| !h.ok).collect::<Vec<_>>()
    );
}
