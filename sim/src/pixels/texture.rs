//! The print on the object: smooth value noise of two scales over the object's rest frame,
//! tabulated once at 1 px, looked up bilinearly. It is a property of the object (the same
//! for every seed), like the print on real cloth.

use dom_proto::geom::Point;

/// Cell sizes of the two octaves of value noise, px.
pub const PRINT_CELLS_PX: [f64; 2] = [5.0, 13.0];
/// Weights of the two octaves.
const OCTAVE_WEIGHTS: [f32; 2] = [0.55, 0.45];
/// Fixed key of the print's hash.
const PRINT_KEY: u64 = 0x5EED_C10F_D0E5_1A7E;

/// The tabulated print.
#[derive(Clone, Debug)]
pub struct Texture {
    /// Rest-frame position of texel (0, 0), px.
    origin: Point,
    w: usize,
    h: usize,
    /// Values in [0, 1], row-major.
    v: Vec<f32>,
}

fn hash(i: i64, j: i64, octave: u64) -> f32 {
    let mut z = (i as u64)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F))
        .wrapping_add(octave.wrapping_mul(0x1656_67B1_9E37_79F9))
        ^ PRINT_KEY;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

fn smooth(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

fn value_noise(p: Point, cell: f64, octave: u64) -> f32 {
    let (x, y) = (p.x / cell, p.y / cell);
    let (i, j) = (x.floor(), y.floor());
    let (fx, fy) = (smooth(x - i) as f32, smooth(y - j) as f32);
    let (i, j) = (i as i64, j as i64);
    let a = hash(i, j, octave) * (1.0 - fx) + hash(i + 1, j, octave) * fx;
    let b = hash(i, j + 1, octave) * (1.0 - fx) + hash(i + 1, j + 1, octave) * fx;
    a * (1.0 - fy) + b * fy
}

impl Texture {
    /// The print over a rest frame of `size` px, with `margin` px around it.
    pub fn new(size: Point, margin: f64) -> Texture {
        let margin = margin.clamp(1.0, 1000.0);
        let origin = Point::new(-margin, -margin);
        let w = (size.x.clamp(1.0, 10_000.0) + 2.0 * margin).ceil() as usize + 2;
        let h = (size.y.clamp(1.0, 10_000.0) + 2.0 * margin).ceil() as usize + 2;
        let mut v = Vec::with_capacity(w * h);
        for j in 0..h {
            for i in 0..w {
                let p = origin + Point::new(i as f64, j as f64);
                let mut s = 0.0;
                for (k, (&cell, &wt)) in PRINT_CELLS_PX.iter().zip(&OCTAVE_WEIGHTS).enumerate() {
                    s += wt * value_noise(p, cell, k as u64);
                }
                // stretch the contrast (a sum of noises bunches round ½)
                v.push((1.5 * (s - 0.5) + 0.5).clamp(0.0, 1.0));
            }
        }
        Texture { origin, w, h, v }
    }

    /// The print value at rest-frame point `p`, px, in [0, 1] (clamped to the table's edge
    /// outside it).
    #[inline]
    pub fn sample(&self, p: Point) -> f32 {
        let q = p - self.origin;
        let x = q.x.clamp(0.0, (self.w - 2) as f64);
        let y = q.y.clamp(0.0, (self.h - 2) as f64);
        let (i, j) = (x as usize, y as usize);
        let (fx, fy) = ((x - i as f64) as f32, (y - j as f64) as f32);
        let k = j * self.w + i;
        let a = self.v[k] * (1.0 - fx) + self.v[k + 1] * fx;
        let b = self.v[k + self.w] * (1.0 - fx) + self.v[k + self.w + 1] * fx;
        a * (1.0 - fy) + b * fy
    }
}
