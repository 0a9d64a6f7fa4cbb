//! Grey images and their pyramids, for Lucas–Kanade.
//!
//! Sample (i, j) of a level-L image is the mean over its 2^L × 2^L block of level-0 pixels;
//! its centre is at (i + ½, j + ½) · 2^L px in the image. A point p (image px) is at array
//! coordinates p / 2^L − ½ on level L.

use dom_proto::geom::Point;

/// A grey image, f32 samples (0–255 scale), row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Gray {
    pub w: usize,
    pub h: usize,
    pub v: Vec<f32>,
}

/// The grey level every frame is scaled to (its mean), so a change of lighting (a gain on
/// every pixel) does not change the grey image.
pub const NORMALISED_MEAN: f32 = 128.0;

impl Gray {
    /// The grey image of RGB8 rows (`step` bytes each), (R + 2G + B) / 4, scaled so that
    /// its mean is [`NORMALISED_MEAN`] (a black frame stays black). The caller checks the
    /// sizes (`data.len() ≥ step · h`, `step ≥ 3 w`).
    pub fn from_rgb8(data: &[u8], w: usize, h: usize, step: usize) -> Gray {
        let mut v = Vec::with_capacity(w * h);
        let mut sum = 0u64;
        for j in 0..h {
            let row = &data[j * step..j * step + 3 * w];
            for p in row.chunks_exact(3) {
                let g = u32::from(p[0]) + 2 * u32::from(p[1]) + u32::from(p[2]);
                sum += u64::from(g);
                v.push(g as f32);
            }
        }
        let mean = sum as f64 / (w * h).max(1) as f64;
        let k = if mean > 1.0 {
            (f64::from(NORMALISED_MEAN) / mean) as f32
        } else {
            0.25
        };
        for x in &mut v {
            *x *= k;
        }
        Gray { w, h, v }
    }

    /// The next pyramid level: 2×2 block means (odd last row or column dropped).
    pub fn half(&self) -> Gray {
        let (w, h) = (self.w / 2, self.h / 2);
        let mut v = Vec::with_capacity(w * h);
        for j in 0..h {
            let (r0, r1) = (&self.v[2 * j * self.w..], &self.v[(2 * j + 1) * self.w..]);
            for i in 0..w {
                v.push(0.25 * (r0[2 * i] + r0[2 * i + 1] + r1[2 * i] + r1[2 * i + 1]));
            }
        }
        Gray { w, h, v }
    }

    /// Bilinear sample at array coordinates (x, y), clamped to the image.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let x = x.clamp(0.0, (self.w - 1) as f32);
        let y = y.clamp(0.0, (self.h - 1) as f32);
        let (i, j) = (x as usize, y as usize);
        let (i1, j1) = ((i + 1).min(self.w - 1), (j + 1).min(self.h - 1));
        let (fx, fy) = (x - i as f32, y - j as f32);
        let a = self.v[j * self.w + i] * (1.0 - fx) + self.v[j * self.w + i1] * fx;
        let b = self.v[j1 * self.w + i] * (1.0 - fx) + self.v[j1 * self.w + i1] * fx;
        a * (1.0 - fy) + b * fy
    }
}

/// An image pyramid: level 0 the full image, each next level half the size.
#[derive(Clone, Debug)]
pub struct Pyramid {
    pub levels: Vec<Gray>,
}

impl Pyramid {
    /// `levels` levels (at least 1; fewer when the image gets smaller than 8 px).
    pub fn new(base: Gray, levels: usize) -> Pyramid {
        let mut v = vec![base];
        while v.len() < levels.max(1) {
            let last = &v[v.len() - 1];
            if last.w < 16 || last.h < 16 {
                break;
            }
            let next = last.half();
            v.push(next);
        }
        Pyramid { levels: v }
    }

    /// Level 0's width and height, px.
    pub fn size(&self) -> (usize, usize) {
        (self.levels[0].w, self.levels[0].h)
    }
}

/// Array coordinates of image point `p` on level `level`.
#[inline]
pub fn to_level(p: Point, level: usize) -> (f32, f32) {
    let s = 1.0 / (1u32 << level) as f64;
    ((p.x * s - 0.5) as f32, (p.y * s - 0.5) as f32)
}
