//! What a grasp generator proposes and the planner plans: a TCP pose, an opening, and for a dexterous
//! hand its joint configurations.

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::base::math::Iso;

/// A proposed grasp: TCP pose (z = approach direction, y = closing axis), the opening to pre-shape to, and
/// a score (higher is better).
#[derive(Debug, Clone, Serialize)]
pub struct GraspCandidate {
    #[serde(skip)]
    pub world_from_tcp: Iso,
    pub width: f64,
    pub score: f64,
    #[serde(skip)]
    pub contacts: [Point3<f64>; 2],
    /// A dexterous grasp's hand configurations (None for a parallel jaw, whose `width` says it all).
    #[serde(skip)]
    pub hand: Option<HandGrasp>,
}

/// The hand part of a dexterous grasp: full joint vectors (arm entries unused).
#[derive(Debug, Clone)]
pub struct HandGrasp {
    pub preshape: String,
    /// Before and during the approach.
    pub open: Vec<f64>,
    /// The refined finger placement on the part (the generator's contact configuration).
    pub grasp: Vec<f64>,
    /// Where closing heads; each finger stops on contact before reaching it.
    pub closed: Vec<f64>,
    /// The final approach's direction (world): the hand moves along it from the pregrasp.
    pub approach: Vector3<f64>,
}
