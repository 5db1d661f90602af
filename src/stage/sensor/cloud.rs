//! From depth frame to the world-frame point cloud handed to the segmenter: back-projection with the
//! depth imager's intrinsics, camera → world through the mount, invalid pixels dropped, workspace crop and
//! voxel downsampling. The true part under each point travels alongside in [`GroundTruth`], for scoring
//! and the oracle only.

use serde::{Deserialize, Serialize};

use crate::base::math::Iso;
use crate::model::observation::{DepthFrame, GroundTruth, HitLabel, LabelImage, PointCloud};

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
            let p = world_from_camera * k.point_at(u, v, z);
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
