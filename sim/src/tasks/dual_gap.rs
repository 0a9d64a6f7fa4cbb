//! `dual-gap`: two arms lead a sheet through the one gap of a barrier, the sheet wider than
//! the gap.
//!
//! Drawn: a 640–840 × 480–600 px image; the way left → right or right → left, ±20°; a sheet
//! 100–170 px across the way (its leading edge) and 60–130 px along it; a barrier 20–60 px
//! thick from border to border, its normal turned up to ±35° from the way, with one gap
//! between [`SHEET_MIN_GAP_FRACTION`] × the sheet width + 14 px (and 2·c₁ +
//! [`GAP_MARGIN_PX`] + 12 px) and the sheet width − 8 px, placed anywhere along the middle
//! 40 % of the image. The grasps are at the two ends of the leading edge or on the two
//! sides; the feedback points s₁ (pivot) and s₂ sit 10 px behind the grasps and 15 px inside
//! the sides, and both have targets: the sheet beyond the barrier, turned up to ±10°. Half
//! the time a third point at the sheet's centre is tracked without a target.

use super::feasible::{GAP_MARGIN_PX, SHEET_MIN_GAP_FRACTION};
use super::{
    dir, feedback, grasp, moved, object_at, obstacle, point_target, scenario, workspace, Draft,
    DrawResult, GEN_MARGIN_PX,
};
use dom_proto::scenario::{ArmName, Constraints, ObjectKind, ObjectSpec, TaskSpec};
use dom_proto::{Point, Rng};

pub(crate) fn draw(rng: &mut Rng) -> DrawResult {
    let ws = workspace(rng, (640.0, 840.0), (480.0, 600.0));
    let (w, h) = (ws.width, ws.height);
    let heading = if rng.chance(0.5) { 0.0 } else { 180.0 } + rng.range(-20.0, 20.0);
    let u = dir(heading);
    let n = u.perp();
    let width = rng.range(100.0, 170.0);
    let depth = rng.range(60.0, 130.0);
    let constraints = Constraints::default();
    let c1 = constraints.do_obstacle_px;
    let lo = (2.0 * c1 + GAP_MARGIN_PX + 12.0).max(SHEET_MIN_GAP_FRACTION * width + 14.0);
    let hi = width - 8.0;
    if lo >= hi {
        return Err("the sheet is too narrow for a gap narrower than it");
    }
    let gap = rng.range(lo, hi);
    let tilt = rng.range(-35.0, 35.0);
    let normal = u.rotated(tilt.to_radians());
    let along = normal.perp();
    let thick = rng.range(20.0, 60.0);
    let gc =
        Point::new(w / 2.0, h / 2.0) + u * rng.range(-40.0, 40.0) + n * rng.range(-0.2, 0.2) * h;
    let mut obstacles = Vec::new();
    for (name, sgn) in [("barrier_a", 1.0), ("barrier_b", -1.0)] {
        let inner = gc + along * (sgn * gap / 2.0);
        let reach =
            exit_distance(inner, along * sgn, w, h).ok_or("the gap is outside the image")? + thick;
        let outer = inner + along * (sgn * reach);
        let t = normal * (thick / 2.0);
        obstacles.push(obstacle(
            name,
            vec![inner - t, outer - t, outer + t, inner + t],
        )?);
    }
    let skew = width / 2.0 * tilt.to_radians().sin().abs();
    let clear = depth / 2.0 + thick / 2.0 + skew + c1;
    let start_c = gc - u * (clear + rng.range(25.0, 110.0)) + n * rng.range(-60.0, 60.0);
    let goal_c = gc + u * (clear + rng.range(30.0, 120.0)) + n * rng.range(-60.0, 60.0);
    let mut obj = object_at(
        ObjectKind::Sheet,
        [depth, width],
        start_c,
        heading + rng.range(-10.0, 10.0),
    );
    let [d, wd] = obj.size;
    let (g1, g2, s1, s2, how) = if rng.chance(0.5) {
        let (x, fx) = (d - 8.0, d - 18.0);
        (
            Point::new(x, 10.0),
            Point::new(x, wd - 10.0),
            Point::new(fx, 15.0),
            Point::new(fx, wd - 15.0),
            "at the leading corners",
        )
    } else {
        let x = rng.range(0.45 * d, d - 12.0);
        (
            Point::new(x, 8.0),
            Point::new(x, wd - 8.0),
            Point::new(x - 10.0, 15.0),
            Point::new(x - 10.0, wd - 15.0),
            "on the sides",
        )
    };
    let (left, right) = left_first(&obj, g1, g2, h);
    obj.grasps.push(grasp(ArmName::Left, left));
    obj.grasps.push(grasp(ArmName::Right, right));
    obj.feedback.push(feedback("s1", s1));
    obj.feedback.push(feedback("s2", s2));
    if rng.chance(0.5) {
        obj.feedback
            .push(feedback("centre", Point::new(d / 2.0, wd / 2.0)));
    }
    let turn = rng.range(-10.0, 10.0).to_radians();
    let task = TaskSpec {
        features: vec![
            point_target("s1", moved(&obj, obj.feedback[0].at, goal_c, turn)),
            point_target("s2", moved(&obj, obj.feedback[1].at, goal_c, turn)),
        ],
        pivot: Some("s1".into()),
    };
    let s = scenario(
        format!(
            "Two arms, grasping {how}, lead a {wd:.0} px wide sheet through a {gap:.0} px gap of a barrier turned {tilt:.0}°."
        ),
        ws,
        obstacles,
        obj,
        task,
        constraints,
    );
    Ok(Draft {
        scenario: s,
        margin_px: GEN_MARGIN_PX,
    })
}

/// The two grasp points ordered (left arm, right arm): the left arm takes the one nearer its
/// default base, the image's bottom-left corner.
fn left_first(obj: &ObjectSpec, a: Point, b: Point, h: f64) -> (Point, Point) {
    let base = Point::new(0.0, h);
    if obj.rest_to_image(a).dist(base) <= obj.rest_to_image(b).dist(base) {
        (a, b)
    } else {
        (b, a)
    }
}

/// How far the ray from `p` (inside the image) along the unit vector `d` runs before it
/// leaves the `w` × `h` image, px; `None` when `p` is outside.
pub(crate) fn exit_distance(p: Point, d: Point, w: f64, h: f64) -> Option<f64> {
    if !(p.x >= 0.0 && p.y >= 0.0 && p.x <= w && p.y <= h) {
        return None;
    }
    let axis = |pos: f64, v: f64, hi: f64| -> f64 {
        if v > 1e-12 {
            (hi - pos) / v
        } else if v < -1e-12 {
            -pos / v
        } else {
            f64::INFINITY
        }
    };
    Some(axis(p.x, d.x, w).min(axis(p.y, d.y, h)))
}
