//! MuJoCo 3.17 through `mujoco-rs` (feature `mujoco`): the second, high-fidelity engine. The model is
//! the MJCF that [`super::mjcf::compile`] writes from the same scene and robot rapier builds from, so
//! the two engines differ only in their physics.
//!
//! Joint targets drive position actuators (`kp`, `kv`, force-limited): MuJoCo integrates their
//! velocity term implicitly (`implicitfast`), which the arm's stiff servos need at dt = 2 ms. A
//! velocity feed-forward `qd` enters as a shifted set point, `ctrl = q + (kv/kp)·qd`, which gives
//! exactly `kp·(q* − q) + kv·(qd* − q̇)` before the force limit.

use mujoco_rs::prelude::*;
use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::mjcf::{self, GeomOwner, Mjcf};
use super::{Contact, ObjectEnergy, PhysicsEngine, PhysicsSettings};
use crate::base::error::{Error, Result};
use crate::base::math::Iso;
use crate::model::robot::Robot;
use crate::model::scene::Scene;

struct Actuated {
    /// Index into `ctrl`, the DOFs it drives (one joint, or a tendon's two, whose sum it servos) and
    /// its gains.
    actuator: usize,
    dofs: Vec<usize>,
    kp: f64,
    kv_over_kp: f64,
}

pub struct MujocoEngine {
    data: MjData<Box<MjModel>>,
    /// Owner of each geom, by geom id.
    geom_owner: Vec<Option<GeomOwner>>,
    /// For each movable URDF joint: (DOF, qpos address).
    joint_qpos: Vec<(usize, usize)>,
    actuated: Vec<Actuated>,
    link_body: Vec<usize>,
    object_body: usize,
    dof_count: usize,
}

fn mj_error(what: &str, e: impl std::fmt::Display) -> Error {
    Error::Physics {
        message: format!("MuJoCo {what}: {e}"),
    }
}

fn iso(pos: &[f64; 3], quat: &[f64; 4]) -> Iso {
    Iso::from_parts(
        Translation3::new(pos[0], pos[1], pos[2]),
        UnitQuaternion::new_normalize(Quaternion::new(quat[0], quat[1], quat[2], quat[3])),
    )
}

impl MujocoEngine {
    pub fn new(
        scene: &Scene,
        robot: &Robot,
        q0: &[f64],
        settings: &PhysicsSettings,
    ) -> Result<Self> {
        let mjcf = mjcf::compile(scene, robot, settings)?;
        Self::from_mjcf(&mjcf, robot, q0)
    }

    fn from_mjcf(mjcf: &Mjcf, robot: &Robot, q0: &[f64]) -> Result<Self> {
        let model = MjModel::from_xml_string(&mjcf.xml).map_err(|e| mj_error("compile", e))?;
        let id = |kind: MjtObjBase, name: &str| {
            model.name_to_id(kind, name).ok_or_else(|| Error::Physics {
                message: format!("MuJoCo model lost {name}"),
            })
        };
        let mut geom_owner = vec![None; model.ffi().ngeom as usize];
        for (name, owner) in &mjcf.geoms {
            geom_owner[id(MjtObjBase::mjOBJ_GEOM, name)?] = Some(*owner);
        }
        let qposadr = model.jnt_qposadr();
        let mut joint_qpos = Vec::new();
        for (ji, name) in mjcf.joint_names.iter().enumerate() {
            if let (Some(name), Some(dof)) = (name, robot.model.joints[ji].dof) {
                let j = id(MjtObjBase::mjOBJ_JOINT, name)?;
                joint_qpos.push((dof, qposadr[j] as usize));
            }
        }
        let mut actuated = Vec::new();
        for (name, ji) in &mjcf.actuators {
            let j = &robot.model.joints[*ji];
            let Some(dof) = j.dof else { continue };
            let (kp, kv) = robot.servo_gains(j);
            actuated.push(Actuated {
                actuator: id(MjtObjBase::mjOBJ_ACTUATOR, name)?,
                dofs: vec![dof],
                kp,
                kv_over_kp: kv / kp,
            });
        }
        for (name, leader, follower) in &mjcf.tendons {
            let (l, f) = (&robot.model.joints[*leader], &robot.model.joints[*follower]);
            let (Some(dl), Some(df)) = (l.dof, f.dof) else {
                continue;
            };
            let (kp, kv) = robot.servo_gains(l);
            actuated.push(Actuated {
                actuator: id(MjtObjBase::mjOBJ_ACTUATOR, name)?,
                dofs: vec![dl, df],
                kp,
                kv_over_kp: kv / kp,
            });
        }
        let link_body = mjcf
            .link_bodies
            .iter()
            .map(|b| id(MjtObjBase::mjOBJ_BODY, b))
            .collect::<Result<Vec<_>>>()?;
        let object_body = id(MjtObjBase::mjOBJ_BODY, mjcf::OBJECT_BODY)?;
        let data = MjData::try_new(Box::new(model)).map_err(|e| mj_error("data", e))?;
        let mut engine = MujocoEngine {
            data,
            geom_owner,
            joint_qpos,
            actuated,
            link_body,
            object_body,
            dof_count: robot.model.dof_count,
        };
        {
            let qpos = engine.data.qpos_mut();
            for &(dof, adr) in &engine.joint_qpos {
                qpos[adr] = q0[dof];
            }
        }
        engine.set_joint_targets(q0, &vec![0.0; q0.len()]);
        engine.data.forward();
        Ok(engine)
    }

    fn owner(&self, geom: i32) -> Option<GeomOwner> {
        usize::try_from(geom)
            .ok()
            .and_then(|g| self.geom_owner.get(g).copied().flatten())
    }
}

impl PhysicsEngine for MujocoEngine {
    fn name(&self) -> &'static str {
        "mujoco"
    }

    fn dt(&self) -> f64 {
        self.data.model().ffi().opt.timestep
    }

    fn time(&self) -> f64 {
        self.data.ffi().time
    }

    fn step(&mut self) -> Result<()> {
        self.data.step();
        // MuJoCo does not fail on a diverging state: it counts a warning and silently resets the data to
        // the model's rest pose (robot at q = 0), and it drops contacts when its buffers fill. Either
        // would let an episode run on from a state physics never reached, so each is an error here.
        let warnings = &self.data.ffi().warning;
        const NAMES: [&str; 7] = [
            "inertia",
            "contact buffer full",
            "constraint buffer full",
            "bad qpos (state reset)",
            "bad qvel (state reset)",
            "bad qacc (state reset)",
            "bad ctrl",
        ];
        if let Some(k) = (1..NAMES.len()).find(|&k| warnings[k].number > 0) {
            return Err(Error::Physics {
                message: format!("MuJoCo warning at t = {:.3} s: {}", self.time(), NAMES[k]),
            });
        }
        let ok = self.data.qpos().iter().all(|v| v.is_finite())
            && self.data.qvel().iter().all(|v| v.is_finite());
        if ok {
            Ok(())
        } else {
            Err(Error::Physics {
                message: format!("non-finite state at t = {:.3} s", self.time()),
            })
        }
    }

    fn set_joint_targets(&mut self, q: &[f64], qd: &[f64]) {
        let ctrl = self.data.ctrl_mut();
        for a in &self.actuated {
            // A tendon's set point is the sum of its joints' (its length is q_leader + q_follower).
            let (q, qd): (f64, f64) = a
                .dofs
                .iter()
                .map(|&d| (q[d], qd[d]))
                .fold((0.0, 0.0), |(sq, sqd), (q, qd)| (sq + q, sqd + qd));
            ctrl[a.actuator] = q + a.kv_over_kp * qd;
        }
    }

    fn drive_efforts(&self, robot: &Robot, cmd: &[f64], q: &[f64]) -> Vec<f64> {
        let mut e = super::servo_efforts(robot, cmd, q);
        for a in self.actuated.iter().filter(|a| a.dofs.len() > 1) {
            let pull = a.kp * a.dofs.iter().map(|&d| cmd[d] - q[d]).sum::<f64>();
            for &d in &a.dofs {
                e[d] = pull;
            }
        }
        e
    }

    fn joint_positions(&self) -> Vec<f64> {
        let mut q = vec![0.0; self.dof_count];
        let qpos = self.data.qpos();
        for &(dof, adr) in &self.joint_qpos {
            q[dof] = qpos[adr];
        }
        q
    }

    fn link_poses(&self) -> Vec<Iso> {
        let (xpos, xquat) = (self.data.xpos(), self.data.xquat());
        self.link_body
            .iter()
            .map(|&b| iso(&xpos[b], &xquat[b]))
            .collect()
    }

    fn object_pose(&self) -> Iso {
        let b = self.object_body;
        iso(&self.data.xpos()[b], &self.data.xquat()[b])
    }

    fn object_velocity(&self) -> (Vector3<f64>, Vector3<f64>) {
        // [angular; linear] at the body's centre of mass, world-oriented (flg_local = false).
        let v = self
            .data
            .object_velocity(MjtObjBase::mjOBJ_BODY, self.object_body, false);
        (
            Vector3::new(v[3], v[4], v[5]),
            Vector3::new(v[0], v[1], v[2]),
        )
    }

    fn robot_object_contacts(&self) -> Vec<Contact> {
        let mut out = Vec::new();
        let dt = self.dt();
        for (i, c) in self.data.contact().iter().enumerate() {
            if c.exclude != 0 || c.efc_address < 0 {
                continue;
            }
            let (o1, o2) = (self.owner(c.geom[0]), self.owner(c.geom[1]));
            // The contact frame's first row is the normal, pointing from geom 1 to geom 2.
            let n = Vector3::new(c.frame[0], c.frame[1], c.frame[2]);
            let (link, part, normal_into_object) = match (o1, o2) {
                (Some(GeomOwner::Robot { link }), Some(GeomOwner::Object { part })) => {
                    (link, part, n)
                }
                (Some(GeomOwner::Object { part }), Some(GeomOwner::Robot { link })) => {
                    (link, part, -n)
                }
                _ => continue,
            };
            let force = self.data.contact_force(i);
            out.push(Contact {
                robot_link: link,
                part,
                point: Point3::new(c.pos[0], c.pos[1], c.pos[2]),
                normal_into_object,
                depth: (-c.dist).max(0.0),
                // The solver's normal force over this step, as the impulse rapier reports.
                impulse: force[0].max(0.0) * dt,
            });
        }
        out
    }

    fn set_gravity(&mut self, gravity: Vector3<f64>) {
        // SAFETY: `opt.gravity` is a plain option read at every step; MuJoCo documents it as safe to
        // change between steps, and no Rust reference into the model is alive here.
        unsafe {
            self.data.model_mut().ffi_mut().opt.gravity = [gravity.x, gravity.y, gravity.z];
        }
    }

    fn object_energy(&self) -> ObjectEnergy {
        let model = self.data.model();
        let b = self.object_body;
        let m = model.body_mass()[b];
        let inertia = model.body_inertia()[b];
        let (v, w) = self.object_velocity();
        // World angular velocity into the inertia frame (ximat is world_from_inertia, row-major).
        let r = self.data.ximat()[b];
        let world_from_inertia =
            nalgebra::Matrix3::new(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]);
        let wi = world_from_inertia.transpose() * w;
        let rot =
            0.5 * (inertia[0] * wi.x * wi.x + inertia[1] * wi.y * wi.y + inertia[2] * wi.z * wi.z);
        let com = self.data.xipos()[b];
        let g = model.ffi().opt.gravity;
        ObjectEnergy {
            kinetic: 0.5 * m * v.norm_squared() + rot,
            potential: -m * (g[0] * com[0] + g[1] * com[1] + g[2] * com[2]),
        }
    }
}
