//! Constraint velocities (Table I, eq. 30) and their prioritised combination by nullspace
//! projection (eq. 31), c₂ → c₁ → c₃ → tracking.
//!
//! Every constraint term carries its velocity ṙ_ci and a set of *guard* directions g in ṙ
//! space: a velocity v with gᵀv < 0 would move toward the violation (the end-effector toward
//! its obstacle for c₂, p_o toward its obstacle for c₁, H away from the centre of its bounds
//! for c₃). Its nullspace projector N_ci acts unilaterally: N_ci v is the point nearest to v
//! where every guard of c_i holds ([`crate::cone`]), and v itself when it already does. A
//! two-sided projector I − ĝĝᵀ would also forbid retreating from the obstacle, which only
//! slows the task. The combination is
//!
//! ṙ = ṙ_c2 + N_c2(ṙ_c1 + N_c1(ṙ_c3 + N_c3 ṙ_S)),
//!
//! i.e. eq. (31) with the tracking velocity in the innermost nullspace, as in Fig. 10. An
//! inactive constraint has ṙ_ci = 0 and N_ci = I.
//!
//! What the priority guarantees: ṙ meets every guard of c₂, the highest (its own velocity
//! backs each arm out along its guard, and N_c2's output lies in c₂'s cone); the velocity
//! N_c1 hands up meets every guard of c₁, and N_c3's every guard of c₃, all of them at once.
//! A lower constraint's guard is given up only where a higher constraint's correction
//! crosses it, which is what the priority order asks. Removing one violated guard's
//! component after another is not a projection when two guards of one constraint are not
//! orthogonal (two violated c₃ rows): the second takes back what the first removed.
//! Projecting every level onto the guards of all the levels above it as well was measured
//! and not taken: it holds c₁'s guard against c₂'s correction too, and a sheet of two arms
//! pressed on a gap's edge (generated dual-gap s7) stalled there, 109/120 against 110/120.

use crate::cone::{project_onto_cone, MIN_GUARD_NORM};
use dom_proto::msg::{EeClearance, ObjectClearance};
use dom_proto::Point;
use nalgebra::{DMatrix, DVector};

/// Shortest p_o − E vector used in eq. (30), px: near contact ‖p_o − E‖ → 0 and eq. (30) would
/// stop pushing exactly when it matters; the push keeps at least this size along the normal.
pub const C1_MIN_PUSH_PX: f64 = 2.0;

/// One constraint's contribution: ṙ_ci and the guard directions of N_ci.
#[derive(Clone, Debug, PartialEq)]
pub struct ConstraintTerm {
    /// ṙ_ci, 2A, px/s.
    pub velocity: DVector<f64>,
    /// Guard directions g (2A each): N_ci removes the part of a lower-priority velocity v
    /// with gᵀv < 0.
    pub guards: Vec<DVector<f64>>,
}

impl ConstraintTerm {
    /// An inactive constraint: ṙ = 0, N = I.
    pub fn inactive(n: usize) -> ConstraintTerm {
        ConstraintTerm {
            velocity: DVector::zeros(n),
            guards: Vec::new(),
        }
    }

    /// Whether the term does anything.
    pub fn is_active(&self) -> bool {
        !self.guards.is_empty() || self.velocity.norm() > 0.0
    }

    /// N_ci v for this constraint's guards alone: the nearest velocity to `v` that meets
    /// every one of them ([`project_onto_cone`]).
    pub fn project(&self, v: &DVector<f64>) -> DVector<f64> {
        project_onto_cone(v, &self.guards)
    }
}

/// The unit vector from `from` to `to`, if they differ.
fn direction(from: Point, to: Point) -> Option<Point> {
    (to - from).normalized()
}

/// c₂ for every arm (a₂ ≡ 1): active for arm `a` when d(r_a, E) < `activate_px` (the c₂
/// threshold plus the regulator's one-step look-ahead margin). Its velocity backs the arm out
/// along n (the unit normal away from the obstacle) at k_c2·(activate_px − d) px/s, k_c2 in
/// 1/s like c₁'s gain; its guard is n in the arm's two entries.
///
/// Table I's repulsion k/d³ is a departure taken on purpose: at the activation distance it is
/// a fraction of a px/s for any gain that stays bounded near contact, so it never acts
/// before the guard. The arm can be carried towards an obstacle without a command to do so
/// (a taut object pulls a force-limited grasp sideways); the guard stops commanded approach,
/// and this term is what takes the arm back out.
///
/// `ee[a]` is arm `a`'s clearance. Returns the term and which arms are active.
pub fn c2_term(ee: &[&EeClearance], activate_px: f64, k_c2: f64) -> (ConstraintTerm, Vec<bool>) {
    let n = 2 * ee.len();
    let mut term = ConstraintTerm::inactive(n);
    let mut active = vec![false; ee.len()];
    for (a, c) in ee.iter().enumerate() {
        if c.distance_px >= activate_px {
            continue;
        }
        active[a] = true;
        let Some(nrm) = direction(c.on_obstacle, c.at) else {
            continue;
        };
        let push = nrm * (k_c2 * (activate_px - c.distance_px));
        term.velocity[2 * a] += push.x;
        term.velocity[2 * a + 1] += push.y;
        let mut g = DVector::zeros(n);
        g[2 * a] = nrm.x;
        g[2 * a + 1] = nrm.y;
        term.guards.push(g);
    }
    (term, active)
}

/// c₁ (active when a₁ = 1 and d(O, E) < do_obstacle_px; the caller decides): eq. (30),
/// ṙ_c1 = k_c1 J_d,iᵀ (p_o − E) with J_d,i the rows of the feedback point nearest to p_o, and
/// the guard g = J_d,iᵀ n (the ṙ direction that moves p_o away from the obstacle along its
/// normal n). `s_i` is that feedback point, used for the normal when p_o = E.
///
/// `None` when no normal can be found (p_o, E and s_i all coincide).
pub fn c1_term(
    jd_i: &DMatrix<f64>,
    clearance: &ObjectClearance,
    s_i: Point,
    k_c1: f64,
) -> Option<ConstraintTerm> {
    let nrm = direction(clearance.on_obstacle, clearance.on_object)
        .or_else(|| direction(clearance.on_obstacle, s_i))?;
    let v = clearance.on_object - clearance.on_obstacle;
    let v = if v.norm() < C1_MIN_PUSH_PX {
        nrm * C1_MIN_PUSH_PX
    } else {
        v
    };
    let jt = jd_i.transpose();
    let velocity = &jt * DVector::from_row_slice(&[v.x, v.y]) * k_c1;
    let g = &jt * DVector::from_row_slice(&[nrm.x, nrm.y]);
    Some(ConstraintTerm {
        velocity,
        guards: vec![g],
    })
}

/// Damping of the c₃ correction's pseudo-inverse, on rows normalised to unit norm (px).
pub const C3_DAMPING: f64 = 0.1;

/// c₃ (active when a₃ = 1 and some h is outside [h̲, h̄]; inactive otherwise).
///
/// Table I writes ṙ_c3 = −k_c3 (J_H J_d)ᵀ (H − (h̲ + h̄)/2). That gradient has the wrong units
/// for a velocity: H is a ratio or an angle, so J_H is about 1/L per px, and with k_c3 ≈ 1 the
/// "velocity" is a fraction of a px/s — c₃ never pulls a slack strip straight. We keep the
/// paper's direction but take the resolved-rate (Gauss–Newton) step on the *violated* rows
/// only: with A = (J_H J_d) restricted to them and each row scaled to unit norm (so the step
/// is in px whatever H's unit), ṙ_c3 = −k_c3 Â⁺ ê, ê_i = (h_i − centre_i)/‖A_i‖, k_c3 in 1/s.
/// Each violated row is also a guard: a lower-priority velocity may not move that h further
/// from the centre of its bounds.
///
/// `jh` is ∂H/∂S (h × 2K), `jd` is J_d (2K × 2A). Inactive when the sizes do not fit.
pub fn c3_term(
    jd: &DMatrix<f64>,
    jh: &DMatrix<f64>,
    h: &[f64],
    lo: &[f64],
    hi: &[f64],
    k_c3: f64,
) -> ConstraintTerm {
    let n = jd.ncols();
    if jh.nrows() != h.len()
        || jh.ncols() != jd.nrows()
        || lo.len() != h.len()
        || hi.len() != h.len()
    {
        return ConstraintTerm::inactive(n);
    }
    let a = jh * jd;
    let mut rows = Vec::new();
    let mut err = Vec::new();
    let mut guards = Vec::new();
    for (i, (&v, (&l, &u))) in h.iter().zip(lo.iter().zip(hi)).enumerate() {
        if v >= l && v <= u {
            continue;
        }
        let row = a.row(i).transpose();
        let norm = row.norm();
        if !norm.is_finite() || norm < MIN_GUARD_NORM {
            continue;
        }
        let e = v - 0.5 * (l + u);
        rows.push(row.transpose() / norm);
        err.push(e / norm);
        // moving along +row raises h_i: forbid moving it further from the centre
        guards.push(&row * (-e.signum()));
    }
    if rows.is_empty() {
        return ConstraintTerm::inactive(n);
    }
    let m = DMatrix::from_rows(&rows);
    let Some(pinv) = crate::jacobian::damped_pinv(&m, C3_DAMPING) else {
        return ConstraintTerm::inactive(n);
    };
    ConstraintTerm {
        velocity: pinv * DVector::from_vec(err) * (-k_c3),
        guards,
    }
}

/// ṙ = ṙ_c2 + N_c2(ṙ_c1 + N_c1(ṙ_c3 + N_c3 ṙ_S)) (module doc).
pub fn combine(
    c2: &ConstraintTerm,
    c1: &ConstraintTerm,
    c3: &ConstraintTerm,
    task: &DVector<f64>,
) -> DVector<f64> {
    let inner = &c3.velocity + c3.project(task);
    let mid = &c1.velocity + c1.project(&inner);
    &c2.velocity + c2.project(&mid)
}

/// Grasp separation beyond the rest separation that the stretch guard tolerates, as a fraction
/// of the rest separation (camera noise and the object's small elastic stretch).
pub const STRETCH_SLACK: f64 = 0.05;

/// Gain pulling two end-effectors back together once they are farther apart than the
/// guard's limit, 1/s.
pub const K_STRETCH: f64 = 2.0;

/// The stretch guard of a two-arm grasp: the object is (nearly) inextensible, so the arms
/// must never pull it apart. With `r` the end-effector positions (2A, px) and `rest_px` the
/// rest-shape distance between the two grasps, once ‖r₁ − r₂‖ exceeds
/// `rest_px`·(1 + [`STRETCH_SLACK`]) the separating component of the relative velocity is
/// removed (split equally between the arms) and replaced by a pull-back at [`K_STRETCH`]
/// times the excess. Compression is left alone (a sheet is squeezed through gaps). Not two
/// arms, or non-finite input: `v` unchanged.
pub fn stretch_guard(v: &DVector<f64>, r: &DVector<f64>, rest_px: f64) -> DVector<f64> {
    if v.len() != 4 || r.len() != 4 || !rest_px.is_finite() || rest_px <= 0.0 {
        return v.clone();
    }
    let d = Point::new(r[2] - r[0], r[3] - r[1]);
    let len = d.norm();
    let limit = rest_px * (1.0 + STRETCH_SLACK);
    if !len.is_finite() || len <= limit {
        return v.clone();
    }
    let u = d * (1.0 / len);
    let rel = Point::new(v[2] - v[0], v[3] - v[1]).dot(u);
    let wanted = -K_STRETCH * (len - limit);
    if rel <= wanted {
        return v.clone();
    }
    let fix = (wanted - rel) * 0.5;
    let mut out = v.clone();
    out[0] -= u.x * fix;
    out[1] -= u.y * fix;
    out[2] += u.x * fix;
    out[3] += u.y * fix;
    out
}

/// Scales ṙ uniformly so that no arm's speed exceeds `max_speed` px/s (keeps the direction,
/// hence every guard's sign). Non-finite entries give a zero velocity.
pub fn saturate(v: &DVector<f64>, max_speed: f64) -> DVector<f64> {
    if v.iter().any(|x| !x.is_finite()) {
        return DVector::zeros(v.len());
    }
    let fastest = (0..v.len() / 2)
        .map(|a| v[2 * a].hypot(v[2 * a + 1]))
        .fold(0.0, f64::max);
    if fastest > max_speed {
        v * (max_speed / fastest)
    } else {
        v.clone()
    }
}

#[cfg(test)]
mod stretch_tests {
    use super::*;

    #[test]
    fn the_stretch_guard_stops_separation_and_pulls_back() {
        let r = DVector::from_row_slice(&[0.0, 0.0, 0.0, 150.0]); // 150 px apart, rest 100
        let v = DVector::from_row_slice(&[0.0, 0.0, 10.0, 40.0]); // arm 2 runs away
        let g = stretch_guard(&v, &r, 100.0);
        let rel_y = g[3] - g[1];
        assert!((rel_y - (-K_STRETCH * 45.0)).abs() < 1e-9, "{g}");
        // the sideways part is kept
        assert!((g[2] - g[0] - 10.0).abs() < 1e-9);
        // within the slack, or compressing: untouched
        let near = DVector::from_row_slice(&[0.0, 0.0, 0.0, 104.0]);
        assert_eq!(stretch_guard(&v, &near, 100.0), v);
        let closing = DVector::from_row_slice(&[0.0, 0.0, 0.0, -200.0]);
        assert_eq!(stretch_guard(&closing, &r, 100.0), closing);
        // one arm: untouched
        let v1 = DVector::from_row_slice(&[1.0, 2.0]);
        assert_eq!(stretch_guard(&v1, &DVector::zeros(2), 100.0), v1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::scenario::ArmName;
    use dom_proto::Rng;

    fn ee(arm: ArmName, at: Point, obstacle_point: Point) -> EeClearance {
        EeClearance {
            arm,
            at,
            distance_px: at.dist(obstacle_point),
            on_obstacle: obstacle_point,
            obstacle: "box".into(),
        }
    }

    #[test]
    fn c2_combination_never_approaches_the_obstacle() {
        let left = ee(ArmName::Left, Point::new(10.0, 8.0), Point::new(10.0, 0.0));
        let right = ee(
            ArmName::Right,
            Point::new(50.0, 50.0),
            Point::new(53.0, 54.0),
        );
        let (c2, active) = c2_term(&[&left, &right], 12.0, 10.0);
        assert_eq!(active, vec![true, true]);
        let n_left = Point::new(0.0, 1.0);
        let n_right = Point::new(-0.6, -0.8);
        let jd = DMatrix::from_row_slice(2, 4, &[1.0, 0.2, 0.5, 0.0, -0.3, 1.0, 0.0, 0.5]);
        let clearance = ObjectClearance {
            distance_px: 5.0,
            on_object: Point::new(30.0, 5.0),
            on_obstacle: Point::new(30.0, 0.0),
            obstacle: "box".into(),
            nearest_feedback: 0,
        };
        let c1 = c1_term(&jd, &clearance, Point::new(30.0, 10.0), 1.0).unwrap();
        let c3 = ConstraintTerm::inactive(4);
        let mut rng = Rng::new(7);
        for _ in 0..500 {
            let task = DVector::from_fn(4, |_, _| rng.range(-100.0, 100.0));
            let v = saturate(&combine(&c2, &c1, &c3, &task), 60.0);
            let approach_left = -(v[0] * n_left.x + v[1] * n_left.y);
            let approach_right = -(v[2] * n_right.x + v[3] * n_right.y);
            assert!(approach_left <= 1e-9, "left approaches at {approach_left}");
            assert!(
                approach_right <= 1e-9,
                "right approaches at {approach_right}"
            );
            // Task components that already recede are kept as they are.
            let task_left = task[0] * n_left.x + task[1] * n_left.y;
            if task_left > 0.0 && c1.project(&task) == task {
                assert!((v[0] * n_left.x + v[1] * n_left.y) > 0.0);
            }
        }
    }

    #[test]
    fn c1_guard_blocks_pushing_the_object_in() {
        let jd = DMatrix::<f64>::identity(2, 2);
        let clearance = ObjectClearance {
            distance_px: 0.0,
            on_object: Point::new(5.0, 0.0),
            on_obstacle: Point::new(5.0, 0.0),
            obstacle: "box".into(),
            nearest_feedback: 0,
        };
        let c1 = c1_term(&jd, &clearance, Point::new(5.0, 10.0), 1.0).unwrap();
        assert!((c1.velocity[1] - C1_MIN_PUSH_PX).abs() < 1e-12);
        let v = combine(
            &ConstraintTerm::inactive(2),
            &c1,
            &ConstraintTerm::inactive(2),
            &DVector::from_row_slice(&[3.0, -10.0]),
        );
        assert!((v[0] - 3.0).abs() < 1e-12);
        assert!(v[1] > 0.0);
    }

    #[test]
    fn c3_pushes_h_back_into_bounds() {
        let jd = DMatrix::<f64>::identity(2, 2);
        let jh = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let t = c3_term(&jd, &jh, &[5.0], &[0.0], &[2.0], 0.5);
        // Gauss–Newton on the violated row: −k (h − centre) = −0.5·4 = −2, damped by
        // 1/(1 + λ²)
        let want = -2.0 / (1.0 + C3_DAMPING * C3_DAMPING);
        assert!((t.velocity[0] - want).abs() < 1e-12, "{}", t.velocity);
        assert!(t.velocity[1].abs() < 1e-12);
        let inside = c3_term(&jd, &jh, &[1.5], &[0.0], &[2.0], 0.5);
        assert!(!inside.is_active());
        let v = combine(
            &ConstraintTerm::inactive(2),
            &ConstraintTerm::inactive(2),
            &t,
            &DVector::from_row_slice(&[4.0, 1.0]),
        );
        assert!(v[0] <= want + 1e-12 && (v[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn c3_step_is_in_px_whatever_the_unit_of_h() {
        // a length ratio h = ‖s₁ − s₂‖ / L with L = 110 px: ∂h/∂s is 1/L per px, so the
        // paper's gradient would be a hundredth of a px/s; the step moves s₂ by the missing
        // length (0.09 L ≈ 9.9 px) per second at k = 1
        let l = 110.0;
        let jd = DMatrix::<f64>::identity(2, 2);
        let jh = DMatrix::from_row_slice(1, 2, &[-1.0 / l, 0.0]);
        let t = c3_term(&jd, &jh, &[0.91], &[0.98], &[1.02], 1.0);
        let want = -0.09 * l / (1.0 + C3_DAMPING * C3_DAMPING);
        assert!((t.velocity[0] - want).abs() < 1e-9, "{}", t.velocity);
        // the guard forbids shortening it further
        let v = t.project(&DVector::from_row_slice(&[5.0, 1.0]));
        assert!(v[0].abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12, "{v}");
    }

    #[test]
    fn every_guard_of_a_level_holds_together_and_c2s_hold_in_the_end() {
        // two c₃ rows at an angle, both violated by the task: removing the first's part, then
        // the second's, gives (−0.5, −0.5) and puts the first violation back
        let c3 = ConstraintTerm {
            velocity: DVector::zeros(2),
            guards: vec![
                DVector::from_row_slice(&[1.0, 0.0]),
                DVector::from_row_slice(&[-1.0, 1.0]),
            ],
        };
        let none = ConstraintTerm::inactive(2);
        let v = combine(&none, &none, &c3, &DVector::from_row_slice(&[-1.0, -1.0]));
        assert!(v.norm() < 1e-12, "{v}");
        // random guards at every level: N_c1 hands up a velocity meeting all of c₁'s, and
        // the command meets all of c₂'s, whatever the levels below asked
        let mut rng = Rng::new(11);
        for _ in 0..500 {
            let mut r = || DVector::from_fn(4, |_, _| 2.0 * rng.next_f64() - 1.0);
            let mut t = || ConstraintTerm {
                velocity: DVector::zeros(4),
                guards: vec![r(), r(), r()],
            };
            let (c1, mut c2, c3) = (t(), t(), t());
            let task = DVector::from_fn(4, |_, _| 100.0 * (2.0 * rng.next_f64() - 1.0));
            let mid = c1.project(&(&c3.velocity + c3.project(&task)));
            for g in &c1.guards {
                assert!(g.dot(&mid) >= -1e-7, "c₁: {g} · {mid} < 0");
            }
            // c₂'s own velocity: a push along its first guard
            c2.velocity = &c2.guards[0] * 3.0;
            c2.guards.truncate(1);
            let v = combine(&c2, &c1, &c3, &task);
            assert!(c2.guards[0].dot(&v) >= -1e-7, "c₂: {v}");
        }
    }

    #[test]
    fn saturation_is_uniform() {
        let v = saturate(&DVector::from_row_slice(&[120.0, 0.0, 0.0, 30.0]), 60.0);
        assert!((v[0] - 60.0).abs() < 1e-12 && (v[3] - 15.0).abs() < 1e-12);
        let bad = saturate(&DVector::from_row_slice(&[f64::NAN, 0.0]), 60.0);
        assert_eq!(bad.norm(), 0.0);
    }
}
