//! The plant: object, arms and camera stepped together at a fixed substep.
//!
//! One substep (1 ms by default) does, in order:
//! 1. arms: watchdog, speed/acceleration limits, workspace and collision faults, and the pull
//!    limit: an arm does not move further against material stretched beyond
//!    `pull_limit_strain` within [`PULL_ZONE_NODES`] node spacings of its grasp (for a
//!    material that carries compression, such as a strip, the net strain of that zone along
//!    its pull, so that a bend next to the grasp is not a pull), nor against material its
//!    long-range attachment holds that is in tension beyond it anywhere (net across a
//!    cross-section of [`PULL_SECTION_NODES`] rows either side, so bending is not a pull);
//! 2. grasped particles follow their end-effector rigidly, anchored ones stay put;
//! 3. free particles are predicted from their velocity with damping, viscous table drag and
//!    Coulomb table friction (quasi-static: the object stops when the arms stop);
//! 4. `iterations` × (XPBD constraint sweep outward from the held particles → long-range
//!    attachments (no free particle farther from a grasp or anchor than at rest, the rest
//!    distances scaled by how far the holds are pulled apart, and none across an obstacle)
//!    → edge and particle contact with obstacles and walls; friction on the last pass);
//! 5. velocities from positions.
//!
//! Camera frames are taken at the camera rate, on the first substep at or after each frame
//! time. Everything is deterministic; the seed drives only the camera noise and dropouts.

use crate::arm::{Arm, ArmCommand, ArmMode, ArmState, RejectReason};
use crate::camera::{Camera, EePixel, Observation};
use crate::contact::{self, Obstacles, CONTACT_TOLERANCE_PX};
use crate::object::{MaterialPoint, Mesh};
use crate::SimError;
use dom_proto::geom::{Point, Polygon};
use dom_proto::msg::plant::CameraImage;
use dom_proto::scenario::{ArmName, FeatureSpec, ObjectKind, ObjectSpec};
use dom_proto::{Rng, Scenario, Scene};

/// Standard gravity, m/s² (for table friction).
pub const GRAVITY_M_S2: f64 = 9.81;
/// Longest duration one call of [`Plant::step`] accepts, s.
pub const MAX_STEP_S: f64 = 3600.0;
/// Radius of the zone around a grasp whose stretch the arm feels, in node spacings.
pub const PULL_ZONE_NODES: f64 = 3.0;
/// Half-width of the cross-section over which a stretched edge's strain is averaged before
/// it counts as tension pulling an arm from afar, in node rows (see the module doc): a strip bent in its plane stretches its outer edge and
/// compresses its inner one with no net pull, a strip in tension stretches across its width.
pub const PULL_SECTION_NODES: usize = 2;
/// A material whose `compression_weight` (stretch compliance over compression compliance)
/// is at least this carries compression, hence bending moments, near a grasp (see
/// `Plant::zone_pull`): a strip (1), a cable (0.1) or a pad (10⁻²) does; cloth (5·10⁻⁶),
/// which buckles under any compression, does not.
pub const COMPRESSION_CARRYING_WEIGHT: f64 = 1e-3;
/// RNG stream of the camera (noise and dropouts).
pub const CAMERA_STREAM: u64 = 1;

pub use dom_proto::msg::plant::{
    ArmPoint, BendAngle, EeObstacle as EeClearance, FaultEvent, Truth, TruthPoint,
};

/// An obstacle blocks a long-range attachment's line of sight (see the module doc) only when
/// the line cuts more than this off it on both sides, px: a node whose line to the hold
/// merely grazes a corner is still pulled (it slides round the corner) rather than snagging
/// on it.
pub const LRA_SIGHT_MARGIN_PX: f64 = 1.0;
/// Hold points (grasps, anchors) closer than this in the rest frame are not compared for
/// their separation when the long-range attachments are scaled (see the module doc), px.
pub const MIN_HOLD_SEPARATION_PX: f64 = 1e-6;

/// A long-range attachment (Kim et al. 2012): a free node may be at most its rest distance
/// from a held or anchored material point, so a pull reaches the whole mesh in one sweep and
/// the object never stretches by lagging behind the gripper.
///
/// Two refinements keep it from deciding *where* the object stretches:
/// * when the holds themselves are farther apart than at rest (two grasps pulled apart, a
///   grasp pulled away from an anchor), no placement of the nodes meets every attachment at
///   its rest distance, and the last one applied would win and leave all the stretch in one
///   edge next to the other hold. Each attachment's radii are therefore scaled by the largest
///   ratio of a hold separation to its rest value (at least 1): the stretch between the holds
///   is spread over the material, where the arms' pull limit sees it;
/// * the bound is a straight line, which is only the material's path when no obstacle is in
///   between: a node whose straight line to the hold crosses an obstacle is left to the
///   material (the object wraps round the obstacle) instead of being pulled through it.
#[derive(Clone, Debug)]
struct Attachment {
    /// The grasp it follows, or `None` for a fixed anchor at `at`.
    grasp: Option<usize>,
    at: Point,
    /// The hold's material point in the rest frame, px.
    rest_at: Point,
    /// (node, rest distance px).
    nodes: Vec<(usize, f64)>,
}

#[derive(Clone, Debug)]
struct Grasp {
    arm: usize,
    /// Held nodes and their offsets from the end-effector, px.
    held: Vec<(usize, Point)>,
    /// Structural edges near the grasp (an end within [`PULL_ZONE_NODES`] node spacings in
    /// the rest frame; not both ends held, which cannot strain), as (end nearer the grasp,
    /// farther end, rest length px): what the arm feels as the object's pull
    /// ([`Plant::zone_pull`]).
    zone: Vec<(usize, usize, f64)>,
    /// Structural edges from a held node to a free one: (held, free, rest length px).
    rim: Vec<(usize, usize, f64)>,
    /// Per node: whether this grasp's long-range attachment pulled it in the last substep.
    /// The material there hangs on the grasp, so a stretched edge at such a node pulls the
    /// arm however far from the grasp it is (the attachment keeps the material next to
    /// the grasp from stretching, and the stretch collects where the attachment ends: at a
    /// corner the object is wrapped round, or next to another hold).
    tugged: Vec<bool>,
}

/// The simulated dual-arm plant.
#[derive(Clone, Debug)]
pub struct Plant {
    scene: Scene,
    obstacles: Obstacles,
    user_polys: Vec<Polygon>,
    mesh: Mesh,
    friction: f64,
    velocity_keep_per_substep: f64,
    table_decel_px_s2: f64,
    pull_limit: f64,
    iterations: usize,
    h_ns: u64,
    h_s: f64,
    arms: Vec<Arm>,
    grasps: Vec<Grasp>,
    anchors: Vec<(usize, Point)>,
    /// Long-range attachments: for each grasp (by index) or fixed anchor point, every free
    /// node's rest distance to it.
    lra: Vec<Attachment>,
    feedback: Vec<(String, MaterialPoint)>,
    bend_triples: Vec<[usize; 3]>,
    time_ns: u64,
    pending_ns: u64,
    camera: Camera,
    estop: bool,
    faults: Vec<FaultEvent>,
    /// Scratch: positions after the constraint solve of the current substep.
    solved: Vec<Point>,
    /// Scratch: particles moved by the edge projection in the current substep.
    wrapped: Vec<bool>,
    /// Scratch: each attachment's hold position (px) and radius scale in this substep.
    lra_at: Vec<(Point, f64)>,
    /// Scratch: obstacles near the object in the current constraint iteration.
    near: Vec<usize>,
    /// Structural edges as (node, node, squared length at the pull limit px²).
    taut_at: Vec<(usize, usize, f64)>,
    /// Per structural edge (as in `taut_at`): the parallel structural edges of its
    /// cross-section within [`PULL_SECTION_NODES`] rows (itself included), with their rest
    /// lengths, px.
    section: Vec<Vec<(usize, usize, f64)>>,
    /// Stretch over compression compliance of the structural edges: how hard a compressed
    /// edge pushes compared with a stretched one pulling at the same strain.
    compression_weight: f64,
    /// Scratch: structural edges (indices into `taut_at`) stretched beyond the pull limit at
    /// the start of the substep.
    overstretched: Vec<usize>,
    /// The rendered camera, when enabled ([`Plant::with_pixels`]), and its last frame.
    pixels: Option<(crate::pixels::Renderer, Option<CameraImage>)>,
}

fn arm_index(a: ArmName) -> usize {
    match a {
        ArmName::Left => 0,
        ArmName::Right => 1,
    }
}

impl Plant {
    /// A plant at rest for the scenario; `seed` drives the camera noise and dropouts.
    ///
    /// Fails when the scenario does not validate, has no object, or a grasping arm starts
    /// outside its workspace or touching an obstacle.
    pub fn new(scenario: &Scenario, seed: u64) -> Result<Plant, SimError> {
        scenario.validate()?;
        let obj: &ObjectSpec = scenario.object.as_ref().ok_or(SimError::NoObject)?;
        let mat = &obj.material;
        let mut mesh = Mesh::new(obj);
        let scene = scenario.scene();
        let obstacles = Obstacles::new(
            scene
                .obstacles()
                .iter()
                .map(|o| o.polygon.clone())
                .collect(),
        );
        let user_polys: Vec<Polygon> = scene
            .user_obstacles()
            .iter()
            .map(|o| o.polygon.clone())
            .collect();
        let ws = &scenario.workspace;
        let h_ns = (1e9 / mat.substep_hz).round() as u64;
        let h_s = h_ns as f64 * 1e-9;
        let velocity_keep_per_substep =
            ((1.0 - mat.damping).ln() + (1.0 - mat.table_friction).ln()) * h_s;

        // Grasps: the grasp point's nodes and every node within the gripper radius.
        let mut grasps = Vec::new();
        let mut ee_start: [Option<Point>; 2] = [None, None];
        for g in &obj.grasps {
            let spec = scenario.arm(g.arm);
            let mp = mesh.locate(g.at);
            let ee = mp.position(&mesh.x);
            let mut nodes: Vec<usize> = (0..3)
                .filter(|&k| mp.weights[k] > 1e-9)
                .map(|k| mp.nodes[k])
                .collect();
            for (i, r) in mesh.rest.iter().enumerate() {
                if r.dist(g.at) <= spec.gripper_radius_px && !nodes.contains(&i) {
                    nodes.push(i);
                }
            }
            nodes.sort_unstable();
            nodes.dedup();
            let held: Vec<(usize, Point)> = nodes.iter().map(|&i| (i, mesh.x[i] - ee)).collect();
            for &(i, _) in &held {
                mesh.w[i] = 0.0;
            }
            ee_start[arm_index(g.arm)] = Some(ee);
            grasps.push(Grasp {
                arm: arm_index(g.arm),
                held,
                zone: Vec::new(),
                rim: Vec::new(),
                tugged: Vec::new(),
            });
        }
        let mut anchors = Vec::new();
        for a in &obj.anchors {
            let mp = mesh.locate(*a);
            for k in 0..3 {
                if mp.weights[k] > 1e-9 {
                    let i = mp.nodes[k];
                    if mesh.w[i] != 0.0 {
                        mesh.w[i] = 0.0;
                        anchors.push((i, mesh.x[i]));
                    }
                }
            }
        }
        mesh.prepare(h_s);
        let zone_r = PULL_ZONE_NODES * mesh.spacing[0].max(mesh.spacing[1]);
        for (g, spec) in grasps.iter_mut().zip(&obj.grasps) {
            g.zone = mesh
                .dist
                .iter()
                .filter(|c| c.structural && (mesh.w[c.i] > 0.0 || mesh.w[c.j] > 0.0))
                .filter_map(|c| {
                    let (di, dj) = (mesh.rest[c.i].dist(spec.at), mesh.rest[c.j].dist(spec.at));
                    if di.min(dj) > zone_r {
                        return None;
                    }
                    Some(if di < dj {
                        (c.i, c.j, c.rest)
                    } else {
                        (c.j, c.i, c.rest)
                    })
                })
                .collect();
        }
        let mut lra = Vec::new();
        let free: Vec<usize> = (0..mesh.x.len()).filter(|&i| mesh.w[i] > 0.0).collect();
        let attach = |at_rest: Point| -> Vec<(usize, f64)> {
            free.iter()
                .map(|&i| (i, mesh.rest[i].dist(at_rest)))
                .collect()
        };
        for (k, g) in obj.grasps.iter().enumerate() {
            lra.push(Attachment {
                grasp: Some(k),
                at: Point::ZERO,
                rest_at: g.at,
                nodes: attach(g.at),
            });
        }
        for a in &obj.anchors {
            lra.push(Attachment {
                grasp: None,
                at: obj.rest_to_image(*a),
                rest_at: *a,
                nodes: attach(*a),
            });
        }
        for g in &mut grasps {
            g.tugged = vec![false; mesh.x.len()];
            for c in mesh.dist.iter().filter(|c| c.structural) {
                let hi = g.held.iter().any(|h| h.0 == c.i);
                let hj = g.held.iter().any(|h| h.0 == c.j);
                if hi && !hj && mesh.w[c.j] > 0.0 {
                    g.rim.push((c.i, c.j, c.rest));
                } else if hj && !hi && mesh.w[c.i] > 0.0 {
                    g.rim.push((c.j, c.i, c.rest));
                }
            }
        }

        let mut arms = Vec::new();
        for name in ArmName::ALL {
            let spec = scenario.arm(name);
            let ee = match ee_start[arm_index(name)] {
                Some(p) => p,
                None => {
                    // Home of an arm that holds nothing: its base, inside the workspace box.
                    let [lo, hi] = spec.workspace_box_m(ws);
                    let b = spec.image_to_base(spec.base_px, ws.px_per_m);
                    // 1 mm inside its edges, or its middle when it is narrower than that
                    // (a workspace a pixel high); clamp panics when min > max
                    let inset = |k: usize| 1e-3_f64.min(0.25 * (hi[k] - lo[k]).max(0.0));
                    let c = [
                        b[0].clamp(lo[0] + inset(0), (hi[0] - inset(0)).max(lo[0] + inset(0))),
                        b[1].clamp(lo[1] + inset(1), (hi[1] - inset(1)).max(lo[1] + inset(1))),
                    ];
                    spec.base_to_image(c, ws.px_per_m)
                }
            };
            let arm = Arm::new(spec, ws, ee);
            if ee_start[arm_index(name)].is_some() {
                if !arm.in_workspace(ee) {
                    return Err(SimError::ArmOutsideWorkspace {
                        arm: name.as_str().to_string(),
                        at: ee,
                    });
                }
                if let Some(o) = scene
                    .user_obstacles()
                    .iter()
                    .find(|o| arm.collides(ee, std::slice::from_ref(&o.polygon)))
                {
                    return Err(SimError::ArmInCollision {
                        arm: name.as_str().to_string(),
                        at: ee,
                        obstacle: o.name.clone(),
                    });
                }
            }
            arms.push(arm);
        }

        let feedback: Vec<(String, MaterialPoint)> = obj
            .feedback
            .iter()
            .map(|f| (f.id.clone(), mesh.locate(f.at)))
            .collect();
        let mut bend_triples: Vec<[usize; 3]> = (1..feedback.len().saturating_sub(1))
            .map(|i| [i, i - 1, i + 1])
            .collect();
        if let Some(task) = &scenario.task {
            let idx = |id: &str| feedback.iter().position(|f| f.0 == id);
            for f in &task.features {
                if let FeatureSpec::Angle { vertex, a, b, .. } = f {
                    if let (Some(v), Some(a), Some(b)) = (idx(vertex), idx(a), idx(b)) {
                        let t = [v, a, b];
                        if !bend_triples
                            .iter()
                            .any(|x| x[0] == v && (x[1..] == [a, b] || x[1..] == [b, a]))
                        {
                            bend_triples.push(t);
                        }
                    }
                }
            }
        }

        let mut plant = Plant {
            scene,
            obstacles,
            user_polys,
            friction: mat.friction,
            velocity_keep_per_substep: velocity_keep_per_substep.exp(),
            table_decel_px_s2: mat.table_mu * GRAVITY_M_S2 * ws.px_per_m,
            pull_limit: mat.pull_limit(obj.kind),
            iterations: mat.iterations,
            h_ns,
            h_s,
            mesh,
            arms,
            grasps,
            anchors,
            lra,
            feedback,
            bend_triples,
            time_ns: 0,
            pending_ns: 0,
            camera: Camera::new(scenario.camera.clone(), Rng::derive(seed, CAMERA_STREAM)),
            estop: false,
            faults: Vec::new(),
            solved: Vec::new(),
            wrapped: Vec::new(),
            lra_at: Vec::new(),
            near: Vec::new(),
            taut_at: Vec::new(),
            section: Vec::new(),
            compression_weight: {
                let c = mat.compliances(obj.kind);
                if c.compression > 0.0 {
                    (c.stretch / c.compression).min(1.0)
                } else {
                    1.0
                }
            },
            overstretched: Vec::new(),
            pixels: None,
        };
        let f = (1.0 + plant.pull_limit) * (1.0 + plant.pull_limit);
        plant.taut_at = plant
            .mesh
            .dist
            .iter()
            .filter(|c| c.structural)
            .map(|c| (c.i, c.j, f * c.rest * c.rest))
            .collect();
        plant.section = plant.sections();
        plant.wrapped = vec![false; plant.mesh.x.len()];
        plant.solved = plant.mesh.x.clone();
        plant.capture_frame();
        Ok(plant)
    }

    /// Advances the simulation by `dt_s` seconds of sim time, in whole substeps (a remainder
    /// shorter than a substep is carried to the next call).
    ///
    /// Fails (and changes nothing) when `dt_s` is not finite or outside [0, [`MAX_STEP_S`]].
    pub fn step(&mut self, dt_s: f64) -> Result<(), SimError> {
        if !(dt_s.is_finite() && (0.0..=MAX_STEP_S).contains(&dt_s)) {
            return Err(SimError::BadStep(dt_s));
        }
        self.pending_ns += (dt_s * 1e9).round() as u64;
        while self.pending_ns >= self.h_ns {
            self.pending_ns -= self.h_ns;
            self.substep();
        }
        Ok(())
    }

    fn substep(&mut self) {
        let h = self.h_s;
        let now = self.time_ns + self.h_ns;
        // Arms.
        self.overstretched.clear();
        if !self.grasps.is_empty() {
            let x = &self.mesh.x;
            for (e, &(i, j, l2)) in self.taut_at.iter().enumerate() {
                if x[i].dist_sq(x[j]) > l2 {
                    self.overstretched.push(e);
                }
            }
        }
        for g in 0..self.grasps.len() {
            let near = self.zone_pull(g);
            let pull = match (near, self.tension_direction(g)) {
                (Some(a), Some(b)) => (a + b).normalized(),
                (a, b) => a.or(b),
            };
            let a = self.grasps[g].arm;
            self.step_arm(a, now, pull);
        }
        for a in 0..self.arms.len() {
            if !self.grasps.iter().any(|g| g.arm == a) {
                self.step_arm(a, now, None);
            }
        }
        // Prediction.
        let m = &mut self.mesh;
        m.prev.copy_from_slice(&m.x);
        let keep = self.velocity_keep_per_substep;
        let dv_table = self.table_decel_px_s2 * h;
        for i in 0..m.x.len() {
            if m.w[i] == 0.0 {
                continue;
            }
            let mut v = m.v[i] * keep;
            let s = v.norm_sq().sqrt();
            v = if s > dv_table {
                v * ((s - dv_table) / s)
            } else {
                Point::ZERO
            };
            m.v[i] = v;
            m.x[i] += v * h;
        }
        for g in &self.grasps {
            let arm = &self.arms[g.arm];
            for &(i, off) in &g.held {
                m.x[i] = arm.ee + off;
                m.v[i] = arm.vel;
            }
        }
        for &(i, p) in &self.anchors {
            m.x[i] = p;
            m.v[i] = Point::ZERO;
        }
        // Attachment holds and their radius scales (see [`Attachment`]).
        self.lra_at.clear();
        for a in &self.lra {
            let p = match a.grasp {
                Some(g) => self.arms[self.grasps[g].arm].ee,
                None => a.at,
            };
            self.lra_at.push((p, 1.0));
        }
        for a in 0..self.lra.len() {
            let mut scale: f64 = 1.0;
            for b in 0..self.lra.len() {
                let rest = self.lra[a].rest_at.dist(self.lra[b].rest_at);
                if b != a && rest > MIN_HOLD_SEPARATION_PX {
                    scale = scale.max(self.lra_at[a].0.dist(self.lra_at[b].0) / rest);
                }
            }
            self.lra_at[a].1 = scale;
        }
        // Constraint iterations, each followed by contact (friction on the last one only).
        self.wrapped.fill(false);
        for g in &mut self.grasps {
            g.tugged.fill(false);
        }
        for it in 0..self.iterations {
            m.solve(h);
            // Every hold is a combination of particles, so the box holds the straight lines
            // from the holds to the nodes, and the long-range attachments move particles only
            // towards a hold: the box stays valid for the contact passes below.
            let bb = contact::broadphase_box(m);
            self.obstacles.near(&bb, &mut self.near);
            for (a, &(p, scale)) in self.lra.iter().zip(&self.lra_at) {
                for &(i, r) in &a.nodes {
                    let r = r * scale;
                    let d = m.x[i] - p;
                    let d2 = d.norm_sq();
                    if d2 <= r * r {
                        continue;
                    }
                    if !self
                        .obstacles
                        .blocks(&self.near, p, m.x[i], LRA_SIGHT_MARGIN_PX)
                    {
                        m.x[i] = p + d * (r / d2.sqrt());
                        if let Some(g) = a.grasp {
                            self.grasps[g].tugged[i] = true;
                        }
                    }
                }
            }
            let last = it + 1 == self.iterations;
            if last {
                self.solved.copy_from_slice(&m.x);
            }
            contact::project_edges(m, &self.obstacles, &bb, &mut self.wrapped);
            let mu = if last { self.friction } else { 0.0 };
            contact::project_particles(m, &self.obstacles, mu, &bb, &self.solved, &self.wrapped);
        }
        for i in 0..m.x.len() {
            if m.w[i] > 0.0 {
                m.v[i] = (m.x[i] - m.prev[i]) / h;
            }
        }
        self.time_ns = now;
        if self.time_ns >= self.camera.next_frame_ns() {
            self.capture_frame();
        }
    }

    fn step_arm(&mut self, a: usize, now: u64, pull: Option<Point>) {
        if let Some(code) = self.arms[a].substep(now, self.h_s, pull, &self.user_polys) {
            self.faults.push(FaultEvent {
                t_ns: now,
                arm: self.arms[a].name,
                code,
            });
        }
    }

    /// The strain of a structural edge, compressed edges weighted by `compression_weight`
    /// (they push with their own, softer compliance), and its direction from `a` to `b`.
    fn edge_strain(&self, a: usize, b: usize, rest: f64) -> (f64, Option<Point>) {
        let e = self.mesh.x[b] - self.mesh.x[a];
        let s = e.norm_sq().sqrt() / rest - 1.0;
        let s = if s > 0.0 {
            s
        } else {
            s * self.compression_weight
        };
        (s, e.normalized())
    }

    /// Direction (unit, image) in which the material near grasp `g` pulls it, when that pull
    /// is beyond the pull limit; `None` otherwise.
    ///
    /// * A material slack in compression (`compression_weight` below
    ///   [`COMPRESSION_CARRYING_WEIGHT`]: cloth) carries load only along taut lines: any
    ///   zone edge stretched beyond `pull_limit` is a pull, in the direction of the
    ///   stretched edges from the held nodes to their free neighbours.
    /// * A material that carries compression (a strip, a cable, a pad) carries bending
    ///   moments: its outer fibres stretch as much as its inner ones compress, and a bend
    ///   next to the grasp is no pull. The pull is then the net one, F = Σ sₑ uₑ over the zone's edges (strain sₑ,
    ///   compressed edges weighted by `compression_weight`, direction uₑ away from the
    ///   grasp), and it is beyond the limit when the zone's edges that point along F are
    ///   stretched along it beyond the limit on average: Σ sₑ (uₑ·F̂)⁺ > `pull_limit`·Σ (uₑ·F̂)⁺.
    fn zone_pull(&self, g: usize) -> Option<Point> {
        let zone = &self.grasps[g].zone;
        if self.compression_weight < COMPRESSION_CARRYING_WEIGHT {
            let taut = zone
                .iter()
                .any(|&(near, far, rest)| self.edge_strain(near, far, rest).0 > self.pull_limit);
            return if taut { self.rim_direction(g) } else { None };
        }
        let mut f = Point::ZERO;
        for &(near, far, rest) in zone {
            if let (s, Some(u)) = self.edge_strain(near, far, rest) {
                f += u * s;
            }
        }
        let d = f.normalized()?;
        let (mut pull, mut along) = (0.0, 0.0);
        for &(near, far, rest) in zone {
            if let (s, Some(u)) = self.edge_strain(near, far, rest) {
                let c = u.dot(d).max(0.0);
                pull += s * c;
                along += c;
            }
        }
        (along > 0.0 && pull > self.pull_limit * along).then_some(d)
    }

    /// Direction (unit, image) of the stretched edges from grasp `g`'s held nodes to their
    /// free neighbours, weighted by their strain; `None` when none is stretched.
    fn rim_direction(&self, g: usize) -> Option<Point> {
        let mut d = Point::ZERO;
        for &(held, free, rest) in &self.grasps[g].rim {
            if let (s, Some(u)) = self.edge_strain(held, free, rest) {
                if s > 0.0 {
                    d += u * s;
                }
            }
        }
        d.normalized()
    }

    /// The cross-section of every structural edge (see `section`): for an edge along the
    /// length, the edges of the same column in the rows around it; across, the same row in
    /// the columns around it; a chain's segment alone.
    fn sections(&self) -> Vec<Vec<(usize, usize, f64)>> {
        let m = &self.mesh;
        let nx = m.nx;
        let rest = |i: usize, j: usize| m.rest[i].dist(m.rest[j]);
        self.taut_at
            .iter()
            .map(|&(a, b, _)| {
                let (lo, hi) = (a.min(b), a.max(b));
                let (ci, cj) = (lo % nx, lo / nx);
                if m.ny == 1 {
                    return vec![(lo, hi, rest(lo, hi))];
                }
                let along = hi == lo + 1;
                let k = PULL_SECTION_NODES;
                if along {
                    (cj.saturating_sub(k)..=(cj + k).min(m.ny - 1))
                        .map(|r| {
                            (
                                r * nx + ci,
                                r * nx + ci + 1,
                                rest(r * nx + ci, r * nx + ci + 1),
                            )
                        })
                        .collect()
                } else {
                    (ci.saturating_sub(k)..=(ci + k).min(nx - 1))
                        .map(|c| {
                            (
                                cj * nx + c,
                                (cj + 1) * nx + c,
                                rest(cj * nx + c, (cj + 1) * nx + c),
                            )
                        })
                        .collect()
                }
            })
            .collect()
    }

    /// Direction (unit, image) in which material hanging on grasp `g` pulls it from afar:
    /// towards the edges stretched beyond the pull limit at a node the grasp's long-range
    /// attachment pulled, weighted by their excess strain. `None` when there is none.
    fn tension_direction(&self, g: usize) -> Option<Point> {
        if self.overstretched.is_empty() {
            return None;
        }
        let x = &self.mesh.x;
        let grasp = &self.grasps[g];
        let ee = self.arms[grasp.arm].ee;
        let mut d = Point::ZERO;
        for &e in &self.overstretched {
            let (i, j, l2) = self.taut_at[e];
            if !(grasp.tugged[i] || grasp.tugged[j]) {
                continue;
            }
            // Tension, not bending: the net force across the section (compressed edges
            // pushing with their own compliance) beyond the force of the whole section
            // stretched to the limit.
            let sec = &self.section[e];
            let mean = sec
                .iter()
                .map(|&(a, b, rest)| self.edge_strain(a, b, rest).0)
                .sum::<f64>()
                / sec.len() as f64;
            if mean <= self.pull_limit {
                continue;
            }
            let excess = (x[i].dist_sq(x[j]) / l2).sqrt() - 1.0;
            if let Some(u) = (x[i].lerp(x[j], 0.5) - ee).normalized() {
                d += u * excess;
            }
        }
        d.normalized()
    }

    fn capture_frame(&mut self) {
        let ee = self
            .arms
            .iter()
            .map(|a| EePixel {
                arm: a.name,
                px: a.ee,
            })
            .collect();
        self.camera
            .capture(self.time_ns, &self.mesh, &self.feedback, ee);
        self.render_frame();
    }

    /// Renders the frame just captured, when the rendered camera is on.
    fn render_frame(&mut self) {
        let Some((renderer, image)) = self.pixels.as_mut() else {
            return;
        };
        let ee: Vec<(ArmName, Point)> = self.arms.iter().map(|a| (a.name, a.ee)).collect();
        let view = crate::pixels::View {
            particles: &self.mesh.x,
            rest: &self.mesh.rest,
            triangles: &self.mesh.triangles,
            chain_radius: self.mesh.radius,
            ee: &ee,
        };
        let seq = self.camera.last.as_ref().map_or(0, |o| o.seq);
        *image = Some(renderer.render(seq, self.time_ns, &view));
    }

    /// The plant with its rendered camera on: from now on every camera frame is also drawn by
    /// `renderer` ([`Plant::image`]), the current one at once.
    pub fn with_pixels(mut self, renderer: crate::pixels::Renderer) -> Plant {
        self.pixels = Some((renderer, None));
        self.render_frame();
        self
    }

    /// The latest rendered camera image (the frame of [`Plant::observe`]); `None` when the
    /// rendered camera is off.
    pub fn image(&self) -> Option<&CameraImage> {
        self.pixels.as_ref().and_then(|p| p.1.as_ref())
    }

    /// Takes a velocity command for `arm` now. A rejected command changes nothing and is
    /// counted in the arm's state.
    pub fn command(&mut self, arm: ArmName, cmd: ArmCommand) -> Result<(), RejectReason> {
        let now = self.time_ns;
        self.arms[arm_index(arm)].command(now, cmd)
    }

    /// The latest camera frame.
    pub fn observe(&self) -> Observation {
        self.camera
            .last
            .clone()
            .expect("a frame is captured when the plant is made")
    }

    /// The ground truth now.
    pub fn truth(&self) -> Truth {
        let m = &self.mesh;
        let names = |k: usize| self.scene.obstacles()[k].name.clone();
        let (d, k) = contact::object_distance(m, &self.obstacles);
        let stretch = m.element_stretch();
        let max_strain = stretch.iter().copied().fold(1.0, f64::max) - 1.0;
        let fb: Vec<Point> = self.feedback.iter().map(|f| f.1.position(&m.x)).collect();
        let bend_deg = self
            .bend_triples
            .iter()
            .map(|&[v, a, b]| {
                let (u, w) = (fb[a] - fb[v], fb[b] - fb[v]);
                BendAngle {
                    vertex: self.feedback[v].0.clone(),
                    a: self.feedback[a].0.clone(),
                    b: self.feedback[b].0.clone(),
                    deg: u.cross(w).abs().atan2(u.dot(w)).to_degrees(),
                }
            })
            .collect();
        Truth {
            stamp_ns: self.time_ns,
            feedback: self
                .feedback
                .iter()
                .zip(&fb)
                .map(|(f, &p)| TruthPoint {
                    id: f.0.clone(),
                    px: p,
                })
                .collect(),
            ee: self
                .arms
                .iter()
                .map(|a| ArmPoint {
                    arm: a.name,
                    px: a.ee,
                })
                .collect(),
            particles: m.x.clone(),
            element_stretch: stretch,
            max_strain,
            in_contact: d <= CONTACT_TOLERANCE_PX,
            do_obstacle_px: d,
            do_nearest_obstacle: names(k),
            max_penetration_px: contact::max_penetration(m, &self.obstacles),
            max_edge_penetration_px: contact::max_edge_penetration(m, &self.obstacles),
            ee_obstacle: self
                .arms
                .iter()
                .map(|a| {
                    let (d, k) = self.scene.clearance(a.ee);
                    EeClearance {
                        arm: a.name,
                        px: d,
                        obstacle: names(k),
                    }
                })
                .collect(),
            bend_deg,
        }
    }

    /// The state of one arm.
    pub fn arm_state(&self, arm: ArmName) -> ArmState {
        self.arms[arm_index(arm)].state()
    }

    /// Both arms' states, left first.
    pub fn arm_states(&self) -> Vec<ArmState> {
        self.arms.iter().map(Arm::state).collect()
    }

    /// Clears a fault of `arm` (it becomes Operational, at rest). No-op when not faulted;
    /// fails while the e-stop is engaged.
    pub fn clear_fault(&mut self, arm: ArmName) -> Result<(), SimError> {
        if self.estop {
            return Err(SimError::EStopEngaged);
        }
        self.arms[arm_index(arm)].clear_fault(self.time_ns);
        Ok(())
    }

    /// Idle → Operational (after an e-stop release). Fails while the e-stop is engaged or
    /// the arm is faulted.
    pub fn enable(&mut self, arm: ArmName) -> Result<(), SimError> {
        if self.estop {
            return Err(SimError::EStopEngaged);
        }
        let a = &mut self.arms[arm_index(arm)];
        if let ArmMode::Fault(code) = a.mode {
            return Err(SimError::Faulted {
                arm: arm.as_str().to_string(),
                code,
            });
        }
        a.enable(self.time_ns);
        Ok(())
    }

    /// Operational → Idle: the arm stops at once.
    pub fn disable(&mut self, arm: ArmName) {
        self.arms[arm_index(arm)].disable();
    }

    /// Engages (both arms stop at once, commands are rejected) or releases (arms become
    /// Idle) the e-stop.
    pub fn set_estop(&mut self, engaged: bool) {
        self.estop = engaged;
        for a in &mut self.arms {
            a.set_estop(engaged);
        }
    }

    /// Whether the e-stop is engaged.
    pub fn estop(&self) -> bool {
        self.estop
    }

    /// Sim time, ns.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// Sim time, s.
    pub fn time_s(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// The substep, s.
    pub fn substep_s(&self) -> f64 {
        self.h_s
    }

    /// Faults so far, in order.
    pub fn faults(&self) -> &[FaultEvent] {
        &self.faults
    }

    /// The scene (obstacles and walls).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The object's kind.
    pub fn kind(&self) -> ObjectKind {
        self.mesh.kind
    }

    /// Current particle positions, px.
    pub fn particles(&self) -> &[Point] {
        &self.mesh.x
    }

    /// Particle positions in the object's rest frame (material coordinates), px.
    pub fn rest_frame(&self) -> &[Point] {
        &self.mesh.rest
    }

    /// Half the thickness of a chain, px (0 for a grid).
    pub fn chain_radius(&self) -> f64 {
        self.mesh.radius
    }

    /// The mesh triangles (node indices; empty for a chain).
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.mesh.triangles
    }

    /// Whether the object is a chain (cable, or a one-row strip).
    pub fn is_chain(&self) -> bool {
        self.mesh.is_chain()
    }

    /// Grid size in nodes `[along, across]`.
    pub fn resolution(&self) -> [usize; 2] {
        [self.mesh.nx, self.mesh.ny]
    }
}
