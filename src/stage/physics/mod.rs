//! Physics engines behind [`PhysicsEngine`]. The episode drives the robot only through joint targets and
//! reads back joint positions, link and object poses and contacts: it never learns which engine runs.

pub mod invariants;
pub mod mjcf;
#[cfg(feature = "mujoco")]
mod mujoco;
mod rapier;
pub mod wide_faces;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub use self::invariants::{InvariantBounds, PhysicsInvariants};
#[cfg(feature = "mujoco")]
pub use self::mujoco::MujocoEngine;
pub use self::rapier::RapierEngine;
use crate::base::error::Result;
use crate::base::math::Iso;
pub use crate::model::contact::Contact;
use crate::model::robot::Robot;
use crate::model::scene::Scene;

/// Solver and contact settings that change verdicts, in one place, with the reason for each value.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsSettings {
    /// Time step (s). 1/500 held every grasp variant measured in dependencies.md.
    pub dt: f64,
    /// Contact spring natural frequency (Hz) and damping ratio. rapier's default (30 Hz, 10) let a pad
    /// sink ~25 mm into an object while a lift still "passed"; 300 Hz / 1.0 gave 0.1–0.4 mm penetration.
    pub contact_natural_frequency: f64,
    pub contact_damping_ratio: f64,
    /// The same for contacts with a fixed body (the table), which rapier softens separately
    /// (`static_contact_softness`). Kept at rapier's default, 60 Hz / 10, which is soft: a 30 g box
    /// pressed onto the table with 40 N sinks 14.1 mm (the `table stiffness` validation scene, run apart
    /// from the others for that reason), and on grasp20 the Shadow Hand's fingers press thin handles
    /// (toothbrush, kitchen knife, spatula) 8–11 mm into the table, the Franka's up to 18 mm, where
    /// MuJoCo's sink at most 1.6 mm. 200 Hz / 3 sinks the box 1.3 mm (above 250 Hz the resting teapot
    /// walks 6–28 mm in 5 s), but moved the Franka's grasp20 (oracle) from 183/200 to 168/200 with 5
    /// more pad-into-handle penetration faults, not yet understood; docs/limitations.md.
    pub fixed_contact_natural_frequency: f64,
    pub fixed_contact_damping_ratio: f64,
    /// Solver iterations per step (rapier default 4). More made no difference to holds in the box and
    /// cylinder lifts of dependencies.md, but on grasp20 (200 episodes) 4 → 8 → 12 iterations took
    /// pad-into-handle penetrations over 3 mm from 9 to 6 to 6 episodes and successes from 162 to 166
    /// to 180, for 1.4× and 1.7× the wall time.
    pub solver_iterations: usize,
    /// Contact recycling freezes contact points (reported `dist` 0 while a pad was 15–25 mm inside), so
    /// it stays off: we read contacts to score grasps.
    pub contact_recycling: bool,
    pub gravity: f64,
    /// Friction coefficient of every robot link (pads included): rubber-like finger pads. The pair
    /// friction follows [`pair_friction`].
    pub robot_friction: f64,
    /// Contact skin of every robot collider (m): contacts are generated and solved this far before
    /// the shapes touch, so a pad rests on a thin cushion instead of on its exact box, as a rubber pad's
    /// surface does (MuJoCo: the same value as the robot geoms' `margin`). Measured on grasp20: without
    /// it 5 of 200 episodes had a pad driven 5–7 mm into a thin capsule handle while closing or lifting
    /// (rapier's box–capsule contact under shear; more solver iterations, stiffer contacts, smaller
    /// steps and rounded pads only moved those faults to other episodes); 0.5 mm fixed all 5.
    pub robot_contact_skin: f64,
    /// MuJoCo's own contact and solver parameters (`[settings.physics.mujoco]`).
    pub mujoco: mjcf::MujocoSettings,
}

impl Default for PhysicsSettings {
    fn default() -> Self {
        PhysicsSettings {
            dt: 1.0 / 500.0,
            contact_natural_frequency: 300.0,
            contact_damping_ratio: 1.0,
            fixed_contact_natural_frequency: 60.0,
            fixed_contact_damping_ratio: 10.0,
            solver_iterations: 12,
            contact_recycling: false,
            gravity: 9.81,
            robot_friction: 1.0,
            robot_contact_skin: 0.0005,
            mujoco: mjcf::MujocoSettings::default(),
        }
    }
}

/// Which engine runs an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum EngineKind {
    /// rapier3d, the pure-Rust engine: the one a `--no-default-features` build has.
    Rapier,
    /// MuJoCo 3.17, the evaluation's default (cargo feature `mujoco`, on by default; the build finds or
    /// fetches the library, see build.rs).
    #[default]
    Mujoco,
}

impl EngineKind {
    /// What a build without the engine tells the user.
    pub const MUJOCO_MISSING: &'static str =
        "this build has no MuJoCo: build with the default features (the build finds or fetches MuJoCo \
         3.17.0 itself; see scripts/find-mujoco.py), or run with `--engine rapier`";

    pub fn name(&self) -> &'static str {
        match self {
            EngineKind::Rapier => "rapier",
            EngineKind::Mujoco => "mujoco",
        }
    }

    /// Whether this build can run the engine.
    pub fn available(&self) -> bool {
        match self {
            EngineKind::Rapier => true,
            EngineKind::Mujoco => cfg!(feature = "mujoco"),
        }
    }

    /// Compiles `scene` and `robot` (at full joint vector `q0`) for this engine.
    pub fn build(
        &self,
        scene: &Scene,
        robot: &Robot,
        q0: &[f64],
        settings: &PhysicsSettings,
    ) -> Result<Box<dyn PhysicsEngine>> {
        match self {
            EngineKind::Rapier => Ok(Box::new(RapierEngine::new(scene, robot, q0, settings)?)),
            #[cfg(feature = "mujoco")]
            EngineKind::Mujoco => Ok(Box::new(MujocoEngine::new(scene, robot, q0, settings)?)),
            #[cfg(not(feature = "mujoco"))]
            EngineKind::Mujoco => Err(crate::base::error::Error::Physics {
                message: Self::MUJOCO_MISSING.into(),
            }),
        }
    }
}

/// A simulated world holding one robot, a table and one object.
pub trait PhysicsEngine: Send {
    fn name(&self) -> &'static str;
    fn dt(&self) -> f64;
    /// Simulated time since construction (s).
    fn time(&self) -> f64;
    /// Advances one step; fails if the state became non-finite.
    fn step(&mut self) -> Result<()>;
    /// Sets position (and velocity feed-forward) targets for the full robot joint vector.
    fn set_joint_targets(&mut self, q: &[f64], qd: &[f64]);
    /// The full robot joint vector.
    fn joint_positions(&self) -> Vec<f64>;
    /// How hard each DOF's drive pushes towards the set point `cmd` at positions `q`: its servo's
    /// spring term kp·(cmd − q), before the force limit. A DOF on a tendon (MuJoCo, a hand with
    /// `distal_coupling = "tendon"`) reports its tendon's, kp·Σ(cmd − q) over the tendon's joints.
    fn drive_efforts(&self, robot: &Robot, cmd: &[f64], q: &[f64]) -> Vec<f64> {
        servo_efforts(robot, cmd, q)
    }
    /// world_from_link for every robot link.
    fn link_poses(&self) -> Vec<Iso>;
    fn object_pose(&self) -> Iso;
    /// Object linear and angular velocity (world frame).
    fn object_velocity(&self) -> (Vector3<f64>, Vector3<f64>);
    /// Current robot–object contacts (points within 1 mm or penetrating).
    fn robot_object_contacts(&self) -> Vec<Contact>;
    /// Replaces the gravity vector (m/s², world frame). Validation scenes tilt it to make an incline
    /// out of the flat table, or switch it on once a grip has settled.
    fn set_gravity(&mut self, gravity: Vector3<f64>);
    /// The object's kinetic energy and its potential energy under the current gravity, relative to
    /// the world origin (J).
    fn object_energy(&self) -> ObjectEnergy;
}

/// Every DOF with its own servo: kp·(cmd − q) per movable joint.
pub fn servo_efforts(robot: &Robot, cmd: &[f64], q: &[f64]) -> Vec<f64> {
    let mut e = vec![0.0; q.len()];
    for j in &robot.model.joints {
        if let Some(d) = j.dof {
            e[d] = robot.servo_gains(j).0 * (cmd[d] - q[d]);
        }
    }
    e
}

/// Mechanical energy of the object (J).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectEnergy {
    pub kinetic: f64,
    pub potential: f64,
}

impl ObjectEnergy {
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential
    }
}

/// The friction coefficient of a contact pair, the same rule for every engine: the mean of the two
/// materials' coefficients (rapier's default combine rule; the MuJoCo compiler writes the same value
/// into each explicit contact pair). Validation predictions use it, so a different rule would show.
pub fn pair_friction(a: f64, b: f64) -> f64 {
    0.5 * (a + b)
}

impl std::fmt::Display for EngineKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
