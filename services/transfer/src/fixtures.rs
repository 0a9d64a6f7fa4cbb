//! Small reference helpers for tests and benchmarks: valid passages of a scene and the
//! ordered crossings of a path. The planner (dom-planner) owns the real passage detection;
//! these exist so that this crate can be tested and benchmarked without depending on it.

use dom_proto::{Passage, PassageCrossing, Path, Point, Polygon, Scene, Segment};

/// Every valid passage of `scene` (§III-B): for each pair of obstacles (not two walls), the
/// segment between their closest points, kept when no other obstacle touches it and it has
/// positive length.
pub fn valid_passages(scene: &Scene) -> Vec<Passage> {
    let obs = scene.obstacles();
    let mut out = Vec::new();
    for i in 0..obs.len() {
        for j in i + 1..obs.len() {
            if scene.is_wall(i) && scene.is_wall(j) {
                continue;
            }
            let (pa, pb, d) = obs[i].polygon.closest_points_to_polygon(&obs[j].polygon);
            if d <= 0.0 {
                continue;
            }
            let seg = Segment::new(pa, pb);
            let blocked = obs
                .iter()
                .enumerate()
                .any(|(k, o)| k != i && k != j && o.polygon.intersects_segment(&seg));
            if !blocked {
                out.push(Passage {
                    a: obs[i].name.clone(),
                    b: obs[j].name.clone(),
                    a_index: i,
                    b_index: j,
                    segment: seg,
                    width: d,
                });
            }
        }
    }
    out
}

/// A passage between two named obstacles with a given segment (for hand-made cases).
pub fn passage_between(scene: &Scene, a: &str, b: &str, seg: Segment) -> Option<Passage> {
    let obs = scene.obstacles();
    let ai = obs.iter().position(|o| o.name == a)?;
    let bi = obs.iter().position(|o| o.name == b)?;
    Some(Passage {
        a: a.to_string(),
        b: b.to_string(),
        a_index: ai,
        b_index: bi,
        segment: seg,
        width: seg.length(),
    })
}

/// The crossings of `path` through `passages` (indices into that list), ordered by τ.
pub fn crossings(path: &Path, passages: &[Passage]) -> Vec<PassageCrossing> {
    let mut out = Vec::new();
    for (i, seg) in path.segments().enumerate() {
        let (t0, t1) = (path.tau_of_vertex(i), path.tau_of_vertex(i + 1));
        for (k, p) in passages.iter().enumerate() {
            if let Some((t, _)) = seg.intersection_params(&p.segment) {
                out.push(PassageCrossing {
                    passage: k,
                    obstacles: [p.a.clone(), p.b.clone()],
                    tau: t0 + t * (t1 - t0),
                    point: seg.a.lerp(seg.b, t),
                    width: p.width,
                });
            }
        }
    }
    out.sort_by(|a, b| a.tau.total_cmp(&b.tau));
    out.dedup_by(|a, b| a.passage == b.passage && (a.tau - b.tau).abs() < 1e-9);
    out
}

/// An axis-aligned rectangle obstacle from its corners (min, max), px.
pub fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Polygon {
    Polygon::rect(Point::new(x0, y0), Point::new(x1 - x0, y1 - y0))
}
