//! Obstacle outlines for the generated tasks, in a local frame centred at the origin (px),
//! placed with [`place`].

use dom_proto::{Point, Rng};
use std::f64::consts::TAU;

/// Which side of a box is open (in the box's local frame).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    PlusX,
    MinusX,
    PlusY,
    MinusY,
}

impl Side {
    pub const ALL: [Side; 4] = [Side::PlusX, Side::MinusX, Side::PlusY, Side::MinusY];
}

/// The outline turned by `angle_deg` and moved to `centre`.
pub fn place(outline: &[Point], centre: Point, angle_deg: f64) -> Vec<Point> {
    let a = angle_deg.to_radians();
    outline.iter().map(|&p| centre + p.rotated(a)).collect()
}

/// A `w` × `h` rectangle.
pub fn rect(w: f64, h: f64) -> Vec<Point> {
    let (x, y) = (w / 2.0, h / 2.0);
    vec![
        Point::new(-x, -y),
        Point::new(x, -y),
        Point::new(x, y),
        Point::new(-x, y),
    ]
}

/// A convex polygon of `n` vertices on an ellipse of semi-axes `a`, `b`, at random angles
/// (no two more than 150° apart, so it is never a sliver).
pub fn convex(rng: &mut Rng, a: f64, b: f64, n: usize) -> Vec<Point> {
    let n = n.max(3);
    let step = TAU / n as f64;
    (0..n)
        .map(|k| {
            let t = (k as f64 + rng.range(-0.3, 0.3)) * step;
            Point::new(a * t.cos(), b * t.sin())
        })
        .collect()
}

/// An L: a `w` × `h` bounding box with arms `t` thick (non-convex).
pub fn l_shape(w: f64, h: f64, t: f64) -> Vec<Point> {
    let (x, y) = (w / 2.0, h / 2.0);
    vec![
        Point::new(-x, -y),
        Point::new(-x + t, -y),
        Point::new(-x + t, y - t),
        Point::new(x, y - t),
        Point::new(x, y),
        Point::new(-x, y),
    ]
}

/// A T: a bar `w` long and `t` thick on top of a stem `h − t` long and `t` thick
/// (non-convex).
pub fn t_shape(w: f64, h: f64, t: f64) -> Vec<Point> {
    let (x, y, s) = (w / 2.0, h / 2.0, t / 2.0);
    vec![
        Point::new(-x, -y),
        Point::new(x, -y),
        Point::new(x, -y + t),
        Point::new(s, -y + t),
        Point::new(s, y),
        Point::new(-s, y),
        Point::new(-s, -y + t),
        Point::new(-x, -y + t),
    ]
}

/// A box of three walls `wall` thick round an inner `w` × `h` rectangle centred at the
/// origin, open on `open` (one non-convex polygon).
pub fn u_box(w: f64, h: f64, wall: f64, open: Side) -> Vec<Point> {
    // built open towards +x, then turned
    let (x, y, t) = (w / 2.0, h / 2.0, wall);
    let (w2, h2) = match open {
        Side::PlusX | Side::MinusX => (x, y),
        Side::PlusY | Side::MinusY => (y, x),
    };
    let outline = [
        Point::new(-w2 - t, -h2 - t),
        Point::new(w2, -h2 - t),
        Point::new(w2, -h2),
        Point::new(-w2, -h2),
        Point::new(-w2, h2),
        Point::new(w2, h2),
        Point::new(w2, h2 + t),
        Point::new(-w2 - t, h2 + t),
    ];
    let turn = match open {
        Side::PlusX => 0.0,
        Side::PlusY => 90.0,
        Side::MinusX => 180.0,
        Side::MinusY => 270.0,
    };
    place(&outline, Point::ZERO, turn)
}

/// A small obstacle of a random kind (square, rectangle, triangle, convex polygon, L or T),
/// about `size` px across; returns the outline and the kind's name.
pub fn random_small(rng: &mut Rng, size: f64) -> (Vec<Point>, &'static str) {
    match rng.below(6) {
        0 => (rect(size, size), "square"),
        1 => (rect(size, size * rng.range(0.4, 0.7)), "bar"),
        2 => (convex(rng, size / 2.0, size / 2.0, 3), "triangle"),
        3 => {
            let n = 5 + rng.below(3) as usize;
            let b = size * rng.range(0.3, 0.5);
            (convex(rng, size / 2.0, b, n), "polygon")
        }
        4 => (l_shape(size, size, size * rng.range(0.3, 0.45)), "l"),
        _ => (t_shape(size, size, size * rng.range(0.3, 0.45)), "t"),
    }
}

/// A blocker of a random kind, `len` px long across the way and `depth` px along it;
/// returns the outline and the kind's name.
pub fn random_blocker(rng: &mut Rng, len: f64, depth: f64) -> (Vec<Point>, &'static str) {
    match rng.below(5) {
        0 => (rect(depth, len), "block"),
        1 => {
            let n = 3 + rng.below(4) as usize;
            (convex(rng, depth / 2.0, len / 2.0, n), "convex")
        }
        2 => (
            l_shape(depth.max(len * 0.5), len, depth.min(len * 0.35)),
            "l",
        ),
        3 => (
            t_shape(len, depth.max(len * 0.6), depth.min(len * 0.3)),
            "t",
        ),
        _ => {
            // a U open towards the start: a pocket to get caught in
            let t = (depth * 0.35).clamp(12.0, 30.0);
            (u_box(depth, len - 2.0 * t, t, Side::MinusX), "cup")
        }
    }
}
