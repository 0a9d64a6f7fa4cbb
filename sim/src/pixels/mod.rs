//! The rendered top-down camera: what a real camera would see of the plant, as an RGB8
//! [`CameraImage`] on `plant/camera`.
//!
//! A frame, drawn in this order and sampled at pixel centres:
//! 1. the table ([`TABLE_RGB`], uniform, so that only the object and the obstacles carry
//!    image gradients) and the scenario's obstacles ([`OBSTACLE_RGB`]), drawn once;
//! 2. the object: every mesh triangle (a chain: a capsule of its radius per segment),
//!    coloured by a printed texture looked up at the material point under the pixel (its
//!    rest-frame position), so the print moves and stretches with the material and gives
//!    Lucas–Kanade something to track. The print keeps the object's hue ([`OBJECT_RGB`],
//!    strongly saturated) and varies its brightness;
//! 3. each arm: its forearm (a capsule [`FOREARM_WIDTH_PX`] wide, the last
//!    [`FOREARM_LENGTH_PX`] towards its base) and its gripper (a disc of the gripper's radius
//!    plus [`GRIPPER_RIM_PX`]), occluding what is under them;
//! 4. the lighting gain ([`RenderOptions::light_gain`]: a slow drift, an optional step) and
//!    Gaussian camera noise ([`RenderOptions::noise_sigma`] grey levels), then an optional
//!    3×3 blur.
//!
//! Deterministic: the same scenario, seed and plant states give the same bytes.

pub mod raster;
mod texture;

use dom_proto::geom::Point;
use dom_proto::msg::plant::{CameraImage, ImageEncoding};
use dom_proto::scenario::ArmName;
use dom_proto::{Rng, Scenario};
use raster::Canvas;
pub use texture::Texture;

/// The table, RGB.
pub const TABLE_RGB: [u8; 3] = [196, 186, 168];
/// Obstacles, RGB.
pub const OBSTACLE_RGB: [u8; 3] = [92, 94, 100];
/// The object's printed colour at full brightness, RGB (hue about 218°, saturation 0.74).
pub const OBJECT_RGB: [u8; 3] = [62, 118, 238];
/// The darkest the print goes, as a fraction of [`OBJECT_RGB`].
pub const PRINT_MIN_BRIGHTNESS: f64 = 0.42;
/// Forearms, RGB (light grey, unsaturated).
pub const FOREARM_RGB: [u8; 3] = [222, 224, 228];
/// Grippers, RGB (dark grey).
pub const GRIPPER_RGB: [u8; 3] = [58, 60, 66];
/// Width of a forearm seen from the top, px.
pub const FOREARM_WIDTH_PX: f64 = 12.0;
/// Length of forearm drawn from the end-effector towards the arm's base, px.
pub const FOREARM_LENGTH_PX: f64 = 90.0;
/// How far a gripper's disc reaches beyond its jaws' radius, px.
pub const GRIPPER_RIM_PX: f64 = 4.0;
/// Default camera noise, grey levels (standard deviation per channel).
pub const DEFAULT_NOISE_SIGMA: f64 = 2.0;
/// Default amplitude of the slow lighting drift (a fraction of the gain).
pub const DEFAULT_DRIFT_AMPLITUDE: f64 = 0.04;
/// Default period of the lighting drift, s.
pub const DEFAULT_DRIFT_PERIOD_S: f64 = 20.0;
/// RNG stream of the rendered camera's noise (the tracker's camera uses stream 1).
pub const PIXELS_STREAM: u64 = 2;
/// Extra noise samples beyond one frame's bytes, so each frame takes its noise from a
/// random offset into one table.
const NOISE_SLACK: usize = 1 << 16;

/// How the camera looks.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Camera noise, grey levels per channel (standard deviation); 0: none.
    pub noise_sigma: f64,
    /// Amplitude of the sinusoidal lighting drift, as a fraction of the gain.
    pub drift_amplitude: f64,
    /// Period of the lighting drift, s.
    pub drift_period_s: f64,
    /// A sudden lighting change: from this time on (s) the gain is multiplied by the factor.
    pub light_step: Option<(f64, f64)>,
    /// A 3×3 binomial blur after the noise.
    pub blur: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            noise_sigma: DEFAULT_NOISE_SIGMA,
            drift_amplitude: DEFAULT_DRIFT_AMPLITUDE,
            drift_period_s: DEFAULT_DRIFT_PERIOD_S,
            light_step: None,
            blur: false,
        }
    }
}

impl RenderOptions {
    /// No noise, no drift, no blur: the bare picture (tests).
    pub fn clean() -> RenderOptions {
        RenderOptions {
            noise_sigma: 0.0,
            drift_amplitude: 0.0,
            ..RenderOptions::default()
        }
    }

    /// The lighting gain at plant time `t_s`.
    pub fn light_gain(&self, t_s: f64) -> f64 {
        let drift = if self.drift_period_s > 0.0 {
            self.drift_amplitude * (std::f64::consts::TAU * t_s / self.drift_period_s).sin()
        } else {
            0.0
        };
        let step = match self.light_step {
            Some((at, f)) if t_s >= at => f,
            _ => 1.0,
        };
        (1.0 + drift) * step
    }
}

/// What the camera sees of the plant at one instant.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// Particle positions, px.
    pub particles: &'a [Point],
    /// Particle rest-frame positions (the material coordinates the print is laid on), px.
    pub rest: &'a [Point],
    /// Triangles of the mesh (empty for a chain).
    pub triangles: &'a [[usize; 3]],
    /// Half the thickness of a chain, px (a grid: 0).
    pub chain_radius: f64,
    /// End-effector positions, px.
    pub ee: &'a [(ArmName, Point)],
}

#[derive(Clone, Debug)]
struct ArmLook {
    arm: ArmName,
    base_px: Point,
    gripper_r: f64,
}

/// The camera renderer of one scenario.
#[derive(Clone, Debug)]
pub struct Renderer {
    w: usize,
    h: usize,
    background: Vec<u8>,
    texture: Texture,
    arms: Vec<ArmLook>,
    noise: Vec<i8>,
    rng: Rng,
    opts: RenderOptions,
}

impl Renderer {
    /// The renderer of `scenario` (its image size, obstacles, object and arms); `seed`
    /// drives the noise. Image sides are clamped to 1..=[`dom_proto::msg::plant::MAX_IMAGE_SIDE_PX`].
    pub fn new(scenario: &Scenario, seed: u64, opts: RenderOptions) -> Renderer {
        let max = dom_proto::msg::plant::MAX_IMAGE_SIDE_PX as f64;
        let w = scenario.workspace.width.round().clamp(1.0, max) as usize;
        let h = scenario.workspace.height.round().clamp(1.0, max) as usize;
        let mut background: Vec<u8> = TABLE_RGB.iter().copied().cycle().take(3 * w * h).collect();
        let mut cv = Canvas {
            w,
            h,
            px: &mut background,
        };
        for o in scenario.scene().user_obstacles() {
            cv.polygon(o.polygon.vertices(), OBSTACLE_RGB);
        }
        let (size, margin) = match &scenario.object {
            Some(o) => (Point::new(o.size[0], o.size[1]), o.size[1].max(8.0)),
            None => (Point::new(1.0, 1.0), 8.0),
        };
        let arms = ArmName::ALL
            .iter()
            .map(|&a| {
                let spec = scenario.arm(a);
                ArmLook {
                    arm: a,
                    base_px: spec.base_px,
                    gripper_r: spec.gripper_radius_px + GRIPPER_RIM_PX,
                }
            })
            .collect();
        let mut rng = Rng::derive(seed, PIXELS_STREAM);
        let sigma = opts.noise_sigma.max(0.0);
        let noise = if sigma > 0.0 {
            (0..3 * w * h + NOISE_SLACK)
                .map(|_| (rng.normal() * sigma).round().clamp(-127.0, 127.0) as i8)
                .collect()
        } else {
            Vec::new()
        };
        Renderer {
            w,
            h,
            background,
            texture: Texture::new(size, margin),
            arms,
            noise,
            rng,
            opts,
        }
    }

    /// Image width, px.
    pub fn width(&self) -> usize {
        self.w
    }
    /// Image height, px.
    pub fn height(&self) -> usize {
        self.h
    }
    /// The options it renders with.
    pub fn options(&self) -> &RenderOptions {
        &self.opts
    }
    /// The print on the object.
    pub fn texture(&self) -> &Texture {
        &self.texture
    }

    /// Renders frame `seq` of `view` at plant time `stamp_ns`.
    pub fn render(&mut self, seq: u64, stamp_ns: u64, view: &View) -> CameraImage {
        let mut px = self.background.clone();
        let mut cv = Canvas {
            w: self.w,
            h: self.h,
            px: &mut px,
        };
        self.draw_object(&mut cv, view);
        self.draw_arms(&mut cv, view);
        let gain = self.opts.light_gain(stamp_ns as f64 * 1e-9);
        self.expose(&mut px, gain);
        if self.opts.blur {
            blur3(&mut px, self.w, self.h);
        }
        CameraImage {
            seq,
            stamp_ns,
            frame_id: "camera".to_string(),
            width: self.w as u32,
            height: self.h as u32,
            encoding: ImageEncoding::Rgb8,
            step: 3 * self.w as u32,
            data: px,
        }
    }

    fn draw_object(&self, cv: &mut Canvas, v: &View) {
        let (x, r) = (v.particles, v.rest);
        if x.len() != r.len() {
            return;
        }
        let tex = &self.texture;
        for t in v.triangles {
            if t.iter().any(|&k| k >= x.len()) {
                continue;
            }
            let (ra, rb, rc) = (r[t[0]], r[t[1]], r[t[2]]);
            cv.triangle_with([x[t[0]], x[t[1]], x[t[2]]], |l| {
                let m = ra * l[0] + rb * l[1] + rc * l[2];
                print_rgb(tex.sample(m))
            });
        }
        if v.triangles.is_empty() && v.chain_radius > 0.0 {
            for k in 1..x.len() {
                let (ra, rb) = (r[k - 1], r[k]);
                let n = (rb - ra).normalized().map_or(Point::ZERO, Point::perp);
                cv.capsule_with(x[k - 1], x[k], v.chain_radius, |t, s| {
                    Some(print_rgb(tex.sample(ra.lerp(rb, t) + n * s)))
                });
            }
        }
    }

    fn draw_arms(&self, cv: &mut Canvas, v: &View) {
        for &(arm, ee) in v.ee {
            let Some(look) = self.arms.iter().find(|a| a.arm == arm) else {
                continue;
            };
            if !ee.is_finite() {
                continue;
            }
            let towards = (look.base_px - ee)
                .normalized()
                .unwrap_or(Point::new(0.0, 1.0));
            cv.capsule(
                ee,
                ee + towards * FOREARM_LENGTH_PX,
                0.5 * FOREARM_WIDTH_PX,
                FOREARM_RGB,
            );
            cv.capsule(ee, ee, look.gripper_r, GRIPPER_RGB);
        }
    }

    /// Lighting gain and noise, in place.
    fn expose(&mut self, px: &mut [u8], gain: f64) {
        let g = (gain.clamp(0.0, 16.0) * 256.0).round() as i32;
        if self.noise.len() >= px.len() {
            let off = self.rng.below((self.noise.len() - px.len() + 1) as u64) as usize;
            for (p, &n) in px.iter_mut().zip(&self.noise[off..]) {
                *p = (((*p as i32 * g) >> 8) + n as i32).clamp(0, 255) as u8;
            }
        } else if g != 256 {
            for p in px.iter_mut() {
                *p = ((*p as i32 * g) >> 8).clamp(0, 255) as u8;
            }
        }
    }
}

/// The object's colour at print value `t` ∈ [0, 1].
#[inline]
fn print_rgb(t: f32) -> [u8; 3] {
    let b = PRINT_MIN_BRIGHTNESS as f32 + (1.0 - PRINT_MIN_BRIGHTNESS as f32) * t;
    OBJECT_RGB.map(|c| (c as f32 * b) as u8)
}

/// 3×3 binomial blur ([1 2 1]/4 each way) of an RGB8 image, in place; the border rows and
/// columns are kept.
fn blur3(px: &mut [u8], w: usize, h: usize) {
    if w < 3 || h < 3 {
        return;
    }
    let src = px.to_vec();
    let row = 3 * w;
    for j in 1..h - 1 {
        for k in 3..row - 3 {
            let at = |jj: usize, kk: usize| u32::from(src[jj * row + kk]);
            let line = |jj: usize| at(jj, k - 3) + 2 * at(jj, k) + at(jj, k + 3);
            px[j * row + k] = ((line(j - 1) + 2 * line(j) + line(j + 1) + 8) / 16) as u8;
        }
    }
}

#[cfg(test)]
mod tests;
