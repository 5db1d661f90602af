//! The D415's depth as an analytic error model over ray-cast ground truth (`model = "analytic"`).
//!
//! Works in disparity, where the stereo error lives: d = f·B/z; Handa et al. (2014) pixel shifts with
//! bilinear resampling; Gaussian subpixel noise (σ ≈ 0.08 px, the datasheet's subpixel figure, so depth
//! RMS grows as Z²·σ/(f·B)); quantization to the subpixel step; back to depth in the 16-bit image's
//! units. Then what a structured-light stereo camera cannot see becomes a hole: points the right imager
//! cannot see (stereo occlusion, confirmed with a ray from the right imager), points the projector cannot
//! light (invalid, or noisier), grazing surfaces, and depths outside min-Z (f·B/d_max) and the far limit.
//! Depth discontinuities fatten the foreground (or leave flying pixels) by a configurable width, as
//! window-based matching does.
//!
//! Every random draw comes from a per-row ChaCha stream keyed by (seed, row), so the image is the same
//! for a seed whatever the thread count.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::raycast::{occlusion_candidates, RayImage, SceneGeometry};
use super::{DepthFrame, DepthSensor, HitLabel, Intrinsics, LabelImage};
use crate::base::math::{pt_to_gvec, Iso};
use crate::model::camera::StereoRig;

/// What happens to pixels the projector cannot light.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShadowMode {
    /// No projected texture: the match fails (the D415 on a plain surface, indoors).
    Invalid,
    /// Matched on passive texture alone: kept, with `shadow_noise_factor` × the subpixel noise.
    Noisier,
}

/// How depth discontinuities spill over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeMode {
    /// Background pixels beside a foreground edge take the foreground's depth (edge fattening).
    Fatten,
    /// They take a depth somewhere between foreground and background (flying pixels).
    Flying,
}

/// `[settings.sensor.analytic]` in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnalyticSettings {
    /// RMS subpixel disparity error (px): 0.08 for the D415 (datasheet, `facts.md`).
    pub subpixel_sigma: f64,
    /// σ of the per-pixel image-coordinate shifts resampled bilinearly (px): 0.5, as Handa et al. use.
    /// They correlate the noise of neighbouring pixels and roughen slanted surfaces and edges.
    pub shift_sigma: f64,
    /// Disparity quantization step (px). Assumed 1/32: finer than the 0.08 px noise, so the noise, not
    /// the step, sets the RMS, as the datasheet's subpixel figure implies.
    pub subpixel_step: f64,
    pub projector_shadow: ShadowMode,
    /// Noise multiplier for projector-shadowed pixels when `projector_shadow = "noisier"`.
    pub shadow_noise_factor: f64,
    /// Surfaces seen more obliquely than this (angle between view ray and normal) return no depth (deg).
    /// Assumed: stereo matching of a 7-pixel window breaks down as the surface foreshortens past ~80°.
    pub max_incidence_deg: f64,
    /// Width of edge fattening / flying pixels at depth discontinuities (px); 0 disables it.
    pub edge_width: usize,
    pub edge_mode: EdgeMode,
    /// A neighbour counts as foreground when it is nearer by more than this disparity (px).
    pub edge_jump_px: f64,
}

impl Default for AnalyticSettings {
    fn default() -> Self {
        AnalyticSettings {
            subpixel_sigma: 0.08,
            shift_sigma: 0.5,
            subpixel_step: 1.0 / 32.0,
            projector_shadow: ShadowMode::Invalid,
            shadow_noise_factor: 3.0,
            max_incidence_deg: 80.0,
            edge_width: 1,
            edge_mode: EdgeMode::Fatten,
            edge_jump_px: 1.0,
        }
    }
}

impl AnalyticSettings {
    /// Checks the numbers; the error names the field and what was expected.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        let non_negative = [
            ("subpixel_sigma", self.subpixel_sigma),
            ("shift_sigma", self.shift_sigma),
            ("subpixel_step", self.subpixel_step),
            ("shadow_noise_factor", self.shadow_noise_factor),
        ];
        for (name, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return Err((name, format!("a non-negative number, not {v}")));
            }
        }
        if !(self.max_incidence_deg > 0.0 && self.max_incidence_deg <= 90.0) {
            return Err(("max_incidence_deg", "an angle in (0, 90] degrees".into()));
        }
        if !(self.edge_jump_px > 0.0 && self.edge_jump_px.is_finite()) {
            return Err(("edge_jump_px", "a positive disparity step (px)".into()));
        }
        if self.edge_width > 16 {
            return Err(("edge_width", "at most 16 px".into()));
        }
        Ok(())
    }
}

/// The analytic D415.
#[derive(Debug)]
pub struct AnalyticD415 {
    pub rig: StereoRig,
    pub settings: AnalyticSettings,
    /// Per-frame working images, kept between frames (fresh ones cost page faults every frame).
    scratch: std::sync::Mutex<Option<Scratch>>,
}

#[derive(Debug)]
struct Scratch {
    truth: RayImage,
    states: Vec<PixelState>,
    disparity: Vec<f32>,
    draws: Vec<[f32; 3]>,
    noisy: Vec<f32>,
    rows: Vec<f32>,
    window_max: Vec<f32>,
}

impl Default for Scratch {
    fn default() -> Self {
        Scratch {
            truth: RayImage::empty(),
            states: Vec::new(),
            disparity: Vec::new(),
            draws: Vec::new(),
            noisy: Vec::new(),
            rows: Vec::new(),
            window_max: Vec::new(),
        }
    }
}

/// Salts that keep the model's random streams apart.
const SHIFT_STREAM: u64 = 0x5348_4946_5400_0001;
const EDGE_STREAM: u64 = 0x4544_4745_0000_0002;

/// Why a ground-truth pixel gets no depth (or more noise).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct PixelState {
    valid: bool,
    shadowed: bool,
}

impl AnalyticD415 {
    pub fn new(rig: StereoRig, settings: AnalyticSettings) -> Self {
        AnalyticD415 {
            rig,
            settings,
            scratch: std::sync::Mutex::new(None),
        }
    }

    /// Which pixels of `truth` the camera can measure, and which the projector leaves dark.
    fn visibility(
        &self,
        scene: &SceneGeometry,
        truth: &RayImage,
        world_from_camera: &Iso,
        states: &mut Vec<PixelState>,
    ) {
        let k = truth.intrinsics;
        let rig = &self.rig;
        let (min_z, max_z) = (rig.min_z(), rig.max_z());
        let min_cos = self.settings.max_incidence_deg.to_radians().cos() as f32;
        let right =
            pt_to_gvec(&(world_from_camera * nalgebra::Point3::new(rig.baseline, 0.0, 0.0)));
        let projector = pt_to_gvec(
            &(world_from_camera * nalgebra::Point3::new(rig.projector_offset, 0.0, 0.0)),
        );
        let fb_right = rig.fb() as f32;
        let fb_projector = (k.fx * rig.projector_offset) as f32;
        states.resize(k.width * k.height, PixelState::default());
        states.par_chunks_mut(k.width).enumerate().for_each_init(
            || (vec![false; k.width], vec![false; k.width]),
            |(occl, shade), (v, row)| {
                let depth = &truth.depth[v * k.width..(v + 1) * k.width];
                occlusion_candidates(depth, fb_right, occl);
                occlusion_candidates(depth, fb_projector, shade);
                row.fill(PixelState::default());
                for u in 0..k.width {
                    let i = v * k.width + u;
                    let z = depth[u] as f64;
                    if z <= 0.0 || z < min_z || z > max_z {
                        continue;
                    }
                    // Left of f·B/z the point is outside the right imager's view.
                    if u as f64 + 0.5 < fb_right as f64 / z {
                        continue;
                    }
                    if truth.view_cosine(i) < min_cos {
                        continue;
                    }
                    // Shadow rays only for the row scan's candidates: most pixels see both.
                    let (mut occluded, mut shadowed) = (false, false);
                    if occl[u] || shade[u] {
                        let p = pt_to_gvec(
                            &(world_from_camera * nalgebra::Point3::from(truth.point(i))),
                        );
                        // The segment to the point ends on its own surface: ignore its last mm.
                        let tolerance = (0.001 + 0.002 * z) as f32;
                        occluded = occl[u] && scene.blocked(right, p, tolerance);
                        shadowed = !occluded && shade[u] && scene.blocked(projector, p, tolerance);
                    }
                    if occluded {
                        continue;
                    }
                    if shadowed && self.settings.projector_shadow == ShadowMode::Invalid {
                        continue;
                    }
                    row[u] = PixelState {
                        valid: true,
                        shadowed,
                    };
                }
            },
        );
    }
}

/// The four pixels around continuous pixel coordinates (x, y) (pixel centres at integer + 0.5) and their
/// bilinear weights, or `None` when a tap falls outside the image.
fn bilinear_taps(k: &Intrinsics, x: f64, y: f64) -> Option<([usize; 4], [f32; 4])> {
    let (fx, fy) = (x - 0.5, y - 0.5);
    let (u0, v0) = (fx.floor(), fy.floor());
    if u0 < 0.0 || v0 < 0.0 || u0 + 1.0 >= k.width as f64 || v0 + 1.0 >= k.height as f64 {
        return None;
    }
    let (a, b) = ((fx - u0) as f32, (fy - v0) as f32);
    let i = v0 as usize * k.width + u0 as usize;
    Some((
        [i, i + 1, i + k.width, i + k.width + 1],
        [(1.0 - a) * (1.0 - b), a * (1.0 - b), (1.0 - a) * b, a * b],
    ))
}

/// Bilinear sample of `values` at (x, y), or `None` when a tap falls outside or is invalid (0) or the
/// taps straddle a jump larger than `max_spread`.
fn bilinear(values: &[f32], k: &Intrinsics, x: f64, y: f64, max_spread: f32) -> Option<f32> {
    let (taps, weights) = bilinear_taps(k, x, y)?;
    let (lo, hi) = taps.iter().fold((f32::INFINITY, 0.0f32), |(l, h), &t| {
        (l.min(values[t]), h.max(values[t]))
    });
    if lo <= 0.0 || hi - lo > max_spread {
        return None;
    }
    Some(taps.iter().zip(weights).map(|(&t, w)| w * values[t]).sum())
}

/// Per pixel, the largest disparity of a measurable (`noisy > 0`) pixel within `radius` (square window).
fn window_max_disparity(
    disparity: &[f32],
    noisy: &[f32],
    k: &Intrinsics,
    radius: usize,
    rows: &mut Vec<f32>,
    out: &mut Vec<f32>,
) {
    let (w, h) = (k.width, k.height);
    rows.resize(w * h, 0.0);
    rows.par_chunks_mut(w).enumerate().for_each(|(v, out)| {
        for (u, o) in out.iter_mut().enumerate() {
            let (a, b) = (u.saturating_sub(radius), (u + radius).min(w - 1));
            *o = (a..=b)
                .map(|x| v * w + x)
                .filter(|&j| noisy[j] > 0.0)
                .map(|j| disparity[j])
                .fold(0.0, f32::max);
        }
    });
    out.resize(w * h, 0.0);
    out.par_chunks_mut(w).enumerate().for_each(|(v, o)| {
        o.fill(0.0);
        let (a, b) = (v.saturating_sub(radius), (v + radius).min(h - 1));
        for y in a..=b {
            for (x, m) in o.iter_mut().zip(&rows[y * w..(y + 1) * w]) {
                *x = x.max(*m);
            }
        }
    });
}

/// The white noise of `draws` bilinearly resampled at (x, y), scaled back to unit variance.
fn correlated_noise(draws: &[[f32; 3]], k: &Intrinsics, x: f64, y: f64) -> Option<f32> {
    let (taps, weights) = bilinear_taps(k, x, y)?;
    let sum: f32 = taps
        .iter()
        .zip(weights)
        .map(|(&t, w)| w * draws[t][2])
        .sum();
    let norm: f32 = weights.iter().map(|w| w * w).sum();
    Some(sum / norm.sqrt())
}

impl AnalyticD415 {
    /// Noisy, quantized depth of every measurable pixel (`noisy`, 0 elsewhere).
    fn noisy_depth(
        &self,
        noisy: &mut Vec<f32>,
        states: &[PixelState],
        disparity: &[f32],
        draws: &[[f32; 3]],
    ) {
        // Noisy, quantized depth of every measurable pixel: disparity and noise both resampled
        // bilinearly at the shifted coordinates (the noise renormalized to unit variance), so the noise
        // of neighbouring pixels is correlated, as in Handa et al.
        let k = self.rig.intrinsics;
        let (s, rig) = (&self.settings, &self.rig);
        let fb = rig.fb();
        noisy.resize(k.width * k.height, 0.0);
        let max_spread = s.edge_jump_px as f32;
        let inv_step = if s.subpixel_step > 0.0 {
            1.0 / s.subpixel_step
        } else {
            0.0
        };
        let (min_d, max_d, max_z) = (rig.min_disparity.max(1e-6), rig.max_disparity, rig.max_z());
        noisy
            .par_chunks_mut(k.width)
            .enumerate()
            .for_each(|(v, row)| {
                for (u, out) in row.iter_mut().enumerate() {
                    *out = 0.0;
                    let i = v * k.width + u;
                    let state = states[i];
                    if !state.valid {
                        continue;
                    }
                    let [du, dv, white] = draws[i];
                    let (x, y) = (u as f64 + 0.5 + du as f64, v as f64 + 0.5 + dv as f64);
                    let d =
                        bilinear(disparity, &k, x, y, max_spread).unwrap_or(disparity[i]) as f64;
                    let g = correlated_noise(draws, &k, x, y).unwrap_or(white) as f64;
                    let sigma = if state.shadowed {
                        s.subpixel_sigma * s.shadow_noise_factor
                    } else {
                        s.subpixel_sigma
                    };
                    let d = d + sigma * g;
                    let d = if inv_step > 0.0 {
                        (d * inv_step).round() * s.subpixel_step
                    } else {
                        d
                    };
                    if d < min_d || d > max_d {
                        continue;
                    }
                    let z = fb / d;
                    if z <= max_z {
                        *out = rig.quantize_depth(z);
                    }
                }
            });
    }

    /// Edge effects: a pixel within `edge_width` of a nearer valid pixel takes (part of) its depth.
    /// Returns the frame's depth and the true label under each measured point.
    fn edges(
        &self,
        truth: &RayImage,
        disparity: &[f32],
        noisy: &[f32],
        window_max: &[f32],
        seed: u64,
    ) -> (Vec<f32>, Vec<HitLabel>) {
        // Edge effects: a pixel within `edge_width` of a nearer valid pixel takes (part of) its depth.
        let k = self.rig.intrinsics;
        let (s, rig) = (&self.settings, &self.rig);
        let n = k.width * k.height;
        let max_spread = s.edge_jump_px as f32;
        let mut depth = vec![0.0f32; n];
        let mut labels = vec![HitLabel::Nothing; n];
        let w = s.edge_width as isize;
        // The largest measurable disparity within `edge_width` of each pixel (a separable max filter):
        // only pixels with a nearer neighbour need the neighbourhood search below.
        depth
            .par_chunks_mut(k.width)
            .zip(labels.par_chunks_mut(k.width))
            .enumerate()
            .for_each(|(v, (drow, lrow))| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed ^ EDGE_STREAM);
                rng.set_stream(v as u64);
                for u in 0..k.width {
                    let i = v * k.width + u;
                    let own = disparity[i];
                    let mut front: Option<usize> = None;
                    let search = if window_max[i] - own > max_spread {
                        w
                    } else {
                        -1
                    };
                    for dv in -search..=search {
                        for du in -w..=w {
                            let (uu, vv) = (u as isize + du, v as isize + dv);
                            if (du, dv) == (0, 0)
                                || uu < 0
                                || vv < 0
                                || uu >= k.width as isize
                                || vv >= k.height as isize
                            {
                                continue;
                            }
                            let j = vv as usize * k.width + uu as usize;
                            if noisy[j] > 0.0
                                && disparity[j] - own > max_spread
                                && front.is_none_or(|f| disparity[j] > disparity[f])
                            {
                                front = Some(j);
                            }
                        }
                    }
                    match (front, s.edge_mode) {
                        (Some(j), EdgeMode::Fatten) => {
                            drow[u] = noisy[j];
                            lrow[u] = truth.label[j];
                        }
                        (Some(j), EdgeMode::Flying) if noisy[i] > 0.0 => {
                            let t: f32 = rng.random();
                            drow[u] =
                                rig.quantize_depth((noisy[j] + t * (noisy[i] - noisy[j])) as f64);
                            lrow[u] = HitLabel::Nothing;
                        }
                        (Some(j), EdgeMode::Flying) => {
                            drow[u] = noisy[j];
                            lrow[u] = truth.label[j];
                        }
                        (None, _) if noisy[i] > 0.0 => {
                            drow[u] = noisy[i];
                            lrow[u] = truth.label[i];
                        }
                        (None, _) => {}
                    }
                }
            });
        (depth, labels)
    }
}

/// Per-pixel draws: the Handa shift (du, dv) and a white noise field.
fn draw_pixel_noise(draws: &mut Vec<[f32; 3]>, k: &Intrinsics, seed: u64, shift_sigma: f64) {
    // Per-pixel draws: the Handa shift (du, dv) and a white noise field. Every pixel draws, valid or
    // not, so one pixel's validity never shifts the stream of its neighbours.
    draws.resize(k.width * k.height, [0.0; 3]);
    draws
        .par_chunks_mut(k.width)
        .enumerate()
        .for_each(|(v, row)| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ SHIFT_STREAM);
            rng.set_stream(v as u64);
            for d in row.iter_mut() {
                *d = [
                    rng.sample::<f32, _>(StandardNormal) * shift_sigma as f32,
                    rng.sample::<f32, _>(StandardNormal) * shift_sigma as f32,
                    rng.sample::<f32, _>(StandardNormal),
                ];
            }
        });
}

impl DepthSensor for AnalyticD415 {
    fn name(&self) -> &'static str {
        "analytic"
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
        let k = self.rig.intrinsics;
        let s = &self.settings;
        let rig = &self.rig;
        let fb = rig.fb();
        // Buffers of the last frame when nobody else holds them; every element is rewritten below.
        let mut b = self
            .scratch
            .try_lock()
            .ok()
            .and_then(|mut slot| slot.take())
            .unwrap_or_default();
        let Scratch {
            truth,
            states,
            disparity,
            draws,
            noisy,
            rows,
            window_max,
        } = &mut b;
        truth.render_into(scene, world_from_camera, &k, rig.max_z() * 1.01);
        self.visibility(scene, truth, world_from_camera, states);
        let n = k.width * k.height;

        // Ideal disparity of every hit (the resampling reads across the whole image, holes included).
        disparity.resize(n, 0.0);
        disparity
            .par_iter_mut()
            .zip(&truth.depth)
            .for_each(|(d, &z)| *d = if z > 0.0 { (fb / z as f64) as f32 } else { 0.0 });
        draw_pixel_noise(draws, &k, seed, s.shift_sigma);
        self.noisy_depth(noisy, states, disparity, draws);
        window_max_disparity(disparity, noisy, &k, s.edge_width, rows, window_max);
        let (depth, labels) = self.edges(truth, disparity, noisy, window_max, seed);
        if let Ok(mut slot) = self.scratch.try_lock() {
            *slot = Some(b);
        }
        (
            DepthFrame {
                intrinsics: k,
                depth,
            },
            LabelImage { labels },
        )
    }
}
