//! Depth sensing: the wrist camera behind [`DepthSensor`] — ideal ray-cast depth, the D415 analytic
//! error model, or D415 active stereo (IR rendering + census/SGM) — and the back-projection of a depth
//! frame into a world-frame [`PointCloud`]. Ground truth (which part each pixel/point hit) is kept in
//! separate values ([`LabelImage`], [`GroundTruth`]) that only the oracle segmenter and scoring read.
//!
//! Layout: [`camera`] (the D415 rig from `robot.toml`), [`raycast`] (the scene's BVH and the per-pixel
//! renderer), [`analytic`], [`stereo`], [`cloud`] (back-projection), [`export`] (PNG/PLY), [`coverage`] (does the capture see the whole object?).

pub mod analytic;
pub mod cloud;
pub mod coverage;
pub mod export;
pub mod raycast;
pub mod stereo;

use serde::{Deserialize, Serialize};

pub use crate::model::camera::{d415, Calibration, CameraSpec, StereoRig};
pub use crate::model::observation::{
    DepthFrame, GreyImage, GroundTruth, HitLabel, Intrinsics, LabelImage, PointCloud,
};
pub use analytic::{AnalyticD415, AnalyticSettings, EdgeMode, ShadowMode};
pub use cloud::{back_project, CloudSettings};
pub use coverage::{coverage, Coverage, CoverageRule};
pub use raycast::{RayImage, SceneGeometry, Surface};
pub use stereo::{ActiveStereoD415, StereoSettings};

use crate::base::math::Iso;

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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    /// Perfect ray-cast depth inside the D415's range (ablations).
    Ideal,
    /// The D415 error model over ray-cast depth (the default).
    #[default]
    Analytic,
    /// IR rendering + census/SGM, as the camera computes depth.
    // Manifests written before the manifest was typed used the command line's spelling.
    #[serde(alias = "active-stereo")]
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
