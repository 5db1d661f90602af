//! Whether a capture sees the whole object, from the depth image and what the robot knows of its own
//! camera and table, not from ground truth.
//!
//! Two ways a wrist camera misses part of an object, each with a sign in the image:
//! - **Nearer than min-Z.** A stereo camera measures nothing nearer than f·B / d_max (0.29 m for the
//!   D415 at 848 × 480). The unmeasured patch looks like any other hole (a dark patch, a projector
//!   shadow); its rim gives it away: a surface that goes on nearer than min-Z crosses it, so measured
//!   pixels just beyond min-Z border unmeasured ones ([`Coverage::near_rim`]).
//! - **Outside the view.** From the observation pose 0.52 m above the table, the top of a 32 cm wine
//!   bottle leaves the top of the image. The object then reaches the edge of what the frame measures:
//!   scanning in from each image border across unmeasured pixels (the D415's left band, which the
//!   right imager does not see, is one), the first measured pixel lies on something above the table
//!   inside the workspace ([`Coverage::cut_at_edge`]). The table itself runs out of the view
//!   everywhere, which is why the height above it decides.
//!
//! The episode backs off along the view axis while either count is over its threshold
//! (`[settings.motion] observe_*`).

use crate::base::math::Iso;
use crate::model::observation::DepthFrame;

/// How far above the table a measured point is on an object (m): the D415's depth noise at the
/// observation's 0.5–0.6 m is 1–2 mm RMS (`facts.md`), so the table never reads this high, while the
/// flattest library object (a toothbrush lying down, 14 mm) still does.
pub const ABOVE_TABLE: f64 = 0.01;

/// What a capture misses, counted in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Coverage {
    /// Measured pixels within the band beyond min-Z that have an unmeasured 4-neighbour.
    pub near_rim: usize,
    /// First measured pixels in from an image border (per row from the left and right, per column
    /// from the top and bottom) on something above the table inside the workspace.
    pub cut_at_edge: usize,
}

/// What the robot knows to judge a capture by: its camera's min-Z and its table and workspace.
#[derive(Debug, Clone, Copy)]
pub struct CoverageRule {
    /// The camera's min-Z (m): f·B / d_max, from its datasheet.
    pub min_z: f64,
    /// How far beyond min-Z a rim pixel may be (m).
    pub band: f64,
    /// The table top's height (m) and how far above it a point is an object (m).
    pub table_height: f64,
    pub min_height: f64,
    /// The workspace: centre (x, y) and radius (m), as the cloud's crop.
    pub workspace_center: [f64; 2],
    pub workspace_radius: f64,
}

impl CoverageRule {
    /// Whether the camera-frame point of pixel (u, v) at depth z lies on an object in the workspace.
    fn on_object(&self, frame: &DepthFrame, world_from_camera: &Iso, u: usize, v: usize) -> bool {
        let k = &frame.intrinsics;
        let p = world_from_camera * k.point_at(u, v, frame.depth[v * k.width + u] as f64);
        let (dx, dy) = (
            p.x - self.workspace_center[0],
            p.y - self.workspace_center[1],
        );
        p.z >= self.table_height + self.min_height
            && dx * dx + dy * dy <= self.workspace_radius * self.workspace_radius
    }
}

/// How much of what is in front of the camera `frame` (taken from `world_from_camera`) misses.
pub fn coverage(frame: &DepthFrame, world_from_camera: &Iso, rule: &CoverageRule) -> Coverage {
    let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
    if frame.depth.len() != w * h || w == 0 || h == 0 {
        return Coverage::default();
    }
    Coverage {
        near_rim: near_rim_pixels(frame, rule.min_z, rule.band),
        cut_at_edge: edge_pixels(frame)
            .into_iter()
            .filter(|&(u, v)| rule.on_object(frame, world_from_camera, u, v))
            .count(),
    }
}

/// Measured pixels within `band` (m) beyond `min_z` that have an unmeasured 4-neighbour. Pixels on
/// the image border count their missing neighbours as measured (the frame's edge is not a hole).
pub fn near_rim_pixels(frame: &DepthFrame, min_z: f64, band: f64) -> usize {
    let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
    let depth = &frame.depth;
    if depth.len() != w * h {
        return 0;
    }
    let (lo, hi) = (min_z as f32, (min_z + band) as f32);
    let hole = |i: usize| depth[i] <= 0.0;
    let mut rim = 0;
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let z = depth[i];
            if !(z >= lo && z < hi) {
                continue;
            }
            let beside_hole = (u > 0 && hole(i - 1))
                || (u + 1 < w && hole(i + 1))
                || (v > 0 && hole(i - w))
                || (v + 1 < h && hole(i + w));
            rim += usize::from(beside_hole);
        }
    }
    rim
}

/// The first measured pixel in from each border: per row from the left and from the right, per column
/// from the top and from the bottom (a pixel found twice is listed once).
fn edge_pixels(frame: &DepthFrame) -> Vec<(usize, usize)> {
    let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
    let measured = |u: usize, v: usize| frame.depth[v * w + u] > 0.0;
    let mut found = std::collections::BTreeSet::new();
    for v in 0..h {
        found.extend((0..w).find(|&u| measured(u, v)).map(|u| (u, v)));
        found.extend((0..w).rev().find(|&u| measured(u, v)).map(|u| (u, v)));
    }
    for u in 0..w {
        found.extend((0..h).find(|&v| measured(u, v)).map(|v| (u, v)));
        found.extend((0..h).rev().find(|&v| measured(u, v)).map(|v| (u, v)));
    }
    found.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::observation::Intrinsics;

    fn frame(depth: Vec<f32>, w: usize, h: usize) -> DepthFrame {
        DepthFrame {
            intrinsics: Intrinsics {
                width: w,
                height: h,
                fx: 100.0,
                fy: 100.0,
                cx: w as f64 / 2.0,
                cy: h as f64 / 2.0,
            },
            depth,
        }
    }

    #[test]
    fn a_hole_ringed_by_near_pixels_is_a_rim_and_a_far_hole_is_not() {
        // 5 × 5 at 0.30 m with a hole in the middle: the 4 pixels beside it are the rim.
        let mut d = vec![0.30f32; 25];
        d[12] = 0.0;
        assert_eq!(near_rim_pixels(&frame(d.clone(), 5, 5), 0.29, 0.02), 4);
        // The same hole in a surface at 0.50 m (a shadow on the table) is no rim.
        let far: Vec<f32> = d.iter().map(|z| if *z > 0.0 { 0.5 } else { 0.0 }).collect();
        assert_eq!(near_rim_pixels(&frame(far, 5, 5), 0.29, 0.02), 0);
        // Near pixels with no hole beside them are no rim either (a surface just beyond min-Z).
        assert_eq!(near_rim_pixels(&frame(vec![0.30; 25], 5, 5), 0.29, 0.02), 0);
    }

    /// A camera 0.5 m above a table at z = 0, looking straight down (camera z = world -z).
    fn looking_down() -> Iso {
        Iso::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 0.5),
            nalgebra::UnitQuaternion::from_axis_angle(
                &nalgebra::Vector3::x_axis(),
                std::f64::consts::PI,
            ),
        )
    }

    fn rule() -> CoverageRule {
        CoverageRule {
            min_z: 0.29,
            band: 0.02,
            table_height: 0.0,
            min_height: 0.01,
            workspace_center: [0.0, 0.0],
            workspace_radius: 1.0,
        }
    }

    #[test]
    fn an_object_running_out_of_the_view_is_cut_at_the_edge_and_the_table_is_not() {
        let (w, h) = (10, 8);
        let table = vec![0.5f32; w * h];
        let c = coverage(&frame(table.clone(), w, h), &looking_down(), &rule());
        assert_eq!(c, Coverage::default(), "the table runs out of every view");
        // An object 0.1 m tall under the top rows, behind a band of holes on the left (the right
        // imager's blind band): its first measured pixels from the top and from the left count.
        let mut d = table;
        for v in 0..3 {
            for u in 0..w {
                d[v * w + u] = if u < 2 { 0.0 } else { 0.4 };
            }
        }
        let c = coverage(&frame(d, w, h), &looking_down(), &rule());
        // From the top: columns 2..10 (8); from the left and right: rows 0..3 (3 + 3); from the bottom
        // nothing (the table); the corner pixels found twice count once.
        assert_eq!(c.cut_at_edge, 8 + 3 + 3 - 2);
        assert_eq!(c.near_rim, 0);
    }

    #[test]
    fn a_frame_of_the_wrong_size_counts_nothing() {
        assert_eq!(near_rim_pixels(&frame(vec![0.3; 3], 5, 5), 0.29, 0.02), 0);
        assert_eq!(
            coverage(&frame(vec![0.3; 3], 5, 5), &looking_down(), &rule()),
            Coverage::default()
        );
    }
}
