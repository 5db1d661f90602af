//! Everything beside the grasp loop: the physics and sensor validation benches, the object library
//! and its preview and import, looking inside an episode (MJCF, renders), the segmenter server, and the native
//! segmenter's data engine, training and evaluation.

pub mod import;
pub mod inspect;
pub mod objects;
pub mod objects_check;
pub mod preview;
pub mod serve;
pub mod serve_grasps;
pub mod triangulate;
pub mod unipart;
pub mod validate_physics;
pub mod validate_sensor;
