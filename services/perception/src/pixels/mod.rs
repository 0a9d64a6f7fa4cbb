//! Perception from camera pixels (`--source pixels`): the object's contour by segmentation
//! and the feedback points by pyramidal Lucas–Kanade, from [`CameraImage`]s.
//!
//! Per frame ([`PixelTracker::process`]):
//! 1. the frame is checked (encoding, size, `step`, buffer length, a newer `seq`): a frame
//!    that fails is refused with a typed [`FrameError`], counted, and changes nothing;
//! 2. its grey pyramid ([`image`]: 3 levels, normalised to a fixed mean, so a lighting gain
//!    does not move the grey levels);
//! 3. segmentation ([`segment`]): HSV threshold, closing over the arms, largest region,
//!    outer contour;
//! 4. the feedback points. On the first frame they are placed at the scenario's material
//!    points at rest (the paper's click). Then each good point is tracked from its
//!    *reference* (the frame and position where its patch was last taken) into this frame by
//!    [`lk::track`] (21 × 21 window, 3 levels, 30 iterations), starting at its last
//!    position; it stays good only when
//!    * tracking back from the result into the previous frame lands within
//!      [`FB_MAX_PX`] of its last position (forward–backward check),
//!    * its patch still correlates with the reference (NCC ≥ [`NCC_MIN`]),
//!    * it is seen: within [`ON_OBJECT_PX`] of a pixel of the object's colour, and not
//!      under another arm's gripper; a point within its own gripper's jaws at rest (the
//!      grasped material moves with the jaws) may be under that gripper instead; and it is
//!      inside the image.
//!
//!    A point whose patch has drifted from the reference (NCC < [`NCC_REFRESH`]) takes a new
//!    reference in this frame. A point that fails is **lost**: reported as `None` (never a
//!    guess), while its predicted position follows the good points' motion (inverse-distance
//!    weighted). Each later frame tries to **re-acquire** it: LK from its reference started
//!    at the prediction, accepted when the patch correlates (NCC ≥ [`REACQUIRE_NCC`]), lies
//!    within [`REACQUIRE_RADIUS_PX`] of the prediction and on the object. The reference
//!    stays the one taken while the point was tracked, so re-acquisitions do not chain.
//!
//! A point within its gripper's jaws at rest (within the jaws' radius of a grasp) is under
//! the gripper, which hides it; it moves with the jaws rigidly (the plant's grasp), so its
//! position is its gripper's plus its offset on the first frame. A point next to its
//! gripper (within [`GRIPPER_SLACK_PX`] beyond the jaws) is tracked, and may be under that
//! gripper's rim.
//!
//! A point whose window's material has shrunk below [`MIN_AREA_RATIO`] of its first area
//! (the affine warps' determinants) is lost: the cloth is folded there.
//!
//! The end-effector pixels come from the caller (the arm states through the calibration).

pub mod image;
pub mod lk;
pub mod segment;

use dom_proto::geom::Point;
use dom_proto::msg::plant::{CameraImage, ImageEncoding};
use dom_proto::scenario::ArmName;
use dom_proto::{Scenario, ScenarioError};
use image::{Gray, Pyramid};
use lk::{AffineTemplate, LkParams, Warp};
use segment::{Segmentation, Segmenter};
use std::sync::Arc;
use std::time::Instant;

/// Forward–backward check: the largest distance between a point's last position and where
/// tracking its result back lands, px.
pub const FB_MAX_PX: f64 = 1.0;
/// Least patch correlation with the reference for a good track.
pub const NCC_MIN: f32 = 0.8;
/// Below this correlation the point takes a new reference patch.
pub const NCC_REFRESH: f32 = 0.9;
/// Beyond this deformation of the window (any entry of its affine matrix off the identity)
/// the point takes a new reference patch.
pub const MAX_DEFORMATION: f32 = 0.3;
/// The largest drop of the window's fraction of visible object colour from the reference's
/// before the point counts as occluded.
pub const MAX_VISIBLE_DROP: f32 = 0.12;
/// Least patch correlation to re-acquire a lost point.
pub const REACQUIRE_NCC: f32 = 0.92;
/// The affine refinement uses the window's pixels within this of the object's visible
/// colour in the reference, px (so the object's silhouette edge counts, an arm does not).
pub const TEMPLATE_OBJECT_PX: f64 = 1.0;
/// A point whose window's material has shrunk below this fraction of its area on the first
/// frame is lost: the material there is folded over itself, and what the camera sees is
/// the layer on top.
pub const MIN_AREA_RATIO: f32 = 0.25;
/// Pyramid levels of the re-acquisition search (it starts at the prediction).
pub const REACQUIRE_LEVELS: usize = 1;
/// How far from its prediction a lost point may be re-acquired, px.
pub const REACQUIRE_RADIUS_PX: f64 = 6.0;
/// A good point lies within this of the object's closed mask, px.
pub const ON_OBJECT_PX: f64 = 3.0;
/// A point this much beyond a gripper's jaws' radius counts as under the gripper, px (the
/// gripper's body reaches beyond its jaws).
pub const GRIPPER_SLACK_PX: f64 = 6.0;

/// Why a frame was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    #[error("frame is {got_w}×{got_h} px, the camera is {w}×{h} px")]
    Size {
        w: usize,
        h: usize,
        got_w: u32,
        got_h: u32,
    },
    #[error("step {step} bytes is shorter than a row of {w} px")]
    Step { step: u32, w: usize },
    #[error("frame has {got} bytes, expected {expected}")]
    Truncated { expected: usize, got: usize },
    #[error("frame {seq} is not newer than the last frame {last}")]
    Stale { seq: u64, last: u64 },
}

/// Counters of the pixel tracker.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PixelCounters {
    /// Frames processed.
    pub frames: u64,
    /// Frames refused (see [`FrameError`]).
    pub refused: u64,
    /// Point-frames reported lost.
    pub lost: u64,
    /// Times a lost point was re-acquired.
    pub reacquired: u64,
    /// Times a good point was lost, by [`LostWhy`] (its index).
    pub lost_why: [u64; LostWhy::ALL.len()],
}

/// Why a good point was lost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LostWhy {
    /// Frame-to-frame LK failed (flat window, out of the image, diverged).
    Track = 0,
    /// The affine refinement against the reference failed.
    Affine,
    /// LK back into the previous frame failed.
    Backward,
    /// The forward–backward distance exceeded [`FB_MAX_PX`].
    ForwardBackward,
    /// The window's material shrank below [`MIN_AREA_RATIO`] (folded).
    Folded,
    /// The patch no longer correlates with the reference ([`NCC_MIN`]).
    Correlation,
    /// The window's visible object colour dropped by more than [`MAX_VISIBLE_DROP`].
    Occluded,
    /// Off the object's colour, under another gripper, or at the image border.
    Unseen,
}

impl LostWhy {
    pub const ALL: [LostWhy; 8] = [
        LostWhy::Track,
        LostWhy::Affine,
        LostWhy::Backward,
        LostWhy::ForwardBackward,
        LostWhy::Folded,
        LostWhy::Correlation,
        LostWhy::Occluded,
        LostWhy::Unseen,
    ];
    pub fn as_str(self) -> &'static str {
        match self {
            LostWhy::Track => "track",
            LostWhy::Affine => "affine",
            LostWhy::Backward => "backward",
            LostWhy::ForwardBackward => "forward_backward",
            LostWhy::Folded => "folded",
            LostWhy::Correlation => "correlation",
            LostWhy::Occluded => "occluded",
            LostWhy::Unseen => "unseen",
        }
    }
}

/// What one frame gave.
#[derive(Clone, Debug, Default)]
pub struct PixelFrame {
    /// Feedback points in scenario order; `None`: lost in this frame.
    pub feedback: Vec<Option<Point>>,
    /// The object's outer contour, px (empty: not found).
    pub contour: Vec<Point>,
    /// Wall time of the grey pyramid, segmentation and tracking, ms.
    pub pyramid_ms: f64,
    pub segment_ms: f64,
    pub track_ms: f64,
}

#[derive(Clone, Debug)]
struct Track {
    /// The last good position, or the prediction while lost, px.
    at: Point,
    good: bool,
    reference: Arc<Pyramid>,
    ref_at: Point,
    /// The affine matrix from the reference window to this frame's.
    m: [f32; 4],
    /// Fraction of the reference window that showed the object's colour.
    ref_visible: f32,
    /// Area of the reference window's material relative to the first frame's.
    ref_area: f32,
    /// The reference window prepared for the affine refinement (`None`: too flat).
    tpl: Option<Arc<AffineTemplate>>,
    /// The last frame's displacement, px (the next frame's first guess).
    vel: Point,
}

impl Track {
    /// Takes the window at `at` of `cur` as the new reference; `area` is the deformation
    /// (determinant) of the window from the old reference to it.
    fn rebase(
        &mut self,
        cur: &Arc<Pyramid>,
        at: Point,
        area: f32,
        seg: &Segmentation,
        half: usize,
    ) {
        self.ref_area *= area;
        self.reference = cur.clone();
        self.ref_at = at;
        self.m = Warp::at(at).m;
        self.ref_visible = seg.visible.fraction(at, half);
        self.tpl = template(cur, at, half, seg);
    }
}

/// The pixel tracker of one camera and scenario.
#[derive(Clone, Debug)]
pub struct PixelTracker {
    w: usize,
    h: usize,
    ids: Vec<String>,
    initial: Vec<Point>,
    /// Per point: the arm whose jaws hold it at rest.
    held_by: Vec<Option<ArmName>>,
    /// Per point: the arm whose gripper covers it at rest (jaws plus [`GRIPPER_SLACK_PX`]).
    near_by: Vec<Option<ArmName>>,
    /// Per held point: its offset from its gripper, px (set on the first frame with the
    /// gripper's position).
    held_offset: Vec<Option<Point>>,
    grippers: Vec<(ArmName, f64)>,
    lk: LkParams,
    segmenter: Segmenter,
    prev: Option<Arc<Pyramid>>,
    tracks: Vec<Track>,
    last_seq: Option<u64>,
    counters: PixelCounters,
}

impl PixelTracker {
    /// The tracker of `scenario`'s camera (image size), feedback points (initialised at
    /// their rest positions on the first frame) and grippers. Fails when the scenario has no
    /// object.
    pub fn new(scenario: &Scenario) -> Result<PixelTracker, ScenarioError> {
        let obj = scenario
            .object
            .as_ref()
            .ok_or_else(|| ScenarioError::Invalid {
                key: "object".into(),
                value: "nothing".into(),
                expected: "an object (pixel perception tracks its feedback points)".into(),
            })?;
        let (ids, initial) = obj.rest_feedback().into_iter().unzip();
        let grippers: Vec<(ArmName, f64)> = ArmName::ALL
            .iter()
            .map(|&a| (a, scenario.arm(a).gripper_radius_px + GRIPPER_SLACK_PX))
            .collect();
        // the arm whose grasp is within `slack` px beyond its jaws of each point, at rest
        let grasped = |slack: f64| -> Vec<Option<ArmName>> {
            obj.feedback
                .iter()
                .map(|f| {
                    obj.grasps
                        .iter()
                        .find(|g| f.at.dist(g.at) <= scenario.arm(g.arm).gripper_radius_px + slack)
                        .map(|g| g.arm)
                })
                .collect()
        };
        let held_by = grasped(0.0);
        let near_by = grasped(GRIPPER_SLACK_PX);
        Ok(PixelTracker {
            w: scenario.workspace.width.round().max(1.0) as usize,
            h: scenario.workspace.height.round().max(1.0) as usize,
            ids,
            initial,
            held_offset: vec![None; held_by.len()],
            held_by,
            near_by,
            grippers,
            lk: LkParams::default(),
            segmenter: Segmenter::new(),
            prev: None,
            tracks: Vec::new(),
            last_seq: None,
            counters: PixelCounters::default(),
        })
    }

    /// The feedback ids, in order.
    pub fn ids(&self) -> &[String] {
        &self.ids
    }
    /// The counters so far.
    pub fn counters(&self) -> PixelCounters {
        self.counters
    }

    fn check(&self, img: &CameraImage) -> Result<(), FrameError> {
        if img.width as usize != self.w || img.height as usize != self.h {
            return Err(FrameError::Size {
                w: self.w,
                h: self.h,
                got_w: img.width,
                got_h: img.height,
            });
        }
        let ImageEncoding::Rgb8 = img.encoding;
        if (img.step as usize) < 3 * self.w {
            return Err(FrameError::Step {
                step: img.step,
                w: self.w,
            });
        }
        let expected = img.step as usize * self.h;
        if img.data.len() != expected {
            return Err(FrameError::Truncated {
                expected,
                got: img.data.len(),
            });
        }
        if let Some(last) = self.last_seq {
            if img.seq <= last {
                return Err(FrameError::Stale { seq: img.seq, last });
            }
        }
        Ok(())
    }

    /// Processes one frame; `ee`: the end-effectors' image positions, px (from the arm
    /// states and the calibration). A refused frame ([`FrameError`]) is counted and changes
    /// nothing else.
    pub fn process(
        &mut self,
        img: &CameraImage,
        ee: &[(ArmName, Point)],
    ) -> Result<PixelFrame, FrameError> {
        if let Err(e) = self.check(img) {
            self.counters.refused += 1;
            return Err(e);
        }
        self.last_seq = Some(img.seq);
        self.counters.frames += 1;
        let (w, h, step) = (self.w, self.h, img.step as usize);
        let t0 = Instant::now();
        let cur = Arc::new(Pyramid::new(
            Gray::from_rgb8(&img.data, w, h, step),
            self.lk.levels,
        ));
        let t1 = Instant::now();
        let seg = self.segmenter.segment(&img.data, w, h, step);
        let t2 = Instant::now();
        match self.prev.take() {
            None => {
                self.tracks = (0..self.initial.len())
                    .map(|k| {
                        let p = self.initial[k];
                        Track {
                            at: p,
                            good: self.seen(k, p, &seg, ee),
                            reference: cur.clone(),
                            ref_at: p,
                            m: Warp::at(p).m,
                            ref_visible: seg.visible.fraction(p, self.lk.half),
                            ref_area: 1.0,
                            tpl: template(&cur, p, self.lk.half, &seg),
                            vel: Point::ZERO,
                        }
                    })
                    .collect();
            }
            Some(prev) => self.track_all(&prev, &cur, &seg, ee),
        }
        self.follow_grippers(ee);
        self.prev = Some(cur);
        let feedback: Vec<Option<Point>> =
            self.tracks.iter().map(|t| t.good.then_some(t.at)).collect();
        self.counters.lost += feedback.iter().filter(|p| p.is_none()).count() as u64;
        let t3 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        Ok(PixelFrame {
            feedback,
            contour: seg.contour,
            pyramid_ms: ms(t0, t1),
            segment_ms: ms(t1, t2),
            track_ms: ms(t2, t3),
        })
    }

    /// Whether point `k` is seen at `p` (module doc): inside the image, near the object's
    /// visible colour or under its own gripper, and under no other gripper.
    fn seen(&self, k: usize, p: Point, seg: &Segmentation, ee: &[(ArmName, Point)]) -> bool {
        let b = lk::BORDER_PX;
        let inside = p.x >= b && p.y >= b && p.x <= self.w as f64 - b && p.y <= self.h as f64 - b;
        let under = |arm: ArmName| {
            ee.iter().any(|&(a, e)| {
                a == arm
                    && self
                        .grippers
                        .iter()
                        .any(|&(g, r)| g == arm && p.dist(e) <= r)
            })
        };
        let own = self.near_by[k];
        let covered = ArmName::ALL.iter().any(|&a| Some(a) != own && under(a));
        let held = own.is_some_and(under);
        inside && !covered && (held || seg.visible.near(p, ON_OBJECT_PX))
    }

    /// Points held in a gripper's jaws move with it rigidly (the grasped material does not
    /// slide in the jaws): their position is the gripper's (from the arm state) plus their
    /// offset from it on the first frame both were known. Without the arm's state, LK's
    /// result stands.
    fn follow_grippers(&mut self, ee: &[(ArmName, Point)]) {
        let (w, h) = (self.w as f64, self.h as f64);
        for (k, t) in self.tracks.iter_mut().enumerate() {
            let Some(arm) = self.held_by[k] else { continue };
            let Some(&(_, e)) = ee.iter().find(|x| x.0 == arm) else {
                continue;
            };
            let off = *self.held_offset[k].get_or_insert(self.initial[k] - e);
            let p = e + off;
            let b = lk::BORDER_PX;
            t.good = p.x >= b && p.y >= b && p.x <= w - b && p.y <= h - b;
            t.at = p;
        }
    }

    /// Tracks good point `k` into `cur` (module doc); the error says why it is lost.
    fn track_one(
        &self,
        k: usize,
        prev: &Pyramid,
        cur: &Pyramid,
        seg: &Segmentation,
        ee: &[(ArmName, Point)],
    ) -> Result<(Warp, f32), LostWhy> {
        let t = &self.tracks[k];
        let lkp = &self.lk;
        let tpl = t.tpl.as_ref().ok_or(LostWhy::Affine)?;
        // first straight from the last warp moved by the last displacement; when that does
        // not hold, from a pyramidal frame-to-frame track
        let direct = tpl
            .refine(
                cur,
                Warp {
                    at: t.at + t.vel,
                    m: t.m,
                },
            )
            .ok()
            .filter(|(_, c)| *c >= NCC_MIN);
        let (w, c) = match direct {
            Some(r) => r,
            None => {
                let p1 = lk::track(prev, cur, t.at, t.at, lkp).map_err(|_| LostWhy::Track)?;
                tpl.refine(cur, Warp { at: p1, m: t.m })
                    .map_err(|_| LostWhy::Affine)?
            }
        };
        let back = lk::track(cur, prev, w.at, w.at, lkp).map_err(|_| LostWhy::Backward)?;
        let det = w.m[0] * w.m[3] - w.m[1] * w.m[2];
        if back.dist(t.at) > FB_MAX_PX {
            return Err(LostWhy::ForwardBackward);
        }
        if t.ref_area * det < MIN_AREA_RATIO {
            return Err(LostWhy::Folded);
        }
        if c < NCC_MIN {
            return Err(LostWhy::Correlation);
        }
        if seg.visible.fraction(w.at, lkp.half) < t.ref_visible - MAX_VISIBLE_DROP {
            return Err(LostWhy::Occluded);
        }
        if !self.seen(k, w.at, seg, ee) {
            return Err(LostWhy::Unseen);
        }
        Ok((w, c))
    }

    fn track_all(
        &mut self,
        prev: &Arc<Pyramid>,
        cur: &Arc<Pyramid>,
        seg: &Segmentation,
        ee: &[(ArmName, Point)],
    ) {
        let half = self.lk.half;
        // good points: frame to frame, refined against the reference, checked backwards
        let mut moved: Vec<(Point, Point)> = Vec::new();
        let was_good: Vec<bool> = self.tracks.iter().map(|t| t.good).collect();
        for k in 0..self.tracks.len() {
            if !self.tracks[k].good {
                continue;
            }
            let r = self.track_one(k, prev, cur, seg, ee);
            let t = &mut self.tracks[k];
            match r {
                Ok((w, c)) => {
                    moved.push((t.at, w.at));
                    t.vel = w.at - t.at;
                    t.at = w.at;
                    t.m = w.m;
                    if c < NCC_REFRESH || w.deformation() > MAX_DEFORMATION || t.tpl.is_none() {
                        let det = w.m[0] * w.m[3] - w.m[1] * w.m[2];
                        t.rebase(cur, w.at, det, seg, half);
                    }
                }
                Err(why) => {
                    t.good = false;
                    self.counters.lost_why[why as usize] += 1;
                }
            }
        }
        // lost points: follow the good points' motion, then try to re-acquire
        for (k, &was) in was_good.iter().enumerate() {
            if self.tracks[k].good {
                continue;
            }
            let at = predict(self.tracks[k].at, &moved);
            self.tracks[k].at = at;
            if was {
                continue;
            }
            let t = &self.tracks[k];
            // from the prediction, on level 0 only: what surrounded the point in an old
            // reference (an arm passing by) must not pull the search away on a coarse level
            let near = LkParams {
                levels: REACQUIRE_LEVELS,
                ..self.lk
            };
            let Some(tpl) = t.tpl.as_ref() else { continue };
            let found = lk::track(&t.reference, cur, t.ref_at, at, &near)
                .ok()
                .and_then(|p| tpl.refine(cur, Warp { at: p, m: t.m }).ok())
                .filter(|(w, c)| {
                    *c >= REACQUIRE_NCC
                        && w.at.dist(at) <= REACQUIRE_RADIUS_PX
                        && seg.visible.fraction(w.at, half) >= t.ref_visible - MAX_VISIBLE_DROP
                        && self.seen(k, w.at, seg, ee)
                });
            if let Some((w, _)) = found {
                let t = &mut self.tracks[k];
                t.at = w.at;
                t.good = true;
                t.vel = Point::ZERO;
                // the reference stays the last one taken while tracked: a re-acquisition
                // never becomes the template of the next one (no drift through them)
                t.m = w.m;
                self.counters.reacquired += 1;
            }
        }
    }
}

/// The affine template of the window at `at` of `cur`, of the pixels within
/// [`TEMPLATE_OBJECT_PX`] of the object's visible colour.
fn template(
    cur: &Pyramid,
    at: Point,
    half: usize,
    seg: &Segmentation,
) -> Option<Arc<AffineTemplate>> {
    AffineTemplate::new(cur, at, half, |p| seg.visible.near(p, TEMPLATE_OBJECT_PX)).map(Arc::new)
}

/// `p` moved by the inverse-square-distance weighted mean of the displacements `moved`
/// (from, to); unchanged when nothing moved.
fn predict(p: Point, moved: &[(Point, Point)]) -> Point {
    let (mut sw, mut sd) = (0.0, Point::ZERO);
    for &(a, b) in moved {
        let wgt = 1.0 / (1.0 + a.dist_sq(p));
        sw += wgt;
        sd += (b - a) * wgt;
    }
    if sw > 0.0 {
        p + sd * (1.0 / sw)
    } else {
        p
    }
}

#[cfg(test)]
mod tests;
