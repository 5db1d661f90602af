//! The bottom layer: math helpers and the error type. Imports nothing of ours.

pub mod bounds;
pub mod error;
pub mod math;
