use super::*;
use dom_sim::pixels::{RenderOptions, Renderer, View};
use dom_sim::Plant;

const SCENARIO: &str = r#"
name = "pixels-perception-test"
[workspace]
width = 640
height = 480
[[obstacles]]
name = "E1"
polygon = [[520, 0], [600, 0], [600, 120], [520, 120]]
[object]
kind = "sheet"
origin = [200, 180]
size = [160, 100]
[[object.grasps]]
arm = "left"
at = [160, 50]
[[object.feedback]]
id = "a"
at = [20, 20]
[[object.feedback]]
id = "b"
at = [80, 50]
[[object.feedback]]
id = "c"
at = [140, 80]
[[object.feedback]]
id = "d"
at = [30, 85]
[task]
features = [ { kind = "point", point = "a", target = [400, 240] } ]
"#;

fn scenario() -> Scenario {
    Scenario::from_toml_str(SCENARIO).expect("test scenario is valid")
}

/// A sequence rendered from the plant's mesh moved rigidly: frame k is the rest shape
/// rotated by `k · rot` rad about its centre and moved by `k · v` px.
struct Rigid {
    rest_img: Vec<Point>,
    rest: Vec<Point>,
    tris: Vec<[usize; 3]>,
    feedback: Vec<Point>,
    centre: Point,
}

impl Rigid {
    fn new(s: &Scenario) -> Rigid {
        let p = Plant::new(s, 1).unwrap();
        let obj = s.object.as_ref().unwrap();
        let feedback: Vec<Point> = obj.rest_feedback().into_iter().map(|f| f.1).collect();
        Rigid {
            rest_img: p.particles().to_vec(),
            rest: p.rest_frame().to_vec(),
            tris: p.triangles().to_vec(),
            centre: Point::new(280.0, 230.0),
            feedback,
        }
    }
    fn at(&self, q: Point, k: f64, v: Point, rot: f64) -> Point {
        self.centre + (q - self.centre).rotated(k * rot) + v * k
    }
    fn frame(
        &self,
        r: &mut Renderer,
        k: u64,
        v: Point,
        rot: f64,
        ee: &[(ArmName, Point)],
    ) -> (CameraImage, Vec<Point>) {
        let x: Vec<Point> = self
            .rest_img
            .iter()
            .map(|&q| self.at(q, k as f64, v, rot))
            .collect();
        let view = View {
            particles: &x,
            rest: &self.rest,
            triangles: &self.tris,
            chain_radius: 0.0,
            ee,
        };
        let truth = self
            .feedback
            .iter()
            .map(|&q| self.at(q, k as f64, v, rot))
            .collect();
        (r.render(k, k * 40_000_000, &view), truth)
    }
}

/// Per frame, per point: (reported, truth).
type Frames = Vec<Vec<(Option<Point>, Point)>>;

/// Tracks `n` frames; returns per frame the (reported, truth) pairs.
fn run(
    opts: RenderOptions,
    n: u64,
    v: Point,
    rot: f64,
    ee: impl Fn(u64) -> Vec<(ArmName, Point)>,
) -> (PixelTracker, Frames) {
    let s = scenario();
    let rig = Rigid::new(&s);
    let mut r = Renderer::new(&s, 5, opts);
    let mut t = PixelTracker::new(&s).unwrap();
    let mut out = Vec::new();
    for k in 0..n {
        let e = ee(k);
        let (img, truth) = rig.frame(&mut r, k, v, rot, &e);
        let f = t.process(&img, &e).unwrap();
        out.push(f.feedback.into_iter().zip(truth).collect());
    }
    (t, out)
}

fn far() -> Vec<(ArmName, Point)> {
    vec![(ArmName::Left, Point::new(40.0, 440.0))]
}

fn worst_good_error(frames: &[Vec<(Option<Point>, Point)>]) -> f64 {
    frames
        .iter()
        .flatten()
        .filter_map(|(p, t)| p.map(|p| p.dist(*t)))
        .fold(0.0, f64::max)
}

#[test]
fn a_known_motion_is_tracked_to_subpixel() {
    let (t, frames) = run(
        RenderOptions::default(),
        40,
        Point::new(1.6, 0.9),
        0.004,
        |_| far(),
    );
    for f in &frames {
        assert!(f.iter().all(|(p, _)| p.is_some()), "no point lost: {f:?}");
    }
    let worst = worst_good_error(&frames);
    assert!(worst < 0.6, "worst error {worst} px");
    assert_eq!(t.counters().lost, 0);
}

#[test]
fn a_sudden_lighting_change_does_not_lose_the_points() {
    let opts = RenderOptions {
        light_step: Some((0.4, 1.35)),
        ..RenderOptions::default()
    };
    let (_, frames) = run(opts, 20, Point::new(1.0, -0.5), 0.0, |_| far());
    for f in &frames {
        assert!(f.iter().all(|(p, _)| p.is_some()), "no point lost: {f:?}");
    }
    assert!(worst_good_error(&frames) < 0.6);
}

#[test]
fn a_point_leaving_the_image_is_flagged() {
    // right by 8 px a frame: c (rest x 340) leaves the 640 px image after ~38 frames
    let (_, frames) = run(
        RenderOptions::default(),
        45,
        Point::new(8.0, 0.0),
        0.0,
        |_| far(),
    );
    let last = frames.last().unwrap();
    assert!(last[2].1.x > 640.0);
    assert_eq!(last[2].0, None, "c left the image");
    assert!(worst_good_error(&frames) < 1.0);
}

#[test]
fn a_gripper_passing_over_a_point_is_tracked_through_or_flagged_then_reacquired() {
    // a second gripper (the right arm) sweeps over b at rest (280, 230), frames 8–20
    let sweep = |k: u64| {
        let mut e = far();
        if (8..=20).contains(&k) {
            let x = 240.0 + (k - 8) as f64 * 6.0;
            e.push((ArmName::Right, Point::new(x, 232.0)));
        } else {
            e.push((ArmName::Right, Point::new(600.0, 440.0)));
        }
        e
    };
    let (t, frames) = run(
        RenderOptions::default(),
        40,
        Point::new(0.5, 0.3),
        0.0,
        sweep,
    );
    let worst = worst_good_error(&frames);
    assert!(worst < 2.0, "a point reported good is {worst} px off");
    let b_lost = frames.iter().filter(|f| f[1].0.is_none()).count();
    assert!(b_lost > 0, "b was under the gripper");
    assert!(frames.last().unwrap()[1].0.is_some(), "b re-acquired");
    assert!(t.counters().reacquired > 0);
}

#[test]
fn corrupt_frames_are_refused_and_counted() {
    let s = scenario();
    let rig = Rigid::new(&s);
    let mut r = Renderer::new(&s, 5, RenderOptions::default());
    let mut t = PixelTracker::new(&s).unwrap();
    let (img, _) = rig.frame(&mut r, 1, Point::ZERO, 0.0, &far());
    let mut short = img.clone();
    short.data.truncate(1000);
    assert!(matches!(
        t.process(&short, &far()),
        Err(FrameError::Truncated { .. })
    ));
    let mut small = img.clone();
    small.width = 320;
    assert!(matches!(
        t.process(&small, &far()),
        Err(FrameError::Size { .. })
    ));
    let mut step = img.clone();
    step.step = 10;
    assert!(matches!(
        t.process(&step, &far()),
        Err(FrameError::Step { .. })
    ));
    assert_eq!(t.counters().refused, 3);
    assert_eq!(t.counters().frames, 0);
    let f = t.process(&img, &far()).unwrap();
    assert!(f.feedback.iter().all(|p| p.is_some()));
    assert!(matches!(
        t.process(&img, &far()),
        Err(FrameError::Stale { .. })
    ));
    assert_eq!(t.counters().refused, 4);
    // garbage bytes of the right length: no panic, nothing found
    let mut noise = img.clone();
    noise.seq = 9;
    for (k, b) in noise.data.iter_mut().enumerate() {
        *b = (k.wrapping_mul(2_654_435_761) >> 13) as u8;
    }
    let _ = t.process(&noise, &far()).unwrap();
}

#[test]
fn the_contour_is_the_silhouette_even_under_a_forearm() {
    let s = scenario();
    let rig = Rigid::new(&s);
    let mut r = Renderer::new(&s, 5, RenderOptions::default());
    // the right arm's forearm lies across the sheet from a gripper at its middle
    let e = vec![
        (ArmName::Left, Point::new(40.0, 440.0)),
        (ArmName::Right, Point::new(280.0, 230.0)),
    ];
    let (img, _) = rig.frame(&mut r, 0, Point::ZERO, 0.0, &e);
    let mut seg = segment::Segmenter::new();
    let c = seg.segment(&img.data, 640, 480, img.step as usize).contour;
    let poly = dom_proto::Polygon::new(c).unwrap();
    // the sheet is 160 × 100 px at (200, 180); pixel centres lie ½ px inside its edges
    let a = poly.area();
    assert!((a - 159.0 * 99.0).abs() < 0.02 * 160.0 * 100.0, "area {a}");
    let bb = poly.aabb();
    assert!(
        (bb.min.x - 200.5).abs() < 1.0 && (bb.max.y - 279.5).abs() < 1.0,
        "{bb:?}"
    );
}
