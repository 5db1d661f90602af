//! The bottom layer: math helpers, point neighbourhoods, the JSON-over-HTTP client and the error type.
//! Imports nothing of ours.

pub mod bounds;
pub mod error;
pub mod http;
pub mod math;
pub mod neighbors;
