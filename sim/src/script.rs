//! Scripted arm motion: a TOML "moves" file of timed waypoints per arm, driven by a
//! P-controller in velocity (no regulation, no feedback from the object).
//!
//! ```toml
//! duration_s = 8.0      # optional: default the last waypoint time + 1 s
//! gain_per_s = 5.0      # optional: P gain on the position error, 1/s
//! rate_hz = 25.0        # optional: command rate; default the scenario's control.rate_hz
//! [[left]]
//! t_s = 1.0             # reach this waypoint at 1 s (linear reference from the previous one)
//! by_px = [0, -25]      # relative to the previous waypoint (or the start)
//! [[left]]
//! t_s = 7.0
//! at_px = [530, 215]    # absolute image position
//! ```
//!
//! The reference moves linearly in time from one waypoint to the next (from the start
//! position at t = 0 to the first); the command is the reference's velocity plus
//! `gain_per_s` × (reference − end-effector), capped at 95 % of the arm's speed limit and
//! turned into the arm's base frame (m/s).

use crate::arm::{ArmCommand, ArmState};
use crate::camera::Observation;
use crate::plant::{FaultEvent, Plant, Truth};
use crate::SimError;
use dom_proto::geom::Point;
use dom_proto::scenario::{ArmName, ObjectKind};
use dom_proto::{Obstacle, Scenario};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Fraction of an arm's speed limit the script's commands stay under.
pub const SCRIPT_SPEED_FRACTION: f64 = 0.95;
/// Default P gain, 1/s.
pub const DEFAULT_GAIN_PER_S: f64 = 5.0;
/// Time added after the last waypoint when `duration_s` is absent, s.
pub const DEFAULT_SETTLE_S: f64 = 1.0;
/// Longest scripted run accepted, s.
pub const MAX_SCRIPT_S: f64 = 3600.0;

/// One waypoint: reach `at_px` (absolute) or `by_px` (relative to the previous waypoint) at
/// `t_s`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Time the waypoint is reached, s (strictly increasing per arm).
    pub t_s: f64,
    /// Absolute image position, px.
    #[serde(default)]
    pub at_px: Option<Point>,
    /// Displacement from the previous waypoint (or the start), px.
    #[serde(default)]
    pub by_px: Option<Point>,
}

/// A moves file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovesFile {
    /// Length of the run, s; default the last waypoint + 1 s.
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// P gain on the position error, 1/s.
    #[serde(default = "default_gain")]
    pub gain_per_s: f64,
    /// Command rate, Hz; default the scenario's `control.rate_hz`.
    #[serde(default)]
    pub rate_hz: Option<f64>,
    #[serde(default)]
    pub left: Vec<Waypoint>,
    #[serde(default)]
    pub right: Vec<Waypoint>,
}

fn default_gain() -> f64 {
    DEFAULT_GAIN_PER_S
}

/// Why a moves file or a scripted run failed.
#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    #[error("cannot read moves file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("moves file: {0}")]
    Parse(String),
    /// A value with the right type that is not acceptable.
    #[error("moves key `{key}`: got {value}, expected {expected}")]
    Invalid {
        key: String,
        value: String,
        expected: String,
    },
    #[error(transparent)]
    Sim(#[from] SimError),
}

fn invalid(key: String, value: impl std::fmt::Display, expected: &str) -> ScriptError {
    ScriptError::Invalid {
        key,
        value: value.to_string(),
        expected: expected.to_string(),
    }
}

impl MovesFile {
    /// Parses and validates a moves file.
    pub fn from_toml_str(text: &str) -> Result<MovesFile, ScriptError> {
        let m: MovesFile =
            toml::from_str(text).map_err(|e| ScriptError::Parse(e.message().to_string()))?;
        m.validate()?;
        Ok(m)
    }

    /// Reads, parses and validates a moves file.
    pub fn load(path: impl AsRef<Path>) -> Result<MovesFile, ScriptError> {
        let p = path.as_ref();
        let text = std::fs::read_to_string(p).map_err(|source| ScriptError::Io {
            path: p.display().to_string(),
            source,
        })?;
        MovesFile::from_toml_str(&text)
    }

    /// Checks times, gains and waypoints.
    pub fn validate(&self) -> Result<(), ScriptError> {
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && d > 0.0 && d <= MAX_SCRIPT_S) {
                return Err(invalid("duration_s".into(), d, "a duration in (0, 3600] s"));
            }
        }
        if !(self.gain_per_s.is_finite() && self.gain_per_s >= 0.0) {
            return Err(invalid("gain_per_s".into(), self.gain_per_s, "a gain ≥ 0"));
        }
        if let Some(r) = self.rate_hz {
            if !(r.is_finite() && r > 0.0) {
                return Err(invalid("rate_hz".into(), r, "a positive rate"));
            }
        }
        for (name, wps) in [("left", &self.left), ("right", &self.right)] {
            let mut last = 0.0;
            for (i, w) in wps.iter().enumerate() {
                let key = format!("{name}[{i}]");
                let first_at_zero = i == 0 && w.t_s == 0.0;
                let in_order = w.t_s.is_finite() && w.t_s > last && w.t_s <= MAX_SCRIPT_S;
                if !(first_at_zero || in_order) {
                    return Err(invalid(
                        format!("{key}.t_s"),
                        w.t_s,
                        "a time after the previous waypoint's, in s",
                    ));
                }
                last = w.t_s;
                match (w.at_px, w.by_px) {
                    (Some(p), None) | (None, Some(p)) if p.is_finite() => {}
                    (Some(_), Some(_)) => {
                        return Err(invalid(key, "both at_px and by_px", "exactly one of them"))
                    }
                    (None, None) => {
                        return Err(invalid(
                            key,
                            "neither at_px nor by_px",
                            "exactly one of them",
                        ))
                    }
                    _ => return Err(invalid(key, "a non-finite point", "finite coordinates")),
                }
            }
        }
        Ok(())
    }

    fn waypoints(&self, arm: ArmName) -> &[Waypoint] {
        match arm {
            ArmName::Left => &self.left,
            ArmName::Right => &self.right,
        }
    }

    fn end_time(&self) -> f64 {
        self.duration_s.unwrap_or_else(|| {
            self.left
                .iter()
                .chain(&self.right)
                .map(|w| w.t_s)
                .fold(0.0, f64::max)
                + DEFAULT_SETTLE_S
        })
    }
}

/// An arm's reference: absolute (time, position) knots.
fn knots(start: Point, wps: &[Waypoint]) -> Vec<(f64, Point)> {
    let mut k = vec![(0.0, start)];
    let mut at = start;
    for w in wps {
        at = match (w.at_px, w.by_px) {
            (Some(p), _) => p,
            (None, Some(d)) => at + d,
            (None, None) => at,
        };
        k.push((w.t_s, at));
    }
    k
}

/// Reference position and velocity at `t`.
fn reference(k: &[(f64, Point)], t: f64) -> (Point, Point) {
    for w in k.windows(2) {
        let ((t0, p0), (t1, p1)) = (w[0], w[1]);
        if t < t1 {
            if t1 - t0 <= 0.0 {
                return (p1, Point::ZERO);
            }
            let s = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
            return (p0.lerp(p1, s), (p1 - p0) / (t1 - t0));
        }
    }
    (k.last().map(|x| x.1).unwrap_or_default(), Point::ZERO)
}

/// One recorded instant of a scripted run (at each command tick).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunFrame {
    /// Sim time, s.
    pub t_s: f64,
    /// The latest camera frame.
    pub obs: Observation,
    pub truth: Truth,
    pub arms: Vec<ArmState>,
}

/// A scripted run: the scene, the mesh topology and every recorded frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScriptRun {
    pub scenario: String,
    pub seed: u64,
    /// Image size, px.
    pub width: f64,
    pub height: f64,
    /// The scenario's obstacles (no walls).
    pub obstacles: Vec<Obstacle>,
    pub kind: ObjectKind,
    /// Mesh triangles (empty for a chain).
    pub triangles: Vec<[usize; 3]>,
    pub frames: Vec<RunFrame>,
    pub faults: Vec<FaultEvent>,
    /// Commands the plant rejected.
    pub rejected: u64,
}

/// Runs the moves on a fresh plant for the scenario, recording a frame at every command
/// tick (the first at t = 0).
///
/// Fails when the plant cannot be made ([`Plant::new`]) or the moves file is invalid.
pub fn run_script(
    scenario: &Scenario,
    moves: &MovesFile,
    seed: u64,
) -> Result<ScriptRun, ScriptError> {
    moves.validate()?;
    let mut plant = Plant::new(scenario, seed)?;
    let rate = moves.rate_hz.unwrap_or(scenario.control.rate_hz);
    let period = 1.0 / rate;
    let end = moves.end_time();
    let ws = &scenario.workspace;
    let refs: Vec<(ArmName, Vec<(f64, Point)>)> = ArmName::ALL
        .iter()
        .filter(|&&a| !moves.waypoints(a).is_empty())
        .map(|&a| (a, knots(plant.arm_state(a).ee_px, moves.waypoints(a))))
        .collect();
    let mut seq = [0u64; 2];
    let mut rejected = 0;
    let record = |p: &Plant| RunFrame {
        t_s: p.time_s(),
        obs: p.observe(),
        truth: p.truth(),
        arms: p.arm_states(),
    };
    let mut frames = vec![record(&plant)];
    let n = (end / period).round() as usize;
    for _ in 0..n {
        let t = plant.time_s();
        for (arm, k) in &refs {
            let spec = scenario.arm(*arm);
            let (r, ff) = reference(k, t + period);
            let ee = plant.arm_state(*arm).ee_px;
            let mut v = ff + (r - ee) * moves.gain_per_s;
            let vmax = SCRIPT_SPEED_FRACTION * spec.max_speed_m_s * ws.px_per_m;
            if v.norm() > vmax {
                v = v * (vmax / v.norm());
            }
            let i = *arm as usize;
            seq[i] += 1;
            let cmd = ArmCommand {
                seq: seq[i],
                stamp_ns: plant.time_ns(),
                velocity_m_s: spec.image_vec_to_base(v, ws.px_per_m),
            };
            if plant.command(*arm, cmd).is_err() {
                rejected += 1;
            }
        }
        plant.step(period).map_err(ScriptError::Sim)?;
        frames.push(record(&plant));
    }
    Ok(ScriptRun {
        scenario: scenario.name.clone(),
        seed,
        width: ws.width,
        height: ws.height,
        obstacles: plant.scene().user_obstacles().to_vec(),
        kind: plant.kind(),
        triangles: plant.triangles().to_vec(),
        faults: plant.faults().to_vec(),
        frames,
        rejected,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_files_are_validated_with_the_key() {
        let ok = MovesFile::from_toml_str("[[left]]\nt_s = 1\nby_px = [10, 0]\n").unwrap();
        assert_eq!(ok.left.len(), 1);
        assert_eq!(ok.end_time(), 2.0);
        for (text, key) in [
            ("[[left]]\nt_s = 1\n", "left[0]"),
            (
                "[[left]]\nt_s = 1\nat_px = [1, 1]\nby_px = [1, 1]\n",
                "left[0]",
            ),
            (
                "[[right]]\nt_s = 2\nat_px = [1, 1]\n[[right]]\nt_s = 1\nat_px = [1, 1]\n",
                "right[1].t_s",
            ),
            ("gain_per_s = -1\n", "gain_per_s"),
        ] {
            match MovesFile::from_toml_str(text) {
                Err(ScriptError::Invalid { key: k, .. }) => assert_eq!(k, key, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
        assert!(matches!(
            MovesFile::from_toml_str("[[left]]\nt_s = 1\nto = [1, 1]\n"),
            Err(ScriptError::Parse(_))
        ));
    }

    #[test]
    fn reference_is_piecewise_linear() {
        let k = knots(
            Point::new(0.0, 0.0),
            &[
                Waypoint {
                    t_s: 1.0,
                    at_px: None,
                    by_px: Some(Point::new(10.0, 0.0)),
                },
                Waypoint {
                    t_s: 3.0,
                    at_px: Some(Point::new(10.0, 20.0)),
                    by_px: None,
                },
            ],
        );
        assert_eq!(
            reference(&k, 0.5),
            (Point::new(5.0, 0.0), Point::new(10.0, 0.0))
        );
        assert_eq!(
            reference(&k, 2.0),
            (Point::new(10.0, 10.0), Point::new(0.0, 10.0))
        );
        assert_eq!(reference(&k, 5.0), (Point::new(10.0, 20.0), Point::ZERO));
    }
}
