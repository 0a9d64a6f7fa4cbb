//! Collision queries on whole paths, built on the exact segment queries of [`Scene`].
//!
//! "Collision-free" means: no segment of the path touches an obstacle or a border wall
//! (touching the boundary counts as a collision), i.e. clearance strictly greater than 0.

use dom_proto::{Path, Point, Scene};

/// Whether the point keeps more than `clearance` px from every obstacle and wall.
pub fn point_free(scene: &Scene, p: Point, clearance: f64) -> bool {
    scene.clearance(p).0 > clearance
}

/// Whether every segment of `path` is free of every obstacle and wall (a one-point path:
/// whether its point is free).
pub fn path_is_free(scene: &Scene, path: &Path) -> bool {
    first_colliding_segment(scene, path).is_none()
}

/// Index of the first segment of `path` that touches an obstacle or wall, if any. A one-point
/// path that is in collision reports segment 0.
pub fn first_colliding_segment(scene: &Scene, path: &Path) -> Option<usize> {
    if path.points().len() == 1 {
        return (!point_free(scene, path.start(), 0.0)).then_some(0);
    }
    path.segments().position(|s| !scene.segment_free(&s, 0.0))
}

/// Indices of every segment of `path` that touches an obstacle or wall.
pub fn colliding_segments(scene: &Scene, path: &Path) -> Vec<usize> {
    path.segments()
        .enumerate()
        .filter(|(_, s)| !scene.segment_free(s, 0.0))
        .map(|(i, _)| i)
        .collect()
}

/// Smallest clearance (px) of the path to any obstacle or wall (0 when it collides).
pub fn min_clearance(scene: &Scene, path: &Path) -> f64 {
    if path.points().len() == 1 {
        return scene.clearance(path.start()).0;
    }
    path.segments()
        .map(|s| scene.segment_clearance(&s))
        .fold(f64::INFINITY, f64::min)
}
