//! Forward path transfer, Algorithm 3 (eq. 17–18).

use crate::TransferError;
use dom_proto::{Path, Point};

/// Slack (px) on the segment parameter when solving the segment/circle intersections of
/// eq. (18), so that the trivial member s_ref,i = σ_t,i(1) is always found despite round-off.
pub const CIRCLE_PARAM_SLACK: f64 = 1e-9;

/// Below this distance (px) s_d,i and s_ref,i are the same point and no truncation is done.
pub const SAME_POINT_PX: f64 = 1e-9;

/// σ_t,i = σ_p + s_0,i − s_0,p, eq. (17).
pub fn transfer_path(pivot_path: &Path, s0i: Point, s0p: Point) -> Path {
    pivot_path.translated(s0i - s0p)
}

/// The truncation and reconnection of Algorithm 3 (lines 7–8, eq. 18): finds the points of
/// `transferred` at distance L_i = ‖s_d,i − σ_t,i(1)‖ from `sdi` (exact segment/circle
/// intersections), takes the one with the shortest accumulated length s_min,i, cuts the path
/// there and concatenates the straight line l(s_min,i, s_d,i) (eq. 13).
///
/// The returned path always ends exactly at `sdi`. Fails only on non-finite input.
pub fn truncate_and_connect(transferred: &Path, sdi: Point) -> Result<Path, TransferError> {
    let sref = transferred.end();
    let l = sdi.dist(sref);
    if !l.is_finite() || !sdi.is_finite() {
        return Err(TransferError::Path(dom_proto::PathError::NotFinite(0)));
    }
    if l <= SAME_POINT_PX {
        let mut pts = transferred.points().to_vec();
        if let Some(last) = pts.last_mut() {
            *last = sdi;
        }
        return Ok(Path::new(pts)?);
    }
    let pts = transferred.points();
    if pts.len() == 1 {
        return Ok(Path::straight(pts[0], sdi)?);
    }
    for (i, w) in pts.windows(2).enumerate() {
        if let Some(u) = first_circle_hit(w[0], w[1], sdi, l) {
            let smin = w[0].lerp(w[1], u);
            let mut out = pts[..=i].to_vec();
            out.push(smin);
            out.push(sdi);
            return Ok(Path::new(out)?);
        }
    }
    // unreachable in exact arithmetic (σ_t,i(1) is on the circle); keep the whole path
    let mut out = pts.to_vec();
    out.push(sdi);
    Ok(Path::new(out)?)
}

/// Smallest u ∈ [0, 1] with ‖a + u (b − a) − c‖ = r, if any.
fn first_circle_hit(a: Point, b: Point, c: Point, r: f64) -> Option<f64> {
    let d = b - a;
    let f = a - c;
    let qa = d.norm_sq();
    let qb = 2.0 * f.dot(d);
    let qc = f.norm_sq() - r * r;
    if qa <= 0.0 {
        return (qc.abs() <= CIRCLE_PARAM_SLACK * r.max(1.0)).then_some(0.0);
    }
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    let mut roots = [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)];
    roots.sort_by(f64::total_cmp);
    roots
        .into_iter()
        .find(|u| (-CIRCLE_PARAM_SLACK..=1.0 + CIRCLE_PARAM_SLACK).contains(u))
        .map(|u| u.clamp(0.0, 1.0))
}

/// Algorithm 3, lines 5–9: the forward transferred path set Σ_t(S₀, s_0,p, σ_p), truncated
/// and reconnected so that path i runs from s_0,i to s_d,i. `s0`, `sd` are parallel and
/// `pivot` indexes them; `pivot_path` runs from s_0,p to s_d,p.
pub fn forward_transfer(
    pivot_path: &Path,
    s0: &[Point],
    sd: &[Point],
    pivot: usize,
) -> Result<Vec<Path>, TransferError> {
    let s0p = *s0.get(pivot).ok_or(TransferError::NoFeedbackPoints)?;
    s0.iter()
        .zip(sd)
        .map(|(&a, &b)| truncate_and_connect(&transfer_path(pivot_path, a, s0p), b))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncation_picks_first_circle_point() {
        // σ_t: straight right 0..100 at y = 0, s_d,i 10 px below σ_t(1) offset left
        let t = Path::straight(Point::new(0.0, 0.0), Point::new(100.0, 0.0)).unwrap();
        let sd = Point::new(80.0, 0.0);
        // L = 20, circle around (80,0) radius 20 meets the path at x = 60 first
        let p = truncate_and_connect(&t, sd).unwrap();
        assert_eq!(p.start(), Point::new(0.0, 0.0));
        assert_eq!(p.end(), sd);
        assert!(p
            .points()
            .iter()
            .any(|q| q.dist(Point::new(60.0, 0.0)) < 1e-9));
        assert!((p.length() - 80.0).abs() < 1e-9);
    }

    #[test]
    fn truncation_on_a_bend() {
        let t = Path::new(vec![
            Point::new(0.0, 0.0),
            Point::new(100.0, 0.0),
            Point::new(100.0, 100.0),
        ])
        .unwrap();
        let sd = Point::new(130.0, 30.0);
        // L = |(130,30) − (100,100)|: the circle meets the first segment at (60, 0) already,
        // so the whole bend is cut off
        let l = sd.dist(Point::new(100.0, 100.0));
        let p = truncate_and_connect(&t, sd).unwrap();
        let pts = p.points();
        assert_eq!(pts.len(), 3);
        assert!(pts[1].dist(Point::new(60.0, 0.0)) < 1e-9);
        assert!((pts[1].dist(sd) - l).abs() < 1e-9);
        assert_eq!(p.end(), sd);
    }

    #[test]
    fn zero_offset_keeps_path() {
        let t = Path::straight(Point::new(0.0, 0.0), Point::new(10.0, 0.0)).unwrap();
        let p = truncate_and_connect(&t, Point::new(10.0, 0.0)).unwrap();
        assert_eq!(p, t);
    }
}
