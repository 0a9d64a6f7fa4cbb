//! Node costs of the pivot planner: path length, or the composite cost Len/f_P of
//! eq. (10)–(11) with the minimum passage width of Algorithm 2.

use dom_proto::scenario::{CostKind, PlannerParams};
use serde::{Deserialize, Serialize};

/// The minimum passage width of a path that crosses no passage (P_σ = ∅).
pub const NO_PASSAGE: f64 = f64::INFINITY;

/// How a node's cost is computed from its path length L (px) and the minimum width w (px) of
/// the valid passages its path from the root crosses ([`NO_PASSAGE`] if none).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CostModel {
    /// Which cost.
    pub kind: CostKind,
    /// f̲_P of eq. (11), px: passages at most this wide count as too narrow.
    pub min_passage_px: f64,
    /// ε̲_P of eq. (11): f_P of a path through a too-narrow passage.
    pub eps_narrow: f64,
    /// ε̄_P of eq. (11): f_P of a path through no passage, px.
    pub eps_open: f64,
    /// The largest f_P any path can get: `max(ε̄_P, ε̲_P)` (f_P is capped at ε̄_P); used for
    /// the cost lower bound that lets choose-parent and rewire skip hopeless candidates.
    f_max: f64,
}

impl CostModel {
    /// The cost model of `params` for `kind`. `eps_open` defaults to the image diagonal
    /// (`diagonal_px`). Parameter ranges are validated by the caller ([`crate::PlanError`]).
    pub fn new(kind: CostKind, params: &PlannerParams, diagonal_px: f64) -> CostModel {
        let eps_open = params.eps_open_px.unwrap_or(diagonal_px);
        CostModel {
            kind,
            min_passage_px: params.min_passage(),
            eps_narrow: params.eps_narrow,
            eps_open,
            f_max: eps_open.max(params.eps_narrow),
        }
    }

    /// Whether this cost needs the passage crossings of edges (only the composite one does).
    pub fn uses_passages(&self) -> bool {
        self.kind == CostKind::Composite
    }

    /// f_P of eq. (11) for minimum crossed width `w` ([`NO_PASSAGE`] if none), px. A
    /// passage at least ε̄_P wide counts as no passage (f_P = ε̄_P): with the default ε̄_P,
    /// the image diagonal, that is eq. (11) as it stands; with ε̄_P derived from the object
    /// (dom-proto's `scenario::derive`), a passage wide enough for the object risks nothing
    /// and only length decides.
    pub fn f_p(&self, w: f64) -> f64 {
        if w == NO_PASSAGE {
            self.eps_open
        } else if w <= self.min_passage_px {
            self.eps_narrow
        } else {
            w.min(self.eps_open)
        }
    }

    /// The cost of a node with path length `len` px and minimum crossed width `w`.
    pub fn cost(&self, len: f64, w: f64) -> f64 {
        match self.kind {
            CostKind::Composite => len / self.f_p(w),
            CostKind::Length | CostKind::Clearance => len,
        }
    }

    /// `(cost(len, w), lower_bound(1, w))` with f_P evaluated once (the same values).
    #[inline]
    pub fn cost_and_unit_bound(&self, len: f64, w: f64) -> (f64, f64) {
        match self.kind {
            CostKind::Composite => {
                let f = self.f_p(w);
                let f_up = if w == NO_PASSAGE {
                    self.f_max
                } else {
                    f.max(self.eps_narrow)
                };
                (len / f, 1.0 / f_up)
            }
            CostKind::Length | CostKind::Clearance => (len, 1.0),
        }
    }

    /// Whether a node's cost can never be below its parent's: f_P is non-decreasing in the
    /// width (ε̲_P ≤ f̲_P, so a too-narrow passage never scores above a valid one, and f_P
    /// is capped at ε̄_P ≥ ε̲_P), so a longer path with a narrower minimum
    /// never costs less. Always true for the length costs. Then no rewire can close a parent
    /// cycle: an ancestor's cost is at most the new node's, which no path through it beats.
    /// The float costs keep the order (rounded sums, quotients and minima are monotone).
    pub fn is_monotone(&self) -> bool {
        match self.kind {
            CostKind::Composite => {
                self.eps_narrow <= self.min_passage_px && self.eps_open >= self.f_max
            }
            CostKind::Length | CostKind::Clearance => true,
        }
    }

    /// A lower bound of the cost of any path of length `len` whose prefix has minimum width
    /// `w`: crossing more passages can only lower the width, so f_P is at most the largest
    /// value it takes on widths ≤ `w`.
    pub fn lower_bound(&self, len: f64, w: f64) -> f64 {
        match self.kind {
            CostKind::Composite => {
                let f_up = if w == NO_PASSAGE {
                    self.f_max
                } else {
                    self.f_p(w).max(self.eps_narrow)
                };
                len / f_up
            }
            CostKind::Length | CostKind::Clearance => len,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> CostModel {
        let p = PlannerParams {
            min_passage_px: Some(10.0),
            eps_narrow: 1e-3,
            ..PlannerParams::default()
        };
        CostModel::new(CostKind::Composite, &p, 500.0)
    }

    #[test]
    fn f_p_follows_eq_11() {
        let m = model();
        assert_eq!(m.f_p(NO_PASSAGE), 500.0);
        assert_eq!(m.f_p(10.0), 1e-3);
        assert_eq!(m.f_p(4.0), 1e-3);
        assert_eq!(m.f_p(42.0), 42.0);
        assert_eq!(m.cost(420.0, 42.0), 10.0);
        assert_eq!(m.cost(500.0, NO_PASSAGE), 1.0);
    }

    #[test]
    fn lower_bound_never_exceeds_a_reachable_cost() {
        let m = model();
        for &w0 in &[NO_PASSAGE, 120.0, 50.0, 11.0, 5.0] {
            for &w1 in &[NO_PASSAGE, 120.0, 80.0, 50.0, 11.0, 5.0] {
                let w = w0.min(w1);
                assert!(m.lower_bound(100.0, w0) <= m.cost(100.0, w), "{w0} {w1}");
            }
        }
        assert!(m.is_monotone());
        for &w in &[NO_PASSAGE, 120.0, 50.0, 11.0, 10.0, 5.0] {
            assert_eq!(
                m.cost_and_unit_bound(42.0, w),
                (m.cost(42.0, w), m.lower_bound(1.0, w))
            );
        }
        // a too-narrow passage scoring above valid ones, or an open path scoring below a wide
        // passage, breaks the order
        let p = PlannerParams {
            min_passage_px: Some(10.0),
            eps_narrow: 20.0,
            ..PlannerParams::default()
        };
        assert!(!CostModel::new(CostKind::Composite, &p, 500.0).is_monotone());
        // a passage wider than ε̄_P counts as open: the order holds
        let p = PlannerParams {
            eps_open_px: Some(100.0),
            ..PlannerParams::default()
        };
        let open = CostModel::new(CostKind::Composite, &p, 500.0);
        assert!(open.is_monotone());
        assert_eq!(open.f_p(120.0), 100.0);
        assert_eq!(open.f_p(80.0), 80.0);
        assert_eq!(open.cost(300.0, 120.0), open.cost(300.0, NO_PASSAGE));
        let l = CostModel::new(CostKind::Length, &PlannerParams::default(), 500.0);
        assert!(l.is_monotone());
        assert_eq!(l.cost(12.5, 3.0), 12.5);
        assert!(!l.uses_passages());
    }
}
