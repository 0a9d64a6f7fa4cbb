//! The ordered passage list P_σ(1) of a path (§III-B): where the path passes through valid
//! passages, in order of the path parameter τ.

use crate::passages::crossing_params;
use dom_proto::{Passage, PassageCrossing, Path};

/// Every crossing of `path` through a segment of `passages`, ordered by τ (ties by passage
/// index). `PassageCrossing::passage` indexes `passages`.
///
/// A crossing is a point shared by a path edge and a passage segment (collinear overlaps,
/// sliding along a passage, are not crossings, as in the planner). A crossing exactly at a
/// path vertex is reported once, on the edge leaving the vertex. A path that crosses the same
/// passage several times gets one entry per crossing.
pub fn path_crossings(path: &Path, passages: &[Passage]) -> Vec<PassageCrossing> {
    let n_seg = path.points().len().saturating_sub(1);
    let mut out = Vec::new();
    for (i, seg) in path.segments().enumerate() {
        let (tau0, tau1) = (path.tau_of_vertex(i), path.tau_of_vertex(i + 1));
        let bb = seg.aabb();
        for (k, p) in passages.iter().enumerate() {
            if !bb.overlaps(&p.segment.aabb()) {
                continue;
            }
            let Some((t, u)) = crossing_params(&seg, &p.segment) else {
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

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::{Point, Segment};

    fn passage(name: &str, a: Point, b: Point) -> Passage {
        Passage {
            a: format!("{name}a"),
            b: format!("{name}b"),
            a_index: 0,
            b_index: 1,
            segment: Segment::new(a, b),
            width: a.dist(b),
        }
    }

    #[test]
    fn crossings_are_ordered_and_placed() {
        // two vertical passages at x = 30 and x = 70, listed out of path order
        let ps = vec![
            passage("P", Point::new(70.0, 0.0), Point::new(70.0, 40.0)),
            passage("Q", Point::new(30.0, 0.0), Point::new(30.0, 40.0)),
            passage("R", Point::new(50.0, 60.0), Point::new(50.0, 90.0)), // not crossed
        ];
        let path = Path::new(vec![Point::new(0.0, 10.0), Point::new(100.0, 30.0)]).unwrap();
        let c = path_crossings(&path, &ps);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].passage, 1);
        assert_eq!(c[1].passage, 0);
        assert!((c[0].tau - 0.3).abs() < 1e-12);
        assert!((c[1].tau - 0.7).abs() < 1e-12);
        assert!((c[0].point.y - 16.0).abs() < 1e-12);
        assert!((c[1].point.x - 70.0).abs() < 1e-12);
        assert_eq!(c[0].obstacles, ["Qa".to_string(), "Qb".to_string()]);
        assert!((c[0].width - 40.0).abs() < 1e-12);
    }

    #[test]
    fn a_vertex_on_a_passage_counts_once() {
        let ps = vec![passage("P", Point::new(50.0, 0.0), Point::new(50.0, 40.0))];
        let path = Path::new(vec![
            Point::new(0.0, 20.0),
            Point::new(50.0, 20.0),
            Point::new(100.0, 20.0),
        ])
        .unwrap();
        let c = path_crossings(&path, &ps);
        assert_eq!(c.len(), 1);
        assert!((c[0].tau - 0.5).abs() < 1e-12);
        // back and forth: two crossings
        let path = Path::new(vec![
            Point::new(0.0, 20.0),
            Point::new(80.0, 20.0),
            Point::new(0.0, 30.0),
        ])
        .unwrap();
        assert_eq!(path_crossings(&path, &ps).len(), 2);
    }
}
