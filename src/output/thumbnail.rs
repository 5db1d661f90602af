//! A failed episode at a glance: the wrist camera's depth with the segmenter's mask, the true part and
//! the executed grasp drawn over it, as a small PNG beside the run's report (`thumbnails/<id>.png`),
//! so a reader sees why a grasp failed before opening any tool.
//!
//! Colours: depth in grey (near is light; no depth is dark blue); cloud points the mask and the truth
//! share in yellow, masked points off the part in red, part points the mask missed in green; the
//! executed grasp's TCP as a cyan cross, its closing axis (a parallel jaw's opening) as a cyan bar, its
//! approach as a short white line.

use std::path::Path;

use nalgebra::{Point3, Vector3};

use crate::base::error::Result;
use crate::episode::trace::{CaptureTrace, EpisodeTrace};
use crate::model::observation::Intrinsics;

/// The run directory's folder of thumbnails, `<episode id>.png` each (`report.html` shows them).
pub const DIR: &str = "thumbnails";

/// Thumbnails are the capture at half its resolution (424 × 240 for the D415's 848 × 480).
const SHRINK: usize = 2;

const NO_DEPTH: [u8; 3] = [28, 30, 52];
const HIT: [u8; 3] = [240, 200, 40];
const FALSE_POSITIVE: [u8; 3] = [230, 60, 60];
const MISSED: [u8; 3] = [60, 200, 90];
const GRASP: [u8; 3] = [0, 220, 255];
const APPROACH: [u8; 3] = [255, 255, 255];

/// An RGB image.
struct Canvas {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = 3 * (y as usize * self.width + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn line(&mut self, a: (f64, f64), b: (f64, f64), c: [u8; 3]) {
        let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).clamp(1, 4096);
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            for (dx, dy) in [(0, 0), (1, 0), (0, 1)] {
                self.put(x as i64 + dx, y as i64 + dy, c);
            }
        }
    }
}

/// The capture's depth in grey at thumbnail size.
fn depth_canvas(capture: &CaptureTrace) -> Canvas {
    let k = capture.intrinsics;
    let (width, height) = (k.width / SHRINK, k.height / SHRINK);
    let mut rgb = Vec::with_capacity(width * height * 3);
    for y in 0..height {
        for x in 0..width {
            let z = capture.depth[(y * SHRINK) * k.width + x * SHRINK];
            rgb.extend(if z > 0.0 {
                // 0.25 m white to 0.9 m dark grey.
                let g = (235.0 - (z as f64 - 0.25) / 0.65 * 175.0).clamp(60.0, 235.0) as u8;
                [g, g, g]
            } else {
                NO_DEPTH
            });
        }
    }
    Canvas { width, height, rgb }
}

/// Thumbnail pixel of a world point, or None behind the camera.
fn project(capture: &CaptureTrace, k: &Intrinsics, world: &Point3<f64>) -> Option<(f64, f64)> {
    let p = capture.world_from_camera.inverse() * world;
    (p.z > 1e-3).then(|| {
        (
            (k.fx * p.x / p.z + k.cx) / SHRINK as f64,
            (k.fy * p.y / p.z + k.cy) / SHRINK as f64,
        )
    })
}

/// The thumbnail of `trace`'s capture as (width, height, RGB), or None when the episode ended before
/// its capture.
pub fn render(trace: &EpisodeTrace) -> Option<(usize, usize, Vec<u8>)> {
    let capture = trace.capture.as_ref()?;
    let k = capture.intrinsics;
    if capture.depth.len() != k.width * k.height || k.width < SHRINK || k.height < SHRINK {
        return None;
    }
    let mut canvas = depth_canvas(capture);
    for (i, p) in capture.cloud.iter().enumerate() {
        let masked = capture.mask.get(i).copied().unwrap_or(false);
        let true_part = capture.truth.get(i).copied().unwrap_or(false);
        let colour = match (masked, true_part) {
            (true, true) => HIT,
            (true, false) => FALSE_POSITIVE,
            (false, true) => MISSED,
            (false, false) => continue,
        };
        if let Some((x, y)) = project(capture, &k, p) {
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                canvas.put(x as i64 + dx, y as i64 + dy, colour);
            }
        }
    }
    if let Some(g) = trace.chosen.and_then(|r| trace.candidates.get(r)) {
        let tcp = g.world_from_tcp;
        let at = |v: Vector3<f64>| project(capture, &k, &(tcp * Point3::from(v)));
        let half = (g.width / 2.0).max(0.01);
        if let (Some(c), Some(a), Some(b), Some(back)) = (
            at(Vector3::zeros()),
            at(Vector3::y() * half),
            at(-Vector3::y() * half),
            at(-Vector3::z() * 0.06),
        ) {
            canvas.line(back, c, APPROACH);
            canvas.line(a, b, GRASP);
            canvas.line((c.0 - 5.0, c.1), (c.0 + 5.0, c.1), GRASP);
            canvas.line((c.0, c.1 - 5.0), (c.0, c.1 + 5.0), GRASP);
        }
    }
    Some((canvas.width, canvas.height, canvas.rgb))
}

/// Writes the thumbnail of `trace` to `path`; false (nothing written) when there is no capture.
pub fn write(path: &Path, trace: &EpisodeTrace) -> Result<bool> {
    let Some((w, h, rgb)) = render(trace) else {
        return Ok(false);
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|source| crate::base::error::Error::Write {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    crate::stage::sensor::export::write_rgb_png(path, w, h, &rgb)?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::math::Iso;
    use crate::episode::trace::GraspTrace;

    fn trace() -> EpisodeTrace {
        let k = Intrinsics {
            width: 40,
            height: 20,
            fx: 20.0,
            fy: 20.0,
            cx: 20.0,
            cy: 10.0,
        };
        EpisodeTrace {
            capture: Some(CaptureTrace {
                time: 1.0,
                world_from_camera: Iso::identity(),
                intrinsics: k,
                depth: vec![0.5; 800],
                cloud: vec![Point3::new(0.0, 0.0, 0.5), Point3::new(0.2, 0.0, 0.5)],
                mask: vec![true, true],
                truth: vec![true, false],
            }),
            candidates: vec![GraspTrace {
                world_from_tcp: Iso::translation(-0.2, 0.2, 0.5),
                width: 0.04,
                hand: None,
            }],
            chosen: Some(0),
            ..Default::default()
        }
    }

    #[test]
    fn mask_truth_and_grasp_are_drawn_where_they_project() {
        let (w, h, rgb) = render(&trace()).unwrap();
        assert_eq!((w, h), (20, 10));
        let at = |x: usize, y: usize| {
            [
                rgb[3 * (y * w + x)],
                rgb[3 * (y * w + x) + 1],
                rgb[3 * (y * w + x) + 2],
            ]
        };
        // (0, 0, 0.5) projects to the centre (10, 5): masked and true.
        assert_eq!(at(10, 5), HIT);
        // (0.2, 0, 0.5) to x = (20·0.4 + 20) / 2 = 14: masked, not the part.
        assert_eq!(at(14, 5), FALSE_POSITIVE);
        // The grasp at (-0.2, 0.2, 0.5) to (6, 9): the cross.
        assert_eq!(at(6, 9), GRASP);
        // Elsewhere the depth's grey.
        let g = at(1, 1);
        assert!(g[0] == g[1] && g[1] == g[2]);
    }

    #[test]
    fn an_episode_that_ended_before_its_capture_has_no_thumbnail() {
        assert!(render(&EpisodeTrace::default()).is_none());
    }
}
