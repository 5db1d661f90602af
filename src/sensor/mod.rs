//! Depth sensing: cameras behind [`DepthSensor`], the scene geometry they see, and the back-projection of a
//! depth frame into a world-frame [`PointCloud`]. Ground truth (which part each pixel/point hit) is kept in
//! separate values ([`LabelImage`], [`GroundTruth`]) that only the oracle segmenter and scoring read.

use nalgebra::{Point3, Vector3};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::SharedShape;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::math::{to_gvec, to_pose, Iso};
use crate::robot::Robot;
use crate::scene::Scene;

/// What a pixel's ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HitLabel {
    #[default]
    Nothing,
    Table,
    ObjectPart(u16),
    RobotLink(u16),
}

/// Pinhole intrinsics of the depth (left) imager, pixel centres at integer + 0.5.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// From field of view: f = (size/2) / tan(fov/2).
    pub fn from_fov(width: usize, height: usize, hfov: f64, vfov: f64) -> Self {
        Intrinsics {
            width,
            height,
            fx: (width as f64 / 2.0) / (hfov / 2.0).tan(),
            fy: (height as f64 / 2.0) / (vfov / 2.0).tan(),
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
        }
    }
}

/// RealSense D415 depth numbers (Intel D400 datasheet; facts.md).
pub mod d415 {
    /// Depth field of view: 65° × 40° (± 2°).
    pub const HFOV_DEG: f64 = 65.0;
    pub const VFOV_DEG: f64 = 40.0;
    /// Stereo baseline (m).
    pub const BASELINE: f64 = 0.055;
    /// Disparities searched by default.
    pub const MAX_DISPARITY: f64 = 126.0;
    /// Practical far limit (m).
    pub const MAX_RANGE: f64 = 10.0;
}

/// A depth image in metres along the optical axis; 0 marks an invalid pixel.
#[derive(Debug, Clone)]
pub struct DepthFrame {
    pub intrinsics: Intrinsics,
    pub depth: Vec<f32>,
}

/// Per-pixel ground truth of a [`DepthFrame`].
#[derive(Debug, Clone)]
pub struct LabelImage {
    pub labels: Vec<HitLabel>,
}

/// Everything a camera can see, posed in the world.
pub struct SceneGeometry {
    items: Vec<(
        parry3d::math::Pose,
        SharedShape,
        HitLabel,
        parry3d::bounding_volume::Aabb,
    )>,
}

impl SceneGeometry {
    /// The table, the object at `world_from_object`, and the robot at `world_from_links`.
    pub fn new(
        scene: &Scene,
        world_from_object: &Iso,
        robot: &Robot,
        world_from_links: &[Iso],
    ) -> Self {
        let mut items = Vec::new();
        let mut push = |pose: Iso, shape: SharedShape, label: HitLabel| {
            let p = to_pose(&pose);
            let aabb = shape.compute_aabb(&p);
            items.push((p, shape, label, aabb));
        };
        let (table_pose, table_shape) = scene.layout.table_shape();
        push(table_pose, table_shape, HitLabel::Table);
        for (pi, part) in scene.object.parts.iter().enumerate() {
            for (local, shape) in &part.shapes {
                push(
                    world_from_object * local,
                    shape.clone(),
                    HitLabel::ObjectPart(pi as u16),
                );
            }
        }
        for (li, link) in robot.model.links.iter().enumerate() {
            for c in &link.collisions {
                let (shape, pose) = c.posed(&world_from_links[li]);
                push(pose, shape, HitLabel::RobotLink(li as u16));
            }
        }
        SceneGeometry { items }
    }

    /// Nearest hit along a world ray (`dir` need not be unit; the result is in units of `dir`).
    pub fn cast(
        &self,
        origin: parry3d::math::Vector,
        dir: parry3d::math::Vector,
        max_t: f32,
    ) -> Option<(f32, HitLabel)> {
        let ray = Ray::new(origin, dir);
        let mut best: Option<(f32, HitLabel)> = None;
        for (pose, shape, label, aabb) in &self.items {
            let limit = best.map_or(max_t, |b| b.0);
            if aabb.cast_local_ray(&ray, limit, true).is_none() {
                continue;
            }
            if let Some(t) = shape.cast_ray(pose, &ray, limit, true) {
                // t = 0: the ray starts inside this shape (a camera inside its own housing); it cannot
                // see that shape.
                if t > 0.0 && best.is_none_or(|b| t < b.0) {
                    best = Some((t, *label));
                }
            }
        }
        best
    }
}

/// A depth camera. `seed` drives any noise, so the same seed gives the same image.
pub trait DepthSensor: Send + Sync {
    fn name(&self) -> &'static str;
    fn intrinsics(&self) -> &Intrinsics;
    fn capture(
        &self,
        scene: &SceneGeometry,
        world_from_camera: &Iso,
        seed: u64,
    ) -> (DepthFrame, LabelImage);
}

/// Ideal ray-cast depth with the D415's geometry: its intrinsics and its working range (min-Z follows from
/// f·B / max disparity, so objects closer than ~0.29 m at 848×480 read as holes, as on the real sensor).
#[derive(Debug, Clone)]
pub struct IdealDepthCamera {
    pub intrinsics: Intrinsics,
    pub min_range: f64,
    pub max_range: f64,
}

impl IdealDepthCamera {
    /// D415 depth mode `width × height` with datasheet field of view.
    pub fn d415(width: usize, height: usize) -> Self {
        let intrinsics = Intrinsics::from_fov(
            width,
            height,
            d415::HFOV_DEG.to_radians(),
            d415::VFOV_DEG.to_radians(),
        );
        IdealDepthCamera {
            min_range: intrinsics.fx * d415::BASELINE / d415::MAX_DISPARITY,
            max_range: d415::MAX_RANGE,
            intrinsics,
        }
    }
}

impl DepthSensor for IdealDepthCamera {
    fn name(&self) -> &'static str {
        "ideal"
    }

    fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    fn capture(
        &self,
        scene: &SceneGeometry,
        world_from_camera: &Iso,
        _seed: u64,
    ) -> (DepthFrame, LabelImage) {
        let k = self.intrinsics;
        let origin = to_gvec(&world_from_camera.translation.vector);
        let rot = world_from_camera.rotation;
        let mut depth = vec![0.0f32; k.width * k.height];
        let mut labels = vec![HitLabel::Nothing; k.width * k.height];
        depth
            .par_chunks_mut(k.width)
            .zip(labels.par_chunks_mut(k.width))
            .enumerate()
            .for_each(|(v, (drow, lrow))| {
                let y = (v as f64 + 0.5 - k.cy) / k.fy;
                for u in 0..k.width {
                    let x = (u as f64 + 0.5 - k.cx) / k.fx;
                    // Direction with unit z in the camera frame: the ray parameter is the depth itself.
                    let dir = to_gvec(&(rot * Vector3::new(x, y, 1.0)));
                    if let Some((t, label)) = scene.cast(origin, dir, self.max_range as f32) {
                        if (t as f64) >= self.min_range {
                            drow[u] = t;
                            lrow[u] = label;
                        }
                    }
                }
            });
        (
            DepthFrame {
                intrinsics: k,
                depth,
            },
            LabelImage { labels },
        )
    }
}

/// Which sensor model a scenario uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    #[default]
    Ideal,
}

impl SensorKind {
    pub fn name(&self) -> &'static str {
        match self {
            SensorKind::Ideal => "ideal",
        }
    }
    pub fn build(&self) -> Box<dyn DepthSensor> {
        match self {
            // 848×480 is the D415 mode that keeps min-Z near 0.29 m, usable from a wrist.
            SensorKind::Ideal => Box::new(IdealDepthCamera::d415(848, 480)),
        }
    }
}

/// Points in the world frame, as the robot would see them.
#[derive(Debug, Clone, Default)]
pub struct PointCloud {
    pub points: Vec<Point3<f64>>,
}

impl PointCloud {
    pub fn len(&self) -> usize {
        self.points.len()
    }
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// The true part (if any) under each point of a [`PointCloud`], with the object's part names.
#[derive(Debug, Clone)]
pub struct GroundTruth {
    pub part_of_point: Vec<Option<u16>>,
}

/// How a depth frame becomes the cloud handed to the segmenter: workspace crop and voxel downsampling.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CloudSettings {
    /// Points lower than this above the (calibrated) table top are dropped as table (m).
    pub min_height_above_table: f64,
    /// Horizontal radius of the workspace crop around the workspace centre (m).
    pub crop_radius: f64,
    /// Voxel size of the downsampling grid (m); 0 disables it.
    pub voxel: f64,
}

impl Default for CloudSettings {
    fn default() -> Self {
        CloudSettings {
            min_height_above_table: 0.004,
            crop_radius: 0.35,
            voxel: 0.003,
        }
    }
}

/// Back-projects `frame`, moves it to the world, crops it to the workspace above the table and voxel-
/// downsamples it (keeping the first point of each voxel in pixel order, which is deterministic).
pub fn back_project(
    frame: &DepthFrame,
    labels: &LabelImage,
    world_from_camera: &Iso,
    table_height: f64,
    workspace_center: [f64; 2],
    settings: &CloudSettings,
) -> (PointCloud, GroundTruth) {
    let k = frame.intrinsics;
    let mut points = Vec::new();
    let mut truth = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for v in 0..k.height {
        for u in 0..k.width {
            let i = v * k.width + u;
            let z = frame.depth[i] as f64;
            if z <= 0.0 {
                continue;
            }
            let camera_p = Point3::new(
                (u as f64 + 0.5 - k.cx) / k.fx * z,
                (v as f64 + 0.5 - k.cy) / k.fy * z,
                z,
            );
            let p = world_from_camera * camera_p;
            if p.z < table_height + settings.min_height_above_table {
                continue;
            }
            let (dx, dy) = (p.x - workspace_center[0], p.y - workspace_center[1]);
            if dx * dx + dy * dy > settings.crop_radius * settings.crop_radius {
                continue;
            }
            if settings.voxel > 0.0 {
                let key = (
                    (p.x / settings.voxel).floor() as i64,
                    (p.y / settings.voxel).floor() as i64,
                    (p.z / settings.voxel).floor() as i64,
                );
                if !seen.insert(key) {
                    continue;
                }
            }
            points.push(p);
            truth.push(match labels.labels[i] {
                HitLabel::ObjectPart(p) => Some(p),
                _ => None,
            });
        }
    }
    (
        PointCloud { points },
        GroundTruth {
            part_of_point: truth,
        },
    )
}
