//! Random polygon scenes for benchmarks and `dom gen`: squares, 2:1 rectangles and
//! equilateral triangles of a given side, randomly rotated, placed without overlaps, keeping
//! the start and goal corners free.

use dom_proto::scenario::ObstacleSpec;
use dom_proto::scenario::{PlannerParams, Workspace};
use dom_proto::{Point, Polygon, Rng, Scenario, ScenarioError, Scene};

/// Stream of the scene generator's generator derived from the seed.
pub const SCENE_RNG_STREAM: u64 = 0x5343_454e; // "SCEN"

/// What random scene to make.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneGenConfig {
    /// Image width, px.
    pub width: f64,
    /// Image height, px.
    pub height: f64,
    /// Number of obstacles.
    pub count: usize,
    /// Side of the shapes, px: squares are side × side, rectangles 2·side × side, triangles
    /// equilateral with this side.
    pub side_px: f64,
    /// Smallest gap kept between two obstacles and between an obstacle and the image border,
    /// px (so every pair of neighbours leaves a passage of at least this width).
    pub min_gap_px: f64,
    /// The start point of the generated problem.
    pub start: Point,
    /// The goal point of the generated problem.
    pub goal: Point,
    /// No obstacle comes closer than this to the start or the goal, px.
    pub keep_free_radius_px: f64,
    /// Placement attempts before giving up ([`SceneGenError::Crowded`]).
    pub max_attempts: usize,
}

impl Default for SceneGenConfig {
    /// The benchmark scene of the issue: 500 × 300 px, 60 obstacles of side 30 px, start
    /// (1, 1), goal (499, 299).
    fn default() -> Self {
        SceneGenConfig {
            width: 500.0,
            height: 300.0,
            count: 60,
            side_px: 30.0,
            min_gap_px: 2.0,
            start: Point::new(1.0, 1.0),
            goal: Point::new(499.0, 299.0),
            keep_free_radius_px: 15.0,
            max_attempts: 200_000,
        }
    }
}

/// Why a scene could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum SceneGenError {
    /// A size or count is not positive and finite.
    #[error("scene generator setting `{name}` is {value}, expected {expected}")]
    BadConfig {
        /// The setting's field name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// The obstacles did not fit within the attempt budget.
    #[error("placed only {placed} of {requested} obstacles in {attempts} attempts")]
    Crowded {
        /// Obstacles placed.
        placed: usize,
        /// Obstacles asked for.
        requested: usize,
        /// Placement attempts made.
        attempts: usize,
    },
    /// The generated scenario did not validate (a bug of the generator if it ever happens).
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
}

fn shape(kind: u64, side: f64) -> Vec<Point> {
    let h = side / 2.0;
    match kind {
        0 => vec![
            Point::new(-h, -h),
            Point::new(h, -h),
            Point::new(h, h),
            Point::new(-h, h),
        ],
        1 => vec![
            Point::new(-side, -h),
            Point::new(side, -h),
            Point::new(side, h),
            Point::new(-side, h),
        ],
        _ => {
            // equilateral, centroid at the origin
            let r = side / 3f64.sqrt();
            (0..3)
                .map(|k| Point::new(r, 0.0).rotated(k as f64 * std::f64::consts::TAU / 3.0))
                .collect()
        }
    }
}

fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), SceneGenError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(SceneGenError::BadConfig {
            name,
            value,
            expected,
        })
    }
}

/// A random obstacle set for `seed` (named `O1`, `O2`, …). Equal seeds and configs give equal
/// scenes. Fails on a bad config or when the obstacles do not fit.
pub fn random_obstacles(
    seed: u64,
    cfg: &SceneGenConfig,
) -> Result<Vec<ObstacleSpec>, SceneGenError> {
    check("width", cfg.width, cfg.width > 0.0, "a positive size, px")?;
    check(
        "height",
        cfg.height,
        cfg.height > 0.0,
        "a positive size, px",
    )?;
    check(
        "side_px",
        cfg.side_px,
        cfg.side_px > 0.0,
        "a positive side, px",
    )?;
    check(
        "min_gap_px",
        cfg.min_gap_px,
        cfg.min_gap_px >= 0.0,
        "a gap ≥ 0, px",
    )?;
    check(
        "keep_free_radius_px",
        cfg.keep_free_radius_px,
        cfg.keep_free_radius_px >= 0.0,
        "a radius ≥ 0, px",
    )?;
    check("start.x", cfg.start.x, true, "a finite coordinate")?;
    check("start.y", cfg.start.y, true, "a finite coordinate")?;
    check("goal.x", cfg.goal.x, true, "a finite coordinate")?;
    check("goal.y", cfg.goal.y, true, "a finite coordinate")?;
    let mut rng = Rng::derive(seed, SCENE_RNG_STREAM);
    let mut placed: Vec<Polygon> = Vec::with_capacity(cfg.count);
    let mut attempts = 0usize;
    let g = cfg.min_gap_px;
    while placed.len() < cfg.count {
        if attempts >= cfg.max_attempts {
            return Err(SceneGenError::Crowded {
                placed: placed.len(),
                requested: cfg.count,
                attempts,
            });
        }
        attempts += 1;
        let kind = rng.below(3);
        let angle = rng.range(0.0, std::f64::consts::TAU);
        let c = Point::new(rng.range(0.0, cfg.width), rng.range(0.0, cfg.height));
        let verts: Vec<Point> = shape(kind, cfg.side_px)
            .into_iter()
            .map(|v| c + v.rotated(angle))
            .collect();
        if verts
            .iter()
            .any(|v| v.x < g || v.y < g || v.x > cfg.width - g || v.y > cfg.height - g)
        {
            continue;
        }
        let Ok(poly) = Polygon::new(verts) else {
            continue;
        };
        if poly.distance(cfg.start) < cfg.keep_free_radius_px
            || poly.distance(cfg.goal) < cfg.keep_free_radius_px
        {
            continue;
        }
        let bb = poly.aabb().inflated(g);
        let clash = placed
            .iter()
            .any(|q| q.aabb().overlaps(&bb) && q.dist_to_polygon(&poly) < g.max(1e-9));
        if !clash {
            placed.push(poly);
        }
    }
    Ok(placed
        .into_iter()
        .enumerate()
        .map(|(i, polygon)| ObstacleSpec {
            name: format!("O{}", i + 1),
            polygon,
        })
        .collect())
}

/// The [`Scene`] of [`random_obstacles`].
pub fn random_scene(seed: u64, cfg: &SceneGenConfig) -> Result<Scene, SceneGenError> {
    let obstacles = random_obstacles(seed, cfg)?;
    Ok(Scene::new(
        cfg.width,
        cfg.height,
        obstacles
            .into_iter()
            .map(|o| dom_proto::Obstacle {
                name: o.name,
                polygon: o.polygon,
            })
            .collect(),
    ))
}

/// A whole bare-pivot scenario (top-level `start` and `goal`, no object) for the random scene
/// of `seed`, with default parameters and the planner seeded by `seed`; it validates, so
/// `Scenario::to_toml_string` gives a file `dom plan` accepts.
pub fn random_pivot_scenario(seed: u64, cfg: &SceneGenConfig) -> Result<Scenario, SceneGenError> {
    let obstacles = random_obstacles(seed, cfg)?;
    let scenario = Scenario {
        name: format!("random-{seed}"),
        description: format!(
            "{} random obstacles (squares, 2:1 rectangles, triangles of side {} px), seed {seed}",
            cfg.count, cfg.side_px
        ),
        workspace: Workspace {
            width: cfg.width,
            height: cfg.height,
            px_per_m: 1000.0,
        },
        obstacles,
        start: Some(cfg.start),
        goal: Some(cfg.goal),
        object: None,
        task: None,
        constraints: Default::default(),
        planner: PlannerParams {
            seed,
            ..PlannerParams::default()
        },
        control: Default::default(),
        run: Default::default(),
        camera: Default::default(),
        arms: Vec::new(),
    };
    scenario.validate()?;
    Ok(scenario)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenes_are_seeded_and_non_overlapping() {
        let cfg = SceneGenConfig::default();
        let a = random_obstacles(4, &cfg).unwrap();
        let b = random_obstacles(4, &cfg).unwrap();
        let c = random_obstacles(5, &cfg).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.len(), 60);
        for (i, o) in a.iter().enumerate() {
            for p in o.polygon.vertices() {
                assert!(p.x >= 0.0 && p.y >= 0.0 && p.x <= 500.0 && p.y <= 300.0);
            }
            assert!(o.polygon.distance(cfg.start) >= cfg.keep_free_radius_px);
            assert!(o.polygon.distance(cfg.goal) >= cfg.keep_free_radius_px);
            for q in &a[i + 1..] {
                assert!(o.polygon.dist_to_polygon(&q.polygon) >= cfg.min_gap_px);
            }
        }
        // all three shapes appear (by vertex count and area)
        assert!(a.iter().any(|o| o.polygon.vertices().len() == 3));
        assert!(a.iter().any(|o| (o.polygon.area() - 900.0).abs() < 1e-6));
        assert!(a.iter().any(|o| (o.polygon.area() - 1800.0).abs() < 1e-6));
    }

    #[test]
    fn scenario_round_trips_through_toml() {
        let s = random_pivot_scenario(2, &SceneGenConfig::default()).unwrap();
        let text = s.to_toml_string();
        let back = Scenario::from_toml_str(&text).unwrap();
        assert_eq!(back.obstacles.len(), 60);
        assert_eq!(back.start, Some(Point::new(1.0, 1.0)));
        assert_eq!(back.planner.seed, 2);
    }

    #[test]
    fn impossible_configs_fail_cleanly() {
        let crowded = SceneGenConfig {
            count: 500,
            max_attempts: 2000,
            ..SceneGenConfig::default()
        };
        assert!(matches!(
            random_obstacles(1, &crowded),
            Err(SceneGenError::Crowded { .. })
        ));
        let bad = SceneGenConfig {
            side_px: f64::NAN,
            ..SceneGenConfig::default()
        };
        assert!(matches!(
            random_obstacles(1, &bad),
            Err(SceneGenError::BadConfig {
                name: "side_px",
                ..
            })
        ));
    }
}
