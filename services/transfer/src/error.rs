//! Typed errors of path-set generation.

use dom_proto::PathError;

/// Why a path set could not be generated. Every variant is about the *input*; geometric
/// failures (a path that stays in collision) are reported in the output, not as errors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransferError {
    /// No feedback point was given.
    #[error("no feedback points were given")]
    NoFeedbackPoints,
    /// `ids`, `s0` and `sd` must have one entry per feedback point.
    #[error("{ids} feedback ids but {s0} initial and {sd} target positions")]
    LengthMismatch { ids: usize, s0: usize, sd: usize },
    /// The same feedback id appears twice.
    #[error("feedback id `{0}` appears more than once")]
    DuplicateId(String),
    /// The pivot id is not one of the feedback ids.
    #[error("pivot `{0}` is not one of the feedback points")]
    UnknownPivot(String),
    /// A position is NaN or infinite.
    #[error("position of feedback point `{id}` is not finite")]
    NotFinite { id: String },
    /// The pivot path does not start (or end) where the pivot does.
    #[error(
        "the {which} of the pivot path is {gap} px from the pivot's {which} position \
         (at most {tolerance} px accepted)"
    )]
    PivotPathEndpoint {
        which: &'static str,
        gap: f64,
        tolerance: f64,
    },
    /// A crossing names a passage that is not in the passage list.
    #[error(
        "crossing {crossing} refers to passage {passage}, but only {count} passages were given"
    )]
    BadPassageIndex {
        crossing: usize,
        passage: usize,
        count: usize,
    },
    /// A passage names an obstacle that is not in the scene.
    #[error("passage {passage} refers to obstacle {obstacle}, but the scene has {count}")]
    BadObstacleIndex {
        passage: usize,
        obstacle: usize,
        count: usize,
    },
    /// A crossing's τ is outside [0, 1] or not finite.
    #[error("crossing {crossing} has τ = {tau}, expected a number in [0, 1]")]
    BadCrossingTau { crossing: usize, tau: f64 },
    /// A parameter is out of range.
    #[error("parameter `{name}` = {value}: expected {expected}")]
    InvalidParam {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// A path could not be built (non-finite geometry).
    #[error("path construction failed: {0}")]
    Path(#[from] PathError),
}
