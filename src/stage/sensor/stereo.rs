//! The D415's depth computed the way the camera computes it (`model = "active_stereo"`): left and right
//! IR images are ray-cast under the projector's fixed pseudo-random dot pattern, noised, and matched by
//! census transform + semi-global matching; holes beside edges, edge fattening, quantization and failure
//! on grazing or dark surfaces then emerge from the matching instead of being painted on.
//!
//! Our own SGM: the maintained Rust stereo crates we could find wrap OpenCV (a C++ build we do not want in
//! a `cargo build`) or do plain block matching. This one keeps the cost volume as one contiguous `u8`
//! buffer (pixel-major, disparity-minor) and the path sums as `u16`, reused between frames; path costs
//! are `u8` in loops the compiler vectorizes; horizontal paths run in parallel over rows, vertical ones
//! over column strips, diagonal ones row by row over column chunks. Nothing is allocated per pixel.
//!
//! Image formation (after SAPIEN's D415 preset, `facts.md`): intensity ∝ albedo·(projector·pattern·
//! cos θ/r² + ambient), auto-exposed so the brightest 2 % sit near full scale; multiplicative speckle
//! (Gamma, shape 1333 — at that shape indistinguishable from a normal of σ = 1/√1333) and additive thermal
//! noise (σ = 0.25 on 0–255), drawn as one normal of the combined σ; 8-bit IR.
//! Matching: 7×7 census, 4 (or 8) SGM paths with P1 = 8, P2 = 32, winner-takes-all with a 15 %
//! uniqueness ratio, subpixel refinement by a parabola through the SSD of the IR intensities (census
//! costs lock subpixel estimates to integers), left–right check ≤ 1 px against the right view's own
//! winner, 3×3 median, and a speckle filter (OpenCV's `filterSpeckles`) that removes small islands of
//! mismatches.

use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::raycast::{
    occlusion_candidates, occlusion_candidates_leftward, RayImage, SceneGeometry,
};
use super::{DepthFrame, DepthSensor, GreyImage, HitLabel, Intrinsics, LabelImage};
use crate::base::math::{pt_to_gvec, Iso};
use crate::model::camera::StereoRig;

mod sgm;
use sgm::*;

/// `[settings.sensor.active_stereo]` in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StereoSettings {
    /// Projector irradiance on a dot's centre at 1 m, relative to the ambient IR (both on a white surface).
    pub projector_power: f64,
    /// Ambient IR radiance of a white surface (the unit the projector is measured in).
    pub ambient: f64,
    /// Auto exposure aims the 98th percentile of the left image at this fraction of full scale...
    pub exposure_target: f64,
    /// ...with at most this gain (full scale per unit radiance): dim, distant scenes stay dark.
    pub max_gain: f64,
    /// Fraction of pattern cells (one imager pixel wide) that hold a dot.
    pub dot_density: f64,
    /// Dot radius (σ of its Gaussian profile) in imager pixels.
    pub dot_sigma_px: f64,
    /// Seed of the fixed dot pattern (the projector's pattern does not change between frames).
    pub pattern_seed: u64,
    /// Relative σ of multiplicative speckle (1/√1333 for SAPIEN's Gamma(1333, 1/1333)).
    pub speckle_sigma: f64,
    /// Thermal noise σ in 8-bit grey levels.
    pub thermal_sigma: f64,
    /// SGM smoothness penalties for 1-px and larger disparity changes.
    pub p1: u8,
    pub p2: u8,
    /// 4 (horizontal + vertical) or 8 (plus diagonals) aggregation paths.
    pub paths: usize,
    /// A match is ambiguous when another disparity (not a neighbour) costs less than (1 + this)× the best.
    pub uniqueness: f64,
    /// Largest left/right disparity disagreement kept (px).
    pub lr_max_diff: f64,
    /// Median filter size on the disparity (1: off, 3: 3×3).
    pub median: usize,
    /// Connected regions of similar disparity smaller than this many pixels are removed (OpenCV's
    /// speckle filter; 0: off)...
    pub speckle_size: usize,
    /// ...where neighbours within this disparity difference (px) belong to one region.
    pub speckle_range: f64,
}

impl Default for StereoSettings {
    fn default() -> Self {
        StereoSettings {
            projector_power: 12.0,
            ambient: 1.0,
            exposure_target: 0.85,
            max_gain: 0.5,
            dot_density: 0.25,
            dot_sigma_px: 0.8,
            pattern_seed: 0xD415,
            speckle_sigma: 1.0 / 1333f64.sqrt(),
            thermal_sigma: 0.25,
            p1: 8,
            p2: 32,
            paths: 4,
            uniqueness: 0.15,
            lr_max_diff: 1.0,
            median: 3,
            speckle_size: 100,
            speckle_range: 1.0,
        }
    }
}

impl StereoSettings {
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        if self.paths != 4 && self.paths != 8 {
            return Err(("paths", format!("4 or 8, not {}", self.paths)));
        }
        if self.median != 1 && self.median != 3 {
            return Err(("median", format!("1 (off) or 3, not {}", self.median)));
        }
        if self.p1 >= self.p2 {
            return Err(("p1", "a penalty smaller than p2".into()));
        }
        // Path costs stay below 48 (census) + p2 and each step adds p1 to one: all of it in a u8.
        if CENSUS_BITS as u32 + self.p1 as u32 + self.p2 as u32 > 255 {
            return Err(("p2", "p1 + p2 ≤ 207, so path costs fit in 8 bits".into()));
        }
        let non_negative = [
            ("projector_power", self.projector_power),
            ("ambient", self.ambient),
            ("speckle_sigma", self.speckle_sigma),
            ("thermal_sigma", self.thermal_sigma),
            ("uniqueness", self.uniqueness),
            ("lr_max_diff", self.lr_max_diff),
            ("speckle_range", self.speckle_range),
        ];
        for (name, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return Err((name, format!("a non-negative number, not {v}")));
            }
        }
        if !(self.dot_density > 0.0 && self.dot_density <= 1.0) {
            return Err(("dot_density", "a fraction in (0, 1]".into()));
        }
        if !(self.dot_sigma_px > 0.0 && self.dot_sigma_px <= 4.0) {
            return Err(("dot_sigma_px", "a dot radius in (0, 4] px".into()));
        }
        if !(self.exposure_target > 0.0 && self.exposure_target <= 1.0 && self.max_gain > 0.0) {
            return Err((
                "exposure_target",
                "a fraction of full scale in (0, 1], with a positive max_gain".into(),
            ));
        }
        Ok(())
    }
}

/// Census window half-size (7×7) and its bit count.
const CENSUS_RADIUS: usize = 3;
const CENSUS_BITS: u8 = 48;

/// The projector's dot pattern in its own normalized image coordinates (x/z, y/z): a grid of cells one
/// imager pixel wide, each holding at most one Gaussian dot at a fixed random position. Sampled
/// analytically (sum of the dots of the 3×3 nearest cells), not from an interpolated texture: texture
/// interpolation makes the image's local shape depend on the subpixel phase, which locks subpixel
/// disparities to integers.
struct DotPattern {
    width: usize,
    height: usize,
    /// Cells per unit of normalized coordinate (the imager's focal length in pixels).
    scale: f64,
    /// Dot centre within its cell, or NaN for an empty cell.
    dots: Vec<[f32; 2]>,
    inv_two_sigma2: f32,
}

impl DotPattern {
    /// Covers ±45° × ±32° (wider than the imagers' 65° × 40°, as the D415's projector is).
    fn new(k: &Intrinsics, s: &StereoSettings) -> Self {
        let scale = k.fx;
        let width = (2.0 * scale * 45f64.to_radians().tan()).ceil() as usize;
        let height = (2.0 * scale * 32f64.to_radians().tan()).ceil() as usize;
        let mut rng = ChaCha8Rng::seed_from_u64(s.pattern_seed);
        let dots = (0..width * height)
            .map(|_| {
                let present = rng.random::<f64>() < s.dot_density;
                let (x, y) = (rng.random::<f32>(), rng.random::<f32>());
                if present {
                    [x, y]
                } else {
                    [f32::NAN, f32::NAN]
                }
            })
            .collect();
        DotPattern {
            width,
            height,
            scale,
            dots,
            inv_two_sigma2: (1.0 / (2.0 * s.dot_sigma_px * s.dot_sigma_px)) as f32,
        }
    }

    /// Pattern intensity (0–1) at normalized projector coordinates.
    fn sample(&self, x: f64, y: f64) -> f32 {
        let px = (x * self.scale + self.width as f64 / 2.0) as f32;
        let py = (y * self.scale + self.height as f64 / 2.0) as f32;
        let (cx, cy) = (px.floor() as isize, py.floor() as isize);
        let mut sum = 0.0f32;
        for gy in cy - 1..=cy + 1 {
            if gy < 0 || gy >= self.height as isize {
                continue;
            }
            for gx in cx - 1..=cx + 1 {
                if gx < 0 || gx >= self.width as isize {
                    continue;
                }
                let [ox, oy] = self.dots[gy as usize * self.width + gx as usize];
                if ox.is_nan() {
                    continue;
                }
                let (ex, ey) = (px - (gx as f32 + ox), py - (gy as f32 + oy));
                sum += (-(ex * ex + ey * ey) * self.inv_two_sigma2).exp();
            }
        }
        sum.min(1.0)
    }
}

/// The active-stereo D415.
pub struct ActiveStereoD415 {
    pub rig: StereoRig,
    pub settings: StereoSettings,
    pattern: DotPattern,
    /// The cost and aggregation volumes (150 MB at 848×480), kept between frames: allocating them
    /// fresh each frame costs more in page faults than the matching itself.
    volumes: std::sync::Mutex<Option<(Vec<u8>, Vec<u16>)>>,
    /// The two views' ray-cast images and radiance, kept between frames for the same reason.
    images: std::sync::Mutex<Option<ViewBuffers>>,
}

struct ViewBuffers {
    truth: RayImage,
    right_view: RayImage,
    left: Vec<f32>,
    right: Vec<f32>,
}

impl Default for ViewBuffers {
    fn default() -> Self {
        ViewBuffers {
            truth: RayImage::empty(),
            right_view: RayImage::empty(),
            left: Vec::new(),
            right: Vec::new(),
        }
    }
}

/// The IR image pair and the disparity image (pixels, 0: none) of one capture, for inspection and export.
pub struct StereoCapture {
    pub left_ir: Vec<u8>,
    pub right_ir: Vec<u8>,
    pub disparity: Vec<f32>,
}

const LEFT_NOISE: u64 = 0x4c45_4654_0000_0003;
const RIGHT_NOISE: u64 = 0x5249_4748_5400_0004;

impl ActiveStereoD415 {
    pub fn new(rig: StereoRig, settings: StereoSettings) -> Self {
        let pattern = DotPattern::new(&rig.intrinsics, &settings);
        ActiveStereoD415 {
            rig,
            settings,
            pattern,
            volumes: std::sync::Mutex::new(None),
            images: std::sync::Mutex::new(None),
        }
    }

    /// Renders one imager's noiseless IR radiance (relative to a white surface under the ambient light
    /// being 1). `offset` is that imager's position along +x from the left imager (0 or the baseline).
    fn render_radiance(
        &self,
        scene: &SceneGeometry,
        world_from_left: &Iso,
        offset: f64,
        view: &mut RayImage,
        ir: &mut Vec<f32>,
    ) {
        let k = self.rig.intrinsics;
        let s = &self.settings;
        let world_from_imager = world_from_left * nalgebra::Translation3::new(offset, 0.0, 0.0);
        view.render_into(scene, &world_from_imager, &k, self.rig.max_range * 1.01);
        let view = &*view;
        // The projector in this imager's frame.
        let projector_x = self.rig.projector_offset - offset;
        let projector = pt_to_gvec(&(world_from_imager * Point3::new(projector_x, 0.0, 0.0)));
        let fb_projector = (k.fx * projector_x.abs()) as f32;
        ir.resize(k.width * k.height, 0.0);
        ir.par_chunks_mut(k.width).enumerate().for_each_init(
            || vec![false; k.width],
            |shade, (v, row)| {
                let depth = &view.depth[v * k.width..(v + 1) * k.width];
                if projector_x >= 0.0 {
                    occlusion_candidates(depth, fb_projector, shade);
                } else {
                    occlusion_candidates_leftward(depth, fb_projector, shade);
                }
                for u in 0..k.width {
                    let i = v * k.width + u;
                    let mut radiance = 0.0;
                    if depth[u] > 0.0 {
                        let p = view.point(i);
                        let albedo = view.albedo[i] as f64;
                        let to_surface = p - Vector3::new(projector_x, 0.0, 0.0);
                        let r2 = to_surface.norm_squared();
                        let n = view.normal[i];
                        let n = Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64);
                        let cos = (-to_surface.dot(&n) / r2.sqrt()).max(0.0);
                        let lit = cos > 0.0
                            && !(shade[u]
                                && scene.blocked(
                                    projector,
                                    pt_to_gvec(&(world_from_imager * Point3::from(p))),
                                    (0.001 + 0.002 * p.z) as f32,
                                ));
                        let dots = if lit {
                            s.projector_power
                                * self.pattern.sample(
                                    to_surface.x / to_surface.z,
                                    to_surface.y / to_surface.z,
                                ) as f64
                                * cos
                                / r2
                        } else {
                            0.0
                        };
                        radiance = albedo * (dots + s.ambient);
                    }
                    row[u] = radiance as f32;
                }
            },
        );
    }

    /// Auto exposure, as the D415 runs it: the gain that puts the 98th percentile of the left image's
    /// radiance at `exposure_target` of full scale (capped at `max_gain`).
    fn exposure(&self, radiance: &[f32]) -> f64 {
        let s = &self.settings;
        let mut sample: Vec<f32> = radiance
            .iter()
            .step_by(7)
            .copied()
            .filter(|r| *r > 0.0)
            .collect();
        if sample.is_empty() {
            return s.max_gain;
        }
        let at = (sample.len() as f64 * 0.98) as usize;
        let at = at.min(sample.len() - 1);
        let (_, p98, _) = sample.select_nth_unstable_by(at, f32::total_cmp);
        (s.exposure_target / *p98 as f64).min(s.max_gain)
    }

    /// 8-bit IR image: gain, multiplicative speckle, thermal noise, rounding and clipping.
    fn expose(&self, radiance: &[f32], gain: f64, seed: u64) -> Vec<u8> {
        let k = self.rig.intrinsics;
        let s = &self.settings;
        let (speckle, thermal) = (s.speckle_sigma as f32, s.thermal_sigma as f32);
        let mut ir = vec![0u8; radiance.len()];
        ir.par_chunks_mut(k.width).enumerate().for_each(|(v, row)| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(v as u64);
            for (u, out) in row.iter_mut().enumerate() {
                // Speckle (σ ∝ signal) and thermal noise are independent Gaussians: one draw with the
                // combined σ has the same distribution as two.
                let noise: f32 = rng.sample(StandardNormal);
                let signal = (255.0 * gain) as f32 * radiance[v * k.width + u];
                let sigma = ((signal * speckle).powi(2) + thermal * thermal).sqrt();
                *out = (signal + sigma * noise).round().clamp(0.0, 255.0) as u8;
            }
        });
        ir
    }

    /// The capture with its intermediate images: the IR pair and the disparity image.
    pub fn capture_full(
        &self,
        scene: &SceneGeometry,
        world_from_camera: &Iso,
        seed: u64,
    ) -> (DepthFrame, LabelImage, StereoCapture) {
        let k = self.rig.intrinsics;
        let mut b = self
            .images
            .try_lock()
            .ok()
            .and_then(|mut slot| slot.take())
            .unwrap_or_default();
        let ViewBuffers {
            truth,
            right_view,
            left,
            right,
        } = &mut b;
        self.render_radiance(scene, world_from_camera, 0.0, truth, left);
        self.render_radiance(
            scene,
            world_from_camera,
            self.rig.baseline,
            right_view,
            right,
        );
        let truth = &*truth;
        let gain = self.exposure(left);
        let left_ir = self.expose(left, gain, seed ^ LEFT_NOISE);
        let right_ir = self.expose(right, gain, seed ^ RIGHT_NOISE);
        let disparity = self.match_pair(&left_ir, &right_ir);
        let fb = self.rig.fb();
        let (min_z, max_z) = (self.rig.min_z(), self.rig.max_z());
        let n = k.width * k.height;
        let mut depth = vec![0.0f32; n];
        let mut labels = vec![HitLabel::Nothing; n];
        depth
            .par_chunks_mut(k.width)
            .zip(labels.par_chunks_mut(k.width))
            .enumerate()
            .for_each(|(v, (drow, lrow))| {
                for u in 0..k.width {
                    let d = disparity[v * k.width + u] as f64;
                    if d <= 0.0 {
                        continue;
                    }
                    let z = fb / d;
                    if z < min_z || z > max_z {
                        continue;
                    }
                    let zq = self.rig.quantize_depth(z);
                    drow[u] = zq;
                    lrow[u] = label_near(truth, u, v, zq);
                }
            });
        if let Ok(mut slot) = self.images.try_lock() {
            *slot = Some(b);
        }
        (
            DepthFrame {
                intrinsics: k,
                depth,
            },
            LabelImage { labels },
            StereoCapture {
                left_ir,
                right_ir,
                disparity,
            },
        )
    }

    /// Census + SGM + WTA + uniqueness + left–right check + median: disparity per left pixel (0: none),
    /// including the disparity shift.
    pub fn match_pair(&self, left: &[u8], right: &[u8]) -> Vec<f32> {
        let k = self.rig.intrinsics;
        let s = &self.settings;
        let (w, h) = (k.width, k.height);
        let shift = self.rig.min_disparity.round() as usize;
        let nd = (self.rig.max_disparity - self.rig.min_disparity)
            .round()
            .max(1.0) as usize;
        let cl = census(left, w, h);
        let cr = census(right, w, h);

        // Cost volume [v][u][d]: Hamming distance of the census codes of left (u, v) and right (u − d, v).
        // Reuse the volumes of the last frame when nobody else holds them (every entry is rewritten).
        let reused = self.volumes.try_lock().ok().and_then(|mut v| v.take());
        let (mut cost, mut sum) = match reused {
            Some((c, s)) if c.len() == w * h * nd => (c, s),
            _ => (vec![0u8; w * h * nd], vec![0u16; w * h * nd]),
        };
        cost.par_chunks_mut(w * nd)
            .enumerate()
            .for_each(|(v, row)| {
                let (lrow, rrow) = (&cl[v * w..(v + 1) * w], &cr[v * w..(v + 1) * w]);
                for u in 0..w {
                    let c = &mut row[u * nd..(u + 1) * nd];
                    let reach = (u + 1).saturating_sub(shift).min(nd);
                    // Disparities reaching past the right image's left edge cost the most.
                    c[reach..].fill(CENSUS_BITS);
                    if reach == 0 {
                        continue;
                    }
                    // Right pixels u − shift − d for d = 0..reach, i.e. a contiguous run read backwards.
                    let right_run = &rrow[u + 1 - shift - reach..u + 1 - shift];
                    let code = lrow[u];
                    for (cd, &r) in c[..reach].iter_mut().zip(right_run.iter().rev()) {
                        *cd = (code ^ r).count_ones() as u8;
                    }
                }
            });
        aggregate_horizontal(&cost, &mut sum, w, nd, s.p1, s.p2);
        aggregate_vertical(&cost, &mut sum, w, h, nd, s.p1, s.p2);
        if s.paths == 8 {
            for (dy, dx) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
                aggregate_diagonal(&cost, &mut sum, w, h, nd, dy, dx, s.p1, s.p2);
            }
        }
        // Winner takes all, per row, and the right view's own winner (min over d of the cost of left
        // pixel u_r + d) for the left–right check. Integer arithmetic throughout, so the scans vectorize.
        let mut disparity = vec![0.0f32; w * h];
        let ratio = (100.0 * s.uniqueness).round() as u32;
        disparity.par_chunks_mut(w).enumerate().for_each_init(
            || (vec![0u16; w], vec![u16::MAX; w]),
            |(right_disp, right_cost), (v, out)| {
                let row = &sum[v * w * nd..(v + 1) * w * nd];
                right_cost.fill(u16::MAX);
                right_disp.fill(u16::MAX);
                // A constant stride (nd + 1) through the row, which the prefetcher follows.
                for ur in 0..w.saturating_sub(shift) {
                    let reach = (w - shift - ur).min(nd);
                    let (mut best, mut best_d) = (u16::MAX, u16::MAX);
                    let base = (ur + shift) * nd;
                    for d in 0..reach {
                        let x = row[base + d * (nd + 1)];
                        let better = x < best;
                        best = if better { x } else { best };
                        best_d = if better { d as u16 } else { best_d };
                    }
                    right_cost[ur] = best;
                    right_disp[ur] = best_d;
                }
                for u in 0..w {
                    out[u] = 0.0;
                    if u < shift + 1 {
                        continue;
                    }
                    let c = &row[u * nd..(u + 1) * nd];
                    let reach = (u - shift + 1).min(nd);
                    let c = &c[..reach];
                    let best_cost = c.iter().copied().min().unwrap_or(u16::MAX);
                    let best = c.iter().position(|&x| x == best_cost).unwrap_or(0);
                    if best == 0 || best + 1 >= reach {
                        continue;
                    }
                    // Uniqueness: no disparity beyond the best's neighbours within `ratio` % of it.
                    let others = c[..best - 1]
                        .iter()
                        .chain(&c[best + 2..])
                        .copied()
                        .min()
                        .unwrap_or(u16::MAX);
                    if (others as u32) * 100 < (best_cost as u32) * (100 + ratio) {
                        continue;
                    }
                    let d = best as f64 + subpixel(left, right, w, h, u, v, shift + best);
                    // Left–right consistency: the right pixel this one lands on must pick the same
                    // disparity when it searches the left image.
                    let ur = u as isize - shift as isize - d.round() as isize;
                    let consistent = ur >= 0
                        && right_disp[ur as usize] != u16::MAX
                        && (right_disp[ur as usize] as f64 - d).abs() <= s.lr_max_diff;
                    if consistent {
                        out[u] = (d + shift as f64) as f32;
                    }
                }
            },
        );
        if let Ok(mut slot) = self.volumes.try_lock() {
            *slot = Some((cost, sum));
        }
        let mut disparity = if s.median == 3 {
            median3(&disparity, w, h)
        } else {
            disparity
        };
        if s.speckle_size > 0 {
            remove_speckles(&mut disparity, w, h, s.speckle_size, s.speckle_range as f32);
        }
        disparity
    }
}

/// Subpixel offset of an integer match by a parabola through the 5×5 sum of squared differences of the
/// IR intensities at d − 1, d, d + 1. Census and SGM costs are not smooth in the shift and lock the
/// estimate to integers; SSD of a band-limited image is close to quadratic, so the parabola's vertex is
/// nearly unbiased.
fn subpixel(left: &[u8], right: &[u8], w: usize, h: usize, u: usize, v: usize, d: usize) -> f64 {
    const R: usize = 2;
    if v < R || v + R >= h || u + R >= w || u < d + 1 + R {
        return 0.0;
    }
    let mut ssd = [0i64; 3];
    for (k, s) in ssd.iter_mut().enumerate() {
        let dd = d + k - 1;
        for y in v - R..=v + R {
            let lrow = &left[y * w + u - R..=y * w + u + R];
            let rrow = &right[y * w + u - R - dd..=y * w + u + R - dd];
            for (&a, &b) in lrow.iter().zip(rrow) {
                let e = a as i64 - b as i64;
                *s += e * e;
            }
        }
    }
    let (a, b, c) = (ssd[0] as f64, ssd[1] as f64, ssd[2] as f64);
    let denom = a + c - 2.0 * b;
    if denom <= 0.0 {
        return 0.0;
    }
    (0.5 * (a - c) / denom).clamp(-1.0, 1.0)
}

/// The label of a left-view truth pixel near (u, v) whose depth agrees with the measured `z`, or Nothing
/// for a point on no surface (a fattened edge, a mismatch).
fn label_near(truth: &RayImage, u: usize, v: usize, z: f32) -> HitLabel {
    let k = &truth.intrinsics;
    let tolerance = 0.005 + 0.02 * z;
    let own = v * k.width + u;
    if truth.depth[own] > 0.0 && (truth.depth[own] - z).abs() < tolerance {
        return truth.label[own];
    }
    let mut best: Option<(f32, HitLabel)> = None;
    for dv in -2isize..=2 {
        for du in -2isize..=2 {
            let (uu, vv) = (u as isize + du, v as isize + dv);
            if uu < 0 || vv < 0 || uu >= k.width as isize || vv >= k.height as isize {
                continue;
            }
            let j = vv as usize * k.width + uu as usize;
            let t = truth.depth[j];
            let err = (t - z).abs() + 1e-4 * (du * du + dv * dv) as f32;
            if t > 0.0 && (t - z).abs() < tolerance && best.is_none_or(|b| err < b.0) {
                best = Some((err, truth.label[j]));
            }
        }
    }
    best.map_or(HitLabel::Nothing, |b| b.1)
}

impl DepthSensor for ActiveStereoD415 {
    fn name(&self) -> &'static str {
        "active_stereo"
    }

    fn rig(&self) -> &StereoRig {
        &self.rig
    }

    fn capture(
        &self,
        scene: &SceneGeometry,
        world_from_camera: &Iso,
        seed: u64,
    ) -> (DepthFrame, LabelImage) {
        let (frame, labels, _) = self.capture_full(scene, world_from_camera, seed);
        (frame, labels)
    }

    fn capture_with_views(
        &self,
        scene: &SceneGeometry,
        world_from_camera: &Iso,
        seed: u64,
    ) -> (DepthFrame, LabelImage, Vec<GreyImage>) {
        let (frame, labels, full) = self.capture_full(scene, world_from_camera, seed);
        let k = self.rig.intrinsics;
        let image = |name, pixels| GreyImage {
            name,
            width: k.width,
            height: k.height,
            pixels,
        };
        let views = vec![
            image("ir_left", full.left_ir),
            image("ir_right", full.right_ir),
        ];
        (frame, labels, views)
    }
}
