//! The embedded default engine: rapier3d (f32, glam math), with `enhanced-determinism`.
//!
//! The robot is one multibody (reduced coordinates) whose root is a fixed body at the robot base; links
//! joined by fixed URDF joints are merged into one rigid body. Every movable joint carries a force-based
//! position motor whose torque/force is capped at the URDF effort limit.

use nalgebra::{Point3, Vector3};
use rapier3d::prelude::*;

use super::{Contact, ObjectEnergy, PhysicsEngine, PhysicsSettings};
use crate::base::error::{Error, Result};
use crate::base::math::{from_gvec, from_pose, rotation_x_to, to_gvec, to_pose, Iso};
use crate::model::robot::{JointKind, Robot};
use crate::model::scene::Scene;

/// What a collider belongs to, packed into its `user_data`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Owner {
    Table,
    Object { part: usize },
    Robot { link: usize },
}

impl Owner {
    fn encode(self) -> u128 {
        match self {
            Owner::Table => 0,
            Owner::Object { part } => (1 << 32) | part as u128,
            Owner::Robot { link } => (2 << 32) | link as u128,
        }
    }
    fn decode(v: u128) -> Self {
        let idx = (v & 0xffff_ffff) as usize;
        match v >> 32 {
            1 => Owner::Object { part: idx },
            2 => Owner::Robot { link: idx },
            _ => Owner::Table,
        }
    }
}

/// Each robot link's body and its pose in that body.
type LinkBodies = Vec<(RigidBodyHandle, Iso)>;

struct MotorJoint {
    handle: MultibodyJointHandle,
    /// Index of the URDF joint, and the joint it mimics (if any).
    joint: usize,
    mimic: Option<crate::model::robot::Mimic>,
    dof: usize,
    axis: JointAxis,
    stiffness: f32,
    damping: f32,
}

pub struct RapierEngine {
    world: PhysicsWorld,
    object: RigidBodyHandle,
    object_colliders: Vec<ColliderHandle>,
    /// For each URDF link: its rigid body and body_from_link.
    link_bodies: Vec<(RigidBodyHandle, Iso)>,
    motors: Vec<MotorJoint>,
    dof_count: usize,
    /// Armature per robot DOF, and the same laid out in multibody DOF order.
    dof_armature: Vec<f64>,
    armature: Vec<f64>,
    time: f64,
}

impl RapierEngine {
    pub fn new(
        scene: &Scene,
        robot: &Robot,
        q0: &[f64],
        settings: &PhysicsSettings,
    ) -> Result<Self> {
        let mut world = world_for(settings);
        insert_table(&mut world, scene);
        let (object, object_colliders) = insert_object(&mut world, scene);
        let (link_bodies, motors) = insert_robot(&mut world, robot, q0, settings)?;
        let model = &robot.model;
        let mut engine = RapierEngine {
            world,
            object,
            object_colliders,
            link_bodies,
            motors,
            dof_count: model.dof_count,
            dof_armature: (0..model.dof_count)
                .map(|d| {
                    if robot.finger_dofs.contains(&d) {
                        robot.control.finger_armature
                    } else {
                        robot.control.arm_armature
                    }
                })
                .collect(),
            armature: Vec::new(),
            time: 0.0,
        };
        engine.set_initial_configuration(q0);
        engine.set_joint_targets(q0, &vec![0.0; q0.len()]);
        Ok(engine)
    }

    /// Puts the multibody at `q0`. The first forward-kinematics pass fixes the root's DOF count (right
    /// after insertion rapier still counts free-root DOFs), then displacements land in the right slots.
    fn set_initial_configuration(&mut self, q0: &[f64]) {
        let Some(first) = self.motors.first().map(|m| m.handle) else {
            return;
        };
        let w = &mut self.world;
        // Each motor's link id inside the one robot multibody.
        let ids: Vec<(usize, usize)> = self
            .motors
            .iter()
            .filter_map(|m| w.multibody_joints.get(m.handle).map(|(_, id)| (id, m.dof)))
            .collect();
        let link_id = |joint: usize| {
            self.motors
                .iter()
                .find(|m| m.joint == joint)
                .and_then(|m| w.multibody_joints.get(m.handle))
                .map(|(_, id)| id)
        };
        let couplings: Vec<(usize, usize, f64, f64, usize)> = self
            .motors
            .iter()
            .filter_map(|m| {
                let mimic = m.mimic?;
                let axis = match m.axis {
                    JointAxis::AngX => 3,
                    _ => 0,
                };
                Some((
                    link_id(mimic.joint)?,
                    link_id(m.joint)?,
                    mimic.multiplier,
                    mimic.offset,
                    axis,
                ))
            })
            .collect();
        let Some((mb, _)) = w.multibody_joints.get_mut(first) else {
            return;
        };
        mb.set_self_contacts_enabled(false);
        // URDF mimic joints (the Franka's second finger, a hand's coupled distal joints) become
        // holonomic couplings q_follower = multiplier · q_leader + offset, solved with the contacts
        // like a rack or tendon would be. Without one, two independently force-limited fingers let
        // a squeezed box drift sideways in the hand (10 mm in 2 s under a 0.6 mrad tilt).
        for &(leader, follower, multiplier, offset, axis) in &couplings {
            mb.add_dof_coupling(MultibodyDofCoupling {
                link1: leader,
                dof1: 0,
                axis1: axis,
                link2: follower,
                dof2: 0,
                axis2: axis,
                coeff: multiplier as f32,
                offset: offset as f32,
            });
        }
        mb.forward_kinematics(&w.bodies, true);
        let mut disp = vec![0.0f32; mb.ndofs()];
        self.armature = vec![0.0; mb.ndofs()];
        for (id, dof) in ids {
            if let Some(link) = mb.link(id) {
                disp[link.assembly_id()] = q0[dof] as f32;
                self.armature[link.assembly_id()] = self.dof_armature[dof];
            }
        }
        // Reflected rotor inertia of the drives (MuJoCo's `armature`), per DOF.
        let armature = mb.armature_mut();
        for (slot, &a) in armature.iter_mut().zip(&self.armature) {
            *slot = a as f32;
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&w.bodies, true);
        mb.update_rigid_bodies(&mut w.bodies, true);
        w.bodies
            .propagate_modified_body_positions_to_colliders(&mut w.colliders);
    }

    fn collider_owner(&self, h: ColliderHandle) -> Option<Owner> {
        self.world
            .colliders
            .get(h)
            .map(|c| Owner::decode(c.user_data))
    }
}

fn finite(p: &Pose) -> bool {
    p.translation.is_finite() && p.rotation.is_finite()
}

/// An empty world with the settings' gravity, step and contact model.
fn world_for(settings: &PhysicsSettings) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -settings.gravity as f32);
    let ip = &mut world.integration_parameters;
    ip.dt = settings.dt as f32;
    ip.contact_softness = SpringCoefficients::new(
        settings.contact_natural_frequency as f32,
        settings.contact_damping_ratio as f32,
    );
    ip.static_contact_softness = SpringCoefficients::new(
        settings.fixed_contact_natural_frequency as f32,
        settings.fixed_contact_damping_ratio as f32,
    );
    ip.num_solver_iterations = settings.solver_iterations;
    ip.contact_recycling = settings.contact_recycling;
    // One manifold per collider pair as produced by the narrow phase, so contact impulses are read
    // from the manifolds we iterate.
    ip.contact_clustering = false;
    world
}

fn insert_table(world: &mut PhysicsWorld, scene: &Scene) {
    let (table_pose, table_shape) = scene.layout.table_shape();
    let table = world
        .bodies
        .insert(RigidBodyBuilder::fixed().pose(to_pose(&table_pose)));
    world.colliders.insert_with_parent(
        ColliderBuilder::new(table_shape)
            .friction(scene.layout.table.friction as f32)
            .user_data(Owner::Table.encode()),
        table,
        &mut world.bodies,
    );
}

/// The object: one dynamic body, one collider per part shape, each part at its own density so the
/// part masses come out as specified.
fn insert_object(
    world: &mut PhysicsWorld,
    scene: &Scene,
) -> (RigidBodyHandle, Vec<ColliderHandle>) {
    let object = world.bodies.insert(
        RigidBodyBuilder::dynamic()
            .pose(to_pose(&scene.world_from_object))
            .can_sleep(false),
    );
    let mut colliders = Vec::new();
    for (pi, part) in scene.object.parts.iter().enumerate() {
        let density = part.density() as f32;
        for (local, shape) in &part.shapes {
            let h = world.colliders.insert_with_parent(
                // A mesh piece's many-sided faces get contacts across the face, not at one corner.
                ColliderBuilder::new(super::wide_faces::widen(shape))
                    .position(to_pose(local))
                    .density(density)
                    .friction(part.friction as f32)
                    .restitution(scene.object.restitution as f32)
                    .user_data(Owner::Object { part: pi }.encode()),
                object,
                &mut world.bodies,
            );
            colliders.push(h);
        }
    }
    (object, colliders)
}

/// The robot as one multibody: a body per rigid group of links, a force-limited motor per movable
/// joint. Returns each link's body and pose in it, and the motors.
fn insert_robot(
    world: &mut PhysicsWorld,
    robot: &Robot,
    q0: &[f64],
    settings: &PhysicsSettings,
) -> Result<(LinkBodies, Vec<MotorJoint>)> {
    let model = &robot.model;
    let mut groups = Groups {
        robot,
        base_poses: model.link_poses(q0),
        settings,
        link_bodies: vec![None; model.links.len()],
    };
    groups.insert(world, 0, true);
    let mut motors = Vec::new();
    for (joint_index, joint) in model
        .joints
        .iter()
        .enumerate()
        .filter(|(_, j)| j.kind != JointKind::Fixed)
    {
        let child_body = groups.insert(world, joint.child, false);
        let (parent_body, body_from_parent) =
            groups.link_bodies[joint.parent].ok_or_else(|| Error::Physics {
                message: format!("joint {} has no parent body", joint.name),
            })?;
        motors.push(insert_motor(
            world,
            robot,
            joint_index,
            (parent_body, &body_from_parent),
            child_body,
        )?);
    }
    let link_bodies = groups
        .link_bodies
        .into_iter()
        .enumerate()
        .map(|(l, b)| {
            b.ok_or_else(|| Error::Physics {
                message: format!("link {} has no body", model.links[l].name),
            })
        })
        .collect::<Result<_>>()?;
    Ok((link_bodies, motors))
}

/// The rigid groups of a robot's links as bodies, built one group at a time.
struct Groups<'a> {
    robot: &'a Robot,
    /// Every link's pose in the base frame at the initial configuration.
    base_poses: Vec<Iso>,
    settings: &'a PhysicsSettings,
    /// Each link's body and its pose in that body, once inserted.
    link_bodies: Vec<Option<(RigidBodyHandle, Iso)>>,
}

impl Groups<'_> {
    /// Inserts the rigid group rooted at `root_link` (fixed for the base) with its mass and colliders.
    fn insert(
        &mut self,
        world: &mut PhysicsWorld,
        root_link: usize,
        fixed: bool,
    ) -> RigidBodyHandle {
        let model = &self.robot.model;
        let group = model.rigid_group(root_link);
        let world_from_root = self.robot.world_from_base * self.base_poses[root_link];
        let builder = if fixed {
            RigidBodyBuilder::fixed()
        } else {
            RigidBodyBuilder::dynamic()
        };
        let body = world.bodies.insert(
            builder
                .pose(to_pose(&world_from_root))
                .additional_mass_properties(self.mass(root_link, &group))
                .can_sleep(false),
        );
        for &l in &group {
            let root_from_link = self.base_poses[root_link].inverse() * self.base_poses[l];
            for c in &model.links[l].collisions {
                let (shape, root_from_shape) = c.posed(&root_from_link);
                world.colliders.insert_with_parent(
                    ColliderBuilder::new(shape)
                        .contact_skin(self.settings.robot_contact_skin as f32)
                        .position(to_pose(&root_from_shape))
                        .density(0.0)
                        .friction(self.settings.robot_friction as f32)
                        .user_data(Owner::Robot { link: l }.encode()),
                    body,
                    &mut world.bodies,
                );
            }
            self.link_bodies[l] = Some((body, root_from_link));
        }
        body
    }

    /// The group's mass properties from its links' URDF inertials, in the root link's frame.
    fn mass(&self, root_link: usize, group: &[usize]) -> MassProperties {
        let model = &self.robot.model;
        let mut mprops = MassProperties::default();
        for &l in group {
            let root_from_link = self.base_poses[root_link].inverse() * self.base_poses[l];
            if let Some(i) = &model.links[l].inertial {
                let m = i.inertia.map(|v| v as f32);
                let inertia = Mat3::from_cols_array(&[
                    m[(0, 0)],
                    m[(1, 0)],
                    m[(2, 0)],
                    m[(0, 1)],
                    m[(1, 1)],
                    m[(2, 1)],
                    m[(0, 2)],
                    m[(1, 2)],
                    m[(2, 2)],
                ]);
                mprops +=
                    MassProperties::with_inertia_matrix(to_gvec(&i.com), i.mass as f32, inertia)
                        .transform_by(&to_pose(&root_from_link));
            }
        }
        mprops
    }
}

/// The multibody joint of URDF joint `joint_index`, with its position servo as a force-limited motor.
fn insert_motor(
    world: &mut PhysicsWorld,
    robot: &Robot,
    joint_index: usize,
    (parent_body, body_from_parent): (RigidBodyHandle, &Iso),
    child_body: RigidBodyHandle,
) -> Result<MotorJoint> {
    let joint = &robot.model.joints[joint_index];
    let x_to_axis = rotation_x_to(&joint.axis.into_inner());
    let frame1 =
        body_from_parent * joint.parent_from_joint * Iso::from_parts(Default::default(), x_to_axis);
    let frame2 = Iso::from_parts(Default::default(), x_to_axis);
    let (locked, axis) = match joint.kind {
        JointKind::Revolute => (JointAxesMask::LOCKED_REVOLUTE_AXES, JointAxis::AngX),
        _ => (JointAxesMask::LOCKED_PRISMATIC_AXES, JointAxis::LinX),
    };
    let (k, c) = robot.servo_gains(joint);
    let mut data = GenericJointBuilder::new(locked)
        .local_frame1(to_pose(&frame1))
        .local_frame2(to_pose(&frame2))
        .motor_model(axis, MotorModel::ForceBased)
        .motor_max_force(axis, joint.effort as f32)
        .build();
    data.set_motor(axis, 0.0, 0.0, k as f32, c as f32);
    if joint.lower.is_finite() && joint.upper.is_finite() {
        data.set_limits(axis, [joint.lower as f32, joint.upper as f32]);
    }
    let handle = world
        .multibody_joints
        .insert(parent_body, child_body, data, true)
        .ok_or_else(|| Error::Physics {
            message: format!("rapier refused multibody joint {}", joint.name),
        })?;
    Ok(MotorJoint {
        handle,
        joint: joint_index,
        mimic: joint.mimic,
        dof: joint.dof.ok_or_else(|| Error::Physics {
            message: format!("movable joint {} has no DOF", joint.name),
        })?,
        axis,
        stiffness: k as f32,
        damping: c as f32,
    })
}

impl PhysicsEngine for RapierEngine {
    fn name(&self) -> &'static str {
        "rapier"
    }

    fn dt(&self) -> f64 {
        self.world.integration_parameters.dt as f64
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn step(&mut self) -> Result<()> {
        self.world.step();
        self.time += self.dt();
        let ok = finite(self.world.bodies[self.object].position())
            && self
                .link_bodies
                .iter()
                .all(|(b, _)| finite(self.world.bodies[*b].position()));
        if ok {
            Ok(())
        } else {
            Err(Error::Physics {
                message: format!("non-finite body pose at t = {:.3} s", self.time),
            })
        }
    }

    fn set_joint_targets(&mut self, q: &[f64], qd: &[f64]) {
        for m in &self.motors {
            if let Some((mb, id)) = self.world.multibody_joints.get_mut(m.handle) {
                if let Some(link) = mb.link_mut(id) {
                    link.joint.data.set_motor(
                        m.axis,
                        q[m.dof] as f32,
                        qd[m.dof] as f32,
                        m.stiffness,
                        m.damping,
                    );
                }
            }
        }
    }

    fn joint_positions(&self) -> Vec<f64> {
        let mut q = vec![0.0; self.dof_count];
        for m in &self.motors {
            if let Some((mb, id)) = self.world.multibody_joints.get(m.handle) {
                if let Some(link) = mb.link(id) {
                    let c = link.joint().coords();
                    q[m.dof] = match m.axis {
                        JointAxis::AngX => c[3] as f64,
                        _ => c[0] as f64,
                    };
                }
            }
        }
        q
    }

    fn link_poses(&self) -> Vec<Iso> {
        self.link_bodies
            .iter()
            .map(|(b, body_from_link)| from_pose(self.world.bodies[*b].position()) * body_from_link)
            .collect()
    }

    fn object_pose(&self) -> Iso {
        from_pose(self.world.bodies[self.object].position())
    }

    fn object_velocity(&self) -> (Vector3<f64>, Vector3<f64>) {
        let b = &self.world.bodies[self.object];
        (from_gvec(b.linvel()), from_gvec(b.angvel()))
    }

    fn set_gravity(&mut self, gravity: Vector3<f64>) {
        self.world.gravity = to_gvec(&gravity);
    }

    fn object_energy(&self) -> ObjectEnergy {
        let b = &self.world.bodies[self.object];
        let m = b.mass() as f64;
        let v = from_gvec(b.linvel());
        // ½ Σ Iᵢ (ω·eᵢ)² over the principal axes eᵢ.
        let local = &b.mass_properties().local_mprops;
        let body_from_principal = b.rotation() * local.principal_inertia_local_frame;
        let w_principal = body_from_principal.inverse() * b.angvel();
        let i = local.principal_inertia();
        let rot_ke = 0.5
            * (i.x * w_principal.x * w_principal.x
                + i.y * w_principal.y * w_principal.y
                + i.z * w_principal.z * w_principal.z) as f64;
        let com = from_gvec(b.center_of_mass());
        let g = from_gvec(self.world.gravity);
        ObjectEnergy {
            kinetic: 0.5 * m * v.norm_squared() + rot_ke,
            potential: -m * g.dot(&com),
        }
    }

    fn robot_object_contacts(&self) -> Vec<Contact> {
        let mut out = Vec::new();
        for &h in &self.object_colliders {
            let Some(Owner::Object { part }) = self.collider_owner(h) else {
                continue;
            };
            for pair in self.world.narrow_phase.contact_pairs_with(h) {
                let object_is_first = pair.collider1 == h;
                let other = if object_is_first {
                    pair.collider2
                } else {
                    pair.collider1
                };
                let Some(Owner::Robot { link }) = self.collider_owner(other) else {
                    continue;
                };
                // Only solver contacts become `Contact`s: skip the depth query for pairs without.
                if pair
                    .manifolds()
                    .iter()
                    .all(|m| m.data.solver_contacts.is_empty())
                {
                    continue;
                }
                let (Some(c1), Some(c2)) = (
                    self.world.colliders.get(pair.collider1),
                    self.world.colliders.get(pair.collider2),
                ) else {
                    continue;
                };
                // Penetration that two independent algorithms agree on: the narrow phase's manifold
                // (polygonal feature maps) and a GJK/EPA contact query on the posed shapes. Each of
                // them misreports some capsule–cuboid poses: a manifold put points 23 mm "deep" while
                // both pads sat on a 16 mm handle's surface, and the query called a pad 26 mm deep
                // that was 0.99 mm clear (checked by hand) while the manifold said 1.1 mm. A real
                // penetration shows in both.
                let query_depth = parry3d::query::contact(
                    c1.position(),
                    c1.shape(),
                    c2.position(),
                    c2.shape(),
                    0.0,
                )
                .ok()
                .flatten()
                .map_or(0.0, |c| (-c.dist as f64).max(0.0));
                let manifold_depth = pair
                    .manifolds()
                    .iter()
                    .flat_map(|m| m.points.iter())
                    .map(|p| -p.dist as f64)
                    .fold(0.0, f64::max);
                let pair_depth = query_depth.min(manifold_depth);
                for manifold in pair.manifolds() {
                    let n = from_gvec(manifold.data.normal);
                    let normal_into_object = if object_is_first { -n } else { n };
                    // Only the points the solver used this step: a manifold keeps tracked points
                    // that are not solver contacts, and their `impulse` is last step's (stale),
                    // which read a 70 N grip on a capsule as 97 N.
                    for sc in &manifold.data.solver_contacts {
                        let id = (sc.contact_id[0] & !NEW_CONTACT_BIT) as usize;
                        let Some(p) = manifold.points.get(id) else {
                            continue;
                        };
                        if p.dist > 0.001 {
                            continue;
                        }
                        let world_p = c1.position().transform_point(p.local_p1);
                        out.push(Contact {
                            robot_link: link,
                            part,
                            point: Point3::from(from_gvec(world_p)),
                            normal_into_object,
                            depth: pair_depth,
                            impulse: p.data.impulse as f64,
                        });
                    }
                }
            }
        }
        out
    }
}
