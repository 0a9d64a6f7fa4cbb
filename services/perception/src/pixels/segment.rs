//! Segmentation of the object: a threshold in HSV (the paper's way), a morphological closing
//! that bridges what an arm covers, the largest connected region, and its outer contour.
//!
//! 1. **Threshold**: a pixel is the object's when its hue is within
//!    [`HUE_RANGE_DEG`], its saturation at least [`MIN_SATURATION`] and its value at least
//!    [`MIN_VALUE`]. Hue and saturation do not change with a lighting gain.
//! 2. **Closing** by a square of side 2 [`CLOSING_RADIUS_PX`] + 1: a forearm lying across
//!    the object (narrower than that) no longer cuts it in two, and a gripper's notch in its
//!    edge is filled. The closed mask contains the thresholded one.
//! 3. **Largest region** (8-connected): smaller regions (noise, a piece cut off by an arm
//!    wider than the closing) are dropped.
//! 4. **Outer contour** by Moore-neighbour tracing, as pixel centres, then simplified
//!    (Douglas–Peucker, [`SIMPLIFY_PX`]). Holes (a gripper inside the silhouette) do not
//!    matter to an outer contour.
//!
//! The work is restricted to the previous region's box, inflated by [`ROI_MARGIN_PX`] (the
//! whole image on the first frame or after the object was not found).

use dom_proto::geom::Point;

/// Hue range of the object, degrees.
pub const HUE_RANGE_DEG: [f64; 2] = [190.0, 250.0];
/// Least saturation (max − min) / max of an object pixel.
pub const MIN_SATURATION: f64 = 0.45;
/// Least value (max channel) of an object pixel, grey levels.
pub const MIN_VALUE: u8 = 30;
/// Half-side of the closing's square, px.
pub const CLOSING_RADIUS_PX: usize = 12;
/// Smallest region taken for the object, px².
pub const MIN_REGION_PX: usize = 30;
/// Tolerance of the contour simplification, px.
pub const SIMPLIFY_PX: f64 = 0.75;
/// Margin around the previous region's box searched in the next frame, px.
pub const ROI_MARGIN_PX: usize = 48;

/// Whether RGB `p` is the object's colour (module doc, step 1), in integer arithmetic.
#[inline]
pub fn is_object(p: &[u8]) -> bool {
    let (r, g, b) = (i32::from(p[0]), i32::from(p[1]), i32::from(p[2]));
    if b < r || b < g || b < i32::from(MIN_VALUE) {
        return false;
    }
    let c = b - r.min(g);
    // saturation c / b ≥ 0.45
    if 100 * c < 45 * b || c == 0 {
        return false;
    }
    // hue = 60 (4 + (r − g) / c) within [190, 250]: (r − g) / c within [−5/6, 1/6]
    let q = 6 * (r - g);
    q >= -5 * c && q <= c
}

/// The closed mask of a region of interest, image-aligned.
#[derive(Clone, Debug, Default)]
pub struct Mask {
    pub x0: usize,
    pub y0: usize,
    pub w: usize,
    pub h: usize,
    pub v: Vec<bool>,
}

impl Mask {
    /// Whether image pixel (x, y) is set (false outside the region).
    pub fn at(&self, x: i64, y: i64) -> bool {
        let (x, y) = (x - self.x0 as i64, y - self.y0 as i64);
        if x < 0 || y < 0 || x >= self.w as i64 || y >= self.h as i64 {
            return false;
        }
        self.v[y as usize * self.w + x as usize]
    }

    /// Whether any set pixel's centre is within `r` px (chessboard) of image point `p`.
    pub fn near(&self, p: Point, r: f64) -> bool {
        let (x0, x1) = (
            (p.x - r - 0.5).floor() as i64,
            (p.x + r - 0.5).ceil() as i64,
        );
        let (y0, y1) = (
            (p.y - r - 0.5).floor() as i64,
            (p.y + r - 0.5).ceil() as i64,
        );
        (y0..=y1).any(|y| (x0..=x1).any(|x| self.at(x, y)))
    }
}

impl Mask {
    /// Fraction of set pixels in the (2 half + 1)² window of pixels around image point `p`.
    pub fn fraction(&self, p: Point, half: usize) -> f32 {
        let (cx, cy) = ((p.x - 0.5).round() as i64, (p.y - 0.5).round() as i64);
        let h = half as i64;
        let mut n = 0u32;
        for y in cy - h..=cy + h {
            for x in cx - h..=cx + h {
                n += u32::from(self.at(x, y));
            }
        }
        n as f32 / ((2 * h + 1) * (2 * h + 1)) as f32
    }
}

/// What segmentation found in one frame.
#[derive(Clone, Debug, Default)]
pub struct Segmentation {
    /// The object's outer contour, px (empty: not found).
    pub contour: Vec<Point>,
    /// Pixels of the largest region.
    pub area_px: usize,
    /// The thresholded mask (object colour seen, before the closing) of the region of
    /// interest: what is visible of the object.
    pub visible: Mask,
}

/// The segmenter of one camera: the previous region's box.
#[derive(Clone, Debug, Default)]
pub struct Segmenter {
    /// Inclusive box (x0, y0, x1, y1) of the last region found.
    last_box: Option<PixelBox>,
}

impl Segmenter {
    pub fn new() -> Segmenter {
        Segmenter::default()
    }

    /// Segments an RGB8 image (`step` bytes a row; the caller checks the sizes).
    pub fn segment(&mut self, data: &[u8], w: usize, h: usize, step: usize) -> Segmentation {
        let (x0, y0, x1, y1) = match self.last_box {
            Some((a, b, c, d)) => (
                a.saturating_sub(ROI_MARGIN_PX),
                b.saturating_sub(ROI_MARGIN_PX),
                (c + ROI_MARGIN_PX).min(w - 1),
                (d + ROI_MARGIN_PX).min(h - 1),
            ),
            None => (0, 0, w - 1, h - 1),
        };
        let (rw, rh) = (x1 + 1 - x0, y1 + 1 - y0);
        let mut m = vec![false; rw * rh];
        for j in 0..rh {
            let row = &data[(y0 + j) * step + 3 * x0..(y0 + j) * step + 3 * (x1 + 1)];
            for (i, p) in row.chunks_exact(3).enumerate() {
                m[j * rw + i] = is_object(p);
            }
        }
        let closed = close(&m, rw, rh, CLOSING_RADIUS_PX);
        let visible = Mask {
            x0,
            y0,
            w: rw,
            h: rh,
            v: m,
        };
        let Some((region, area, bbox)) = largest_region(&closed, rw, rh) else {
            self.last_box = None;
            return Segmentation {
                visible,
                ..Segmentation::default()
            };
        };
        let ring = trace(&region, rw, rh, bbox);
        let pts: Vec<Point> = ring
            .iter()
            .map(|&(i, j)| Point::new((x0 + i) as f64 + 0.5, (y0 + j) as f64 + 0.5))
            .collect();
        let contour = simplify_closed(&pts, SIMPLIFY_PX);
        self.last_box = Some((x0 + bbox.0, y0 + bbox.1, x0 + bbox.2, y0 + bbox.3));
        Segmentation {
            contour: if contour.len() >= 3 {
                contour
            } else {
                Vec::new()
            },
            area_px: area,
            visible,
        }
    }
}

/// Running count over a line: out[i] = number of set samples in [i − r, i + r] (samples
/// beyond the ends count as `edge`).
fn window_counts(line: &[bool], r: usize, edge: bool, out: &mut [u32]) {
    let n = line.len();
    let at = |k: isize| -> u32 {
        if k < 0 || k >= n as isize {
            u32::from(edge)
        } else {
            u32::from(line[k as usize])
        }
    };
    let mut c: u32 = (-(r as isize)..=r as isize).map(at).sum();
    for (i, o) in out.iter_mut().enumerate().take(n) {
        *o = c;
        let i = i as isize;
        c = c + at(i + r as isize + 1) - at(i - r as isize);
    }
}

/// Dilation (`erode` false) or erosion by a (2r+1)² square; outside the image counts as
/// unset for dilation and set for erosion.
fn morph(m: &[bool], w: usize, h: usize, r: usize, erode: bool) -> Vec<bool> {
    let full = (2 * r + 1) as u32;
    let keep = |c: u32| if erode { c == full } else { c > 0 };
    let mut rows = vec![false; w * h];
    let mut counts = vec![0u32; w.max(h)];
    for j in 0..h {
        window_counts(&m[j * w..(j + 1) * w], r, erode, &mut counts[..w]);
        for i in 0..w {
            rows[j * w + i] = keep(counts[i]);
        }
    }
    let mut out = vec![false; w * h];
    let mut col = vec![false; h];
    for i in 0..w {
        for j in 0..h {
            col[j] = rows[j * w + i];
        }
        window_counts(&col, r, erode, &mut counts[..h]);
        for j in 0..h {
            out[j * w + i] = keep(counts[j]);
        }
    }
    out
}

/// Morphological closing (dilation, then erosion) by a (2r+1)² square.
pub fn close(m: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    let d = morph(m, w, h, r, false);
    morph(&d, w, h, r, true)
}

const DIRS: [(i64, i64); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// A pixel box (x0, y0, x1, y1), inclusive.
type PixelBox = (usize, usize, usize, usize);

/// The largest 8-connected region of `m`: its own mask, its size and its box
/// (x0, y0, x1, y1); `None` when no region has [`MIN_REGION_PX`].
fn largest_region(m: &[bool], w: usize, h: usize) -> Option<(Vec<bool>, usize, PixelBox)> {
    let mut label = vec![0u32; w * h];
    let mut best: Option<(u32, usize, PixelBox)> = None;
    let mut next = 0u32;
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !m[start] || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        let (mut n, mut bb) = (0usize, (w, h, 0usize, 0usize));
        while let Some(k) = stack.pop() {
            n += 1;
            let (x, y) = (k % w, k / w);
            bb = (bb.0.min(x), bb.1.min(y), bb.2.max(x), bb.3.max(y));
            for (dx, dy) in DIRS {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                    continue;
                }
                let q = ny as usize * w + nx as usize;
                if m[q] && label[q] == 0 {
                    label[q] = next;
                    stack.push(q);
                }
            }
        }
        if best.is_none_or(|b| n > b.1) {
            best = Some((next, n, bb));
        }
    }
    let (l, n, bb) = best.filter(|b| b.1 >= MIN_REGION_PX)?;
    Some((label.iter().map(|&x| x == l).collect(), n, bb))
}

/// Moore-neighbour tracing of the outer boundary of the one region of `m` inside `bbox`:
/// its boundary pixels in order (clockwise on screen).
fn trace(
    m: &[bool],
    w: usize,
    h: usize,
    bbox: (usize, usize, usize, usize),
) -> Vec<(usize, usize)> {
    let set = |x: i64, y: i64| {
        x >= 0 && y >= 0 && x < w as i64 && y < h as i64 && m[y as usize * w + x as usize]
    };
    // the first pixel in raster order: everything above it and to its left is unset
    let mut start = None;
    'find: for y in bbox.1..=bbox.3 {
        for x in bbox.0..=bbox.2 {
            if m[y * w + x] {
                start = Some((x as i64, y as i64));
                break 'find;
            }
        }
    }
    let Some(s) = start else {
        return Vec::new();
    };
    let dir_of = |d: (i64, i64)| DIRS.iter().position(|&x| x == d).unwrap_or(4);
    let mut out = vec![(s.0 as usize, s.1 as usize)];
    let (mut c, mut back) = (s, 4usize); // entered from the west
    let mut first_move: Option<(i64, i64)> = None;
    let limit = 4 * w * h + 8;
    for _ in 0..limit {
        let mut found = None;
        for k in 1..=8 {
            let d = (back + k) % 8;
            let n = (c.0 + DIRS[d].0, c.1 + DIRS[d].1);
            if set(n.0, n.1) {
                found = Some((n, d));
                break;
            }
        }
        let Some((n, d)) = found else {
            break; // a single pixel
        };
        if c == s {
            match first_move {
                None => first_move = Some(n),
                Some(f) if f == n => break,
                Some(_) => {}
            }
        }
        let b = (c.0 + DIRS[(d + 7) % 8].0, c.1 + DIRS[(d + 7) % 8].1);
        back = dir_of((b.0 - n.0, b.1 - n.1));
        c = n;
        if c == s {
            continue;
        }
        out.push((c.0 as usize, c.1 as usize));
    }
    out
}

/// Douglas–Peucker of an open polyline, keeping both ends.
fn simplify_open(p: &[Point], tol: f64, out: &mut Vec<Point>) {
    if p.len() < 3 {
        out.extend_from_slice(&p[..p.len().saturating_sub(1)]);
        return;
    }
    let (a, b) = (p[0], p[p.len() - 1]);
    let d = b - a;
    let l = d.norm();
    let (mut worst, mut at) = (0.0, 0);
    for (k, &q) in p.iter().enumerate().take(p.len() - 1).skip(1) {
        let e = if l > 1e-12 {
            d.cross(q - a).abs() / l
        } else {
            q.dist(a)
        };
        if e > worst {
            worst = e;
            at = k;
        }
    }
    if worst > tol {
        simplify_open(&p[..=at], tol, out);
        simplify_open(&p[at..], tol, out);
    } else {
        out.push(a);
    }
}

/// Douglas–Peucker of a closed ring (split at the vertex farthest from the first).
pub fn simplify_closed(p: &[Point], tol: f64) -> Vec<Point> {
    if p.len() < 4 {
        return p.to_vec();
    }
    let far = (1..p.len())
        .max_by(|&a, &b| p[a].dist_sq(p[0]).total_cmp(&p[b].dist_sq(p[0])))
        .unwrap_or(p.len() / 2);
    let mut out = Vec::new();
    simplify_open(&p[..=far], tol, &mut out);
    let mut tail: Vec<Point> = p[far..].to_vec();
    tail.push(p[0]);
    simplify_open(&tail, tol, &mut out);
    out
}
