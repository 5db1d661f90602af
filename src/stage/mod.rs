//! The episode's stages, one seam each. A stage imports [`crate::model`] and [`crate::base`], never
//! another stage: what one stage hands the next is a [`crate::model`] value.

pub mod grasp;
pub mod physics;
pub mod plan;
pub mod score;
pub mod segment;
pub mod sensor;
