//! Lucas–Kanade for one point: pyramidal translation tracking (Bouguet's form, [`track`])
//! and the inverse-compositional affine refinement of a window against its reference
//! ([`AffineTemplate`]).
//!
//! [`track`]: on each level from the coarsest, the template is the window around the point
//! in the earlier image (bilinear samples, central-difference gradients, G = Σ ∇T ∇Tᵀ); the
//! displacement is refined by Gauss–Newton steps η = G⁻¹ Σ ∇T (T − J(x + d)) until
//! |η| < [`LkParams::epsilon_px`] or [`LkParams::max_iterations`]; the result seeds the next
//! finer level (× 2).

use super::image::{to_level, Pyramid};
use dom_proto::geom::Point;

/// Half the side of the tracking window, px (21 × 21, as the paper's code).
pub const WINDOW_HALF_PX: usize = 10;
/// Pyramid levels (as the paper's code).
pub const PYRAMID_LEVELS: usize = 3;
/// Most Gauss–Newton steps per level (the paper's code: 20–30).
pub const MAX_ITERATIONS: usize = 30;
/// A step shorter than this ends a level's iterations, level px.
pub const EPSILON_PX: f32 = 0.01;
/// Smallest eigenvalue of G per window pixel for a trackable window, grey² / px².
pub const MIN_EIGEN: f32 = 2.0;
/// A point within this of the image border is lost (its window leaves the image), px.
pub const BORDER_PX: f64 = 2.0;

/// The tracker's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LkParams {
    pub half: usize,
    pub levels: usize,
    pub max_iterations: usize,
    pub epsilon_px: f32,
    pub min_eigen: f32,
}

impl Default for LkParams {
    fn default() -> Self {
        LkParams {
            half: WINDOW_HALF_PX,
            levels: PYRAMID_LEVELS,
            max_iterations: MAX_ITERATIONS,
            epsilon_px: EPSILON_PX,
            min_eigen: MIN_EIGEN,
        }
    }
}

/// Why a point could not be tracked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LkFail {
    /// The start or the result is outside the image (less [`BORDER_PX`]).
    OutOfImage,
    /// The window has too little texture (G is near singular).
    Flat,
    /// The iterations ran off (NaN, or further than the pyramid can see).
    Diverged,
}

fn inside(p: Point, w: usize, h: usize) -> bool {
    p.is_finite()
        && p.x >= BORDER_PX
        && p.y >= BORDER_PX
        && p.x <= w as f64 - BORDER_PX
        && p.y <= h as f64 - BORDER_PX
}

/// Tracks the point at `from` (image px) of `prev` into `cur`, starting the search at
/// `guess` (image px; `from` when nothing better is known). Returns its position in `cur`.
///
/// Fails with [`LkFail::OutOfImage`], [`LkFail::Flat`] or [`LkFail::Diverged`]; the two
/// pyramids must be of the same image size (else [`LkFail::OutOfImage`]).
pub fn track(
    prev: &Pyramid,
    cur: &Pyramid,
    from: Point,
    guess: Point,
    p: &LkParams,
) -> Result<Point, LkFail> {
    let (w, h) = prev.size();
    if cur.size() != (w, h) || !inside(from, w, h) || !guess.is_finite() {
        return Err(LkFail::OutOfImage);
    }
    let levels = p.levels.min(prev.levels.len()).min(cur.levels.len()).max(1);
    let n = 2 * p.half + 1;
    let r = p.half as f32;
    let mut t = vec![0f32; n * n];
    let mut gx = vec![0f32; n * n];
    let mut gy = vec![0f32; n * n];
    let top = levels - 1;
    let s_top = 1.0 / (1u32 << top) as f64;
    let mut d = ((guess.x - from.x) * s_top) as f32;
    let mut e = ((guess.y - from.y) * s_top) as f32;
    for level in (0..levels).rev() {
        let (a, b) = (&prev.levels[level], &cur.levels[level]);
        let (ux, uy) = to_level(from, level);
        let (mut gxx, mut gxy, mut gyy) = (0f32, 0f32, 0f32);
        for (k, (dy, dx)) in (0..n).flat_map(|y| (0..n).map(move |x| (y, x))).enumerate() {
            let (x, y) = (ux + dx as f32 - r, uy + dy as f32 - r);
            t[k] = a.sample(x, y);
            let ix = 0.5 * (a.sample(x + 1.0, y) - a.sample(x - 1.0, y));
            let iy = 0.5 * (a.sample(x, y + 1.0) - a.sample(x, y - 1.0));
            gx[k] = ix;
            gy[k] = iy;
            gxx += ix * ix;
            gxy += ix * iy;
            gyy += iy * iy;
        }
        let nn = (n * n) as f32;
        let (ma, mb, mc) = (gxx / nn, gxy / nn, gyy / nn);
        let min_eig = 0.5 * (ma + mc) - (0.25 * (ma - mc) * (ma - mc) + mb * mb).sqrt();
        if min_eig < p.min_eigen {
            return Err(LkFail::Flat);
        }
        let det = gxx * gyy - gxy * gxy;
        for _ in 0..p.max_iterations {
            let (mut bx, mut by) = (0f32, 0f32);
            for (k, (dy, dx)) in (0..n).flat_map(|y| (0..n).map(move |x| (y, x))).enumerate() {
                let (x, y) = (ux + dx as f32 - r + d, uy + dy as f32 - r + e);
                let diff = t[k] - b.sample(x, y);
                bx += diff * gx[k];
                by += diff * gy[k];
            }
            let (ex, ey) = ((gyy * bx - gxy * by) / det, (gxx * by - gxy * bx) / det);
            if !(ex.is_finite() && ey.is_finite()) {
                return Err(LkFail::Diverged);
            }
            d += ex;
            e += ey;
            if d.abs() > b.w as f32 || e.abs() > b.h as f32 {
                return Err(LkFail::Diverged);
            }
            if ex * ex + ey * ey < p.epsilon_px * p.epsilon_px {
                break;
            }
        }
        if level > 0 {
            d *= 2.0;
            e *= 2.0;
        }
    }
    let out = Point::new(from.x + f64::from(d), from.y + f64::from(e));
    if inside(out, w, h) {
        Ok(out)
    } else {
        Err(LkFail::OutOfImage)
    }
}

/// The affine warp of a window: centre `at` (image px) and the 2 × 2 matrix `m` (row-major)
/// that maps a window offset in the reference to one in this image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Warp {
    pub at: Point,
    pub m: [f32; 4],
}

impl Warp {
    /// No deformation, centred at `at`.
    pub fn at(at: Point) -> Warp {
        Warp {
            at,
            m: [1.0, 0.0, 0.0, 1.0],
        }
    }
    /// How far `m` is from the identity (largest entry difference).
    pub fn deformation(&self) -> f32 {
        let [a, b, c, d] = self.m;
        (a - 1.0)
            .abs()
            .max(b.abs())
            .max(c.abs())
            .max((d - 1.0).abs())
    }
}

/// Most Gauss–Newton steps of the affine refinement.
pub const AFFINE_ITERATIONS: usize = 12;
/// The affine refinement stops when the centre moves less than this, px.
pub const AFFINE_EPSILON_PX: f32 = 0.005;

/// The reference window of a point, prepared for the inverse-compositional affine refinement
/// ([`AffineTemplate::refine`]): its samples, steepest-descent images and the Cholesky
/// factor of its Gauss–Newton matrix, computed once per reference.
#[derive(Clone, Debug)]
pub struct AffineTemplate {
    half: usize,
    /// Per window pixel: whether it counts (it showed the object in the reference).
    keep: Vec<bool>,
    t: Vec<f32>,
    sd: Vec<[f32; 6]>,
    /// Lower Cholesky factor of H = Σ sdᵀ sd.
    l: [[f64; 6]; 6],
}

/// Lower Cholesky factor of the symmetric matrix `h` (lower triangle used); `None` when it
/// is not positive definite.
#[allow(clippy::needless_range_loop)]
fn cholesky6(h: &[[f64; 6]; 6]) -> Option<[[f64; 6]; 6]> {
    let mut l = [[0f64; 6]; 6];
    for i in 0..6 {
        for j in 0..=i {
            let mut s = h[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s <= 1e-9 {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

/// Solves `l lᵀ x = b`.
#[allow(clippy::needless_range_loop)]
fn cholesky_solve6(l: &[[f64; 6]; 6], b: &[f64; 6]) -> [f64; 6] {
    let mut y = [0f64; 6];
    for i in 0..6 {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0f64; 6];
    for i in (0..6).rev() {
        let mut s = y[i];
        for k in i + 1..6 {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    x
}

impl AffineTemplate {
    /// The template of the window (half side `half`) around `at` in `reference`, of the
    /// pixels for which `keep(p)` (image px) holds (those that show the object: an arm or
    /// the table in the window moves otherwise and would pull the estimate); `None` when
    /// what is kept is too flat to fix six parameters.
    pub fn new(
        reference: &Pyramid,
        at: Point,
        half: usize,
        keep: impl Fn(Point) -> bool,
    ) -> Option<AffineTemplate> {
        let a = &reference.levels[0];
        let n = 2 * half + 1;
        let r = half as f32;
        let s = 1.0 / r.max(1.0);
        let (rx, ry) = to_level(at, 0);
        let mut t = Vec::with_capacity(n * n);
        let mut sd = Vec::with_capacity(n * n);
        let mut kept = Vec::with_capacity(n * n);
        let mut h = [[0f64; 6]; 6];
        for dy in 0..n {
            for dx in 0..n {
                let (ox, oy) = (dx as f32 - r, dy as f32 - r);
                let (x, y) = (rx + ox, ry + oy);
                let k = keep(Point::new(f64::from(x) + 0.5, f64::from(y) + 0.5));
                kept.push(k);
                t.push(a.sample(x, y));
                let tx = 0.5 * (a.sample(x + 1.0, y) - a.sample(x - 1.0, y));
                let ty = 0.5 * (a.sample(x, y + 1.0) - a.sample(x, y - 1.0));
                let (sx, sy) = (ox * s, oy * s);
                let v = if k {
                    [tx, ty, tx * sx, tx * sy, ty * sx, ty * sy]
                } else {
                    [0.0; 6]
                };
                for p in 0..6 {
                    for q in 0..=p {
                        h[p][q] += f64::from(v[p]) * f64::from(v[q]);
                    }
                }
                sd.push(v);
            }
        }
        let l = cholesky6(&h)?;
        Some(AffineTemplate {
            half,
            keep: kept,
            t,
            sd,
            l,
        })
    }

    /// Refines warp `w` of this template into `cur` (inverse compositional: the template's
    /// matrix is fixed, each step's warp is composed with the inverse of the increment).
    /// Returns the warp and the NCC of the template with the warped window.
    ///
    /// Fails with [`LkFail::Diverged`] when the centre runs further than the window's side
    /// from the start or the matrix degenerates, [`LkFail::OutOfImage`] when the result
    /// leaves the image.
    pub fn refine(&self, cur: &Pyramid, w: Warp) -> Result<(Warp, f32), LkFail> {
        let b = &cur.levels[0];
        let n = 2 * self.half + 1;
        let r = self.half as f32;
        let s = 1.0 / r.max(1.0);
        let (mut cx, mut cy) = to_level(w.at, 0);
        let mut m = w.m;
        for _ in 0..AFFINE_ITERATIONS {
            let mut g = [0f64; 6];
            let mut k = 0;
            for dy in 0..n {
                let oy = dy as f32 - r;
                for dx in 0..n {
                    let ox = dx as f32 - r;
                    let j = b.sample(cx + m[0] * ox + m[1] * oy, cy + m[2] * ox + m[3] * oy);
                    let e = j - self.t[k];
                    let v = &self.sd[k];
                    for p in 0..6 {
                        g[p] += f64::from(v[p] * e);
                    }
                    k += 1;
                }
            }
            let dp = cholesky_solve6(&self.l, &g).map(|v| v as f32);
            // increment: Δc + (I + ΔA) x, ΔA in image units
            let (a11, a12, a21, a22) = (1.0 + dp[2] * s, dp[3] * s, dp[4] * s, 1.0 + dp[5] * s);
            let det = a11 * a22 - a12 * a21;
            if !(det.is_finite() && det.abs() > 1e-3) {
                return Err(LkFail::Diverged);
            }
            let inv = [a22 / det, -a12 / det, -a21 / det, a11 / det];
            let mn = [
                m[0] * inv[0] + m[1] * inv[2],
                m[0] * inv[1] + m[1] * inv[3],
                m[2] * inv[0] + m[3] * inv[2],
                m[2] * inv[1] + m[3] * inv[3],
            ];
            let (ddx, ddy) = (mn[0] * dp[0] + mn[1] * dp[1], mn[2] * dp[0] + mn[3] * dp[1]);
            cx -= ddx;
            cy -= ddy;
            m = mn;
            let dm = m[0] * m[3] - m[1] * m[2];
            if !(cx.is_finite() && cy.is_finite() && (0.25..4.0).contains(&dm)) {
                return Err(LkFail::Diverged);
            }
            if ddx * ddx + ddy * ddy < AFFINE_EPSILON_PX * AFFINE_EPSILON_PX {
                break;
            }
        }
        let at = Point::new(f64::from(cx) + 0.5, f64::from(cy) + 0.5);
        if at.dist(w.at) > n as f64 {
            return Err(LkFail::Diverged);
        }
        if !inside(at, b.w, b.h) {
            return Err(LkFail::OutOfImage);
        }
        let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0f64, 0f64, 0f64, 0f64, 0f64);
        let mut k = 0;
        for dy in 0..n {
            let oy = dy as f32 - r;
            for dx in 0..n {
                let ox = dx as f32 - r;
                if !self.keep[k] {
                    k += 1;
                    continue;
                }
                let va = f64::from(self.t[k]);
                let vb =
                    f64::from(b.sample(cx + m[0] * ox + m[1] * oy, cy + m[2] * ox + m[3] * oy));
                sa += va;
                sb += vb;
                saa += va * va;
                sbb += vb * vb;
                sab += va * vb;
                k += 1;
            }
        }
        let kk = self.keep.iter().filter(|&&x| x).count().max(1) as f64;
        let var = (saa - sa * sa / kk) * (sbb - sb * sb / kk);
        let c = if var <= 1e-9 {
            0.0
        } else {
            ((sab - sa * sb / kk) / var.sqrt()) as f32
        };
        Ok((Warp { at, m }, c))
    }
}
