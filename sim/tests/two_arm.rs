//! Strain under two-arm motion: both grasps moving the way a controller moves them, in the
//! scenes of the dual-arm scenarios (the narrow-passage sheet and the foam-block strip).
//!
//! Regression for the strains of 677 % and 2877 % seen in closed-loop runs: the long-range
//! attachments of two grasps pulled apart (or of a grasp dragging the object round an
//! obstacle) put all the stretch into one edge away from both grasps, so neither arm felt its
//! pull limit and the arms tore the mesh.
mod common;
use common::{scenario, Driver};
use dom_proto::scenario::ArmName::{self, Left, Right};
use dom_proto::{Point, Scenario};
use dom_sim::{Plant, Truth};

/// Image scale of the test scenes (the default), px/m.
const PX_PER_M: f64 = 1000.0;
/// P gain of the scripted tracking, 1/s.
const GAIN_PER_S: f64 = 5.0;
/// Speed cap of the scripted tracking, px/s (below the arms' 0.1 m/s).
const SPEED_CAP_PX_S: f64 = 95.0;
/// Pull limits of the test materials (the defaults of a sheet and a strip).
const SHEET_PULL_LIMIT: f64 = 0.02;
const STRIP_PULL_LIMIT: f64 = 0.08;
/// Node spacing of the narrow-passage sheet (200 × 160 px at the default resolution), px.
const SHEET_SPACING_PX: f64 = 10.0;
/// How deep a mesh edge wrapped round a right-angled corner, both its nodes on the faces,
/// cuts the corner at most: half the edge's length over √2, px. The contact keeps particles
/// out of obstacles and corners out of edges, but an edge bent over a corner by the
/// material's tension cannot do better at this resolution.
const CORNER_CHORD_PX: f64 = SHEET_SPACING_PX / (2.0 * std::f64::consts::SQRT_2) + 0.05;

/// The scene of `sim/scenarios/narrow-passage.toml` (copied so that retargeting the shipped
/// task does not move these tests): three obstacles forming an 80 px and a 110 px passage,
/// a 200 × 160 px sheet held at two points 120 px apart.
const NARROW_PASSAGE: &str = r#"
[[obstacles]]
name = "E1"
polygon = [[300, 0], [360, 0], [360, 130], [300, 130]]
[[obstacles]]
name = "E2"
polygon = [[300, 210], [360, 210], [360, 290], [300, 290]]
[[obstacles]]
name = "E3"
polygon = [[300, 400], [360, 400], [360, 480], [300, 480]]
[object]
kind = "sheet"
origin = [40, 160]
size = [200, 160]
[[object.grasps]]
arm = "left"
at = [190, 20]
[[object.grasps]]
arm = "right"
at = [190, 140]
[[object.feedback]]
id = "s1"
at = [150, 15]
[[object.feedback]]
id = "s2"
at = [150, 145]
"#;

/// The scene of `sim/scenarios/foam-block.toml`: a 240 × 24 px foam strip held near both
/// ends, a foam block below its right half.
const FOAM_BLOCK: &str = r#"
[[obstacles]]
name = "foam"
polygon = [[230, 170], [300, 170], [300, 230], [230, 230]]
[object]
kind = "strip"
origin = [60, 120]
size = [240, 24]
[[object.grasps]]
arm = "left"
at = [10, 12]
[[object.grasps]]
arm = "right"
at = [230, 12]
[[object.feedback]]
id = "s1"
at = [120, 12]
"#;

/// Image velocity (px/s) as a base-frame command (m/s) of a yaw-0 arm.
fn base(v: Point) -> [f64; 2] {
    [v.x / PX_PER_M, -v.y / PX_PER_M]
}

/// P-control of `arm` towards `target` (px), as a controller tracking a path would.
fn track(p: &Plant, arm: ArmName, target: Point) -> (ArmName, [f64; 2]) {
    let mut v = (target - p.arm_state(arm).ee_px) * GAIN_PER_S;
    if v.norm() > SPEED_CAP_PX_S {
        v = v * (SPEED_CAP_PX_S / v.norm());
    }
    (arm, base(v))
}

/// What a run did: the worst strain, grasp separation over its rest value, penetrations,
/// and whether each arm was ever pull-limited.
#[derive(Debug, Default)]
struct Worst {
    strain: f64,
    separation: f64,
    penetration_px: f64,
    edge_penetration_px: f64,
    limited: [bool; 2],
}

fn run(
    s: &Scenario,
    seconds: f64,
    f: impl FnMut(&Plant) -> Vec<(ArmName, [f64; 2])>,
) -> (Plant, Worst) {
    let mut p = Plant::new(s, 1).expect("the test scene builds a plant");
    let t0 = p.truth();
    let rest = t0.ee[0].px.dist(t0.ee[1].px);
    let mut w = Worst::default();
    Driver::default().run(&mut p, seconds, f, |p, t| {
        w.strain = w.strain.max(t.max_strain);
        w.separation = w.separation.max(t.ee[0].px.dist(t.ee[1].px) / rest);
        w.penetration_px = w.penetration_px.max(t.max_penetration_px);
        w.edge_penetration_px = w.edge_penetration_px.max(t.max_edge_penetration_px);
        w.limited[0] |= p.arm_state(Left).pull_limited;
        w.limited[1] |= p.arm_state(Right).pull_limited;
    });
    eprintln!(
        "strain {:.4} separation {:.4} penetration {:.3} edge {:.3} limited {:?}",
        w.strain, w.separation, w.penetration_px, w.edge_penetration_px, w.limited
    );
    (p, w)
}

#[test]
fn grasps_pulled_apart_stall_at_the_pull_limit_with_the_stretch_spread() {
    let s = scenario(NARROW_PASSAGE);
    // One arm pulling away from the other, then both pulling apart.
    for moves in [[[0.0, 0.0], [0.0, -0.05]], [[0.0, 0.03], [0.0, -0.05]]] {
        let (p, w) = run(&s, 3.0, |_| vec![(Left, moves[0]), (Right, moves[1])]);
        // Before the fix: strain 14.9 (one edge 16 × its rest length), separation 2.24.
        assert!(
            w.strain < SHEET_PULL_LIMIT + 0.01,
            "strain {} with moves {moves:?}",
            w.strain
        );
        assert!(w.separation < 1.0 + SHEET_PULL_LIMIT + 0.01, "{w:?}");
        assert!(
            w.limited[1],
            "the pulling arm stalls against the taut sheet"
        );
        for arm in [Left, Right] {
            assert_eq!(p.arm_state(arm).mode, dom_sim::ArmMode::Operational);
        }
    }
}

#[test]
fn strip_pulled_apart_along_its_length_stalls_at_its_pull_limit() {
    let s = scenario(FOAM_BLOCK);
    let (_, w) = run(&s, 3.0, |_| {
        vec![(Left, [-0.03, 0.0]), (Right, [0.05, 0.0])]
    });
    // Before the fix: strain 15.4, separation 1.70.
    assert!(w.strain < STRIP_PULL_LIMIT + 0.02, "{w:?}");
    assert!(w.separation < 1.0 + STRIP_PULL_LIMIT + 0.01, "{w:?}");
    assert!(w.limited[0] && w.limited[1], "{w:?}");
}

#[test]
fn grasps_at_different_speeds_through_the_passage_keep_strain_bounded() {
    let s = scenario(NARROW_PASSAGE);
    // Bring the grasps together (120 → 50 px) in 2 s, then lead the sheet through the upper
    // passage (80 px between E1 and E2), the lower grasp 4/3 as fast as the upper one: the
    // grasps are never farther apart than at rest, the sheet wraps E2's corner.
    let (yl, yr) = (150.0, 200.0);
    let (p, w) = run(&s, 9.0, |p| {
        let t = p.time_s();
        let (l, r) = if t < 2.0 {
            let a = t / 2.0;
            (
                Point::new(230.0, 180.0).lerp(Point::new(250.0, yl), a),
                Point::new(230.0, 300.0).lerp(Point::new(250.0, yr), a),
            )
        } else {
            (
                Point::new(250.0, yl).lerp(Point::new(520.0, yl), ((t - 2.0) / 6.0).min(1.0)),
                Point::new(250.0, yr).lerp(Point::new(520.0, yr), ((t - 2.0) / 4.5).min(1.0)),
            )
        };
        vec![track(p, Left, l), track(p, Right, r)]
    });
    assert!(w.separation <= 1.0 + 1e-9, "{w:?}");
    // Local stretch where the squeezed sheet is dragged round E2's corner (one node spacing
    // bent over the corner); it stays far from a tear.
    assert!(w.strain < 0.2, "{w:?}");
    assert!(w.penetration_px <= 0.05, "{w:?}");
    assert!(w.edge_penetration_px <= CORNER_CHORD_PX, "{w:?}");
    let t: Truth = p.truth();
    for f in &t.feedback {
        assert!(
            f.px.x > 360.0,
            "{} at {:?} is not through the passage",
            f.id,
            f.px
        );
    }
    for arm in [Left, Right] {
        assert_eq!(p.arm_state(arm).mode, dom_sim::ArmMode::Operational);
    }
}

#[test]
fn sheet_dragged_against_an_obstacle_between_the_grasps_stalls_instead_of_tearing() {
    let s = scenario(NARROW_PASSAGE);
    // Both grasps straight on at the same speed, one above and one below E2: the sheet
    // between them is caught on E2 and wraps round its corners (the lower arm ends up
    // against E2 and faults; the upper one pulls on alone).
    let (_, w) = run(&s, 6.0, |_| vec![(Left, [0.05, 0.0]), (Right, [0.05, 0.0])]);
    // Before the fix: strain 5.1, and an edge 17 px deep in E2 (the sheet was being pulled
    // through it).
    assert!(w.strain < 0.25, "{w:?}");
    assert!(
        w.limited[0],
        "the upper arm feels the sheet caught on E2: {w:?}"
    );
    assert!(w.penetration_px <= 0.05, "{w:?}");
    assert!(w.edge_penetration_px <= CORNER_CHORD_PX, "{w:?}");
}

#[test]
fn bending_a_strip_by_bringing_its_ends_together_is_not_a_pull() {
    let s = scenario(FOAM_BLOCK);
    // Both ends moved down and towards each other (the first part of the bending move),
    // clear of the block: the strip bends in its plane, its outer edge stretched beyond the
    // pull limit and its inner edge compressed, with no net pull on either arm.
    let (_, w) = run(&s, 4.0, |p| {
        let a = p.time_s() / 9.0;
        vec![
            track(
                p,
                Left,
                Point::new(70.0, 132.0).lerp(Point::new(42.0, 209.0), a),
            ),
            track(
                p,
                Right,
                Point::new(290.0, 132.0).lerp(Point::new(205.0, 186.0), a),
            ),
        ]
    });
    assert_eq!(w.limited, [false, false], "{w:?}");
    assert!(w.strain < 0.15, "{w:?}");
}
