//! The pivot-coordinated path-set tracking error (eq. 28, 33) with conflict removal and the
//! final fine phase (targets saturated at S_d, §VI-D).

use dom_proto::msg::TaskPlan;
use dom_proto::{Path, Point, Scene, Segment};
use nalgebra::DVector;

/// How far ahead of the last τ_e,p the pivot's projection may look, px of arc length. Keeps
/// τ_e,p from jumping to a later part of a path that passes near itself.
pub const TAU_WINDOW_AHEAD_PX: f64 = 40.0;

/// Step of the scan ahead along the path set for the room the targets may lead by, px.
pub const LEAD_SCAN_PX: f64 = 5.0;

/// A path may leave its chord by this much beyond its room and still count as straight, px.
pub const LEAD_DEVIATION_TOL_PX: f64 = 1.0;

/// An e_i whose inner product with e_p is below this (px²) is "conflicting" and loses its
/// component along e_p (eq. 33 and the text after it). 0: any opposing component is removed.
pub const CONFLICT_DOT_PX2: f64 = 0.0;

/// What one tracking update produced.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingOutput {
    /// τ_e,p, the pivot's progress along σ_p (monotone non-decreasing).
    pub tau_pivot: f64,
    /// S_Σ, the targets of this step (σ_i(τ_e,p + ξ), or S_d in the fine phase), px.
    pub targets: Vec<Point>,
    /// e_S = S − S_Σ after conflict removal, 2K, px.
    pub error: DVector<f64>,
    /// ‖s_p − s_d,p‖, px.
    pub pivot_error_px: f64,
    /// ‖e_S‖, px.
    pub tracking_error_px: f64,
    /// Whether the fine phase started at this update.
    pub fine_entered: bool,
}

/// The path-set tracker: owns the plan's path set and the pivot's progress τ_e,p.
#[derive(Clone, Debug, PartialEq)]
pub struct PathSetTracker {
    paths: Vec<Path>,
    sd: Vec<Point>,
    pivot: usize,
    tau: f64,
    started: bool,
    fine: bool,
}

impl PathSetTracker {
    /// Builds the tracker for a plan whose `ids` are already known to match the regulator's
    /// (see [`Regulator::set_plan`](crate::Regulator::set_plan)). `None` when a path or the
    /// pivot is missing.
    pub fn new(plan: &TaskPlan) -> Option<PathSetTracker> {
        let pivot = plan.pivot_index()?;
        let paths = plan
            .ids
            .iter()
            .map(|id| plan.path_set.get(id).cloned())
            .collect::<Option<Vec<_>>>()?;
        Some(PathSetTracker {
            paths,
            sd: plan.sd.clone(),
            pivot,
            tau: 0.0,
            started: false,
            fine: false,
        })
    }

    /// Index of the pivot in S.
    pub fn pivot(&self) -> usize {
        self.pivot
    }
    /// σ_p.
    pub fn pivot_path(&self) -> &Path {
        &self.paths[self.pivot]
    }
    /// The paths σ_i in the order of S.
    pub fn paths(&self) -> &[Path] {
        &self.paths
    }
    /// S_d, px.
    pub fn sd(&self) -> &[Point] {
        &self.sd
    }
    /// τ_e,p of the last update.
    pub fn tau(&self) -> f64 {
        self.tau
    }
    /// Whether the fine phase (targets at S_d) is on.
    pub fn is_fine(&self) -> bool {
        self.fine
    }
    /// Remaining arc length of σ_p after τ_e,p, px.
    pub fn remaining_px(&self) -> f64 {
        (1.0 - self.tau) * self.pivot_path().length()
    }

    /// The forward shift of the targets, in τ: how far ahead of τ_e,p they lead.
    ///
    /// A target that leads by L along a bending path cuts the bend: the object heads for
    /// the chord, not the path. The lead is the longest L ≤ `max_lead_px` (scanned in steps
    /// of [`LEAD_SCAN_PX`]) at which every path of the set stays within its room of its chord
    /// from σ_i(τ_e,p) to σ_i(τ_e,p + L), the room being the path's smallest clearance beyond
    /// c₁ (`c1_px`) over that stretch (plus [`LEAD_DEVIATION_TOL_PX`]); never below the
    /// paper's ξ · Len(σ_p). On straight stretches and in the open the targets lead by
    /// `max_lead_px` (= v_max / K_S: the arms' speed limit); in bends near obstacles by ξ.
    pub fn lead_tau(&self, scene: &Scene, xi: f64, c1_px: f64, max_lead_px: f64) -> f64 {
        let len = self.pivot_path().length();
        if len <= 0.0 || self.fine || max_lead_px <= xi * len {
            return xi;
        }
        let from: Vec<Point> = self.paths.iter().map(|p| p.point_at(self.tau)).collect();
        let mut room: Vec<f64> = from.iter().map(|&p| scene.clearance(p).0 - c1_px).collect();
        let mut seen: Vec<Vec<Point>> = from.iter().map(|&p| vec![p]).collect();
        let mut lead: f64 = 0.0;
        let mut d = LEAD_SCAN_PX;
        while d <= max_lead_px {
            let t = (self.tau + d / len).min(1.0);
            for (i, path) in self.paths.iter().enumerate() {
                let p = path.point_at(t);
                room[i] = room[i].min(scene.clearance(p).0 - c1_px);
                seen[i].push(p);
                let chord = Segment { a: from[i], b: p };
                let dev = seen[i]
                    .iter()
                    .map(|&q| chord.dist_to_point(q))
                    .fold(0.0, f64::max);
                if dev > room[i].max(0.0) + LEAD_DEVIATION_TOL_PX {
                    return lead.max(xi * len) / len;
                }
            }
            lead = d;
            if t >= 1.0 {
                break;
            }
            d += LEAD_SCAN_PX;
        }
        lead.clamp(xi * len, max_lead_px) / len
    }

    /// Projects `s_p` onto σ_p over [τ_e,p, τ_hi] and moves τ_e,p forward to the result if it
    /// is ahead (after an end-effector path the pivot may have moved far along σ_p).
    pub fn reproject_forward(&mut self, s_p: Point, tau_hi: f64) {
        let (t, _, _) = self
            .pivot_path()
            .project_window(s_p, self.tau, tau_hi.max(self.tau));
        self.tau = self.tau.max(t);
    }

    /// One update of eq. (33): τ_e,p from the windowed projection of s_p (never decreasing),
    /// S_Σ = [σ_i(min(τ_e,p + ξ, 1))], e_S = S − S_Σ with conflicting e_i projected orthogonally
    /// to e_p. Once ‖s_p − s_d,p‖ < `pivot_radius_px` the targets are S_d for good.
    ///
    /// `s` must have one point per path (the regulator checks it).
    pub fn update(&mut self, s: &[Point], xi: f64, pivot_radius_px: f64) -> TrackingOutput {
        let p = self.pivot;
        let sp = s[p];
        let len = self.pivot_path().length();
        if len <= 0.0 {
            self.tau = 1.0;
        } else {
            // The first projection is global (the pivot starts anywhere near σ_p); later
            // ones look only a window ahead of the last τ_e,p and never go back.
            let (lo, hi) = if self.started {
                (self.tau, self.tau + TAU_WINDOW_AHEAD_PX / len)
            } else {
                (0.0, 1.0)
            };
            let (t, _, _) = self.pivot_path().project_window(sp, lo, hi);
            self.tau = if self.started { self.tau.max(t) } else { t };
        }
        self.started = true;
        let pivot_error_px = sp.dist(self.sd[p]);
        let mut fine_entered = false;
        if !self.fine && pivot_error_px < pivot_radius_px {
            self.fine = true;
            fine_entered = true;
        }
        let targets: Vec<Point> = if self.fine {
            self.sd.clone()
        } else {
            let tt = (self.tau + xi).min(1.0);
            self.paths.iter().map(|path| path.point_at(tt)).collect()
        };
        let ep = sp - targets[p];
        let ep_n2 = ep.norm_sq();
        let mut error = DVector::zeros(2 * s.len());
        for (i, (&si, &ti)) in s.iter().zip(&targets).enumerate() {
            let mut e = si - ti;
            if i != p && ep_n2 > 0.0 {
                let d = e.dot(ep);
                if d < CONFLICT_DOT_PX2 {
                    e -= ep * (d / ep_n2);
                }
            }
            error[2 * i] = e.x;
            error[2 * i + 1] = e.y;
        }
        let tracking_error_px = error.norm();
        TrackingOutput {
            tau_pivot: self.tau,
            targets,
            error,
            pivot_error_px,
            tracking_error_px,
            fine_entered,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::{PathSet, PointPath};

    fn plan() -> TaskPlan {
        let a = Path::straight(Point::new(0.0, 0.0), Point::new(100.0, 0.0)).unwrap();
        let b = Path::straight(Point::new(0.0, 10.0), Point::new(100.0, 10.0)).unwrap();
        TaskPlan {
            ids: vec!["p".into(), "q".into()],
            s0: vec![a.start(), b.start()],
            sd: vec![a.end(), b.end()],
            path_set: PathSet {
                pivot: "p".into(),
                paths: vec![
                    PointPath {
                        point: "p".into(),
                        path: a,
                    },
                    PointPath {
                        point: "q".into(),
                        path: b,
                    },
                ],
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

    #[test]
    fn targets_share_the_pivot_tau_plus_xi() {
        let mut t = PathSetTracker::new(&plan()).unwrap();
        let o = t.update(&[Point::new(30.0, 2.0), Point::new(10.0, 10.0)], 0.05, 20.0);
        assert!((o.tau_pivot - 0.3).abs() < 1e-12);
        assert!(o.targets[0].dist(Point::new(35.0, 0.0)) < 1e-9);
        assert!(o.targets[1].dist(Point::new(35.0, 10.0)) < 1e-9);
        // e_p = (-5, 2); e_q = (-25, 0) agrees with e_p (positive dot): kept.
        assert!((o.error[2] + 25.0).abs() < 1e-9);
    }

    #[test]
    fn conflicting_component_is_removed() {
        let mut t = PathSetTracker::new(&plan()).unwrap();
        // e_p = (-5, 0); s_q ahead of its target: e_q = (+20, 3) conflicts.
        let o = t.update(&[Point::new(30.0, 0.0), Point::new(55.0, 13.0)], 0.05, 20.0);
        let eq = Point::new(o.error[2], o.error[3]);
        assert!(eq.dot(Point::new(-5.0, 0.0)).abs() < 1e-9);
        assert!((eq.y - 3.0).abs() < 1e-9);
    }

    #[test]
    fn tau_never_decreases_and_window_limits_jumps() {
        let mut t = PathSetTracker::new(&plan()).unwrap();
        t.update(&[Point::new(50.0, 0.0), Point::new(50.0, 10.0)], 0.05, 5.0);
        let o = t.update(&[Point::new(20.0, 0.0), Point::new(20.0, 10.0)], 0.05, 5.0);
        assert!((o.tau_pivot - 0.5).abs() < 1e-12);
        let o = t.update(&[Point::new(99.0, 0.0), Point::new(99.0, 10.0)], 0.05, 0.5);
        assert!((o.tau_pivot - 0.5 - TAU_WINDOW_AHEAD_PX / 100.0).abs() < 1e-12);
    }

    #[test]
    fn fine_phase_latches_targets_at_sd() {
        let mut t = PathSetTracker::new(&plan()).unwrap();
        t.update(&[Point::new(60.0, 0.0), Point::new(60.0, 10.0)], 0.05, 20.0);
        let o = t.update(&[Point::new(85.0, 0.0), Point::new(85.0, 10.0)], 0.05, 20.0);
        assert!(o.fine_entered && t.is_fine());
        assert_eq!(
            o.targets,
            vec![Point::new(100.0, 0.0), Point::new(100.0, 10.0)]
        );
        let o = t.update(&[Point::new(50.0, 0.0), Point::new(50.0, 10.0)], 0.05, 20.0);
        assert!(!o.fine_entered);
        assert_eq!(o.targets[0], Point::new(100.0, 0.0));
    }

    /// A path set 100 px long along y = 0 and y = 10 in a 400 × 400 scene, shifted by
    /// (150, 195) so that the walls are far, with `obstacles`.
    fn roomy(obstacles: Vec<dom_proto::scene::Obstacle>) -> (PathSetTracker, Scene) {
        let off = Point::new(150.0, 195.0);
        let mut p = plan();
        for pp in &mut p.path_set.paths {
            let pts: Vec<Point> = pp.path.points().iter().map(|&q| q + off).collect();
            pp.path = Path::new(pts).unwrap();
        }
        (
            PathSetTracker::new(&p).unwrap(),
            Scene::new(400.0, 400.0, obstacles),
        )
    }

    /// A one-path set (pivot only) through `pts` in a 400 × 400 scene with `obstacles`.
    fn bent(pts: &[Point], obstacles: Vec<dom_proto::scene::Obstacle>) -> (PathSetTracker, Scene) {
        let mut p = plan();
        p.ids = vec!["p".into()];
        p.s0 = vec![pts[0]];
        p.sd = vec![pts[pts.len() - 1]];
        p.path_set.paths = vec![PointPath {
            point: "p".into(),
            path: Path::new(pts.to_vec()).unwrap().densified(2.0),
        }];
        (
            PathSetTracker::new(&p).unwrap(),
            Scene::new(400.0, 400.0, obstacles),
        )
    }

    fn block(x0: f64, y0: f64, x1: f64, y1: f64) -> dom_proto::scene::Obstacle {
        dom_proto::scene::Obstacle {
            name: "B".into(),
            polygon: dom_proto::Polygon::new(vec![
                Point::new(x0, y0),
                Point::new(x1, y0),
                Point::new(x1, y1),
                Point::new(x0, y1),
            ])
            .unwrap(),
        }
    }

    #[test]
    fn the_lead_is_long_on_straight_stretches_and_xi_round_bends_near_obstacles() {
        // open scene: the full lead
        let (t, scene) = roomy(vec![]);
        assert!((t.lead_tau(&scene, 0.05, 15.0, 60.0) - 0.6).abs() < 1e-9);
        // a block 30 px below a straight set: nothing to cut, the full lead
        let (t, scene) = roomy(vec![block(150.0, 235.0, 250.0, 260.0)]);
        assert!((t.lead_tau(&scene, 0.05, 15.0, 60.0) - 0.6).abs() < 1e-9);
        // a right-angle bend 20 px from a block's corner inside it: 5 px of room beyond c₁,
        // so the lead may cut the corner by no more than that
        let pts = [
            Point::new(100.0, 100.0),
            Point::new(200.0, 100.0),
            Point::new(200.0, 300.0),
        ];
        let (t, scene) = bent(&pts, vec![block(100.0, 120.0, 180.0, 300.0)]);
        let len = t.pivot_path().length();
        let mut t = t;
        t.tau = 80.0 / len; // 20 px before the bend
        let lead = t.lead_tau(&scene, 0.05, 15.0, 60.0) * len;
        assert!(lead < 40.0, "{lead}");
        assert!(lead >= 0.05 * len - 1e-9, "{lead}");
        // the same bend in the open: the full lead
        let (mut t, scene) = bent(&pts, vec![]);
        t.tau = 80.0 / len;
        assert!((t.lead_tau(&scene, 0.05, 15.0, 60.0) * len - 60.0).abs() < 1e-6);
    }
}
