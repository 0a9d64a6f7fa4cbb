//! Constraint regulation (§V-A): the risky segments W of the pivot path (eq. 25), the a₁ rule
//! (eq. 26) and the local path width μ (eq. 24).

use dom_proto::msg::TaskPlan;
use dom_proto::{Path, Point, Scene};

/// Margin added on both sides of a narrow passage's neighbourhood, px of arc length: W around
/// a crossing at τ_c is τ_c ± (passage width + this) / Len(σ_p). The object reaches the passage
/// a little before its pivot does and leaves it a little after.
pub const RISKY_MARGIN_PX: f64 = 20.0;

/// One risky segment of σ_p: a narrow-passage neighbourhood P^N (eq. 25).
#[derive(Clone, Debug, PartialEq)]
pub struct RiskySegment {
    /// Start of the τ-interval.
    pub tau_lo: f64,
    /// End of the τ-interval.
    pub tau_hi: f64,
    /// Index of the crossing in `TaskPlan::crossings`.
    pub crossing: usize,
    /// The passage width, px.
    pub width_px: f64,
    /// The chord ‖Σ_t ∩ P_σp(1, i)‖ of eq. (19), px.
    pub chord_px: f64,
}

impl RiskySegment {
    /// Whether τ lies in the segment.
    pub fn contains(&self, tau: f64) -> bool {
        (self.tau_lo..=self.tau_hi).contains(&tau)
    }
}

/// W: for every crossing of σ_p whose passage is not wider than its chord (a narrow passage,
/// ‖P_σp(1, i)‖ ≤ ‖Σ_t ∩ P_σp(1, i)‖), the τ-interval from τ_c − (width + [`RISKY_MARGIN_PX`]) /
/// Len(σ_p) to τ_c + max(width + [`RISKY_MARGIN_PX`], `exit_run_px`) / Len(σ_p), clamped to
/// [0, 1]. `exit_run_px` is the straight run the path set makes from a narrow passage's
/// crossing on (`planner.passage_exit_run_px`, sized to the object's part trailing the
/// pivot): that part is in the passage until the run ends, so c₁ stays relaxed until then.
/// Empty when the plan has no pivot path of positive length.
pub fn risky_segments(plan: &TaskPlan, exit_run_px: f64) -> Vec<RiskySegment> {
    let len = plan.path_set.pivot_path().map_or(0.0, Path::length);
    if len <= 0.0 {
        return Vec::new();
    }
    plan.crossings
        .iter()
        .zip(&plan.chords_px)
        .enumerate()
        .filter(|(_, (c, &chord))| c.width <= chord)
        .map(|(k, (c, &chord))| {
            let half = (c.width + RISKY_MARGIN_PX) / len;
            let after = half.max(exit_run_px / len);
            RiskySegment {
                tau_lo: (c.tau - half).max(0.0),
                tau_hi: (c.tau + after).min(1.0),
                crossing: k,
                width_px: c.width,
                chord_px: chord,
            }
        })
        .collect()
}

/// The risky segment containing τ, if any.
pub fn risky_at(segments: &[RiskySegment], tau: f64) -> Option<&RiskySegment> {
    segments.iter().find(|w| w.contains(tau))
}

/// a₁ of eq. (26): false (c₁ relaxed) while τ_e,p is inside W, true otherwise.
pub fn a1(segments: &[RiskySegment], tau: f64) -> bool {
    risky_at(segments, tau).is_none()
}

/// Distance from `origin` along the unit direction `dir` to the first obstacle boundary, px
/// (0 when `origin` is inside an obstacle; the image walls bound every ray).
pub fn ray_distance(scene: &Scene, origin: Point, dir: Point) -> f64 {
    let mut best = f64::INFINITY;
    for o in scene.obstacles() {
        if o.polygon.contains(origin) {
            return 0.0;
        }
        for e in o.polygon.edges() {
            let s = e.b - e.a;
            let den = dir.cross(s);
            if den.abs() < 1e-12 {
                continue;
            }
            let q = e.a - origin;
            let t = q.cross(s) / den;
            let u = q.cross(dir) / den;
            if t >= 0.0 && (0.0..=1.0).contains(&u) && t < best {
                best = t;
            }
        }
    }
    best
}

/// μ(τ) of eq. (24): the length of the normal segment of σ at σ(τ) inside X_free, px (ray
/// cast to both sides against the scene). 0 when σ(τ) is inside an obstacle or σ has no
/// tangent (a single point); capped at the image diagonal.
pub fn local_path_width(scene: &Scene, path: &Path, tau: f64) -> f64 {
    let Some(t) = path.tangent_at(tau) else {
        return 0.0;
    };
    let p = path.point_at(tau);
    let n = t.perp();
    let w = ray_distance(scene, p, n) + ray_distance(scene, p, -n);
    w.min(scene.width.hypot(scene.height))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::{Obstacle, PassageCrossing, PathSet, PointPath, Polygon};

    #[test]
    fn width_between_two_blocks() {
        let scene = Scene::new(
            200.0,
            200.0,
            vec![
                Obstacle {
                    name: "top".into(),
                    polygon: Polygon::rect(Point::new(90.0, 0.0), Point::new(20.0, 90.0)),
                },
                Obstacle {
                    name: "bottom".into(),
                    polygon: Polygon::rect(Point::new(90.0, 120.0), Point::new(20.0, 80.0)),
                },
            ],
        );
        let path = Path::straight(Point::new(0.0, 100.0), Point::new(200.0, 100.0)).unwrap();
        assert!((local_path_width(&scene, &path, 0.5) - 30.0).abs() < 1e-9);
        assert!((local_path_width(&scene, &path, 0.1) - 200.0).abs() < 1e-9);
        let through = Path::straight(Point::new(100.0, 10.0), Point::new(100.0, 50.0)).unwrap();
        assert_eq!(local_path_width(&scene, &through, 0.5), 0.0);
    }

    #[test]
    fn only_narrow_crossings_are_risky() {
        let path = Path::straight(Point::new(0.0, 0.0), Point::new(400.0, 0.0)).unwrap();
        let crossing = |tau: f64, width: f64| PassageCrossing {
            passage: 0,
            obstacles: ["a".into(), "b".into()],
            tau,
            point: path.point_at(tau),
            width,
        };
        let plan = TaskPlan {
            ids: vec!["p".into()],
            s0: vec![path.start()],
            sd: vec![path.end()],
            path_set: PathSet {
                pivot: "p".into(),
                paths: vec![PointPath {
                    point: "p".into(),
                    path: path.clone(),
                }],
            },
            passages: vec![],
            crossings: vec![crossing(0.25, 20.0), crossing(0.75, 100.0)],
            chords_px: vec![40.0, 40.0],
            method: "forward".into(),
            feasible: true,
            strong_homotopic_like: true,
        };
        let w = risky_segments(&plan, 0.0);
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].crossing, 0);
        assert!((w[0].tau_lo - (0.25 - 40.0 / 400.0)).abs() < 1e-12);
        assert!((w[0].tau_hi - (0.25 + 40.0 / 400.0)).abs() < 1e-12);
        assert!(!a1(&w, 0.25));
        assert!(!a1(&w, 0.16));
        assert!(a1(&w, 0.1));
        assert!(a1(&w, 0.75));
        // an exit run keeps c1 relaxed for that much longer after the passage only
        let w = risky_segments(&plan, 80.0);
        assert!((w[0].tau_lo - (0.25 - 40.0 / 400.0)).abs() < 1e-12);
        assert!((w[0].tau_hi - (0.25 + 80.0 / 400.0)).abs() < 1e-12);
        assert!(!a1(&w, 0.44));
        assert!(a1(&w, 0.46));
        // a run shorter than the passage neighbourhood changes nothing
        assert_eq!(risky_segments(&plan, 10.0), risky_segments(&plan, 0.0));
    }
}
