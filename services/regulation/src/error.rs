//! Typed errors of regulation.

use dom_proto::features::FeatureError;

/// Why regulation refused a configuration, a plan or an input. Nothing in this crate panics on
/// input; every refusal is one of these.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RegulationError {
    /// The [`RegulatorConfig`](crate::RegulatorConfig) is not usable (a gain out of range, no
    /// arms, an arm listed twice, …).
    #[error("invalid regulator configuration: {0}")]
    Config(String),
    /// The task's feature list does not fit the feedback ids.
    #[error("feature map: {0}")]
    Feature(#[from] FeatureError),
    /// A [`TaskPlan`](dom_proto::msg::TaskPlan) that does not fit the configuration (other
    /// ids, missing paths, inconsistent sizes).
    #[error("invalid plan: {0}")]
    Plan(String),
    /// A [`PerceptionState`](dom_proto::msg::PerceptionState) with wrong sizes, non-finite
    /// numbers or a missing arm; the step answers with a hold.
    #[error("invalid perception state: `{field}`: {reason}")]
    State { field: String, reason: String },
    /// The step time is not finite or runs backwards, s.
    #[error("step time {t_s} s is not finite or earlier than the previous step ({last_s} s)")]
    Time { t_s: f64, last_s: f64 },
    /// Exploration could not identify J_d (the end-effectors did not move enough in every
    /// direction).
    #[error("deformation Jacobian exploration failed: {0}")]
    Exploration(String),
    /// A local end-effector path σ_EE could not be planned.
    #[error("end-effector path planning failed: {0}")]
    EePath(String),
    /// An operation that needs a certain phase was called in another one.
    #[error("not allowed in phase {phase:?}: {what}")]
    WrongPhase {
        phase: dom_proto::msg::Phase,
        what: String,
    },
}

impl RegulationError {
    pub(crate) fn state(field: impl Into<String>, reason: impl Into<String>) -> Self {
        RegulationError::State {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
