//! The ordered passage list P_σ(1) of a path (§III-B): where the path passes through valid
//! passages, in order of the path parameter τ.

/// Every crossing of a path through a segment of the valid passages, ordered by τ: one
/// implementation for the whole stack, in dom-proto (the transfer service lists the crossings
/// of the smoothed pivot path with it).
pub use dom_proto::passage::path_crossings;

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::{Passage, Path, Point, Segment};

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
