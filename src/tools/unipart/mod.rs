//! The native segmenter's data engine ([`data`]), training ([`train`]) and held-out evaluation
//! ([`eval`]). The model itself, which the episode runs, is [`crate::stage::segment::unipart`].

pub mod data;
pub mod eval;
pub mod train;
