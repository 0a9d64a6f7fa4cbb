//! # dom-target — target determination for the visual feedback vector
//!
//! Appendix A of the paper, Algorithm 5 and eq. (12).
pub mod error;
pub mod features;

pub use error::TargetError;
pub use features::{ComponentKind, FeatureMap, FeatureTerm, ShapeMap, ShapeTerm};
