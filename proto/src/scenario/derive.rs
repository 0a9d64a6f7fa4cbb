//! Planner parameters that follow from the scene, the object and the task.
//!
//! A scenario carries the scene, the object's physics and the task; the algorithm's
//! parameters that depend on them are derived here, once, for every pipeline that plans a
//! task (`dom plan` and regulation's planning). A value the scenario sets in `[planner]` is
//! an override and is kept as it is.
//!
//! | parameter | derived from |
//! |---|---|
//! | `clearance_px` (δ of §III-A) | k_δ · d(s_p, C) as in the paper, capped at the clearance of the pivot's start and target (less [`ENDPOINT_CLEARANCE_MARGIN_PX`]), so that both lie in the δ-interior (a cable's head that must end in a 16 px slot) |
//! | `eps_open_px` (ε̄_P of eq. 11, the cap of f_P) | the object's narrowest rest extent plus c₁'s threshold on both sides ([`open_passage_px`]): a passage that wide lets the object through uncompressed with c₁ met, so a wider one risks nothing more and only length decides |
//! | `passage_exit_run_px` | the length of object that trails the pivot in the direction of travel, plus [`EXIT_RUN_MARGIN_PX`] ([`trailing_length_px`]) |
//! | `min_passage_px` (f̲_P of eq. 11) | the narrowest gap the object can be brought through ([`min_passable_width_px`]): a path through a narrower passage costs Len/ε̲_P |
//! | `reposition_clearance_px` (δ̲ of eq. 20) | at least c₂'s threshold plus [`REPOSITION_EE_MARGIN_PX`]: the feedback points next to the grasps pass a passage together with their end-effectors, which must keep c₂'s distance |
//! | the clearance of transfer assumption 1's pivot path ([`assumption_clearance_px`]) | δ_p (eq. 16) and at least the δ of the pivot's own plan: δ_p knows only the feedback points, the body around the pivot needs δ |
//! | the carried end-effectors' clearance ([`carried_clearance_px`]) | c₂'s activation distance ([`c2_activation_px`]) plus [`CARRY_MARGIN_PX`]: the pivot path keeps every grasp, carried rigidly with the pivot, where c₂ does not act, so that c₂ never stands against the path it is asked to track |
//!
//! When no pivot path exists in the derived δ-interior, [`clearance_fallbacks`] gives the
//! smaller δ to try next: a sheet is squeezed through a gap narrower than twice the δ its
//! pivot was given (squeeze-sheet: 1.2 · 40 px = 48 px against an 80 px gap, planned at 24).

use super::{
    Constraints, ControlParams, ObjectKind, ObjectSpec, PlannerParams, BARE_PIVOT_CLEARANCE_PX,
};
use crate::geom::Point;
use crate::scene::Scene;

/// The pivot's start and target keep at least this much of their own clearance inside the
/// δ-interior: δ ≤ clearance − this, px.
pub const ENDPOINT_CLEARANCE_MARGIN_PX: f64 = 0.5;

/// The exit run goes this far beyond the object's trailing end, px.
pub const EXIT_RUN_MARGIN_PX: f64 = 10.0;

/// δ̲ is at least c₂'s threshold plus this, px.
pub const REPOSITION_EE_MARGIN_PX: f64 = 10.0;

/// f̲_P when neither the scenario nor an object sets it, px.
pub const DEFAULT_MIN_PASSAGE_PX: f64 = 10.0;

/// A sheet gathered across its width passes a gap this fraction of its narrowest rest
/// extent: cloth is soft in compression and bunches up.
pub const SHEET_MIN_WIDTH_FRACTION: f64 = 0.3;

/// δ̲ when neither the scenario nor c₂ asks for more, px.
pub const DEFAULT_REPOSITION_CLEARANCE_PX: f64 = 5.0;

/// A carried end-effector keeps this much beyond c₂'s activation distance, px.
pub const CARRY_MARGIN_PX: f64 = 2.0;

/// The distance from an obstacle at which c₂ starts acting on an end-effector, px: its
/// threshold `ee_obstacle_px` plus one control period at the top end-effector speed (the
/// arm must be stopped before it crosses the threshold within a step).
pub fn c2_activation_px(constraints: &Constraints, control: &ControlParams) -> f64 {
    constraints.ee_obstacle_px + control.max_ee_speed_px_s / control.rate_hz
}

/// The clearance a pivot path keeps for the end-effectors it carries, px:
/// [`c2_activation_px`] plus [`CARRY_MARGIN_PX`].
pub fn carried_clearance_px(constraints: &Constraints, control: &ControlParams) -> f64 {
    c2_activation_px(constraints, control) + CARRY_MARGIN_PX
}

/// The end-effector at `ee` (image px) carried with a pivot now at `pivot`, keeping
/// [`carried_clearance_px`], when exactly one arm grasps.
///
/// One grasp cannot turn the object, so its end-effector goes where the pivot goes, at a
/// fixed offset (to first order). Two grasps turn the object with them and close in on each
/// other through a gap, which no fixed offset describes: their end-effectors are left to the
/// path set (repositioning keeps δ̲ for the points next to them) and to c₂. `None` for
/// those, and without end-effectors.
///
/// `None` too when `planner` has [`Departure::CarriedGrasp`] off.
pub fn carried_grasps(
    pivot: Point,
    ee: &[Point],
    planner: &PlannerParams,
    constraints: &Constraints,
    control: &ControlParams,
) -> Option<crate::msg::CarriedPoints> {
    let on = planner.on(super::Departure::CarriedGrasp);
    (on && ee.len() == 1).then(|| crate::msg::CarriedPoints {
        offsets: ee.iter().map(|&e| e - pivot).collect(),
        clearance_px: carried_clearance_px(constraints, control),
        free_near_goal_px: 0.0,
    })
}

/// What to carry in the pivot plans a planning pipeline tries, in order, until one gives a
/// path: `carried` all the way; then `carried` up to the grasp's distance from the target
/// (`free_near_goal_px`: near its target the object takes the target's shape, not the
/// start's — a cable turns into its port — so a grasp that cannot reach the target at its
/// start offset may still be carried up to there); then nothing.
pub fn carry_ladder(
    carried: Option<crate::msg::CarriedPoints>,
) -> Vec<Option<crate::msg::CarriedPoints>> {
    let Some(full) = carried else {
        return vec![None];
    };
    let reach = full.offsets.iter().map(|o| o.norm()).fold(0.0, f64::max);
    let near_goal = crate::msg::CarriedPoints {
        free_near_goal_px: reach,
        ..full.clone()
    };
    vec![Some(full), Some(near_goal), None]
}

/// What a task's derived parameters depend on: the scene, the object, the constraints and
/// where the pivot starts and must end, in image space (px).
#[derive(Clone, Copy, Debug)]
pub struct TaskGeometry<'a> {
    pub scene: &'a Scene,
    pub object: &'a ObjectSpec,
    pub constraints: &'a Constraints,
    /// The pivot's material point in the object's rest frame, px.
    pub pivot_rest: Point,
    /// The pivot now (s₀,p), px.
    pub start: Point,
    /// The pivot's target (s_d,p), px.
    pub goal: Point,
}

/// The object's four rest-shape corners, in its rest frame, px.
fn rest_corners(object: &ObjectSpec) -> [Point; 4] {
    let [w, h] = object.size;
    [
        Point::new(0.0, 0.0),
        Point::new(w, 0.0),
        Point::new(w, h),
        Point::new(0.0, h),
    ]
}

/// The narrowest passage that counts as open for this object, px: its narrowest rest
/// extent plus c₁'s threshold on each side.
pub fn open_passage_px(object: &ObjectSpec, constraints: &Constraints) -> f64 {
    let [w, h] = object.size;
    w.min(h) + 2.0 * constraints.do_obstacle_px
}

/// The narrowest gap the object can be brought through, px: a strip or a cable keeps its
/// width (it bends, it does not compress across); a sheet gathers to
/// [`SHEET_MIN_WIDTH_FRACTION`] of its narrowest rest extent.
pub fn min_passable_width_px(object: &ObjectSpec) -> f64 {
    let [w, h] = object.size;
    match object.kind {
        ObjectKind::Sheet => SHEET_MIN_WIDTH_FRACTION * w.min(h),
        ObjectKind::Strip | ObjectKind::Cable => w.min(h),
    }
}

/// The length of object that trails the pivot when it moves from `start` towards `goal`,
/// px: the farthest rest-shape corner behind the pivot along the direction of travel
/// (turned into the rest frame by the object's rest rotation). 0 when start and goal
/// coincide.
pub fn trailing_length_px(g: &TaskGeometry) -> f64 {
    let d = g.goal - g.start;
    let n = d.norm();
    if !(n > 0.0 && n.is_finite()) {
        return 0.0;
    }
    let u = (d * (1.0 / n)).rotated(-g.object.rotation_deg.to_radians());
    rest_corners(g.object)
        .iter()
        .map(|&c| (g.pivot_rest - c).dot(u))
        .fold(0.0, f64::max)
}

/// δ derived for the pivot (module table), px; never below [`BARE_PIVOT_CLEARANCE_PX`]
/// unless an endpoint's own clearance is smaller still.
pub fn pivot_clearance_px(params: &PlannerParams, g: &TaskGeometry) -> f64 {
    let paper = params.k_delta * g.object.rest_boundary_distance(g.pivot_rest);
    let ends = g
        .scene
        .clearance(g.start)
        .0
        .min(g.scene.clearance(g.goal).0)
        - ENDPOINT_CLEARANCE_MARGIN_PX;
    let floor = BARE_PIVOT_CLEARANCE_PX.min(ends.max(0.0));
    paper.min(ends).max(floor)
}

/// The planner parameters for a task: every field the scenario left unset derived from `g`
/// (module table); fields it set are kept.
pub fn derive_planner_params(params: &PlannerParams, g: &TaskGeometry) -> PlannerParams {
    let mut p = params.clone();
    if p.clearance_px.is_none() {
        p.clearance_px = Some(pivot_clearance_px(params, g));
    }
    if p.min_passage_px.is_none() {
        p.min_passage_px = Some(min_passable_width_px(g.object));
    }
    if p.eps_open_px.is_none() {
        p.eps_open_px = Some(open_passage_px(g.object, g.constraints));
    }
    if p.passage_exit_run_px.is_none() {
        p.passage_exit_run_px = Some(trailing_length_px(g) + EXIT_RUN_MARGIN_PX);
    }
    let ee_floor = g.constraints.ee_obstacle_px + REPOSITION_EE_MARGIN_PX;
    p.reposition_clearance_px = Some(
        p.reposition_clearance_px
            .unwrap_or(DEFAULT_REPOSITION_CLEARANCE_PX)
            .max(ee_floor),
    );
    p
}

/// The clearance of the pivot path planned for transfer assumption 1 (§IV-A), px: δ_p
/// (eq. 16, `delta_p`) and at least the δ the pivot's own plan was made with (`delta`).
///
/// When the assumptions hold, the forward transfer follows this path instead of the
/// passage-aware σ_p. δ_p only measures how far the other feedback points lie from the
/// pivot, so with one feedback point it is 0 and the path would graze every obstacle,
/// while the object's body around the pivot (which δ keeps clear, k_δ · d(s_p, C)) is
/// dragged across them: a sheet's trailing part cut the inside of a turn and was caught
/// there. [`Departure::AssumptionKeepsDelta`](super::Departure::AssumptionKeepsDelta) off:
/// `delta_p` alone, the paper's.
pub fn assumption_clearance_px(planner: &PlannerParams, delta_p: f64, delta: f64) -> f64 {
    if planner.on(super::Departure::AssumptionKeepsDelta) {
        delta_p.max(delta)
    } else {
        delta_p
    }
}

/// The δ to try, in order, when no pivot path exists in the δ-interior: `delta`, then
/// halved while it stays above [`BARE_PIVOT_CLEARANCE_PX`], then that floor (a compressible
/// object can be squeezed through a gap narrower than the δ its pivot was given).
pub fn clearance_fallbacks(delta: f64) -> Vec<f64> {
    let mut out = vec![delta];
    let mut d = delta / 2.0;
    while d > BARE_PIVOT_CLEARANCE_PX {
        out.push(d);
        d /= 2.0;
    }
    if delta > BARE_PIVOT_CLEARANCE_PX {
        out.push(BARE_PIVOT_CLEARANCE_PX);
    }
    out
}

/// How far a cable's head can be turned from the heading it has at its grasp, deg.
///
/// The gripper clamps the cable (every node within its radius follows it rigidly) and the
/// arm only translates, so the cable keeps its heading at the grasp; its head turns only as
/// far as the piece between the grasp and the head bends, pressed against a port's jaws.
/// Measured on 20 generated cable-slot tasks (`dom suite --generated 20 --family cable-slot`,
/// ports drawn up to 45° off): every port entered 32° or less off the clamp's heading was
/// reached (17 of 17 feasible draws), none at 38–39° (3 of 3: the fine phase ends 7–8 px
/// short of the target, the bent piece pressed against a jaw).
pub const MAX_CLAMPED_TURN_DEG: f64 = 35.0;

/// How a task's pivot must arrive at its target ([`insertion_approach`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Insertion {
    /// Not a clamped cable pushed into something, or its head already on the last stretch:
    /// the pivot path may end however the planner finds.
    Free,
    /// The last stretch, as an offset from the target, px: the pivot reaches
    /// `target + offset` and goes from there straight to the target.
    Along(Point),
    /// No direction within [`MAX_CLAMPED_TURN_DEG`] of the clamp's heading is free: the task
    /// cannot work with this grasp. `clearance_px` is the best direction's shortfall (< 0).
    Blocked { clearance_px: f64 },
    /// The cable fits in the port along some direction within [`MAX_CLAMPED_TURN_DEG`], but
    /// along none of them has the gripper room behind the port's mouth to start the last
    /// stretch (it would be outside the image or on an obstacle): `shortfall_px` (> 0) is
    /// how much room the best of them lacks.
    NoRoom { shortfall_px: f64 },
}

/// How a clamped cable's head must go into a port ([`Insertion`]).
///
/// A cable grasped once, whose only point target is the pivot `g.goal`, and whose target
/// is closer to an obstacle than the grasp is to the head (the head goes into something):
/// the head can only go in along the clamp's heading (`g.start` − `grasp`, now), turned by
/// at most [`MAX_CLAMPED_TURN_DEG`]. Of the directions that close to it, every degree, the
/// one whose straight piece of cable from the target back by the grasp distance keeps the
/// most clearance (c₁ for the piece, c₂ plus `ee_radius_px` for the grasp at its end,
/// counted up to c₁: beyond that a smaller turn wins) gives the stretch, one grasp distance
/// long, among the directions that leave the gripper room behind it ([`gripper_room`]);
/// [`Insertion::Blocked`] when none is free, [`Insertion::NoRoom`] when the free ones leave
/// the gripper none. [`Insertion::Free`] for every other task, and when the head already
/// lies on the stretch (a restart inside the port).
pub fn insertion_approach(
    g: &TaskGeometry,
    point_targets: usize,
    grasp: Point,
    ee_radius_px: f64,
) -> Insertion {
    let reach = g.start.dist(grasp);
    let half_width = g.object.size[1] / 2.0;
    let confined = g.scene.clearance(g.goal).0 - half_width < reach;
    let one_grasp = g.object.arms().len() == 1;
    let back = (grasp - g.start).normalized();
    let (true, true, true, true, Some(back)) = (
        g.object.kind == ObjectKind::Cable,
        point_targets == 1,
        one_grasp,
        confined,
        back,
    ) else {
        return Insertion::Free;
    };
    let c1 = g.constraints.do_obstacle_px;
    let pose = |a: Point| {
        let end = g.goal + a * reach;
        let piece = g
            .scene
            .segment_clearance(&crate::geom::Segment::new(g.goal, end));
        let ee = g.scene.clearance(end).0 - ee_radius_px - g.constraints.ee_obstacle_px;
        (piece - half_width).min(ee).min(c1)
    };
    let max = MAX_CLAMPED_TURN_DEG.round() as i32;
    let turns = (0..=2 * max).map(|k| if k % 2 == 0 { k / 2 } else { -(k + 1) / 2 });
    let scored: Vec<(f64, f64, Point)> = turns
        .map(|k| back.rotated(f64::from(k).to_radians()))
        .map(|a| {
            let p = pose(a);
            let room = if p > 0.0 {
                gripper_room(g, a, reach, grasp - g.start, ee_radius_px)
            } else {
                f64::NEG_INFINITY
            };
            (p, room, a)
        })
        .collect();
    let first_best = |key: &dyn Fn(&(f64, f64, Point)) -> f64| {
        scored.iter().fold((f64::NEG_INFINITY, back), |b, c| {
            if key(c) > b.0 {
                (key(c), c.2)
            } else {
                b
            }
        })
    };
    // the most clearance among the directions that leave the gripper room
    let (best, a) = first_best(&|&(p, room, _)| if room > 0.0 { p } else { f64::NEG_INFINITY });
    let approach = a * reach;
    let stretch = crate::geom::Segment::new(g.goal, g.goal + approach);
    if stretch.dist_to_point(g.start) < half_width.max(c1) {
        return Insertion::Free;
    }
    if best > 0.0 {
        return Insertion::Along(approach);
    }
    let (posed, _) = first_best(&|&(p, _, _)| p);
    if posed > 0.0 {
        let (room, _) = first_best(&|&(_, room, _)| room);
        Insertion::NoRoom {
            shortfall_px: -room,
        }
    } else {
        Insertion::Blocked {
            clearance_px: posed,
        }
    }
}

/// Step of the scans along a port's axis of [`gripper_room`], px.
pub const PORT_SCAN_PX: f64 = 2.0;

/// How far the head must be from its target along unit direction `a` (out of the port) to
/// be past the port's mouth, px: the first point on the axis, every [`PORT_SCAN_PX`] up to
/// `reach`, whose perpendicular is clear on one side at least for twice the target's
/// clearance plus c₁ (inside the port both sides meet a jaw within the port's width).
/// `None` when the port is deeper than `reach`.
fn port_depth(g: &TaskGeometry, a: Point, reach: f64) -> Option<f64> {
    let side = 2.0 * g.scene.clearance(g.goal).0 + g.constraints.do_obstacle_px;
    let steps = (reach / PORT_SCAN_PX).ceil() as usize;
    (0..=steps)
        .map(|k| (k as f64 * PORT_SCAN_PX).min(reach))
        .find(|&d| {
            let p = g.goal + a * d;
            [a.perp(), -a.perp()].iter().any(|&n| {
                g.scene
                    .segment_free(&crate::geom::Segment::new(p, p + n * side), 0.0)
            })
        })
}

/// The room the gripper has when the head starts its last stretch along unit direction
/// `a`, px: with the head anywhere from the port's mouth ([`port_depth`]) out to `reach`,
/// the gripper at `offset` from it (the clamp keeps the cable's heading, so the grasp stays
/// where it is from the head at the start, as the planner carries it), the best of its
/// clearance less `ee_radius_px` and c₂ (negative: too close to an obstacle; minus its
/// distance out when it would be outside the image). Negative infinity when the port is
/// deeper than `reach`.
fn gripper_room(g: &TaskGeometry, a: Point, reach: f64, offset: Point, ee_radius_px: f64) -> f64 {
    let Some(depth) = port_depth(g, a, reach) else {
        return f64::NEG_INFINITY;
    };
    let need = ee_radius_px + g.constraints.ee_obstacle_px;
    let (w, h) = (g.scene.width, g.scene.height);
    let steps = ((reach - depth) / PORT_SCAN_PX).ceil() as usize;
    (0..=steps)
        .map(|k| (depth + k as f64 * PORT_SCAN_PX).min(reach))
        .map(|d| {
            let ee = g.goal + a * d + offset;
            let outside = (-ee.x).max(ee.x - w).max(-ee.y).max(ee.y - h);
            if outside > 0.0 {
                -outside - need
            } else {
                g.scene.clearance(ee).0 - need
            }
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// [`insertion_approach`] for scenario `s`'s task, its one grasping end-effector at `ee`
/// (image px); [`Insertion::Free`] with more or fewer end-effectors, and when `s.planner`
/// has [`super::Departure::InsertionApproach`] off.
pub fn task_insertion(s: &super::Scenario, g: &TaskGeometry, ee: &[Point]) -> Insertion {
    let ([grasp], Some(task), Some(&arm)) = (ee, s.task.as_ref(), g.object.arms().first()) else {
        return Insertion::Free;
    };
    if !s.planner.on(super::Departure::InsertionApproach) {
        return Insertion::Free;
    }
    let point_targets = task
        .features
        .iter()
        .filter(|f| matches!(f, super::FeatureSpec::Point { .. }))
        .count();
    insertion_approach(g, point_targets, *grasp, s.arm(arm).ee_radius_px)
}

/// [`task_insertion`] for scenario `s` at rest: its pivot (the task's, else its first point
/// target) from its rest place to its target, the grasps at rest. `None` without a
/// closed-loop task or a pivot with a point target; else the pivot's id and the verdict.
pub fn rest_insertion(s: &super::Scenario) -> Option<(String, Insertion)> {
    let (object, task) = s.closed_loop().ok()?;
    let point_target = |id: &str| {
        task.features.iter().find_map(|f| match f {
            super::FeatureSpec::Point { point, target } if point == id => Some(*target),
            _ => None,
        })
    };
    let pivot = task.pivot.clone().or_else(|| {
        task.features.iter().find_map(|f| match f {
            super::FeatureSpec::Point { point, .. } => Some(point.clone()),
            _ => None,
        })
    })?;
    let rest = object.feedback_point(&pivot)?.at;
    let goal = point_target(&pivot)?;
    let scene = s.scene();
    let g = TaskGeometry {
        scene: &scene,
        object,
        constraints: &s.constraints,
        pivot_rest: rest,
        start: object.rest_to_image(rest),
        goal,
    };
    let ee: Vec<Point> = object
        .grasps
        .iter()
        .map(|g| object.rest_to_image(g.at))
        .collect();
    Some((pivot, task_insertion(s, &g, &ee)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn squeeze() -> Scenario {
        Scenario::from_toml_str(
            r#"
name = "t"
[workspace]
width = 640
height = 480
[[obstacles]]
name = "upper"
polygon = [[300, 0], [340, 0], [340, 200], [300, 200]]
[[obstacles]]
name = "lower"
polygon = [[300, 280], [340, 280], [340, 480], [300, 480]]
[object]
kind = "sheet"
origin = [150, 180]
size = [80, 120]
[[object.grasps]]
arm = "left"
at = [80, 10]
[[object.feedback]]
id = "c"
at = [40, 60]
[task]
features = [{ kind = "point", point = "c", target = [470, 240] }]
"#,
        )
        .unwrap()
    }

    fn geometry<'a>(s: &'a Scenario, scene: &'a Scene) -> TaskGeometry<'a> {
        let o = s.object.as_ref().unwrap();
        TaskGeometry {
            scene,
            object: o,
            constraints: &s.constraints,
            pivot_rest: Point::new(40.0, 60.0),
            start: o.rest_to_image(Point::new(40.0, 60.0)),
            goal: Point::new(470.0, 240.0),
        }
    }

    #[test]
    fn delta_is_the_papers_capped_by_the_endpoints() {
        let s = squeeze();
        let scene = s.scene();
        let g = geometry(&s, &scene);
        // k_δ · d(s_p, C) = 1.2 · 40 px
        let d = pivot_clearance_px(&s.planner, &g);
        assert!((d - 48.0).abs() < 1e-9, "{d}");
        // a target 6 px from an obstacle lies in the δ-interior
        let g2 = TaskGeometry {
            goal: Point::new(294.0, 100.0),
            ..g
        };
        assert!((pivot_clearance_px(&s.planner, &g2) - 5.5).abs() < 1e-9);
    }

    #[test]
    fn overrides_are_kept_and_unset_fields_derived() {
        let s = squeeze();
        let scene = s.scene();
        let g = geometry(&s, &scene);
        let p = derive_planner_params(&s.planner, &g);
        // 80 px sheet + 2 · 15 px
        assert_eq!(p.eps_open_px, Some(110.0));
        // the pivot is 40 px from the sheet's trailing edge, moving right
        let run = p.passage_exit_run_px.unwrap();
        assert!((run - (40.0 + EXIT_RUN_MARGIN_PX)).abs() < 1.0, "{run}");
        assert_eq!(p.reposition_clearance_px, Some(20.0));
        let mut user = s.planner.clone();
        user.clearance_px = Some(3.0);
        user.passage_exit_run_px = Some(0.0);
        user.reposition_clearance_px = Some(30.0);
        let p = derive_planner_params(&user, &g);
        assert_eq!(p.clearance_px, Some(3.0));
        assert_eq!(p.passage_exit_run_px, Some(0.0));
        assert_eq!(p.reposition_clearance_px, Some(30.0));
    }

    #[test]
    fn the_assumption_path_keeps_the_larger_of_delta_p_and_delta_unless_switched_off() {
        let mut p = PlannerParams::default();
        // one feedback point: δ_p = 0, the pivot's δ stays
        assert_eq!(assumption_clearance_px(&p, 0.0, 33.4), 33.4);
        // feedback points far apart: δ_p is the larger
        assert_eq!(assumption_clearance_px(&p, 70.0, 33.4), 70.0);
        p.off.push(super::super::Departure::AssumptionKeepsDelta);
        assert_eq!(assumption_clearance_px(&p, 0.0, 33.4), 0.0);
        assert_eq!(assumption_clearance_px(&p, 70.0, 33.4), 70.0);
    }

    #[test]
    fn trailing_length_follows_the_direction_of_travel() {
        let s = squeeze();
        let scene = s.scene();
        let mut g = geometry(&s, &scene);
        g.goal = g.start + Point::new(0.0, 100.0); // downwards: 60 px of sheet above
        assert!((trailing_length_px(&g) - 60.0).abs() < 1e-9);
        g.goal = g.start;
        assert_eq!(trailing_length_px(&g), 0.0);
    }

    #[test]
    fn fallbacks_halve_down_to_the_floor() {
        assert_eq!(clearance_fallbacks(20.0), vec![20.0, 10.0, 5.0, 2.5, 2.0]);
        assert_eq!(clearance_fallbacks(1.0), vec![1.0]);
    }

    /// A 200 px cable along +x, its grasp 55 px behind its head (at [235, 223]), and a port
    /// at [450, 240], two 16 px-apart jaws 60 px deep plus a back wall, its mouth facing
    /// `opening_deg` (0: +x).
    fn cable_and_port(opening_deg: f64) -> Scenario {
        cable_and_port_with(opening_deg, "")
    }

    /// [`cable_and_port`] with `extra` (TOML `[[obstacles]]` tables) added.
    fn cable_and_port_with(opening_deg: f64, extra: &str) -> Scenario {
        let c = Point::new(450.0, 240.0);
        let at = |x: f64, y: f64| c + Point::new(x, y).rotated(opening_deg.to_radians());
        let rect = |name: &str, x0: f64, x1: f64, y0: f64, y1: f64| {
            let p = [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
                .map(|[x, y]| at(x, y))
                .map(|p| format!("[{:.2}, {:.2}]", p.x, p.y))
                .join(", ");
            format!("[[obstacles]]\nname = \"{name}\"\npolygon = [{p}]\n")
        };
        let obstacles = [
            rect("jaw_a", -30.0, 30.0, 8.0, 28.0),
            rect("jaw_b", -30.0, 30.0, -28.0, -8.0),
            rect("back", -50.0, -30.0, -28.0, 28.0),
        ]
        .concat();
        Scenario::from_toml_str(&format!(
            r#"
name = "port"
[workspace]
width = 640
height = 480
{obstacles}{extra}
[object]
kind = "cable"
origin = [40, 220]
size = [200, 6]
[[object.grasps]]
arm = "right"
at = [140, 3]
[[object.feedback]]
id = "s1"
at = [195, 3]
[task]
features = [{{ kind = "point", point = "s1", target = [450, 240] }}]
"#
        ))
        .unwrap()
    }

    /// The verdict for `s`'s cable (head `s1` at rest [195, 3], grasp at [140, 3]).
    fn insertion(s: &Scenario) -> Insertion {
        let scene = s.scene();
        let o = s.object.as_ref().unwrap();
        let g = TaskGeometry {
            scene: &scene,
            object: o,
            constraints: &s.constraints,
            pivot_rest: Point::new(195.0, 3.0),
            start: o.rest_to_image(Point::new(195.0, 3.0)),
            goal: Point::new(450.0, 240.0),
        };
        insertion_approach(&g, 1, o.rest_to_image(Point::new(140.0, 3.0)), 12.0)
    }

    fn approach(s: &Scenario) -> Option<Point> {
        match insertion(s) {
            Insertion::Along(a) => Some(a),
            Insertion::Blocked { clearance_px } => {
                assert!(clearance_px <= 0.0);
                None
            }
            Insertion::Free | Insertion::NoRoom { .. } => None,
        }
    }

    #[test]
    fn a_clamped_cable_goes_into_its_port_along_the_port_axis() {
        // the mouth faces the cable: straight back along the cable, one grasp distance
        let a = approach(&cable_and_port(180.0)).expect("an approach");
        assert!((a - Point::new(-55.0, 0.0)).norm() < 1.0, "{a:?}");
        // turned 30°: along the port's axis, not the cable's heading
        let a = approach(&cable_and_port(150.0)).expect("an approach");
        let axis = Point::new(-1.0, 0.0).rotated((-30f64).to_radians());
        assert!(a.normalized().unwrap().dot(axis) > 0.99, "{a:?}");
    }

    #[test]
    fn no_room_when_the_gripper_behind_the_mouth_would_be_on_an_obstacle() {
        // a block from x = 300 to 372: the gripper at the target (x = 395) keeps its radius
        // + c₂ (22 px), but with the head anywhere from the mouth (x ≈ 418) out to a grasp
        // distance it is 55 px farther out, on the block
        let block = "[[obstacles]]\nname = \"block\"\n\
                     polygon = [[300, 150], [372, 150], [372, 330], [300, 330]]\n";
        match insertion(&cable_and_port_with(180.0, block)) {
            Insertion::NoRoom { shortfall_px } => assert!(shortfall_px > 0.0, "{shortfall_px}"),
            other => panic!("{other:?}"),
        }
        // the block 30 px farther left leaves room
        let block = "[[obstacles]]\nname = \"block\"\n\
                     polygon = [[270, 150], [300, 150], [300, 330], [270, 330]]\n";
        assert!(matches!(
            insertion(&cable_and_port_with(180.0, block)),
            Insertion::Along(_)
        ));
    }

    #[test]
    fn no_approach_where_the_cable_would_have_to_turn_or_is_not_a_cable() {
        // the mouth faces away, or sideways: no direction within 35° of the heading is free
        assert_eq!(approach(&cable_and_port(0.0)), None);
        assert_eq!(approach(&cable_and_port(270.0)), None);
        let mut sheet = cable_and_port(180.0);
        if let Some(o) = sheet.object.as_mut() {
            o.kind = ObjectKind::Sheet;
        }
        assert_eq!(insertion(&sheet), Insertion::Free);
    }
}
