//! The feature vector y = F(S) (eq. 4) and the shape quantities h = H(S) (eq. 5), with their
//! analytic Jacobians.
//!
//! S = [s_1; …; s_K] ∈ R^{2K} is given as a slice of [`Point`]s in the order of the id list
//! the map was built with; point `i` occupies columns `2i` (x) and `2i + 1` (y) of every
//! Jacobian. Positions and distances are in px, angles in radians.

use crate::scenario::{FeatureSpec, ShapeConstraint};
use crate::Point;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// Why a feature or shape map could not be built or evaluated. Nothing here panics on input.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// A feature or shape term names a feedback point that is not in the id list.
    #[error("unknown feedback point id `{id}` in {context}")]
    UnknownId { id: String, context: String },
    /// The same feedback point id is listed twice.
    #[error("feedback point id `{id}` is listed more than once")]
    DuplicateId { id: String },
    /// No feedback points were given.
    #[error("no feedback points were given")]
    NoFeedbackPoints,
    /// A coordinate or target is NaN or infinite.
    #[error("{what} is not finite")]
    NonFinite { what: String },
    /// A configuration has the wrong number of points.
    #[error("configuration has {got} points, expected {expected}")]
    WrongLength { expected: usize, got: usize },
    /// A term is ill-posed (e.g. an angle whose vertex is one of its sides).
    #[error("invalid {context}: {reason}")]
    InvalidTerm { context: String, reason: String },
    /// A term cannot be evaluated or differentiated at this configuration (e.g. an angle side
    /// of zero length).
    #[error("{context} is degenerate at this configuration: {reason}")]
    Degenerate { context: String, reason: String },
}

/// Shortest side length, px, below which an angle is undefined (its vertex coincides with a
/// side point) and evaluation fails with [`FeatureError::Degenerate`].
pub const MIN_SIDE_PX: f64 = 1e-9;

/// Shortest distance, px, below which the gradient of a point–point distance is undefined.
pub const MIN_DISTANCE_PX: f64 = 1e-9;

/// Wraps an angle difference into (−π, π], rad.
pub fn wrap_angle(a: f64) -> f64 {
    let w = a - 2.0 * PI * (a / (2.0 * PI)).round();
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

/// What one component of y (or h) measures, which decides its unit and how its error is taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ComponentKind {
    /// An x or y image coordinate, px.
    Coordinate,
    /// An angle, rad; its error is wrapped into (−π, π].
    Angle,
    /// A distance, px.
    Distance,
    /// A dimensionless ratio.
    Ratio,
}

/// One term of y = F(S), with point indices resolved against the id list.
#[derive(Clone, Debug, PartialEq)]
pub enum FeatureTerm {
    /// y = s_i (2 components, px).
    Point { index: usize, target: Point },
    /// y = α = acos(v_a·v_b / (‖v_a‖‖v_b‖)), v_a = s_a − s_v, v_b = s_b − s_v
    /// (1 component, rad, in [0, π]).
    Angle {
        vertex: usize,
        a: usize,
        b: usize,
        target_rad: f64,
    },
    /// y = ‖s_a − s_b‖ (1 component, px).
    Distance { a: usize, b: usize, target: f64 },
    /// y = mean of the listed points (2 components, px).
    Centroid { indices: Vec<usize>, target: Point },
}

impl FeatureTerm {
    /// Number of components of y this term contributes.
    pub fn dim(&self) -> usize {
        match self {
            FeatureTerm::Point { .. } | FeatureTerm::Centroid { .. } => 2,
            FeatureTerm::Angle { .. } | FeatureTerm::Distance { .. } => 1,
        }
    }
    /// Indices of the feedback points this term reads.
    pub fn points(&self) -> Vec<usize> {
        match self {
            FeatureTerm::Point { index, .. } => vec![*index],
            FeatureTerm::Angle { vertex, a, b, .. } => vec![*vertex, *a, *b],
            FeatureTerm::Distance { a, b, .. } => vec![*a, *b],
            FeatureTerm::Centroid { indices, .. } => indices.clone(),
        }
    }
    fn name(&self) -> &'static str {
        match self {
            FeatureTerm::Point { .. } => "point feature",
            FeatureTerm::Angle { .. } => "angle feature",
            FeatureTerm::Distance { .. } => "distance feature",
            FeatureTerm::Centroid { .. } => "centroid feature",
        }
    }
}

/// The angle at `v` between the sides to `a` and `b`, rad in [0, π], and its gradients with
/// respect to `s_v`, `s_a`, `s_b`.
///
/// Computed as atan2(|v_a × v_b|, v_a · v_b), which equals the paper's acos form (§VI-D) but
/// is accurate near 0 and π. At an exactly straight or folded configuration (cross product
/// 0) α is not differentiable (it behaves like π − |θ|); the one-sided derivative for a
/// positive cross product is returned there.
fn angle_with_grad(v: Point, a: Point, b: Point) -> Option<(f64, [Point; 3])> {
    let u = a - v;
    let w = b - v;
    let (nu, nw) = (u.norm(), w.norm());
    if nu < MIN_SIDE_PX || nw < MIN_SIDE_PX || !nu.is_finite() || !nw.is_finite() {
        return None;
    }
    let c = u.cross(w);
    let d = u.dot(w);
    let alpha = c.abs().atan2(d);
    let r2 = nu * nu * nw * nw;
    let sigma = if c < 0.0 { -1.0 } else { 1.0 };
    // ∂α/∂|c| = d / r², ∂α/∂d = −|c| / r²; ∂c/∂u = (w_y, −w_x), ∂c/∂w = (−u_y, u_x).
    let gu = Point::new(w.y, -w.x) * (sigma * d / r2) - w * (c.abs() / r2);
    let gw = Point::new(-u.y, u.x) * (sigma * d / r2) - u * (c.abs() / r2);
    Some((alpha, [-(gu + gw), gu, gw]))
}

fn angle_value(v: Point, a: Point, b: Point) -> Option<f64> {
    angle_with_grad(v, a, b).map(|(al, _)| al)
}

/// Resolves feedback ids to indices and checks the configurations handed to the maps.
#[derive(Clone, Debug, PartialEq)]
struct IdIndex {
    ids: Vec<String>,
}

impl IdIndex {
    fn new<S: AsRef<str>>(ids: &[S]) -> Result<IdIndex, FeatureError> {
        if ids.is_empty() {
            return Err(FeatureError::NoFeedbackPoints);
        }
        let mut out: Vec<String> = Vec::with_capacity(ids.len());
        for id in ids {
            let id = id.as_ref();
            if out.iter().any(|o| o == id) {
                return Err(FeatureError::DuplicateId { id: id.to_string() });
            }
            out.push(id.to_string());
        }
        Ok(IdIndex { ids: out })
    }
    fn index(&self, id: &str, context: &str) -> Result<usize, FeatureError> {
        self.ids
            .iter()
            .position(|i| i == id)
            .ok_or_else(|| FeatureError::UnknownId {
                id: id.to_string(),
                context: context.to_string(),
            })
    }
    fn check(&self, s: &[Point]) -> Result<(), FeatureError> {
        if s.len() != self.ids.len() {
            return Err(FeatureError::WrongLength {
                expected: self.ids.len(),
                got: s.len(),
            });
        }
        if let Some(i) = s.iter().position(|p| !p.is_finite()) {
            return Err(FeatureError::NonFinite {
                what: format!("position of feedback point `{}`", self.ids[i]),
            });
        }
        Ok(())
    }
}

fn check_finite(x: f64, what: impl FnOnce() -> String) -> Result<(), FeatureError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(FeatureError::NonFinite { what: what() })
    }
}

fn add_grad(j: &mut DMatrix<f64>, row: usize, point: usize, g: Point) {
    j[(row, 2 * point)] += g.x;
    j[(row, 2 * point + 1)] += g.y;
}

/// The feature map y = F(S) of a task, built from the scenario's [`FeatureSpec`] list.
///
/// Components follow the term order of the list: a point term gives (x, y) px, an angle term
/// one angle in rad, a distance term one distance in px, a centroid term (x, y) px.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureMap {
    index: IdIndex,
    terms: Vec<FeatureTerm>,
    dim: usize,
}

impl FeatureMap {
    /// Builds the map for feedback points `ids` (the order of S) and the terms `specs`.
    ///
    /// Fails with [`FeatureError::UnknownId`] when a term names an id not in `ids`,
    /// [`FeatureError::DuplicateId`] / [`FeatureError::NoFeedbackPoints`] for a bad id list,
    /// [`FeatureError::NonFinite`] for a NaN / infinite target and
    /// [`FeatureError::InvalidTerm`] for an ill-posed term (angle whose vertex is one of its
    /// side points or whose sides coincide, distance of a point to itself, empty centroid,
    /// negative distance target, angle target outside [0°, 180°]).
    pub fn new<S: AsRef<str>>(
        ids: &[S],
        specs: &[FeatureSpec],
    ) -> Result<FeatureMap, FeatureError> {
        let index = IdIndex::new(ids)?;
        let mut terms = Vec::with_capacity(specs.len());
        for (k, spec) in specs.iter().enumerate() {
            let ctx = format!("task.features[{k}]");
            let invalid = |reason: &str| FeatureError::InvalidTerm {
                context: ctx.clone(),
                reason: reason.to_string(),
            };
            let term = match spec {
                FeatureSpec::Point { point, target } => {
                    if !target.is_finite() {
                        return Err(FeatureError::NonFinite {
                            what: format!("{ctx}.target"),
                        });
                    }
                    FeatureTerm::Point {
                        index: index.index(point, &ctx)?,
                        target: *target,
                    }
                }
                FeatureSpec::Angle {
                    vertex,
                    a,
                    b,
                    target_deg,
                } => {
                    check_finite(*target_deg, || format!("{ctx}.target_deg"))?;
                    if !(0.0..=180.0).contains(target_deg) {
                        return Err(invalid("target_deg must be in [0, 180]"));
                    }
                    let (v, a, b) = (
                        index.index(vertex, &ctx)?,
                        index.index(a, &ctx)?,
                        index.index(b, &ctx)?,
                    );
                    if v == a || v == b || a == b {
                        return Err(invalid("vertex, a and b must be three different points"));
                    }
                    FeatureTerm::Angle {
                        vertex: v,
                        a,
                        b,
                        target_rad: target_deg.to_radians(),
                    }
                }
                FeatureSpec::Distance { a, b, target } => {
                    check_finite(*target, || format!("{ctx}.target"))?;
                    if *target < 0.0 {
                        return Err(invalid("a distance target must be >= 0"));
                    }
                    let (a, b) = (index.index(a, &ctx)?, index.index(b, &ctx)?);
                    if a == b {
                        return Err(invalid("a and b must be different points"));
                    }
                    FeatureTerm::Distance {
                        a,
                        b,
                        target: *target,
                    }
                }
                FeatureSpec::Centroid { points, target } => {
                    if !target.is_finite() {
                        return Err(FeatureError::NonFinite {
                            what: format!("{ctx}.target"),
                        });
                    }
                    if points.is_empty() {
                        return Err(invalid("a centroid needs at least one point"));
                    }
                    let indices = points
                        .iter()
                        .map(|p| index.index(p, &ctx))
                        .collect::<Result<Vec<_>, _>>()?;
                    FeatureTerm::Centroid {
                        indices,
                        target: *target,
                    }
                }
            };
            terms.push(term);
        }
        let dim = terms.iter().map(FeatureTerm::dim).sum();
        Ok(FeatureMap { index, terms, dim })
    }

    /// m, the number of components of y.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// K, the number of feedback points (S has 2K components).
    pub fn n_points(&self) -> usize {
        self.index.ids.len()
    }
    /// The feedback ids, in the order of S.
    pub fn ids(&self) -> &[String] {
        &self.index.ids
    }
    /// The terms, with indices resolved.
    pub fn terms(&self) -> &[FeatureTerm] {
        &self.terms
    }
    /// Index of feedback point `id` in S, if known.
    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.index.ids.iter().position(|i| i == id)
    }

    /// What each component of y measures.
    pub fn component_kinds(&self) -> Vec<ComponentKind> {
        let mut out = Vec::with_capacity(self.dim);
        for t in &self.terms {
            match t {
                FeatureTerm::Point { .. } | FeatureTerm::Centroid { .. } => {
                    out.extend([ComponentKind::Coordinate; 2])
                }
                FeatureTerm::Angle { .. } => out.push(ComponentKind::Angle),
                FeatureTerm::Distance { .. } => out.push(ComponentKind::Distance),
            }
        }
        out
    }

    /// For each component of y, the indices of the feedback points it depends on.
    pub fn row_points(&self) -> Vec<Vec<usize>> {
        let mut out = Vec::with_capacity(self.dim);
        for t in &self.terms {
            for _ in 0..t.dim() {
                out.push(t.points());
            }
        }
        out
    }

    /// The complete points: for each feedback point, its target if a `point` term gives one
    /// (the first such term when several do), else `None` (Appendix A: S_c and S_ic).
    pub fn point_targets(&self) -> Vec<Option<Point>> {
        let mut out = vec![None; self.n_points()];
        for t in &self.terms {
            if let FeatureTerm::Point { index, target } = t {
                if out[*index].is_none() {
                    out[*index] = Some(*target);
                }
            }
        }
        out
    }

    /// y_d, the target feature vector (angles in rad).
    pub fn target(&self) -> DVector<f64> {
        let mut y = DVector::zeros(self.dim);
        let mut r = 0;
        for t in &self.terms {
            match t {
                FeatureTerm::Point { target, .. } | FeatureTerm::Centroid { target, .. } => {
                    y[r] = target.x;
                    y[r + 1] = target.y;
                }
                FeatureTerm::Angle { target_rad, .. } => y[r] = *target_rad,
                FeatureTerm::Distance { target, .. } => y[r] = *target,
            }
            r += t.dim();
        }
        y
    }

    /// y = F(S).
    ///
    /// Fails with [`FeatureError::WrongLength`] / [`FeatureError::NonFinite`] for a bad `s`, and
    /// with [`FeatureError::Degenerate`] when an angle side has zero length.
    pub fn eval(&self, s: &[Point]) -> Result<DVector<f64>, FeatureError> {
        self.index.check(s)?;
        let mut y = DVector::zeros(self.dim);
        let mut r = 0;
        for (k, t) in self.terms.iter().enumerate() {
            match t {
                FeatureTerm::Point { index, .. } => {
                    y[r] = s[*index].x;
                    y[r + 1] = s[*index].y;
                }
                FeatureTerm::Angle { vertex, a, b, .. } => {
                    y[r] = angle_value(s[*vertex], s[*a], s[*b])
                        .ok_or_else(|| self.degenerate(k, "an angle side has zero length"))?;
                }
                FeatureTerm::Distance { a, b, .. } => y[r] = s[*a].dist(s[*b]),
                FeatureTerm::Centroid { indices, .. } => {
                    let c = centroid(s, indices);
                    y[r] = c.x;
                    y[r + 1] = c.y;
                }
            }
            r += t.dim();
        }
        Ok(y)
    }

    /// ∂y/∂S, an m × 2K matrix.
    ///
    /// Fails like [`FeatureMap::eval`], and also with [`FeatureError::Degenerate`] for a
    /// distance term between coincident points (its gradient is undefined there).
    pub fn jacobian(&self, s: &[Point]) -> Result<DMatrix<f64>, FeatureError> {
        self.index.check(s)?;
        let mut j = DMatrix::zeros(self.dim, 2 * self.n_points());
        let mut r = 0;
        for (k, t) in self.terms.iter().enumerate() {
            match t {
                FeatureTerm::Point { index, .. } => {
                    j[(r, 2 * index)] = 1.0;
                    j[(r + 1, 2 * index + 1)] = 1.0;
                }
                FeatureTerm::Angle { vertex, a, b, .. } => {
                    let (_, g) = angle_with_grad(s[*vertex], s[*a], s[*b])
                        .ok_or_else(|| self.degenerate(k, "an angle side has zero length"))?;
                    add_grad(&mut j, r, *vertex, g[0]);
                    add_grad(&mut j, r, *a, g[1]);
                    add_grad(&mut j, r, *b, g[2]);
                }
                FeatureTerm::Distance { a, b, .. } => {
                    let d = s[*a] - s[*b];
                    let n = d.norm();
                    if n < MIN_DISTANCE_PX {
                        return Err(self.degenerate(k, "the two points coincide"));
                    }
                    add_grad(&mut j, r, *a, d / n);
                    add_grad(&mut j, r, *b, -(d / n));
                }
                FeatureTerm::Centroid { indices, .. } => {
                    let w = 1.0 / indices.len() as f64;
                    for &i in indices {
                        j[(r, 2 * i)] += w;
                        j[(r + 1, 2 * i + 1)] += w;
                    }
                }
            }
            r += t.dim();
        }
        Ok(j)
    }

    /// y − y_d, with angle components wrapped into (−π, π].
    ///
    /// Fails like [`FeatureMap::eval`].
    pub fn error(&self, s: &[Point]) -> Result<DVector<f64>, FeatureError> {
        let mut e = self.eval(s)? - self.target();
        for (r, k) in self.component_kinds().iter().enumerate() {
            if *k == ComponentKind::Angle {
                e[r] = wrap_angle(e[r]);
            }
        }
        Ok(e)
    }

    fn degenerate(&self, k: usize, reason: &str) -> FeatureError {
        FeatureError::Degenerate {
            context: format!("{} task.features[{k}]", self.terms[k].name()),
            reason: reason.to_string(),
        }
    }
}

fn centroid(s: &[Point], indices: &[usize]) -> Point {
    let mut c = Point::ZERO;
    for &i in indices {
        c += s[i];
    }
    c / indices.len() as f64
}

/// One c₃ term h ∈ [h̲, h̄] with indices resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum ShapeTerm {
    /// h = ‖s_a − s_b‖ / ‖s_a,0 − s_b,0‖ (dimensionless), bounds 1 ± max_change.
    LengthRatio {
        a: usize,
        b: usize,
        /// ‖s_a,0 − s_b,0‖ at S₀, px (> 0).
        rest_length: f64,
        max_change: f64,
    },
    /// h = the angle at `vertex` between the sides to `a` and `b`, rad, bounds
    /// [min_rad, max_rad].
    AngleRange {
        vertex: usize,
        a: usize,
        b: usize,
        min_rad: f64,
        max_rad: f64,
    },
}

impl ShapeTerm {
    /// Indices of the feedback points this term reads.
    pub fn points(&self) -> Vec<usize> {
        match self {
            ShapeTerm::LengthRatio { a, b, .. } => vec![*a, *b],
            ShapeTerm::AngleRange { vertex, a, b, .. } => vec![*vertex, *a, *b],
        }
    }
    /// (h̲, h̄).
    pub fn bounds(&self) -> (f64, f64) {
        match self {
            ShapeTerm::LengthRatio { max_change, .. } => (1.0 - max_change, 1.0 + max_change),
            ShapeTerm::AngleRange {
                min_rad, max_rad, ..
            } => (*min_rad, *max_rad),
        }
    }
    /// What h measures.
    pub fn kind(&self) -> ComponentKind {
        match self {
            ShapeTerm::LengthRatio { .. } => ComponentKind::Ratio,
            ShapeTerm::AngleRange { .. } => ComponentKind::Angle,
        }
    }
}

/// The DO shape quantities h = H(S) of the c₃ constraint (eq. 5), one component per
/// [`ShapeConstraint`], with bounds [h̲, h̄].
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeMap {
    index: IdIndex,
    terms: Vec<ShapeTerm>,
}

impl ShapeMap {
    /// Builds the map for feedback points `ids` (the order of S), the c₃ terms `specs`, and
    /// the rest configuration `s0` (length ratios are relative to S₀).
    ///
    /// Fails with [`FeatureError::UnknownId`] for an unknown id, [`FeatureError::NonFinite`] for
    /// NaN input, [`FeatureError::WrongLength`] when `s0` does not match `ids`, and
    /// [`FeatureError::InvalidTerm`] for an ill-posed term (negative `max_change`,
    /// `min_deg > max_deg`, a length ratio whose rest length is zero, an angle whose vertex is
    /// one of its sides).
    pub fn new<S: AsRef<str>>(
        ids: &[S],
        specs: &[ShapeConstraint],
        s0: &[Point],
    ) -> Result<ShapeMap, FeatureError> {
        let index = IdIndex::new(ids)?;
        index.check(s0)?;
        let mut terms = Vec::with_capacity(specs.len());
        for (k, spec) in specs.iter().enumerate() {
            let ctx = format!("constraints.shape[{k}]");
            let invalid = |reason: &str| FeatureError::InvalidTerm {
                context: ctx.clone(),
                reason: reason.to_string(),
            };
            let term = match spec {
                ShapeConstraint::LengthRatio { a, b, max_change } => {
                    check_finite(*max_change, || format!("{ctx}.max_change"))?;
                    if *max_change < 0.0 {
                        return Err(invalid("max_change must be >= 0"));
                    }
                    let (a, b) = (index.index(a, &ctx)?, index.index(b, &ctx)?);
                    let rest_length = s0[a].dist(s0[b]);
                    if rest_length < MIN_DISTANCE_PX {
                        return Err(invalid("the two points coincide at rest"));
                    }
                    ShapeTerm::LengthRatio {
                        a,
                        b,
                        rest_length,
                        max_change: *max_change,
                    }
                }
                ShapeConstraint::AngleRange {
                    vertex,
                    a,
                    b,
                    min_deg,
                    max_deg,
                } => {
                    check_finite(*min_deg, || format!("{ctx}.min_deg"))?;
                    check_finite(*max_deg, || format!("{ctx}.max_deg"))?;
                    if min_deg > max_deg {
                        return Err(invalid("min_deg must be <= max_deg"));
                    }
                    let (v, a, b) = (
                        index.index(vertex, &ctx)?,
                        index.index(a, &ctx)?,
                        index.index(b, &ctx)?,
                    );
                    if v == a || v == b || a == b {
                        return Err(invalid("vertex, a and b must be three different points"));
                    }
                    ShapeTerm::AngleRange {
                        vertex: v,
                        a,
                        b,
                        min_rad: min_deg.to_radians(),
                        max_rad: max_deg.to_radians(),
                    }
                }
            };
            terms.push(term);
        }
        Ok(ShapeMap { index, terms })
    }

    /// The number of shape quantities.
    pub fn dim(&self) -> usize {
        self.terms.len()
    }
    /// The terms, with indices resolved.
    pub fn terms(&self) -> &[ShapeTerm] {
        &self.terms
    }
    /// h̲, the lower bounds.
    pub fn lower(&self) -> DVector<f64> {
        DVector::from_iterator(self.dim(), self.terms.iter().map(|t| t.bounds().0))
    }
    /// h̄, the upper bounds.
    pub fn upper(&self) -> DVector<f64> {
        DVector::from_iterator(self.dim(), self.terms.iter().map(|t| t.bounds().1))
    }

    /// h = H(S).
    ///
    /// Fails with [`FeatureError::WrongLength`] / [`FeatureError::NonFinite`] for a bad `s`, and
    /// with [`FeatureError::Degenerate`] when an angle side has zero length.
    pub fn eval(&self, s: &[Point]) -> Result<DVector<f64>, FeatureError> {
        self.index.check(s)?;
        let mut h = DVector::zeros(self.dim());
        for (k, t) in self.terms.iter().enumerate() {
            h[k] = match t {
                ShapeTerm::LengthRatio {
                    a, b, rest_length, ..
                } => s[*a].dist(s[*b]) / rest_length,
                ShapeTerm::AngleRange { vertex, a, b, .. } => angle_value(s[*vertex], s[*a], s[*b])
                    .ok_or_else(|| self.degenerate(k, "an angle side has zero length"))?,
            };
        }
        Ok(h)
    }

    /// ∂h/∂S, a (number of terms) × 2K matrix.
    ///
    /// Fails like [`ShapeMap::eval`], and for a length ratio between coincident points.
    pub fn jacobian(&self, s: &[Point]) -> Result<DMatrix<f64>, FeatureError> {
        self.index.check(s)?;
        let mut j = DMatrix::zeros(self.dim(), 2 * self.index.ids.len());
        for (k, t) in self.terms.iter().enumerate() {
            match t {
                ShapeTerm::LengthRatio {
                    a, b, rest_length, ..
                } => {
                    let d = s[*a] - s[*b];
                    let n = d.norm();
                    if n < MIN_DISTANCE_PX {
                        return Err(self.degenerate(k, "the two points coincide"));
                    }
                    let g = d / (n * rest_length);
                    add_grad(&mut j, k, *a, g);
                    add_grad(&mut j, k, *b, -g);
                }
                ShapeTerm::AngleRange { vertex, a, b, .. } => {
                    let (_, g) = angle_with_grad(s[*vertex], s[*a], s[*b])
                        .ok_or_else(|| self.degenerate(k, "an angle side has zero length"))?;
                    add_grad(&mut j, k, *vertex, g[0]);
                    add_grad(&mut j, k, *a, g[1]);
                    add_grad(&mut j, k, *b, g[2]);
                }
            }
        }
        Ok(j)
    }

    /// Per-term violation max(0, h̲ − h, h − h̄) (0 when inside the bounds).
    ///
    /// Fails like [`ShapeMap::eval`].
    pub fn violation(&self, s: &[Point]) -> Result<DVector<f64>, FeatureError> {
        let h = self.eval(s)?;
        Ok(DVector::from_iterator(
            self.dim(),
            self.terms.iter().enumerate().map(|(k, t)| {
                let (lo, hi) = t.bounds();
                (lo - h[k]).max(h[k] - hi).max(0.0)
            }),
        ))
    }

    fn degenerate(&self, k: usize, reason: &str) -> FeatureError {
        FeatureError::Degenerate {
            context: format!("shape term constraints.shape[{k}]"),
            reason: reason.to_string(),
        }
    }
}

#[cfg(test)]
mod tests;
