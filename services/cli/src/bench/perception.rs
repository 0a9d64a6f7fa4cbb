//! `dom bench perception`: the camera from pixels, per frame, in this process on one thread.
//!
//! * `render`: the plant's rendered camera (sim/src/pixels) of one frame, 640 × 480, of the
//!   narrow-passage sheet being dragged (its two grippers and forearms in view);
//! * `camera_encode`, `camera_decode`: the `dom.CameraImage` JSON envelope (base64 RGB8) of
//!   one frame, both ways (what crosses Zenoh);
//! * `perception_pixels`: [`dom_perception::pixels::PixelTracker::process`] of one frame, with
//!   10 feedback points spread over the sheet: grey pyramid, segmentation and tracking, p50
//!   and p99 over the frames, and its parts (`_pyramid`, `_segment`, `_track`);
//! * the tracking accuracy ([`accuracy`]): for every closed-loop task scenario, the arms
//!   follow a scripted slow figure together (a Lissajous of [`SCRIPT_SPEED_M_S`]) for
//!   [`ACCURACY_FRAMES`] frames, and each reported point is compared with the plant's truth.

use dom_perception::pixels::PixelTracker;
use dom_proto::bench::{percentile, BenchFigure};
use dom_proto::geom::Point;
use dom_proto::msg::plant::CameraImage;
use dom_proto::scenario::{ArmName, FeedbackSpec};
use dom_proto::wire::{decode, encode};
use dom_proto::Scenario;
use dom_sim::pixels::{RenderOptions, Renderer, View};
use dom_sim::{ArmCommand, Plant};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Scenario of the per-frame figures.
pub const FRAME_SCENARIO: &str = "sim/scenarios/narrow-passage.toml";
/// Frames timed per figure.
pub const FRAMES: usize = 200;
/// Feedback points of `perception_pixels`.
pub const BENCH_POINTS: usize = 10;
/// Frames of each accuracy run (at the control rate: 10 s at 25 Hz).
pub const ACCURACY_FRAMES: usize = 250;
/// Speed of the scripted arm motion, m/s.
pub const SCRIPT_SPEED_M_S: f64 = 0.02;

/// The scripted image-space velocity of every grasping arm at time `t_s`, px/s: a slow
/// Lissajous figure of [`SCRIPT_SPEED_M_S`], the same for all arms (the object is carried,
/// turned and dragged against what is in its way, as a task does; not crumpled by arms
/// moving apart).
fn script_velocity(t_s: f64, px_per_m: f64) -> Point {
    Point::new((0.6 * t_s).cos(), (0.9 * t_s).sin()) * (SCRIPT_SPEED_M_S * px_per_m)
}

/// One frame of a scripted run: the image and the true feedback points.
struct Frame {
    /// Whether a mesh triangle is folded over (its orientation flipped from rest): the
    /// picture is then the layer drawn last, not necessarily the material tracked.
    folded: bool,
    image: CameraImage,
    truth: Vec<Point>,
    /// The true silhouette (the mesh's outer boundary), px.
    silhouette: Vec<Point>,
    ee: Vec<(ArmName, Point)>,
    render_ms: f64,
}

/// Drives the plant of `s` by the script for `n` frames, rendering each.
fn scripted(s: &Scenario, seed: u64, n: usize) -> anyhow::Result<Vec<Frame>> {
    let mut plant = Plant::new(s, seed)?;
    let mut renderer = Renderer::new(s, seed, RenderOptions::default());
    let arms: Vec<ArmName> = s.object.as_ref().map(|o| o.arms()).unwrap_or_default();
    let dt = 1.0 / s.control.rate_hz;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let truth = plant.truth();
        let ee: Vec<(ArmName, Point)> = truth.ee.iter().map(|e| (e.arm, e.px)).collect();
        let view = View {
            particles: plant.particles(),
            rest: plant.rest_frame(),
            triangles: plant.triangles(),
            chain_radius: plant.chain_radius(),
            ee: &ee,
        };
        let t0 = Instant::now();
        let image = renderer.render(k as u64, plant.time_ns(), &view);
        let render_ms = t0.elapsed().as_secs_f64() * 1e3;
        let (x, r) = (plant.particles(), plant.rest_frame());
        let area =
            |p: &[dom_proto::Point], t: &[usize; 3]| (p[t[1]] - p[t[0]]).cross(p[t[2]] - p[t[0]]);
        let folded = plant
            .triangles()
            .iter()
            .any(|t| area(x, t) * area(r, t) <= 0.0);
        out.push(Frame {
            silhouette: plant.observe().contour,
            folded,
            image,
            truth: truth.feedback.iter().map(|p| p.px).collect(),
            ee,
            render_ms,
        });
        let ppm = s.workspace.px_per_m;
        let v = script_velocity(plant.time_s(), ppm);
        for &a in &arms {
            let cmd = ArmCommand {
                seq: k as u64 + 1,
                stamp_ns: plant.time_ns(),
                velocity_m_s: s.arm(a).image_vec_to_base(v, ppm),
            };
            // a faulted arm refuses: it stays where it stopped
            let _ = plant.command(a, cmd);
        }
        plant.step(dt)?;
    }
    Ok(out)
}

/// `s` with feedback points added on a grid over its object up to [`BENCH_POINTS`].
fn with_grid_points(s: &Scenario) -> Scenario {
    let mut s = s.clone();
    if let Some(o) = s.object.as_mut() {
        let (w, h) = (o.size[0], o.size[1]);
        let have = o.feedback.len();
        o.feedback.extend((have..BENCH_POINTS).map(|k| {
            let (i, j) = (k % 5, k / 5 % 2);
            FeedbackSpec {
                id: format!("grid{k}"),
                at: Point::new(w * (0.1 + 0.2 * i as f64), h * (0.3 + 0.4 * j as f64)),
            }
        }));
    }
    s
}

fn figure(name: &str, samples: &[f64]) -> BenchFigure {
    let mut v = samples.to_vec();
    v.sort_by(f64::total_cmp);
    let mut f = BenchFigure::from_samples(name, &v);
    f.p50_ms = Some(percentile(&v, 0.5));
    f.p99_ms = Some(percentile(&v, 0.99));
    f
}

/// The per-frame figures (module doc).
pub fn figures(filter: Option<&str>) -> anyhow::Result<Vec<BenchFigure>> {
    let wanted = |n: &str| filter.is_none_or(|f| n.contains(f));
    let s = with_grid_points(&Scenario::load(FRAME_SCENARIO)?);
    let frames = scripted(&s, 1, FRAMES)?;
    let mut out = Vec::new();
    if wanted("render") {
        let v: Vec<f64> = frames.iter().map(|f| f.render_ms).collect();
        out.push(figure("render", &v));
    }
    if wanted("camera_encode") || wanted("camera_decode") {
        let (mut enc, mut dec) = (Vec::new(), Vec::new());
        for (k, f) in frames.iter().enumerate().take(50) {
            let t0 = Instant::now();
            let bytes = encode(k as u64, f.image.stamp_ns, &f.image);
            let t1 = Instant::now();
            let back = decode::<CameraImage>(&bytes)?;
            let t2 = Instant::now();
            anyhow::ensure!(back.body == f.image, "the image does not survive the wire");
            enc.push((t1 - t0).as_secs_f64() * 1e3);
            dec.push((t2 - t1).as_secs_f64() * 1e3);
        }
        out.push(figure("camera_encode", &enc));
        out.push(figure("camera_decode", &dec));
    }
    if wanted("perception_pixels") {
        let mut t = PixelTracker::new(&s)?;
        let mut v = Vec::with_capacity(frames.len());
        let (mut pyr, mut seg, mut trk) = (Vec::new(), Vec::new(), Vec::new());
        for f in &frames {
            let t0 = Instant::now();
            let r = t.process(&f.image, &f.ee)?;
            v.push(t0.elapsed().as_secs_f64() * 1e3);
            pyr.push(r.pyramid_ms);
            seg.push(r.segment_ms);
            trk.push(r.track_ms);
        }
        out.push(figure("perception_pixels", &v));
        out.push(figure("perception_pixels_pyramid", &pyr));
        out.push(figure("perception_pixels_segment", &seg));
        out.push(figure("perception_pixels_track", &trk));
    }
    Ok(out)
}

/// Tracking accuracy of one scenario (module doc).
#[derive(Clone, Debug, Serialize)]
pub struct Accuracy {
    pub scenario: String,
    pub frames: usize,
    pub points: usize,
    /// Reported (good) point-frames.
    pub good: usize,
    /// Point-frames flagged lost.
    pub lost: usize,
    /// Error of the good points against truth, px.
    pub p50_px: f64,
    pub p95_px: f64,
    pub max_px: f64,
    /// Good point-frames more than 8 px off.
    pub over_8px: usize,
    pub reacquired: u64,
    /// Per frame the farthest vertex of the segmented contour from the true silhouette's
    /// boundary, px: median and 95th percentile over the frames.
    pub contour_p50_px: f64,
    pub contour_p95_px: f64,
    /// Frames in which the simulated mesh is folded over itself somewhere.
    pub folded_frames: usize,
    /// Error of the good points in the frames with no fold, px.
    pub p95_unfolded_px: f64,
    /// Good points lost, by why (dom_perception::pixels::LostWhy).
    pub lost_why: std::collections::BTreeMap<&'static str, u64>,
}

/// The accuracy of every closed-loop task scenario in `dir` (module doc).
pub fn accuracy(dir: &Path, seed: u64) -> anyhow::Result<Vec<Accuracy>> {
    let mut out = Vec::new();
    for (_, s) in crate::suite::closed_loop_scenarios(dir)? {
        if crate::suite::planning_only(&s) {
            continue;
        }
        let frames = scripted(&s, seed, ACCURACY_FRAMES)?;
        let mut t = PixelTracker::new(&s)?;
        let (mut err, mut lost, mut unfolded) = (Vec::new(), 0, Vec::new());
        let mut contour = Vec::new();
        for f in &frames {
            let r = t.process(&f.image, &f.ee)?;
            if let Ok(sil) = dom_proto::Polygon::new(f.silhouette.clone()) {
                let far = r
                    .contour
                    .iter()
                    .map(|&q| sil.distance(q))
                    .fold(0.0, f64::max);
                contour.push(far);
            }
            for (p, q) in r.feedback.iter().zip(&f.truth) {
                match p {
                    Some(p) => {
                        err.push(p.dist(*q));
                        if !f.folded {
                            unfolded.push(p.dist(*q));
                        }
                    }
                    None => lost += 1,
                }
            }
        }
        err.sort_by(f64::total_cmp);
        unfolded.sort_by(f64::total_cmp);
        contour.sort_by(f64::total_cmp);
        out.push(Accuracy {
            scenario: s.name.clone(),
            frames: frames.len(),
            points: t.ids().len(),
            good: err.len(),
            lost,
            p50_px: percentile(&err, 0.5),
            p95_px: percentile(&err, 0.95),
            max_px: err.last().copied().unwrap_or(0.0),
            over_8px: err.iter().filter(|&&e| e > 8.0).count(),
            reacquired: t.counters().reacquired,
            contour_p50_px: percentile(&contour, 0.5),
            contour_p95_px: percentile(&contour, 0.95),
            folded_frames: frames.iter().filter(|f| f.folded).count(),
            p95_unfolded_px: percentile(&unfolded, 0.95),
            lost_why: dom_perception::pixels::LostWhy::ALL
                .iter()
                .map(|w| (w.as_str(), t.counters().lost_why[*w as usize]))
                .filter(|w| w.1 > 0)
                .collect(),
        });
    }
    Ok(out)
}
