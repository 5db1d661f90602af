//! The bottom layer: math helpers, point neighbourhoods and the error type. Imports nothing of ours.

pub mod bounds;
pub mod error;
pub mod math;
pub mod neighbors;
