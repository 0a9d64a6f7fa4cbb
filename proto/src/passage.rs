//! Passages between obstacles (§III-B) and the crossings of a path through them.

use crate::geom::{Point, Segment};
use serde::{Deserialize, Serialize};

/// A generic passage (E_i, E_j) between two obstacles.
///
/// `segment` joins the closest points of the two obstacle polygons, so `width` (its length) is
/// the narrowest gap between them. A passage is *valid* when its segment is free of every other
/// obstacle (the visibility condition); only valid passages are kept by the planner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Passage {
    /// Name of the first obstacle (as in the scenario; the border walls are `wall_top`,
    /// `wall_right`, `wall_bottom`, `wall_left`).
    pub a: String,
    /// Name of the second obstacle.
    pub b: String,
    /// Index of the first obstacle in the scene's obstacle list (walls included).
    pub a_index: usize,
    /// Index of the second obstacle in the scene's obstacle list.
    pub b_index: usize,
    /// From the closest point on obstacle `a` to the closest point on obstacle `b`, px.
    pub segment: Segment,
    /// Length of `segment`, px.
    pub width: f64,
}

impl Passage {
    /// The centre of the passage segment.
    pub fn center(&self) -> Point {
        self.segment.midpoint()
    }
}

/// One crossing of a path through a passage: the entries of the ordered list P_σ(1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PassageCrossing {
    /// Index into the list of valid passages the path was planned against.
    pub passage: usize,
    /// Obstacle names of the passage, for people reading a plan.
    pub obstacles: [String; 2],
    /// Path parameter τ ∈ [0, 1] at the crossing.
    pub tau: f64,
    /// The crossing point on the passage segment, px.
    pub point: Point,
    /// Width of the passage, px.
    pub width: f64,
}

/// Every crossing of `path` through a segment of `passages`, ordered by τ (ties by passage
/// index): the ordered passage list P_σ(1) of §III-B. `PassageCrossing::passage` indexes
/// `passages`. A crossing exactly at a path vertex is reported once, on the edge leaving it;
/// collinear overlaps (sliding along a passage) are not crossings.
pub fn path_crossings(path: &crate::Path, passages: &[Passage]) -> Vec<PassageCrossing> {
    let n_seg = path.points().len().saturating_sub(1);
    let mut out = Vec::new();
    for (i, seg) in path.segments().enumerate() {
        let (tau0, tau1) = (path.tau_of_vertex(i), path.tau_of_vertex(i + 1));
        let bb = seg.aabb();
        for (k, p) in passages.iter().enumerate() {
            if !bb.overlaps(&p.segment.aabb()) {
                continue;
            }
            let Some((t, u)) = seg.intersection_params(&p.segment) else {
                continue;
            };
            if t >= 1.0 && i + 1 < n_seg {
                continue; // reported at t = 0 of the next edge
            }
            out.push(PassageCrossing {
                passage: k,
                obstacles: [p.a.clone(), p.b.clone()],
                tau: tau0 + t * (tau1 - tau0),
                point: p.segment.a.lerp(p.segment.b, u),
                width: p.width,
            });
        }
    }
    out.sort_by(|a, b| a.tau.total_cmp(&b.tau).then(a.passage.cmp(&b.passage)));
    out
}

/// The chord ‖Σ ∩ P‖ of eq. (19) for a finished path set at one passage: the extent, along
/// the passage's line, of the points where the paths cross that line near `at` (the pivot's
/// crossing point), px. For each path the crossing nearest to `at` counts; a path that does
/// not meet the line is left out. 0 for fewer than two crossing paths.
pub fn chord_at(paths: &[&crate::Path], passage: &Passage, at: Point) -> f64 {
    let line = passage.segment;
    let dir = match (line.b - line.a).normalized() {
        Some(d) => d,
        None => return 0.0,
    };
    let mut coords = Vec::new();
    for path in paths {
        let mut best: Option<(f64, Point)> = None;
        for seg in path.segments() {
            let Some(t) = seg.line_intersection_param(&line) else {
                continue;
            };
            if !(0.0..=1.0).contains(&t) {
                continue;
            }
            let p = seg.a.lerp(seg.b, t);
            let d = p.dist(at);
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, p));
            }
        }
        if let Some((_, p)) = best {
            coords.push((p - line.a).dot(dir));
        }
    }
    if coords.len() < 2 {
        return 0.0;
    }
    let lo = coords.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = coords.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    hi - lo
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Path, Segment};

    #[test]
    fn crossings_are_ordered_by_tau() {
        let mk = |x: f64| Passage {
            a: format!("A{x}"),
            b: format!("B{x}"),
            a_index: 0,
            b_index: 1,
            segment: Segment::new(Point::new(x, 0.0), Point::new(x, 40.0)),
            width: 40.0,
        };
        let ps = vec![mk(70.0), mk(30.0), mk(200.0)];
        let path = Path::new(vec![Point::new(0.0, 10.0), Point::new(100.0, 30.0)]).unwrap();
        let c = path_crossings(&path, &ps);
        assert_eq!(c.iter().map(|c| c.passage).collect::<Vec<_>>(), vec![1, 0]);
        assert!((c[0].tau - 0.3).abs() < 1e-12 && (c[1].tau - 0.7).abs() < 1e-12);
        assert!((c[0].point.y - 16.0).abs() < 1e-12);
    }

    #[test]
    fn chord_is_the_extent_along_the_passage_line() {
        let passage = Passage {
            a: "A".into(),
            b: "B".into(),
            a_index: 0,
            b_index: 1,
            segment: Segment::new(Point::new(50.0, 0.0), Point::new(50.0, 40.0)),
            width: 40.0,
        };
        let p1 = Path::straight(Point::new(0.0, 10.0), Point::new(100.0, 10.0)).unwrap();
        // crosses the line below the passage segment: still counts (the chord is on the line)
        let p2 = Path::straight(Point::new(0.0, 70.0), Point::new(100.0, 70.0)).unwrap();
        let p3 = Path::straight(Point::new(0.0, 100.0), Point::new(10.0, 100.0)).unwrap();
        let c = chord_at(&[&p1, &p2, &p3], &passage, Point::new(50.0, 10.0));
        assert!((c - 60.0).abs() < 1e-12, "{c}");
        assert_eq!(chord_at(&[&p1], &passage, Point::new(50.0, 10.0)), 0.0);
    }
}
