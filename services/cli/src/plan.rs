//! `dom plan`: target determination → pivot path → path set, with `plan.json` and `plan.svg`.
//!
//! The pipeline is [`plan_scenario`], a pure function of the scenario (the planning services
//! do the same three steps over Zenoh). For an object it runs:
//!
//! 1. Algorithm 5 / eq. (12): S_d and the pivot s_p from y_d (`dom-target`);
//! 2. the transfer-assumption pivot plan: RRT* in the δ_p-interior (eq. 16) with the clearance
//!    cost — when it finds a path, assumption 1 holds;
//! 3. the passage-aware pivot plan with the chosen cost in the small δ-interior, δ = k_δ·d(s_p, C)
//!    (Algorithm 1 line 1) unless `planner.clearance_px` fixes it;
//! 4. path-set generation (`dom-transfer`): forward transfer when the assumptions hold,
//!    otherwise repositioning and deformable transfer, then the strong homotopic-like check and
//!    B-spline smoothing.
//!
//! A bare pivot problem (top-level `start` and `goal`) runs step 3 only.

use anyhow::Context;
use clap::Args;
use dom_planner::{
    plan_pivot, plan_pivot_carrying, with_final_approach, CarriedPoints, PivotPlan, PlanError,
};
use dom_proto::scenario::derive::{
    assumption_clearance_px, carried_grasps, carry_ladder, clearance_fallbacks,
    derive_planner_params, task_insertion, Insertion, TaskGeometry,
};
use dom_proto::scenario::{CostKind, ObjectSpec, PlannerParams, Problem};
use dom_proto::svg::{Style, Svg};
use dom_proto::{Passage, PassageCrossing, Path, PathSet, Point, Scenario, Scene};
use dom_target::{determine_target, TargetParams, TargetResult};
use dom_transfer::{generate_path_set, MethodChoice, TransferInput, TransferOutput};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Pivot path cost: composite (eq. 10–11), length, or clearance (length in the δ-interior).
    #[arg(long)]
    pub cost: Option<CostKind>,
    /// Planner seed (overrides `planner.seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Directory for plan.json and plan.svg (default out/plan-<scenario name>, unless --json).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print plan.json to stdout and nothing else there.
    #[arg(long)]
    pub json: bool,
    /// End each pivot plan after this much wall-clock time too, ms. Without it only
    /// `planner.iterations` ends a plan ([`ITERATION_BOUNDED_BUDGET_MS`]), so a seed gives the
    /// same plan on any machine under any load; with it a loaded machine may plan less.
    #[arg(long, value_name = "MS")]
    pub time_budget_ms: Option<f64>,
}

/// The planner's wall-clock budget of `dom plan` without `--time-budget-ms`, ms: a backstop
/// far above any plan's time (the same as lockstep regulation's), so only
/// `planner.iterations` ends a plan and the plan is a function of the scenario and the seed.
pub const ITERATION_BOUNDED_BUDGET_MS: f64 = dom_regulation::service::LOCKSTEP_PLAN_BUDGET_MS;

/// `s` with its planner bounded by iterations only ([`ITERATION_BOUNDED_BUDGET_MS`]), as
/// `dom plan` plans it without `--time-budget-ms`.
pub fn iteration_bounded(mut s: Scenario) -> Scenario {
    s.planner.time_budget_ms = ITERATION_BOUNDED_BUDGET_MS;
    s
}

/// A named point of S₀ or S_d: the message type of the same name.
pub use dom_proto::msg::NamedPoint;

/// A valid passage as plan.json lists it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PassageDoc {
    pub obstacles: [String; 2],
    pub segment: [Point; 2],
    pub width: f64,
}

/// Wall-clock time of each stage, ms.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PlanTimings {
    pub target: f64,
    pub planner_delta_p: f64,
    pub planner: f64,
    pub transfer: f64,
    pub total: f64,
}

/// Everything `dom plan` writes to plan.json.
#[derive(Clone, Debug, Serialize)]
pub struct PlanDoc {
    pub scenario: String,
    pub cost: CostKind,
    pub seed: u64,
    /// Every path of the set (or the pivot path of a bare problem) is collision-free.
    pub feasible: bool,
    /// Definition 1 for the set (true for a bare pivot problem: a singleton set).
    pub strong_homotopic_like: bool,
    /// How the set was built; `pivot_only` for a bare pivot problem.
    pub method: dom_proto::msg::PlanMethod,
    pub pivot: Option<String>,
    /// σ_p as planned, from start to goal, px.
    pub pivot_path: Vec<Point>,
    /// σ_p* after repositioning (eq. 19–21); the planned path when not repositioned.
    pub pivot_path_repositioned: Vec<Point>,
    /// Every valid passage of the scene (walls included).
    pub passages: Vec<PassageDoc>,
    /// P_σp(1): the passages σ_p crosses, in order.
    pub pivot_passages: Vec<PassageCrossing>,
    /// The smoothed, densified path set handed to tracking.
    pub path_set: PathSet,
    pub s0: Vec<NamedPoint>,
    pub sd: Vec<NamedPoint>,
    /// δ of the pivot plan, px.
    pub clearance_px: f64,
    /// δ_p of eq. (16), px (objects only).
    pub delta_p: Option<f64>,
    pub pivot_length_px: f64,
    pub pivot_min_passage_px: Option<f64>,
    pub planner_iterations: usize,
    /// Details of target determination (objects only).
    pub target: Option<TargetResult>,
    /// Details of path-set generation (objects only).
    pub transfer: Option<TransferOutput>,
    pub timings_ms: PlanTimings,
}

/// Why a scenario could not be planned at all.
#[derive(Debug, thiserror::Error)]
pub enum PlanFailure {
    #[error(transparent)]
    Scenario(#[from] dom_proto::ScenarioError),
    #[error("target determination: {0}")]
    Target(#[from] dom_target::TargetError),
    #[error("pivot planning: {0}")]
    Planner(#[from] PlanError),
    #[error("path-set generation: {0}")]
    Transfer(#[from] dom_transfer::TransferError),
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn passage_docs(passages: &[Passage]) -> Vec<PassageDoc> {
    passages
        .iter()
        .map(|p| PassageDoc {
            obstacles: [p.a.clone(), p.b.clone()],
            segment: [p.segment.a, p.segment.b],
            width: p.width,
        })
        .collect()
}

/// Plans a scenario with `cost` (see the module docs for the steps).
pub fn plan_scenario(s: &Scenario, cost: CostKind) -> Result<PlanDoc, PlanFailure> {
    let t_all = Instant::now();
    let scene = s.scene();
    let params = &s.planner;
    match s.problem()? {
        Problem::Pivot { start, goal } => {
            let clearance = params.pivot_clearance(None);
            let t = Instant::now();
            let plan = plan_pivot(&scene, start, goal, params, cost, clearance)?;
            let planner_ms = ms(t);
            let pts = plan.path.points().to_vec();
            Ok(PlanDoc {
                scenario: s.name.clone(),
                cost,
                seed: params.seed,
                feasible: true,
                strong_homotopic_like: true,
                method: dom_proto::msg::PlanMethod::PivotOnly,
                pivot: None,
                pivot_path: pts.clone(),
                pivot_path_repositioned: pts,
                passages: passage_docs(&plan.passages),
                pivot_passages: plan.crossings.clone(),
                path_set: PathSet {
                    pivot: "pivot".into(),
                    paths: Vec::new(),
                },
                s0: vec![NamedPoint {
                    id: "start".into(),
                    at: start,
                }],
                sd: vec![NamedPoint {
                    id: "goal".into(),
                    at: goal,
                }],
                clearance_px: clearance,
                delta_p: None,
                pivot_length_px: plan.length,
                pivot_min_passage_px: plan.min_passage_width,
                planner_iterations: plan.iterations,
                target: None,
                transfer: None,
                timings_ms: PlanTimings {
                    planner: planner_ms,
                    total: ms(t_all),
                    ..PlanTimings::default()
                },
            })
        }
        Problem::Object { object, task } => plan_object(s, &scene, object, task, cost, t_all),
    }
}

fn plan_object(
    s: &Scenario,
    scene: &Scene,
    object: &ObjectSpec,
    task: &dom_proto::scenario::TaskSpec,
    cost: CostKind,
    t_all: Instant,
) -> Result<PlanDoc, PlanFailure> {
    let s0 = object.rest_feedback();
    let t = Instant::now();
    let target = determine_target(scene, &s0, task, &s.constraints, &TargetParams::default())?;
    let target_ms = ms(t);
    let ids: Vec<String> = s0.iter().map(|(id, _)| id.clone()).collect();
    let s0_pts: Vec<Point> = s0.iter().map(|(_, p)| *p).collect();
    let sd_pts: Vec<Point> = ids
        .iter()
        .map(|id| {
            target
                .s_d
                .iter()
                .find(|(i, _)| i == id)
                .map(|(_, p)| *p)
                .expect("determine_target returns every feedback point")
        })
        .collect();
    let pi = ids
        .iter()
        .position(|id| *id == target.pivot)
        .expect("the pivot is a feedback point");
    let (s0p, sdp) = (s0_pts[pi], sd_pts[pi]);

    let at = object
        .feedback_point(&target.pivot)
        .map(|f| f.at)
        .expect("the pivot is a declared feedback point");
    let geometry = TaskGeometry {
        scene,
        object,
        constraints: &s.constraints,
        pivot_rest: at,
        start: s0p,
        goal: sdp,
    };
    let params = &derive_planner_params(&s.planner, &geometry);

    // the passage-aware pivot plan in the δ-interior, with a smaller δ when none exists
    let t = Instant::now();
    let ee: Vec<Point> = object
        .grasps
        .iter()
        .map(|g| object.rest_to_image(g.at))
        .collect();
    let carried = carried_grasps(s0p, &ee, params, &s.constraints, &s.control);
    let approach = match task_insertion(s, &geometry, &ee) {
        Insertion::Along(a) => Some(a),
        Insertion::Free | Insertion::Blocked { .. } | Insertion::NoRoom { .. } => None,
    };
    let ends = Ends {
        start: s0p,
        goal: sdp,
        approach,
    };
    let (plan, clearance, carry) = plan_pivot_falling_back(scene, &ends, params, cost, carried)?;
    let planner_ms = ms(t);

    // transfer assumption 1: a pivot path in the δ_p-interior (eq. 16), carrying what the
    // pivot path carries (the forward transfer follows it)
    let delta_p = dom_transfer::delta_p(&s0_pts, s0p, &sd_pts, sdp);
    let t = Instant::now();
    let keep = assumption_clearance_px(params, delta_p, clearance);
    let delta_plan: Option<PivotPlan> = ends
        .plan(scene, params, CostKind::Clearance, keep, carry.as_ref())
        .ok();
    let planner_delta_p_ms = ms(t);

    let t = Instant::now();
    let out = generate_path_set(&TransferInput {
        scene: scene.clone(),
        passages: plan.passages.clone(),
        ids: ids.clone(),
        s0: s0_pts.clone(),
        sd: sd_pts.clone(),
        pivot: target.pivot.clone(),
        pivot_path: plan.path.clone(),
        crossings: plan.crossings.clone(),
        pivot_path_delta_p: delta_plan.map(|p| p.path),
        params: params.clone(),
        method: MethodChoice::Auto,
    })?;
    let transfer_ms = ms(t);
    let named = |pts: &[Point]| -> Vec<NamedPoint> {
        ids.iter()
            .zip(pts)
            .map(|(id, &at)| NamedPoint { id: id.clone(), at })
            .collect()
    };
    Ok(PlanDoc {
        scenario: s.name.clone(),
        cost,
        seed: params.seed,
        feasible: out.feasible,
        strong_homotopic_like: out.strong_homotopic_like,
        method: match out.method {
            dom_transfer::Method::Forward => dom_proto::msg::PlanMethod::Forward,
            dom_transfer::Method::General => dom_proto::msg::PlanMethod::General,
        },
        pivot: Some(target.pivot.clone()),
        pivot_path: plan.path.points().to_vec(),
        pivot_path_repositioned: out.pivot_path_repositioned.points().to_vec(),
        passages: passage_docs(&plan.passages),
        pivot_passages: plan.crossings.clone(),
        path_set: out.smoothed.clone(),
        s0: named(&s0_pts),
        sd: named(&sd_pts),
        clearance_px: clearance,
        delta_p: Some(delta_p),
        pivot_length_px: plan.length,
        pivot_min_passage_px: plan.min_passage_width,
        planner_iterations: plan.iterations,
        target: Some(target),
        transfer: Some(out),
        timings_ms: PlanTimings {
            target: target_ms,
            planner_delta_p: planner_delta_p_ms,
            planner: planner_ms,
            transfer: transfer_ms,
            total: ms(t_all),
        },
    })
}

/// Plans the pivot path in the δ-interior of `params` (derived), trying the smaller δ of
/// [`clearance_fallbacks`] while no path exists, carrying the end-effectors as
/// [`carry_ladder`] says (`carried`, see dom-planner's `carry`); returns the plan, the δ it
/// used and what it carried.
fn plan_pivot_falling_back(
    scene: &Scene,
    ends: &Ends,
    params: &PlannerParams,
    cost: CostKind,
    carried: Option<CarriedPoints>,
) -> Result<(PivotPlan, f64, Option<CarriedPoints>), PlanError> {
    let delta = params.pivot_clearance(None);
    let mut last = None;
    for carry in carry_ladder(carried) {
        for d in clearance_fallbacks(delta) {
            match ends.plan(scene, params, cost, d, carry.as_ref()) {
                Ok(p) => return Ok((p, d, carry)),
                Err(e @ (PlanError::NoPath { .. } | PlanError::ApproachBlocked { .. })) => {
                    last = Some(e)
                }
                Err(e @ PlanError::CarriedNotFree { .. }) => {
                    last = Some(e);
                    break;
                }
                Err(e) => return Err(e),
            }
        }
    }
    Err(last.expect("clearance_fallbacks is never empty"))
}

/// Where a pivot path starts and ends, and its last stretch (an offset from the goal, px;
/// dom-proto's `task_insertion`).
struct Ends {
    start: Point,
    goal: Point,
    approach: Option<Point>,
}

impl Ends {
    /// The pivot plan from start to goal, through `goal + approach` and straight on from
    /// there when there is an approach (dom-planner's `with_final_approach`).
    fn plan(
        &self,
        scene: &Scene,
        params: &PlannerParams,
        cost: CostKind,
        clearance: f64,
        carried: Option<&CarriedPoints>,
    ) -> Result<PivotPlan, PlanError> {
        let via = self.goal + self.approach.unwrap_or(Point::ZERO);
        let plan = plan_pivot_carrying(scene, self.start, via, params, cost, clearance, carried)?;
        match self.approach {
            Some(_) => with_final_approach(scene, plan, self.goal),
            None => Ok(plan),
        }
    }
}

/// Colours of the drawings (one palette for plan.svg and report.svg).
pub mod palette {
    pub const OBSTACLE: &str = "#8a8f98";
    pub const PASSAGE: &str = "#b0b4ba";
    pub const PIVOT_RAW: &str = "#2e9e44";
    pub const PIVOT: &str = "#1b7a30";
    pub const PATH: &str = "#2563eb";
    pub const START: &str = "#d97706";
    pub const TARGET: &str = "#dc2626";
    pub const OBJECT: &str = "#f2c94c";
    pub const TEXT: &str = "#222";
}

/// Draws the scene's obstacles with their names.
pub fn draw_obstacles(svg: &mut Svg, scene: &Scene) {
    for o in scene.user_obstacles() {
        svg.polygon(&o.polygon, &Style::fill(palette::OBSTACLE).alpha(0.85));
        let c = o.polygon.centroid();
        svg.text(c + Point::new(-6.0, 4.0), 11.0, "white", &o.name);
    }
}

/// plan.svg: obstacles, valid passages, pivot path raw and repositioned, path set, S₀ and S_d.
pub fn plan_svg(doc: &PlanDoc, s: &Scenario) -> String {
    let scene = s.scene();
    let mut svg = Svg::new(s.workspace.width, s.workspace.height);
    svg.rect(
        Point::ZERO,
        Point::new(s.workspace.width, s.workspace.height),
        &Style::stroke("#444", 2.0),
    );
    if let Some(obj) = &s.object {
        let [w, h] = obj.size;
        let corners = [
            Point::ZERO,
            Point::new(w, 0.0),
            Point::new(w, h),
            Point::new(0.0, h),
        ];
        let pts: Vec<Point> = corners.iter().map(|&c| obj.rest_to_image(c)).collect();
        svg.polygon_points(&pts, &Style::fill(palette::OBJECT).alpha(0.35));
    }
    draw_obstacles(&mut svg, &scene);
    for p in &doc.passages {
        svg.line(
            p.segment[0],
            p.segment[1],
            &Style::stroke(palette::PASSAGE, 1.0).dashed("3 3"),
        );
    }
    for c in &doc.pivot_passages {
        svg.circle(c.point, 3.0, &Style::stroke(palette::PIVOT, 1.5));
    }
    svg.polyline(
        &doc.pivot_path,
        &Style::stroke(palette::PIVOT_RAW, 2.0).dashed("7 5"),
    );
    if doc.pivot_path_repositioned != doc.pivot_path {
        svg.polyline(
            &doc.pivot_path_repositioned,
            &Style::stroke(palette::PIVOT, 2.5),
        );
    }
    for pp in &doc.path_set.paths {
        let w = if Some(&pp.point) == doc.pivot.as_ref() {
            2.5
        } else {
            1.8
        };
        svg.polyline(
            pp.path.points(),
            &Style::stroke(palette::PATH, w).alpha(0.9),
        );
    }
    for (p, d) in doc.s0.iter().zip(&doc.sd) {
        svg.circle(
            p.at,
            4.5,
            &Style::stroke(palette::START, 2.0).with_fill("white"),
        );
        svg.circle(d.at, 4.5, &Style::fill(palette::TARGET));
        svg.text(p.at + Point::new(6.0, -6.0), 11.0, palette::TEXT, &p.id);
        svg.text(d.at + Point::new(6.0, -6.0), 11.0, palette::TEXT, &d.id);
    }
    let summary = format!(
        "{} — cost {:?}, {} passages, pivot {:.0} px (narrowest {}), {}{}",
        doc.scenario,
        doc.cost,
        doc.passages.len(),
        doc.pivot_length_px,
        doc.pivot_min_passage_px
            .map_or("none".into(), |w| format!("{w:.0} px")),
        doc.method,
        if doc.feasible {
            ", feasible"
        } else {
            ", NOT feasible"
        }
    );
    svg.text(
        Point::new(8.0, s.workspace.height - 8.0),
        12.0,
        palette::TEXT,
        &summary,
    );
    svg.finish()
}

/// The `dom plan` command.
pub fn run(a: &PlanArgs) -> anyhow::Result<ExitCode> {
    let mut s = iteration_bounded(crate::load_scenario(&a.scenario)?);
    if let Some(seed) = a.seed {
        s.planner.seed = seed;
    }
    if let Some(ms) = a.time_budget_ms {
        if !(ms.is_finite() && ms > 0.0) {
            anyhow::bail!("--time-budget-ms: got {ms}, expected a positive number of ms");
        }
        s.planner.time_budget_ms = ms;
    }
    let cost = a.cost.unwrap_or(s.planner.cost);
    crate::feasible::check_task(&s).map_err(|e| anyhow::anyhow!("infeasible task: {e}"))?;
    let doc =
        plan_scenario(&s, cost).with_context(|| format!("planning {}", a.scenario.display()))?;
    let refused = crate::feasible::check_plan(&s, &doc).err();
    let json = serde_json::to_string_pretty(&doc)?;
    let out = match (&a.out, a.json) {
        (Some(d), _) => Some(d.clone()),
        (None, false) => Some(PathBuf::from("out").join(format!("plan-{}", s.name))),
        (None, true) => None,
    };
    if let Some(dir) = out {
        crate::ensure_dir(&dir)?;
        crate::write_file(&dir.join("plan.json"), &json)?;
        crate::write_file(&dir.join("plan.svg"), &plan_svg(&doc, &s))?;
        if !a.json {
            println!(
                "{}: {} ({}), pivot path {:.0} px through {} passage(s), {} path(s); wrote {}",
                s.name,
                if doc.feasible {
                    "feasible"
                } else {
                    "NOT feasible"
                },
                doc.method,
                doc.pivot_length_px,
                doc.pivot_passages.len(),
                doc.path_set.len(),
                dir.display()
            );
        }
    }
    if a.json {
        println!("{json}");
    }
    if let Some(e) = refused {
        eprintln!("dom: infeasible task: {e}");
        return Ok(ExitCode::from(1));
    }
    Ok(if doc.feasible {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Reads a plan path back from plan.json's `[[x, y], …]` (used by tests and tools).
pub fn path_of(points: &[Point]) -> Option<Path> {
    Path::new(points.to_vec()).ok()
}
