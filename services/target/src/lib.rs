//! # dom-target — target determination for the visual feedback vector
//!
//! Appendix A of the paper, Algorithm 5 and eq. (12).
pub mod error;
pub mod features;

pub use error::TargetError;
pub use features::{ComponentKind, FeatureMap, FeatureTerm, ShapeMap, ShapeTerm};
pub mod pivot;
pub mod registration;

pub use pivot::select_pivot;
pub use registration::{extract_rotation, reference_configuration, rotation_matrix};
