//! The typed errors of dom-target.

use thiserror::Error;

/// Why a target could not be determined, or why a feature / shape map could not be built or
/// evaluated. Every bad input is reported here; nothing in this crate panics on input.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum TargetError {
    /// A feature or shape term names a feedback point that is not in the id list.
    #[error("unknown feedback point id `{id}` in {context}")]
    UnknownId { id: String, context: String },
    /// The same feedback point id is listed twice in S₀.
    #[error("feedback point id `{id}` is listed more than once")]
    DuplicateId { id: String },
    /// No feedback points were given.
    #[error("no feedback points were given")]
    NoFeedbackPoints,
    /// A coordinate, target or parameter is NaN or infinite.
    #[error("{what} is not finite")]
    NonFinite { what: String },
    /// A configuration has the wrong number of points.
    #[error("configuration has {got} points, expected {expected}")]
    WrongLength { expected: usize, got: usize },
    /// A feature or shape term is ill-posed (e.g. an angle whose vertex is one of its sides).
    #[error("invalid {context}: {reason}")]
    InvalidTerm { context: String, reason: String },
    /// A term cannot be evaluated or differentiated at this configuration (e.g. an angle side
    /// of zero length, or the gradient of a distance between coincident points).
    #[error("{context} is degenerate at this configuration: {reason}")]
    Degenerate { context: String, reason: String },
    /// The task has no complete point (no `point` target), so S_d is not determined (§II-B
    /// requires y to be complete).
    #[error("the task is not complete: no feature term gives a point target")]
    NotComplete,
    /// The explicitly requested pivot is not a complete point (its target is unknown).
    #[error("pivot `{id}` has no point target, so it cannot be the pivot")]
    PivotNotComplete { id: String },
    /// A parameter is out of its documented range.
    #[error("parameter `{name}` = {value} is invalid: expected {expected}")]
    InvalidParam {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
}

impl From<dom_proto::features::FeatureError> for TargetError {
    fn from(e: dom_proto::features::FeatureError) -> Self {
        use dom_proto::features::FeatureError as F;
        match e {
            F::UnknownId { id, context } => TargetError::UnknownId { id, context },
            F::DuplicateId { id } => TargetError::DuplicateId { id },
            F::NoFeedbackPoints => TargetError::NoFeedbackPoints,
            F::NonFinite { what } => TargetError::NonFinite { what },
            F::WrongLength { expected, got } => TargetError::WrongLength { expected, got },
            F::InvalidTerm { context, reason } => TargetError::InvalidTerm { context, reason },
            F::Degenerate { context, reason } => TargetError::Degenerate { context, reason },
        }
    }
}
