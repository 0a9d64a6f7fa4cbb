//! The Euclidean projection of a velocity onto a polyhedral cone {x : gᵀx ≥ 0 for every
//! guard g}: the nullspace projectors of the constraints ([`crate::constraints`]).
//!
//! Removing each violated guard's component in turn is not a projection when two guards are
//! not orthogonal: taking out the second can put back what the first removed, and the
//! result violates the first guard (two violated c₃ rows, c₁ against c₂). The projection is
//! found exactly instead: it is the KKT point of min ½‖x − v‖² s.t. Gx ≥ 0, x = v + G_Sᵀμ
//! with μ ≥ 0 on an active set S, which is searched over every S of at most `dim` guards
//! (a cone in ṙ space has at most 4 dimensions and a tick a handful of guards). The cone
//! always holds 0, so there is always an answer; `0` is also what comes back in the
//! degenerate cases the search cannot settle.

use nalgebra::{DMatrix, DVector};

/// Guards shorter than this are ignored (no direction to protect).
pub const MIN_GUARD_NORM: f64 = 1e-9;

/// A guard counts as met at gᵀx ≥ −this (unit guards, px/s).
pub const GUARD_TOLERANCE: f64 = 1e-9;

/// More guards than this are not searched exactly (2^m active sets): they are met by
/// repeated one-guard projections, or the velocity is 0.
pub const MAX_EXACT_GUARDS: usize = 12;

/// Rounds of one-guard projections for more than [`MAX_EXACT_GUARDS`] guards.
const CYCLIC_ROUNDS: usize = 200;

/// The point of {x : gᵀx ≥ 0 ∀ g ∈ `guards`} nearest to `v` (all vectors of `v`'s length;
/// guards of another length or shorter than [`MIN_GUARD_NORM`] are ignored). `v` itself when
/// it meets every guard; never anything that violates one (by more than
/// [`GUARD_TOLERANCE`] per unit guard).
pub fn project_onto_cone(v: &DVector<f64>, guards: &[DVector<f64>]) -> DVector<f64> {
    let units: Vec<DVector<f64>> = guards
        .iter()
        .filter(|g| g.len() == v.len() && g.norm() >= MIN_GUARD_NORM)
        .map(|g| g / g.norm())
        .collect();
    if meets(v, &units) {
        return v.clone();
    }
    if units.len() > MAX_EXACT_GUARDS {
        return cyclic(v, &units);
    }
    let mut best: Option<DVector<f64>> = None;
    for set in 1u32..(1u32 << units.len()) {
        if set.count_ones() as usize > v.len() {
            continue;
        }
        let Some(x) = kkt_point(v, &units, set) else {
            continue;
        };
        if meets(&x, &units)
            && best
                .as_ref()
                .is_none_or(|b| (&x - v).norm() < (b - v).norm())
        {
            best = Some(x);
        }
    }
    best.unwrap_or_else(|| DVector::zeros(v.len()))
}

/// Whether `x` meets every (unit) guard.
fn meets(x: &DVector<f64>, units: &[DVector<f64>]) -> bool {
    units.iter().all(|g| g.dot(x) >= -GUARD_TOLERANCE)
}

/// v + G_Sᵀμ with G_S x = 0, for the guards in bit set `set`, when the Gram matrix is
/// invertible and every μ ≥ 0 (the KKT conditions on S); `None` otherwise.
fn kkt_point(v: &DVector<f64>, units: &[DVector<f64>], set: u32) -> Option<DVector<f64>> {
    let rows: Vec<&DVector<f64>> = (0..units.len())
        .filter(|i| set & (1 << i) != 0)
        .map(|i| &units[i])
        .collect();
    let g = DMatrix::from_fn(rows.len(), v.len(), |r, c| rows[r][c]);
    let gram = &g * g.transpose();
    let mu = gram.try_inverse()? * (&g * v) * -1.0;
    // a NaN multiplier (a near-singular Gram) is no answer either
    if mu.iter().any(|&m| m.is_nan() || m < -GUARD_TOLERANCE) {
        return None;
    }
    Some(v + g.transpose() * mu)
}

/// Repeated one-guard projections (each removes a violated guard's component), for many
/// guards; 0 when they do not settle.
fn cyclic(v: &DVector<f64>, units: &[DVector<f64>]) -> DVector<f64> {
    let mut x = v.clone();
    for _ in 0..CYCLIC_ROUNDS {
        for g in units {
            let d = g.dot(&x);
            if d < 0.0 {
                x -= g * d;
            }
        }
        if meets(&x, units) {
            return x;
        }
    }
    DVector::zeros(v.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::Rng;

    fn dv(x: &[f64]) -> DVector<f64> {
        DVector::from_row_slice(x)
    }

    #[test]
    fn two_guards_that_sequential_removal_breaks_are_both_met() {
        // y ≥ x ≥ 0: removing x's part of (−1, −1), then the second guard's, gives
        // (−0.5, −0.5), which violates the first guard again; the cone's nearest point is 0
        let guards = [dv(&[1.0, 0.0]), dv(&[-1.0, 1.0])];
        let x = project_onto_cone(&dv(&[-1.0, -1.0]), &guards);
        assert!(x.norm() < 1e-12, "{x}");
        // a velocity inside the cone passes unchanged
        let inside = dv(&[1.0, 3.0]);
        assert_eq!(project_onto_cone(&inside, &guards), inside);
        // one violated guard: its component is removed, the rest kept
        let x = project_onto_cone(&dv(&[-2.0, 5.0]), &guards);
        assert!((&x - dv(&[0.0, 5.0])).norm() < 1e-12, "{x}");
    }

    #[test]
    fn the_projection_meets_every_guard_and_is_nearest() {
        let mut rng = Rng::new(7);
        for _ in 0..2000 {
            let n = if rng.next_f64() < 0.5 { 2 } else { 4 };
            let m = 1 + (rng.next_f64() * 6.0) as usize;
            let r = |rng: &mut Rng| DVector::from_fn(n, |_, _| 2.0 * rng.next_f64() - 1.0);
            let guards: Vec<DVector<f64>> = (0..m).map(|_| r(&mut rng)).collect();
            let v = r(&mut rng) * 100.0;
            let x = project_onto_cone(&v, &guards);
            for g in &guards {
                assert!(g.dot(&x) >= -1e-7 * g.norm(), "{g} · {x} < 0 for v = {v}");
            }
            // nearest: no point of the cone sampled round x is nearer to v
            for _ in 0..20 {
                let y = &x + r(&mut rng) * 5.0;
                if guards.iter().all(|g| g.dot(&y) >= 0.0) {
                    assert!(
                        (&y - &v).norm() >= (&x - &v).norm() - 1e-7,
                        "{y} nearer than {x}"
                    );
                }
            }
        }
    }

    #[test]
    fn many_guards_are_met_by_cycling_and_short_ones_are_ignored() {
        let guards: Vec<DVector<f64>> = (0..20)
            .map(|k| {
                let a = k as f64 * 0.1;
                dv(&[a.cos(), a.sin()])
            })
            .chain([dv(&[0.0, 1e-12])])
            .collect();
        let x = project_onto_cone(&dv(&[-3.0, -1.0]), &guards);
        assert!(guards[..20].iter().all(|g| g.dot(&x) >= -1e-9), "{x}");
    }
}
