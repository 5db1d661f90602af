//! Robots: the kinematic tree read from URDF, its configuration (`robot.toml`), forward kinematics, the
//! arm's serial chain and inverse kinematics behind the [`InverseKinematics`] trait.

pub mod bounds;
mod ik;
mod ur_ik;
mod urdf;
mod urdf_check;

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Matrix6xX, Point3, Unit, Vector3};
use serde::Deserialize;

pub use ik::{DlsIk, InverseKinematics};
pub use ur_ik::UrAnalyticIk;

use crate::base::error::{Error, Result};
use crate::base::math::{Iso, PoseSpec};

mod file;
pub use file::*;

mod hand;
use hand::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Fixed,
    Revolute,
    Prismatic,
}

#[derive(Debug, Clone, Copy)]
pub struct Mimic {
    pub joint: usize,
    pub multiplier: f64,
    pub offset: f64,
}

#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    pub parent: usize,
    pub child: usize,
    /// The joint frame at zero displacement, in the parent link's frame (the URDF `<origin>`).
    pub parent_from_joint: Iso,
    pub axis: Unit<Vector3<f64>>,
    pub lower: f64,
    pub upper: f64,
    /// Effort limit: N·m (revolute) or N (prismatic).
    pub effort: f64,
    pub velocity: f64,
    /// Index into the robot's joint-position vector, for movable joints.
    pub dof: Option<usize>,
    pub mimic: Option<Mimic>,
}

impl Joint {
    /// parent_from_child for displacement `q`.
    pub fn parent_from_child(&self, q: f64) -> Iso {
        match self.kind {
            JointKind::Fixed => self.parent_from_joint,
            JointKind::Revolute => {
                self.parent_from_joint * Iso::rotation(self.axis.into_inner() * q)
            }
            JointKind::Prismatic => {
                self.parent_from_joint
                    * Iso::translation(self.axis.x * q, self.axis.y * q, self.axis.z * q)
            }
        }
    }
}

#[derive(Debug, Clone)]
pub struct Inertial {
    pub mass: f64,
    /// Centre of mass in the link frame.
    pub com: Vector3<f64>,
    /// Inertia about the COM, in the link frame's axes.
    pub inertia: Matrix3<f64>,
}

#[derive(Debug, Clone)]
pub enum CollisionGeometry {
    Box {
        half_extents: Vector3<f64>,
    },
    /// Axis along the shape frame's z (URDF convention).
    Cylinder {
        radius: f64,
        half_length: f64,
    },
    /// Axis along z; `half_length` is half the cylindrical part.
    Capsule {
        radius: f64,
        half_length: f64,
    },
    Sphere {
        radius: f64,
    },
}

#[derive(Debug, Clone)]
pub struct CollisionShape {
    pub name: String,
    pub link_from_shape: Iso,
    pub geometry: CollisionGeometry,
}

impl CollisionShape {
    /// The parry shape and its pose in `frame` when the link sits at `frame_from_link`.
    pub fn posed(&self, frame_from_link: &Iso) -> (parry3d::shape::SharedShape, Iso) {
        let (shape, shape_from_parry) = self.to_parry();
        (
            shape,
            frame_from_link * self.link_from_shape * shape_from_parry,
        )
    }

    /// The parry shape, posed in the shape frame (parry cylinders run along y, so they are returned
    /// together with the rotation that turns them onto z).
    pub fn to_parry(&self) -> (parry3d::shape::SharedShape, Iso) {
        use parry3d::shape::SharedShape;
        let y_to_z = Iso::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
        match &self.geometry {
            CollisionGeometry::Box { half_extents: h } => (
                SharedShape::cuboid(h.x as f32, h.y as f32, h.z as f32),
                Iso::identity(),
            ),
            CollisionGeometry::Cylinder {
                radius,
                half_length,
            } => (
                SharedShape::cylinder(*half_length as f32, *radius as f32),
                y_to_z,
            ),
            CollisionGeometry::Capsule {
                radius,
                half_length,
            } => (
                SharedShape::capsule_z(*half_length as f32, *radius as f32),
                Iso::identity(),
            ),
            CollisionGeometry::Sphere { radius } => {
                (SharedShape::ball(*radius as f32), Iso::identity())
            }
        }
    }

    /// Half extents of the shape's bounding box in the shape frame.
    pub fn half_extents(&self) -> Vector3<f64> {
        match &self.geometry {
            CollisionGeometry::Box { half_extents } => *half_extents,
            CollisionGeometry::Cylinder {
                radius,
                half_length,
            } => Vector3::new(*radius, *radius, *half_length),
            CollisionGeometry::Capsule {
                radius,
                half_length,
            } => Vector3::new(*radius, *radius, half_length + radius),
            CollisionGeometry::Sphere { radius } => Vector3::repeat(*radius),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Link {
    pub name: String,
    pub inertial: Option<Inertial>,
    pub collisions: Vec<CollisionShape>,
}

/// A robot's kinematic tree. Links are in topological order (link 0 is the root); `joints[k]` has
/// `child > parent`, and joints are ordered by child.
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub name: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
    /// Number of movable joints (the length of a full joint-position vector).
    pub dof_count: usize,
}

impl RobotModel {
    pub fn from_urdf(path: &Path) -> Result<Self> {
        urdf::load(path)
    }

    /// A model from URDF text (errors name `path`).
    pub fn from_urdf_str(text: &str, path: &Path) -> Result<Self> {
        urdf::from_str(text, path)
    }

    /// Mounts `tool` (another model: a hand on an arm's flange) on `parent_link` through a fixed joint
    /// named `joint_name` at `parent_from_tool_root` (an adapter plate). The tool's links, joints and
    /// DOFs are appended with their indices shifted, so the tree stays in topological order and the
    /// arm's joint vector is a prefix of the combined one. A link or joint name used by both models
    /// is an error naming it.
    pub fn attach(
        &mut self,
        tool: &RobotModel,
        parent_link: usize,
        joint_name: &str,
        parent_from_tool_root: Iso,
    ) -> Result<()> {
        let clash = |what: &str, name: &str| Error::Kinematics {
            message: format!(
                "attaching {} to {}: both have a {what} named {name}",
                tool.name, self.name
            ),
        };
        if let Some(l) = tool
            .links
            .iter()
            .find(|l| self.link_index(&l.name).is_some())
        {
            return Err(clash("link", &l.name));
        }
        let names = std::iter::once(joint_name).chain(tool.joints.iter().map(|j| j.name.as_str()));
        for name in names {
            if self.joint_index(name).is_some() {
                return Err(clash("joint", name));
            }
        }
        if parent_link >= self.links.len() {
            return Err(Error::Kinematics {
                message: format!("{} has no link {parent_link}", self.name),
            });
        }
        let (link_offset, joint_offset, dof_offset) =
            (self.links.len(), self.joints.len() + 1, self.dof_count);
        self.joints.push(Joint {
            name: joint_name.to_string(),
            kind: JointKind::Fixed,
            parent: parent_link,
            child: link_offset,
            parent_from_joint: parent_from_tool_root,
            axis: Vector3::z_axis(),
            lower: 0.0,
            upper: 0.0,
            effort: 0.0,
            velocity: 0.0,
            dof: None,
            mimic: None,
        });
        self.links.extend(tool.links.iter().cloned());
        self.joints.extend(tool.joints.iter().map(|j| Joint {
            parent: j.parent + link_offset,
            child: j.child + link_offset,
            dof: j.dof.map(|d| d + dof_offset),
            mimic: j.mimic.map(|m| Mimic {
                joint: m.joint + joint_offset,
                ..m
            }),
            ..j.clone()
        }));
        self.dof_count += tool.dof_count;
        Ok(())
    }

    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The joint whose child is `link`, if any.
    pub fn parent_joint(&self, link: usize) -> Option<&Joint> {
        self.joints.iter().find(|j| j.child == link)
    }

    /// base_from_link for every link, for a full joint-position vector `q` (length `dof_count`).
    pub fn link_poses(&self, q: &[f64]) -> Vec<Iso> {
        let mut poses = vec![Iso::identity(); self.links.len()];
        for j in &self.joints {
            let v = self.joint_value(j, q);
            poses[j.child] = poses[j.parent] * j.parent_from_child(v);
        }
        poses
    }

    /// The displacement of joint `j` under `q`, honouring mimic joints.
    pub fn joint_value(&self, j: &Joint, q: &[f64]) -> f64 {
        if let Some(m) = j.mimic {
            let leader = &self.joints[m.joint];
            return m.multiplier * self.joint_value(leader, q) + m.offset;
        }
        j.dof.map(|d| q[d]).unwrap_or(0.0)
    }

    /// Links from the root to `tip` (inclusive), as joint indices along the path.
    pub fn path_to(&self, tip: usize) -> Vec<usize> {
        let mut path = Vec::new();
        let mut link = tip;
        while let Some(k) = self.joints.iter().position(|j| j.child == link) {
            path.push(k);
            link = self.joints[k].parent;
        }
        path.reverse();
        path
    }

    /// The set of links rigidly attached to `link` through fixed joints, `link` first.
    pub fn rigid_group(&self, link: usize) -> Vec<usize> {
        let mut group = vec![link];
        let mut k = 0;
        while k < group.len() {
            let l = group[k];
            for j in &self.joints {
                if j.parent == l && j.kind == JointKind::Fixed {
                    group.push(j.child);
                }
            }
            k += 1;
        }
        group
    }
}

/// A serial chain from the robot base to a tool frame: the part of the tree that IK moves.
#[derive(Debug, Clone)]
pub struct SerialChain {
    /// Joint indices along the path from the root to the tip link.
    pub path: Vec<usize>,
    /// For each movable joint on the path, its index in the full joint vector.
    pub dofs: Vec<usize>,
    pub tip_from_tool: Iso,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl SerialChain {
    pub fn new(model: &RobotModel, tip_link: usize, tip_from_tool: Iso) -> Self {
        let path = model.path_to(tip_link);
        let dofs: Vec<usize> = path.iter().filter_map(|&k| model.joints[k].dof).collect();
        let (lower, upper) = path
            .iter()
            .filter(|&&k| model.joints[k].dof.is_some())
            .map(|&k| (model.joints[k].lower, model.joints[k].upper))
            .unzip();
        SerialChain {
            path,
            dofs,
            tip_from_tool,
            lower,
            upper,
        }
    }

    /// The chain's movable joints, root first: the order of its DOFs.
    pub fn movable_joints<'a>(
        &'a self,
        model: &'a RobotModel,
    ) -> impl Iterator<Item = &'a Joint> + 'a {
        self.path
            .iter()
            .map(|&k| &model.joints[k])
            .filter(|j| j.dof.is_some())
    }

    pub fn ndof(&self) -> usize {
        self.dofs.len()
    }

    /// base_from_tool for chain joint values `q` (length `ndof`).
    pub fn forward(&self, model: &RobotModel, q: &[f64]) -> Iso {
        let mut pose = Iso::identity();
        let mut i = 0;
        for &k in &self.path {
            let j = &model.joints[k];
            let v = if j.dof.is_some() {
                i += 1;
                q[i - 1]
            } else {
                0.0
            };
            pose *= j.parent_from_child(v);
        }
        pose * self.tip_from_tool
    }

    /// base_from_tool and the geometric Jacobian (rows: linear then angular velocity, base frame).
    pub fn forward_with_jacobian(&self, model: &RobotModel, q: &[f64]) -> (Iso, Matrix6xX<f64>) {
        let mut pose = Iso::identity();
        let mut axes: Vec<(Point3<f64>, Vector3<f64>, JointKind)> = Vec::with_capacity(self.ndof());
        let mut i = 0;
        for &k in &self.path {
            let j = &model.joints[k];
            let v = if j.dof.is_some() {
                let frame = pose * j.parent_from_joint;
                axes.push((
                    Point3::from(frame.translation.vector),
                    frame.rotation * j.axis.into_inner(),
                    j.kind,
                ));
                i += 1;
                q[i - 1]
            } else {
                0.0
            };
            pose *= j.parent_from_child(v);
        }
        let tool = pose * self.tip_from_tool;
        let p = Point3::from(tool.translation.vector);
        let mut jac = Matrix6xX::zeros(self.ndof());
        for (c, (o, z, kind)) in axes.iter().enumerate() {
            let (lin, ang) = match kind {
                JointKind::Revolute => (z.cross(&(p - o)), *z),
                _ => (*z, Vector3::zeros()),
            };
            jac.fixed_view_mut::<3, 1>(0, c).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, c).copy_from(&ang);
        }
        (tool, jac)
    }
}

// ---------------------------------------------------------------------------------------------
/// What the arm carries.
#[derive(Debug, Clone)]
pub enum EndEffector {
    ParallelJaw(GripperSpec),
    Dexterous(DexterousHand),
}

/// A dexterous hand resolved against the robot's model.
#[derive(Debug, Clone)]
pub struct DexterousHand {
    pub palm_link: usize,
    pub fingers: Vec<Finger>,
    pub stop_effort_fraction: f64,
    pub close_overshoot: f64,
    pub squeeze_effort_fraction: f64,
    pub distal_coupling: file::DistalCoupling,
    /// N m/rad on each tendon-driven joint (see [`DexterousSpec::tendon_spring`]).
    pub tendon_spring: f64,
    pub preshapes: Vec<Preshape>,
}

#[derive(Debug, Clone)]
pub struct Finger {
    pub name: String,
    pub thumb: bool,
    /// Joint indices, knuckle to tip.
    pub joints: Vec<usize>,
    /// Their DOFs (same order).
    pub dofs: Vec<usize>,
    /// The links these joints move (each joint's child).
    pub links: Vec<usize>,
}

#[derive(Debug, Clone)]
pub struct Preshape {
    pub name: String,
    /// Indices into [`DexterousHand::fingers`] of the fingers that close.
    pub fingers: Vec<usize>,
    /// Approach direction in the palm frame (unit).
    pub approach: Vector3<f64>,
    /// Full joint vectors (arm entries 0): open, and fully closed.
    pub open: Vec<f64>,
    pub closed: Vec<f64>,
}

impl DexterousHand {
    /// Every link of the hand that belongs to a finger, with the finger's index.
    pub fn finger_of_link(&self, link: usize) -> Option<usize> {
        self.fingers.iter().position(|f| f.links.contains(&link))
    }
}

/// A robot ready to simulate: model, the arm chain to the TCP, camera mount and controller settings.
#[derive(Debug, Clone)]
pub struct Robot {
    pub name: String,
    pub dir: PathBuf,
    pub model: RobotModel,
    pub arm: SerialChain,
    pub ik_kind: IkKind,
    /// Full joint vector at the start of an episode.
    pub home: Vec<f64>,
    pub camera_link: usize,
    /// The wrist camera's rig (mode, intrinsics, baseline, projector, disparity range, units).
    pub camera: crate::model::camera::CameraSpec,
    pub tcp_link: usize,
    pub tip_from_tcp: Iso,
    pub end_effector: EndEffector,
    /// The DOFs of the gripper or hand (servoed with the finger gains).
    pub finger_dofs: Vec<usize>,
    pub control: ControlSpec,
    pub observe: ObserveSpec,
    /// mount_from_base, from `robot.toml` (identity when the base sits on the mount).
    pub mount_from_base: Iso,
    /// world_from_base = world_from_mount (from the scene) · mount_from_base.
    pub world_from_base: Iso,
}

/// `robot.toml`'s text, its numbers held to their bounds (the URDFs it names are not read).
fn parse_robot_toml(text: &str, path: &Path) -> Result<RobotFile> {
    crate::base::error::parse_toml_bounded(path, text, &[("", bounds::ROBOT_RULES)])
}

/// Whether `text` is a `robot.toml` whose every number is in range (fuzzing, `partgrasp` tooling).
pub fn check_robot_toml(text: &str, path: &Path) -> Result<()> {
    parse_robot_toml(text, path).map(|_| ())
}

impl Robot {
    /// Loads `<dir>/robot.toml` and the URDFs it names.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join("robot.toml");
        let file = parse_robot_toml(&crate::base::error::read_input(&path)?, &path)?;
        let mut model = RobotModel::from_urdf(&dir.join(&file.urdf))?;
        for (i, a) in file.attach.iter().enumerate() {
            let tool = RobotModel::from_urdf(&dir.join(&a.urdf))?;
            let parent = model.link_index(&a.parent).ok_or_else(|| {
                Error::invalid(
                    &path,
                    format!("attach[{i}].parent"),
                    format!("a link of the robot so far, not `{}`", a.parent),
                )
            })?;
            model
                .attach(&tool, parent, &a.joint, a.pose.to_iso())
                .map_err(|e| Error::invalid(&path, format!("attach[{i}]"), e.to_string()))?;
        }
        let link = |field: &str, name: &str| {
            model.link_index(name).ok_or_else(|| {
                Error::invalid(&path, field, format!("a link of the URDF, not `{name}`"))
            })
        };
        let tcp_link = link("tcp.link", &file.tcp.link)?;
        let camera_link = link("camera.frame", &file.camera.frame)?;
        file.camera
            .validate()
            .map_err(|(field, expected)| Error::invalid(&path, field, expected))?;
        let arm = SerialChain::new(&model, tcp_link, file.tcp.pose.to_iso());
        let chain_names: Vec<&str> = arm
            .movable_joints(&model)
            .map(|j| j.name.as_str())
            .collect();
        if chain_names
            != file
                .arm_joints
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>()
        {
            return Err(Error::invalid(
                &path,
                "arm_joints",
                format!(
                    "the movable joints from the root to the TCP link, in order: {chain_names:?}"
                ),
            ));
        }
        if file.home.len() != arm.ndof() {
            return Err(Error::invalid(
                &path,
                "home",
                format!("{} arm joint positions", arm.ndof()),
            ));
        }
        let mut home = vec![0.0; model.dof_count];
        for (i, &d) in arm.dofs.iter().enumerate() {
            let (lo, hi) = (arm.lower[i], arm.upper[i]);
            if !(lo..=hi).contains(&file.home[i]) {
                return Err(Error::invalid(
                    &path,
                    format!("home[{i}]"),
                    format!("within the joint limits [{lo}, {hi}]"),
                ));
            }
            home[d] = file.home[i];
        }
        let (end_effector, finger_dofs) = match (file.gripper, file.hand) {
            (Some(gripper), None) => {
                let mut finger_dofs = Vec::new();
                for name in &gripper.joints {
                    let j = model
                        .joint_index(name)
                        .map(|k| &model.joints[k])
                        .filter(|j| j.kind == JointKind::Prismatic)
                        .ok_or_else(|| {
                            Error::invalid(
                                &path,
                                "gripper.joints",
                                format!("prismatic joints of the URDF, not `{name}`"),
                            )
                        })?;
                    finger_dofs.push(j.dof.expect("prismatic joints are movable"));
                }
                if !(gripper.max_width > 0.0 && gripper.max_force > 0.0) {
                    return Err(Error::invalid(
                        &path,
                        "gripper",
                        "positive max_width and max_force",
                    ));
                }
                for &d in &finger_dofs {
                    home[d] = gripper.max_width / 2.0;
                }
                (EndEffector::ParallelJaw(gripper), finger_dofs)
            }
            (None, Some(hand)) => {
                let hand = resolve_hand(&model, &hand, &path)?;
                // The held joints (a wrist) are not finger DOFs: they get the arm's stiff servos.
                let mut dofs: Vec<usize> = hand
                    .fingers
                    .iter()
                    .flat_map(|f| f.dofs.iter().copied())
                    .collect();
                dofs.sort_unstable();
                (EndEffector::Dexterous(hand), dofs)
            }
            _ => {
                return Err(Error::invalid(
                    &path,
                    "gripper / hand",
                    "exactly one of a [gripper] (parallel jaw) or a [hand] (dexterous) section",
                ))
            }
        };
        Ok(Robot {
            name: file.name,
            dir: dir.to_path_buf(),
            arm,
            ik_kind: file.ik,
            home,
            camera_link,
            camera: file.camera.clone(),
            tcp_link,
            tip_from_tcp: file.tcp.pose.to_iso(),
            end_effector,
            finger_dofs,
            control: file.control,
            observe: file.observe,
            model,
            mount_from_base: file.base.to_iso(),
            world_from_base: file.base.to_iso(),
        })
    }

    /// The parallel-jaw gripper, if that is what the arm carries.
    pub fn gripper(&self) -> Option<&GripperSpec> {
        match &self.end_effector {
            EndEffector::ParallelJaw(g) => Some(g),
            EndEffector::Dexterous(_) => None,
        }
    }

    /// The dexterous hand, if that is what the arm carries.
    /// The tendon-driven joint pairs `(leader, follower)` (URDF joint indices): each finger joint that
    /// mimics another with multiplier 1 and no offset, when the hand's `distal_coupling` is `tendon`.
    /// Engines with tendons drive each pair's sum with one actuator; the others keep the mimic.
    pub fn tendon_pairs(&self) -> Vec<(usize, usize)> {
        let Some(hand) = self.dexterous() else {
            return Vec::new();
        };
        if hand.distal_coupling != file::DistalCoupling::Tendon {
            return Vec::new();
        }
        self.model
            .joints
            .iter()
            .enumerate()
            .filter(|(_, j)| self.is_finger_joint(j))
            .filter_map(|(k, j)| {
                let m = j.mimic?;
                (m.multiplier == 1.0 && m.offset == 0.0).then_some((m.joint, k))
            })
            .collect()
    }

    pub fn dexterous(&self) -> Option<&DexterousHand> {
        match &self.end_effector {
            EndEffector::Dexterous(h) => Some(h),
            EndEffector::ParallelJaw(_) => None,
        }
    }

    /// The hand part of a full joint vector for a parallel-jaw opening `width` (0 for a dexterous
    /// hand, which has no width: its configurations come from pre-shapes).
    pub fn hand_for_width(&self, width: f64) -> Vec<f64> {
        let mut q = vec![0.0; self.model.dof_count];
        if self.gripper().is_some() {
            for &d in &self.finger_dofs {
                q[d] = width / 2.0;
            }
        }
        q
    }

    /// The hand as it starts an episode (open gripper, flat hand), as a full vector with arm entries 0.
    pub fn open_hand(&self) -> Vec<f64> {
        let mut q = vec![0.0; self.model.dof_count];
        for &d in &self.finger_dofs {
            q[d] = self.home[d];
        }
        q
    }

    /// A full joint vector: the arm at `arm_q`, every other DOF from `hand` (a full vector).
    pub fn with_hand(&self, arm_q: &[f64], hand: &[f64]) -> Vec<f64> {
        let mut q = hand.to_vec();
        for (i, &d) in self.arm.dofs.iter().enumerate() {
            q[d] = arm_q[i];
        }
        q
    }

    /// The arm's inverse-kinematics solver.
    pub fn ik(&self) -> Result<Box<dyn InverseKinematics + Send + Sync>> {
        Ok(match self.ik_kind {
            IkKind::Numeric => Box::new(DlsIk::default()),
            IkKind::UrAnalytic => Box::new(UrAnalyticIk::new(&self.model, &self.arm)?),
        })
    }

    /// Position-servo stiffness and damping of a joint: the arm's, a finger's, or the thumb's.
    pub fn servo_gains(&self, joint: &Joint) -> (f64, f64) {
        let c = &self.control;
        if !self.is_finger_joint(joint) {
            return (c.arm_stiffness, c.arm_damping);
        }
        let on_thumb = joint.dof.is_some_and(|d| {
            self.dexterous()
                .is_some_and(|h| h.fingers.iter().any(|f| f.thumb && f.dofs.contains(&d)))
        });
        match c.thumb_stiffness {
            Some(k) if on_thumb => (k, c.finger_damping),
            _ => (c.finger_stiffness, c.finger_damping),
        }
    }

    /// Whether `joint` drives a gripper finger.
    pub fn is_finger_joint(&self, joint: &Joint) -> bool {
        joint.dof.is_some_and(|d| self.finger_dofs.contains(&d))
    }

    /// The joints that drive the gripper's fingers, in URDF order.
    pub fn finger_joints(&self) -> impl Iterator<Item = &Joint> {
        self.model.joints.iter().filter(|j| self.is_finger_joint(j))
    }

    /// Arm joint values out of a full joint vector.
    pub fn arm_q(&self, q: &[f64]) -> Vec<f64> {
        self.arm.dofs.iter().map(|&d| q[d]).collect()
    }

    /// A full joint vector with the arm set to `arm_q` and a parallel gripper at `width`.
    pub fn full_q(&self, arm_q: &[f64], width: f64) -> Vec<f64> {
        self.with_hand(arm_q, &self.hand_for_width(width))
    }

    /// world_from_tcp for arm joint values.
    pub fn world_from_tcp(&self, arm_q: &[f64]) -> Iso {
        self.world_from_base * self.arm.forward(&self.model, arm_q)
    }

    /// world_from_link for every link.
    pub fn world_link_poses(&self, q: &[f64]) -> Vec<Iso> {
        self.model
            .link_poses(q)
            .into_iter()
            .map(|p| self.world_from_base * p)
            .collect()
    }

    /// tcp_from_camera: constant, since the camera rides on the hand.
    pub fn tcp_from_camera(&self) -> Iso {
        let poses = self.model.link_poses(&self.home);
        let base_from_tcp = poses[self.tcp_link] * self.tip_from_tcp;
        base_from_tcp.inverse() * poses[self.camera_link]
    }
}

/// Sets every mimic joint's DOF to `multiplier · leader + offset` (the controller coupling that
/// matches the physics coupling).
pub fn fill_mimics(model: &RobotModel, q: &mut [f64]) {
    for j in &model.joints {
        if let (Some(_), Some(d)) = (j.mimic, j.dof) {
            q[d] = model.joint_value(j, q);
        }
    }
}
