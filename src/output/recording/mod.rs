//! Recordings of episodes for the Rerun viewer: what the episode saw and did, on a simulation-time
//! timeline, so a researcher can open a failed grasp and see why it failed.
//!
//! An episode collects an [`EpisodeTrace`] only when a recording is asked for (it costs memory, not
//! physics: sampling reads poses the engine already has). Writing `.rrd` files needs the `rerun`
//! cargo feature (the SDK is 415 crates); without it [`RecordMode::None`] is the only mode.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::base::error::Result;
pub use crate::episode::trace::{CaptureTrace, EpisodeTrace, GraspTrace, TraceFrame};
use crate::episode::EpisodeRecord;
use crate::model::robot::Robot;
use crate::model::scene::Scene;

#[cfg(feature = "rerun")]
mod rrd;

/// Which episodes get a recording.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum RecordMode {
    All,
    /// Only episodes that did not succeed (the default with the `rerun` feature).
    #[default]
    Failed,
    None,
}

impl RecordMode {
    pub fn wants(&self, record: &EpisodeRecord) -> bool {
        match self {
            RecordMode::All => true,
            RecordMode::Failed => !record.success,
            RecordMode::None => false,
        }
    }
}

/// Whether this build can write recordings.
pub const AVAILABLE: bool = cfg!(feature = "rerun");

impl RecordMode {
    /// The mode a run uses: the one asked for, else `failed` in a build with Rerun and `none` without;
    /// asking a build without Rerun for recordings is an error.
    pub fn resolve(asked: Option<RecordMode>) -> Result<RecordMode> {
        match asked {
            Some(RecordMode::None) => Ok(RecordMode::None),
            Some(_) if !AVAILABLE => Err(crate::base::error::Error::NotInThisBuild {
                message: NEEDS_RERUN.to_string(),
            }),
            Some(mode) => Ok(mode),
            None if AVAILABLE => Ok(RecordMode::Failed),
            None => Ok(RecordMode::None),
        }
    }
}

/// What to say when a recording is asked of a build without the `rerun` feature.
pub const NEEDS_RERUN: &str =
    "--record needs Rerun support: build with `cargo run --release --features rerun -- …`";

/// Where a run's recordings go, and which.
#[derive(Debug, Clone)]
pub struct RecordTarget {
    pub mode: RecordMode,
    /// `<run dir>/failures` for `failed`, `<run dir>/recordings` for `all`.
    pub dir: PathBuf,
}

/// The scene and robot an episode ran in: the static geometry a recording draws.
pub struct RecordingContext<'a> {
    pub scene: &'a Scene,
    pub robot: &'a Robot,
    /// The gripper or hand the grasps were planned with (drawn at each candidate).
    pub hand: &'a crate::episode::HandGeometry,
    pub target_part: Option<usize>,
}

/// Writes `trace` as a Rerun recording at `path`.
#[cfg(feature = "rerun")]
pub fn write(
    path: &Path,
    record: &EpisodeRecord,
    trace: &EpisodeTrace,
    context: &RecordingContext,
) -> Result<()> {
    rrd::write(path, record, trace, context)
}

/// Without the `rerun` feature there is nothing to write with; asking is an error.
#[cfg(not(feature = "rerun"))]
pub fn write(
    path: &Path,
    _record: &EpisodeRecord,
    _trace: &EpisodeTrace,
    _context: &RecordingContext,
) -> Result<()> {
    Err(crate::base::error::Error::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(
            "this build has no Rerun support (build with `--features rerun`)",
        ),
    })
}
