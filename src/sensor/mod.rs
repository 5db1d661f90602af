//! Depth sensing: the wrist camera behind [`DepthSensor`] — ideal ray-cast depth, the D415 analytic
//! error model, or D415 active stereo (IR rendering + census/SGM) — and the back-projection of a depth
//! frame into a world-frame [`PointCloud`]. Ground truth (which part each pixel/point hit) is kept in
//! separate values ([`LabelImage`], [`GroundTruth`]) that only the oracle segmenter and scoring read.
//!
//! Layout: [`camera`] (the D415 rig from `robot.toml`), [`raycast`] (the scene's BVH and the per-pixel
//! renderer), [`analytic`], [`stereo`], [`cloud`] (back-projection), [`export`] (PNG/PLY).

pub mod analytic;
pub mod camera;
pub mod cloud;
pub mod export;
pub mod raycast;
pub mod stereo;
pub mod validate;

use serde::{Deserialize, Serialize};

pub use analytic::{AnalyticD415, AnalyticSettings, EdgeMode, ShadowMode};
pub use camera::{d415, Calibration, CameraSpec, StereoRig};
pub use cloud::{back_project, CloudSettings, GroundTruth, PointCloud};
pub use raycast::{RayImage, SceneGeometry, Surface};
pub use stereo::{ActiveStereoD415, StereoSettings};

use crate::math::Iso;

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

/// A depth camera. `seed` drives any noise, so the same seed gives the same image.
pub trait DepthSensor: Send + Sync {
    fn name(&self) -> &'static str;
    /// The rig the depth is computed for (intrinsics, depth unit, range, baseline).
    fn rig(&self) -> &StereoRig;
    fn intrinsics(&self) -> &Intrinsics {
        &self.rig().intrinsics
    }
    fn capture(
        &self,
        scene: &SceneGeometry,
        world_from_camera: &Iso,
        seed: u64,
    ) -> (DepthFrame, LabelImage);
    /// As [`capture`](Self::capture), with the intermediate images worth saving (none by default).
    fn capture_with_views(
        &self,
        scene: &SceneGeometry,
        world_from_camera: &Iso,
        seed: u64,
    ) -> (DepthFrame, LabelImage, Vec<GreyImage>) {
        let (frame, labels) = self.capture(scene, world_from_camera, seed);
        (frame, labels, Vec::new())
    }
}

/// Ideal ray-cast depth with the D415's geometry: its intrinsics and its working range (min-Z follows from
/// f·B / max disparity, so objects closer than ~0.29 m at 848×480 read as holes, as on the real sensor).
/// For ablations: no noise, no occlusion, no edges.
#[derive(Debug, Clone)]
pub struct IdealDepthCamera {
    pub rig: StereoRig,
}

impl IdealDepthCamera {
    pub fn new(rig: StereoRig) -> Self {
        IdealDepthCamera { rig }
    }

    /// D415 depth mode `width × height` with datasheet numbers.
    pub fn d415(width: usize, height: usize) -> Self {
        Self::new(CameraSpec::d415("", width, height).rig())
    }
}

impl DepthSensor for IdealDepthCamera {
    fn name(&self) -> &'static str {
        "ideal"
    }

    fn rig(&self) -> &StereoRig {
        &self.rig
    }

    fn capture(
        &self,
        scene: &SceneGeometry,
        world_from_camera: &Iso,
        _seed: u64,
    ) -> (DepthFrame, LabelImage) {
        let k = self.rig.intrinsics;
        let mut truth = RayImage::render(scene, world_from_camera, &k, self.rig.max_z());
        let min_z = self.rig.min_z() as f32;
        for (z, label) in truth.depth.iter_mut().zip(truth.label.iter_mut()) {
            if *z < min_z {
                *z = 0.0;
                *label = HitLabel::Nothing;
            }
        }
        (
            DepthFrame {
                intrinsics: k,
                depth: truth.depth,
            },
            LabelImage {
                labels: truth.label,
            },
        )
    }
}

/// Which sensor model a scenario uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    /// Perfect ray-cast depth inside the D415's range (ablations).
    Ideal,
    /// The D415 error model over ray-cast depth (the default).
    #[default]
    Analytic,
    /// IR rendering + census/SGM, as the camera computes depth.
    ActiveStereo,
}

/// `[settings.sensor]` in a scenario: each model's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSettings {
    pub analytic: AnalyticSettings,
    pub active_stereo: StereoSettings,
}

impl SensorSettings {
    /// Checks both models' parameters; the error names the field (as it is written in a scenario) and
    /// what was expected.
    pub fn validate(&self) -> std::result::Result<(), (String, String)> {
        self.analytic
            .validate()
            .map_err(|(f, e)| (format!("settings.sensor.analytic.{f}"), e))?;
        self.active_stereo
            .validate()
            .map_err(|(f, e)| (format!("settings.sensor.active_stereo.{f}"), e))
    }
}

impl SensorKind {
    pub fn name(&self) -> &'static str {
        match self {
            SensorKind::Ideal => "ideal",
            SensorKind::Analytic => "analytic",
            SensorKind::ActiveStereo => "active_stereo",
        }
    }

    pub fn build(&self, camera: &CameraSpec, settings: &SensorSettings) -> Box<dyn DepthSensor> {
        let rig = camera.rig();
        match self {
            SensorKind::Ideal => Box::new(IdealDepthCamera::new(rig)),
            SensorKind::Analytic => Box::new(AnalyticD415::new(rig, settings.analytic)),
            SensorKind::ActiveStereo => {
                Box::new(ActiveStereoD415::new(rig, settings.active_stereo))
            }
        }
    }
}
