//! `strip-bend`: two arms bend a foam strip to an angle while carrying its vertex into a
//! three-walled box whose opening faces any side.
//!
//! Drawn: a 720–860 × 520–640 px image; a strip 200–260 px long and 18–30 px wide (the
//! default foam strip), turned up to ±35° (a quarter of the draws 90° more), grasped 10 px
//! from each end; s₁ (pivot, the vertex) within ±15 px of the middle, s₂ and s₃ 10 px inside
//! the grasps; the target: s₁ at the box centre and the angle s₂–s₁–s₃ at 95°–150°. The box
//! (walls 15–30 px) is aligned with the strip's orientation, its inner size the span of the
//! bent strip to either side plus c₁ and half the strip width on every side plus 10–80 px,
//! and it opens on any of its four sides; it sits anywhere in the image. The strip starts
//! 20–140 px in front of the opening (within a quarter of the opening's width to either
//! side), at its target orientation: held at both ends it cannot turn round the box's
//! corners, so it is carried straight in (entering lengthwise through an end, or sideways
//! through a long side).
//! c₃ bounds the chords s₁–s₂ and s₁–s₃ to ±10 % (as bending-move.toml: the simulated strip
//! bends along its whole length, so its chords shorten by up to 9 % at 100°), and half the
//! time the angle to [α − 30°, 180°] (no over-bending).

use super::shapes::{place, u_box, Side};
use super::{
    feedback, grasp, moved, object_at, obstacle, point_target, r1, scenario, workspace, Draft,
    DrawResult, GEN_MARGIN_PX,
};
use dom_proto::scenario::{
    ArmName, Constraints, FeatureSpec, ObjectKind, ShapeConstraint, TaskSpec,
};
use dom_proto::{Point, Rng};

pub(crate) fn draw(rng: &mut Rng) -> DrawResult {
    let ws = workspace(rng, (720.0, 860.0), (520.0, 640.0));
    let (w, h) = (ws.width, ws.height);
    let len = rng.range(200.0, 260.0);
    let width = rng.range(18.0, 30.0);
    let mut rot = rng.range(-35.0, 35.0);
    if rng.chance(0.25) {
        rot += 90.0;
    }
    let alpha = r1(rng.range(95.0, 150.0));
    let xv = len / 2.0 + rng.range(-15.0, 15.0);
    let constraints_c1 = Constraints::default().do_obstacle_px;
    // the bent strip's extent in its own frame: along ±half_span, across 0 … rise
    let beta = (180.0 - alpha).to_radians() / 2.0;
    let leg = xv.max(len - xv);
    let half_span = leg * beta.cos();
    let rise = leg * beta.sin();
    let pad = constraints_c1 + width / 2.0 + GEN_MARGIN_PX;
    let inner_w = 2.0 * (half_span + pad) + rng.range(10.0, 80.0);
    let inner_h = 2.0 * (rise + pad) + rng.range(10.0, 80.0);
    let wall = rng.range(15.0, 30.0);
    let open = Side::ALL[rng.below(4) as usize];
    let outer = Point::new(inner_w / 2.0 + wall, inner_h / 2.0 + wall);
    let box_c = Point::new(
        rng.range(outer.x.min(w / 2.0), (w - outer.x).max(w / 2.0)),
        rng.range(outer.y.min(h / 2.0), (h - outer.y).max(h / 2.0)),
    );
    let outline = u_box(inner_w, inner_h, wall, open);
    let obstacles = vec![obstacle("box", place(&outline, box_c, rot))?];
    // the strip starts in front of the opening, at its target orientation: held at both
    // ends it cannot turn round the box's corners, so it is carried straight in
    let (normal, along_strip) = match open {
        Side::PlusX => (Point::new(1.0, 0.0), true),
        Side::MinusX => (Point::new(-1.0, 0.0), true),
        Side::PlusY => (Point::new(0.0, 1.0), false),
        Side::MinusY => (Point::new(0.0, -1.0), false),
    };
    let (to_mouth, own, across) = if along_strip {
        (inner_w / 2.0, len / 2.0, inner_h)
    } else {
        (inner_h / 2.0, width / 2.0, inner_w)
    };
    let off = to_mouth + own + pad + rng.range(20.0, 140.0);
    let lateral = rng.range(-0.25, 0.25) * across;
    let local = normal * off + normal.perp() * lateral;
    let start_c = box_c + local.rotated(rot.to_radians());
    let mut obj = object_at(ObjectKind::Strip, [len, width], start_c, rot);
    let [l, wd] = obj.size;
    let y = wd / 2.0;
    obj.grasps.push(grasp(ArmName::Left, Point::new(10.0, y)));
    obj.grasps
        .push(grasp(ArmName::Right, Point::new(l - 10.0, y)));
    if obj.rest_to_image(obj.grasps[0].at).x > obj.rest_to_image(obj.grasps[1].at).x {
        obj.grasps[0].arm = ArmName::Right;
        obj.grasps[1].arm = ArmName::Left;
    }
    obj.feedback.push(feedback("s1", Point::new(xv, y)));
    obj.feedback.push(feedback("s2", Point::new(20.0, y)));
    obj.feedback.push(feedback("s3", Point::new(l - 20.0, y)));
    // s₁ at the box centre: the rest centre goes where s₁'s offset from it puts s₁ there
    let c_rest = Point::new(l / 2.0, y);
    let goal_c = box_c - (obj.feedback[0].at - c_rest).rotated(obj.rotation_deg.to_radians());
    let target = moved(&obj, obj.feedback[0].at, goal_c, 0.0);
    let mut shape = vec![
        ShapeConstraint::LengthRatio {
            a: "s1".into(),
            b: "s2".into(),
            max_change: 0.1,
        },
        ShapeConstraint::LengthRatio {
            a: "s1".into(),
            b: "s3".into(),
            max_change: 0.1,
        },
    ];
    if rng.chance(0.5) {
        shape.push(ShapeConstraint::AngleRange {
            vertex: "s1".into(),
            a: "s2".into(),
            b: "s3".into(),
            min_deg: r1(alpha - 30.0),
            max_deg: 180.0,
        });
    }
    let constraints = Constraints {
        shape,
        ..Constraints::default()
    };
    let side = match open {
        Side::PlusX | Side::MinusX => "an end",
        Side::PlusY | Side::MinusY => "a long side",
    };
    let s = scenario(
        format!(
            "Two arms bend a {l:.0} × {wd:.0} px foam strip to {alpha:.0}° while carrying its vertex into a {inner_w:.0} × {inner_h:.0} px box open at {side}, turned {rot:.0}°."
        ),
        ws,
        obstacles,
        obj,
        TaskSpec {
            features: vec![
                point_target("s1", target),
                FeatureSpec::Angle {
                    vertex: "s1".into(),
                    a: "s2".into(),
                    b: "s3".into(),
                    target_deg: alpha,
                },
            ],
            pivot: Some("s1".into()),
        },
        constraints,
    );
    Ok(Draft {
        scenario: s,
        margin_px: GEN_MARGIN_PX,
    })
}
