//! Points carried rigidly with the pivot: the grasping end-effectors.
//!
//! The path set is planned for the feedback points, but the arms go along: a grasp moves
//! with the pivot, to first order by the same translation (a single grasp holds a stiff
//! cable or a sheet's corner at a fixed offset from its head). A pivot path that is clear
//! for the pivot but runs its end-effector into an obstacle is one that c₂ (the
//! end-effector constraint) forbids tracking: the arm stalls against c₂'s guard, the task
//! makes no progress, and the controller falls back on σ_EE episodes far from the plan.
//! So a plan may carry points: wherever the pivot path puts the pivot p, each `p + offset`
//! must keep the carried clearance (c₂'s activation distance and a margin, chosen by the
//! caller) from every obstacle and wall.
//!
//! Within `free_near_goal_px` of the goal the carried points are not checked: the object
//! takes its target shape there (a cable turns into its port), not its start shape. An edge
//! reaching into that disc is checked up to where it enters it.
//!
//! As for the pivot itself, a carried point that starts (or must end) closer than that
//! clearance only has to keep its own clearance on the edges at that end point; one that
//! touches an obstacle there is [`PlanError::CarriedNotFree`]. Carrying is a constraint a
//! caller may drop: a sheet squeezed through a gap brings its grasps together, which no
//! rigid offset describes, so a caller plans carried first and without when that fails.

use crate::clearance::{ClearanceMap, MIN_CLEARANCE_PX};
use crate::error::{Endpoint, PlanError};
use crate::rrt::ENDPOINT_CLEARANCE_SLACK_PX;
pub use dom_proto::msg::CarriedPoints;
use dom_proto::{Point, Scene, Segment};

/// The carried points of a prepared planner and their clearance map.
#[derive(Clone, Debug)]
pub(crate) struct Carry<'s> {
    offsets: Vec<Point>,
    map: ClearanceMap<'s>,
    free_near_goal: f64,
}

/// What the carried points must keep in one run, px: `req` on every edge, and at most
/// their own clearance on the edges at the start and at the goal.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CarryEnds {
    start: Point,
    goal: Point,
    start_req: f64,
    goal_req: f64,
    req: f64,
}

impl<'s> Carry<'s> {
    /// The points `carried.offsets` from the pivot, keeping `carried.clearance_px`.
    pub(crate) fn new(scene: &'s Scene, carried: &CarriedPoints) -> Carry<'s> {
        Carry {
            offsets: carried.offsets.clone(),
            map: ClearanceMap::new(scene, carried.clearance_px),
            free_near_goal: carried.free_near_goal_px,
        }
    }

    /// The requirements of a run from `start` to `goal`. Fails when a carried point touches
    /// an obstacle or wall at either end.
    pub(crate) fn ends(
        &self,
        scene: &Scene,
        start: Point,
        goal: Point,
    ) -> Result<CarryEnds, PlanError> {
        let req = self.map.delta();
        let own = |which: Endpoint, p: Point| -> Result<f64, PlanError> {
            let mut least = f64::INFINITY;
            for &o in &self.offsets {
                let (d, i) = scene.clearance(p + o);
                if d < MIN_CLEARANCE_PX || !scene.in_image(p + o) {
                    return Err(PlanError::CarriedNotFree {
                        which,
                        dx: o.x,
                        dy: o.y,
                        obstacle: scene.obstacles()[i].name.clone(),
                    });
                }
                least = least.min(d);
            }
            Ok((least - ENDPOINT_CLEARANCE_SLACK_PX).min(req))
        };
        // a goal inside the unchecked disc is never asked about
        let goal_req = if self.free_near_goal > 0.0 {
            req
        } else {
            own(Endpoint::Goal, goal)?
        };
        Ok(CarryEnds {
            start,
            goal,
            start_req: own(Endpoint::Start, start)?,
            goal_req,
            req,
        })
    }

    /// Whether every carried point keeps its clearance while the pivot goes from `a` to `b`.
    pub(crate) fn edge_free(&self, ends: &CarryEnds, a: Point, b: Point) -> bool {
        let req = ends.at(a).min(ends.at(b));
        outside_disc(a, b, ends.goal, self.free_near_goal)
            .into_iter()
            .flatten()
            .all(|(p, q)| {
                self.offsets
                    .iter()
                    .all(|&o| self.map.segment_free_with(&Segment::new(p + o, q + o), req))
            })
    }
}

impl CarryEnds {
    /// The requirement at a tree point: the start's or goal's own, else the clearance.
    fn at(&self, p: Point) -> f64 {
        if p == self.start {
            self.start_req
        } else if p == self.goal {
            self.goal_req
        } else {
            self.req
        }
    }
}

/// The parts of segment `a`–`b` outside the open disc of radius `r` round `c`: up to two
/// pieces (the whole segment when `r` is 0).
fn outside_disc(a: Point, b: Point, c: Point, r: f64) -> [Option<(Point, Point)>; 2] {
    if r <= 0.0 {
        return [Some((a, b)), None];
    }
    let d = b - a;
    let f = a - c;
    let (qa, qb, qc) = (d.dot(d), 2.0 * f.dot(d), f.dot(f) - r * r);
    let disc = qb * qb - 4.0 * qa * qc;
    if qa <= 0.0 || disc <= 0.0 {
        // a point, or a line that misses the disc
        return if qc >= 0.0 {
            [Some((a, b)), None]
        } else {
            [None, None]
        };
    }
    let sq = disc.sqrt();
    let (t1, t2) = ((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa));
    let at = |t: f64| a + d * t;
    let before = (t1 > 0.0).then(|| (a, at(t1.min(1.0))));
    let after = (t2 < 1.0).then(|| (at(t2.max(0.0)), b));
    [before, after]
}

#[cfg(test)]
mod tests {
    use super::outside_disc;
    use dom_proto::Point;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }

    #[test]
    fn a_segment_through_the_disc_keeps_both_ends() {
        let [a, b] = outside_disc(p(0.0, 0.0), p(10.0, 0.0), p(5.0, 0.0), 2.0);
        let (a, b) = (a.unwrap(), b.unwrap());
        assert!(a.0 == p(0.0, 0.0) && (a.1.x - 3.0).abs() < 1e-12);
        assert!((b.0.x - 7.0).abs() < 1e-12 && b.1 == p(10.0, 0.0));
    }

    #[test]
    fn a_segment_ending_inside_keeps_its_outer_part_and_one_inside_keeps_nothing() {
        let [a, b] = outside_disc(p(0.0, 0.0), p(10.0, 0.0), p(10.0, 0.0), 4.0);
        assert!((a.unwrap().1.x - 6.0).abs() < 1e-12 && b.is_none());
        assert_eq!(
            outside_disc(p(9.0, 0.0), p(11.0, 0.0), p(10.0, 0.0), 4.0),
            [None, None]
        );
        assert_eq!(
            outside_disc(p(0.0, 5.0), p(10.0, 5.0), p(5.0, 0.0), 2.0),
            [Some((p(0.0, 5.0), p(10.0, 5.0))), None]
        );
    }
}
