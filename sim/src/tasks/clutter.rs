//! `clutter`: a sheet, rotated at the start, among 3–8 small obstacles of mixed shapes.
//!
//! Drawn: a 640–820 × 480–600 px image; a sheet of 70–140 × 60–120 px turned 20°–70° either
//! way; start and target 200–380 px apart in any direction; one arm (s₁ near its grasp, one
//! point target) or two arms at opposite corners (s₁ and s₂ near them, both with targets: the
//! sheet turned back by 0–80 % of its start rotation); 3–8 obstacles 20–50 px across
//! (squares, bars, triangles, convex polygons, L and T shapes, any rotation) scattered over
//! the box spanned by the start and the target (grown by 80 px), at least 6 px from each
//! other and c₁ + the generator margin from the object's start and target poses.

use super::feasible::footprint;
use super::shapes::{place, random_small};
use super::{
    dir, feedback, grasp, moved, object_at, obstacle, point_target, scenario, sign, workspace,
    Draft, DrawResult, GEN_MARGIN_PX,
};
use dom_proto::scenario::{ArmName, Constraints, ObjectKind, ObstacleSpec, TaskSpec};
use dom_proto::{Aabb, Point, Polygon, Rng};

/// Placement attempts per obstacle.
const PLACE_TRIES: usize = 60;
/// Smallest distance between two generated obstacles, px.
const MIN_OBSTACLE_GAP_PX: f64 = 6.0;

pub(crate) fn draw(rng: &mut Rng) -> DrawResult {
    let ws = workspace(rng, (640.0, 820.0), (480.0, 600.0));
    let (w, h) = (ws.width, ws.height);
    let size = [rng.range(70.0, 140.0), rng.range(60.0, 120.0)];
    let u = dir(rng.range(0.0, 360.0));
    let dist = rng.range(200.0, 380.0);
    let mid = Point::new(w / 2.0, h / 2.0) + u.perp() * rng.range(-40.0, 40.0);
    let start_c = mid - u * (dist / 2.0);
    let goal_c = mid + u * (dist / 2.0);
    let start_rot = rng.range(20.0, 70.0) * sign(rng);
    let mut obj = object_at(ObjectKind::Sheet, size, start_c, start_rot);
    let [sw, sh] = obj.size;
    let two = rng.chance(0.5);
    let turn = if two {
        -start_rot.to_radians() * rng.range(0.0, 0.8)
    } else {
        0.0
    };
    if two {
        let (a, b) = (Point::new(10.0, 10.0), Point::new(sw - 10.0, sh - 10.0));
        let base = Point::new(0.0, h);
        let (l, r) = if obj.rest_to_image(a).dist(base) <= obj.rest_to_image(b).dist(base) {
            (a, b)
        } else {
            (b, a)
        };
        obj.grasps.push(grasp(ArmName::Left, l));
        obj.grasps.push(grasp(ArmName::Right, r));
        obj.feedback
            .push(feedback("s1", l + (Point::new(sw, sh) / 2.0 - l) * 0.15));
        obj.feedback
            .push(feedback("s2", r + (Point::new(sw, sh) / 2.0 - r) * 0.15));
    } else {
        let g = Point::new(rng.range(10.0, sw - 10.0), rng.range(10.0, sh - 10.0));
        obj.grasps.push(grasp(
            if rng.chance(0.5) {
                ArmName::Left
            } else {
                ArmName::Right
            },
            g,
        ));
        let toward = (Point::new(sw, sh) / 2.0 - g) * rng.range(0.1, 0.4);
        obj.feedback.push(feedback("s1", g + toward));
    }
    let features = obj
        .feedback
        .iter()
        .map(|f| point_target(&f.id, moved(&obj, f.at, goal_c, turn)))
        .collect();
    let keep_off = [
        Polygon::new(footprint(&obj, |p| p)).map_err(|_| "degenerate start")?,
        Polygon::new(footprint(&obj, |p| goal_c + (p - start_c).rotated(turn)))
            .map_err(|_| "degenerate target")?,
    ];
    let c1 = Constraints::default().do_obstacle_px;
    let region = Aabb::from_points([start_c, goal_c]).inflated(80.0);
    let count = 3 + rng.below(6) as usize;
    let obstacles = scatter(rng, count, &region, &keep_off, c1 + GEN_MARGIN_PX)?;
    let s = scenario(
        format!(
            "{} a {sw:.0} × {sh:.0} px sheet, turned {start_rot:.0}° at the start, {dist:.0} px through {count} small obstacles.",
            if two { "Two arms move" } else { "One arm drags" }
        ),
        ws,
        obstacles,
        obj,
        TaskSpec {
            features,
            pivot: Some("s1".into()),
        },
        Constraints::default(),
    );
    Ok(Draft {
        scenario: s,
        margin_px: GEN_MARGIN_PX,
    })
}

/// `count` small obstacles in `region`, apart from each other and `clear` px from the
/// polygons of `keep_off`.
fn scatter(
    rng: &mut Rng,
    count: usize,
    region: &Aabb,
    keep_off: &[Polygon],
    clear: f64,
) -> Result<Vec<ObstacleSpec>, &'static str> {
    let mut out: Vec<ObstacleSpec> = Vec::new();
    for k in 0..count {
        let mut placed = false;
        for _ in 0..PLACE_TRIES {
            let c = Point::new(
                rng.range(region.min.x, region.max.x),
                rng.range(region.min.y, region.max.y),
            );
            let across = rng.range(20.0, 50.0);
            let (outline, kind) = random_small(rng, across);
            let o = obstacle(
                format!("{kind}{}", k + 1),
                place(&outline, c, rng.range(0.0, 180.0)),
            )?;
            let ok = keep_off
                .iter()
                .all(|p| p.dist_to_polygon(&o.polygon) >= clear)
                && out
                    .iter()
                    .all(|q| q.polygon.dist_to_polygon(&o.polygon) >= MIN_OBSTACLE_GAP_PX);
            if ok {
                out.push(o);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err("no room for another obstacle");
        }
    }
    Ok(out)
}
