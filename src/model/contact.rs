//! What the physics engine reports of a touch between the robot and the object, for the episode and
//! scoring.

use nalgebra::{Point3, Vector3};

/// A contact between a robot link and an object part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub robot_link: usize,
    pub part: usize,
    pub point: Point3<f64>,
    /// Unit normal pointing from the robot into the object.
    pub normal_into_object: Vector3<f64>,
    /// Penetration depth (m, ≥ 0 when the shapes overlap).
    pub depth: f64,
    /// Normal impulse over the last step (N·s).
    pub impulse: f64,
}
