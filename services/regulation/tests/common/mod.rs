//! A small kinematic test plant: feedback points S = S₀ + A·(r − r₀) for a known A (2K × 2A),
//! an object silhouette made of disks around the feedback points, and the perception state
//! computed from it against a scene.
#![allow(dead_code)]

use dom_proto::features::FeatureMap;
use dom_proto::msg::{
    EeClearance, Matrix, ObjectClearance, PerceptionState, PointEstimate, TaskPlan, VelocityCommand,
};
use dom_proto::scenario::{
    ArmName, Constraints, ControlParams, ControllerKind, FeatureSpec, RunParams,
};
use dom_proto::wire::Message;
use dom_proto::{Obstacle, Path, PathSet, Point, PointPath, Polygon, Scene};
use dom_regulation::{Regulator, RegulatorConfig, StepOutput};
use nalgebra::{DMatrix, DVector};

pub const DT: f64 = 0.04;

pub struct Plant {
    pub ids: Vec<String>,
    pub arms: Vec<ArmName>,
    pub s0: Vec<Point>,
    pub r0: Vec<Point>,
    pub a: DMatrix<f64>,
    pub r: Vec<Point>,
    pub scene: Scene,
    /// Radius of the disk around each feedback point making up the silhouette, px.
    pub radius: f64,
    pub fmap: FeatureMap,
    pub frame: u64,
    /// Frames the feedback points have been held (not tracked) for; 0: fresh.
    pub held_frames: u32,
}

impl Plant {
    pub fn new(
        ids: &[&str],
        arms: &[ArmName],
        s0: Vec<Point>,
        r0: Vec<Point>,
        a: DMatrix<f64>,
        scene: Scene,
        features: &[FeatureSpec],
    ) -> Plant {
        let fmap = FeatureMap::new(ids, features).unwrap();
        Plant {
            ids: ids.iter().map(|s| s.to_string()).collect(),
            arms: arms.to_vec(),
            r: r0.clone(),
            s0,
            r0,
            a,
            scene,
            radius: 5.0,
            fmap,
            frame: 0,
            held_frames: 0,
        }
    }

    pub fn s(&self) -> Vec<Point> {
        let dr = DVector::from_iterator(
            2 * self.r.len(),
            self.r
                .iter()
                .zip(&self.r0)
                .flat_map(|(r, r0)| [r.x - r0.x, r.y - r0.y]),
        );
        let ds = &self.a * dr;
        self.s0
            .iter()
            .enumerate()
            .map(|(i, p)| *p + Point::new(ds[2 * i], ds[2 * i + 1]))
            .collect()
    }

    fn closest(&self, p: Point) -> (f64, Point, String) {
        let (d, k) = self.scene.clearance(p);
        let o = &self.scene.obstacles()[k];
        let (q, _) = o.polygon.closest_point(p);
        (d, q, o.name.clone())
    }

    pub fn state(&mut self) -> PerceptionState {
        self.frame += 1;
        let s = self.s();
        let y = self.fmap.eval(&s).unwrap();
        let e = self.fmap.error(&s).unwrap();
        let jy = self.fmap.jacobian(&s).unwrap();
        let mut best: Option<ObjectClearance> = None;
        for (i, &p) in s.iter().enumerate() {
            let (d, q, name) = self.closest(p);
            let dist = (d - self.radius).max(0.0);
            let on_object = match (p - q).normalized() {
                Some(n) if d > 0.0 => p - n * self.radius.min(d),
                _ => p,
            };
            if best.as_ref().is_none_or(|b| dist < b.distance_px) {
                best = Some(ObjectClearance {
                    distance_px: dist,
                    on_object,
                    on_obstacle: q,
                    obstacle: name,
                    nearest_feedback: i,
                });
            }
        }
        let ee = self
            .arms
            .iter()
            .zip(&self.r)
            .map(|(&arm, &r)| {
                let (d, q, name) = self.closest(r);
                EeClearance {
                    arm,
                    at: r,
                    distance_px: d,
                    on_obstacle: q,
                    obstacle: name,
                }
            })
            .collect();
        PerceptionState {
            frame: self.frame,
            frame_stamp_ns: self.frame * 40_000_000,
            points: self
                .ids
                .iter()
                .zip(&s)
                .map(|(id, &at)| PointEstimate {
                    id: id.clone(),
                    at,
                    fresh: self.held_frames == 0,
                    age_frames: self.held_frames,
                })
                .collect(),
            y: y.iter().copied().collect(),
            y_error: e.iter().copied().collect(),
            jy: Matrix::from_dmatrix(&jy),
            h: vec![],
            h_lo: vec![],
            h_hi: vec![],
            jh: Matrix::default(),
            object_clearance: best,
            ee,
            contour: vec![],
        }
    }

    pub fn apply(&mut self, cmd: &VelocityCommand, dt: f64) {
        for v in &cmd.arms {
            let a = self.arms.iter().position(|&x| x == v.arm).unwrap();
            self.r[a] += v.vel_px_s * dt;
        }
    }

    pub fn ee_clearance(&self, a: usize) -> f64 {
        self.scene.clearance(self.r[a]).0
    }
}

pub fn rect(name: &str, min: (f64, f64), size: (f64, f64)) -> Obstacle {
    Obstacle {
        name: name.into(),
        polygon: Polygon::rect(Point::new(min.0, min.1), Point::new(size.0, size.1)),
    }
}

pub fn config(
    plant: &Plant,
    features: &[FeatureSpec],
    controller: ControllerKind,
) -> RegulatorConfig {
    RegulatorConfig {
        control: ControlParams {
            controller,
            ..ControlParams::default()
        },
        constraints: Constraints::default(),
        run: RunParams::default(),
        arms: plant.arms.clone(),
        scene: plant.scene.clone(),
        ids: plant.ids.clone(),
        features: features.to_vec(),
        jd_prior: None,
        grasp_rest_px: None,
    }
}

/// A plan of straight (densified) paths from `s0` to `sd` for every point.
pub fn straight_plan(ids: &[String], s0: &[Point], sd: &[Point], pivot: &str) -> TaskPlan {
    let paths = ids
        .iter()
        .zip(s0.iter().zip(sd))
        .map(|(id, (&a, &b))| PointPath {
            point: id.clone(),
            path: Path::straight(a, b).unwrap().densified(5.0),
        })
        .collect();
    TaskPlan {
        ids: ids.to_vec(),
        s0: s0.to_vec(),
        sd: sd.to_vec(),
        path_set: PathSet {
            pivot: pivot.into(),
            paths,
        },
        passages: vec![],
        crossings: vec![],
        chords_px: vec![],
        exit_run_px: 0.0,
        method: dom_proto::msg::PlanMethod::Forward,
        feasible: true,
        strong_homotopic_like: true,
    }
}

/// One closed-loop step: perceive, regulate, actuate.
pub fn step(reg: &mut Regulator, plant: &mut Plant, k: usize) -> (PerceptionState, StepOutput) {
    let st = plant.state();
    let out = reg.step(k as f64 * DT, &st);
    // Whatever the regulator publishes must pass the wire checks.
    out.status.validate().unwrap();
    out.command.validate().unwrap();
    assert_eq!(out.command.source_seq, st.frame);
    assert_eq!(out.command.arms.len(), plant.arms.len());
    plant.apply(&out.command, DT);
    (st, out)
}

/// Runs until the task ends or `max_steps`; returns every (state, output).
pub fn run(
    reg: &mut Regulator,
    plant: &mut Plant,
    max_steps: usize,
) -> Vec<(PerceptionState, StepOutput)> {
    let mut log = Vec::new();
    for k in 0..max_steps {
        let (st, out) = step(reg, plant, k);
        let done = out.status.phase.is_final();
        log.push((st, out));
        if done {
            break;
        }
    }
    log
}
