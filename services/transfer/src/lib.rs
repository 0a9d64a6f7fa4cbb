//! # dom-transfer — path-set generation by path transfer (paper §IV)
//!
//! Given the pivot path σ_p (planned elsewhere, with its ordered passage crossings), this
//! crate builds one path per feedback point, from S₀ to S_d:
//!
//! * [`assumptions`] — δ_p (eq. 16) and the two transfer assumptions of §IV-A;
//! * [`forward`] — forward path transfer, Algorithm 3 (eq. 17–18), used when they hold;
//! * [`general`] — Algorithm 4: pivot path repositioning (eq. 19–21) and deformable path
//!   transfer (eq. 22–23);
//! * [`exit`] — the passage spans a compression is held over, and the straight exit run
//!   after a narrow passage (`passage_exit_run_px`);
//! * [`resolve`] — the extra repositioning points that push what still collides near a
//!   passage out of the obstacles, and the detour around an inflated obstacle (§VI-E);
//! * [`homotopy`] — the strong homotopic-like check (eq. 14–15, Definition 1);
//! * [`smooth`] — quadratic B-spline smoothing and densification for tracking;
//! * [`bench`](mod@bench) — the `pathset_k{K}` timing figures.
//!
//! [`generate_path_set`] runs the whole pipeline. Everything is pure: no I/O, no async, f64 px
//! in image space (origin top-left, y down).
//!
//! The Zenoh service wrapper is the module `service`, compiled only with the cargo feature
//! `service` (enabled by dom-cli and dom-tests): without it this crate depends on neither
//! zenoh, tokio nor clap.

pub mod assumptions;
pub mod bench;
pub mod collide;
mod error;
pub mod exit;
pub mod fixtures;
pub mod forward;
pub mod general;
pub mod homotopy;
pub mod resolve;
#[cfg(feature = "service")]
pub mod service;
pub mod smooth;

pub use assumptions::{check_assumptions, delta_p, AssumptionReport};
pub use bench::{bench_pathset, bench_transfer, BenchFigure};
pub use error::TransferError;
pub use general::{CrossingUse, PassageAdjustment, PassageCompression, RepositionAction};
pub use homotopy::PairReport;
pub use resolve::ResolveReport;

use collide::{colliding_segments, path_is_free};
use dom_proto::scenario::{Departure, PlannerParams};
use dom_proto::{Passage, PassageCrossing, Path, PathSet, Point, PointPath, Scene};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::time::Instant;

/// Largest gap (px) accepted between a pivot path's end points and the pivot's s_0,p / s_d,p.
/// Smaller gaps are closed with a straight segment (a planner stops within its goal radius);
/// exact matches below [`dom_proto::path::JOIN_TOLERANCE_PX`] are snapped.
pub const PIVOT_ENDPOINT_TOLERANCE_PX: f64 = 10.0;

/// Which procedure produced the path set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Algorithm 3: forward path transfer (the transfer assumptions hold).
    Forward,
    /// Algorithm 4: repositioning and deformable path transfer.
    General,
}

/// Which procedure to use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodChoice {
    /// Forward transfer when the transfer assumptions hold and its result is collision-free,
    /// the general procedure otherwise (the default).
    #[default]
    Auto,
    /// Always forward transfer (with the δ_p path when given, else the small-δ pivot path),
    /// even if the result collides.
    Forward,
    /// Always the general procedure.
    General,
}

/// Everything path-set generation needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TransferInput {
    /// Obstacles and walls.
    pub scene: Scene,
    /// The valid passages the pivot path was planned against (crossings index this list).
    pub passages: Vec<Passage>,
    /// Feedback ids, in the order of `s0` and `sd`.
    pub ids: Vec<String>,
    /// S₀, px.
    pub s0: Vec<Point>,
    /// S_d, px.
    pub sd: Vec<Point>,
    /// The pivot's feedback id s_p.
    pub pivot: String,
    /// σ_p planned with a small δ (passage-aware), from s_0,p to s_d,p. The general procedure
    /// always starts from this path (its crossings are the ones given).
    pub pivot_path: Path,
    /// Ordered crossings of `pivot_path` through `passages` (P_σp(1)).
    pub crossings: Vec<PassageCrossing>,
    /// The pivot path planned in int_δp(X_free) (transfer assumption 1), `None` when the
    /// planner found none.
    pub pivot_path_delta_p: Option<Path>,
    /// δ̲ (`reposition_clearance_px`) and `densify_px` are used.
    pub params: PlannerParams,
    /// Which procedure to use ([`MethodChoice::Auto`] unless testing or comparing).
    #[serde(default)]
    pub method: MethodChoice,
}

/// How each path came about.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PathReport {
    pub id: String,
    /// Whether the directly forward-transferred path (Algorithm 3 with the small-δ σ_p)
    /// collides.
    pub direct_collides: bool,
    /// Crossing indices where eq. (22) compressed this path's crossing point.
    pub compressed_at: Vec<usize>,
    /// Extra repositioning and detours (general procedure only).
    pub resolve: ResolveReport,
    /// Whether the B-spline was accepted (else the raw path, densified, is used).
    pub smoothed: bool,
    /// Whether the final path is collision-free.
    pub feasible: bool,
}

/// Wall-clock time of each stage, ms.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Timings {
    pub transfer_ms: f64,
    pub resolve_ms: f64,
    pub smooth_ms: f64,
    pub homotopy_ms: f64,
    pub total_ms: f64,
}

/// The generated path set and everything learnt on the way.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TransferOutput {
    pub method: Method,
    /// Why the forward procedure was not used although the assumptions held, if so.
    pub fallback_reason: Option<String>,
    /// δ_p of eq. (16), px.
    pub delta_p: f64,
    pub assumptions: AssumptionReport,
    /// σ_p* (general) or the δ_p pivot path (forward).
    pub pivot_path_repositioned: Path,
    /// What repositioning did at each crossing (general only).
    pub repositioning: Vec<PassageAdjustment>,
    /// The chord compression at each crossing (general only).
    pub compression: Vec<PassageCompression>,
    /// The straight runs inserted after narrow passages (general only, with
    /// `passage_exit_run_px` > 0).
    pub exit_runs: Vec<ExitRunReport>,
    /// Which transferred crossings the general procedure used ([`CrossingUse`]).
    pub crossing_use: CrossingUse,
    /// Feedback ids whose directly forward-transferred path collides.
    pub direct_transfer_colliding: Vec<String>,
    /// The raw path set (polylines).
    pub raw: PathSet,
    /// The smoothed, densified path set handed to tracking.
    pub smoothed: PathSet,
    pub paths: Vec<PathReport>,
    /// Strong homotopic-like check of the smoothed set, per unordered pair.
    pub homotopy: Vec<PairReport>,
    pub strong_homotopic_like: bool,
    /// Every smoothed path is collision-free.
    pub feasible: bool,
    pub timings: Timings,
}

fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// The pivot path with its ends made exactly s_0,p and s_d,p.
fn fit_ends(path: &Path, s0p: Point, sdp: Point) -> Result<Path, TransferError> {
    let mut pts = path.points().to_vec();
    for (which, target) in [("start", s0p), ("end", sdp)] {
        let idx = if which == "start" { 0 } else { pts.len() - 1 };
        let gap = pts[idx].dist(target);
        if gap > PIVOT_ENDPOINT_TOLERANCE_PX || !gap.is_finite() {
            return Err(TransferError::PivotPathEndpoint {
                which,
                gap,
                tolerance: PIVOT_ENDPOINT_TOLERANCE_PX,
            });
        }
        if gap <= dom_proto::path::JOIN_TOLERANCE_PX {
            pts[idx] = target;
        } else if which == "start" {
            pts.insert(0, target);
        } else {
            pts.push(target);
        }
    }
    Ok(Path::new(pts)?)
}

fn validate(input: &TransferInput) -> Result<(usize, Path, Option<Path>), TransferError> {
    let k = input.ids.len();
    if k == 0 {
        return Err(TransferError::NoFeedbackPoints);
    }
    if input.s0.len() != k || input.sd.len() != k {
        return Err(TransferError::LengthMismatch {
            ids: k,
            s0: input.s0.len(),
            sd: input.sd.len(),
        });
    }
    let mut seen = BTreeSet::new();
    for (i, id) in input.ids.iter().enumerate() {
        if !seen.insert(id.as_str()) {
            return Err(TransferError::DuplicateId(id.clone()));
        }
        if !input.s0[i].is_finite() || !input.sd[i].is_finite() {
            return Err(TransferError::NotFinite { id: id.clone() });
        }
    }
    let p = input
        .ids
        .iter()
        .position(|i| *i == input.pivot)
        .ok_or_else(|| TransferError::UnknownPivot(input.pivot.clone()))?;
    let c = input.params.reposition_clearance();
    if !(c >= 0.0 && c.is_finite()) {
        return Err(TransferError::InvalidParam {
            name: "reposition_clearance_px",
            value: c,
            expected: "a finite number of px ≥ 0",
        });
    }
    let d = input.params.densify_px;
    if !(d > 0.0 && d.is_finite()) {
        return Err(TransferError::InvalidParam {
            name: "densify_px",
            value: d,
            expected: "a positive finite number of px",
        });
    }
    let nobs = input.scene.obstacles().len();
    for (pi, pass) in input.passages.iter().enumerate() {
        for o in [pass.a_index, pass.b_index] {
            if o >= nobs {
                return Err(TransferError::BadObstacleIndex {
                    passage: pi,
                    obstacle: o,
                    count: nobs,
                });
            }
        }
    }
    for (ci, cr) in input.crossings.iter().enumerate() {
        if cr.passage >= input.passages.len() {
            return Err(TransferError::BadPassageIndex {
                crossing: ci,
                passage: cr.passage,
                count: input.passages.len(),
            });
        }
        if !(0.0..=1.0).contains(&cr.tau) {
            return Err(TransferError::BadCrossingTau {
                crossing: ci,
                tau: cr.tau,
            });
        }
    }
    let (s0p, sdp) = (input.s0[p], input.sd[p]);
    let pivot_path = fit_ends(&input.pivot_path, s0p, sdp)?;
    let dp_path = input
        .pivot_path_delta_p
        .as_ref()
        .map(|q| fit_ends(q, s0p, sdp))
        .transpose()?;
    Ok((p, pivot_path, dp_path))
}

/// The result of the general procedure before smoothing.
struct General {
    pivot_star: Path,
    paths: Vec<Path>,
    adjustments: Vec<PassageAdjustment>,
    compression: Vec<PassageCompression>,
    exit_runs: Vec<ExitRunReport>,
    crossing_use: CrossingUse,
    resolve: Vec<ResolveReport>,
    resolve_ms: f64,
}

fn run_general(
    input: &TransferInput,
    pivot: usize,
    pivot_path: &Path,
    use_: CrossingUse,
) -> Result<General, TransferError> {
    let scene = &input.scene;
    let clearance = input.params.reposition_clearance();
    let s0p = input.s0[pivot];
    let offsets: Vec<Point> = input.s0.iter().map(|&p| p - s0p).collect();
    let mut crossings = input.crossings.clone();
    crossings.sort_by(|a, b| a.tau.total_cmp(&b.tau));
    let rep = general::reposition_pivot(
        &input.passages,
        &crossings,
        pivot_path,
        &offsets,
        clearance,
        use_,
    )?;
    let t_res = Instant::now();
    let mut resolve = vec![ResolveReport::default(); input.ids.len()];
    let mut pivot_star = rep.path.clone();
    if !path_is_free(scene, &pivot_star) {
        pivot_star = resolve::push_out(
            scene,
            &pivot_star,
            pivot_path,
            clearance,
            &mut resolve[pivot],
        )?;
    }
    resolve[pivot].free = path_is_free(scene, &pivot_star);
    let mut resolve_ms = ms_since(t_res);
    let (star, exit_runs) = hold_spans(input, &rep.adjustments, &mut pivot_star, clearance);
    let (mut paths, compression) = general::deformable_transfer(
        scene,
        &input.passages,
        &star,
        &pivot_star,
        general::Feedback {
            s0: &input.s0,
            sd: &input.sd,
            pivot,
        },
        clearance,
        use_,
    )?;
    let t_res = Instant::now();
    let passage_obstacles: BTreeSet<usize> = crossings
        .iter()
        .filter_map(|c| input.passages.get(c.passage))
        .flat_map(|p| [p.a_index, p.b_index])
        .collect();
    for (i, path) in paths.iter_mut().enumerate() {
        if i == pivot {
            continue;
        }
        let bad = colliding_segments(scene, path);
        if bad.is_empty() {
            resolve[i].free = true;
            continue;
        }
        // §VI-E: obstacles that are not part of a crossed passage are gone round
        let mut lone: BTreeSet<usize> = BTreeSet::new();
        for &b in &bad {
            let seg = path.segments().nth(b);
            for (oi, o) in scene.obstacles().iter().enumerate() {
                if scene.is_wall(oi) || passage_obstacles.contains(&oi) {
                    continue;
                }
                if seg.is_some_and(|s| o.polygon.intersects_segment(&s)) {
                    lone.insert(oi);
                }
            }
        }
        for oi in lone {
            if let Some(d) = resolve::detour_around(scene, path, &pivot_star, oi, clearance) {
                *path = d;
                resolve[i].detours.push(scene.obstacles()[oi].name.clone());
            }
        }
        *path = resolve::push_out(scene, path, &pivot_star, clearance, &mut resolve[i])?;
    }
    resolve_ms += ms_since(t_res);
    Ok(General {
        pivot_star,
        paths,
        adjustments: rep.adjustments,
        compression,
        exit_runs,
        crossing_use: use_,
        resolve,
        resolve_ms,
    })
}

/// The general procedure's set: exact crossings first; if that leaves a path collision
/// resolution cannot free, the tangent-line rule, and whichever frees every path is kept
/// (exact on a tie). With [`Departure::ExactCrossings`] off, the tangent-line rule only (the
/// paper's).
fn general_set(
    input: &TransferInput,
    pivot: usize,
    pivot_path: &Path,
) -> Result<General, TransferError> {
    if !input.params.on(Departure::ExactCrossings) {
        return run_general(input, pivot, pivot_path, CrossingUse::Linearised);
    }
    let exact = run_general(input, pivot, pivot_path, CrossingUse::Exact)?;
    if exact.resolve.iter().all(|r| r.free) {
        return Ok(exact);
    }
    let lin = run_general(input, pivot, pivot_path, CrossingUse::Linearised)?;
    Ok(if lin.resolve.iter().all(|r| r.free) {
        lin
    } else {
        exact
    })
}

/// The crossings of σ_p* for deformable transfer, each with the τ-interval its compression is
/// held over: from the crossing to the passage's exit ([`exit::passage_span`]) and, after a passage narrower than
/// the chord (eq. 20's centred case) when `passage_exit_run_px` > 0, an exit run inserted into
/// σ_p* from the crossing on ([`exit::exit_run`]; it starts at the crossing, where eq. 20 put
/// the pivot δ̲ from both obstacles, not at the span's end, where σ_p* may already have
/// turned towards an exit corner). A crossing the inserted run cuts out of σ_p* is dropped.
fn hold_spans(
    input: &TransferInput,
    adjustments: &[PassageAdjustment],
    pivot_star: &mut Path,
    clearance: f64,
) -> (Vec<general::StarCrossing>, Vec<ExitRunReport>) {
    let run_px = input.params.exit_run();
    // the runs inserted so far, to map later crossings' τ through: (path before, path after)
    let mut maps: Vec<(Path, Path, exit::ExitRun)> = Vec::new();
    let mut star: Vec<general::StarCrossing> = Vec::with_capacity(adjustments.len());
    let mut reports = Vec::new();
    for a in adjustments {
        let Some(passage) = input.passages.get(a.passage) else {
            continue;
        };
        let tau = maps.iter().try_fold(a.tau_star, |t, (old, new, run)| {
            exit::map_through_run(old, new, run, t)
        });
        let Some(tau) = tau else {
            continue;
        };
        let (_, hi) = exit::passage_span(&input.scene, passage, pivot_star, tau);
        // held from the crossing on, not from the passage's entry face: holding it from the
        // entry compressed feedback points that trail their grasps (squeeze-sheet's tail)
        // before the grasps were in the gap, and squeeze-sheet went from 3 of 3 seeds to 1
        let mut hold = (tau, hi);
        let mut tau = tau;
        if a.action == RepositionAction::Centered {
            if let Some((new, run)) =
                exit::exit_run(&input.scene, pivot_star, passage, tau, run_px, clearance)
            {
                let old = std::mem::replace(pivot_star, new);
                let remap = |t: f64| exit::map_through_run(&old, pivot_star, &run, t).unwrap_or(t);
                for s in &mut star {
                    s.tau = remap(s.tau);
                    s.hold = (remap(s.hold.0), remap(s.hold.1));
                }
                tau = remap(tau);
                hold = (remap(tau), run.tau_end);
                reports.push(ExitRunReport {
                    crossing: a.crossing,
                    length_px: run.length_px,
                });
                maps.push((old, pivot_star.clone(), run));
            }
        }
        if !input.params.on(Departure::HeldCompression) {
            hold = (tau, tau);
        }
        star.push(general::StarCrossing {
            crossing: a.crossing,
            passage: a.passage,
            tau,
            hold,
        });
    }
    (star, reports)
}

/// An exit run inserted after a narrow passage ([`exit::exit_run`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExitRunReport {
    /// Index of the crossing in the input crossing list.
    pub crossing: usize,
    /// Length of the straight run, px.
    pub length_px: f64,
}

/// Generates the path set Σ_S (§IV): forward transfer (Algorithm 3) when the transfer
/// assumptions hold and it gives a collision-free set, otherwise repositioning and deformable
/// transfer (Algorithm 4) followed by collision resolution; then B-spline smoothing and
/// densification, and the strong homotopic-like check of the smoothed set.
///
/// Fails only on bad input: no or mismatched feedback points, a duplicate id, an unknown
/// pivot, non-finite positions, a pivot path that does not start/end within
/// [`PIVOT_ENDPOINT_TOLERANCE_PX`] of the pivot, crossings or passages with out-of-range
/// indices, or invalid parameters. A set that could not be made collision-free is returned
/// with `feasible = false`.
pub fn generate_path_set(input: &TransferInput) -> Result<TransferOutput, TransferError> {
    let t0 = Instant::now();
    let (pivot, pivot_path, dp_path) = validate(input)?;
    let scene = &input.scene;
    let assumptions = check_assumptions(
        scene,
        &input.ids,
        &input.s0,
        &input.sd,
        pivot,
        dp_path.as_ref(),
        0.0,
    );
    let direct = forward::forward_transfer(&pivot_path, &input.s0, &input.sd, pivot)?;
    let direct_free: Vec<bool> = direct.iter().map(|p| path_is_free(scene, p)).collect();
    let mut fallback_reason = None;
    let mut forward_result: Option<(Path, Vec<Path>)> = None;
    let try_forward = match input.method {
        MethodChoice::Auto => assumptions.holds,
        MethodChoice::Forward => true,
        MethodChoice::General => false,
    };
    if try_forward {
        let base = dp_path.clone().unwrap_or_else(|| pivot_path.clone());
        let fwd = forward::forward_transfer(&base, &input.s0, &input.sd, pivot)?;
        let bad: Vec<&str> = fwd
            .iter()
            .zip(&input.ids)
            .filter(|(p, _)| !path_is_free(scene, p))
            .map(|(_, id)| id.as_str())
            .collect();
        if bad.is_empty() || input.method == MethodChoice::Forward {
            forward_result = Some((base, fwd));
        } else {
            fallback_reason = Some(format!(
                "the transfer assumptions hold but the forward-transferred paths of {} collide",
                bad.join(", ")
            ));
        }
    }
    let k = input.ids.len();
    let (method, g) = match forward_result {
        Some((base, fwd)) => (
            Method::Forward,
            General {
                pivot_star: base,
                paths: fwd,
                adjustments: Vec::new(),
                compression: Vec::new(),
                exit_runs: Vec::new(),
                crossing_use: CrossingUse::Exact,
                resolve: vec![ResolveReport::default(); k],
                resolve_ms: 0.0,
            },
        ),
        None => (Method::General, general_set(input, pivot, &pivot_path)?),
    };
    let General {
        pivot_star,
        paths: raw,
        adjustments,
        compression,
        exit_runs,
        crossing_use,
        resolve,
        resolve_ms,
    } = g;
    let transfer_ms = ms_since(t0) - resolve_ms;
    let t_s = Instant::now();
    let mut smoothed = Vec::with_capacity(k);
    let mut smoothed_flags = Vec::with_capacity(k);
    for p in &raw {
        let (s, ok) = smooth::smooth_for_tracking(scene, p, input.params.densify_px)?;
        smoothed.push(s);
        smoothed_flags.push(ok);
    }
    let smooth_ms = ms_since(t_s);
    let t_h = Instant::now();
    let (homotopy, strong) = homotopy::check_set(scene, &input.ids, &smoothed);
    let homotopy_ms = ms_since(t_h);
    let feasible_each: Vec<bool> = smoothed.iter().map(|p| path_is_free(scene, p)).collect();
    let paths = (0..k)
        .map(|i| PathReport {
            id: input.ids[i].clone(),
            direct_collides: !direct_free[i],
            compressed_at: compression
                .iter()
                .filter(|c| c.applied)
                .map(|c| c.crossing)
                .filter(|_| i != pivot)
                .collect(),
            resolve: resolve[i].clone(),
            smoothed: smoothed_flags[i],
            feasible: feasible_each[i],
        })
        .collect();
    let to_set = |v: &[Path]| PathSet {
        pivot: input.pivot.clone(),
        paths: input
            .ids
            .iter()
            .zip(v)
            .map(|(id, p)| PointPath {
                point: id.clone(),
                path: p.clone(),
            })
            .collect(),
    };
    Ok(TransferOutput {
        method,
        fallback_reason,
        delta_p: assumptions.delta_p,
        direct_transfer_colliding: input
            .ids
            .iter()
            .zip(&direct_free)
            .filter(|(_, &f)| !f)
            .map(|(id, _)| id.clone())
            .collect(),
        assumptions,
        pivot_path_repositioned: pivot_star,
        repositioning: adjustments,
        compression,
        exit_runs,
        crossing_use,
        raw: to_set(&raw),
        smoothed: to_set(&smoothed),
        paths,
        homotopy,
        strong_homotopic_like: strong,
        feasible: feasible_each.iter().all(|&f| f),
        timings: Timings {
            transfer_ms,
            resolve_ms,
            smooth_ms,
            homotopy_ms,
            total_ms: ms_since(t0),
        },
    })
}
