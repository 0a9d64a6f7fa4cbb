//! # dom-perception — the feedback vector and everything computed from it (§II-A)
//!
//! [`Perception`] turns one camera observation (the tracked feedback points, the object's
//! silhouette and the end-effector positions, all in image px) into a
//! [`PerceptionState`]: S with dropout handling, y = F(S) (eq. 4) with its error and
//! Jacobian J_y, the shape quantities h = H(S) (eq. 5) with bounds and J_h, the object's
//! distance to the obstacles d(O, E) (eq. 1) with the feedback point nearest to p_o by inner
//! distance (§V-B, eq. 30), and each end-effector's distance d(r, E).
//!
//! Obstacles are those of the scenario's [`Scene`]: the scenario's polygons *and* the four
//! image-border walls (`wall_top`, …), because the image border bounds X_free.
//!
//! A pure library: no I/O, no async. Bad input is a typed [`PerceptionError`]; a refused frame
//! leaves the estimator's state unchanged, so the caller can count it and drop it.
//!
//! [`pixels`] is the camera front end (`--source pixels`): segmentation and Lucas–Kanade
//! tracking turn a camera image into the feedback points and the silhouette this estimator
//! takes; `--source tracked` takes them from the plant's tracker instead ([`Source`]).
//!
//! The Zenoh service wrapper is the module `service`, compiled only with the cargo feature
//! `service` (enabled by dom-cli and dom-tests): without it this crate depends on neither
//! zenoh, tokio nor clap.

pub mod geometry;
pub mod pixels;
#[cfg(feature = "service")]
pub mod service;

use dom_proto::features::{FeatureError, FeatureMap, ShapeMap};
use dom_proto::geom::PolygonError;
use dom_proto::msg::{EeClearance, Matrix, ObjectClearance, PerceptionState, PointEstimate};
use dom_proto::scenario::ArmName;
use dom_proto::{Point, Polygon, Scenario, ScenarioError, Scene};

pub use geometry::{
    closest_obstacle, nearest_by_inner_distance, point_clearance, segment_inside, ContourClearance,
};

/// Where perception takes the feedback points and the contour from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Source {
    /// The plant's tracked observation (`plant/observation`): the oracle, for fast suites
    /// and as the reference the pixel tracker is measured against.
    #[default]
    Tracked,
    /// The camera image (`plant/camera`), segmented and tracked by [`pixels`].
    Pixels,
}

impl Source {
    pub fn as_str(self) -> &'static str {
        match self {
            Source::Tracked => "tracked",
            Source::Pixels => "pixels",
        }
    }
}

impl std::str::FromStr for Source {
    type Err = String;
    fn from_str(s: &str) -> Result<Source, String> {
        match s {
            "tracked" => Ok(Source::Tracked),
            "pixels" => Ok(Source::Pixels),
            _ => Err(format!("unknown perception source {s:?} (tracked, pixels)")),
        }
    }
}

/// Why perception could not be built or could not process a frame.
#[derive(Debug, thiserror::Error)]
pub enum PerceptionError {
    /// The scenario has no object or no task (perception needs both).
    #[error("scenario is not a closed-loop run: {0}")]
    Scenario(#[from] ScenarioError),
    /// The feature or shape map could not be built, or cannot be evaluated at this S (e.g.
    /// an angle side of zero length).
    #[error("feature or shape map: {0}")]
    Feature(#[from] FeatureError),
    /// The frame has a different number of feedback entries than the scenario.
    #[error("frame has {got} feedback entries, the scenario has {expected} feedback points")]
    FeedbackLength { expected: usize, got: usize },
    /// A tracked feedback point is NaN or infinite.
    #[error("feedback point {index} (`{id}`) is not finite")]
    FeedbackNotFinite { index: usize, id: String },
    /// The silhouette is not a usable polygon (fewer than 3 vertices, a NaN vertex, or zero
    /// area).
    #[error("object silhouette: {0}")]
    Contour(#[from] PolygonError),
    /// An end-effector position is NaN or infinite.
    #[error("end-effector position of the {arm} arm is not finite")]
    EeNotFinite { arm: &'static str },
    /// The same arm appears twice in the end-effector list.
    #[error("end-effector of the {arm} arm is given twice")]
    EeDuplicate { arm: &'static str },
    /// The frame number is not newer than the last processed frame.
    #[error("frame {frame} is not newer than the last processed frame {last}")]
    StaleFrame { frame: u64, last: u64 },
}

/// The perception estimator of one run: the feature and shape maps of the scenario and the
/// last good value of every feedback point.
#[derive(Clone, Debug)]
pub struct Perception {
    scene: Scene,
    ids: Vec<String>,
    rest: Vec<Point>,
    features: FeatureMap,
    shape: ShapeMap,
    /// Last good position of each point (the rest position until it is first tracked).
    last: Vec<Point>,
    /// Frames since each point was last tracked (`None`: never tracked).
    age: Vec<Option<u32>>,
    /// Frames processed since the start, for points never tracked.
    frames: u32,
    last_frame: Option<u64>,
}

impl Perception {
    /// Builds the estimator for a closed-loop scenario: F from `task.features`, H from
    /// `constraints.shape` with S₀ = the rest positions of the feedback points
    /// ([`dom_proto::scenario::ObjectSpec::rest_feedback`]), and the scene with its walls.
    ///
    /// Fails with [`PerceptionError::Scenario`] when the scenario has no object or task and
    /// [`PerceptionError::Feature`] when a feature or shape term is ill-posed.
    pub fn new(scenario: &Scenario) -> Result<Perception, PerceptionError> {
        let (object, task) = scenario.closed_loop()?;
        let (ids, rest): (Vec<String>, Vec<Point>) = object.rest_feedback().into_iter().unzip();
        let features = FeatureMap::new(&ids, &task.features)?;
        let shape = ShapeMap::new(&ids, &scenario.constraints.shape, &rest)?;
        Ok(Perception {
            scene: scenario.scene(),
            last: rest.clone(),
            age: vec![None; ids.len()],
            ids,
            rest,
            features,
            shape,
            frames: 0,
            last_frame: None,
        })
    }

    /// The feedback ids, in the order of S.
    pub fn ids(&self) -> &[String] {
        &self.ids
    }
    /// The rest positions S₀, px.
    pub fn rest(&self) -> &[Point] {
        &self.rest
    }
    /// The scene (scenario obstacles and the four walls).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// F, the feature map.
    pub fn feature_map(&self) -> &FeatureMap {
        &self.features
    }
    /// H, the shape map.
    pub fn shape_map(&self) -> &ShapeMap {
        &self.shape
    }

    /// Processes one observation.
    ///
    /// * `frame`, `stamp_ns`: the observation's frame number (strictly increasing) and stamp.
    /// * `feedback`: the tracked feedback points in scenario order, px; `None` = not tracked
    ///   this frame. A dropped point keeps its last good value (its rest position if it was
    ///   never tracked) and is reported with `fresh = false`; `age_frames` counts the frames
    ///   processed since it was last tracked (for a point never tracked, all frames so far).
    /// * `contour`: the object's silhouette polygon, px; empty = unknown (then
    ///   `object_clearance` is `None`).
    /// * `ee`: end-effector image positions, px; reported in the same order.
    ///
    /// Fails, leaving the state unchanged, with [`PerceptionError::FeedbackLength`],
    /// [`PerceptionError::FeedbackNotFinite`], [`PerceptionError::Contour`],
    /// [`PerceptionError::EeNotFinite`], [`PerceptionError::EeDuplicate`],
    /// [`PerceptionError::StaleFrame`], or [`PerceptionError::Feature`] when F or H is
    /// degenerate at this S (e.g. two points of an angle term coincide).
    pub fn update(
        &mut self,
        frame: u64,
        stamp_ns: u64,
        feedback: &[Option<Point>],
        contour: &[Point],
        ee: &[(ArmName, Point)],
    ) -> Result<PerceptionState, PerceptionError> {
        // Validate everything before touching the state.
        if let Some(last) = self.last_frame {
            if frame <= last {
                return Err(PerceptionError::StaleFrame { frame, last });
            }
        }
        if feedback.len() != self.ids.len() {
            return Err(PerceptionError::FeedbackLength {
                expected: self.ids.len(),
                got: feedback.len(),
            });
        }
        if let Some(index) = feedback
            .iter()
            .position(|p| p.is_some_and(|p| !p.is_finite()))
        {
            return Err(PerceptionError::FeedbackNotFinite {
                index,
                id: self.ids[index].clone(),
            });
        }
        let silhouette = if contour.is_empty() {
            None
        } else {
            Some(Polygon::new(contour.to_vec())?)
        };
        for (i, (arm, p)) in ee.iter().enumerate() {
            if !p.is_finite() {
                return Err(PerceptionError::EeNotFinite { arm: arm.as_str() });
            }
            if ee[..i].iter().any(|(a, _)| a == arm) {
                return Err(PerceptionError::EeDuplicate { arm: arm.as_str() });
            }
        }
        let s: Vec<Point> = feedback
            .iter()
            .zip(&self.last)
            .map(|(f, last)| f.unwrap_or(*last))
            .collect();
        let y = self.features.eval(&s)?;
        let y_error = self.features.error(&s)?;
        let jy = self.features.jacobian(&s)?;
        let h = self.shape.eval(&s)?;
        let jh = self.shape.jacobian(&s)?;

        // Commit.
        self.last_frame = Some(frame);
        self.frames = self.frames.saturating_add(1);
        let mut points = Vec::with_capacity(s.len());
        for (i, f) in feedback.iter().enumerate() {
            let fresh = f.is_some();
            let age = if fresh {
                Some(0)
            } else {
                self.age[i].map(|a| a.saturating_add(1))
            };
            self.age[i] = age;
            self.last[i] = s[i];
            points.push(PointEstimate {
                id: self.ids[i].clone(),
                at: s[i],
                fresh,
                age_frames: age.unwrap_or(self.frames),
            });
        }
        let object_clearance = silhouette.map(|sil| self.object_clearance(&sil, &s));
        let ee = ee
            .iter()
            .map(|&(arm, at)| ee_clearance(&self.scene, arm, at))
            .collect();
        Ok(PerceptionState {
            frame,
            frame_stamp_ns: stamp_ns,
            points,
            y: y.iter().copied().collect(),
            y_error: y_error.iter().copied().collect(),
            jy: Matrix::from_dmatrix(&jy),
            h: h.iter().copied().collect(),
            h_lo: self.shape.lower().iter().copied().collect(),
            h_hi: self.shape.upper().iter().copied().collect(),
            jh: Matrix::from_dmatrix(&jh),
            object_clearance,
            ee,
            contour: contour.to_vec(),
        })
    }

    /// d(O, E) of the silhouette against every obstacle and wall, with the feedback point of
    /// `s` nearest to p_o by inner distance.
    pub fn object_clearance(&self, silhouette: &Polygon, s: &[Point]) -> ObjectClearance {
        let c = closest_obstacle(&self.scene, silhouette);
        let nearest_feedback =
            nearest_by_inner_distance(silhouette, c.on_object, s).map_or(0, |(i, _)| i);
        ObjectClearance {
            distance_px: c.distance_px,
            on_object: c.on_object,
            on_obstacle: c.on_obstacle,
            obstacle: self
                .scene
                .obstacles()
                .get(c.obstacle)
                .map_or_else(String::new, |o| o.name.clone()),
            nearest_feedback,
        }
    }
}

/// d(r, E) of one end-effector at image position `at` against every obstacle and wall of
/// `scene`: the distance (0 inside an obstacle), the closest obstacle point and its name.
pub fn ee_clearance(scene: &Scene, arm: ArmName, at: Point) -> EeClearance {
    let (d, q, i) = point_clearance(scene, at);
    EeClearance {
        arm,
        at,
        distance_px: d,
        on_obstacle: q,
        obstacle: scene
            .obstacles()
            .get(i)
            .map_or_else(String::new, |o| o.name.clone()),
    }
}

#[cfg(test)]
mod tests;
