//! `pose`: two arms move a sheet to two or three point targets that need a rotation.
//!
//! Drawn: a 640–800 × 480–600 px image; a sheet of 100–180 × 80–140 px turned up to ±40°;
//! grasps at two opposite corners or at the middles of two opposite sides (10 px in); two or
//! three feedback points among the corners (15 px in), the side middles and the centre, at
//! least 40 px apart, every one with a target: the rest shape turned by 5°–30° either way
//! and moved 120–320 px (220–340 px with a barrier). Four draws in ten: an open table with up
//! to two small obstacles off the way; the others: a barrier across the way (its normal up to ±30° from the way) with
//! one gap between the sheet's required gap + 12 px and its cross-section + 60 px.
//!
//! The sheet is a pad (felt, rubber, card): its compression compliance is drawn from
//! [`PAD_COMPRESSION_COMPLIANCE`], that of the default strip, instead of the cloth default.
//! A rigid pose of three points presumes an object that keeps its shape while it is dragged:
//! a cloth held at two points crumples wherever table friction pushes a free flap towards a
//! grasp, and a point on the crumpled flap cannot be brought to its target by the two grasps.

use super::dual_gap::exit_distance;
use super::feasible::{required_gap_for, Target};
use super::shapes::{place, random_small};
use super::{
    dir, feedback, grasp, moved, object_at, obstacle, point_target, scenario, sign, two_digits,
    workspace, Draft, DrawResult, GEN_MARGIN_PX,
};
use dom_proto::scenario::{ArmName, Constraints, ObjectKind, ObstacleSpec, TaskSpec};
use dom_proto::{Point, Rng, Scenario};

/// Range of the pad's compression compliance (log-uniform), px per unit force: from the
/// default strip's 1e-6 (stiff foam) to 3e-6.
pub const PAD_COMPRESSION_COMPLIANCE: (f64, f64) = (1e-6, 3e-6);

pub(crate) fn draw(rng: &mut Rng) -> DrawResult {
    let ws = workspace(rng, (640.0, 800.0), (480.0, 600.0));
    let (w, h) = (ws.width, ws.height);
    let size = [rng.range(100.0, 180.0), rng.range(80.0, 140.0)];
    let heading = rng.range(0.0, 360.0);
    let u = dir(heading);
    let barrier = !rng.chance(0.4);
    let dist = if barrier {
        rng.range(220.0, 340.0)
    } else {
        rng.range(120.0, 320.0)
    };
    let mid = Point::new(w / 2.0, h / 2.0) + u.perp() * rng.range(-50.0, 50.0);
    let start_c = mid - u * (dist / 2.0);
    let goal_c = mid + u * (dist / 2.0);
    let mut obj = object_at(ObjectKind::Sheet, size, start_c, rng.range(-40.0, 40.0));
    let (lo, hi) = PAD_COMPRESSION_COMPLIANCE;
    obj.material.compression_compliance = Some(two_digits(lo * (hi / lo).powf(rng.next_f64())));
    let [sw, sh] = obj.size;
    let (g1, g2) = if rng.chance(0.5) {
        (Point::new(10.0, 10.0), Point::new(sw - 10.0, sh - 10.0))
    } else if rng.chance(0.5) {
        (Point::new(10.0, sh / 2.0), Point::new(sw - 10.0, sh / 2.0))
    } else {
        (Point::new(sw / 2.0, 10.0), Point::new(sw / 2.0, sh - 10.0))
    };
    let base = Point::new(0.0, h);
    let (gl, gr) = if obj.rest_to_image(g1).dist(base) <= obj.rest_to_image(g2).dist(base) {
        (g1, g2)
    } else {
        (g2, g1)
    };
    obj.grasps.push(grasp(ArmName::Left, gl));
    obj.grasps.push(grasp(ArmName::Right, gr));
    let candidates = [
        Point::new(15.0, 15.0),
        Point::new(sw - 15.0, 15.0),
        Point::new(sw - 15.0, sh - 15.0),
        Point::new(15.0, sh - 15.0),
        Point::new(sw / 2.0, 15.0),
        Point::new(sw / 2.0, sh - 15.0),
        Point::new(15.0, sh / 2.0),
        Point::new(sw - 15.0, sh / 2.0),
        Point::new(sw / 2.0, sh / 2.0),
    ];
    let want = 2 + rng.below(2) as usize;
    let mut chosen: Vec<Point> = Vec::new();
    for _ in 0..40 {
        let c = candidates[rng.below(candidates.len() as u64) as usize];
        if chosen.iter().all(|p| p.dist(c) >= 40.0) {
            chosen.push(c);
        }
        if chosen.len() == want {
            break;
        }
    }
    if chosen.len() < want {
        return Err("feedback points too close together");
    }
    let turn = (rng.range(5.0, 30.0) * sign(rng)).to_radians();
    let mut features = Vec::new();
    for (k, at) in chosen.iter().enumerate() {
        let id = format!("s{}", k + 1);
        obj.feedback.push(feedback(&id, *at));
        features.push(point_target(
            &id,
            moved(&obj, obj.feedback[k].at, goal_c, turn),
        ));
    }
    let task = TaskSpec {
        features,
        pivot: Some("s1".into()),
    };
    let mut s = scenario(
        String::new(),
        ws,
        Vec::new(),
        obj,
        task,
        Constraints::default(),
    );
    s.obstacles = if barrier {
        barrier_with_gap(rng, &s, heading)?
    } else {
        off_way(rng, &s, mid, u)?
    };
    s.description = format!(
        "Two arms move a {sw:.0} × {sh:.0} px sheet {dist:.0} px and turn it {:.0}° onto {want} point targets{}.",
        turn.to_degrees(),
        if barrier { ", through a barrier's gap" } else { "" }
    );
    Ok(Draft {
        scenario: s,
        margin_px: GEN_MARGIN_PX,
    })
}

/// A barrier across the way between the start and the target with one gap the sheet fits.
fn barrier_with_gap(
    rng: &mut Rng,
    s: &Scenario,
    heading: f64,
) -> Result<Vec<ObstacleSpec>, &'static str> {
    let (w, h) = (s.workspace.width, s.workspace.height);
    let obj = s.object.as_ref().ok_or("no object")?;
    let task = s.task.as_ref().ok_or("no task")?;
    let t: Vec<Target> = super::feasible::point_targets(obj, task);
    let (req, cross) = required_gap_for(s, obj, t[0].start, t[0].target);
    let gap = rng.range(
        req + GEN_MARGIN_PX + 12.0,
        (cross + 60.0).max(req + GEN_MARGIN_PX + 20.0),
    );
    let normal = dir(heading + rng.range(-30.0, 30.0));
    let along = normal.perp();
    let thick = rng.range(20.0, 50.0);
    let mid = t[0].start.lerp(t[0].target, 0.5) + along * rng.range(-40.0, 40.0);
    let mut out = Vec::new();
    for (name, sgn) in [("barrier_a", 1.0), ("barrier_b", -1.0)] {
        let inner = mid + along * (sgn * gap / 2.0);
        let reach =
            exit_distance(inner, along * sgn, w, h).ok_or("the gap is outside the image")? + thick;
        let outer = inner + along * (sgn * reach);
        let tt = normal * (thick / 2.0);
        out.push(obstacle(
            name,
            vec![inner - tt, outer - tt, outer + tt, inner + tt],
        )?);
    }
    Ok(out)
}

/// Up to two small obstacles 110–200 px to the side of the way's middle.
fn off_way(
    rng: &mut Rng,
    _s: &Scenario,
    mid: Point,
    u: Point,
) -> Result<Vec<ObstacleSpec>, &'static str> {
    let mut out = Vec::new();
    for k in 0..rng.below(3) {
        let c = mid + u * rng.range(-80.0, 80.0) + u.perp() * (rng.range(110.0, 200.0) * sign(rng));
        let across = rng.range(25.0, 60.0);
        let (outline, kind) = random_small(rng, across);
        out.push(obstacle(
            format!("{kind}{}", k + 1),
            place(&outline, c, rng.range(0.0, 180.0)),
        )?);
    }
    Ok(out)
}
