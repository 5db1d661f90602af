//! What the stages share: robots (URDF + `robot.toml`), scenes and objects, the camera's description,
//! and the values that travel from one stage to the next ([`observation`], [`contact`]). Imports only
//! [`crate::base`].

pub mod camera;
pub mod contact;
pub mod grasp;
pub mod observation;
pub mod robot;
pub mod scene;
