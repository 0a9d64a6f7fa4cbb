//! The planning scene: obstacles and the image border.

use crate::geom::{Point, Polygon, Segment};
use serde::{Deserialize, Serialize};

/// A named obstacle polygon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    pub name: String,
    pub polygon: Polygon,
}

/// Smallest image width or height a scene may have, px (below it the border walls would be
/// degenerate polygons).
pub const MIN_IMAGE_PX: f64 = 1.0;
/// Largest image width or height a scene may have, px (the walls, three times as far out,
/// stay well inside [`crate::geom::MAX_COORD_PX`]).
pub const MAX_IMAGE_PX: f64 = 1e6;

/// Names of the four image-border walls, in the order they follow the scenario's obstacles.
pub const WALL_NAMES: [&str; 4] = ["wall_top", "wall_right", "wall_bottom", "wall_left"];

/// The obstacles of a run with the image border as four wall obstacles (§VI-C: "the field of
/// view is set as the outer boundary of X_free").
///
/// `obstacles()` lists the scenario's obstacles first (same indices as in the file), then the
/// walls `wall_top`, `wall_right`, `wall_bottom`, `wall_left`. Each wall is a slab as thick as
/// the image is large, lying just outside the image, so every point outside the image is
/// inside a wall.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub width: f64,
    pub height: f64,
    obstacles: Vec<Obstacle>,
    n_user: usize,
}

impl Scene {
    /// The scene of an image `width` × `height` px, each in
    /// [[`MIN_IMAGE_PX`], [`MAX_IMAGE_PX`]] (scenario files and wire messages are checked
    /// for this before a scene is built; other sizes panic).
    pub fn new(width: f64, height: f64, user: Vec<Obstacle>) -> Scene {
        let t = width.max(height);
        let (w, h) = (width, height);
        let walls = [
            Polygon::rect(Point::new(-t, -t), Point::new(w + 2.0 * t, t)),
            Polygon::rect(Point::new(w, -t), Point::new(t, h + 2.0 * t)),
            Polygon::rect(Point::new(-t, h), Point::new(w + 2.0 * t, t)),
            Polygon::rect(Point::new(-t, -t), Point::new(t, h + 2.0 * t)),
        ];
        let n_user = user.len();
        let mut obstacles = user;
        for (name, polygon) in WALL_NAMES.iter().zip(walls) {
            obstacles.push(Obstacle {
                name: (*name).to_string(),
                polygon,
            });
        }
        Scene {
            width,
            height,
            obstacles,
            n_user,
        }
    }
    /// Every obstacle, the scenario's first and the four walls last.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }
    /// The scenario's obstacles only (no walls).
    pub fn user_obstacles(&self) -> &[Obstacle] {
        &self.obstacles[..self.n_user]
    }
    /// Whether obstacle `i` is one of the border walls.
    pub fn is_wall(&self, i: usize) -> bool {
        i >= self.n_user
    }
    /// Whether `p` is inside the image.
    pub fn in_image(&self, p: Point) -> bool {
        p.x >= 0.0 && p.y >= 0.0 && p.x <= self.width && p.y <= self.height
    }
    /// Distance from `p` to the nearest obstacle or wall (0 inside one), px, and its index.
    pub fn clearance(&self, p: Point) -> (f64, usize) {
        let mut best = (f64::INFINITY, 0);
        for (i, o) in self.obstacles.iter().enumerate() {
            if o.polygon.aabb().dist_to_point(p) >= best.0 {
                continue;
            }
            let d = o.polygon.distance(p);
            if d < best.0 {
                best = (d, i);
            }
        }
        best
    }
    /// Signed clearance of `p`, px (negative inside an obstacle or wall: the depth in the
    /// deepest one), and its gradient: the unit vector pointing away from the nearest
    /// obstacle point (toward the nearest boundary point when inside).
    pub fn signed_clearance(&self, p: Point) -> (f64, Point) {
        let (d, idx) = self.clearance(p);
        if d > 0.0 {
            let c = self.obstacles[idx].polygon.closest_boundary_point(p);
            let g = (p - c).normalized().unwrap_or(Point::new(1.0, 0.0));
            return (d, g);
        }
        // Inside one or more obstacles: the deepest one decides.
        let mut best: Option<(f64, Point)> = None;
        for o in &self.obstacles {
            if o.polygon.contains(p) {
                let c = o.polygon.closest_boundary_point(p);
                let depth = c.dist(p);
                if best.is_none_or(|(b, _)| -depth < b) {
                    let g = (c - p)
                        .normalized()
                        .or_else(|| (p - o.polygon.centroid()).normalized())
                        .unwrap_or(Point::new(1.0, 0.0));
                    best = Some((-depth, g));
                }
            }
        }
        best.unwrap_or((0.0, Point::new(1.0, 0.0)))
    }
    /// Distance from the segment to the nearest obstacle or wall, px.
    pub fn segment_clearance(&self, s: &Segment) -> f64 {
        let mut best = f64::INFINITY;
        for o in &self.obstacles {
            let bb = o.polygon.aabb();
            if s.aabb().inflated(best.min(1e9)).overlaps(bb) || best.is_infinite() {
                best = best.min(o.polygon.dist_to_segment(s));
            }
        }
        best
    }
    /// Whether the segment keeps at least `clearance` px from every obstacle and wall.
    pub fn segment_free(&self, s: &Segment, clearance: f64) -> bool {
        let bb = s.aabb().inflated(clearance);
        self.obstacles.iter().all(|o| {
            !o.polygon.aabb().overlaps(&bb)
                || if clearance > 0.0 {
                    o.polygon.dist_to_segment(s) >= clearance
                } else {
                    !o.polygon.intersects_segment(s)
                }
        })
    }
}
