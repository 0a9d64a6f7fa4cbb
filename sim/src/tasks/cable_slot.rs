//! `cable-slot`: one arm pushes a stiff cable's head into a slot.
//!
//! Drawn: a 600–800 × 440–600 px image; a cable 150–260 px long and 4–8 px thick, grasped
//! 40–80 px behind its head (but always far enough that the gripper stays out of the slot),
//! anywhere in the image at any heading; its head point s₁ is the pivot. The slot — two jaws
//! 20–40 px thick and 25–50 px deep, 8–24 px wider than the cable, half the time closed at
//! the back (one U-shaped port) — sits anywhere; s₁'s target is 50–80 % of the way in. Half
//! the time 1–2 blockers stand between the cable and the slot's mouth.
//!
//! The slot's axis is drawn within ±[`MAX_CLAMPED_TURN_DEG`] of the cable's heading: the
//! gripper clamps the cable and the arm only translates, so the head enters the slot along
//! the clamp's heading, turned only as far as the cable bends (the feasibility check refuses
//! a task that needs more). An open slot is entered from either end.
//!
//! c₁ (`constraints.do_obstacle_px`) is part of this task: a port is entered with the cable
//! closer to its jaws than the default 15 px, so c₁ is set to what the slot leaves on each
//! side of the cable less 3 px (1–9 px); the target then keeps c₁ as every task must.

use super::feasible::MAX_CLAMPED_TURN_DEG;
use super::shapes::{place, random_blocker, rect, u_box, Side};
use super::{
    dir, feedback, grasp, object_at, obstacle, point_target, r1, scenario, two_digits, workspace,
    Draft, DrawResult,
};
use dom_proto::scenario::{ArmName, Constraints, ObjectKind, TaskSpec};
use dom_proto::{Point, Rng, Segment};

/// The clearance the target keeps beyond c₁ inside the slot, px (the generator margin of
/// this family: the slot leaves little room).
const SLOT_MARGIN_PX: f64 = 2.0;
/// c₁ is what the slot leaves on each side of the cable less this, px.
const SLOT_C1_SLACK_PX: f64 = 3.0;
/// Bend compliance of the generated cables, rad per unit force·px: a pushed cable keeps its
/// shape over the length behind its head (cable-insertion.toml: at the default, string-like
/// compliance the head folds back under table friction before it reaches the port).
const CABLE_BEND_COMPLIANCE: (f64, f64) = (2e-8, 6e-8);

pub(crate) fn draw(rng: &mut Rng) -> DrawResult {
    let ws = workspace(rng, (600.0, 800.0), (440.0, 600.0));
    let (w, h) = (ws.width, ws.height);
    let len = rng.range(150.0, 260.0);
    let thick = r1(rng.range(4.0, 8.0));
    let slot_w = thick + rng.range(8.0, 24.0);
    let slot_depth = rng.range(25.0, 50.0);
    let jaw = rng.range(20.0, 40.0);
    let closed = rng.chance(0.5);
    // the cable's heading (from its grasp to its head), and the slot's axis near it
    let heading = rng.range(0.0, 360.0);
    let turn = rng.range(-MAX_CLAMPED_TURN_DEG, MAX_CLAMPED_TURN_DEG);
    let from_back = !closed && rng.chance(0.5);
    let opening = (heading + 180.0 + turn + if from_back { 180.0 } else { 0.0 }).rem_euclid(360.0);
    let out = dir(opening); // from the slot's inside out through its mouth
    let depth_in = rng.range(0.5, 0.8) * slot_depth;
    // how deep the head goes from the end it enters by, and where it comes from
    let (entry_depth, approach) = if from_back {
        (slot_depth - depth_in, -out)
    } else {
        (depth_in, out)
    };
    let ee_clear = Constraints::default().ee_obstacle_px + 2.0 + 10.0;
    let behind = rng.range(40.0, 80.0).max(entry_depth + ee_clear);
    if behind > len - 20.0 {
        return Err("the cable is too short for its grasp behind the slot");
    }
    // the slot's mouth centre
    let mouth = Point::new(rng.range(0.15, 0.85) * w, rng.range(0.15, 0.85) * h);
    let target = mouth - out * depth_in;
    let slot_mid = mouth - out * (slot_depth / 2.0);
    let mut obstacles = Vec::new();
    if closed {
        // a port: the jaws joined by a back wall, one U open towards `out`
        let outline = u_box(slot_depth, slot_w, jaw, Side::PlusX);
        obstacles.push(obstacle("port", place(&outline, slot_mid, opening))?);
    } else {
        let off = (slot_w + jaw) / 2.0;
        for (name, sgn) in [("jaw_a", 1.0), ("jaw_b", -1.0)] {
            let c = slot_mid + out.perp() * (sgn * off);
            obstacles.push(obstacle(name, place(&rect(slot_depth, jaw), c, opening))?);
        }
    }
    // the cable: anywhere, its head at rest x = len − 5
    let start_c = Point::new(rng.range(0.2, 0.8) * w, rng.range(0.2, 0.8) * h);
    if start_c.dist(mouth) < 180.0 {
        return Err("the cable starts too near the slot");
    }
    let mut obj = object_at(ObjectKind::Cable, [len, thick], start_c, heading);
    let [l, t] = obj.size;
    let head = Point::new(l - 5.0, t / 2.0);
    obj.grasps.push(grasp(
        if rng.chance(0.5) {
            ArmName::Left
        } else {
            ArmName::Right
        },
        Point::new(l - 5.0 - behind, t / 2.0),
    ));
    obj.feedback.push(feedback("s1", head));
    let (lo, hi) = CABLE_BEND_COMPLIANCE;
    obj.material.bend_compliance = Some(two_digits(lo * (hi / lo).powf(rng.next_f64())));
    let blockers = if rng.chance(0.5) { 1 + rng.below(2) } else { 0 };
    let way = Segment::new(
        obj.rest_to_image(head),
        target + approach * (entry_depth + behind + 20.0),
    );
    for k in 0..blockers {
        let side = (way.b - way.a)
            .normalized()
            .unwrap_or(Point::new(1.0, 0.0))
            .perp();
        let c = way.a.lerp(way.b, rng.range(0.35, 0.7)) + side * rng.range(-30.0, 30.0);
        let (bl, bd) = (rng.range(50.0, 130.0), rng.range(20.0, 50.0));
        let (outline, kind) = random_blocker(rng, bl, bd);
        let angle = rng.range(0.0, 180.0);
        obstacles.push(obstacle(
            format!("{kind}{}", k + 1),
            place(&outline, c, angle),
        )?);
    }
    let constraints = Constraints {
        do_obstacle_px: r1(((slot_w - thick) / 2.0 - SLOT_C1_SLACK_PX).max(0.5)),
        ..Constraints::default()
    };
    let s = scenario(
        format!(
            "One arm pushes the head of a {l:.0} px cable ({t} px thick) into a {:.0} px {} slot opening towards {opening:.0}°{}.",
            slot_w,
            if closed { "closed" } else { "open" },
            if blockers > 0 { ", past blockers" } else { "" }
        ),
        ws,
        obstacles,
        obj,
        TaskSpec {
            features: vec![point_target("s1", target)],
            pivot: Some("s1".into()),
        },
        constraints,
    );
    Ok(Draft {
        scenario: s,
        margin_px: SLOT_MARGIN_PX,
    })
}
