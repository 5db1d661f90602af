//! Sensor validation scenes with closed-form answers, run as tests and as `partgrasp validate-sensor`:
//!
//! - a fronto-parallel textured plane at 0.5, 1.0 and 2.0 m: depth RMS error against the D415's
//!   Z²·s/(f·B) (s = 0.08 px), and fill rate; a plane nearer than min-Z must read as holes;
//! - a thin vertical bar in front of a wall: the stereo-occlusion band must appear on the bar's left
//!   (the side the right imager cannot see) with width f·B·(1/z_near − 1/z_far).
//!
//! The camera sits at the world origin looking along +z (optical frame = world frame).

use parry3d::shape::SharedShape;
use serde::Serialize;

use crate::base::math::Iso;
use crate::stage::sensor::{
    ActiveStereoD415, AnalyticD415, AnalyticSettings, CameraSpec, DepthFrame, DepthSensor,
    HitLabel, SceneGeometry, StereoRig, StereoSettings, Surface,
};

/// Albedo and texture of the validation surfaces: a mid-grey, textured (±50 %) board.
const BOARD: Surface = Surface {
    label: HitLabel::Table,
    albedo: 0.6,
    texture: 0.5,
};

/// A board facing the camera with its front face at depth `z`, large enough to fill the view.
pub fn plane_scene(z: f64) -> SceneGeometry {
    let half = z * 1.5 + 0.5;
    SceneGeometry::from_shapes(vec![(
        Iso::translation(0.0, 0.0, z + 0.01),
        SharedShape::cuboid(half as f32, half as f32, 0.01),
        BOARD,
    )])
}

/// A vertical bar `width` wide with its front at `z_near`, centred in view, before a wall at `z_far`.
pub fn bar_scene(z_near: f64, z_far: f64, width: f64) -> SceneGeometry {
    let half = z_far * 1.5 + 0.5;
    SceneGeometry::from_shapes(vec![
        (
            Iso::translation(0.0, 0.0, z_far + 0.01),
            SharedShape::cuboid(half as f32, half as f32, 0.01),
            BOARD,
        ),
        (
            Iso::translation(0.0, 0.0, z_near + 0.01),
            SharedShape::cuboid((width / 2.0) as f32, half as f32, 0.01),
            Surface {
                label: HitLabel::ObjectPart(0),
                ..BOARD
            },
        ),
    ])
}

/// Depth RMS error and fill rate on a plane at `z`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PlaneStats {
    pub z: f64,
    /// Z²·s/(f·B), s = 0.08 px.
    pub predicted_rms: f64,
    /// RMS distance from the least-squares plane through the measured points (Intel's definition).
    pub rms: f64,
    /// Mean measured − true depth.
    pub bias: f64,
    /// Valid pixels / pixels in the region both imagers see (excluding a 4-px image border).
    pub fill_rate: f64,
}

/// Measures depth error and fill on the plane at `z` over the pixels that both imagers can see: the
/// leftmost f·B/z columns lie outside the right imager's view on every stereo camera (the D415's
/// "invalid depth band"), and a 4-pixel border is left out for the matching window.
pub fn measure_plane(frame: &DepthFrame, rig: &StereoRig, z: f64) -> PlaneStats {
    let k = frame.intrinsics;
    let d = rig.fb() / z;
    let mut n = 0usize;
    let mut points = Vec::new();
    for v in 4..k.height - 4 {
        for u in (d.ceil() as usize + 4)..k.width.saturating_sub(4) {
            n += 1;
            let m = frame.depth[v * k.width + u] as f64;
            if m > 0.0 {
                let x = (u as f64 + 0.5 - k.cx) / k.fx * m;
                let y = (v as f64 + 0.5 - k.cy) / k.fy * m;
                points.push((x, y, m));
            }
        }
    }
    // Least-squares plane z = a·x + b·y + c, as Intel's depth-quality tool fits before its RMS.
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for &(x, y, m) in &points {
        let row = nalgebra::Vector3::new(x, y, 1.0);
        ata += row * row.transpose();
        atb += row * m;
    }
    let coef = ata
        .lu()
        .solve(&atb)
        .unwrap_or(nalgebra::Vector3::new(0.0, 0.0, z));
    let count = points.len().max(1) as f64;
    let (mut bias, mut fit2) = (0.0, 0.0);
    for &(x, y, m) in &points {
        bias += m - z;
        let r = m - (coef.x * x + coef.y * y + coef.z);
        fit2 += r * r;
    }
    PlaneStats {
        z,
        predicted_rms: z * z * 0.08 / rig.fb(),
        rms: (fit2 / count).sqrt(),
        bias: bias / count,
        fill_rate: points.len() as f64 / n.max(1) as f64,
    }
}

/// Widths of the invalid runs beside the bar, measured row by row and taking the median.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BandStats {
    /// f·B·(1/z_near − 1/z_far) (px).
    pub predicted_px: f64,
    /// Invalid pixels between the wall and the bar's left edge.
    pub left_px: f64,
    /// Invalid pixels between the bar's right edge and the wall.
    pub right_px: f64,
}

pub fn measure_band(frame: &DepthFrame, rig: &StereoRig, z_near: f64, z_far: f64) -> BandStats {
    let k = frame.intrinsics;
    let is_bar = |z: f32| z > 0.0 && ((z as f64) - z_near).abs() < 0.1 * (z_far - z_near);
    let is_wall = |z: f32| z > 0.0 && ((z as f64) - z_far).abs() < 0.1 * (z_far - z_near);
    let mut lefts = Vec::new();
    let mut rights = Vec::new();
    for v in (k.height / 4..3 * k.height / 4).step_by(4) {
        let row = &frame.depth[v * k.width..(v + 1) * k.width];
        // The bar's extent in this row: the longest run of bar depth around the centre.
        let Some(centre) = (0..k.width)
            .filter(|&u| is_bar(row[u]))
            .min_by_key(|&u| (u as isize - k.width as isize / 2).abs())
        else {
            continue;
        };
        let mut lo = centre;
        while lo > 0 && !is_wall(row[lo - 1]) && row[lo - 1] != 0.0 {
            lo -= 1;
        }
        let mut hi = centre;
        while hi + 1 < k.width && !is_wall(row[hi + 1]) && row[hi + 1] != 0.0 {
            hi += 1;
        }
        let run = |mut u: isize, step: isize| {
            let mut n = 0;
            while u >= 0 && (u as usize) < k.width && row[u as usize] == 0.0 {
                n += 1;
                u += step;
            }
            n as f64
        };
        lefts.push(run(lo as isize - 1, -1));
        rights.push(run(hi as isize + 1, 1));
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    BandStats {
        predicted_px: rig.fb() * (1.0 / z_near - 1.0 / z_far),
        left_px: median(lefts),
        right_px: median(rights),
    }
}

/// One predicted-vs-measured line.
#[derive(Debug, Clone, Serialize)]
pub struct SensorCheck {
    pub name: String,
    pub predicted: String,
    pub measured: String,
    pub pass: bool,
}

/// The camera the acceptance numbers are stated for: a datasheet D415 at 1280×720.
pub fn reference_camera() -> CameraSpec {
    CameraSpec::d415("", 1280, 720)
}

/// Every check on both D415 models, at 1280×720.
pub fn run_all(analytic: AnalyticSettings, stereo: StereoSettings, seed: u64) -> Vec<SensorCheck> {
    let rig = reference_camera().rig();
    let models: Vec<(&str, Box<dyn DepthSensor>, f64, f64)> = vec![
        // (name, sensor, allowed RMS ratio range, band tolerance px)
        (
            "analytic",
            Box::new(AnalyticD415::new(rig, analytic)),
            0.25,
            2.0,
        ),
        (
            "active_stereo",
            Box::new(ActiveStereoD415::new(rig, stereo)),
            1.0,
            4.0,
        ),
    ];
    let camera = Iso::identity();
    let mut checks = Vec::new();
    for (name, sensor, rms_tolerance, band_tolerance) in &models {
        for z in [0.5, 1.0, 2.0] {
            let (frame, _) = sensor.capture(&plane_scene(z), &camera, seed);
            let s = measure_plane(&frame, &rig, z);
            let ratio = s.rms / s.predicted_rms;
            // ±25 % for the analytic model; "within a factor of 2" for active stereo.
            let (lo, hi) = if *rms_tolerance < 1.0 {
                (1.0 - rms_tolerance, 1.0 + rms_tolerance)
            } else {
                (0.5, 2.0)
            };
            checks.push(SensorCheck {
                name: format!("{name}: plane at {z} m, depth RMS"),
                predicted: format!("{:.2} mm (Z²·0.08/(f·B))", s.predicted_rms * 1e3),
                measured: format!(
                    "{:.2} mm ({ratio:.2}×), bias {:+.2} mm",
                    s.rms * 1e3,
                    s.bias * 1e3
                ),
                pass: ratio >= lo && ratio <= hi,
            });
            checks.push(SensorCheck {
                name: format!("{name}: plane at {z} m, fill rate"),
                predicted: "≥ 95 %".into(),
                measured: format!("{:.1} %", s.fill_rate * 100.0),
                pass: s.fill_rate >= 0.95,
            });
        }
        let near = 0.8 * rig.min_z();
        let (frame, _) = sensor.capture(&plane_scene(near), &camera, seed);
        let fill = frame.fill_rate();
        checks.push(SensorCheck {
            name: format!(
                "{name}: plane at {near:.2} m (below min-Z {:.2} m), fill rate",
                rig.min_z()
            ),
            predicted: "≈ 0 %".into(),
            measured: format!("{:.2} %", fill * 100.0),
            pass: fill < 0.005,
        });
        let (z_near, z_far) = (0.6, 1.0);
        let (frame, _) = sensor.capture(&bar_scene(z_near, z_far, 0.03), &camera, seed);
        let b = measure_band(&frame, &rig, z_near, z_far);
        checks.push(SensorCheck {
            name: format!("{name}: bar at {z_near} m before a wall at {z_far} m, occlusion band"),
            predicted: format!("{:.1} px on the left, none on the right", b.predicted_px),
            measured: format!("{:.0} px left, {:.0} px right", b.left_px, b.right_px),
            pass: (b.left_px - b.predicted_px).abs() <= *band_tolerance
                && b.right_px <= *band_tolerance,
        });
    }
    checks
}

/// The checks as an aligned text table.
pub fn table(checks: &[SensorCheck]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<70} {:<44} {:<40} result",
        "check", "predicted", "measured"
    );
    for c in checks {
        let _ = writeln!(
            s,
            "{:<70} {:<44} {:<40} {}",
            c.name,
            c.predicted,
            c.measured,
            if c.pass { "pass" } else { "FAIL" }
        );
    }
    let passed = checks.iter().filter(|c| c.pass).count();
    let _ = writeln!(s, "{passed}/{} checks pass", checks.len());
    s
}
