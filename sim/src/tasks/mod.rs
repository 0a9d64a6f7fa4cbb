//! Random closed-loop task scenarios (`dom gen task`), feasible by construction.
//!
//! [`generate`] draws a task of a [`Family`] from a seed with [`dom_proto::Rng`]: the same
//! family and seed give the same scenario on every machine. A generated scenario carries the
//! scene, the object (kind, size, pose, grasps, feedback points and, only where a family
//! needs it, material physics) and the task with its constraints; it never carries
//! `[planner]` or `[control]` sections ([`to_toml`] leaves them out): the algorithm derives
//! its own parameters from the scene.
//!
//! Every draw is checked by [`check_feasible`] (with a generator margin on the clearances,
//! see [`feasible`]) and drawn again, up to [`MAX_ATTEMPTS`] times, when a check fails; the
//! draws of one seed follow one random stream, so the retries are deterministic too.
//!
//! The families:
//! * [`Family::SheetDetour`] — one arm drags a sheet (one or two feedback points) round
//!   convex, non-convex and rotated obstacles standing on the straight line to the target;
//!   some gaps between them are too narrow for c₁.
//! * [`Family::DualGap`] — two arms lead a sheet wider than the one gap of a barrier; the
//!   grasps are at the leading edge or on the sides; the barrier is placed and angled at
//!   random.
//! * [`Family::CableSlot`] — one arm pushes a stiff cable's head into a slot of random
//!   position, width and opening direction, open through or closed at the back, with or
//!   without blockers on the way.
//! * [`Family::StripBend`] — two arms bend a foam strip to an angle target while carrying
//!   its vertex into a three-walled box whose opening faces any side.
//! * [`Family::Pose`] — two arms move a sheet to two or three point targets that need a
//!   rotation of 5° to 30°, on an open table or through a barrier's gap.
//! * [`Family::Clutter`] — a sheet, rotated at the start, among 3–8 small obstacles of mixed
//!   shapes, with one or two arms.

mod cable_slot;
mod clutter;
pub mod corridor;
mod dual_gap;
pub mod feasible;
mod pose;
mod shapes;
mod sheet_detour;
mod strip_bend;
#[cfg(test)]
mod tests;

pub use feasible::{check_feasible, check_feasible_with_margin, Infeasible, ReachPhase};

use dom_proto::scenario::{
    ArmName, Constraints, FeatureSpec, FeedbackSpec, GraspSpec, MaterialSpec, ObjectKind,
    ObjectSpec, ObstacleSpec, TaskSpec, Workspace,
};
use dom_proto::{Point, Polygon, Rng, Scenario};

/// Draws made for one seed before [`generate`] gives up.
pub const MAX_ATTEMPTS: usize = 300;

/// RNG stream of the task generator (each family offsets it by its index).
pub const TASK_RNG_STREAM: u64 = 0x5441_534b; // "TASK"

/// Extra clearance the generator asks of every clearance check beyond the scenario's own
/// thresholds, px, so that generated tasks are not only just feasible.
pub const GEN_MARGIN_PX: f64 = 8.0;

/// A family of generated tasks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Family {
    SheetDetour,
    DualGap,
    CableSlot,
    StripBend,
    Pose,
    Clutter,
}

impl Family {
    /// Every family, in the order of the suite's table.
    pub const ALL: [Family; 6] = [
        Family::SheetDetour,
        Family::DualGap,
        Family::CableSlot,
        Family::StripBend,
        Family::Pose,
        Family::Clutter,
    ];
    /// The name used on the command line and in scenario names (`sheet-detour`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            Family::SheetDetour => "sheet-detour",
            Family::DualGap => "dual-gap",
            Family::CableSlot => "cable-slot",
            Family::StripBend => "strip-bend",
            Family::Pose => "pose",
            Family::Clutter => "clutter",
        }
    }
    fn index(self) -> u64 {
        Family::ALL.iter().position(|f| *f == self).unwrap_or(0) as u64
    }
}

impl std::fmt::Display for Family {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Family {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Family::ALL
            .iter()
            .copied()
            .find(|f| f.as_str() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Family::ALL.iter().map(|f| f.as_str()).collect();
                format!(
                    "unknown task family `{s}`, expected one of {}",
                    names.join(", ")
                )
            })
    }
}

/// Why no task was generated.
#[derive(Debug, thiserror::Error)]
pub enum TaskGenError {
    /// Every draw failed a check; `last` is the check the last draw failed.
    #[error("no feasible {family} task for seed {seed} in {attempts} draws; the last draw failed: {last}")]
    Exhausted {
        family: Family,
        seed: u64,
        attempts: usize,
        last: Infeasible,
    },
}

/// One draw of a family, before the checks.
pub(crate) struct Draft {
    pub scenario: Scenario,
    /// Generator margin for this draw's clearance checks, px (see [`GEN_MARGIN_PX`]).
    pub margin_px: f64,
}

/// A draw that a family threw away itself, with the reason (becomes
/// [`Infeasible::Draw`] when it is the last one).
pub(crate) type DrawResult = Result<Draft, &'static str>;

/// A feasible task of `family` for `seed`, named `<family>-s<seed>`.
///
/// Deterministic: equal arguments give equal scenarios. Fails with
/// [`TaskGenError::Exhausted`] (naming the last failed check) when [`MAX_ATTEMPTS`] draws
/// all fail [`check_feasible_with_margin`].
pub fn generate(family: Family, seed: u64) -> Result<Scenario, TaskGenError> {
    let mut rng = Rng::derive(seed, TASK_RNG_STREAM + family.index());
    let mut last = Infeasible::Draw("no draw made");
    for _ in 0..MAX_ATTEMPTS {
        let draft = match family {
            Family::SheetDetour => sheet_detour::draw(&mut rng),
            Family::DualGap => dual_gap::draw(&mut rng),
            Family::CableSlot => cable_slot::draw(&mut rng),
            Family::StripBend => strip_bend::draw(&mut rng),
            Family::Pose => pose::draw(&mut rng),
            Family::Clutter => clutter::draw(&mut rng),
        };
        let mut d = match draft {
            Ok(d) => d,
            Err(why) => {
                last = Infeasible::Draw(why);
                continue;
            }
        };
        d.scenario.name = format!("{family}-s{seed}");
        match check_feasible_with_margin(&d.scenario, d.margin_px) {
            Ok(()) => return Ok(d.scenario),
            Err(e) => last = e,
        }
    }
    Err(TaskGenError::Exhausted {
        family,
        seed,
        attempts: MAX_ATTEMPTS,
        last,
    })
}

/// The scenario as TOML without the algorithm's sections: `[planner]` and `[control]` are
/// always left out; `[run]`, `[camera]` and `[[arms]]` when they hold the defaults, and so
/// are empty lists and material values equal to the defaults. The sections come in the
/// order name, description, workspace, obstacles, object, task, constraints.
pub fn to_toml(s: &Scenario) -> String {
    let Ok(mut table) = toml::Table::try_from(s) else {
        // a Scenario always serialises (its to_toml_string relies on it too)
        return s.to_toml_string();
    };
    for key in ["planner", "control"] {
        table.remove(key);
    }
    if s.run == Default::default() {
        table.remove("run");
    }
    if s.camera == Default::default() {
        table.remove("camera");
    }
    if let Some(toml::Value::Table(obj)) = table.get_mut("object") {
        let default_material = toml::Table::try_from(MaterialSpec::default()).unwrap_or_default();
        if let Some(toml::Value::Table(m)) = obj.get_mut("material") {
            m.retain(|k, v| default_material.get(k) != Some(v));
        }
    }
    drop_empty(&mut table);
    let mut out = String::new();
    for key in ["name", "description"] {
        if let Some(v) = table.remove(key) {
            let mut one = toml::Table::new();
            one.insert(key.into(), v);
            out += &toml::to_string(&one).unwrap_or_default();
        }
    }
    let order = ["workspace", "obstacles", "object", "task", "constraints"];
    let rest: Vec<String> = table
        .keys()
        .filter(|k| !order.contains(&k.as_str()))
        .cloned()
        .collect();
    for key in order.iter().map(|k| k.to_string()).chain(rest) {
        if let Some(v) = table.remove(&key) {
            let mut one = toml::Table::new();
            one.insert(key, v);
            out.push('\n');
            out += &toml::to_string(&one).unwrap_or_default();
        }
    }
    out
}

/// Removes empty arrays and (then) empty tables, at every depth.
fn drop_empty(t: &mut toml::Table) {
    for (_, v) in t.iter_mut() {
        match v {
            toml::Value::Table(sub) => drop_empty(sub),
            toml::Value::Array(items) => {
                for item in items.iter_mut() {
                    if let toml::Value::Table(sub) = item {
                        drop_empty(sub);
                    }
                }
            }
            _ => {}
        }
    }
    t.retain(|_, v| match v {
        toml::Value::Array(a) => !a.is_empty(),
        toml::Value::Table(sub) => !sub.is_empty(),
        _ => true,
    });
}

/// A generated task file: a comment header naming the family and seed (and why a family
/// sets a material value), then [`to_toml`].
pub fn task_file(family: Family, seed: u64, s: &Scenario) -> String {
    let why = match family {
        Family::CableSlot => "\n# object.material.bend_compliance: a cable pushed into a port keeps its shape over the length\n# behind its head (at the string-like default the head folds back under table friction).\n# constraints.do_obstacle_px: a port is entered closer to its jaws than the default c1.",
        Family::Pose => "\n# object.material.compression_compliance: a rigid pose needs a sheet that keeps its shape when\n# dragged (a pad); a cloth's free flaps crumple under table friction.",
        _ => "",
    };
    format!(
        "# Generated by `dom gen task --family {family} --seed {seed}`: feasible by construction\n# (dom_sim::tasks::check_feasible). {}{why}\n{}",
        s.description,
        to_toml(s)
    )
}

// ---- helpers shared by the families ----

/// `v` (> 0) rounded to two significant digits, as a material value is written.
pub(crate) fn two_digits(v: f64) -> f64 {
    let scale = 10f64.powi(v.log10().floor() as i32 - 1);
    (v / scale).round() * scale
}

/// `v` rounded to 0.1 px (generated files stay readable and round-trip exactly).
pub(crate) fn r1(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}

pub(crate) fn rp(p: Point) -> Point {
    Point::new(r1(p.x), r1(p.y))
}

/// A workspace of a width and height drawn in the given ranges, rounded to 10 px.
pub(crate) fn workspace(rng: &mut Rng, w: (f64, f64), h: (f64, f64)) -> Workspace {
    Workspace {
        width: (rng.range(w.0, w.1) / 10.0).round() * 10.0,
        height: (rng.range(h.0, h.1) / 10.0).round() * 10.0,
        px_per_m: 1000.0,
    }
}

/// An object of `kind` and `size` whose rest-shape centre sits at `centre`, rotated by
/// `rotation_deg`, with no grasps or feedback points yet.
pub(crate) fn object_at(
    kind: ObjectKind,
    size: [f64; 2],
    centre: Point,
    rotation_deg: f64,
) -> ObjectSpec {
    let size = [r1(size[0]), r1(size[1])];
    let rotation_deg = r1(rotation_deg);
    let half = Point::new(size[0] / 2.0, size[1] / 2.0);
    ObjectSpec {
        kind,
        origin: rp(centre - half.rotated(rotation_deg.to_radians())),
        size,
        rotation_deg,
        grasps: Vec::new(),
        feedback: Vec::new(),
        anchors: Vec::new(),
        material: MaterialSpec::default(),
    }
}

pub(crate) fn grasp(arm: ArmName, at: Point) -> GraspSpec {
    GraspSpec { arm, at: rp(at) }
}

pub(crate) fn feedback(id: &str, at: Point) -> FeedbackSpec {
    FeedbackSpec {
        id: id.to_string(),
        at: rp(at),
    }
}

pub(crate) fn point_target(id: &str, target: Point) -> FeatureSpec {
    FeatureSpec::Point {
        point: id.to_string(),
        target: rp(target),
    }
}

pub(crate) fn obstacle(
    name: impl Into<String>,
    vertices: Vec<Point>,
) -> Result<ObstacleSpec, &'static str> {
    let polygon = Polygon::new(vertices.into_iter().map(rp).collect())
        .map_err(|_| "an obstacle polygon came out degenerate")?;
    Ok(ObstacleSpec {
        name: name.into(),
        polygon,
    })
}

/// A closed-loop scenario with default run, camera and arm sections.
pub(crate) fn scenario(
    description: String,
    workspace: Workspace,
    obstacles: Vec<ObstacleSpec>,
    object: ObjectSpec,
    task: TaskSpec,
    constraints: Constraints,
) -> Scenario {
    Scenario {
        name: "generated".into(),
        description,
        workspace,
        obstacles,
        start: None,
        goal: None,
        object: Some(object),
        task: Some(task),
        constraints,
        planner: Default::default(),
        control: Default::default(),
        run: Default::default(),
        camera: Default::default(),
        arms: Vec::new(),
    }
}

/// The image position of a rest-frame point after the rigid move that rotates the object by
/// `rot` radians about its rest centre and puts that centre at `centre`.
pub(crate) fn moved(obj: &ObjectSpec, at: Point, centre: Point, rot: f64) -> Point {
    let c_rest = Point::new(obj.size[0] / 2.0, obj.size[1] / 2.0);
    centre + (at - c_rest).rotated(obj.rotation_deg.to_radians() + rot)
}

/// A unit vector at `deg` degrees in the image frame.
pub(crate) fn dir(deg: f64) -> Point {
    Point::new(1.0, 0.0).rotated(deg.to_radians())
}

/// Uniform choice of one of `n` cases.
pub(crate) fn pick(rng: &mut Rng, n: u64) -> u64 {
    rng.below(n)
}

/// A random sign.
pub(crate) fn sign(rng: &mut Rng) -> f64 {
    if rng.chance(0.5) {
        1.0
    } else {
        -1.0
    }
}
