//! Filling shapes into an RGB8 buffer, sampled at pixel centres: pixel (i, j) is drawn
//! when its centre (i + ½, j + ½) is inside the shape (no anti-aliasing).

use dom_proto::geom::Point;

/// An RGB8 image being drawn: `w` × `h` pixels, rows of `3 w` bytes.
pub struct Canvas<'a> {
    pub w: usize,
    pub h: usize,
    pub px: &'a mut [u8],
}

/// The pixel index range `[lo, hi)` whose centres can lie within `[a, b]` px, clamped to
/// `0..n`.
fn span(a: f64, b: f64, n: usize) -> (usize, usize) {
    let lo = (a - 0.5).ceil().max(0.0);
    let hi = ((b - 0.5).floor() + 1.0).min(n as f64);
    if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
        return (0, 0);
    }
    (lo as usize, hi as usize)
}

impl Canvas<'_> {
    /// Sets pixel (i, j), which must be inside.
    #[inline]
    pub fn set(&mut self, i: usize, j: usize, c: [u8; 3]) {
        let k = 3 * (j * self.w + i);
        self.px[k..k + 3].copy_from_slice(&c);
    }

    /// Fills the polygon (even–odd rule) with `c`.
    pub fn polygon(&mut self, v: &[Point], c: [u8; 3]) {
        if v.len() < 3 {
            return;
        }
        let (ylo, yhi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.y), b.max(p.y))
            });
        let (j0, j1) = span(ylo, yhi, self.h);
        let mut xs: Vec<f64> = Vec::with_capacity(8);
        for j in j0..j1 {
            let y = j as f64 + 0.5;
            xs.clear();
            for k in 0..v.len() {
                let (a, b) = (v[k], v[(k + 1) % v.len()]);
                if (a.y <= y) != (b.y <= y) {
                    xs.push(a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                let (i0, i1) = span(pair[0], pair[1], self.w);
                for i in i0..i1 {
                    self.set(i, j, c);
                }
            }
        }
    }

    /// Fills the capsule of radius `r` px around segment `a`–`b` with `c`.
    pub fn capsule(&mut self, a: Point, b: Point, r: f64, c: [u8; 3]) {
        self.capsule_with(a, b, r, |_, _| Some(c));
    }

    /// Fills the capsule of radius `r` px around `a`–`b`, the colour of each pixel given by
    /// `shade(t, s)`: `t` ∈ [0, 1] the parameter of its closest segment point, `s` its signed
    /// distance from the segment (left of a→b positive), px. `None` leaves the pixel.
    pub fn capsule_with(
        &mut self,
        a: Point,
        b: Point,
        r: f64,
        mut shade: impl FnMut(f64, f64) -> Option<[u8; 3]>,
    ) {
        let d = b - a;
        let l2 = d.norm_sq();
        let (i0, i1) = span(a.x.min(b.x) - r, a.x.max(b.x) + r, self.w);
        let (j0, j1) = span(a.y.min(b.y) - r, a.y.max(b.y) + r, self.h);
        let inv_len = if l2 > 0.0 { 1.0 / l2.sqrt() } else { 0.0 };
        for j in j0..j1 {
            for i in i0..i1 {
                let p = Point::new(i as f64 + 0.5, j as f64 + 0.5) - a;
                let t = if l2 > 0.0 {
                    (p.dot(d) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let q = p - d * t;
                if q.norm_sq() <= r * r {
                    let s = d.cross(p) * inv_len;
                    if let Some(c) = shade(t, s) {
                        self.set(i, j, c);
                    }
                }
            }
        }
    }

    /// Fills triangle `t` (any orientation); each pixel's colour is `shade(l)`, `l` its
    /// barycentric coordinates.
    pub fn triangle_with(&mut self, t: [Point; 3], mut shade: impl FnMut([f64; 3]) -> [u8; 3]) {
        let [a, b, c] = t;
        let area = (b - a).cross(c - a);
        if area.abs() < 1e-9 {
            return;
        }
        let inv = 1.0 / area;
        let (i0, i1) = span(a.x.min(b.x).min(c.x), a.x.max(b.x).max(c.x), self.w);
        let (j0, j1) = span(a.y.min(b.y).min(c.y), a.y.max(b.y).max(c.y), self.h);
        for j in j0..j1 {
            let y = j as f64 + 0.5;
            for i in i0..i1 {
                let p = Point::new(i as f64 + 0.5, y);
                let l0 = (b - p).cross(c - p) * inv;
                let l1 = (c - p).cross(a - p) * inv;
                let l2 = 1.0 - l0 - l1;
                if l0 >= 0.0 && l1 >= 0.0 && l2 >= 0.0 {
                    let col = shade([l0, l1, l2]);
                    self.set(i, j, col);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(px: &[u8], c: [u8; 3]) -> usize {
        px.chunks_exact(3).filter(|p| *p == c).count()
    }

    #[test]
    fn shapes_cover_their_area() {
        let mut buf = vec![0u8; 3 * 100 * 80];
        let mut cv = Canvas {
            w: 100,
            h: 80,
            px: &mut buf,
        };
        let red = [255, 0, 0];
        cv.polygon(
            &[
                Point::new(10.0, 10.0),
                Point::new(30.0, 10.0),
                Point::new(30.0, 20.0),
                Point::new(10.0, 20.0),
            ],
            red,
        );
        assert_eq!(count(&buf, red), 200);
        let mut cv = Canvas {
            w: 100,
            h: 80,
            px: &mut buf,
        };
        let green = [0, 255, 0];
        cv.capsule(Point::new(60.0, 40.0), Point::new(60.0, 40.0), 10.0, green);
        let n = count(&buf, green) as f64;
        assert!((n - std::f64::consts::PI * 100.0).abs() < 15.0, "{n}");
        // a shape beyond the border draws nothing and does not panic
        let mut cv = Canvas {
            w: 100,
            h: 80,
            px: &mut buf,
        };
        cv.capsule(Point::new(-50.0, -50.0), Point::new(-40.0, 900.0), 3.0, red);
        cv.triangle_with(
            [
                Point::new(1e6, 0.0),
                Point::new(2e6, 0.0),
                Point::new(1e6, 5.0),
            ],
            |_| red,
        );
        assert_eq!(count(&buf, red), 200);
    }
}
