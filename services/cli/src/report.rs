//! The run report: every figure measured from the plant's ground truth (`plant/truth`), not
//! from what the controller believes; and `report.svg`, the scene with the planned path set
//! and the executed trajectories, over time plots like the paper's Fig. 15 and 19.

use crate::plan::{draw_obstacles, palette};
use dom_proto::features::{ComponentKind, FeatureMap};
use dom_proto::geom::Polygon;
use dom_proto::msg::{EePathPlan, Phase, RegulationStatus, TaskPlan, Truth};
use dom_proto::scenario::{ArmName, ControllerKind, FeatureSpec};
use dom_proto::svg::{Style, Svg};
use dom_proto::{Point, Scenario};
use serde::Serialize;

mod failure;
pub use failure::{Failure, FailureKind, FailureLog};

/// Time-series samples kept per second of sim time (for report.json and the plots).
pub const SERIES_HZ: f64 = 10.0;

/// One sample of the time series.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sample {
    pub t_s: f64,
    /// Truth feature error: ‖e‖ over point/distance terms (px) and angle terms (degrees).
    pub feature_error: f64,
    pub do_obstacle_px: f64,
    pub ee_obstacle_px: f64,
    pub max_strain: f64,
    /// Regulation's tracking error ‖e_S‖, px (0 before tracking).
    pub tracking_error_px: f64,
    pub local_path_width_px: f64,
    pub c1_active: bool,
}

/// report.json.
#[derive(Clone, Debug, Serialize)]
pub struct RunReport {
    pub scenario: String,
    pub controller: ControllerKind,
    pub seed: u64,
    /// The truth feature error is within the scenario's tolerances at the end.
    pub success: bool,
    /// Sim time at the end, s.
    pub duration_s: f64,
    /// ‖y − y_d‖ from the true feedback points at the end (px, with angle terms in degrees).
    pub final_feature_error: f64,
    /// Largest true angle-term error at the end, degrees (0 without angle terms).
    pub final_angle_error_deg: f64,
    /// Times an end-effector came into contact with an obstacle (rising edges): its centre
    /// within its disc (`ee_radius_px`) plus `dom_sim::EE_CONTACT_SLACK_PX` of one of the
    /// scenario's obstacles ([`dom_sim::ee_in_contact`], the plant's own definition; every
    /// `ObstacleCollision` fault is one). The image border is not an obstacle to the arms.
    pub ee_obstacle_contacts: u32,
    /// Time the object touched an obstacle, s.
    pub do_obstacle_contact_s: f64,
    pub min_do_obstacle_px: f64,
    /// Smallest distance from a grasping arm's end-effector centre to an obstacle or wall
    /// (the plant's `Truth::ee_obstacle`), px.
    pub min_ee_obstacle_px: f64,
    pub max_strain: f64,
    pub max_penetration_px: f64,
    pub stuck_events: u32,
    /// Time with c₁ relaxed, s (regulation's count).
    pub relaxed_s: f64,
    /// Smallest true bend angle of the task's angle features during the run, degrees
    /// (`None` without angle features).
    pub min_bend_deg: Option<f64>,
    pub final_phase: Option<Phase>,
    pub message: String,
    /// Why the run failed (`None` on success).
    pub failure: Option<Failure>,
    pub plan_method: Option<dom_proto::msg::PlanMethod>,
    pub frames: u64,
    pub wall_s: f64,
    pub service_errors: Vec<String>,
    pub series: Vec<Sample>,
    /// True feedback-point and end-effector trajectories (downsampled), px.
    pub feedback_paths: Vec<(String, Vec<Point>)>,
    pub ee_paths: Vec<(ArmName, Vec<Point>)>,
    /// The planned path set that was tracked (if any).
    pub plan: Option<TaskPlan>,
}

impl RunReport {
    /// The report of a task refused before anything moved, because it cannot work.
    pub fn refused(
        s: &Scenario,
        controller: ControllerKind,
        seed: u64,
        why: &crate::feasible::Infeasible,
    ) -> anyhow::Result<RunReport> {
        let mut r = Recorder::new(s, controller, seed)?.finish(None, &[]);
        r.message = format!("refused: {why}");
        r.failure = Some(Failure {
            kind: FailureKind::Infeasible,
            at_s: 0.0,
            detail: why.to_string(),
        });
        Ok(r)
    }

    /// One line for people.
    pub fn summary(&self) -> String {
        format!(
            "{} [{}]: {} in {:.1} s, final error {:.1}, EE contacts {}, object contact {:.2} s, min d(O,E) {:.1} px, max strain {:.1} %, stuck {}, c1 relaxed {:.1} s",
            self.scenario,
            self.controller.as_str(),
            match &self.failure {
                None if self.success => "SUCCESS".to_string(),
                None => "FAILED".to_string(),
                Some(f) => format!(
                    "FAILED ({} at {:.1} s: {})",
                    serde_json::to_value(f.kind)
                        .ok()
                        .and_then(|v| v.as_str().map(str::to_string))
                        .unwrap_or_default(),
                    f.at_s,
                    f.detail
                ),
            },
            self.duration_s,
            self.final_feature_error,
            self.ee_obstacle_contacts,
            self.do_obstacle_contact_s,
            self.min_do_obstacle_px,
            100.0 * self.max_strain,
            self.stuck_events,
            self.relaxed_s
        )
    }
}

/// Accumulates truth and status during a run.
pub struct Recorder {
    name: String,
    controller: ControllerKind,
    seed: u64,
    features: FeatureMap,
    kinds: Vec<ComponentKind>,
    tol_px: f64,
    tol_deg: f64,
    last_t: Option<f64>,
    last_truth: Option<Truth>,
    frames: u64,
    do_contact_s: f64,
    min_do: f64,
    min_ee: f64,
    max_strain: f64,
    max_pen: f64,
    min_bend: Option<f64>,
    /// (vertex, a, b) of the task's angle features: the bends the report follows.
    angles: Vec<(String, String, String)>,
    ee_touching: Vec<bool>,
    /// The scenario's obstacles (no walls), which an end-effector can touch.
    user_obstacles: Vec<Polygon>,
    /// End-effector disc radius per arm (left, right), px.
    ee_radius_px: [f64; 2],
    /// Only the grasping arms count: an idle arm parked at its base is not part of the task.
    arms: Vec<ArmName>,
    ee_contacts: u32,
    series: Vec<Sample>,
    /// The truth stamp of each sample of `series`, ns.
    series_stamps: Vec<u64>,
    next_sample_t: f64,
    fb_paths: Vec<(String, Vec<Point>)>,
    ee_paths: Vec<(ArmName, Vec<Point>)>,
    status: Option<RegulationStatus>,
    /// Every status's stamp (ns) with the fields the series plots, in arrival order: the
    /// series takes them by stamp at the end, so that it does not depend on whether a status
    /// arrived before or after the truth sample of the same instant.
    status_log: Vec<(u64, StatusSample)>,
    plan: Option<TaskPlan>,
    failures: FailureLog,
}

/// The fields of a regulation status that the series plots.
#[derive(Clone, Copy, Debug, PartialEq)]
struct StatusSample {
    tracking_error_px: f64,
    local_path_width_px: f64,
    c1_active: bool,
}

impl StatusSample {
    /// Before any status: no tracking error, no width, c₁ shown active.
    const NONE: StatusSample = StatusSample {
        tracking_error_px: 0.0,
        local_path_width_px: 0.0,
        c1_active: true,
    };
}

impl Recorder {
    pub fn new(s: &Scenario, controller: ControllerKind, seed: u64) -> anyhow::Result<Recorder> {
        let (object, task) = s.closed_loop()?;
        let ids: Vec<String> = object.feedback.iter().map(|f| f.id.clone()).collect();
        let features = FeatureMap::new(&ids, &task.features)?;
        Ok(Recorder {
            name: s.name.clone(),
            controller,
            seed,
            kinds: features.component_kinds(),
            features,
            tol_px: s.run.tolerance_px,
            tol_deg: s.run.tolerance_deg,
            last_t: None,
            last_truth: None,
            frames: 0,
            do_contact_s: 0.0,
            min_do: f64::INFINITY,
            min_ee: f64::INFINITY,
            max_strain: 0.0,
            max_pen: 0.0,
            min_bend: None,
            angles: task
                .features
                .iter()
                .filter_map(|f| match f {
                    FeatureSpec::Angle { vertex, a, b, .. } => {
                        Some((vertex.clone(), a.clone(), b.clone()))
                    }
                    _ => None,
                })
                .collect(),
            ee_touching: vec![false; 2],
            user_obstacles: s
                .scene()
                .user_obstacles()
                .iter()
                .map(|o| o.polygon.clone())
                .collect(),
            ee_radius_px: [
                s.arm(ArmName::Left).ee_radius_px,
                s.arm(ArmName::Right).ee_radius_px,
            ],
            arms: object.arms(),
            ee_contacts: 0,
            series: Vec::new(),
            series_stamps: Vec::new(),
            next_sample_t: 0.0,
            fb_paths: ids.into_iter().map(|i| (i, Vec::new())).collect(),
            ee_paths: Vec::new(),
            status: None,
            status_log: Vec::new(),
            plan: None,
            failures: FailureLog::default(),
        })
    }

    /// Stamp of the last truth sample taken, ns.
    pub fn last_stamp_ns(&self) -> Option<u64> {
        self.last_truth.as_ref().map(|t| t.stamp_ns)
    }

    pub fn min_do_obstacle_px(&self) -> f64 {
        self.min_do
    }

    /// (‖e‖ with angles in degrees, the largest angle error in degrees, within tolerance).
    fn feature_error(&self, t: &Truth) -> (f64, f64, bool) {
        let s: Vec<Point> = t.feedback.iter().map(|p| p.px).collect();
        let Ok(e) = self.features.error(&s) else {
            return (f64::INFINITY, 0.0, false);
        };
        let (mut sq, mut max_deg, mut ok) = (0.0, 0.0_f64, true);
        let mut i = 0;
        for term in self.features.terms() {
            let d = term.dim();
            let comps: Vec<f64> = (i..i + d).map(|r| e[r]).collect();
            match self.kinds[i] {
                ComponentKind::Angle => {
                    let deg = comps[0].to_degrees().abs();
                    max_deg = max_deg.max(deg);
                    sq += deg * deg;
                    ok &= deg <= self.tol_deg;
                }
                _ => {
                    let n2: f64 = comps.iter().map(|c| c * c).sum();
                    sq += n2;
                    ok &= n2.sqrt() <= self.tol_px;
                }
            }
            i += d;
        }
        (sq.sqrt(), max_deg, ok)
    }

    pub fn on_truth(&mut self, t: &Truth) {
        let now = t.stamp_ns as f64 * 1e-9;
        if let Some(prev) = self.last_t {
            if now <= prev {
                return;
            }
            if t.in_contact {
                self.do_contact_s += now - prev;
            }
        }
        self.last_t = Some(now);
        self.frames += 1;
        let err = self.feature_error(t).0;
        self.failures.on_error(err, self.tol_px, now);
        self.min_do = self.min_do.min(t.do_obstacle_px);
        self.max_strain = self.max_strain.max(t.max_strain);
        self.max_pen = self
            .max_pen
            .max(t.max_penetration_px.max(t.max_edge_penetration_px));
        // the plant also reports the bend at every interior point of the feedback order,
        // which for a task whose vertex is not the middle point is not a bend of the task
        for b in t.bend_deg.iter().filter(|b| {
            self.angles.iter().any(|(v, a, c)| {
                *v == b.vertex && ((*a == b.a && *c == b.b) || (*a == b.b && *c == b.a))
            })
        }) {
            self.min_bend = Some(self.min_bend.map_or(b.deg, |m: f64| m.min(b.deg)));
        }
        let ee_min = t
            .ee_obstacle
            .iter()
            .filter(|e| self.arms.contains(&e.arm))
            .fold(f64::INFINITY, |m, e| m.min(e.px));
        self.min_ee = self.min_ee.min(ee_min);
        self.count_ee_contacts(t);
        if now >= self.next_sample_t {
            self.next_sample_t = now + 1.0 / SERIES_HZ;
            // the status fields are filled in by stamp at the end (`fill_status`)
            self.series.push(Sample {
                t_s: now,
                feature_error: err,
                do_obstacle_px: t.do_obstacle_px,
                ee_obstacle_px: ee_min,
                max_strain: t.max_strain,
                tracking_error_px: 0.0,
                local_path_width_px: 0.0,
                c1_active: true,
            });
            self.series_stamps.push(t.stamp_ns);
            for (i, p) in t.feedback.iter().enumerate() {
                if let Some((_, v)) = self.fb_paths.get_mut(i) {
                    v.push(p.px);
                }
            }
            for e in t.ee.iter().filter(|e| self.arms.contains(&e.arm)) {
                match self.ee_paths.iter_mut().find(|(a, _)| *a == e.arm) {
                    Some((_, v)) => v.push(e.px),
                    None => self.ee_paths.push((e.arm, vec![e.px])),
                }
            }
        }
        self.last_truth = Some(t.clone());
    }

    /// Counts the rising edges of [`dom_sim::ee_in_contact`] per grasping arm.
    fn count_ee_contacts(&mut self, t: &Truth) {
        for e in t.ee.iter().filter(|e| self.arms.contains(&e.arm)) {
            let k = if e.arm == ArmName::Left { 0 } else { 1 };
            let clearance = self
                .user_obstacles
                .iter()
                .fold(f64::INFINITY, |m, o| m.min(o.distance(e.px)));
            let touching = dom_sim::ee_in_contact(clearance, self.ee_radius_px[k]);
            if touching && !self.ee_touching[k] {
                self.ee_contacts += 1;
            }
            self.ee_touching[k] = touching;
        }
    }

    pub fn on_status(&mut self, s: &RegulationStatus, stamp_ns: u64) {
        self.failures.on_status(s, stamp_ns as f64 * 1e-9);
        self.status_log.push((
            stamp_ns,
            StatusSample {
                tracking_error_px: s.tracking_error_px,
                local_path_width_px: s.local_path_width_px,
                c1_active: s.activation[0],
            },
        ));
        self.status = Some(s.clone());
    }

    /// Gives every sample of the series the status of the latest stamp at or before its
    /// own (the last to arrive among equal stamps).
    fn fill_status(&mut self) {
        let mut log = std::mem::take(&mut self.status_log);
        log.sort_by_key(|(stamp, _)| *stamp);
        for (sample, &stamp) in self.series.iter_mut().zip(&self.series_stamps) {
            let n = log.partition_point(|(s, _)| *s <= stamp);
            let st = n.checked_sub(1).map_or(StatusSample::NONE, |i| log[i].1);
            sample.tracking_error_px = st.tracking_error_px;
            sample.local_path_width_px = st.local_path_width_px;
            sample.c1_active = st.c1_active;
        }
    }

    /// σ_EE as regulation published it (an episode's start, or its end).
    pub fn on_ee_path(&mut self, p: &EePathPlan) {
        if let Some(how) = p.ended {
            self.failures.on_ee_end(how);
        }
    }

    pub fn on_plan(&mut self, p: TaskPlan) {
        self.plan = Some(p);
    }

    /// The report, with its failure diagnosed from the run and the services' errors (which
    /// it also carries).
    pub fn finish(
        mut self,
        status: Option<&RegulationStatus>,
        service_errors: &[String],
    ) -> RunReport {
        self.fill_status();
        let status = status.or(self.status.as_ref());
        let (err, deg, ok) = self
            .last_truth
            .as_ref()
            .map_or((f64::INFINITY, 0.0, false), |t| self.feature_error(t));
        let end_s = self.last_t.unwrap_or(0.0);
        let failure = self.failures.classify(ok, end_s, service_errors);
        RunReport {
            scenario: self.name.clone(),
            controller: self.controller,
            seed: self.seed,
            success: ok,
            duration_s: self.last_t.unwrap_or(0.0),
            final_feature_error: err,
            final_angle_error_deg: deg,
            ee_obstacle_contacts: self.ee_contacts,
            do_obstacle_contact_s: self.do_contact_s,
            min_do_obstacle_px: self.min_do,
            min_ee_obstacle_px: self.min_ee,
            max_strain: self.max_strain,
            max_penetration_px: self.max_pen,
            stuck_events: status.map_or(0, |s| s.stuck_events),
            relaxed_s: status.map_or(0.0, |s| s.relaxed_s),
            min_bend_deg: self.min_bend,
            final_phase: status.map(|s| s.phase),
            message: status.map_or(String::new(), |s| s.message.clone()),
            failure,
            plan_method: self.plan.as_ref().map(|p| p.method),
            frames: self.frames,
            wall_s: 0.0,
            service_errors: service_errors.to_vec(),
            series: self.series,
            feedback_paths: self.fb_paths,
            ee_paths: self.ee_paths,
            plan: self.plan,
        }
    }
}

/// Height of one time plot, px.
const PLOT_H: f64 = 110.0;
/// Margin around plots, px.
const PLOT_M: f64 = 36.0;

fn plot(
    svg: &mut Svg,
    top: f64,
    width: f64,
    title: &str,
    t_max: f64,
    series: &[(&str, Vec<(f64, f64)>)],
) {
    let (x0, x1) = (PLOT_M, width - 12.0);
    let (y0, y1) = (top + 16.0, top + PLOT_H);
    let y_max = series
        .iter()
        .flat_map(|(_, v)| v.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold(1e-9_f64, f64::max);
    svg.rect(
        Point::new(x0, y0),
        Point::new(x1 - x0, y1 - y0),
        &Style::stroke("#999", 1.0),
    );
    svg.text(
        Point::new(x0, top + 11.0),
        11.0,
        palette::TEXT,
        &format!("{title} (max {y_max:.1})"),
    );
    svg.text(
        Point::new(x1 - 40.0, y1 + 12.0),
        10.0,
        palette::TEXT,
        &format!("{t_max:.1} s"),
    );
    let colors = [
        palette::PATH,
        palette::TARGET,
        palette::PIVOT,
        palette::START,
    ];
    for (k, (name, pts)) in series.iter().enumerate() {
        let map: Vec<Point> = pts
            .iter()
            .filter(|p| p.1.is_finite())
            .map(|&(t, v)| {
                Point::new(
                    x0 + (x1 - x0) * t / t_max.max(1e-9),
                    y1 - (y1 - y0) * (v / y_max).clamp(0.0, 1.0),
                )
            })
            .collect();
        let c = colors[k % colors.len()];
        svg.polyline(&map, &Style::stroke(c, 1.5));
        svg.text(
            Point::new(x1 - 230.0 + 120.0 * k as f64, top + 11.0),
            10.0,
            c,
            name,
        );
    }
}

/// Writes `dir/report.json` and `dir/report.svg` for a run of `s`; returns the JSON written
/// (`dom run --json` prints it). `dir` must exist.
pub fn write_report(dir: &std::path::Path, r: &RunReport, s: &Scenario) -> anyhow::Result<String> {
    let json = serde_json::to_string_pretty(r)?;
    crate::write_file(&dir.join("report.json"), &json)?;
    crate::write_file(&dir.join("report.svg"), &report_svg(r, s))?;
    Ok(json)
}

/// report.svg: the scene (obstacles, planned path set, true trajectories of every feedback
/// point and end-effector) over time plots of the truth feature error, the DO–obstacle and
/// EE–obstacle distances, and regulation's tracking error and local path width.
pub fn report_svg(r: &RunReport, s: &Scenario) -> String {
    let (w, h) = (s.workspace.width, s.workspace.height);
    let plots = 3.0;
    let mut svg = Svg::new(w, h + plots * (PLOT_H + 24.0) + 10.0);
    svg.rect(Point::ZERO, Point::new(w, h), &Style::stroke("#444", 2.0));
    draw_obstacles(&mut svg, &s.scene());
    if let Some(p) = &r.plan {
        for pp in &p.path_set.paths {
            svg.polyline(
                pp.path.points(),
                &Style::stroke(palette::PATH, 1.5).dashed("6 4").alpha(0.7),
            );
        }
        for (a, b) in p.s0.iter().zip(&p.sd) {
            svg.circle(
                *a,
                4.0,
                &Style::stroke(palette::START, 2.0).with_fill("white"),
            );
            svg.circle(*b, 4.0, &Style::fill(palette::TARGET));
        }
    }
    for (id, pts) in &r.feedback_paths {
        svg.polyline(pts, &Style::stroke(palette::PIVOT, 2.0));
        if let Some(last) = pts.last() {
            svg.text(*last + Point::new(6.0, -6.0), 11.0, palette::TEXT, id);
        }
    }
    for (arm, pts) in &r.ee_paths {
        svg.polyline(pts, &Style::stroke("#7c3aed", 1.5).dashed("2 3"));
        if let Some(last) = pts.last() {
            svg.rect(
                *last - Point::new(4.0, 4.0),
                Point::new(8.0, 8.0),
                &Style::fill("#7c3aed"),
            );
            svg.text(*last + Point::new(6.0, 12.0), 10.0, "#7c3aed", arm.as_str());
        }
    }
    let line1 = format!(
        "{} [{}]: {} in {:.1} s, final error {:.1}",
        r.scenario,
        r.controller.as_str(),
        if r.success { "SUCCESS" } else { "FAILED" },
        r.duration_s,
        r.final_feature_error
    );
    let line2 = format!(
        "EE contacts {}, object contact {:.2} s, min d(O,E) {:.1} px, max strain {:.1} %, stuck {}, c1 relaxed {:.1} s",
        r.ee_obstacle_contacts,
        r.do_obstacle_contact_s,
        r.min_do_obstacle_px,
        100.0 * r.max_strain,
        r.stuck_events,
        r.relaxed_s
    );
    svg.text(Point::new(8.0, h - 24.0), 12.0, palette::TEXT, &line1);
    svg.text(Point::new(8.0, h - 8.0), 12.0, palette::TEXT, &line2);
    let t_max = r.series.last().map_or(1.0, |x| x.t_s);
    let ser =
        |f: &dyn Fn(&Sample) -> f64| r.series.iter().map(|x| (x.t_s, f(x))).collect::<Vec<_>>();
    let mut top = h + 10.0;
    plot(
        &mut svg,
        top,
        w,
        "target error (truth)",
        t_max,
        &[
            ("‖y − y_d‖", ser(&|x| x.feature_error)),
            ("tracking ‖e_S‖", ser(&|x| x.tracking_error_px)),
        ],
    );
    top += PLOT_H + 24.0;
    plot(
        &mut svg,
        top,
        w,
        "distances to obstacles, px (truth)",
        t_max,
        &[
            ("d(O,E)", ser(&|x| x.do_obstacle_px)),
            ("d(r,E)", ser(&|x| x.ee_obstacle_px)),
        ],
    );
    top += PLOT_H + 24.0;
    plot(
        &mut svg,
        top,
        w,
        "local path width μ at the pivot, px; c1 active",
        t_max,
        &[
            ("μ", ser(&|x| x.local_path_width_px)),
            ("a1 (×50)", ser(&|x| if x.c1_active { 50.0 } else { 0.0 })),
        ],
    );
    svg.finish()
}
