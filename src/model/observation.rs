//! The values that travel from one stage to the next: the depth frame a sensor makes, the world-frame
//! cloud handed to the segmenter, the mask it returns, and the ground truth that only the oracle and
//! scoring read. Defined here, below the stages, so that no stage imports another.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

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
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// The camera-frame point seen at pixel (u, v) (its centre, u + 0.5 and v + 0.5) at depth `z`
    /// along the optical axis: the back-projection every depth-to-point step shares.
    pub fn point_at(&self, u: usize, v: usize, z: f64) -> nalgebra::Point3<f64> {
        nalgebra::Point3::new(
            (u as f64 + 0.5 - self.cx) / self.fx * z,
            (v as f64 + 0.5 - self.cy) / self.fy * z,
            z,
        )
    }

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

/// A depth image in metres along the optical axis (quantized to the camera's depth unit); 0 marks an
/// invalid pixel.
#[derive(Debug, Clone)]
pub struct DepthFrame {
    pub intrinsics: Intrinsics,
    pub depth: Vec<f32>,
}

impl DepthFrame {
    /// Fraction of pixels with a depth.
    pub fn fill_rate(&self) -> f64 {
        self.depth.iter().filter(|z| **z > 0.0).count() as f64 / self.depth.len().max(1) as f64
    }
}

/// Per-pixel ground truth of a [`DepthFrame`]: the surface the measured point lies on (Nothing for an
/// invalid pixel or a point on no surface, such as a flying pixel).
#[derive(Debug, Clone)]
pub struct LabelImage {
    pub labels: Vec<HitLabel>,
}

/// An 8-bit image a sensor made on the way to depth (the IR views of active stereo), for export.
#[derive(Debug, Clone)]
pub struct GreyImage {
    pub name: &'static str,
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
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

/// A per-point binary mask over a [`PointCloud`].
#[derive(Debug, Clone, PartialEq)]
pub struct PartMask {
    pub mask: Vec<bool>,
}

impl PartMask {
    pub fn count(&self) -> usize {
        self.mask.iter().filter(|&&m| m).count()
    }
}
