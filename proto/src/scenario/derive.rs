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
}
