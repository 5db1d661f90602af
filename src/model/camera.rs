//! The D415 as a stereo rig: depth mode, intrinsics (from the datasheet field of view or a calibration),
//! baseline, projector position, disparity search range and depth units. Written in a robot's
//! `robot.toml` under `[camera]`; every depth model derives its geometry from here.

use serde::{Deserialize, Serialize};

use super::observation::Intrinsics;

/// RealSense D415 depth numbers (Intel RealSense D400 series datasheet; `facts.md`).
pub mod d415 {
    /// Depth field of view: 65° × 40° (± 2°).
    pub const HFOV_DEG: f64 = 65.0;
    pub const VFOV_DEG: f64 = 40.0;
    /// Stereo baseline (m): ≈ 55 mm (librealsense's calibration example uses 54.8 mm).
    pub const BASELINE: f64 = 0.055;
    /// Disparities searched by the D4 ASIC by default.
    pub const MAX_DISPARITY: f64 = 126.0;
    /// Practical far limit (m).
    pub const MAX_RANGE: f64 = 10.0;
    /// Depth modes of the datasheet (width, height).
    pub const DEPTH_MODES: [(usize, usize); 4] = [(1280, 720), (848, 480), (640, 480), (640, 360)];
}

/// A pinhole calibration that replaces the datasheet field of view (pixels, at the chosen mode).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// `robot.toml` `[camera]`: the frame the depth (left) imager looks along and the rig's numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// The link whose frame is the left imager's optical frame (z forward, x right, y down); the depth
    /// image is in this frame, as on the real camera.
    pub frame: String,
    /// Depth mode `[width, height]`: one of the D415's 1280×720, 848×480, 640×480, 640×360.
    #[serde(default = "default_mode")]
    pub mode: [usize; 2],
    /// Overrides the intrinsics the field of view gives.
    #[serde(default)]
    pub calibration: Option<Calibration>,
    /// Left-to-right imager distance along +x of the optical frame (m).
    #[serde(default = "default_baseline")]
    pub baseline: f64,
    /// The IR projector's offset from the left imager along +x (m). It sits between the imagers.
    #[serde(default = "default_projector_offset")]
    pub projector_offset: f64,
    /// Number of disparities searched (the D415 searches 126).
    #[serde(default = "default_max_disparity")]
    pub max_disparity: f64,
    /// The first disparity searched: raising it lets the camera see closer (min-Z = f·B/(shift + max)) at
    /// the cost of a far limit f·B/shift.
    #[serde(default)]
    pub disparity_shift: f64,
    /// Depth stored per integer unit of the 16-bit depth image (m); the D415 defaults to 1 mm.
    #[serde(default = "default_depth_unit")]
    pub depth_unit: f64,
    /// Farthest depth reported (m).
    #[serde(default = "default_max_range")]
    pub max_range: f64,
}

fn default_mode() -> [usize; 2] {
    // 848×480 keeps min-Z near 0.29 m, usable from a wrist; 1280×720 would start at 0.44 m.
    [848, 480]
}
fn default_baseline() -> f64 {
    d415::BASELINE
}
fn default_projector_offset() -> f64 {
    d415::BASELINE / 2.0
}
fn default_max_disparity() -> f64 {
    d415::MAX_DISPARITY
}
fn default_depth_unit() -> f64 {
    0.001
}
fn default_max_range() -> f64 {
    d415::MAX_RANGE
}

impl CameraSpec {
    /// A D415 with datasheet numbers at `width × height`, on the link `frame`.
    pub fn d415(frame: &str, width: usize, height: usize) -> Self {
        CameraSpec {
            frame: frame.to_string(),
            mode: [width, height],
            calibration: None,
            baseline: default_baseline(),
            projector_offset: default_projector_offset(),
            max_disparity: default_max_disparity(),
            disparity_shift: 0.0,
            depth_unit: default_depth_unit(),
            max_range: default_max_range(),
        }
    }

    /// Checks the numbers; the error names the field and what was expected.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        let [w, h] = self.mode;
        if !d415::DEPTH_MODES.contains(&(w, h)) {
            return Err((
                "camera.mode",
                format!(
                    "one of the D415 depth modes [1280, 720], [848, 480], [640, 480], [640, 360], not [{w}, {h}]"
                ),
            ));
        }
        let positive = |name: &'static str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err((name, format!("a positive number, not {v}")))
            }
        };
        positive("camera.baseline", self.baseline)?;
        positive("camera.max_disparity", self.max_disparity)?;
        positive("camera.depth_unit", self.depth_unit)?;
        positive("camera.max_range", self.max_range)?;
        if !(self.projector_offset >= 0.0 && self.projector_offset <= self.baseline) {
            return Err((
                "camera.projector_offset",
                format!(
                    "a distance between 0 and the baseline {} m (the projector sits between the imagers)",
                    self.baseline
                ),
            ));
        }
        if !(self.disparity_shift >= 0.0 && self.disparity_shift.is_finite()) {
            return Err(("camera.disparity_shift", "a non-negative number".into()));
        }
        if let Some(c) = self.calibration {
            for (name, v) in [
                ("camera.calibration.fx", c.fx),
                ("camera.calibration.fy", c.fy),
            ] {
                positive(name, v)?;
            }
            if !(c.cx >= 0.0 && c.cx <= w as f64 && c.cy >= 0.0 && c.cy <= h as f64) {
                return Err((
                    "camera.calibration",
                    format!("a principal point inside the {w}×{h} image"),
                ));
            }
        }
        Ok(())
    }

    pub fn rig(&self) -> StereoRig {
        let [w, h] = self.mode;
        let intrinsics = match self.calibration {
            Some(c) => Intrinsics {
                width: w,
                height: h,
                fx: c.fx,
                fy: c.fy,
                cx: c.cx,
                cy: c.cy,
            },
            None => Intrinsics::from_fov(
                w,
                h,
                d415::HFOV_DEG.to_radians(),
                d415::VFOV_DEG.to_radians(),
            ),
        };
        StereoRig {
            intrinsics,
            baseline: self.baseline,
            projector_offset: self.projector_offset,
            min_disparity: self.disparity_shift,
            max_disparity: self.disparity_shift + self.max_disparity,
            depth_unit: self.depth_unit,
            max_range: self.max_range,
        }
    }
}

/// The geometry every D415 model works with, derived from a [`CameraSpec`]. The right imager and the
/// projector share the left imager's orientation and sit at +x (rectified stereo).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoRig {
    pub intrinsics: Intrinsics,
    pub baseline: f64,
    pub projector_offset: f64,
    /// Searched disparities: `[min_disparity, max_disparity]` (pixels).
    pub min_disparity: f64,
    pub max_disparity: f64,
    pub depth_unit: f64,
    pub max_range: f64,
}

impl StereoRig {
    /// f·B in pixel·metres: disparity = fb / z.
    pub fn fb(&self) -> f64 {
        self.intrinsics.fx * self.baseline
    }
    /// The nearest depth the disparity search reaches: f·B / d_max.
    pub fn min_z(&self) -> f64 {
        self.fb() / self.max_disparity
    }
    /// The farthest depth reported: the range limit, or f·B / shift when a disparity shift cuts it.
    pub fn max_z(&self) -> f64 {
        if self.min_disparity > 0.0 {
            self.max_range.min(self.fb() / self.min_disparity)
        } else {
            self.max_range
        }
    }
    /// Rounds a depth to the 16-bit image's unit (0 stays 0, the invalid marker).
    pub fn quantize_depth(&self, z: f64) -> f32 {
        ((z * (1.0 / self.depth_unit)).round() * self.depth_unit) as f32
    }
}
