//! Feasibility first: a task that cannot work is refused before anything moves, with the
//! problem and its numbers.
//!
//! [`check_task`] runs before planning, on the scenario alone:
//! - every point target lies in the image and outside every obstacle;
//! - every point target meets c₁ (`constraints.do_obstacle_px`), unless it lies in a gap
//!   narrower than 2·c₁, where no point can meet c₁ and regulation relaxes it by design;
//! - a clamped cable's head pushed into a port can go in along the clamp's heading, turned
//!   by at most `MAX_CLAMPED_TURN_DEG`, with room for its gripper behind the port's mouth
//!   (dom-proto's `insertion_approach`);
//! - every grasp lies in its arm's workspace at the start, and where the task's point
//!   targets carry the object rigidly (the best-fit rotation and translation of S₀ onto the
//!   point targets), within [`REACH_TOLERANCE_PX`] of it at the end.
//!
//! [`check_plan`] runs on the plan of the task (`dom plan`'s pipeline):
//! - the target S_d meets c₁ as above (it comes from eq. 12 for incomplete targets);
//! - every passage the pivot path crosses is at least as wide as the object can be made
//!   ([`min_passable_width_px`]).
//!
//! A path set that is not collision-free is not refused here: regulation plans again with
//! other planner seeds (dom-regulation's `plan_task`).

use crate::plan::PlanDoc;
use dom_proto::scenario::derive::{
    min_passable_width_px, rest_insertion, Insertion, MAX_CLAMPED_TURN_DEG,
};
use dom_proto::scenario::{ArmName, FeatureSpec, ObjectSpec};
use dom_proto::{Point, Scenario, Scene};
use std::fmt;

/// A grasp's rigidly carried end position may lie this far outside its arm's workspace box
/// before the task is refused (the object deforms on the way), px.
pub const REACH_TOLERANCE_PX: f64 = 10.0;

/// Why a task cannot work.
#[derive(Clone, Debug, PartialEq)]
pub enum Infeasible {
    /// A target lies outside the image.
    TargetOutsideImage { point: String, at: Point },
    /// A target lies inside (or on) an obstacle.
    TargetInObstacle {
        point: String,
        at: Point,
        obstacle: String,
    },
    /// A target is closer to an obstacle than c₁ allows, in a gap wide enough for c₁.
    TargetWithinC1 {
        point: String,
        at: Point,
        obstacle: String,
        clearance_px: f64,
        c1_px: f64,
    },
    /// A grasp lies outside its arm's workspace (at the start, or carried to the target).
    OutOfReach {
        arm: ArmName,
        at: Point,
        when: &'static str,
        outside_px: f64,
    },
    /// The pivot path must cross a passage narrower than the object can be made.
    PassageTooNarrow {
        obstacles: [String; 2],
        width_px: f64,
        needs_px: f64,
    },
    /// A clamped cable's head must go into its target turned farther from the clamp's
    /// heading than the cable bends (dom-proto's `insertion_approach`).
    CableMustTurn {
        point: String,
        clearance_px: f64,
        max_deg: f64,
    },
    /// A clamped cable fits its port, but its gripper has no room behind the port's mouth to
    /// start the last stretch (dom-proto's `Insertion::NoRoom`).
    NoRoomBehindPort { point: String, shortfall_px: f64 },
    /// No pivot path, or no collision-free path set, could be planned.
    Planning { reason: String },
}

impl fmt::Display for Infeasible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Infeasible::TargetOutsideImage { point, at } => write!(
                f,
                "the target of {point} at ({:.0}, {:.0}) px is outside the image",
                at.x, at.y
            ),
            Infeasible::TargetInObstacle { point, at, obstacle } => write!(
                f,
                "the target of {point} at ({:.0}, {:.0}) px lies inside obstacle `{obstacle}`",
                at.x, at.y
            ),
            Infeasible::TargetWithinC1 {
                point,
                at,
                obstacle,
                clearance_px,
                c1_px,
            } => write!(
                f,
                "the target of {point} at ({:.0}, {:.0}) px is {clearance_px:.1} px from `{obstacle}`, \
                 inside c₁'s {c1_px} px (constraints.do_obstacle_px), where the gap is wide enough to meet it",
                at.x, at.y
            ),
            Infeasible::OutOfReach {
                arm,
                at,
                when,
                outside_px,
            } => write!(
                f,
                "the {} arm's grasp {when} at ({:.0}, {:.0}) px is {outside_px:.0} px outside its workspace",
                arm.as_str(),
                at.x,
                at.y
            ),
            Infeasible::PassageTooNarrow {
                obstacles: [a, b],
                width_px,
                needs_px,
            } => write!(
                f,
                "the only way found to the target crosses the passage `{a}`–`{b}`, {width_px:.1} px wide; \
                 the object needs at least {needs_px:.1} px"
            ),
            Infeasible::CableMustTurn {
                point,
                clearance_px,
                max_deg,
            } => write!(
                f,
                "the head {point} can only reach its target with the cable turned more than \
                 {max_deg:.0}° from its heading at the grasp (the best direction within that is \
                 {:.1} px short of clear); a clamp that only translates turns a stiff cable no \
                 farther: grasp it heading into the port",
                -clearance_px
            ),
            Infeasible::NoRoomBehindPort {
                point,
                shortfall_px,
            } => write!(
                f,
                "the head {point} fits its port, but with the head at the port's mouth the \
                 gripper, a grasp distance behind it, lacks {shortfall_px:.1} px of room (outside \
                 the image or on an obstacle) in every direction the clamped cable can take: \
                 grasp it nearer the head, or move the port away from the border"
            ),
            Infeasible::Planning { reason } => write!(f, "no plan: {reason}"),
        }
    }
}

impl std::error::Error for Infeasible {}

/// The two nearest obstacles (walls included) of `p`: (distance, name) of the nearest and
/// the distance to the nearest other one, px.
fn nearest_two(scene: &Scene, p: Point) -> ((f64, String), f64) {
    let mut d: Vec<(f64, &str)> = scene
        .obstacles()
        .iter()
        .map(|o| (o.polygon.distance(p), o.name.as_str()))
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    let first = d.first().map_or((f64::INFINITY, String::new()), |(v, n)| {
        (*v, (*n).to_string())
    });
    (first, d.get(1).map_or(f64::INFINITY, |x| x.0))
}

/// Checks one target point against the image, the obstacles and c₁.
fn check_target(s: &Scenario, scene: &Scene, point: &str, at: Point) -> Result<(), Infeasible> {
    let point = point.to_string();
    if !scene.in_image(at) {
        return Err(Infeasible::TargetOutsideImage { point, at });
    }
    let inside = scene
        .user_obstacles()
        .iter()
        .find(|o| o.polygon.contains(at));
    if let Some(o) = inside {
        return Err(Infeasible::TargetInObstacle {
            point,
            at,
            obstacle: o.name.clone(),
        });
    }
    let c1 = s.constraints.do_obstacle_px;
    let ((d1, obstacle), d2) = nearest_two(scene, at);
    if d1 < c1 && d1 + d2 >= 2.0 * c1 {
        return Err(Infeasible::TargetWithinC1 {
            point,
            at,
            obstacle,
            clearance_px: d1,
            c1_px: c1,
        });
    }
    Ok(())
}

/// How far `p` lies outside `arm`'s workspace box, px (0 inside).
fn outside_workspace_px(s: &Scenario, arm: ArmName, p: Point) -> f64 {
    let spec = s.arm(arm);
    let [lo, hi] = spec.workspace_box_m(&s.workspace);
    let b = spec.image_to_base(p, s.workspace.px_per_m);
    let out = (0..2)
        .map(|k| (lo[k] - b[k]).max(b[k] - hi[k]).max(0.0))
        .fold(0.0, f64::hypot);
    out * s.workspace.px_per_m
}

/// The best-fit rigid motion (rotation about the centroid, then translation) taking `from`
/// onto `to`, with dom-target's registration (Kabsch in 2-D); a function applying it.
fn rigid_fit(from: &[Point], to: &[Point]) -> impl Fn(Point) -> Point {
    let n = from.len().max(1) as f64;
    let cf = from.iter().fold(Point::ZERO, |a, &p| a + p) * (1.0 / n);
    let ct = to.iter().fold(Point::ZERO, |a, &p| a + p) * (1.0 / n);
    let theta = dom_target::registration::extract_rotation(from, to).unwrap_or(0.0);
    move |p: Point| ct + (p - cf).rotated(theta)
}

/// The point targets of a task, (feedback id, target), when every feedback point has one.
fn complete_point_targets(object: &ObjectSpec, features: &[FeatureSpec]) -> Option<Vec<Point>> {
    object
        .feedback
        .iter()
        .map(|f| {
            features.iter().find_map(|t| match t {
                FeatureSpec::Point { point, target } if *point == f.id => Some(*target),
                _ => None,
            })
        })
        .collect()
}

/// The checks on the scenario alone (module docs). Fails with the first problem found.
pub fn check_task(s: &Scenario) -> Result<(), Infeasible> {
    let Ok((object, task)) = s.closed_loop() else {
        return Ok(());
    };
    let scene = s.scene();
    for t in &task.features {
        if let FeatureSpec::Point { point, target } = t {
            check_target(s, &scene, point, *target)?;
        }
    }
    check_insertion(s)?;
    let targets = complete_point_targets(object, &task.features);
    let s0: Vec<Point> = object.rest_feedback().iter().map(|(_, p)| *p).collect();
    for g in &object.grasps {
        let start = object.rest_to_image(g.at);
        let out = outside_workspace_px(s, g.arm, start);
        if out > 0.0 {
            return Err(Infeasible::OutOfReach {
                arm: g.arm,
                at: start,
                when: "at the start",
                outside_px: out,
            });
        }
        if let Some(sd) = &targets {
            let end = rigid_fit(&s0, sd)(start);
            let out = outside_workspace_px(s, g.arm, end);
            if out > REACH_TOLERANCE_PX {
                return Err(Infeasible::OutOfReach {
                    arm: g.arm,
                    at: end,
                    when: "carried to the target",
                    outside_px: out,
                });
            }
        }
    }
    Ok(())
}

/// A clamped cable's head pushed into a port must go in along the clamp's heading, with room
/// for its gripper behind the port (dom-proto's `insertion_approach`), from the rest pose.
fn check_insertion(s: &Scenario) -> Result<(), Infeasible> {
    match rest_insertion(s) {
        Some((point, Insertion::Blocked { clearance_px })) => Err(Infeasible::CableMustTurn {
            point,
            clearance_px,
            max_deg: MAX_CLAMPED_TURN_DEG,
        }),
        Some((point, Insertion::NoRoom { shortfall_px })) => Err(Infeasible::NoRoomBehindPort {
            point,
            shortfall_px,
        }),
        _ => Ok(()),
    }
}

/// The checks on the task's plan (module docs). Fails with the first problem found.
pub fn check_plan(s: &Scenario, doc: &PlanDoc) -> Result<(), Infeasible> {
    let Ok((object, _)) = s.closed_loop() else {
        return Ok(());
    };
    let scene = s.scene();
    for p in &doc.sd {
        check_target(s, &scene, &p.id, p.at)?;
    }
    let needs = min_passable_width_px(object);
    if let Some(c) = doc.pivot_passages.iter().find(|c| c.width < needs) {
        return Err(Infeasible::PassageTooNarrow {
            obstacles: c.obstacles.clone(),
            width_px: c.width,
            needs_px: needs,
        });
    }
    Ok(())
}

/// Every check of a task before it runs: [`check_task`], then its plan (`dom plan`'s
/// pipeline, bounded by the planner's iterations and not by its wall-clock budget, so that
/// the verdict on a task is the same on any machine under any load) and [`check_plan`]. A
/// scenario that is not a closed-loop task passes.
pub fn preflight(s: &Scenario) -> Result<(), Infeasible> {
    if s.closed_loop().is_err() {
        return Ok(());
    }
    check_task(s)?;
    let bounded = crate::plan::iteration_bounded(s.clone());
    let doc =
        crate::plan::plan_scenario(&bounded, s.planner.cost).map_err(|e| Infeasible::Planning {
            reason: e.to_string(),
        })?;
    check_plan(s, &doc)
}

#[cfg(test)]
mod tests;
