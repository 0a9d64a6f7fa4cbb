//! What the page shows, kept by the server: the latest message of each drawn kind, the time
//! series of the plots and the live services, each part versioned so that a client is sent
//! only what changed since it last asked ([`DashState::delta`]).

use dom_proto::msg::{
    EePathPlan, Observation, PerceptionState, Phase, RegulationStatus, SceneSpec, TaskPlan,
    VelocityCommand,
};
use dom_proto::scenario::ArmName;
use serde::Serialize;
use serde_json::{json, Map, Value};
use std::collections::{BTreeMap, BTreeSet, VecDeque};

/// Most plot samples kept (the oldest are dropped first), per run.
pub const MAX_SERIES: usize = 20_000;

/// One plot sample, taken at each control update (regulation status).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeriesPoint {
    /// Monotonic sample id (clients ask for the ones after the last they have).
    pub id: u64,
    /// Plant time, s.
    pub t: f64,
    /// ‖e_S‖ of eq. (33), px.
    pub tracking_px: f64,
    /// ‖e_y‖, the feature (target) error (px, angle terms in degrees).
    pub target_err: f64,
    /// d(O, E) from the latest perception state, px (`None` before one, or no silhouette).
    pub do_obstacle_px: Option<f64>,
    /// d(r, E) of each grasping arm (by name) from the latest perception state, px. An idle
    /// arm is not part of the task and is left out; the grasping arms are those regulation
    /// commands (empty until its first command).
    pub ee_obstacle_px: BTreeMap<String, f64>,
    /// Local path width μ at the pivot, px.
    pub width_px: f64,
    /// The activation vector a = [a₁, a₂, a₃].
    pub activation: [bool; 3],
    pub phase: Phase,
}

#[derive(Debug)]
struct Part<T> {
    version: u64,
    value: Option<T>,
}

impl<T> Default for Part<T> {
    fn default() -> Self {
        Part {
            version: 0,
            value: None,
        }
    }
}

impl<T: Serialize> Part<T> {
    fn set(&mut self, v: T) {
        self.version += 1;
        self.value = Some(v);
    }
    fn changed_since(&self, seen: u64) -> Option<Value> {
        (self.version > seen)
            .then(|| {
                self.value
                    .as_ref()
                    .and_then(|v| serde_json::to_value(v).ok())
            })
            .flatten()
    }
}

/// What one client has been sent.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Cursor {
    versions: [u64; 8],
    series_id: u64,
    sent_anything: bool,
}

/// The dashboard's picture of one rig.
#[derive(Debug, Default)]
pub struct DashState {
    rig: String,
    scene: Part<SceneSpec>,
    plan: Part<TaskPlan>,
    status: Part<StatusView>,
    perception: Part<PerceptionState>,
    observation: Part<Observation>,
    services: Part<Vec<String>>,
    rejected: Part<u64>,
    ee_path: Part<EePathPlan>,
    alive: BTreeSet<String>,
    series: VecDeque<SeriesPoint>,
    next_id: u64,
    messages: u64,
    /// The arms of regulation's last command: the grasping arms.
    grasping: Vec<ArmName>,
}

/// A status as the page gets it: the message and its plant time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StatusView {
    /// Plant time, s.
    pub t: f64,
    #[serde(flatten)]
    pub status: RegulationStatus,
}

impl DashState {
    /// An empty picture of rig `rig`.
    pub fn new(rig: &str) -> DashState {
        DashState {
            rig: rig.to_string(),
            next_id: 1,
            ..DashState::default()
        }
    }
    /// Messages applied so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }
    /// Plot samples kept.
    pub fn series_len(&self) -> usize {
        self.series.len()
    }
    /// The live services, sorted.
    pub fn services(&self) -> Vec<String> {
        self.alive.iter().cloned().collect()
    }

    /// The scene (obstacles, image size) arrived.
    pub fn on_scene(&mut self, s: SceneSpec) {
        self.messages += 1;
        self.scene.set(s);
    }
    /// Regulation's plan (path set, passages) arrived.
    pub fn on_plan(&mut self, p: TaskPlan) {
        self.messages += 1;
        self.plan.set(p);
    }
    /// σ_EE started (its paths) or ended (no paths, and how).
    pub fn on_ee_path(&mut self, p: EePathPlan) {
        self.messages += 1;
        self.ee_path.set(p);
    }
    /// A camera frame (contour, feedback points, end-effectors) arrived.
    pub fn on_observation(&mut self, o: Observation) {
        self.messages += 1;
        self.observation.set(o);
    }
    /// A perception state (S, d(O, E), d(r, E)) arrived; the next plot sample uses it.
    pub fn on_perception(&mut self, p: PerceptionState) {
        self.messages += 1;
        self.perception.set(p);
    }
    /// A control update stamped `stamp_ns` (plant time): the status, and one plot sample
    /// with the distances of the latest perception state.
    pub fn on_status(&mut self, st: RegulationStatus, stamp_ns: u64) {
        self.messages += 1;
        let t = stamp_ns as f64 * 1e-9;
        let p = self.perception.value.as_ref();
        let point = SeriesPoint {
            id: self.next_id,
            t,
            tracking_px: st.tracking_error_px,
            target_err: st.feature_error,
            do_obstacle_px: p.and_then(|p| p.object_clearance.as_ref().map(|c| c.distance_px)),
            ee_obstacle_px: p
                .map(|p| {
                    p.ee.iter()
                        .filter(|e| self.grasping.contains(&e.arm))
                        .map(|e| (e.arm.as_str().to_string(), e.distance_px))
                        .collect()
                })
                .unwrap_or_default(),
            width_px: st.local_path_width_px,
            activation: st.activation,
            phase: st.phase,
        };
        self.next_id += 1;
        if self.series.len() >= MAX_SERIES {
            self.series.pop_front();
        }
        self.series.push_back(point);
        self.status.set(StatusView { t, status: st });
    }
    /// Regulation's velocity command: its arms are the grasping arms.
    pub fn on_command(&mut self, c: &VelocityCommand) {
        self.messages += 1;
        self.grasping = c.arms.iter().map(|a| a.arm).collect();
    }
    /// A liveliness token of `service` appeared (`alive`) or went away.
    pub fn on_liveliness(&mut self, service: &str, alive: bool) {
        let changed = if alive {
            self.alive.insert(service.to_string())
        } else {
            self.alive.remove(service)
        };
        if changed {
            let list = self.services();
            self.services.set(list);
        }
    }
    /// The count of input the dashboard refused (bad payloads, stale seqs).
    pub fn set_rejected(&mut self, n: u64) {
        if self.rejected.value != Some(n) {
            self.rejected.set(n);
        }
    }

    /// Everything that changed since `cursor` (all of it on the first call), as one JSON
    /// object with the changed parts (`scene`, `plan`, `status`, `perception`, `observation`,
    /// `services`, `rejected`, `ee_path`) and the new plot samples (`series`); `None` when nothing did.
    pub fn delta(&self, cursor: &mut Cursor) -> Option<Value> {
        let mut out = Map::new();
        let parts: [(&str, u64, Option<Value>); 8] = [
            (
                "scene",
                self.scene.version,
                self.scene.changed_since(cursor.versions[0]),
            ),
            (
                "plan",
                self.plan.version,
                self.plan.changed_since(cursor.versions[1]),
            ),
            (
                "status",
                self.status.version,
                self.status.changed_since(cursor.versions[2]),
            ),
            (
                "perception",
                self.perception.version,
                self.perception.changed_since(cursor.versions[3]),
            ),
            (
                "observation",
                self.observation.version,
                self.observation.changed_since(cursor.versions[4]),
            ),
            (
                "services",
                self.services.version,
                self.services.changed_since(cursor.versions[5]),
            ),
            (
                "rejected",
                self.rejected.version,
                self.rejected.changed_since(cursor.versions[6]),
            ),
            (
                "ee_path",
                self.ee_path.version,
                self.ee_path.changed_since(cursor.versions[7]),
            ),
        ];
        for (i, (name, version, value)) in parts.into_iter().enumerate() {
            if let Some(v) = value {
                out.insert(name.to_string(), v);
            }
            cursor.versions[i] = version;
        }
        let new: Vec<&SeriesPoint> = self
            .series
            .iter()
            .filter(|p| p.id > cursor.series_id)
            .collect();
        if let Some(last) = new.last() {
            cursor.series_id = last.id;
            out.insert("series".into(), json!(new));
        }
        if out.is_empty() && cursor.sent_anything {
            return None;
        }
        cursor.sent_anything = true;
        out.insert("rig".into(), json!(self.rig));
        out.insert("messages".into(), json!(self.messages));
        Some(Value::Object(out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::scenario::ControllerKind;

    fn status(phase: Phase, err: f64) -> RegulationStatus {
        RegulationStatus {
            phase,
            controller: ControllerKind::Pathset,
            frame: 1,
            activation: [true, true, false],
            feature_error: err,
            pivot_error_px: err,
            tracking_error_px: 2.0,
            tau_pivot: 0.5,
            in_risky_segment: true,
            local_path_width_px: 40.0,
            stuck_events: 0,
            relaxed_s: 0.0,
            message: String::new(),
        }
    }

    #[test]
    fn the_ee_obstacle_plot_has_the_grasping_arms_only() {
        use dom_proto::msg::{ArmVelocity, EeClearance, Matrix};
        let mut s = DashState::new("sim");
        let clearance = |arm, d| EeClearance {
            arm,
            at: dom_proto::Point::new(1.0, 1.0),
            distance_px: d,
            on_obstacle: dom_proto::Point::new(1.0, 1.0 + d),
            obstacle: "E1".into(),
        };
        s.on_perception(PerceptionState {
            frame: 1,
            frame_stamp_ns: 0,
            points: vec![],
            y: vec![],
            y_error: vec![],
            jy: Matrix::default(),
            h: vec![],
            h_lo: vec![],
            h_hi: vec![],
            jh: Matrix::default(),
            object_clearance: None,
            // the idle left arm parked at the border, 1.1 px from the wall
            ee: vec![
                clearance(ArmName::Left, 1.1),
                clearance(ArmName::Right, 80.0),
            ],
            contour: vec![],
        });
        s.on_status(status(Phase::Tracking, 1.0), 0);
        s.on_command(&VelocityCommand {
            arms: vec![ArmVelocity {
                arm: ArmName::Right,
                vel_px_s: dom_proto::Point::ZERO,
            }],
            hold: false,
            source_seq: 1,
        });
        s.on_status(status(Phase::Tracking, 1.0), 40_000_000);
        let d = s.delta(&mut Cursor::default()).unwrap();
        assert_eq!(
            d["series"][0]["ee_obstacle_px"],
            json!({}),
            "no command yet"
        );
        assert_eq!(d["series"][1]["ee_obstacle_px"], json!({"right": 80.0}));
    }

    #[test]
    fn a_client_gets_everything_once_then_only_changes() {
        let mut s = DashState::new("sim");
        let mut c = Cursor::default();
        let first = s.delta(&mut c).unwrap();
        assert_eq!(first["rig"], "sim");
        assert!(s.delta(&mut c).is_none(), "nothing changed");
        s.on_liveliness("plant", true);
        s.on_liveliness("regulation", true);
        s.on_scene(SceneSpec {
            width: 640.0,
            height: 480.0,
            obstacles: vec![],
        });
        s.on_status(status(Phase::Tracking, 30.0), 2_000_000_000);
        let d = s.delta(&mut c).unwrap();
        assert_eq!(d["services"], json!(["plant", "regulation"]));
        assert_eq!(d["scene"]["width"], 640.0);
        assert_eq!(d["status"]["phase"], "tracking");
        assert_eq!(d["status"]["t"], 2.0);
        assert_eq!(d["series"].as_array().unwrap().len(), 1);
        assert!(
            d["series"][0]["do_obstacle_px"].is_null(),
            "no perception yet"
        );
        s.on_status(status(Phase::EePath, 20.0), 2_040_000_000);
        let d = s.delta(&mut c).unwrap();
        assert!(d.get("scene").is_none() && d.get("services").is_none());
        assert_eq!(d["series"].as_array().unwrap().len(), 1);
        assert_eq!(d["series"][0]["target_err"], 20.0);
        s.on_liveliness("plant", false);
        assert_eq!(s.delta(&mut c).unwrap()["services"], json!(["regulation"]));
        // a new client gets the whole picture
        let mut c2 = Cursor::default();
        let d = s.delta(&mut c2).unwrap();
        assert_eq!(d["series"].as_array().unwrap().len(), 2);
        assert!(d.get("scene").is_some());
    }

    #[test]
    fn the_series_is_bounded() {
        let mut s = DashState::new("sim");
        for i in 0..(MAX_SERIES + 10) {
            s.on_status(status(Phase::Tracking, 1.0), i as u64);
        }
        assert_eq!(s.series_len(), MAX_SERIES);
    }
}
