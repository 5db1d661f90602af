//! What an episode keeps for a Rerun recording ([`crate::output::recording`] draws it): poses on a
//! simulation-time timeline, the capture and its mask, the candidates and the contacts. Collected only
//! when a recording is asked for (it costs memory, not physics: sampling reads poses the engine
//! already has).

use nalgebra::Point3;

use crate::base::math::Iso;
use crate::model::contact::Contact;
use crate::model::observation::Intrinsics;

/// The motion phases of an episode, in the order they run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// The object settles on the table before anything moves.
    Settle,
    /// The arm moves to the observation pose and the camera captures.
    Observe,
    /// The move to the pregrasp, the hand pre-shaped.
    Pregrasp,
    /// The straight approach to the grasp.
    Approach,
    /// The fingers close.
    Close,
    /// The straight lift.
    Lift,
    /// The lifted object is held.
    Hold,
}

impl Phase {
    pub fn as_str(&self) -> &'static str {
        match self {
            Phase::Settle => "settle",
            Phase::Observe => "observe",
            Phase::Pregrasp => "pregrasp",
            Phase::Approach => "approach",
            Phase::Close => "close",
            Phase::Lift => "lift",
            Phase::Hold => "hold",
        }
    }
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The robot's and object's poses at one instant.
#[derive(Debug, Clone)]
pub struct TraceFrame {
    pub time: f64,
    pub phase: Phase,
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
