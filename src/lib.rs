//! partgrasp — a simulation-in-the-loop grasp testbed for language-grounded part segmenters.
//!
//! One episode flows one way through the stages, each a module with a trait at its seam:
//!
//! ```text
//! Scenario ─► EpisodeSpec ─► Scene ─► physics settles ─► DepthFrame ─► PointCloud ─► PartMask ─► GraspCandidate* ─► execution ─► Outcome
//!  scenario    episode       scene     physics            sensor         sensor        segment     grasp               episode      score
//! ```
//!
//! Ground truth (per-point part ids, the object's pose) travels in [`sensor::GroundTruth`], which only the
//! oracle segmenter and [`score`] take. Units are SI; transforms are named by frames (`world_from_tcp`).

pub mod episode;
pub mod error;
pub mod grasp;
pub mod math;
pub mod physics;
pub mod record;
pub mod report;
pub mod robot;
pub mod scenario;
pub mod scene;
pub mod score;
pub mod segment;
pub mod sensor;

pub use error::{Error, Result};
