//! partgrasp — a simulation-in-the-loop grasp testbed for language-grounded part segmenters.
//!
//! One episode flows one way through the stages, each a module with a trait at its seam:
//!
//! ```text
//! Scenario ─► EpisodeSpec ─► Scene ─► physics settles ─► DepthFrame ─► PointCloud ─► PartMask ─► GraspCandidate* ─► execution ─► Outcome
//!  run        episode        model    stage::physics     stage::sensor                stage::segment stage::grasp     episode      stage::score
//! ```
//!
//! The modules are layers; each imports only from its own folder or a layer below it, and the stages
//! never import each other (`tests/layers.rs` enforces both; `docs/ARCHITECTURE.md` draws the map):
//!
//! | layer | holds |
//! |---|---|
//! | [`base`] | math, the error type, file helpers; imports nothing of ours |
//! | [`model`] | robots, scenes and objects, the camera's description, what travels between stages |
//! | [`stage`] | sensor, segment, grasp, plan, physics, score: one seam each |
//! | [`episode`] | the stage sequence of one episode, its record and trace |
//! | [`output`] | reports, comparisons, Rerun recordings |
//! | [`run`] | scenarios, the runner, the run directory and its manifest |
//! | [`tools`] | validation benches, the native segmenter's training, the segmenter server |
//!
//! Ground truth (per-point part ids, the object's pose) travels in [`model::observation::GroundTruth`],
//! which only the oracle segmenter and [`stage::score`] take. Units are SI; transforms are named by
//! frames (`world_from_tcp`).

pub mod base;
pub mod episode;
pub mod model;
pub mod output;
pub mod run;
pub mod stage;
pub mod tools;

pub use base::error::{Error, Result};
