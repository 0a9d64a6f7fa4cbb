//! Constraint regulation (§V-A): the risky segments W of the pivot path (eq. 25), the a₁ rule
//! (eq. 26) and the local path width μ (eq. 24).

use dom_proto::msg::TaskPlan;
use dom_proto::{Path, Point, Scene};

/// Margin added on both sides of a narrow passage's neighbourhood, px of arc length: W around
/// a crossing at τ_c is τ_c ± (passage width + this) / Len(σ_p). The object reaches the passage
/// a little before its pivot does and leaves it a little after.
pub const RISKY_MARGIN_PX: f64 = 20.0;

/// A point of σ_p is in a passage's gap when its distances to the passage's two obstacles
/// add up to at most the passage width plus this, px (in a parallel-sided gap the sum is the
/// width exactly; outside the gap it is more).
pub const PASSAGE_GAP_SLACK_PX: f64 = 1.0;

/// Step at which σ_p is sampled to find where it enters a passage's gap, px of arc length.
pub const GAP_SAMPLE_PX: f64 = 1.0;

/// One risky segment of σ_p: a narrow-passage neighbourhood P^N (eq. 25).
#[derive(Clone, Debug, PartialEq)]
pub struct RiskySegment {
    /// Start of the τ-interval.
    pub tau_lo: f64,
    /// End of the τ-interval.
    pub tau_hi: f64,
    /// Index of the crossing in `TaskPlan::crossings`; `None` for a passage σ_p enters
    /// without crossing its segment ([`c1_infeasible_segments`]).
    pub crossing: Option<usize>,
    /// Index of the passage in `TaskPlan::passages` (for a crossing, its `passage`).
    pub passage: usize,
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
                crossing: Some(k),
                passage: c.passage,
                width_px: c.width,
                chord_px: chord,
            }
        })
        .collect()
}

/// Risky segments eq. (25) does not see: passages so narrow that c₁ cannot hold anywhere
/// in them (width < 2 · `do_obstacle_px`: every point of the gap is nearer than the
/// threshold to one side), which σ_p enters — a cable's head going into a port, or a path
/// that ends in a slot — whether or not it crosses the passage's segment. Eq. (25) calls a
/// passage narrow only against the chord of the path set, which is 0 for a single feedback
/// point, and only where σ_p crosses the segment: a path ending inside the slot between two
/// blocks, short of the segment that joins their far corners, never does. There c₁ pushed
/// the cable's head out of the port it had to enter, for the whole run.
///
/// For each such passage of `plan.passages` (its obstacles looked up in `scene`), the
/// τ-intervals where σ_p is within width + `do_obstacle_px` + [`RISKY_MARGIN_PX`] of the
/// passage's segment and, somewhere in the interval, inside its gap (distances to both
/// obstacles summing to at most width + [`PASSAGE_GAP_SLACK_PX`]). A passage σ_p only
/// passes by is not risky. Empty when σ_p has no length.
pub fn c1_infeasible_segments(
    plan: &TaskPlan,
    scene: &Scene,
    do_obstacle_px: f64,
) -> Vec<RiskySegment> {
    let Some(path) = plan.path_set.pivot_path() else {
        return Vec::new();
    };
    let len = path.length();
    if len.is_nan() || len <= 0.0 {
        return Vec::new();
    }
    let n = (len / GAP_SAMPLE_PX).ceil() as usize;
    let taus: Vec<f64> = (0..=n).map(|i| i as f64 / n as f64).collect();
    let obstacles = scene.obstacles();
    let mut out = Vec::new();
    for (j, p) in plan.passages.iter().enumerate() {
        if p.width >= 2.0 * do_obstacle_px {
            continue;
        }
        let (Some(a), Some(b)) = (obstacles.get(p.a_index), obstacles.get(p.b_index)) else {
            continue;
        };
        let reach = p.width + do_obstacle_px + RISKY_MARGIN_PX;
        let mut run: Option<(f64, bool)> = None; // (τ where the run began, gap entered)
        for (i, &t) in taus.iter().enumerate() {
            let q = path.point_at(t);
            let near = p.segment.dist_to_point(q) <= reach;
            if near {
                let in_gap =
                    a.polygon.distance(q) + b.polygon.distance(q) <= p.width + PASSAGE_GAP_SLACK_PX;
                let r = run.get_or_insert((t, false));
                r.1 |= in_gap;
            }
            let last = i + 1 == taus.len();
            if !near || last {
                if let Some((lo, entered)) = run.take() {
                    if entered {
                        let hi = if near { t } else { taus[i - 1] };
                        out.push(RiskySegment {
                            tau_lo: lo,
                            tau_hi: hi,
                            crossing: None,
                            passage: j,
                            width_px: p.width,
                            chord_px: 0.0,
                        });
                    }
                }
            }
        }
    }
    out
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

    /// The plan of one feedback point `p` along `path`, with no passages or crossings.
    fn one_point_plan(path: Path) -> TaskPlan {
        TaskPlan {
            ids: vec!["p".into()],
            s0: vec![path.start()],
            sd: vec![path.end()],
            path_set: PathSet {
                pivot: "p".into(),
                paths: vec![PointPath {
                    point: "p".into(),
                    path,
                }],
            },
            passages: vec![],
            crossings: vec![],
            chords_px: vec![],
            exit_run_px: 0.0,
            method: dom_proto::msg::PlanMethod::Forward,
            feasible: true,
            strong_homotopic_like: true,
        }
    }

    /// A slot 16 px high between two blocks (x 470–500), the passage segment joining their
    /// far corners at x = 500, and a path along y = 240 from x = `from` to x = `to`.
    fn slot_plan(from: f64, to: f64) -> (Scene, TaskPlan) {
        let blocks = [
            (
                "top",
                Polygon::rect(Point::new(470.0, 200.0), Point::new(30.0, 32.0)),
            ),
            (
                "bottom",
                Polygon::rect(Point::new(470.0, 248.0), Point::new(30.0, 32.0)),
            ),
        ];
        let scene = Scene::new(
            640.0,
            480.0,
            blocks
                .iter()
                .map(|(n, p)| Obstacle {
                    name: (*n).into(),
                    polygon: p.clone(),
                })
                .collect(),
        );
        let path = Path::straight(Point::new(from, 240.0), Point::new(to, 240.0)).unwrap();
        let mut plan = one_point_plan(path);
        plan.passages = vec![dom_proto::Passage {
            a: "top".into(),
            b: "bottom".into(),
            a_index: 0,
            b_index: 1,
            segment: dom_proto::Segment::new(Point::new(500.0, 232.0), Point::new(500.0, 248.0)),
            width: 16.0,
        }];
        (scene, plan)
    }

    #[test]
    fn a_path_ending_inside_a_slot_too_narrow_for_c1_is_risky_from_its_approach() {
        // a cable's head going into a port: σ_p ends at x = 485, inside the slot, and never
        // crosses the passage segment at x = 500, so eq. (25) finds nothing
        let (scene, plan) = slot_plan(235.0, 485.0);
        assert!(risky_segments(&plan, 0.0).is_empty());
        let w = c1_infeasible_segments(&plan, &scene, 15.0);
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!((w[0].crossing, w[0].passage), (None, 0));
        // from 16 + 15 + 20 = 51 px before the segment (x = 449) to the end
        let x_lo = 235.0 + w[0].tau_lo * 250.0;
        assert!((x_lo - 449.0).abs() <= GAP_SAMPLE_PX + 1e-9, "{x_lo}");
        assert_eq!(w[0].tau_hi, 1.0);
        assert!(!a1(&w, 1.0) && a1(&w, 0.5));
        // a slot wide enough for c1 (2 × 8 px ≤ 16) is left to eq. (25)
        assert!(c1_infeasible_segments(&plan, &scene, 8.0).is_empty());
    }

    #[test]
    fn a_path_that_only_passes_a_narrow_slot_is_not_risky() {
        // the same slot, but σ_p stops 20 px short of it: near, never in the gap
        let (scene, plan) = slot_plan(235.0, 450.0);
        assert!(c1_infeasible_segments(&plan, &scene, 15.0).is_empty());
        // and one that goes right through it is risky around the whole gap
        let (scene, plan) = slot_plan(235.0, 600.0);
        let w = c1_infeasible_segments(&plan, &scene, 15.0);
        assert_eq!(w.len(), 1);
        let x = |t: f64| 235.0 + t * 365.0;
        assert!((x(w[0].tau_lo) - 449.0).abs() <= 2.0, "{}", x(w[0].tau_lo));
        assert!((x(w[0].tau_hi) - 551.0).abs() <= 2.0, "{}", x(w[0].tau_hi));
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
        let mut plan = one_point_plan(path.clone());
        plan.crossings = vec![crossing(0.25, 20.0), crossing(0.75, 100.0)];
        plan.chords_px = vec![40.0, 40.0];
        let w = risky_segments(&plan, 0.0);
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].crossing, Some(0));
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
