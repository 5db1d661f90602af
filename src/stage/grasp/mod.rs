//! Grasp generators behind [`GraspGenerator`]. They see what the real robot sees — the observed cloud, the
//! segmenter's mask, the camera position and the calibrated table height — and propose ranked grasps.

mod antipodal;
mod dexterous;
pub mod remote;

use nalgebra::{Point3, Vector3};

pub use crate::base::neighbors::{estimate_normals, VoxelGrid};
pub use antipodal::{AntipodalGenerator, AntipodalSettings};
pub use dexterous::{DexterousGenerator, DexterousSettings, HandModel};

use crate::base::error::Result;
use crate::base::math::Iso;
pub use crate::model::grasp::{GraspCandidate, HandGrasp};
use crate::model::observation::{PartMask, PointCloud};
use crate::model::robot::{JointKind, Robot};

/// What a generator is given.
pub struct GraspRequest<'a> {
    pub cloud: &'a PointCloud,
    pub mask: &'a PartMask,
    /// Camera position (world), to orient normals towards the viewer.
    pub viewpoint: Point3<f64>,
    /// Table-top height (world z) — a calibrated quantity, like the camera extrinsics.
    pub table_height: f64,
    /// The depth image the cloud came from, for free-space checks: space behind an observed surface is
    /// unknown and may hold hidden geometry. `None` skips the check.
    pub view: Option<View<'a>>,
    pub seed: u64,
}

impl<'a> GraspRequest<'a> {
    /// A request for `cloud` as the camera at `world_from_camera` saw it, normals oriented towards
    /// that camera, with no depth image (so no free-space check).
    pub fn seen_from(
        cloud: &'a PointCloud,
        mask: &'a PartMask,
        world_from_camera: &Iso,
        table_height: f64,
        seed: u64,
    ) -> Self {
        GraspRequest {
            cloud,
            mask,
            viewpoint: Point3::from(world_from_camera.translation.vector),
            table_height,
            view: None,
            seed,
        }
    }
}

/// A depth frame with the camera pose it was taken from.
#[derive(Clone, Copy)]
pub struct View<'a> {
    pub frame: &'a crate::model::observation::DepthFrame,
    pub world_from_camera: Iso,
}

impl View<'_> {
    /// How far `p` (world) lies behind the surface the camera saw along its ray (m); ≤ 0 when the camera
    /// saw it as free space, `None` outside the image or where the pixel has no depth.
    pub fn depth_behind_surface(&self, p: &Point3<f64>) -> Option<f64> {
        let c = self.world_from_camera.inverse_transform_point(p);
        if c.z <= 0.0 {
            return None;
        }
        let k = &self.frame.intrinsics;
        let u = (c.x / c.z * k.fx + k.cx).floor();
        let v = (c.y / c.z * k.fy + k.cy).floor();
        if u < 0.0 || v < 0.0 || u >= k.width as f64 || v >= k.height as f64 {
            return None;
        }
        let d = self.frame.depth[v as usize * k.width + u as usize] as f64;
        (d > 0.0).then(|| c.z - d)
    }
}

/// A grasp generator: ranked candidates on the masked part. Fallible because a generator may be a
/// remote server ([`remote`]); the built-in ones always answer.
pub trait GraspGenerator: Send + Sync {
    fn name(&self) -> &str;
    fn generate(&self, request: &GraspRequest) -> Result<Vec<GraspCandidate>>;
    /// More candidates for the same request, from hand poses [`Self::generate`] did not try: the
    /// episode asks for them only when none of the first ones could be planned (all out of reach or
    /// through the table) or there were none. Empty by default.
    fn generate_fallback(&self, _request: &GraspRequest) -> Result<Vec<GraspCandidate>> {
        Ok(Vec::new())
    }
}

/// An axis-aligned box in the TCP frame.
#[derive(Debug, Clone, Copy)]
pub struct TcpBox {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
}

impl TcpBox {
    pub fn contains(&self, p: &Vector3<f64>, margin: f64) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] - margin && p[i] <= self.max[i] + margin)
    }
    pub fn shifted(&self, d: Vector3<f64>) -> Self {
        TcpBox {
            min: self.min + d,
            max: self.max + d,
        }
    }
    /// The box swept `distance` backwards along −z (the approach path from the pregrasp).
    pub fn swept_back(&self, distance: f64) -> Self {
        TcpBox {
            min: self.min - Vector3::z() * distance,
            max: self.max,
        }
    }
    pub fn corners(&self) -> impl Iterator<Item = Vector3<f64>> + '_ {
        (0..8).map(move |k| {
            Vector3::new(
                if k & 1 == 0 { self.min.x } else { self.max.x },
                if k & 2 == 0 { self.min.y } else { self.max.y },
                if k & 4 == 0 { self.min.z } else { self.max.z },
            )
        })
    }
}

/// One finger: its boxes at zero opening and the direction it opens along (TCP frame).
#[derive(Debug, Clone)]
pub struct FingerModel {
    pub boxes: Vec<TcpBox>,
    pub pads: Vec<TcpBox>,
    pub opening_direction: Vector3<f64>,
}

/// The parallel-jaw gripper as boxes in the TCP frame, derived from the robot's URDF collision shapes (so
/// there is no second copy of the hand's geometry).
#[derive(Debug, Clone)]
pub struct GripperModel {
    pub palm: Vec<TcpBox>,
    pub fingers: Vec<FingerModel>,
    pub max_width: f64,
}

impl GripperModel {
    /// The gripper of a robot with a parallel jaw (None for a dexterous hand).
    pub fn from_robot(robot: &Robot) -> Option<Self> {
        let gripper = robot.gripper()?;
        let model = &robot.model;
        let mut q = robot.home.clone();
        for &d in &robot.finger_dofs {
            q[d] = 0.0;
        }
        let poses = model.link_poses(&q);
        let tcp_from_base = (poses[robot.tcp_link] * robot.tip_from_tcp).inverse();
        // The rigid body carrying the TCP: walk up through fixed joints, then collect the whole group.
        let mut root = robot.tcp_link;
        while let Some(j) = model
            .parent_joint(root)
            .filter(|j| j.kind == JointKind::Fixed)
        {
            root = j.parent;
        }
        let palm_links = model.rigid_group(root);
        let boxes_of = |link: usize, only: Option<&str>| -> Vec<TcpBox> {
            model.links[link]
                .collisions
                .iter()
                .filter(|c| only.is_none_or(|n| c.name == n))
                .map(|c| {
                    let pose = tcp_from_base * poses[link] * c.link_from_shape;
                    let r = pose.rotation.to_rotation_matrix().matrix().abs();
                    let half = r * c.half_extents();
                    let center = pose.translation.vector;
                    TcpBox {
                        min: center - half,
                        max: center + half,
                    }
                })
                .collect()
        };
        let palm = palm_links.iter().flat_map(|&l| boxes_of(l, None)).collect();
        let fingers = robot
            .finger_joints()
            .map(|j| {
                let frame = tcp_from_base * poses[j.parent] * j.parent_from_joint;
                FingerModel {
                    boxes: boxes_of(j.child, None),
                    pads: boxes_of(j.child, Some(&gripper.pad_collision)),
                    opening_direction: frame.rotation * j.axis.into_inner(),
                }
            })
            .collect();
        Some(GripperModel {
            palm,
            fingers,
            max_width: gripper.max_width,
        })
    }
}
