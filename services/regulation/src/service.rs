//! The regulation service: the task lifecycle over Zenoh.
//!
//! In: `perception/state`, `actuation/status`, the arms' states, and the control queryable
//! (`regulation/rpc/control`: pause, resume, stop, replan, status). Out: `regulation/command`
//! (image-space velocities), `regulation/status` at control rate and `regulation/plan` (the
//! [`TaskPlan`] being tracked, on every change).
//!
//! Planning (after the exploratory motions, and on `replan`) asks the planning services in
//! turn — target (Algorithm 5), the planner twice (in the δ_p-interior for transfer
//! assumption 1, then passage-aware in the small δ-interior), then transfer (§IV) — starting
//! from the current feedback vector S. While it plans, regulation answers nothing: in
//! lockstep the plant waits (so runs stay deterministic), in realtime actuation's watchdog
//! holds the arms.
//!
//! An arm fault or e-stop reported by actuation pauses the task. It resumes by itself once
//! every arm is operational again after a *fault*; after an *e-stop* it waits for an explicit
//! `resume` request (nothing moves until released and resumed).

use crate::{Event, Regulator, RegulatorConfig};
use dom_proto::keys::{Keys, Service};
use dom_proto::msg::{
    ActuationReport, ArmEePath, ArmState, CarriedPoints, ControlAction, ControlReply,
    ControlRequest, EePathPlan, NamedPoint, PathSetRequest, PerceptionState, PivotPlanReply,
    PivotPlanRequest, PlanMethod, RegulationStatus, RpcFailureKind, SceneSpec, TargetReply,
    TargetRequest, TaskPlan, VelocityCommand,
};
use dom_proto::scenario::derive::{
    assumption_clearance_px, carried_grasps, carry_ladder, clearance_fallbacks,
    derive_planner_params, task_insertion, Insertion, TaskGeometry,
};
use dom_proto::scenario::{
    ClockKind, ControllerKind, CostKind, Departure, BARE_PIVOT_CLEARANCE_PX,
};
use dom_proto::{Point, Scenario};
use dom_runtime::typed::{query, queryable, request_of, respond};
use dom_runtime::{Node, Qos, QueryError, ServeError, Shutdown};
use std::time::Duration;

/// How long regulation waits for each planning service, s. Planning is bounded by the
/// planner's own time budget (`planner.time_budget_ms`); this only catches a missing service.
pub const PLANNING_QUERY_TIMEOUT_S: f64 = 30.0;

/// Regulation declares success when its *perceived* errors are within this fraction of the
/// scenario's tolerances, so that the true errors (which the report measures) are inside
/// them despite camera noise and tracking lag.
pub const SUCCESS_MARGIN: f64 = 0.8;

/// The pivot planner's wall-clock budget in lockstep runs, ms. A lockstep run must be the
/// same for a seed on any machine and under any load, and a wall-clock budget that ends a
/// plan early on a busy machine breaks that; so in lockstep only `planner.iterations` ends
/// a plan (this budget is a backstop far above any plan's time, still a finite number for
/// the wire's JSON).
pub const LOCKSTEP_PLAN_BUDGET_MS: f64 = 1e9;

/// Options of one regulation service.
#[derive(Clone, Debug)]
pub struct RegulationOptions {
    /// Overrides `control.controller` of the scenario when set.
    pub controller: Option<ControllerKind>,
    pub clock: ClockKind,
}

/// Why planning did not give a plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanningError {
    #[error("{stage}: {source}")]
    Query {
        stage: &'static str,
        #[source]
        source: QueryError,
    },
    #[error("the scenario has no object and task")]
    NoTask,
    #[error("the path set is not feasible (method {method})")]
    Infeasible { method: PlanMethod },
    #[error("no pivot path was planned")]
    NoPlan,
    #[error("no pivot path from the object to its target, even in the {clearance_px} px-interior of the free space")]
    NoPivotPath { clearance_px: f64 },
}

/// Pivot plans tried per planning request, each with its own planner seed (see
/// [`plan_task`]).
pub const PLAN_ATTEMPTS: u64 = 4;

/// Plans a task from the current feedback vector through the planning services.
///
/// RRT* is randomised and the transferred set of one pivot path can fail the checks of
/// §IV (infeasible, or not strong homotopic-like, eq. 15: some point's path folds back on
/// itself round an obstacle). Tracking such a set leads the object into obstacles, so up
/// to [`PLAN_ATTEMPTS`] pivot plans are tried, the k-th with planner seed `seed + k`; the
/// first set that is feasible and strong homotopic-like is taken, else the first feasible
/// one, else [`PlanningError::Infeasible`]. Deterministic for a scenario seed.
///
/// The pivot path carries the end-effectors (`now.ee`, dom-planner's `carry`) where a
/// carried path exists, and leaves them out otherwise.
pub async fn plan_task(
    session: &zenoh::Session,
    keys: &Keys,
    scenario: &Scenario,
    now: &Current,
    stamp_ns: u64,
) -> Result<TaskPlan, PlanningError> {
    let mut fallback: Option<TaskPlan> = None;
    let mut last_err = None;
    for k in 0..PLAN_ATTEMPTS {
        let mut attempt = scenario.clone();
        attempt.planner.seed = scenario.planner.seed.wrapping_add(k);
        match plan_once(session, keys, &attempt, now, stamp_ns).await {
            Ok(plan) if plan.strong_homotopic_like => return Ok(plan),
            Ok(plan) => {
                tracing::info!(
                    attempt = k,
                    "path set not strong homotopic-like; replanning"
                );
                fallback.get_or_insert(plan);
            }
            Err(e @ PlanningError::Infeasible { .. }) => {
                tracing::info!(attempt = k, error = %e, "replanning");
                last_err = Some(e);
            }
            Err(e) => return Err(e),
        }
    }
    match (fallback, last_err) {
        (Some(plan), _) => Ok(plan),
        (None, Some(e)) => Err(e),
        (None, None) => Err(PlanningError::NoPlan),
    }
}

async fn plan_once(
    session: &zenoh::Session,
    keys: &Keys,
    scenario: &Scenario,
    now: &Current,
    stamp_ns: u64,
) -> Result<TaskPlan, PlanningError> {
    let s0 = now.s.clone();
    let (object, task) = scenario.closed_loop().map_err(|_| PlanningError::NoTask)?;
    let t = Duration::from_secs_f64(PLANNING_QUERY_TIMEOUT_S);
    let scene = SceneSpec::of(scenario);
    let q = |stage: &'static str| move |source| PlanningError::Query { stage, source };
    let target = query::<TargetRequest, TargetReply>(
        session,
        &keys.target_rpc(),
        stamp_ns,
        &TargetRequest {
            scene: scene.clone(),
            s0: s0.clone(),
            task: task.clone(),
            constraints: scenario.constraints.clone(),
        },
        t,
    )
    .await
    .map_err(q("target"))?
    .body;
    let sd: Vec<NamedPoint> = s0
        .iter()
        .map(|p| {
            target
                .s_d
                .iter()
                .find(|d| d.id == p.id)
                .cloned()
                .unwrap_or_else(|| p.clone())
        })
        .collect();
    let find = |v: &[NamedPoint]| v.iter().find(|p| p.id == target.pivot).map(|p| p.at);
    let (Some(s0p), Some(sdp)) = (find(&s0), find(&sd)) else {
        return Err(PlanningError::Query {
            stage: "target",
            source: QueryError::Remote {
                key: keys.target_rpc(),
                kind: RpcFailureKind::BadReply,
                message: format!("pivot {} is not a feedback point", target.pivot),
            },
        });
    };
    let pts = |v: &[NamedPoint]| v.iter().map(|p| p.at).collect::<Vec<_>>();
    let delta_p = dom_proto::pathset::delta_p(&pts(&s0), s0p, &pts(&sd), sdp);
    let at = object
        .feedback_point(&target.pivot)
        .map(|f| f.at)
        .unwrap_or_default();
    let scene_geom = scenario.scene();
    let geometry = TaskGeometry {
        scene: &scene_geom,
        object,
        constraints: &scenario.constraints,
        pivot_rest: at,
        start: s0p,
        goal: sdp,
    };
    let params = derive_planner_params(&scenario.planner, &geometry);
    let approach = match task_insertion(scenario, &geometry, &now.ee) {
        Insertion::Along(a) => Some(a),
        Insertion::Free | Insertion::Blocked { .. } | Insertion::NoRoom { .. } => None,
    };
    let carried = carried_grasps(
        s0p,
        &now.ee,
        &params,
        &scenario.constraints,
        &scenario.control,
    );
    let plan_req =
        |cost: CostKind, clearance_px: f64, carried: Option<CarriedPoints>| PivotPlanRequest {
            scene: scene.clone(),
            start: s0p,
            goal: sdp,
            params: params.clone(),
            cost,
            clearance_px,
            carried,
            approach,
        };
    let clearance = params.clearance_px.unwrap_or(BARE_PIVOT_CLEARANCE_PX);
    let mut pivot = None;
    // carried first, then the pivot alone (a sheet squeezed through a gap brings its grasps
    // together, which no rigid offset describes)
    'carry: for carry in carry_ladder(carried) {
        for delta in clearance_fallbacks(clearance) {
            let reply = query::<PivotPlanRequest, PivotPlanReply>(
                session,
                &keys.planner_rpc(),
                stamp_ns,
                &plan_req(params.cost, delta, carry.clone()),
                t,
            )
            .await;
            match reply {
                Ok(r) => {
                    pivot = Some((r.body, carry, delta));
                    break 'carry;
                }
                // no path in this δ-interior: a compressible object may still be squeezed
                // through with a smaller δ
                Err(QueryError::Remote {
                    kind: RpcFailureKind::NoPath,
                    ..
                }) => {
                    tracing::info!(
                        delta,
                        carried = carry.is_some(),
                        "no pivot path; trying a smaller δ"
                    );
                }
                Err(e) => return Err(q("planner")(e)),
            }
        }
    }
    let Some((pivot, carry, delta)) = pivot else {
        return Err(PlanningError::NoPivotPath {
            clearance_px: BARE_PIVOT_CLEARANCE_PX.min(clearance),
        });
    };
    // transfer assumption 1: a pivot path in the δ_p-interior, carrying what the pivot path
    // carries (the forward transfer follows it), and keeping the pivot's own δ
    // (`assumption_clearance_px`); "no path" is an answer
    let delta_plan = query::<PivotPlanRequest, PivotPlanReply>(
        session,
        &keys.planner_rpc(),
        stamp_ns,
        &plan_req(
            CostKind::Clearance,
            assumption_clearance_px(&params, delta_p, delta),
            carry,
        ),
        t,
    )
    .await
    .ok()
    .map(|r| r.body.path);
    let plan = query::<PathSetRequest, TaskPlan>(
        session,
        &keys.transfer_rpc(),
        stamp_ns,
        &PathSetRequest {
            scene,
            passages: pivot.passages,
            s0,
            sd,
            pivot: target.pivot.clone(),
            pivot_path: pivot.path,
            crossings: pivot.crossings,
            pivot_path_delta_p: delta_plan,
            params,
        },
        t,
    )
    .await
    .map_err(q("transfer"))?
    .body;
    if !plan.feasible {
        return Err(PlanningError::Infeasible {
            method: plan.method,
        });
    }
    Ok(plan)
}

/// Where the object and the arms are when a plan is asked for.
#[derive(Clone, Debug, Default)]
pub struct Current {
    /// The feedback points, image px.
    pub s: Vec<NamedPoint>,
    /// The grasping end-effectors, in arm order, image px.
    pub ee: Vec<Point>,
}

/// The feedback points and the grasping arms' end-effectors of `state`.
fn current(scenario: &Scenario, state: &PerceptionState) -> Current {
    let arms = scenario
        .object
        .as_ref()
        .map(|o| o.arms())
        .unwrap_or_default();
    Current {
        s: state
            .points
            .iter()
            .map(|p| NamedPoint {
                id: p.id.clone(),
                at: p.at,
            })
            .collect(),
        ee: arms
            .iter()
            .filter_map(|a| state.ee.iter().find(|e| e.arm == *a).map(|e| e.at))
            .collect(),
    }
}

/// The regulator configuration of a scenario.
pub fn regulator_config(
    s: &Scenario,
    controller: Option<ControllerKind>,
) -> Result<RegulatorConfig, ServeError> {
    let (object, task) = s
        .closed_loop()
        .map_err(|e| ServeError::setup(Service::Regulation, e))?;
    let mut control = s.control.clone();
    if let Some(c) = controller {
        control.controller = c;
    }
    let margin = if control.on(Departure::SuccessMargin) {
        SUCCESS_MARGIN
    } else {
        1.0
    };
    let prior = control.on(Departure::RigidCarryPrior);
    Ok(RegulatorConfig {
        control,
        constraints: s.constraints.clone(),
        run: dom_proto::scenario::RunParams {
            tolerance_px: s.run.tolerance_px * margin,
            tolerance_deg: s.run.tolerance_deg * margin,
            ..s.run.clone()
        },
        arms: object.arms(),
        scene: s.scene(),
        ids: object.feedback.iter().map(|f| f.id.clone()).collect(),
        features: task.features.clone(),
        jd_prior: jd_prior(object).filter(|_| prior),
        grasp_rest_px: grasp_rest_px(object),
    })
}

/// The rest distance between the left and the right arm's grasps (the closest pair), px;
/// `None` unless two arms grasp.
fn grasp_rest_px(object: &dom_proto::scenario::ObjectSpec) -> Option<f64> {
    let arms = object.arms();
    let [a, b] = arms.as_slice() else {
        return None;
    };
    let of = |arm| object.grasps.iter().filter(move |g| g.arm == arm);
    of(*a)
        .flat_map(|ga| of(*b).map(move |gb| ga.at.dist(gb.at)))
        .reduce(f64::min)
}

/// The rigid-carry prior of J_d from the object's rest geometry: the rest distance of every
/// feedback point to each arm's nearest grasp.
fn jd_prior(object: &dom_proto::scenario::ObjectSpec) -> Option<nalgebra::DMatrix<f64>> {
    let arms = object.arms();
    let d: Vec<Vec<f64>> = object
        .feedback
        .iter()
        .map(|f| {
            arms.iter()
                .map(|&a| {
                    object
                        .grasps
                        .iter()
                        .filter(|g| g.arm == a)
                        .map(|g| g.at.dist(f.at))
                        .fold(f64::INFINITY, f64::min)
                })
                .collect()
        })
        .collect();
    crate::jacobian::rigid_carry_prior(&d)
}

/// Serves until `shutdown` fires (the task ending does not stop the service: it keeps
/// answering with holds and status until told to stop).
pub async fn serve(
    node: &Node,
    scenario: &Scenario,
    opts: RegulationOptions,
    shutdown: Shutdown,
) -> Result<(), ServeError> {
    let mut lockstep_scenario;
    let scenario = if opts.clock == ClockKind::Lockstep {
        lockstep_scenario = scenario.clone();
        lockstep_scenario.planner.time_budget_ms = LOCKSTEP_PLAN_BUDGET_MS;
        &lockstep_scenario
    } else {
        scenario
    };
    let cfg = regulator_config(scenario, opts.controller)?;
    let mut reg = Regulator::new(cfg).map_err(|e| ServeError::setup(Service::Regulation, e))?;
    let keys = node.keys().clone();
    let mut states = node
        .subscriber::<PerceptionState>(keys.perception_state())
        .await?;
    let mut act = node
        .subscriber::<ActuationReport>(keys.actuation_status())
        .await?;
    let mut arms = node.subscriber::<ArmState>(keys.arm_state_all()).await?;
    let control = queryable(node.session(), keys.regulation_rpc()).await?;
    let cmd_out = node
        .publisher::<VelocityCommand>(keys.velocity_command(), Qos::Command)
        .await?;
    let status_out = node
        .publisher::<RegulationStatus>(keys.regulation_status(), Qos::Command)
        .await?;
    let plan_out = node
        .publisher::<TaskPlan>(keys.regulation_plan(), Qos::Command)
        .await?;
    let ee_out = node
        .publisher::<EePathPlan>(keys.regulation_ee_path(), Qos::Command)
        .await?;
    node.announce().await?;

    let mut fault_pause = false;
    let mut estop_seen = false;
    let mut replan = false;
    loop {
        // biased: faults, e-stops and requests are handled before the next state.
        tokio::select! {
            biased;
            _ = shutdown.wait() => return Ok(()),
            r = act.recv() => {
                let Some(r) = r else { return Ok(()) };
                let pause = r.msg.body.pause_requested;
                if pause && !fault_pause {
                    fault_pause = true;
                    reg.pause("an arm is faulted or in e-stop");
                } else if !pause && fault_pause {
                    fault_pause = false;
                    if !estop_seen {
                        reg.resume();
                    }
                }
            }
            r = arms.recv() => {
                let Some(r) = r else { return Ok(()) };
                if r.msg.body.estop {
                    estop_seen = true;
                }
            }
            q = control.recv_async() => {
                let Ok(query) = q else { return Ok(()) };
                let result = request_of::<ControlRequest>(&query, node.stats()).map(|req| {
                    match req.body.action {
                        ControlAction::Pause => reg.pause("requested"),
                        ControlAction::Resume => {
                            estop_seen = false;
                            if !fault_pause {
                                reg.resume();
                            }
                        }
                        ControlAction::Stop => reg.stop(),
                        ControlAction::Replan => replan = true,
                        ControlAction::Status => {}
                    }
                    ControlReply { status: reg.status().clone() }
                });
                if let Err(e) = respond(&query, 0, result).await {
                    tracing::warn!(error = %e, "control reply not sent");
                }
            }
            r = states.recv() => {
                let Some(mut r) = r else { return Ok(()) };
                if opts.clock == ClockKind::Realtime {
                    // act on the newest state; older queued ones are stale by now
                    if let Some(newer) = states.latest() {
                        r = newer;
                    }
                }
                let state = r.msg.body;
                let stamp = state.frame_stamp_ns;
                // a failed replan is said in the status of the step that follows it
                let mut replan_note = None;
                if replan && !reg.phase().is_final() {
                    replan = false;
                    match plan_task(node.session(), &keys, scenario, &current(scenario, &state), stamp).await {
                        Ok(plan) => {
                            plan_out.put(stamp, &plan).await?;
                            if let Err(e) = reg.set_plan(plan) {
                                reg.fail(&format!("the replanned path set was refused: {e}"));
                            }
                        }
                        Err(e) => {
                            tracing::warn!(error = %e, "replanning failed; tracking the old plan");
                            replan_note = Some(format!("replanning failed ({e}); tracking the old plan"));
                        }
                    }
                }
                let out = reg.step(stamp as f64 * 1e-9, &state);
                if let Some(e) = &out.error {
                    node.stats().reject(&r.key, "regulation");
                    tracing::warn!(key = %r.key, error = %e, "perception state refused");
                }
                let mut status = out.status.clone();
                if out.events.iter().any(|e| matches!(e, Event::PlanNeeded)) {
                    match plan_task(node.session(), &keys, scenario, &current(scenario, &state), stamp).await {
                        Ok(plan) => {
                            plan_out.put(stamp, &plan).await?;
                            if let Err(e) = reg.set_plan(plan) {
                                reg.fail(&format!("the path set was refused: {e}"));
                            }
                        }
                        Err(e) => reg.fail(&format!("planning failed: {e}")),
                    }
                    status = reg.status().clone();
                }
                if let Some(note) = replan_note {
                    status.message = note;
                }
                for e in &out.events {
                    tracing::info!(event = ?e, "regulation");
                }
                for plan in ee_path_messages(&out.events, reg.config(), state.frame, reg.stuck_events()) {
                    ee_out.put(stamp, &plan).await?;
                }
                let mut cmd = out.command;
                cmd.source_seq = state.frame;
                // the status first: the command lets the plant step, and whoever follows the
                // run must have this frame's status before the next frame exists
                status_out.put(stamp, &status).await?;
                cmd_out.put(stamp, &cmd).await?;
            }
        }
    }
}

/// The σ_EE messages of one step's events: an episode's paths when it is planned, and how it
/// ended when it ends (arms in the regulator's arm order, as the events list them).
fn ee_path_messages(
    events: &[Event],
    cfg: &RegulatorConfig,
    frame: u64,
    stuck_event: u32,
) -> Vec<EePathPlan> {
    let mut out = Vec::new();
    for e in events {
        match e {
            Event::EePathPlanned { paths } => out.push(EePathPlan {
                frame,
                stuck_event,
                paths: cfg
                    .arms
                    .iter()
                    .zip(paths)
                    .map(|(&arm, path)| ArmEePath {
                        arm,
                        path: path.clone(),
                    })
                    .collect(),
                ended: None,
            }),
            Event::EePathEnded { how } => out.push(EePathPlan {
                frame,
                stuck_event,
                paths: Vec::new(),
                ended: Some(*how),
            }),
            _ => {}
        }
    }
    out
}
