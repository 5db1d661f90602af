//! Recordings of episodes for the Rerun viewer: what the episode saw and did, on a simulation-time
//! timeline, so a researcher can open a failed grasp and see why it failed.
//!
//! An episode collects an [`EpisodeTrace`] only when a recording is asked for (it costs memory, not
//! physics: sampling reads poses the engine already has). Writing `.rrd` files needs the `rerun`
//! cargo feature (the SDK is 415 crates); without it [`RecordMode::None`] is the only mode.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::episode::EpisodeRecord;
use crate::error::Result;
use crate::math::Iso;
use crate::physics::Contact;
use crate::robot::Robot;
use crate::scene::Scene;
use crate::sensor::Intrinsics;

#[cfg(feature = "rerun")]
mod rrd;

/// Which episodes get a recording.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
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

/// Where a run's recordings go, and which.
#[derive(Debug, Clone)]
pub struct RecordTarget {
    pub mode: RecordMode,
    /// `<run dir>/failures` for `failed`, `<run dir>/recordings` for `all`.
    pub dir: PathBuf,
}

/// The robot's and object's poses at one instant.
#[derive(Debug, Clone)]
pub struct TraceFrame {
    pub time: f64,
    pub phase: &'static str,
    pub world_from_object: Iso,
    pub world_from_links: Vec<Iso>,
}

/// What the wrist camera captured and what the segmenter made of it.
#[derive(Debug, Clone)]
pub struct CaptureTrace {
    pub time: f64,
    /// The camera pose the robot believed (forward kinematics of its measured joints).
    pub world_from_camera: Iso,
    pub intrinsics: Intrinsics,
    /// Depth in metres, row-major, 0 = no depth.
    pub depth: Vec<f32>,
    /// The cloud in the world frame.
    pub cloud: Vec<Point3<f64>>,
    /// The segmenter's mask (empty when segmentation failed).
    pub mask: Vec<bool>,
    /// The true target-part membership of each point (for scoring colors only).
    pub truth: Vec<bool>,
}

/// A proposed grasp: TCP pose and opening.
#[derive(Debug, Clone)]
pub struct GraspTrace {
    pub world_from_tcp: Iso,
    pub width: f64,
    /// A dexterous grasp's contact configuration (full joint vector).
    pub hand: Option<Vec<f64>>,
}

/// Everything a recording shows about one episode.
#[derive(Debug, Clone, Default)]
pub struct EpisodeTrace {
    pub frames: Vec<TraceFrame>,
    pub capture: Option<CaptureTrace>,
    /// Top candidates, best first, at the time they were proposed.
    pub candidates: Vec<GraspTrace>,
    pub candidates_time: f64,
    /// Rank of the executed candidate.
    pub chosen: Option<usize>,
    /// Robot–object contacts sampled during the hold, with their time.
    pub contacts: Vec<(f64, Contact)>,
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
    Err(crate::error::Error::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(
            "this build has no Rerun support (build with `--features rerun`)",
        ),
    })
}
