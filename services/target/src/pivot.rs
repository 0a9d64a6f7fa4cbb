//! Pivot selection, Algorithm 5 line 1.

use crate::error::TargetError;
use crate::features::FeatureMap;
use dom_proto::Point;

/// Chooses the pivot s_p: the complete point (one with a `point` target) that maximises
/// ‖∂y/∂s_i‖_F², the squared Frobenius norm of the two Jacobian columns of s_i, evaluated at
/// `s0` (Algorithm 5 line 1). Ties go to the complete point declared first among the feature
/// terms. An `explicit` pivot (the scenario's `task.pivot`) overrides the criterion.
///
/// Returns the index of the pivot in S.
///
/// Fails with [`TargetError::NotComplete`] when no point is complete,
/// [`TargetError::UnknownId`] / [`TargetError::PivotNotComplete`] for an explicit pivot that
/// is unknown or has no point target (its target s_d,p is needed for the translation v), and
/// like [`FeatureMap::jacobian`] for a bad or degenerate `s0`.
pub fn select_pivot(
    map: &FeatureMap,
    s0: &[Point],
    explicit: Option<&str>,
) -> Result<usize, TargetError> {
    let targets = map.point_targets();
    if let Some(id) = explicit {
        let i = map.index_of(id).ok_or_else(|| TargetError::UnknownId {
            id: id.to_string(),
            context: "task.pivot".to_string(),
        })?;
        if targets[i].is_none() {
            return Err(TargetError::PivotNotComplete { id: id.to_string() });
        }
        return Ok(i);
    }
    let j = map.jacobian(s0)?;
    let mut best: Option<(usize, f64)> = None;
    for i in complete_in_declaration_order(map) {
        let score = j.column(2 * i).norm_squared() + j.column(2 * i + 1).norm_squared();
        if best.is_none_or(|(_, b)| score > b) {
            best = Some((i, score));
        }
    }
    best.map(|(i, _)| i).ok_or(TargetError::NotComplete)
}

/// Indices of complete points in the order their `point` terms are declared.
fn complete_in_declaration_order(map: &FeatureMap) -> Vec<usize> {
    let mut out = Vec::new();
    for t in map.terms() {
        if let crate::features::FeatureTerm::Point { index, .. } = t {
            if !out.contains(index) {
                out.push(*index);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::scenario::FeatureSpec;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }
    fn point(id: &str, x: f64, y: f64) -> FeatureSpec {
        FeatureSpec::Point {
            point: id.into(),
            target: p(x, y),
        }
    }
    fn angle(v: &str, a: &str, b: &str) -> FeatureSpec {
        FeatureSpec::Angle {
            vertex: v.into(),
            a: a.into(),
            b: b.into(),
            target_deg: 100.0,
        }
    }
    const IDS: [&str; 3] = ["s1", "s2", "s3"];

    #[test]
    fn angle_vertex_with_point_target_is_chosen() {
        // Both s2 (a side point) and s1 (the vertex) are complete; s2 is declared first.
        // The vertex moves the angle through both sides, so its Jacobian columns are larger.
        let s0 = [p(100.0, 100.0), p(160.0, 100.0), p(100.0, 160.0)];
        let specs = [
            point("s2", 300.0, 100.0),
            point("s1", 240.0, 100.0),
            angle("s1", "s2", "s3"),
        ];
        let map = FeatureMap::new(&IDS, &specs).unwrap();
        assert_eq!(select_pivot(&map, &s0, None).unwrap(), 0);
    }

    #[test]
    fn explicit_pivot_overrides() {
        let s0 = [p(100.0, 100.0), p(160.0, 100.0), p(100.0, 160.0)];
        let specs = [
            point("s2", 300.0, 100.0),
            point("s1", 240.0, 100.0),
            angle("s1", "s2", "s3"),
        ];
        let map = FeatureMap::new(&IDS, &specs).unwrap();
        assert_eq!(select_pivot(&map, &s0, Some("s2")).unwrap(), 1);
        assert!(matches!(
            select_pivot(&map, &s0, Some("s3")),
            Err(TargetError::PivotNotComplete { .. })
        ));
        assert!(matches!(
            select_pivot(&map, &s0, Some("zz")),
            Err(TargetError::UnknownId { .. })
        ));
    }

    #[test]
    fn ties_go_to_the_first_declared_complete_point() {
        let s0 = [p(0.0, 0.0), p(10.0, 0.0), p(20.0, 0.0)];
        let specs = [point("s3", 1.0, 1.0), point("s1", 2.0, 2.0)];
        let map = FeatureMap::new(&IDS, &specs).unwrap();
        assert_eq!(select_pivot(&map, &s0, None).unwrap(), 2);
    }

    #[test]
    fn no_complete_point_is_an_error() {
        let s0 = [p(0.0, 0.0), p(10.0, 0.0), p(0.0, 10.0)];
        let map = FeatureMap::new(&IDS, &[angle("s1", "s2", "s3")]).unwrap();
        assert_eq!(select_pivot(&map, &s0, None), Err(TargetError::NotComplete));
    }
}
