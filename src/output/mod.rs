//! What a run leaves for people to read: the per-object reports ([`report`]), the Rerun recordings
//! of episodes ([`recording`]) and their thumbnails ([`thumbnail`]). Reads [`crate::episode`] records; never runs an episode.

pub mod palette;
pub mod recording;
pub mod report;
pub mod thumbnail;
