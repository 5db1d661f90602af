//! The bottom layer: math helpers and the error type. Imports nothing of ours.

pub mod error;
pub mod math;
