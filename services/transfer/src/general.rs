//! Algorithm 4: pivot path repositioning (eq. 19–21) and deformable path transfer
//! (eq. 22–23), for when the transfer assumptions fail.
//!
//! Passage coordinates: every passage is handled on its *line* (the infinite line through its
//! segment), with the coordinate λ = (q − a)·u, where `a` is the end of the passage segment on
//! obstacle `a` and `u` the unit vector towards obstacle `b`; the passage itself is
//! λ ∈ [0, width].

use crate::collide::point_free;
use crate::TransferError;
use dom_proto::{Passage, PassageCrossing, Path, Point, Scene, Segment};
use serde::Serialize;

/// A transferred path's crossing with a passage line is looked for within this many px of
/// arc length per px of (transfer offset + passage width) around the pivot's crossing; when
/// there is none, the crossing is taken from the path's tangent line (local linearisation).
pub const CROSSING_WINDOW_FACTOR: f64 = 2.0;

/// Minimum arc-length window (px) for the crossing search above.
pub const CROSSING_WINDOW_MIN_PX: f64 = 40.0;

/// Two repositioning knots closer than this in τ are merged (the first is kept).
pub const MIN_KNOT_GAP_TAU: f64 = 1e-6;

/// What eq. (20) and Algorithm 4 (lines 8–13) did at one passage.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RepositionAction {
    /// Passage narrower than the chord: the chord centre was brought towards the passage
    /// centre (eq. 20), keeping the pivot δ̲ from both obstacles.
    Centered,
    /// The chord fits the passage but stuck out of it: translated inside init_δ̲(X_free).
    Translated,
    /// The chord already lay inside the passage: passage and crossing discarded.
    Discarded,
}

/// The repositioning of the pivot crossing at one passage.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PassageAdjustment {
    /// Index of the crossing in the input crossing list.
    pub crossing: usize,
    /// Index of the passage in the valid passage list.
    pub passage: usize,
    /// Obstacle names of the passage.
    pub obstacles: [String; 2],
    /// Passage width ‖P‖, px.
    pub width: f64,
    /// Chord length of the directly transferred set, eq. (19), px.
    pub chord: f64,
    pub action: RepositionAction,
    /// σ_p*(η) − σ_p(η), px (zero when discarded).
    pub shift: Point,
    /// σ_p(η_p,i), px.
    pub point: Point,
    /// τ of the crossing on σ_p.
    pub tau: f64,
    /// τ of the crossing on σ_p*.
    pub tau_star: f64,
}

/// Result of pivot path repositioning.
#[derive(Clone, Debug, PartialEq)]
pub struct Repositioned {
    /// σ_p*, from the same start to the same end as σ_p.
    pub path: Path,
    /// One entry per crossing, in crossing order.
    pub adjustments: Vec<PassageAdjustment>,
}

/// The frame of a passage line: origin on obstacle `a`, unit direction towards `b`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LineFrame {
    pub origin: Point,
    pub u: Point,
    pub width: f64,
    pub line: Segment,
}

impl LineFrame {
    pub fn of(p: &Passage) -> Option<LineFrame> {
        let u = (p.segment.b - p.segment.a).normalized()?;
        Some(LineFrame {
            origin: p.segment.a,
            u,
            width: p.segment.length(),
            line: p.segment,
        })
    }
    pub fn lambda(&self, q: Point) -> f64 {
        (q - self.origin).dot(self.u)
    }
}

/// Where `path + offset` meets the infinite line through `line`: `(τ, point)`, the crossing
/// nearest in τ to `tau_hint` within the search window of [`CROSSING_WINDOW_FACTOR`]; when there
/// is none, the intersection of the path's tangent line at `tau_hint` with the passage line
/// (or, if they are parallel, the projection of σ(τ_hint) on the line) with τ = `tau_hint`.
pub fn passage_line_crossing(
    path: &Path,
    offset: Point,
    line: &Segment,
    tau_hint: f64,
) -> (f64, Point) {
    let c = line_crossing(path, offset, line, tau_hint);
    (c.tau, c.point)
}

/// A transferred path's crossing with a passage line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineCrossing {
    /// τ on the path.
    pub tau: f64,
    /// The crossing point, px.
    pub point: Point,
    /// Whether the path really meets the line within the search window (false: the point
    /// comes from the tangent-line linearisation of [`passage_line_crossing`]).
    pub exact: bool,
}

/// Which transferred crossings take part in repositioning and compression.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CrossingUse {
    /// Only a path that really meets the passage line (see [`line_crossing`]); the default.
    #[default]
    Exact,
    /// Also the tangent-line estimate of a path that does not meet it: tried when the exact
    /// rule leaves a path that collision resolution cannot free.
    Linearised,
}

/// [`passage_line_crossing`], saying whether the crossing is exact or linearised.
///
/// Repositioning and deformable transfer use only exact crossings of the transferred paths: a
/// transferred path that never meets a passage line within the window goes beside that
/// passage, not through it, so it takes no part in the passage's chord (eq. 19) or compression
/// (eq. 22–23). Its tangent-line point can be arbitrarily far away (far outside the image for
/// a path that runs nearly parallel to the passage line), and compressing towards it would
/// fold the path back across the scene.
pub fn line_crossing(path: &Path, offset: Point, line: &Segment, tau_hint: f64) -> LineCrossing {
    let len = path.length();
    let window_px =
        (CROSSING_WINDOW_FACTOR * (offset.norm() + line.length())).max(CROSSING_WINDOW_MIN_PX);
    let mut best: Option<(f64, f64, Point)> = None;
    let pts = path.points();
    for i in 0..pts.len().saturating_sub(1) {
        let seg = Segment::new(pts[i] + offset, pts[i + 1] + offset);
        let Some(t) = seg.line_intersection_param(line) else {
            continue;
        };
        if !(0.0..=1.0).contains(&t) {
            continue;
        }
        let (t0, t1) = (path.tau_of_vertex(i), path.tau_of_vertex(i + 1));
        let tau = t0 + t * (t1 - t0);
        let gap = (tau - tau_hint).abs();
        if gap * len > window_px {
            continue;
        }
        if best.is_none_or(|b| gap < b.0) {
            best = Some((gap, tau, seg.a.lerp(seg.b, t)));
        }
    }
    if let Some((_, tau, point)) = best {
        return LineCrossing {
            tau,
            point,
            exact: true,
        };
    }
    let tau = tau_hint.clamp(0.0, 1.0);
    let ph = path.point_at(tau) + offset;
    let linearised = |point| LineCrossing {
        tau,
        point,
        exact: false,
    };
    let Some(u) = (line.b - line.a).normalized() else {
        return linearised(ph);
    };
    let proj = line.a + u * (ph - line.a).dot(u);
    match path.tangent_at(tau) {
        Some(tan) if tan.cross(u).abs() > 1e-6 => {
            let s = -(ph - line.a).cross(u) / tan.cross(u);
            linearised(ph + tan * s)
        }
        _ => linearised(proj),
    }
}

/// The piecewise-linear repositioning of eq. (21): every point σ(τ) is moved by the shift
/// interpolated linearly in τ between the surrounding knots `(τ_k, shift_k)`.
///
/// `knots` must be sorted by τ, start at τ = 0 and end at τ = 1 (the function adds zero-shift
/// end knots when they are missing). Knot τ's become vertices of the result, so each knot's
/// point is moved by exactly its shift. Returns the new path and the map from old τ to new τ
/// (pairs sorted by old τ) for [`map_tau`].
pub fn apply_shifts(
    path: &Path,
    knots: &[(f64, Point)],
) -> Result<(Path, Vec<(f64, f64)>), TransferError> {
    let mut ks: Vec<(f64, Point)> = Vec::with_capacity(knots.len() + 2);
    if knots.first().is_none_or(|k| k.0 > 0.0) {
        ks.push((0.0, Point::ZERO));
    }
    for &(t, s) in knots {
        let t = t.clamp(0.0, 1.0);
        if ks.last().is_none_or(|k| t - k.0 > MIN_KNOT_GAP_TAU) {
            ks.push((t, s));
        } else if t == 1.0 {
            // the end knot wins over an almost coincident interior one
            if let Some(last) = ks.last_mut() {
                *last = (1.0, s);
            }
        }
    }
    if ks.last().is_none_or(|k| k.0 < 1.0) {
        ks.push((1.0, Point::ZERO));
    }
    let n = path.points().len();
    let mut ts: Vec<f64> = (0..n).map(|i| path.tau_of_vertex(i)).collect();
    ts.extend(ks.iter().map(|k| k.0));
    ts.sort_by(f64::total_cmp);
    ts.dedup_by(|a, b| (*a - *b).abs() <= 1e-12);
    let pts: Vec<Point> = ts
        .iter()
        .map(|&t| path.point_at(t) + interp_shift(&ks, t))
        .collect();
    let mut cum = Vec::with_capacity(pts.len());
    let mut acc = 0.0;
    cum.push(0.0);
    for w in pts.windows(2) {
        acc += w[0].dist(w[1]);
        cum.push(acc);
    }
    let map = ts
        .iter()
        .zip(&cum)
        .map(|(&t, &c)| (t, if acc > 0.0 { c / acc } else { 0.0 }))
        .collect();
    Ok((Path::new(pts)?, map))
}

/// Shift at τ, linearly interpolated between sorted knots covering [0, 1].
fn interp_shift(ks: &[(f64, Point)], t: f64) -> Point {
    let j = ks.partition_point(|k| k.0 <= t);
    if j == 0 {
        return ks.first().map_or(Point::ZERO, |k| k.1);
    }
    if j >= ks.len() {
        return ks.last().map_or(Point::ZERO, |k| k.1);
    }
    let (a, b) = (ks[j - 1], ks[j]);
    let w = if b.0 > a.0 {
        (t - a.0) / (b.0 - a.0)
    } else {
        0.0
    };
    a.1.lerp(b.1, w)
}

/// Maps a τ of the path given to [`apply_shifts`] to the τ of the repositioned path.
pub fn map_tau(map: &[(f64, f64)], old: f64) -> f64 {
    let j = map.partition_point(|m| m.0 <= old);
    if j == 0 {
        return map.first().map_or(old, |m| m.1);
    }
    if j >= map.len() {
        return map.last().map_or(old, |m| m.1);
    }
    let (a, b) = (map[j - 1], map[j]);
    if b.0 > a.0 {
        a.1 + (b.1 - a.1) * (old - a.0) / (b.0 - a.0)
    } else {
        a.1
    }
}

/// The clearance interval [δ̲, w − δ̲] of a passage of width `w` (collapsed to its centre
/// when the passage is narrower than 2δ̲).
fn clear_interval(width: f64, clearance: f64) -> (f64, f64) {
    let (lo, hi) = (clearance, width - clearance);
    if lo <= hi {
        (lo, hi)
    } else {
        (0.5 * width, 0.5 * width)
    }
}

/// Pivot path repositioning, Algorithm 4 lines 4–15 (eq. 19–21).
///
/// For every crossing of σ_p (`crossings`, indices into `passages`), the directly transferred
/// set σ_p + `offsets[i]` (offsets are s_0,i − s_0,p, the pivot's own offset is 0) is cut with
/// the passage line; if the passage is narrower than the chord (eq. 19) the pivot crossing is
/// moved along the passage so that the chord centre approaches the passage centre, keeping
/// `clearance` (δ̲) from both obstacles (eq. 20, solved in closed form as a 1-D clamp); if the
/// chord fits but sticks out of [δ̲, w − δ̲] the crossing is translated by the least amount that
/// brings it inside; otherwise the passage is discarded. σ_p is then repositioned with the
/// linear mapping (21) between successive shifted crossings, start and end fixed.
///
/// Fails when a crossing names a passage that does not exist.
pub fn reposition_pivot(
    passages: &[Passage],
    crossings: &[PassageCrossing],
    pivot_path: &Path,
    offsets: &[Point],
    clearance: f64,
    use_: CrossingUse,
) -> Result<Repositioned, TransferError> {
    let mut adjustments = Vec::with_capacity(crossings.len());
    let mut knots: Vec<(f64, Point)> = vec![(0.0, Point::ZERO)];
    for (ci, c) in crossings.iter().enumerate() {
        let passage = passages
            .get(c.passage)
            .ok_or(TransferError::BadPassageIndex {
                crossing: ci,
                passage: c.passage,
                count: passages.len(),
            })?;
        let Some(frame) = LineFrame::of(passage) else {
            continue;
        };
        let (tau_p, p) = passage_line_crossing(pivot_path, Point::ZERO, &frame.line, c.tau);
        let lam_p = frame.lambda(p);
        let (mut lo_c, mut hi_c) = (lam_p, lam_p);
        for &d in offsets {
            let c = line_crossing(pivot_path, d, &frame.line, tau_p);
            if !c.exact && use_ == CrossingUse::Exact {
                continue;
            }
            let l = frame.lambda(c.point);
            lo_c = lo_c.min(l);
            hi_c = hi_c.max(l);
        }
        let chord = hi_c - lo_c;
        let w = frame.width;
        let (lo, hi) = clear_interval(w, clearance);
        let (action, delta) = if w < chord {
            (RepositionAction::Centered, 0.5 * w - 0.5 * (lo_c + hi_c))
        } else if lo_c < lo || hi_c > hi {
            let d = if chord <= hi - lo {
                if lo_c < lo {
                    lo - lo_c
                } else {
                    hi - hi_c
                }
            } else {
                0.5 * (lo + hi) - 0.5 * (lo_c + hi_c)
            };
            (RepositionAction::Translated, d)
        } else {
            (RepositionAction::Discarded, 0.0)
        };
        let shift = if action == RepositionAction::Discarded {
            Point::ZERO
        } else {
            let lam_star = (lam_p + delta).clamp(lo, hi);
            let shift = frame.u * (lam_star - lam_p);
            if knots.last().is_some_and(|k| tau_p - k.0 > MIN_KNOT_GAP_TAU) && tau_p < 1.0 {
                knots.push((tau_p, shift));
            }
            shift
        };
        adjustments.push(PassageAdjustment {
            crossing: ci,
            passage: c.passage,
            obstacles: [passage.a.clone(), passage.b.clone()],
            width: w,
            chord,
            action,
            shift,
            point: p,
            tau: tau_p,
            tau_star: tau_p,
        });
    }
    knots.push((1.0, Point::ZERO));
    let (path, map) = apply_shifts(pivot_path, &knots)?;
    for a in &mut adjustments {
        a.tau_star = map_tau(&map, a.tau);
    }
    Ok(Repositioned { path, adjustments })
}

/// The proportional chord compression of eq. (22)–(23) at one passage.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PassageCompression {
    /// Index of the crossing in the input crossing list.
    pub crossing: usize,
    /// min(γ₁/β₁, γ₂/β₂) clamped to [0, 1] (1: nothing to compress).
    pub ratio: f64,
    /// Whether some transferred crossing point was not free, so the compression was applied.
    pub applied: bool,
    /// Feedback indices whose crossing point was not free before compression.
    pub colliding: Vec<usize>,
}

/// The feedback points of a transfer: S₀ and S_d (parallel slices, px) and the pivot's index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feedback<'a> {
    pub s0: &'a [Point],
    pub sd: &'a [Point],
    pub pivot: usize,
}

/// One crossing of σ_p* to deform transferred paths at: passage index and τ on σ_p*.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StarCrossing {
    /// Index of the crossing in the input crossing list.
    pub crossing: usize,
    /// Index into the valid passage list.
    pub passage: usize,
    /// τ of the crossing on σ_p*.
    pub tau: f64,
    /// τ-interval on σ_p* (from `tau` on) over which a compression at this crossing is held:
    /// to the passage's exit ([`crate::exit::passage_span`]) and over any exit run after it.
    /// `(tau, tau)` holds it at the line only, as in the paper.
    pub hold: (f64, f64),
}

/// Deformable path transfer, Algorithm 4 lines 16–20 (eq. 17, 21, 22, 23).
///
/// For each feedback point i the path σ_p* + s_0,i − s_0,p is regenerated; at each crossing of
/// σ_p* where some transferred crossing point is not free (clearance ≤ `clearance`), all
/// crossing points are compressed towards σ_p*(η) by min(γ₁/β₁, γ₂/β₂), with
/// γ_k = d(σ_p*(η), E_k) − `clearance` and β_k the largest distance to σ_p*(η) among the crossing
/// points on E_k's side of the pivot along the passage line (the paper splits the points by
/// whichever obstacle is nearer; for a point between the pivot and E_k both agree). Each path
/// is then repositioned with the linear mapping (21) between its shifted crossing points (zero
/// shift at passages that needed no compression, so they stay put), and its end knot is set to
/// s_d,i, so no concatenation is needed. The pivot's own path is σ_p* itself.
///
/// Fails when a crossing names a passage, or a passage an obstacle, that does not exist, or
/// when the pivot index is out of range.
pub fn deformable_transfer(
    scene: &Scene,
    passages: &[Passage],
    star_crossings: &[StarCrossing],
    pivot_star: &Path,
    fb: Feedback<'_>,
    clearance: f64,
    use_: CrossingUse,
) -> Result<(Vec<Path>, Vec<PassageCompression>), TransferError> {
    let Feedback { s0, sd, pivot } = fb;
    if sd.len() != s0.len() {
        return Err(TransferError::LengthMismatch {
            ids: s0.len(),
            s0: s0.len(),
            sd: sd.len(),
        });
    }
    let s0p = *s0.get(pivot).ok_or(TransferError::NoFeedbackPoints)?;
    let k = s0.len();
    let offsets: Vec<Point> = s0.iter().map(|&p| p - s0p).collect();
    // knots[i]: (τ on path i, shift)
    let mut knots: Vec<Vec<(f64, Point)>> = vec![vec![(0.0, Point::ZERO)]; k];
    let mut report = Vec::new();
    let obstacles = scene.obstacles();
    for sc in star_crossings {
        let passage = passages
            .get(sc.passage)
            .ok_or(TransferError::BadPassageIndex {
                crossing: sc.crossing,
                passage: sc.passage,
                count: passages.len(),
            })?;
        let Some(frame) = LineFrame::of(passage) else {
            continue;
        };
        let (tau_p, p) = passage_line_crossing(pivot_star, Point::ZERO, &frame.line, sc.tau);
        let lam_p = frame.lambda(p);
        // the points whose transferred path really goes through this passage line (the
        // others go beside the passage: see [`line_crossing`])
        let hits: Vec<Option<(f64, Point)>> = offsets
            .iter()
            .enumerate()
            .map(|(i, &d)| {
                let c = line_crossing(pivot_star, d, &frame.line, tau_p);
                (i == pivot || c.exact || use_ == CrossingUse::Linearised)
                    .then_some((c.tau, c.point))
            })
            .collect();
        let colliding: Vec<usize> = hits
            .iter()
            .enumerate()
            .filter_map(|(i, h)| Some((i, (*h)?)))
            .filter(|&(i, h)| i != pivot && !point_free(scene, h.1, clearance))
            .map(|(i, _)| i)
            .collect();
        let (mut beta_a, mut beta_b) = (0.0f64, 0.0f64);
        for (i, h) in hits.iter().enumerate() {
            let Some(h) = h else { continue };
            if i == pivot {
                continue;
            }
            let l = frame.lambda(h.1) - lam_p;
            let dist = h.1.dist(p);
            if l < 0.0 {
                beta_a = beta_a.max(dist);
            } else {
                beta_b = beta_b.max(dist);
            }
        }
        let gamma = |idx: usize| -> Result<f64, TransferError> {
            let o = obstacles.get(idx).ok_or(TransferError::BadObstacleIndex {
                passage: sc.passage,
                obstacle: idx,
                count: obstacles.len(),
            })?;
            Ok((o.polygon.distance(p) - clearance).max(0.0))
        };
        let mut ratio = 1.0f64;
        if beta_a > 0.0 {
            ratio = ratio.min(gamma(passage.a_index)? / beta_a);
        }
        if beta_b > 0.0 {
            ratio = ratio.min(gamma(passage.b_index)? / beta_b);
        }
        let ratio = ratio.clamp(0.0, 1.0);
        let applied = !colliding.is_empty() && ratio < 1.0;
        for (i, (eta, q)) in hits
            .iter()
            .enumerate()
            .filter_map(|(i, h)| Some((i, (*h)?)))
        {
            let shift = if applied && i != pivot {
                (p + (q - p) * ratio) - q
            } else {
                Point::ZERO
            };
            // a compression is held over the passage span and exit run (same τ offsets as
            // on σ_p*: path i is σ_p* translated, so it shares its τ)
            let at: Vec<f64> = if applied {
                vec![eta + (sc.hold.0 - sc.tau), eta, eta + (sc.hold.1 - sc.tau)]
            } else {
                vec![eta]
            };
            let ks = &mut knots[i];
            for t in at {
                if t < 1.0 && ks.last().is_some_and(|kk| t - kk.0 > MIN_KNOT_GAP_TAU) {
                    ks.push((t, shift));
                }
            }
        }
        report.push(PassageCompression {
            crossing: sc.crossing,
            ratio,
            applied,
            colliding,
        });
    }
    let mut out = Vec::with_capacity(k);
    for i in 0..k {
        if i == pivot {
            out.push(pivot_star.clone());
            continue;
        }
        let base = pivot_star.translated(offsets[i]);
        let sref = base.end();
        let mut ks = std::mem::take(&mut knots[i]);
        ks.push((1.0, sd[i] - sref));
        let (mut path, _) = apply_shifts(&base, &ks)?;
        // pin the ends exactly (the shifts are exact up to round-off)
        let mut pts = path.points().to_vec();
        if let Some(f) = pts.first_mut() {
            *f = s0[i];
        }
        if let Some(l) = pts.last_mut() {
            *l = sd[i];
        }
        path = Path::new(pts)?;
        out.push(path);
    }
    Ok((out, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn apply_shifts_is_eq21() {
        let p = Path::straight(Point::new(0.0, 0.0), Point::new(100.0, 0.0)).unwrap();
        let knots = [
            (0.0, Point::ZERO),
            (0.5, Point::new(0.0, 10.0)),
            (1.0, Point::ZERO),
        ];
        let (q, map) = apply_shifts(&p, &knots).unwrap();
        assert_eq!(q.start(), Point::new(0.0, 0.0));
        assert_eq!(q.end(), Point::new(100.0, 0.0));
        assert!(q.points().contains(&Point::new(50.0, 10.0)));
        assert!((map_tau(&map, 0.5) - 0.5).abs() < 1e-12);
        // an end shift moves the end
        let (r, _) = apply_shifts(&p, &[(0.0, Point::ZERO), (1.0, Point::new(0.0, 4.0))]).unwrap();
        assert_eq!(r.end(), Point::new(100.0, 4.0));
        assert!((r.point_at(0.5) - Point::new(50.0, 2.0)).norm() < 1e-9);
    }

    #[test]
    fn line_crossing_exact_and_linearised() {
        let p = Path::straight(Point::new(0.0, 0.0), Point::new(100.0, 0.0)).unwrap();
        let line = Segment::new(Point::new(50.0, -10.0), Point::new(50.0, 10.0));
        let (t, q) = passage_line_crossing(&p, Point::new(0.0, 30.0), &line, 0.5);
        assert!((t - 0.5).abs() < 1e-12);
        assert!(q.dist(Point::new(50.0, 30.0)) < 1e-9);
        // the translated path does not reach the line: linearisation along the tangent
        let (t, q) = passage_line_crossing(&p, Point::new(-70.0, 0.0), &line, 0.5);
        assert_eq!(t, 0.5);
        assert!(q.dist(Point::new(50.0, 0.0)) < 1e-9);
    }
}
