use super::*;
use dom_proto::scene::Obstacle;
use dom_proto::Rng;

const SCENARIO: &str = r#"
name = "perception-test"
[workspace]
width = 640
height = 480
[[obstacles]]
name = "E1"
polygon = [[300, 0], [340, 0], [340, 200], [300, 200]]
[[obstacles]]
name = "E2"
polygon = [[300, 280], [340, 280], [340, 480], [300, 480]]
[object]
kind = "sheet"
origin = [100, 200]
size = [100, 80]
[[object.grasps]]
arm = "left"
at = [100, 0]
[[object.feedback]]
id = "a"
at = [0, 0]
[[object.feedback]]
id = "b"
at = [100, 0]
[[object.feedback]]
id = "c"
at = [50, 80]
[task]
features = [
  { kind = "point", point = "a", target = [500, 240] },
  { kind = "angle", vertex = "a", a = "b", b = "c", target_deg = 170 },
  { kind = "distance", a = "a", b = "c", target = 50 },
]
[constraints]
shape = [ { kind = "length_ratio", a = "a", b = "b", max_change = 0.02 } ]
"#;

fn scenario() -> Scenario {
    Scenario::from_toml_str(SCENARIO).expect("test scenario is valid")
}

fn rect_contour(x: f64, y: f64, w: f64, h: f64) -> Vec<Point> {
    Polygon::rect(Point::new(x, y), Point::new(w, h))
        .vertices()
        .to_vec()
}

fn star(rng: &mut Rng, c: Point, r_lo: f64, r_hi: f64, n: usize) -> Polygon {
    let mut angles: Vec<f64> = (0..n)
        .map(|_| rng.range(0.0, std::f64::consts::TAU))
        .collect();
    angles.sort_by(f64::total_cmp);
    let v: Vec<Point> = angles
        .iter()
        .map(|&a| c + Point::new(a.cos(), a.sin()) * rng.range(r_lo, r_hi))
        .collect();
    Polygon::new(v).unwrap_or_else(|_| Polygon::rect(c, Point::new(r_lo, r_lo)))
}

#[test]
fn needs_object_and_task() {
    let s =
        Scenario::from_toml_str("name = \"x\"\n[workspace]\nwidth = 64\nheight = 48\n").unwrap();
    assert!(matches!(
        Perception::new(&s),
        Err(PerceptionError::Scenario(_))
    ));
}

#[test]
fn dropout_keeps_last_value_and_flags_it() {
    let mut p = Perception::new(&scenario()).unwrap();
    let rest = p.rest().to_vec();
    // frame 1: only `a` tracked; b and c were never seen → rest position, flagged
    let a1 = Point::new(105.0, 203.0);
    let st = p.update(1, 10, &[Some(a1), None, None], &[], &[]).unwrap();
    assert_eq!(st.points[0].at, a1);
    assert!(st.points[0].fresh && st.points[0].age_frames == 0);
    for (e, r) in st.points.iter().zip(&rest).skip(1) {
        assert_eq!(e.at, *r);
        assert!(!e.fresh);
        assert_eq!(e.age_frames, 1);
    }
    // frame 2: all tracked
    let s2 = [
        Point::new(110.0, 205.0),
        Point::new(210.0, 200.0),
        Point::new(160.0, 282.0),
    ];
    let st = p
        .update(2, 20, &[Some(s2[0]), Some(s2[1]), Some(s2[2])], &[], &[])
        .unwrap();
    assert!(st.points.iter().all(|e| e.fresh && e.age_frames == 0));
    // frames 3, 4: b dropped → keeps frame 2's value, age counts
    for (k, frame) in [3u64, 4].iter().enumerate() {
        let st = p
            .update(*frame, 30, &[Some(s2[0]), None, Some(s2[2])], &[], &[])
            .unwrap();
        assert_eq!(st.points[1].at, s2[1]);
        assert!(!st.points[1].fresh);
        assert_eq!(st.points[1].age_frames, k as u32 + 1);
        assert!(st.points[0].fresh);
        // y is computed from the held value
        let y = p.feature_map().eval(&s2).unwrap();
        assert_eq!(st.y, y.iter().copied().collect::<Vec<_>>());
    }
}

#[test]
fn features_and_jacobians_match_the_maps() {
    let sc = scenario();
    let mut p = Perception::new(&sc).unwrap();
    let s = [
        Point::new(120.0, 210.0),
        Point::new(215.0, 190.0),
        Point::new(150.0, 290.0),
    ];
    let st = p
        .update(7, 99, &[Some(s[0]), Some(s[1]), Some(s[2])], &[], &[])
        .unwrap();
    let f = p.feature_map();
    assert_eq!(st.frame, 7);
    assert_eq!(st.frame_stamp_ns, 99);
    assert_eq!(st.y.len(), 4); // point (2) + angle (1) + distance (1)
    assert_eq!(
        st.y,
        f.eval(&s).unwrap().iter().copied().collect::<Vec<_>>()
    );
    assert_eq!(
        st.y_error,
        f.error(&s).unwrap().iter().copied().collect::<Vec<_>>()
    );
    assert_eq!((st.jy.rows, st.jy.cols), (4, 6));
    assert_eq!(st.jy.to_dmatrix(), f.jacobian(&s).unwrap());
    // point term: y = s_a, error = s_a − target
    assert_eq!(st.y_error[0], 120.0 - 500.0);
    assert_eq!(st.y_error[1], 210.0 - 240.0);
    // shape: length ratio ‖a − b‖ / ‖a₀ − b₀‖ with S₀ the rest positions (rest length 100)
    let h = s[0].dist(s[1]) / 100.0;
    assert!((st.h[0] - h).abs() < 1e-12);
    assert_eq!((st.h_lo[0], st.h_hi[0]), (0.98, 1.02));
    assert_eq!((st.jh.rows, st.jh.cols), (1, 6));
    assert_eq!(st.jh.to_dmatrix(), p.shape_map().jacobian(&s).unwrap());
    use dom_proto::wire::Message;
    st.validate().expect("the state passes the wire validation");
}

#[test]
fn angle_errors_are_wrapped() {
    let mut p = Perception::new(&scenario()).unwrap();
    let s = [
        Point::new(100.0, 200.0),
        Point::new(200.0, 200.0),
        Point::new(0.0, 201.0),
    ];
    let st = p
        .update(1, 0, &[Some(s[0]), Some(s[1]), Some(s[2])], &[], &[])
        .unwrap();
    assert!(st.y_error[2].abs() <= std::f64::consts::PI);
}

#[test]
fn bad_input_is_a_typed_error_and_changes_nothing() {
    let mut p = Perception::new(&scenario()).unwrap();
    let good = [Some(Point::new(100.0, 200.0)), None, None];
    p.update(5, 0, &good, &[], &[]).unwrap();
    let before = p.clone();
    assert!(matches!(
        p.update(6, 0, &[None, None], &[], &[]),
        Err(PerceptionError::FeedbackLength {
            expected: 3,
            got: 2
        })
    ));
    assert!(matches!(
        p.update(
            6,
            0,
            &[Some(Point::new(f64::NAN, 0.0)), None, None],
            &[],
            &[]
        ),
        Err(PerceptionError::FeedbackNotFinite { index: 0, .. })
    ));
    assert!(matches!(
        p.update(6, 0, &good, &[Point::ZERO, Point::new(1.0, 0.0)], &[]),
        Err(PerceptionError::Contour(_))
    ));
    let nan_contour = [Point::ZERO, Point::new(f64::NAN, 0.0), Point::new(0.0, 5.0)];
    assert!(matches!(
        p.update(6, 0, &good, &nan_contour, &[]),
        Err(PerceptionError::Contour(_))
    ));
    assert!(matches!(
        p.update(
            6,
            0,
            &good,
            &[],
            &[(ArmName::Left, Point::new(f64::INFINITY, 1.0))]
        ),
        Err(PerceptionError::EeNotFinite { arm: "left" })
    ));
    assert!(matches!(
        p.update(
            6,
            0,
            &good,
            &[],
            &[(ArmName::Left, Point::ZERO), (ArmName::Left, Point::ZERO)]
        ),
        Err(PerceptionError::EeDuplicate { .. })
    ));
    assert!(matches!(
        p.update(5, 0, &good, &[], &[]),
        Err(PerceptionError::StaleFrame { frame: 5, last: 5 })
    ));
    // a configuration where the angle term is undefined (vertex on a side point)
    let a = Point::new(100.0, 200.0);
    assert!(matches!(
        p.update(6, 0, &[Some(a), Some(a), None], &[], &[]),
        Err(PerceptionError::Feature(_))
    ));
    assert_eq!(p.last, before.last);
    assert_eq!(p.age, before.age);
    assert_eq!(p.last_frame, before.last_frame);
    assert_eq!(p.frames, before.frames);
    // and the next good frame is processed normally
    assert!(p.update(6, 0, &good, &[], &[]).is_ok());
}

#[test]
fn object_clearance_reports_the_closest_obstacle_and_walls() {
    let mut p = Perception::new(&scenario()).unwrap();
    let s = p.rest().to_vec();
    let fb: Vec<Option<Point>> = s.iter().map(|&x| Some(x)).collect();
    // silhouette 100..200 × 200..280: E1/E2 are 100 px away, the left wall 100 px, the
    // bottom 200 px; move it right so E1 (x = 300) is 60 px away
    let st = p
        .update(1, 0, &fb, &rect_contour(140.0, 200.0, 100.0, 80.0), &[])
        .unwrap();
    // the silhouette goes on to regulation as seen (σ_EE plans with the object it drags)
    assert_eq!(st.contour, rect_contour(140.0, 200.0, 100.0, 80.0));
    let c = st.object_clearance.unwrap();
    assert!((c.distance_px - 60.0).abs() < 1e-12);
    assert!(c.obstacle == "E1" || c.obstacle == "E2");
    assert_eq!(c.on_object.x, 240.0);
    assert_eq!(c.on_obstacle.x, 300.0);
    // near the top border: the wall is the closest obstacle
    let st = p
        .update(2, 0, &fb, &rect_contour(100.0, 5.0, 100.0, 80.0), &[])
        .unwrap();
    let c = st.object_clearance.unwrap();
    assert_eq!(c.obstacle, "wall_top");
    assert!((c.distance_px - 5.0).abs() < 1e-12);
    assert_eq!(c.on_obstacle.y, 0.0);
    // no silhouette → unknown
    let st = p.update(3, 0, &fb, &[], &[]).unwrap();
    assert!(st.object_clearance.is_none());
    assert!(st.contour.is_empty());
}

#[test]
fn overlap_gives_zero_at_a_shared_point() {
    let mut p = Perception::new(&scenario()).unwrap();
    let fb: Vec<Option<Point>> = p.rest().iter().map(|&x| Some(x)).collect();
    // crossing boundaries (no vertex of the silhouette inside E1 is required)
    let st = p
        .update(1, 0, &fb, &rect_contour(280.0, 100.0, 100.0, 20.0), &[])
        .unwrap();
    let c = st.object_clearance.unwrap();
    assert_eq!(c.distance_px, 0.0);
    assert_eq!(c.on_object, c.on_obstacle);
    assert_eq!(c.obstacle, "E1");
    let e1 = &p.scene().obstacles()[0].polygon;
    assert!(e1.distance(c.on_object) < 1e-9);
    // silhouette entirely inside an obstacle (nested, no edge crossing)
    let st = p
        .update(2, 0, &fb, &rect_contour(310.0, 50.0, 10.0, 10.0), &[])
        .unwrap();
    let c = st.object_clearance.unwrap();
    assert_eq!((c.distance_px, c.obstacle.as_str()), (0.0, "E1"));
    // an obstacle entirely inside the silhouette
    let st = p
        .update(3, 0, &fb, &rect_contour(250.0, 20.0, 150.0, 250.0), &[])
        .unwrap();
    let c = st.object_clearance.unwrap();
    assert_eq!(c.distance_px, 0.0);
}

fn brute_force(scene: &Scene, sil: &Polygon) -> (f64, usize) {
    scene
        .obstacles()
        .iter()
        .enumerate()
        .map(|(i, o)| (sil.dist_to_polygon(&o.polygon), i))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap()
}

#[test]
fn contour_distance_matches_brute_force_on_random_polygons() {
    let mut rng = Rng::new(42);
    for trial in 0..300 {
        let n_obs = 1 + (rng.next_u64() % 10) as usize;
        let obstacles: Vec<Obstacle> = (0..n_obs)
            .map(|k| {
                let c = Point::new(rng.range(0.0, 640.0), rng.range(0.0, 480.0));
                let n = 3 + (rng.next_u64() % 8) as usize;
                Obstacle {
                    name: format!("E{k}"),
                    polygon: star(&mut rng, c, 5.0, 60.0, n),
                }
            })
            .collect();
        let scene = Scene::new(640.0, 480.0, obstacles);
        let c = Point::new(rng.range(50.0, 590.0), rng.range(50.0, 430.0));
        let n = 20 + (rng.next_u64() % 100) as usize;
        let sil = star(&mut rng, c, 10.0, 80.0, n);
        let c = closest_obstacle(&scene, &sil);
        let (d, _) = brute_force(&scene, &sil);
        assert!(
            (c.distance_px - d).abs() < 1e-9,
            "trial {trial}: {} vs brute force {d}",
            c.distance_px
        );
        // the reported points are on their polygons and that far apart
        assert!((c.on_object.dist(c.on_obstacle) - c.distance_px).abs() < 1e-9);
        assert!(sil.distance(c.on_object) < 1e-9);
        let obs = &scene.obstacles()[c.obstacle].polygon;
        assert!(obs.distance(c.on_obstacle) < 1e-9);
        assert!((obs.dist_to_polygon(&sil) - d).abs() < 1e-9);
    }
}

/// A U-shaped silhouette opening upwards (image y down): two prongs x ∈ [0, 20] and
/// x ∈ [80, 100] from y = 0 to 100, joined by a base y ∈ [100, 120].
fn u_shape() -> Polygon {
    Polygon::new(vec![
        Point::new(0.0, 0.0),
        Point::new(20.0, 0.0),
        Point::new(20.0, 100.0),
        Point::new(80.0, 100.0),
        Point::new(80.0, 0.0),
        Point::new(100.0, 0.0),
        Point::new(100.0, 120.0),
        Point::new(0.0, 120.0),
    ])
    .unwrap()
}

#[test]
fn inner_distance_prefers_the_same_prong_of_a_u() {
    let u = u_shape();
    // p_o at the inner side of the left prong's tip
    let p_o = Point::new(20.0, 5.0);
    // s0: far down the same prong (Euclidean 80); s1: on the other prong, Euclidean 60
    let targets = [Point::new(10.0, 85.0), Point::new(80.0, 5.0)];
    assert!(p_o.dist(targets[1]) < p_o.dist(targets[0]));
    let (i, d) = nearest_by_inner_distance(&u, p_o, &targets).unwrap();
    assert_eq!(i, 0);
    assert!((d - p_o.dist(targets[0])).abs() < 1e-9);
    // the inner distance to the other prong goes around the reflex corners (20,100), (80,100)
    let (j, d1) = nearest_by_inner_distance(&u, p_o, &targets[1..]).unwrap();
    assert_eq!(j, 0);
    let expect =
        p_o.dist(Point::new(20.0, 100.0)) + 60.0 + Point::new(80.0, 100.0).dist(targets[1]);
    assert!((d1 - expect).abs() < 1e-9, "{d1} vs {expect}");
}

#[test]
fn inner_distance_in_a_state() {
    // The same situation through Perception: a U silhouette, an obstacle touching the inner
    // edge of the left prong's tip region.
    let toml = r#"
name = "u"
[workspace]
width = 640
height = 480
[[obstacles]]
name = "post"
polygon = [[225, 100], [235, 100], [235, 110], [225, 110]]
[object]
kind = "sheet"
origin = [200, 100]
size = [100, 120]
[[object.grasps]]
arm = "left"
at = [50, 110]
[[object.feedback]]
id = "far_same_side"
at = [10, 85]
[[object.feedback]]
id = "near_other_side"
at = [80, 5]
[task]
features = [ { kind = "point", point = "far_same_side", target = [500, 240] } ]
"#;
    let sc = Scenario::from_toml_str(toml).unwrap();
    let mut p = Perception::new(&sc).unwrap();
    let contour: Vec<Point> = u_shape()
        .vertices()
        .iter()
        .map(|&v| v + Point::new(200.0, 100.0))
        .collect();
    let fb: Vec<Option<Point>> = p.rest().iter().map(|&x| Some(x)).collect();
    let st = p.update(1, 0, &fb, &contour, &[]).unwrap();
    let c = st.object_clearance.unwrap();
    assert_eq!(c.obstacle, "post");
    assert!((c.distance_px - 5.0).abs() < 1e-9);
    assert_eq!(c.on_object.x, 220.0);
    assert_eq!(c.nearest_feedback, 0);
}

#[test]
fn segment_inside_handles_the_boundary() {
    let u = u_shape();
    // along an edge
    assert!(segment_inside(
        &u,
        Point::new(0.0, 0.0),
        Point::new(0.0, 120.0)
    ));
    // across the gap of the U
    assert!(!segment_inside(
        &u,
        Point::new(10.0, 50.0),
        Point::new(90.0, 50.0)
    ));
    // through the reflex vertex, grazing it from inside
    assert!(segment_inside(
        &u,
        Point::new(10.0, 90.0),
        Point::new(30.0, 110.0)
    ));
    // through the reflex vertex into the gap
    assert!(!segment_inside(
        &u,
        Point::new(10.0, 110.0),
        Point::new(30.0, 90.0)
    ));
    // between the two reflex vertices along the base edge
    assert!(segment_inside(
        &u,
        Point::new(20.0, 100.0),
        Point::new(80.0, 100.0)
    ));
}

#[test]
fn ee_clearance_names_the_obstacle() {
    let mut p = Perception::new(&scenario()).unwrap();
    let fb: Vec<Option<Point>> = p.rest().iter().map(|&x| Some(x)).collect();
    let st = p
        .update(
            1,
            0,
            &fb,
            &[],
            &[
                (ArmName::Left, Point::new(290.0, 100.0)),
                (ArmName::Right, Point::new(320.0, 470.0)),
            ],
        )
        .unwrap();
    assert_eq!(st.ee.len(), 2);
    let l = &st.ee[0];
    assert_eq!((l.arm, l.obstacle.as_str()), (ArmName::Left, "E1"));
    assert!((l.distance_px - 10.0).abs() < 1e-12);
    assert_eq!(l.on_obstacle, Point::new(300.0, 100.0));
    let r = &st.ee[1];
    assert_eq!((r.distance_px, r.obstacle.as_str()), (0.0, "E2"));
    assert_eq!(r.on_obstacle, r.at);
}
