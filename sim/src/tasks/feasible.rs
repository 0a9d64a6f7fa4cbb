//! The feasibility checks of a closed-loop task ([`check_feasible`]).
//!
//! A task passes when all of these hold, in this order (the first that fails is returned):
//!
//! 1. **valid** — [`Scenario::validate`] accepts it and it has an object and a task
//!    ([`Infeasible::Invalid`]);
//! 2. **start clear** — the object's rest rectangle at its start pose keeps c₁
//!    (`constraints.do_obstacle_px`) from every obstacle and image-border wall, and every
//!    grasp point keeps c₂ (`constraints.ee_obstacle_px`) plus the arm's end-effector radius
//!    ([`Infeasible::StartNotClear`]);
//! 3. **targets clear** — every point target keeps c₁ from every obstacle and wall, plus
//!    half the object's width for a strip or cable, whose material points lie on its
//!    centre line ([`Infeasible::TargetNotClear`]);
//! 4. **target pose clear** — the shape the object must take at the target keeps the same
//!    clearance ([`Infeasible::TargetPoseNotClear`]). That shape is S_d,ref of Algorithm 5:
//!    the rest shape moved rigidly onto the point targets (a translation for one target, the
//!    least-squares rotation and translation for two or more; when the targets are more than
//!    [`RIGID_FIT_TOLERANCE_PX`] from a rigid move, they ask for a deformation and only the
//!    points are checked). Then:
//!    * with an angle term on a strip or cable whose vertex has a point target: the centre
//!      line bent at the vertex to the target angle, both legs at rest length, turned to
//!      *either* side (target determination picks a side; both must be clear);
//!    * otherwise for a sheet or strip, or any object with two or more point targets: the
//!      moved rest rectangle;
//!    * for a cable with one point target (a head pushed into a port): the straight piece of
//!      cable from the target back to the nearest grasp must fit in a direction within
//!      ±[`MAX_CLAMPED_TURN_DEG`] of its heading at the start (checked every degree), with
//!      the grasp's end-effector keeping c₂ plus its radius ([`Infeasible::CableMustTurn`]
//!      when only a direction farther round fits), and the gripper must have room behind
//!      the port's mouth to start that straight piece (dom-proto's `insertion_approach`:
//!      [`Infeasible::NoRoomBehindPort`] when it would be outside the image or on an
//!      obstacle);
//! 5. **reach** — every grasp point at the start and at the target pose lies in its arm's
//!    reachable box ([`dom_proto::scenario::ArmSpec::workspace_box_m`]; by default the part of
//!    the base frame the image covers) ([`Infeasible::OutOfReach`]);
//! 6. **corridor and fit** — the pivot (`task.pivot`, else the first point target) has a
//!    way from its start to its target whose every point keeps half the object's *required
//!    gap* from every obstacle and wall, so that every gap on it is at least the required
//!    gap. The way is searched on a 2 px grid with exact clearances ([`super::corridor`]:
//!    deterministic and complete down to the grid; an RRT* could miss a narrow slot). The
//!    required gap is
//!    * for a sheet (it squeezes): max(2·c₁ + [`GAP_MARGIN_PX`],
//!      [`SHEET_MIN_GAP_FRACTION`] × its cross-section), the cross-section being the rest
//!      shape's extent across the straight line from the pivot's start to its target;
//!    * for a strip or cable (it goes lengthwise and does not squeeze across): 2·c₁ + its
//!      width.
//!
//!    No way keeping even [`super::corridor::MIN_CLEARANCE_PX`] is
//!    [`Infeasible::NoCorridor`]; ways through narrower gaps only are
//!    [`Infeasible::DoesNotFit`], naming the widest of their narrowest gaps;
//! 7. **reach along the way** — along the corridor path, every grasp point carried rigidly
//!    with the pivot (its rest offset, turned linearly to the target rotation) stays in its
//!    arm's reachable box ([`Infeasible::OutOfReach`] with [`ReachPhase::Path`]).
//!
//! [`check_feasible_with_margin`] adds a margin to every clearance of checks 2–4 and to the
//! required gap of check 6; the generator asks for [`super::GEN_MARGIN_PX`].

use super::corridor::{self, Corridor};
pub use dom_proto::scenario::derive::MAX_CLAMPED_TURN_DEG;
use dom_proto::scenario::derive::{rest_insertion, Insertion};
use dom_proto::scenario::{ArmName, FeatureSpec, ObjectKind, ObjectSpec, TaskSpec};
use dom_proto::{Point, Polygon, Scenario, Scene, Segment};

/// A sheet squeezes through a gap down to this fraction of its cross-section.
pub const SHEET_MIN_GAP_FRACTION: f64 = 0.6;
/// A gap for a sheet is at least 2·c₁ plus this, px.
pub const GAP_MARGIN_PX: f64 = 6.0;
/// Point targets farther than this from the best rigid move of the rest shape ask for a
/// deformation, px: the target pose is then checked at the points only.
pub const RIGID_FIT_TOLERANCE_PX: f64 = 10.0;
/// Step of the corridor path when the grasps are carried along it, px.
const PATH_REACH_STEP_PX: f64 = 10.0;

/// Which moment of the task a reach check is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReachPhase {
    Start,
    Target,
    Path,
}

impl std::fmt::Display for ReachPhase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ReachPhase::Start => "at the start",
            ReachPhase::Target => "at the target pose",
            ReachPhase::Path => "on the way to the target",
        })
    }
}

/// Why a task cannot work, with the numbers.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Infeasible {
    /// Not a valid closed-loop scenario.
    #[error("not a valid closed-loop task: {0}")]
    Invalid(String),
    /// The start pose touches or nearly touches an obstacle.
    #[error("{what} at the start is {clearance_px:.1} px from `{obstacle}`, less than the {required_px:.1} px required")]
    StartNotClear {
        what: String,
        obstacle: String,
        clearance_px: f64,
        required_px: f64,
    },
    /// A point target is too close to an obstacle.
    #[error("the target of `{point}` at [{}, {}] is {clearance_px:.1} px from `{obstacle}`, less than the {required_px:.1} px required (c₁)", at.x, at.y)]
    TargetNotClear {
        point: String,
        at: Point,
        obstacle: String,
        clearance_px: f64,
        required_px: f64,
    },
    /// The shape the object must take at the target is too close to an obstacle.
    #[error("the target pose ({pose}) is {clearance_px:.1} px from `{obstacle}`, less than the {required_px:.1} px required (c₁)")]
    TargetPoseNotClear {
        pose: String,
        obstacle: String,
        clearance_px: f64,
        required_px: f64,
    },
    /// A grasp point leaves its arm's reachable box.
    #[error("arm `{}` cannot reach its grasp point [{:.1}, {:.1}] {phase}", arm.as_str(), at.x, at.y)]
    OutOfReach {
        arm: ArmName,
        at: Point,
        phase: ReachPhase,
    },
    /// A cable's head must enter its target turned farther from the clamp's heading than
    /// the cable bends.
    #[error("the head `{point}` can only reach its target with the cable turned {turn_deg:.0}° from its heading at the grasp; a clamp that only translates turns a stiff cable by at most {max_deg:.0}° — grasp it heading into the port")]
    CableMustTurn {
        point: String,
        turn_deg: f64,
        max_deg: f64,
    },
    /// A cable's head fits its port, but its gripper has no room behind the port's mouth.
    #[error("the head `{point}` fits its port, but with it at the port's mouth its gripper, a grasp distance behind, lacks {shortfall_px:.1} px of room (outside the image or on an obstacle) in every direction the clamped cable can take")]
    NoRoomBehindPort { point: String, shortfall_px: f64 },
    /// No collision-free path for the pivot at all.
    #[error("no collision-free path for the pivot `{pivot}` from [{:.1}, {:.1}] to [{:.1}, {:.1}]: {detail}", from.x, from.y, to.x, to.y)]
    NoCorridor {
        pivot: String,
        from: Point,
        to: Point,
        detail: String,
    },
    /// Every path for the pivot goes through a gap the object does not fit through.
    #[error("the object does not fit: a cross-section of {cross_section_px:.1} px needs gaps of at least {required_gap_px:.1} px, and every way for `{pivot}` goes through a gap of {narrowest_gap_px:.1} px or less")]
    DoesNotFit {
        pivot: String,
        cross_section_px: f64,
        required_gap_px: f64,
        /// The widest way's narrowest gap (twice its smallest clearance), px.
        narrowest_gap_px: f64,
    },
    /// The generator threw a draw away itself (only in [`super::TaskGenError`]).
    #[error("draw rejected: {0}")]
    Draw(&'static str),
}

/// The checks of the module docs with the scenario's own thresholds.
pub fn check_feasible(s: &Scenario) -> Result<(), Infeasible> {
    check_feasible_with_margin(s, 0.0)
}

/// The checks of the module docs, every clearance and the required gap raised by
/// `margin_px` px.
pub fn check_feasible_with_margin(s: &Scenario, margin_px: f64) -> Result<(), Infeasible> {
    s.validate()
        .map_err(|e| Infeasible::Invalid(e.to_string()))?;
    let (obj, task) = s
        .closed_loop()
        .map_err(|e| Infeasible::Invalid(e.to_string()))?;
    let scene = s.scene();
    let c1 = s.constraints.do_obstacle_px + margin_px;
    check_start(s, &scene, obj, c1, margin_px)?;
    let targets = point_targets(obj, task);
    let point_req = c1 + centre_line_offset(obj);
    for t in &targets {
        let (d, name) = point_clearance(&scene, t.target);
        if d < point_req {
            return Err(Infeasible::TargetNotClear {
                point: t.id.clone(),
                at: t.target,
                obstacle: name,
                clearance_px: d,
                required_px: point_req,
            });
        }
    }
    let pose = RigidPose::fit(&targets);
    let grasp_targets =
        check_target_pose(s, &scene, obj, task, &targets, pose.as_ref(), margin_px)?;
    if let Some((point, Insertion::NoRoom { shortfall_px })) = rest_insertion(s) {
        return Err(Infeasible::NoRoomBehindPort {
            point,
            shortfall_px,
        });
    }
    for (arm, at) in obj.grasps.iter().map(|g| (g.arm, obj.rest_to_image(g.at))) {
        reach(s, arm, at, ReachPhase::Start)?;
    }
    for (arm, at) in grasp_targets {
        reach(s, arm, at, ReachPhase::Target)?;
    }
    let path = check_corridor(s, &scene, obj, task, &targets, margin_px)?;
    check_path_reach(s, obj, &path, pose.as_ref().map_or(0.0, |p| p.rot))
}

/// A point target: the feedback point's id, its start (rest) image position and its target.
pub(crate) struct Target {
    pub id: String,
    pub start: Point,
    pub target: Point,
}

pub(crate) fn point_targets(obj: &ObjectSpec, task: &TaskSpec) -> Vec<Target> {
    task.features
        .iter()
        .filter_map(|f| match f {
            FeatureSpec::Point { point, target } => obj.feedback_point(point).map(|fb| Target {
                id: point.clone(),
                start: obj.rest_to_image(fb.at),
                target: *target,
            }),
            _ => None,
        })
        .collect()
}

/// Half the width of a strip or cable (its material points lie on the centre line), 0 for a
/// sheet.
fn centre_line_offset(obj: &ObjectSpec) -> f64 {
    match obj.kind {
        ObjectKind::Sheet => 0.0,
        ObjectKind::Strip | ObjectKind::Cable => obj.size[1] / 2.0,
    }
}

/// The rigid move (rotation `rot` radians about `from`, then `from` → `to`) that best fits
/// the point targets.
pub(crate) struct RigidPose {
    pub rot: f64,
    pub from: Point,
    pub to: Point,
    /// Largest distance of a target from its moved start point, px.
    pub residual: f64,
}

impl RigidPose {
    pub(crate) fn fit(targets: &[Target]) -> Option<RigidPose> {
        if targets.is_empty() {
            return None;
        }
        let n = targets.len() as f64;
        let from = targets.iter().fold(Point::ZERO, |a, t| a + t.start) / n;
        let to = targets.iter().fold(Point::ZERO, |a, t| a + t.target) / n;
        let (mut sc, mut sd) = (0.0, 0.0);
        for t in targets {
            let (a, b) = (t.start - from, t.target - to);
            sc += a.cross(b);
            sd += a.dot(b);
        }
        let rot = if targets.len() >= 2 && (sc != 0.0 || sd != 0.0) {
            sc.atan2(sd)
        } else {
            0.0
        };
        let mut pose = RigidPose {
            rot,
            from,
            to,
            residual: 0.0,
        };
        pose.residual = targets
            .iter()
            .map(|t| pose.apply(t.start).dist(t.target))
            .fold(0.0, f64::max);
        Some(pose)
    }
    pub(crate) fn apply(&self, p: Point) -> Point {
        self.to + (p - self.from).rotated(self.rot)
    }
}

/// Distance from `p` to the nearest obstacle or wall, px, and its name.
pub(crate) fn point_clearance(scene: &Scene, p: Point) -> (f64, String) {
    let (d, i) = scene.clearance(p);
    (d, scene.obstacles()[i].name.clone())
}

/// Distance from a polygon to the nearest obstacle or wall, px, and its name.
pub(crate) fn polygon_clearance(scene: &Scene, poly: &Polygon) -> (f64, String) {
    scene
        .obstacles()
        .iter()
        .map(|o| (o.polygon.dist_to_polygon(poly), o.name.clone()))
        .fold((f64::INFINITY, String::new()), |a, b| {
            if b.0 < a.0 {
                b
            } else {
                a
            }
        })
}

/// Distance from a segment to the nearest obstacle or wall, px, and its name.
pub(crate) fn segment_clearance(scene: &Scene, s: &Segment) -> (f64, String) {
    scene
        .obstacles()
        .iter()
        .map(|o| (o.polygon.dist_to_segment(s), o.name.clone()))
        .fold((f64::INFINITY, String::new()), |a, b| {
            if b.0 < a.0 {
                b
            } else {
                a
            }
        })
}

/// The rest rectangle's corners in the image, mapped by `f`.
pub(crate) fn footprint(obj: &ObjectSpec, f: impl Fn(Point) -> Point) -> Vec<Point> {
    let [w, h] = obj.size;
    [
        Point::ZERO,
        Point::new(w, 0.0),
        Point::new(w, h),
        Point::new(0.0, h),
    ]
    .iter()
    .map(|&c| f(obj.rest_to_image(c)))
    .collect()
}

fn check_start(
    s: &Scenario,
    scene: &Scene,
    obj: &ObjectSpec,
    c1: f64,
    margin_px: f64,
) -> Result<(), Infeasible> {
    let rest = Polygon::new(footprint(obj, |p| p))
        .map_err(|e| Infeasible::Invalid(format!("the object's rest shape: {e}")))?;
    let (d, name) = polygon_clearance(scene, &rest);
    if d < c1 {
        return Err(Infeasible::StartNotClear {
            what: "the object's rest shape".into(),
            obstacle: name,
            clearance_px: d,
            required_px: c1,
        });
    }
    for g in &obj.grasps {
        let req = s.constraints.ee_obstacle_px + s.arm(g.arm).ee_radius_px + margin_px;
        let (d, name) = point_clearance(scene, obj.rest_to_image(g.at));
        if d < req {
            return Err(Infeasible::StartNotClear {
                what: format!("the grasp of arm `{}`", g.arm.as_str()),
                obstacle: name,
                clearance_px: d,
                required_px: req,
            });
        }
    }
    Ok(())
}

/// Check 4 of the module docs; returns the grasp points at the target pose (both bending
/// sides for a bent strip).
fn check_target_pose(
    s: &Scenario,
    scene: &Scene,
    obj: &ObjectSpec,
    task: &TaskSpec,
    targets: &[Target],
    pose: Option<&RigidPose>,
    margin_px: f64,
) -> Result<Vec<(ArmName, Point)>, Infeasible> {
    let Some(pose) = pose.filter(|p| p.residual <= RIGID_FIT_TOLERANCE_PX) else {
        return Ok(Vec::new());
    };
    let c1 = s.constraints.do_obstacle_px + margin_px;
    if let Some(bent) = bent_shapes(obj, task, targets, pose) {
        let req = c1 + obj.size[1] / 2.0;
        let mut grasps = Vec::new();
        for b in bent {
            for seg in &b.segments {
                let (d, name) = segment_clearance(scene, seg);
                if d < req {
                    return Err(Infeasible::TargetPoseNotClear {
                        pose: b.label.clone(),
                        obstacle: name,
                        clearance_px: d,
                        required_px: req,
                    });
                }
            }
            grasps.extend(b.grasps);
        }
        return Ok(grasps);
    }
    let rigid_grasps: Vec<(ArmName, Point)> = obj
        .grasps
        .iter()
        .map(|g| (g.arm, pose.apply(obj.rest_to_image(g.at))))
        .collect();
    if obj.kind == ObjectKind::Cable && targets.len() == 1 {
        return cable_approach(s, scene, obj, &targets[0], margin_px).map(|g| vec![g]);
    }
    let moved = Polygon::new(footprint(obj, |p| pose.apply(p)))
        .map_err(|e| Infeasible::Invalid(format!("the object's target shape: {e}")))?;
    let (d, name) = polygon_clearance(scene, &moved);
    if d < c1 {
        return Err(Infeasible::TargetPoseNotClear {
            pose: format!(
                "the rest shape moved onto the point targets, turned {:.1}°",
                pose.rot.to_degrees()
            ),
            obstacle: name,
            clearance_px: d,
            required_px: c1,
        });
    }
    Ok(rigid_grasps)
}

/// One candidate bent shape at the target.
struct Bent {
    label: String,
    segments: Vec<Segment>,
    grasps: Vec<(ArmName, Point)>,
}

/// The centre line bent at the vertex of the first angle term to its target, to both sides,
/// when the object is a strip or cable and the vertex has a point target.
fn bent_shapes(
    obj: &ObjectSpec,
    task: &TaskSpec,
    targets: &[Target],
    pose: &RigidPose,
) -> Option<Vec<Bent>> {
    if obj.kind == ObjectKind::Sheet {
        return None;
    }
    let (vertex, alpha) = task.features.iter().find_map(|f| match f {
        FeatureSpec::Angle {
            vertex, target_deg, ..
        } => Some((vertex, *target_deg)),
        _ => None,
    })?;
    let v_target = targets.iter().find(|t| &t.id == vertex)?.target;
    let xv = obj.feedback_point(vertex)?.at.x;
    let len = obj.size[0];
    let beta = (180.0 - alpha).to_radians() / 2.0;
    let phi = obj.rotation_deg.to_radians() + pose.rot;
    let mut out = Vec::new();
    for side in [1.0, -1.0] {
        // rest-frame directions of the two legs from the vertex (see the module docs)
        let d_left = Point::new(-1.0, 0.0).rotated(side * beta);
        let d_right = Point::new(1.0, 0.0).rotated(-side * beta);
        let place = |x: f64| -> Point {
            let d = if x < xv { d_left } else { d_right };
            v_target + (d * (x - xv).abs()).rotated(phi)
        };
        out.push(Bent {
            label: format!(
                "the centre line bent to {alpha:.0}° at `{vertex}`, legs turned to the {} side",
                if side > 0.0 { "one" } else { "other" }
            ),
            segments: vec![
                Segment::new(v_target, place(0.0)),
                Segment::new(v_target, place(len)),
            ],
            grasps: obj.grasps.iter().map(|g| (g.arm, place(g.at.x))).collect(),
        });
    }
    Some(out)
}

/// A cable head pushed into a port: the piece from the target back to the nearest grasp must
/// lie straight in a direction within ±[`MAX_CLAMPED_TURN_DEG`] of the one it has at the
/// start (the clamp keeps the cable's heading), clear by c₁ plus half the width, with the
/// end-effector clear by c₂ plus its radius. Returns that grasp's position at the target.
///
/// Fails with [`Infeasible::CableMustTurn`] when only a direction farther round fits, and
/// with [`Infeasible::TargetPoseNotClear`] when none does.
fn cable_approach(
    s: &Scenario,
    scene: &Scene,
    obj: &ObjectSpec,
    t: &Target,
    margin_px: f64,
) -> Result<(ArmName, Point), Infeasible> {
    let head = obj.feedback_point(&t.id).map_or(Point::ZERO, |f| f.at);
    let Some(g) = obj
        .grasps
        .iter()
        .min_by(|a, b| (a.at.x - head.x).abs().total_cmp(&(b.at.x - head.x).abs()))
    else {
        return Err(Infeasible::Invalid("the cable has no grasp".into()));
    };
    let reach_len = (g.at.x - head.x).abs();
    let back = (obj.rest_to_image(g.at) - obj.rest_to_image(head))
        .normalized()
        .unwrap_or(Point::new(-1.0, 0.0));
    let seg_req = s.constraints.do_obstacle_px + margin_px + obj.size[1] / 2.0;
    let ee_req = s.constraints.ee_obstacle_px + s.arm(g.arm).ee_radius_px + margin_px;
    // the worse of the two shortfalls, as a clearance against seg_req, with its obstacle
    let shortfall = |end: Point| -> (f64, String) {
        let (d_seg, n_seg) = segment_clearance(scene, &Segment::new(t.target, end));
        let (d_ee, n_ee) = point_clearance(scene, end);
        if d_seg - seg_req < d_ee - ee_req {
            (d_seg, n_seg)
        } else {
            (d_ee + seg_req - ee_req, n_ee)
        }
    };
    let end_at = |turn_deg: f64| t.target + back.rotated(turn_deg.to_radians()) * reach_len;
    // turns by the smallest angle first: 0, 1, −1, 2, −2, … 180
    let turns = (0..=360).map(|k| if k % 2 == 0 { k / 2 } else { -(k + 1) / 2 });
    let mut best = (f64::NEG_INFINITY, String::new());
    for k in turns.map(f64::from) {
        let (d, name) = shortfall(end_at(k));
        if d >= seg_req {
            if k.abs() <= MAX_CLAMPED_TURN_DEG {
                return Ok((g.arm, end_at(k)));
            }
            return Err(Infeasible::CableMustTurn {
                point: t.id.clone(),
                turn_deg: k.abs(),
                max_deg: MAX_CLAMPED_TURN_DEG,
            });
        }
        if d > best.0 {
            best = (d, name);
        }
    }
    Err(Infeasible::TargetPoseNotClear {
        pose: format!(
            "{reach_len:.0} px of cable straight from the target of `{}` back to the grasp, in the best of 360 directions",
            t.id
        ),
        obstacle: best.1,
        clearance_px: best.0,
        required_px: seg_req,
    })
}

fn reach(s: &Scenario, arm: ArmName, at: Point, phase: ReachPhase) -> Result<(), Infeasible> {
    let spec = s.arm(arm);
    let [lo, hi] = spec.workspace_box_m(&s.workspace);
    let b = spec.image_to_base(at, s.workspace.px_per_m);
    let eps = 1e-9;
    if (0..2).all(|k| b[k] >= lo[k] - eps && b[k] <= hi[k] + eps) {
        Ok(())
    } else {
        Err(Infeasible::OutOfReach { arm, at, phase })
    }
}

/// The gap the object needs (module docs, check 6) and its cross-section, px.
pub(crate) fn required_gap_for(
    s: &Scenario,
    obj: &ObjectSpec,
    from: Point,
    to: Point,
) -> (f64, f64) {
    let c1 = s.constraints.do_obstacle_px;
    match obj.kind {
        ObjectKind::Sheet => {
            let n = (to - from)
                .normalized()
                .unwrap_or(Point::new(1.0, 0.0))
                .perp();
            let proj: Vec<f64> = footprint(obj, |p| p).iter().map(|p| p.dot(n)).collect();
            let lo = proj.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = proj.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let cross = hi - lo;
            (
                (2.0 * c1 + GAP_MARGIN_PX).max(SHEET_MIN_GAP_FRACTION * cross),
                cross,
            )
        }
        ObjectKind::Strip | ObjectKind::Cable => (2.0 * c1 + obj.size[1], obj.size[1]),
    }
}

/// Check 6 of the module docs; returns the corridor path.
fn check_corridor(
    s: &Scenario,
    scene: &Scene,
    obj: &ObjectSpec,
    task: &TaskSpec,
    targets: &[Target],
    margin_px: f64,
) -> Result<Vec<Point>, Infeasible> {
    let pivot = task
        .pivot
        .as_deref()
        .and_then(|p| targets.iter().find(|t| t.id == p))
        .or(targets.first())
        .ok_or_else(|| Infeasible::Invalid("the task has no point target".into()))?;
    let (gap, cross) = required_gap_for(s, obj, pivot.start, pivot.target);
    let gap = gap + margin_px;
    match corridor::search(scene, pivot.start, pivot.target, gap / 2.0) {
        Corridor::Found(points) => Ok(points),
        Corridor::TooNarrow { bottleneck_px } => Err(Infeasible::DoesNotFit {
            pivot: pivot.id.clone(),
            cross_section_px: cross,
            required_gap_px: gap,
            narrowest_gap_px: 2.0 * bottleneck_px,
        }),
        Corridor::None => Err(Infeasible::NoCorridor {
            pivot: pivot.id.clone(),
            from: pivot.start,
            to: pivot.target,
            detail: format!(
                "no way keeps even {} px from the obstacles",
                corridor::MIN_CLEARANCE_PX
            ),
        }),
    }
}

fn check_path_reach(
    s: &Scenario,
    obj: &ObjectSpec,
    path: &[Point],
    rot: f64,
) -> Result<(), Infeasible> {
    let Some(&start) = path.first() else {
        return Ok(());
    };
    let total: f64 = path
        .windows(2)
        .map(|w| w[0].dist(w[1]))
        .sum::<f64>()
        .max(1e-9);
    let mut along = 0.0;
    let mut since = f64::INFINITY;
    for (k, &p) in path.iter().enumerate() {
        let step = if k == 0 { 0.0 } else { p.dist(path[k - 1]) };
        along += step;
        since += step;
        if since < PATH_REACH_STEP_PX && k + 1 < path.len() {
            continue;
        }
        since = 0.0;
        let turn = rot * (along / total).min(1.0);
        for g in &obj.grasps {
            let offset = obj.rest_to_image(g.at) - start;
            reach(s, g.arm, p + offset.rotated(turn), ReachPhase::Path)?;
        }
    }
    Ok(())
}
