//! Physical behaviour of the object: stretch, walls, the narrow-passage squeeze, bending.
mod common;
use common::{scenario, Driver};
use dom_proto::scenario::ArmName::{Left, Right};
use dom_proto::Point;
use dom_sim::{ArmMode, Plant};

#[test]
fn pull_against_anchors_keeps_stretch_bounded() {
    let s = scenario(
        r#"
[object]
kind = "sheet"
origin = [200, 200]
size = [120, 80]
anchors = [[0, 0], [0, 40], [0, 80]]
[[object.grasps]]
arm = "right"
at = [120, 40]
[[object.feedback]]
id = "s1"
at = [60, 40]
"#,
    );
    let mut p = Plant::new(&s, 1).unwrap();
    let mut d = Driver::default();
    let mut worst: f64 = 0.0;
    let mut limited = false;
    d.run(
        &mut p,
        3.0,
        |_| vec![(Right, [0.1, 0.0])],
        |p, t| {
            worst = worst.max(t.max_strain);
            limited |= p.arm_state(Right).pull_limited;
        },
    );
    let ee = p.arm_state(Right).ee_px;
    eprintln!("max strain {worst:.4}, ee {ee:?}");
    assert!(worst < 0.05, "max strain {worst}");
    assert!(limited, "the arm stalls against the taut sheet");
    // It stalled: 3 s at 0.1 m/s would be 300 px; the sheet allows a few px of stretch.
    assert!(ee.x < 320.0 + 120.0 * 0.05, "ee at {ee:?}");
    assert_eq!(p.arm_state(Right).mode, ArmMode::Operational);
}

#[test]
fn foam_block_pushed_into_a_wall_stops_at_it() {
    let s = scenario(
        r#"
[[obstacles]]
name = "wall"
polygon = [[400, 100], [440, 100], [440, 380], [400, 380]]
[object]
kind = "strip"
origin = [200, 220]
size = [120, 40]
[[object.grasps]]
arm = "left"
at = [0, 20]
[[object.feedback]]
id = "front"
at = [120, 20]
[[arms]]
name = "left"
base_px = [0, 480]
gripper_radius_px = 20
"#,
    );
    let mut p = Plant::new(&s, 1).unwrap();
    let mut d = Driver::default();
    let mut worst: f64 = 0.0;
    let mut front_max: f64 = 0.0;
    let mut lost_contact = false;
    let mut edge_worst: f64 = 0.0;
    d.run(
        &mut p,
        3.2,
        |_| vec![(Left, [0.05, 0.0])],
        |p, t| {
            worst = worst.max(t.max_penetration_px);
            front_max = front_max.max(t.feedback[0].px.x);
            // Once it is pushed against the wall (the last second), it stays there.
            lost_contact |= p.time_s() > 2.2 && !t.in_contact;
            edge_worst = edge_worst.max(t.max_edge_penetration_px);
        },
    );
    let t = p.truth();
    let ee = p.arm_state(Left).ee_px;
    eprintln!(
        "penetration {worst:.4}, front max {front_max:.3}, ee {ee:?}, in contact {}",
        t.in_contact
    );
    assert!(worst <= 1.0, "penetration {worst} px");
    assert!(edge_worst <= 1.0, "edge penetration {edge_worst} px");
    assert!(front_max <= 401.0, "front reached {front_max}");
    assert!(t.in_contact && !lost_contact);
    assert!(t.feedback[0].px.x > 398.0, "the front stays at the wall");
    // The arm went on pushing past where a rigid block would have stopped it: the block
    // is squeezed against the wall.
    assert!(ee.x > 283.0, "ee {ee:?}");
    assert_eq!(p.arm_state(Left).mode, ArmMode::Operational);
}

pub const SQUEEZE: &str = r#"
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
[[object.grasps]]
arm = "right"
at = [80, 110]
[[object.feedback]]
id = "tail_top"
at = [0, 0]
[[object.feedback]]
id = "tail_mid"
at = [0, 60]
[[object.feedback]]
id = "tail_bottom"
at = [0, 120]
[[object.feedback]]
id = "centre"
at = [40, 60]
"#;

#[test]
fn sheet_held_by_two_arms_squeezes_through_a_narrower_gap() {
    let s = scenario(SQUEEZE);
    let mut p = Plant::new(&s, 1).unwrap();
    let mut d = Driver::default();
    let mut worst: f64 = 0.0;
    let mut straddle: f64 = 0.0;
    let mut tail_spread_in_gap = f64::INFINITY;
    // Bring the grasps together (100 px → 50 px apart), then pull through the gap.
    d.run(
        &mut p,
        1.0,
        |_| vec![(Left, [0.0, -0.025]), (Right, [0.0, 0.025])],
        |_, t| worst = worst.max(t.max_penetration_px),
    );
    d.run(
        &mut p,
        7.0,
        |_| vec![(Left, [0.05, 0.0]), (Right, [0.05, 0.0])],
        |p, t| {
            worst = worst.max(t.max_penetration_px);
            straddle = straddle.max(t.max_edge_penetration_px);
            let _ = p;
            // While the tail passes the gap, its corners are squeezed together.
            if (t.feedback[1].px.x - 320.0).abs() < 10.0 {
                tail_spread_in_gap =
                    tail_spread_in_gap.min(t.feedback[2].px.y - t.feedback[0].px.y);
            }
        },
    );
    let t = p.truth();
    eprintln!(
        "penetration {worst:.4}, straddle {straddle}, fb {:?}, strain {:.4}, modes {:?} {:?}",
        t.feedback.iter().map(|f| f.px).collect::<Vec<_>>(),
        t.max_strain,
        p.arm_state(Left).mode,
        p.arm_state(Right).mode
    );
    assert!(worst <= 0.05, "a particle went {worst} px into an obstacle");
    assert!(
        straddle <= 1.0,
        "an edge went {straddle} px into an obstacle"
    );
    for f in &t.feedback {
        assert!(
            f.px.x > 340.0,
            "{} is at {:?}, not through the gap",
            f.id,
            f.px
        );
    }
    assert!(
        tail_spread_in_gap < 80.0,
        "tail spread {tail_spread_in_gap} px in the gap"
    );
    assert!(t.max_strain < 0.05);
    assert_eq!(p.arm_state(Left).mode, ArmMode::Operational);
}

#[test]
fn strip_bend_angle_follows_end_motion_smoothly() {
    let s = scenario(
        r#"
[object]
kind = "strip"
origin = [200, 230]
size = [200, 20]
[[object.grasps]]
arm = "left"
at = [0, 10]
[[object.grasps]]
arm = "right"
at = [200, 10]
[[object.feedback]]
id = "a"
at = [0, 10]
[[object.feedback]]
id = "b"
at = [50, 10]
[[object.feedback]]
id = "c"
at = [100, 10]
[[object.feedback]]
id = "d"
at = [150, 10]
[[object.feedback]]
id = "e"
at = [200, 10]
"#,
    );
    let mut p = Plant::new(&s, 1).unwrap();
    let mut d = Driver::default();
    let ppm = 1000.0;
    let left = Point::new(200.0, 240.0);
    let dur = 4.0;
    let mut angles: Vec<[f64; 3]> = Vec::new();
    let mut k = 0usize;
    d.run(
        &mut p,
        dur,
        |p| {
            // Right end on a shrinking arc around the left end: 0 → 40°, radius 200 → 170 px.
            let t = (p.time_s() + 0.01).min(dur);
            let phi = (40f64).to_radians() * t / dur;
            let r = 200.0 - 30.0 * t / dur;
            let target = left + Point::new(phi.cos(), -phi.sin()) * r;
            let ee = p.arm_state(Right).ee_px;
            let mut v = (target - ee) * 10.0; // px/s
            if v.norm() > 95.0 {
                v = v * (95.0 / v.norm());
            }
            // Base frame of the right arm (yaw 0): x = image x, y = −image y.
            vec![(Right, [v.x / ppm, -v.y / ppm])]
        },
        |_, t| {
            k += 1;
            let a: Vec<f64> = t.bend_deg.iter().map(|b| 180.0 - b.deg).collect();
            angles.push([a[0], a[1], a[2]]);
        },
    );
    let bend_b: Vec<f64> = angles.iter().map(|a| a[0]).collect();
    eprintln!(
        "bend at b every 0.4 s: {:?}",
        bend_b.iter().step_by(40).collect::<Vec<_>>()
    );
    eprintln!("all: {:?}", angles.iter().step_by(40).collect::<Vec<_>>());
    let total = bend_b.last().unwrap() - bend_b[0];
    assert!(total > 10.0, "bends by {total}°");
    for w in bend_b.windows(2).skip(5) {
        assert!(w[1] - w[0] > -0.3, "not monotone: {} → {}", w[0], w[1]);
        assert!(w[1] - w[0] < 3.0, "jump: {} → {}", w[0], w[1]);
    }
    let _ = k;
}
