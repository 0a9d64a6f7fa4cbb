use super::*;
use crate::Rng;

fn ids(n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("s{i}")).collect()
}

fn random_config(rng: &mut Rng, n: usize) -> Vec<Point> {
    (0..n)
        .map(|_| Point::new(rng.range(0.0, 400.0), rng.range(0.0, 300.0)))
        .collect()
}

/// Central finite differences of `f` with respect to every coordinate of `s`.
fn fd_jacobian(
    s: &[Point],
    m: usize,
    f: impl Fn(&[Point]) -> DVector<f64>,
    angle_rows: &[bool],
) -> DMatrix<f64> {
    let h = 1e-5;
    let mut j = DMatrix::zeros(m, 2 * s.len());
    for c in 0..2 * s.len() {
        let mut sp = s.to_vec();
        let mut sm = s.to_vec();
        if c % 2 == 0 {
            sp[c / 2].x += h;
            sm[c / 2].x -= h;
        } else {
            sp[c / 2].y += h;
            sm[c / 2].y -= h;
        }
        let d = f(&sp) - f(&sm);
        for r in 0..m {
            let dr = if angle_rows[r] {
                wrap_angle(d[r])
            } else {
                d[r]
            };
            j[(r, c)] = dr / (2.0 * h);
        }
    }
    j
}

fn assert_close(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64, what: &str) {
    assert_eq!(a.shape(), b.shape());
    for r in 0..a.nrows() {
        for c in 0..a.ncols() {
            let scale = 1.0 + a[(r, c)].abs().max(b[(r, c)].abs());
            assert!(
                (a[(r, c)] - b[(r, c)]).abs() <= tol * scale,
                "{what}: entry ({r},{c}) analytic {} vs finite-difference {}",
                a[(r, c)],
                b[(r, c)]
            );
        }
    }
}

fn p(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

fn all_feature_specs() -> Vec<(&'static str, FeatureSpec)> {
    vec![
        (
            "point",
            FeatureSpec::Point {
                point: "s2".into(),
                target: p(10.0, 20.0),
            },
        ),
        (
            "angle",
            FeatureSpec::Angle {
                vertex: "s1".into(),
                a: "s2".into(),
                b: "s3".into(),
                target_deg: 100.0,
            },
        ),
        (
            "distance",
            FeatureSpec::Distance {
                a: "s3".into(),
                b: "s4".into(),
                target: 50.0,
            },
        ),
        (
            "centroid",
            FeatureSpec::Centroid {
                points: vec!["s1".into(), "s2".into(), "s4".into()],
                target: p(100.0, 100.0),
            },
        ),
    ]
}

#[test]
fn every_feature_term_jacobian_matches_finite_differences() {
    let ids = ids(4);
    let mut rng = Rng::new(7);
    for (name, spec) in all_feature_specs() {
        let map = FeatureMap::new(&ids, std::slice::from_ref(&spec)).unwrap();
        let angle_rows: Vec<bool> = map
            .component_kinds()
            .iter()
            .map(|k| *k == ComponentKind::Angle)
            .collect();
        for _ in 0..50 {
            let s = random_config(&mut rng, 4);
            let ja = map.jacobian(&s).unwrap();
            let jf = fd_jacobian(&s, map.dim(), |x| map.eval(x).unwrap(), &angle_rows);
            assert_close(&ja, &jf, 1e-5, name);
        }
    }
    // And all terms together in one map (rows stacked in order).
    let specs: Vec<FeatureSpec> = all_feature_specs().into_iter().map(|(_, s)| s).collect();
    let map = FeatureMap::new(&ids, &specs).unwrap();
    assert_eq!(map.dim(), 6);
    let angle_rows: Vec<bool> = map
        .component_kinds()
        .iter()
        .map(|k| *k == ComponentKind::Angle)
        .collect();
    let s = random_config(&mut rng, 4);
    let jf = fd_jacobian(&s, map.dim(), |x| map.eval(x).unwrap(), &angle_rows);
    assert_close(&map.jacobian(&s).unwrap(), &jf, 1e-5, "stacked");
}

#[test]
fn shape_term_jacobians_match_finite_differences() {
    let ids = ids(3);
    let mut rng = Rng::new(11);
    let s0 = random_config(&mut rng, 3);
    let specs = vec![
        ShapeConstraint::LengthRatio {
            a: "s1".into(),
            b: "s2".into(),
            max_change: 0.02,
        },
        ShapeConstraint::AngleRange {
            vertex: "s2".into(),
            a: "s1".into(),
            b: "s3".into(),
            min_deg: 30.0,
            max_deg: 150.0,
        },
    ];
    let map = ShapeMap::new(&ids, &specs, &s0).unwrap();
    assert_eq!(map.dim(), 2);
    let angle_rows = [false, true];
    for _ in 0..50 {
        let s = random_config(&mut rng, 3);
        let jf = fd_jacobian(&s, 2, |x| map.eval(x).unwrap(), &angle_rows);
        assert_close(&map.jacobian(&s).unwrap(), &jf, 1e-5, "shape");
    }
    // At rest the length ratio is exactly 1 and inside its 2 % bounds.
    let h0 = map.eval(&s0).unwrap();
    assert!((h0[0] - 1.0).abs() < 1e-12);
    assert_eq!(map.lower()[0], 0.98);
    assert_eq!(map.upper()[0], 1.02);
    assert!((map.upper()[1] - 150f64.to_radians()).abs() < 1e-12);
}

#[test]
fn angle_value_matches_the_paper_acos_form() {
    let mut rng = Rng::new(3);
    let map = FeatureMap::new(
        &ids(3),
        &[FeatureSpec::Angle {
            vertex: "s1".into(),
            a: "s2".into(),
            b: "s3".into(),
            target_deg: 90.0,
        }],
    )
    .unwrap();
    for _ in 0..100 {
        let s = random_config(&mut rng, 3);
        let (v12, v13) = (s[1] - s[0], s[2] - s[0]);
        let acos = (v12.dot(v13) / (v12.norm() * v13.norm())).acos();
        assert!((map.eval(&s).unwrap()[0] - acos).abs() < 1e-9);
    }
    // A right angle, and its error against the 90° target.
    let s = [p(0.0, 0.0), p(10.0, 0.0), p(0.0, 5.0)];
    assert!((map.eval(&s).unwrap()[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!(map.error(&s).unwrap()[0].abs() < 1e-12);
}

#[test]
fn straight_angle_has_a_usable_one_sided_gradient() {
    let map = FeatureMap::new(
        &ids(3),
        &[FeatureSpec::Angle {
            vertex: "s1".into(),
            a: "s2".into(),
            b: "s3".into(),
            target_deg: 100.0,
        }],
    )
    .unwrap();
    let s = [p(100.0, 100.0), p(150.0, 100.0), p(50.0, 100.0)];
    let y = map.eval(&s).unwrap();
    assert!((y[0] - PI).abs() < 1e-12);
    let j = map.jacobian(&s).unwrap();
    assert!(
        j.norm() > 1e-3,
        "gradient must not vanish at a straight angle"
    );
    // Moving s2 along the one-sided gradient's negative bends the angle below π.
    let mut s2 = s;
    s2[1] -= Point::new(j[(0, 2)], j[(0, 3)]) * 10.0;
    assert!(map.eval(&s2).unwrap()[0] < PI - 1e-3);
}

#[test]
fn wrap_angle_maps_into_half_open_interval() {
    assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
    assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
    assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
    assert!((wrap_angle(2.0 * PI + 0.25) - 0.25).abs() < 1e-12);
}

#[test]
fn target_and_point_targets() {
    let specs: Vec<FeatureSpec> = all_feature_specs().into_iter().map(|(_, s)| s).collect();
    let map = FeatureMap::new(&ids(4), &specs).unwrap();
    let y = map.target();
    assert_eq!(y.len(), 6);
    assert_eq!((y[0], y[1]), (10.0, 20.0));
    assert!((y[2] - 100f64.to_radians()).abs() < 1e-12);
    assert_eq!(y[3], 50.0);
    assert_eq!((y[4], y[5]), (100.0, 100.0));
    assert_eq!(
        map.point_targets(),
        vec![None, Some(p(10.0, 20.0)), None, None]
    );
}

#[test]
fn bad_input_gives_typed_errors() {
    let unknown = FeatureMap::new(
        &ids(2),
        &[FeatureSpec::Point {
            point: "nope".into(),
            target: p(0.0, 0.0),
        }],
    );
    assert!(matches!(unknown, Err(FeatureError::UnknownId { ref id, .. }) if id == "nope"));
    let nan = FeatureMap::new(
        &ids(2),
        &[FeatureSpec::Point {
            point: "s1".into(),
            target: p(f64::NAN, 0.0),
        }],
    );
    assert!(matches!(nan, Err(FeatureError::NonFinite { .. })));
    let bad_angle = FeatureMap::new(
        &ids(3),
        &[FeatureSpec::Angle {
            vertex: "s1".into(),
            a: "s1".into(),
            b: "s3".into(),
            target_deg: 90.0,
        }],
    );
    assert!(matches!(bad_angle, Err(FeatureError::InvalidTerm { .. })));
    let dup = FeatureMap::new(&["a", "a"], &[]);
    assert!(matches!(dup, Err(FeatureError::DuplicateId { .. })));

    let map = FeatureMap::new(
        &ids(3),
        &[FeatureSpec::Angle {
            vertex: "s1".into(),
            a: "s2".into(),
            b: "s3".into(),
            target_deg: 90.0,
        }],
    )
    .unwrap();
    assert!(matches!(
        map.eval(&[p(0.0, 0.0), p(f64::NAN, 1.0), p(1.0, 1.0)]),
        Err(FeatureError::NonFinite { .. })
    ));
    assert!(matches!(
        map.eval(&[p(0.0, 0.0)]),
        Err(FeatureError::WrongLength {
            expected: 3,
            got: 1
        })
    ));
    assert!(matches!(
        map.jacobian(&[p(0.0, 0.0), p(0.0, 0.0), p(1.0, 1.0)]),
        Err(FeatureError::Degenerate { .. })
    ));

    let s0 = [p(0.0, 0.0), p(0.0, 0.0), p(1.0, 0.0)];
    let zero_rest = ShapeMap::new(
        &ids(3),
        &[ShapeConstraint::LengthRatio {
            a: "s1".into(),
            b: "s2".into(),
            max_change: 0.02,
        }],
        &s0,
    );
    assert!(matches!(zero_rest, Err(FeatureError::InvalidTerm { .. })));
    let unknown_shape = ShapeMap::new(
        &ids(3),
        &[ShapeConstraint::LengthRatio {
            a: "s1".into(),
            b: "s9".into(),
            max_change: 0.02,
        }],
        &s0,
    );
    assert!(matches!(unknown_shape, Err(FeatureError::UnknownId { .. })));
}

#[test]
fn shape_violation_is_zero_inside_and_positive_outside() {
    let s0 = [p(0.0, 0.0), p(100.0, 0.0)];
    let map = ShapeMap::new(
        &ids(2),
        &[ShapeConstraint::LengthRatio {
            a: "s1".into(),
            b: "s2".into(),
            max_change: 0.02,
        }],
        &s0,
    )
    .unwrap();
    assert_eq!(
        map.violation(&[p(0.0, 0.0), p(101.0, 0.0)]).unwrap()[0],
        0.0
    );
    let v = map.violation(&[p(0.0, 0.0), p(110.0, 0.0)]).unwrap()[0];
    assert!((v - 0.08).abs() < 1e-12);
}
