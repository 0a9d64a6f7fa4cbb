//! `sheet-detour`: one arm drags a sheet round obstacles standing on the straight line from
//! the start to the target.
//!
//! Drawn: a 600–800 × 440–600 px image; a sheet of 80–160 × 70–140 px turned up to ±25°;
//! the way across the image in a random direction (mostly left–right, sometimes top–bottom,
//! ±25°) over 55–80 % of the image; one arm grasping near the leading edge; the pivot s₁
//! 10–35 px from the grasp and, half the time, a second feedback point s₂ near the trailing
//! edge with no target of its own (target determination completes it). On the straight line:
//! 1–3 blockers (rectangles, convex polygons, L, T and cup shapes, any rotation); half the
//! time the first one is split by a slit 8 px to 2·c₁ − 4 px wide, too narrow for c₁, that
//! the object must not take. A draw whose straight line keeps the object's required gap
//! (no detour needed) is thrown away.

use super::feasible::{point_targets, required_gap_for};
use super::shapes::{place, random_blocker, rect};
use super::{
    dir, feedback, grasp, moved, object_at, obstacle, pick, point_target, r1, scenario, workspace,
    Draft, DrawResult, GEN_MARGIN_PX,
};
use dom_proto::scenario::{ArmName, Constraints, ObjectKind, TaskSpec};
use dom_proto::{Point, Rng, Segment};

pub(crate) fn draw(rng: &mut Rng) -> DrawResult {
    let ws = workspace(rng, (600.0, 800.0), (440.0, 600.0));
    let (w, h) = (ws.width, ws.height);
    let size = [rng.range(80.0, 160.0), rng.range(70.0, 140.0)];
    let heading = match pick(rng, 6) {
        0 | 1 => 0.0,
        2 | 3 => 180.0,
        4 => 90.0,
        _ => 270.0,
    } + rng.range(-25.0, 25.0);
    let u = dir(heading);
    let n = u.perp();
    let span = (u.x.abs() * w + u.y.abs() * h) * rng.range(0.55, 0.8);
    let mid = Point::new(w / 2.0, h / 2.0) + n * rng.range(-0.12, 0.12) * h.min(w);
    let start_c = mid - u * (span / 2.0) + n * rng.range(-40.0, 40.0);
    let goal_c = mid + u * (span / 2.0) + n * rng.range(-40.0, 40.0);
    let rot = rng.range(-25.0, 25.0);
    let mut obj = object_at(ObjectKind::Sheet, size, start_c, rot);
    let [sw, sh] = obj.size;
    // the leading edge in the rest frame: where the heading leaves the rest rectangle
    let u_rest = u.rotated(-obj.rotation_deg.to_radians());
    let centre = Point::new(sw / 2.0, sh / 2.0);
    let inset = rng.range(8.0, 15.0);
    let t_exit = ((sw / 2.0 - inset) / u_rest.x.abs().max(1e-6))
        .min((sh / 2.0 - inset) / u_rest.y.abs().max(1e-6));
    let side = u_rest.perp() * rng.range(-0.3, 0.3) * sw.min(sh);
    let g = clamp_rest(centre + u_rest * t_exit + side, sw, sh, inset);
    let arm = if rng.chance(0.5) {
        ArmName::Left
    } else {
        ArmName::Right
    };
    obj.grasps.push(grasp(arm, g));
    let back = -u_rest * rng.range(10.0, 35.0) + u_rest.perp() * rng.range(-15.0, 15.0);
    let s1 = clamp_rest(g + back, sw, sh, 5.0);
    obj.feedback.push(feedback("s1", s1));
    if rng.chance(0.5) {
        let s2 = clamp_rest(centre - u_rest * sw.max(sh) + side * -1.0, sw, sh, 8.0);
        obj.feedback.push(feedback("s2", s2));
    }
    let target = moved(&obj, obj.feedback[0].at, goal_c, 0.0);
    let task = TaskSpec {
        features: vec![point_target("s1", target)],
        pivot: Some("s1".into()),
    };
    let constraints = Constraints::default();
    let c1 = constraints.do_obstacle_px;
    let s1_start = obj.rest_to_image(obj.feedback[0].at);
    let way = Segment::new(s1_start, target);
    let mut obstacles = Vec::new();
    let count = 1 + pick(rng, 3) as usize;
    for k in 0..count {
        let along = rng.range(0.35, 0.65);
        let lateral = if k == 0 {
            rng.range(-20.0, 20.0)
        } else {
            rng.range(70.0, 170.0) * super::sign(rng)
        };
        let c = way.a.lerp(way.b, along) + n * lateral;
        let len = rng.range(70.0, 200.0);
        let depth = rng.range(25.0, 70.0);
        let angle = heading + rng.range(-50.0, 50.0);
        if k == 0 && rng.chance(0.5) {
            // a block split by a slit too narrow for c₁ (8 px to 2·c₁ − 4 px)
            let slit = rng.range(8.0, (2.0 * c1 - 4.0).max(9.0));
            let at = rng.range(-0.3, 0.3) * len;
            let a_len = len / 2.0 + at - slit / 2.0;
            let b_len = len / 2.0 - at - slit / 2.0;
            if a_len < 10.0 || b_len < 10.0 {
                return Err("slit too close to a block end");
            }
            let a_c = Point::new(0.0, -len / 2.0 + a_len / 2.0);
            let b_c = Point::new(0.0, len / 2.0 - b_len / 2.0);
            for (name, lc, l) in [("slit_a", a_c, a_len), ("slit_b", b_c, b_len)] {
                let local: Vec<Point> = rect(depth, l).into_iter().map(|p| p + lc).collect();
                obstacles.push(obstacle(name, place(&local, c, angle))?);
            }
        } else {
            let (outline, kind) = random_blocker(rng, len, depth);
            obstacles.push(obstacle(
                format!("{kind}{}", k + 1),
                place(&outline, c, angle),
            )?);
        }
    }
    let s = scenario(
        format!(
            "One arm drags a {:.0} × {:.0} px sheet round {} obstacle(s) to a target {:.0} px away.",
            sw,
            sh,
            obstacles.len(),
            r1(way.length())
        ),
        ws,
        obstacles,
        obj,
        task,
        constraints,
    );
    // a detour must be needed: the straight way does not keep the object's required gap
    let (obj, task) = (
        s.object.as_ref().ok_or("no object")?,
        s.task.as_ref().ok_or("no task")?,
    );
    let t = &point_targets(obj, task)[0];
    let (gap, _) = required_gap_for(&s, obj, t.start, t.target);
    if s.scene().segment_clearance(&way) >= gap / 2.0 + GEN_MARGIN_PX {
        return Err("the straight way is open");
    }
    Ok(Draft {
        scenario: s,
        margin_px: GEN_MARGIN_PX,
    })
}

/// `p` kept `inset` px inside the rest rectangle `w` × `h`.
pub(crate) fn clamp_rest(p: Point, w: f64, h: f64, inset: f64) -> Point {
    let ix = inset.min(w / 2.0);
    let iy = inset.min(h / 2.0);
    Point::new(p.x.clamp(ix, w - ix), p.y.clamp(iy, h - iy))
}
