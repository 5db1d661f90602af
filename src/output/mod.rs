//! What a run leaves for people to read: the per-object reports ([`report`]) and the Rerun recordings
//! of episodes ([`recording`]). Reads [`crate::episode`] records; never runs an episode.

pub mod palette;
pub mod recording;
pub mod report;
