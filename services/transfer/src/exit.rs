//! Passage spans and the exit run after a narrow passage.
//!
//! The paper's deformable transfer (eq. 22–23) compresses the transferred crossing points at
//! the passage *line* only, and σ_p* turns towards the goal right after it. A real object
//! needs two more things (docs/choices.md, "Departures from the paper"):
//!
//! * a passage is not a line but has a length (its obstacles' thickness). [`passage_span`]
//!   finds the τ-interval over which the pivot is between the passage's two obstacles, and
//!   the compression is held from the line to the span's exit. It still ramps up to the line
//!   as in the paper, not from the span's entry: feedback points that trail their grasps
//!   must not be squeezed before the grasps are in the gap.
//! * the object trails its feedback points. If the pivot turned right after the gap, the arms
//!   would pull the trailing part diagonally across the exit corner, where it wraps round and
//!   friction holds it (the arms stall at their pull limit). [`exit_run`] inserts a straight
//!   run of `passage_exit_run_px` along the passage normal before σ_p* turns, with the
//!   compression held over it, so the trailing part is drawn straight through, the way a
//!   person pulls a towel through a gap.

use dom_proto::{Passage, Path, Point, Scene, Segment};

/// A pivot position counts as inside a passage while its distances to the passage's two
/// obstacles add up to no more than the passage width plus this, px.
pub const PASSAGE_SPAN_TOLERANCE_PX: f64 = 2.0;

/// Arc-length step of the passage-span walk, px.
pub const SPAN_STEP_PX: f64 = 1.0;

/// Exit runs shorter than this are not inserted, px.
pub const MIN_EXIT_RUN_PX: f64 = 1.0;

/// Slack on the run's clearance, px (see [`exit_run`]).
pub const RUN_CLEARANCE_SLACK_PX: f64 = 1e-6;

/// Bisection steps when clipping an exit run against the obstacles.
const RUN_CLIP_STEPS: usize = 30;

/// The τ-interval of `path` around `tau_c` over which the path lies between the passage's two
/// obstacles (d(σ(τ), E_a) + d(σ(τ), E_b) ≤ width + [`PASSAGE_SPAN_TOLERANCE_PX`]), walking
/// from τ_c in steps of [`SPAN_STEP_PX`]. `(tau_c, tau_c)` when σ(τ_c) itself is not in the
/// passage, or when the passage names an obstacle the scene does not have.
pub fn passage_span(scene: &Scene, passage: &Passage, path: &Path, tau_c: f64) -> (f64, f64) {
    let obstacles = scene.obstacles();
    let (Some(a), Some(b)) = (
        obstacles.get(passage.a_index),
        obstacles.get(passage.b_index),
    ) else {
        return (tau_c, tau_c);
    };
    let limit = passage.width + PASSAGE_SPAN_TOLERANCE_PX;
    let inside = |t: f64| {
        let q = path.point_at(t);
        a.polygon.distance(q) + b.polygon.distance(q) <= limit
    };
    let len = path.length();
    if len <= 0.0 || !inside(tau_c) {
        return (tau_c, tau_c);
    }
    let step = SPAN_STEP_PX / len;
    let walk = |dir: f64| {
        let mut t = tau_c;
        loop {
            let next = (t + dir * step).clamp(0.0, 1.0);
            if next == t || !inside(next) {
                return t;
            }
            t = next;
        }
    };
    (walk(-1.0), walk(1.0))
}

/// An exit run inserted into σ_p*.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExitRun {
    /// τ on the new path where the run starts (the passage's exit, end of its span).
    pub tau_start: f64,
    /// τ on the new path where the run ends (where the path turns towards the goal).
    pub tau_end: f64,
    /// Length of the run, px.
    pub length_px: f64,
    /// The old path's τ where the new path joins it again after the run.
    pub rejoin_tau: f64,
}

/// Inserts a straight run into `path` from `tau_exit` on (a passage crossing): from σ(τ_exit)
/// along the passage normal (the side the path crosses to) for up to `run_px`, clipped so the
/// run keeps `clearance` px (less [`RUN_CLEARANCE_SLACK_PX`]: eq. 20 puts a pivot exactly
/// δ̲ from an obstacle) from every obstacle and does not go past the goal along the normal;
/// then a straight line back to the latest point of the old path it can see with that
/// clearance (the goal if it can), and the old path from there.
///
/// `None` when there is nothing to insert: `run_px` or the clipped run below
/// [`MIN_EXIT_RUN_PX`], a degenerate passage, or no point of the old path visible from the
/// run's end.
pub fn exit_run(
    scene: &Scene,
    path: &Path,
    passage: &Passage,
    tau_exit: f64,
    run_px: f64,
    clearance: f64,
) -> Option<(Path, ExitRun)> {
    if run_px < MIN_EXIT_RUN_PX {
        return None;
    }
    let u = (passage.segment.b - passage.segment.a).normalized()?;
    let tangent = path.tangent_at(tau_exit)?;
    let mut n = u.perp();
    if n.dot(tangent) < 0.0 {
        n = -n;
    }
    let start = path.point_at(tau_exit);
    let goal_along = (path.end() - start).dot(n);
    let want = run_px.min(goal_along);
    if want < MIN_EXIT_RUN_PX {
        return None;
    }
    let clearance = clearance - RUN_CLEARANCE_SLACK_PX;
    let free = |l: f64| scene.segment_clearance(&Segment::new(start, start + n * l)) > clearance;
    let length = if free(want) {
        want
    } else {
        // the run's clearance only shrinks as it grows: bisect the longest free run
        let (mut lo, mut hi) = (0.0, want);
        for _ in 0..RUN_CLIP_STEPS {
            let mid = 0.5 * (lo + hi);
            if free(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    };
    if length < MIN_EXIT_RUN_PX {
        return None;
    }
    let q = start + n * length;
    // the latest point of the old path after the exit that the run's end sees
    let pts = path.points();
    let candidates = (0..pts.len())
        .rev()
        .map(|i| (path.tau_of_vertex(i), pts[i]))
        .take_while(|&(t, _)| t > tau_exit);
    let (rejoin_tau, _) = candidates
        .into_iter()
        .find(|&(_, p)| scene.segment_clearance(&Segment::new(q, p)) > clearance)?;
    let mut out: Vec<Point> = path.sub_path(0.0, tau_exit).points().to_vec();
    out.push(q);
    out.extend_from_slice(path.sub_path(rejoin_tau, 1.0).points());
    out.dedup_by(|a, b| a.dist(*b) <= 1e-9);
    let new = Path::new(out).ok()?;
    let new_len = new.length();
    let prefix = path.length_at(tau_exit);
    Some((
        new,
        ExitRun {
            tau_start: prefix / new_len,
            tau_end: (prefix + length) / new_len,
            length_px: length,
            rejoin_tau,
        },
    ))
}

/// Maps a τ of the path before [`exit_run`] to the path after it: unchanged arc length before
/// the run, `None` inside the part the run cut out, and shifted by the run's change of length
/// after the rejoin point.
pub fn map_through_run(old: &Path, new: &Path, run: &ExitRun, tau: f64) -> Option<f64> {
    let new_len = new.length();
    if new_len <= 0.0 {
        return None;
    }
    let prefix = run.tau_start * new_len;
    let arc = old.length_at(tau);
    if arc <= prefix + 1e-9 {
        return Some(arc / new_len);
    }
    if tau < run.rejoin_tau {
        return None;
    }
    let tail = old.length() - arc;
    Some(((new_len - tail) / new_len).clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::{Obstacle, Polygon};

    /// Two 60 px thick blocks with a 110 px gap at y ∈ [290, 400], x ∈ [300, 360] (the
    /// narrow-passage scenario's E2 and E3), in a 640 × 480 image.
    fn gap() -> (Scene, Passage) {
        let scene = Scene::new(
            640.0,
            480.0,
            vec![
                Obstacle {
                    name: "E2".into(),
                    polygon: Polygon::rect(Point::new(300.0, 210.0), Point::new(60.0, 80.0)),
                },
                Obstacle {
                    name: "E3".into(),
                    polygon: Polygon::rect(Point::new(300.0, 400.0), Point::new(60.0, 80.0)),
                },
            ],
        );
        let ia = scene
            .obstacles()
            .iter()
            .position(|o| o.name == "E2")
            .unwrap();
        let ib = scene
            .obstacles()
            .iter()
            .position(|o| o.name == "E3")
            .unwrap();
        let passage = Passage {
            a: "E2".into(),
            b: "E3".into(),
            a_index: ia,
            b_index: ib,
            segment: Segment::new(Point::new(360.0, 290.0), Point::new(360.0, 400.0)),
            width: 110.0,
        };
        (scene, passage)
    }

    #[test]
    fn the_span_covers_the_blocks_thickness() {
        let (scene, passage) = gap();
        let path = Path::straight(Point::new(200.0, 310.0), Point::new(500.0, 310.0)).unwrap();
        let tau_c = path.project(Point::new(360.0, 310.0));
        let (lo, hi) = passage_span(&scene, &passage, &path, tau_c);
        let (a, b) = (path.point_at(lo), path.point_at(hi));
        // between the corners the distances add up to the width; 2 px of tolerance lets the
        // span reach a few px past each face
        assert!((290.0..=300.0).contains(&a.x), "entry at {a:?}");
        assert!((360.0..=368.0).contains(&b.x), "exit at {b:?}");
        // a crossing point outside the passage has no span
        let t_out = path.project(Point::new(220.0, 310.0));
        assert_eq!(passage_span(&scene, &passage, &path, t_out), (t_out, t_out));
    }

    #[test]
    fn the_run_goes_straight_then_rejoins_towards_the_goal() {
        let (scene, passage) = gap();
        // through the gap, then up at 45° to a goal above the lower block's level
        let path = Path::new(vec![
            Point::new(200.0, 310.0),
            Point::new(365.0, 310.0),
            Point::new(430.0, 245.0),
            Point::new(555.0, 175.0),
        ])
        .unwrap();
        let tau_exit = path.project(Point::new(365.0, 310.0));
        let (new, run) = exit_run(&scene, &path, &passage, tau_exit, 150.0, 20.0).unwrap();
        assert!((run.length_px - 150.0).abs() < 1e-9);
        let end = new.point_at(run.tau_end);
        assert!(
            end.dist(Point::new(515.0, 310.0)) < 1e-6,
            "run ends at {end:?}"
        );
        // the run's end sees the goal: the old path's turn is cut out
        assert_eq!(run.rejoin_tau, 1.0);
        assert_eq!(new.end(), Point::new(555.0, 175.0));
        assert_eq!(new.start(), path.start());
        // τ before the run keeps its arc length; inside the cut part it has none
        let t = path.project(Point::new(330.0, 310.0));
        let m = map_through_run(&path, &new, &run, t).unwrap();
        assert!(new.point_at(m).dist(Point::new(330.0, 310.0)) < 1e-6);
        let cut = path.project(Point::new(400.0, 275.0));
        assert_eq!(map_through_run(&path, &new, &run, cut), None);
        assert_eq!(map_through_run(&path, &new, &run, 1.0), Some(1.0));
    }

    #[test]
    fn the_run_is_clipped_by_obstacles_and_by_the_goal() {
        let (mut scene, passage) = gap();
        let path = Path::new(vec![
            Point::new(200.0, 310.0),
            Point::new(365.0, 310.0),
            Point::new(400.0, 200.0),
            Point::new(555.0, 175.0),
        ])
        .unwrap();
        let tau_exit = path.project(Point::new(365.0, 310.0));
        // the goal is only 190 px on along the normal: a 500 px run stops level with it
        let (_, run) = exit_run(&scene, &path, &passage, tau_exit, 500.0, 20.0).unwrap();
        assert!((run.length_px - 190.0).abs() < 1e-9);
        // a wall 80 px past the exit: the run keeps 20 px from it
        scene = Scene::new(
            640.0,
            480.0,
            scene
                .user_obstacles()
                .iter()
                .cloned()
                .chain([Obstacle {
                    name: "wall".into(),
                    polygon: Polygon::rect(Point::new(445.0, 300.0), Point::new(20.0, 40.0)),
                }])
                .collect(),
        );
        let (new, run) = exit_run(&scene, &path, &passage, tau_exit, 150.0, 20.0).unwrap();
        assert!((run.length_px - 60.0).abs() < 1e-3, "{}", run.length_px);
        // the wall hides the goal from the run's end: it rejoins at the corner it can see
        assert!(new.point_at(run.tau_end).dist(Point::new(425.0, 310.0)) < 1e-3);
        assert_eq!(path.point_at(run.rejoin_tau), Point::new(400.0, 200.0));
        // nothing to insert for a zero run
        assert!(exit_run(&scene, &path, &passage, tau_exit, 0.0, 20.0).is_none());
    }
}
