//! Antipodal parallel-jaw grasps from a partial point cloud, in the manner of GraspNet-style analytic
//! samplers: contact pairs on the masked part whose connecting line lies inside both friction cones, a
//! fan of approach directions around each closing axis, and a collision check of the gripper boxes (swept
//! along the approach) against the *whole* observed cloud and the table plane.

use nalgebra::{Point3, Rotation3, Unit, UnitQuaternion, Vector3};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{
    estimate_normals, GraspCandidate, GraspGenerator, GraspRequest, GripperModel, VoxelGrid,
};
use crate::base::math::{rotation_from_zy, Iso};

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AntipodalSettings {
    /// Friction coefficient assumed for the friction-cone test (GraspNet evaluates μ from 0.2 to 1.2).
    pub friction: f64,
    /// How many first contacts to sample on the part.
    pub samples: usize,
    /// Rotations of the approach about the closing axis, away from top-down (rad).
    pub approach_angles: Vec<f64>,
    /// How far past the contact midpoint the TCP may go along the approach (m). Negative depths stop
    /// the TCP short, so the contacts sit on the pad's lower part, towards the fingertip: the only way
    /// to pinch a part lying flat on the table (a 16 mm toothbrush handle) without the fingertips
    /// meeting the table.
    pub depths: Vec<f64>,
    /// Extra opening on each side beyond the contact distance (m).
    pub clearance: f64,
    /// Length of the straight approach from the pregrasp (m); its swept volume must be free.
    pub approach_distance: f64,
    /// Cloud points closer than this to a gripper box count as a collision (m).
    pub collision_margin: f64,
    /// Points off the mask closer than this to a finger at the grasp pose reject the grasp: touching
    /// another part is a wrong-part grasp (m).
    pub other_part_clearance: f64,
    /// A finger may reach this far into space hidden behind an observed surface (m); deeper means it could
    /// meet geometry the camera cannot see (the back of a handle, a gap behind a bar).
    pub max_hidden_depth: f64,
    /// Gripper boxes must stay this far above the table (m).
    pub table_clearance: f64,
    /// Minimum number of part points between the pads.
    pub min_points_between: usize,
    /// Radius for normal estimation (m).
    pub normal_radius: f64,
    /// Score weight of pad coverage (the fraction of the pad face the part fills). Pinching a mug
    /// handle's corner with half a pad let the mug pivot and drove the pad 3–4 mm into the handle.
    pub coverage_weight: f64,
    /// When no two-sided pair gives a grasp, try one-sided pairs (close along a contact's inward normal
    /// across the part as far as it was observed). Single-view D415 depth loses a knob's grazing sides.
    pub one_sided: bool,
    pub top_k: usize,
}

impl Default for AntipodalSettings {
    fn default() -> Self {
        AntipodalSettings {
            friction: 0.8,
            samples: 300,
            approach_angles: vec![0.0, 0.35, -0.35, 0.7, -0.7, 1.05, -1.05, 1.4, -1.4],
            depths: vec![-0.008, -0.004, 0.0, 0.008, 0.016],
            clearance: 0.012,
            approach_distance: 0.10,
            collision_margin: 0.002,
            max_hidden_depth: 0.012,
            other_part_clearance: 0.006,
            table_clearance: 0.003,
            min_points_between: 4,
            normal_radius: 0.007,
            coverage_weight: 1.0,
            one_sided: true,
            top_k: 16,
        }
    }
}

impl AntipodalSettings {
    /// Cosine of the friction cone's half angle, cos(atan μ).
    pub fn cos_cone(&self) -> f64 {
        (1.0 / (1.0 + self.friction.powi(2))).sqrt()
    }
}

pub struct AntipodalGenerator {
    pub gripper: GripperModel,
    pub settings: AntipodalSettings,
}

struct Pair {
    a: usize,
    b: usize,
    quality: f64,
    /// Set for a one-sided pair: `b` is the farthest observed part point along `a`'s inward normal, not a
    /// contact, and the fingers close along this axis.
    one_sided: Option<Vector3<f64>>,
}

impl Pair {
    /// Where the pads meet the part: the two observed points, or for a one-sided pair the first point
    /// and the unseen far contact, as far along the closing axis as the part was seen to reach.
    fn contacts(&self, points: &[Point3<f64>]) -> (Point3<f64>, Point3<f64>) {
        let (a, b) = (points[self.a], points[self.b]);
        match self.one_sided {
            Some(u) => (a, a + u * (b - a).dot(&u)),
            None => (a, b),
        }
    }
}

impl AntipodalGenerator {
    pub fn new(gripper: GripperModel, settings: AntipodalSettings) -> Self {
        AntipodalGenerator { gripper, settings }
    }

    /// The widest contact span the open gripper takes with its clearance on both sides.
    fn max_span(&self) -> f64 {
        self.gripper.max_width - 2.0 * self.settings.clearance
    }

    /// A seeded sample of the masked points to start pairs from.
    fn first_contacts(&self, masked: &[usize], rng: &mut ChaCha8Rng) -> Vec<usize> {
        let mut firsts = masked.to_vec();
        firsts.shuffle(rng);
        firsts.truncate(self.settings.samples);
        firsts
    }

    fn pairs(
        &self,
        points: &[Point3<f64>],
        normals: &[Vector3<f64>],
        masked: &[usize],
        grid: &VoxelGrid,
        mask: &[bool],
        rng: &mut ChaCha8Rng,
    ) -> (Vec<Pair>, Vec<usize>, Vec<usize>) {
        let cos_cone = self.settings.cos_cone();
        let (max_span, firsts) = (self.max_span(), self.first_contacts(masked, rng));
        let mut pairs = Vec::new();
        let mut unpaired = Vec::new();
        for &a in &firsts {
            let mut best: Option<Pair> = None;
            grid.for_each_within(points, &points[a], max_span, |b| {
                if !mask[b] || b == a {
                    return;
                }
                let d = points[b] - points[a];
                let dist = d.norm();
                if dist < 0.004 {
                    return;
                }
                let u = d / dist;
                // Finger at a pushes along +u: it must lie in the cone about the inward normal −n_a.
                let ca = -normals[a].dot(&u);
                let cb = normals[b].dot(&u);
                let q = ca.min(cb);
                if q >= cos_cone && best.as_ref().is_none_or(|p| q > p.quality) {
                    best = Some(Pair {
                        a,
                        b,
                        quality: (q - cos_cone) / (1.0 - cos_cone),
                        one_sided: None,
                    });
                }
            });
            match best {
                Some(p) => pairs.push(p),
                None => unpaired.push(a),
            }
        }
        (distinct_pairs(pairs, points), firsts, unpaired)
    }
}

/// Many first contacts find the same pinch: keeps the best pair per 4 mm centre cell and closing
/// direction (either sign), in first-seen order. A one-sided pair's centre and axis are those its
/// grasp will use (the far contact projected onto the closing axis).
fn distinct_pairs(pairs: Vec<Pair>, points: &[Point3<f64>]) -> Vec<Pair> {
    let mut cells: std::collections::HashMap<[i64; 6], usize> = std::collections::HashMap::new();
    let mut unique: Vec<Pair> = Vec::new();
    for p in pairs {
        let (pa, pb) = p.contacts(points);
        let c = nalgebra::center(&pa, &pb);
        let mut u = (pb - pa).normalize();
        if u.x < 0.0 || (u.x == 0.0 && u.y < 0.0) {
            u = -u;
        }
        let key = [
            (c.x / 0.004).floor() as i64,
            (c.y / 0.004).floor() as i64,
            (c.z / 0.004).floor() as i64,
            (u.x * 4.0).round() as i64,
            (u.y * 4.0).round() as i64,
            (u.z * 4.0).round() as i64,
        ];
        match cells.get(&key) {
            Some(&i) if unique[i].quality >= p.quality => {}
            Some(&i) => unique[i] = p,
            None => {
                cells.insert(key, unique.len());
                unique.push(p);
            }
        }
    }
    unique
}

impl AntipodalGenerator {
    /// Pairs for a part whose far side the camera did not see (a knob's sides at grazing incidence come
    /// back as holes): from a first contact with a level-enough normal, close along the inward normal
    /// made level, spanning the observed part points within a pad's half-width of that line — GPD's
    /// single-view reasoning. Used only when no two-sided pair gives a grasp.
    fn one_sided_pairs(
        &self,
        points: &[Point3<f64>],
        normals: &[Vector3<f64>],
        grid: &VoxelGrid,
        mask: &[bool],
        firsts: &[usize],
    ) -> Vec<Pair> {
        let max_span = self.max_span();
        let mut pairs = Vec::new();
        for &a in firsts {
            let inward = -normals[a];
            let level = Vector3::new(inward.x, inward.y, 0.0);
            // A steep normal (the top of the knob) gives no sideways closing axis.
            if level.norm() < 0.5 {
                continue;
            }
            let u = level.normalize();
            let mut far: Option<(f64, usize)> = None;
            grid.for_each_within(points, &points[a], max_span, |b| {
                if !mask[b] {
                    return;
                }
                let d = points[b] - points[a];
                let along = d.dot(&u);
                let lateral = (d - u * along).norm();
                if along > 0.0 && lateral < 0.01 && far.is_none_or(|f| along > f.0) {
                    far = Some((along, b));
                }
            });
            if let Some((span, b)) = far {
                if span >= 0.004 && span <= max_span {
                    pairs.push(Pair {
                        a,
                        b,
                        quality: 0.0,
                        one_sided: Some(u),
                    });
                }
            }
        }
        pairs
    }
}

impl GraspGenerator for AntipodalGenerator {
    fn name(&self) -> &str {
        "antipodal"
    }

    fn generate(&self, req: &GraspRequest) -> crate::base::error::Result<Vec<GraspCandidate>> {
        Ok(self.propose(req))
    }
}

impl AntipodalGenerator {
    /// The ranked, distinct candidates on the mask (the built-in generator never fails).
    pub fn propose(&self, req: &GraspRequest) -> Vec<GraspCandidate> {
        let s = &self.settings;
        let points = &req.cloud.points;
        if points.is_empty() {
            return Vec::new();
        }
        let grid = VoxelGrid::new(points, s.normal_radius);
        let normals = estimate_normals(points, &grid, s.normal_radius, &req.viewpoint);
        let masked: Vec<usize> = (0..points.len()).filter(|&i| req.mask.mask[i]).collect();
        if masked.len() < s.min_points_between {
            return Vec::new();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(req.seed);
        let (pairs, firsts, unpaired) =
            self.pairs(points, &normals, &masked, &grid, &req.mask.mask, &mut rng);
        let centroid = points
            .iter()
            .fold(Vector3::zeros(), |acc, p| acc + p.coords)
            / points.len() as f64;
        let search_radius = 0.25;
        let cos_cone = s.cos_cone();
        let down = -Vector3::z();
        let evaluate = |pair: &Pair| -> Vec<GraspCandidate> {
            let mut out = Vec::new();
            let (pa, pb) = pair.contacts(points);
            let center = nalgebra::center(&pa, &pb);
            // Any closing direction inside both friction cones is antipodal; take the most level one
            // (a horizontal closing axis keeps both fingers at one height and loads the pads evenly).
            let line = (pb - pa).normalize();
            let closing = pair.one_sided.unwrap_or_else(|| {
                [1.0, 0.75, 0.5, 0.25, 0.0]
                    .iter()
                    .map(|&t| {
                        let flat = Vector3::new(line.x, line.y, 0.0);
                        if flat.norm() < 1e-6 {
                            line
                        } else {
                            (line * (1.0 - t) + flat.normalize() * t).normalize()
                        }
                    })
                    .find(|u| {
                        -normals[pair.a].dot(u) >= cos_cone && normals[pair.b].dot(u) >= cos_cone
                    })
                    .unwrap_or(line)
            });
            let span = (pb - pa).norm();
            let width = (span + 2.0 * s.clearance).min(self.gripper.max_width);
            // Top-down where the closing axis allows it, else along the line of sight.
            let mut base = down - closing * closing.dot(&down);
            if base.norm() < 0.3 {
                let view = (center - req.viewpoint).normalize();
                base = view - closing * closing.dot(&view);
            }
            if base.norm() < 1e-6 {
                return out;
            }
            let base = base.normalize();
            let axis = Unit::new_normalize(closing);
            // Nearby cloud points once per pair: everything the swept gripper could touch.
            let mut near = Vec::new();
            grid.for_each_within(points, &center, search_radius, |i| near.push(i));
            for &angle in &s.approach_angles {
                let approach = Rotation3::from_axis_angle(&axis, angle) * base;
                if approach.z > 0.2 {
                    continue; // from below the horizon: the arm would come through the table
                }
                let rotation: UnitQuaternion<f64> = rotation_from_zy(&approach, &closing);
                for &depth in &s.depths {
                    let tcp = center + approach * depth;
                    let world_from_tcp =
                        Iso::from_parts(nalgebra::Translation3::from(tcp.coords), rotation);
                    if let Some((between, _, coverage)) = self.check(
                        &world_from_tcp,
                        width,
                        points,
                        &near,
                        &req.mask.mask,
                        req.table_height,
                        req.view.as_ref(),
                    ) {
                        let fill = (between as f64 / 30.0).min(1.0);
                        let vertical = approach.dot(&down);
                        let off_center = (center.coords - centroid).norm();
                        // A horizontal closing axis lets gravity load the pads tangentially and keeps both
                        // fingers at one height: the canonical table-top pinch.
                        let level = 1.0 - closing.z.abs();
                        let score = pair.quality
                            + 0.5 * fill
                            + 0.6 * vertical
                            + 0.6 * level
                            + s.coverage_weight * coverage
                            - 2.0 * off_center
                            // Contacts at the pad's lower edge only when nothing better exists: a round
                            // bar pinched there is squeezed out from between the pads.
                            - 40.0 * (-depth).max(0.0);
                        out.push(GraspCandidate {
                            world_from_tcp,
                            width,
                            score,
                            contacts: [pa, pb],
                            hand: None,
                        });
                    }
                }
            }
            out
        };
        // Pairs are independent: evaluate them in parallel, keeping their (seeded) order.
        let evaluate_all = |pairs: &[Pair]| -> Vec<GraspCandidate> {
            pairs
                .par_iter()
                .map(evaluate)
                .collect::<Vec<_>>()
                .into_iter()
                .flatten()
                .collect()
        };
        let mut out = evaluate_all(&pairs);
        if s.one_sided {
            // Every first contact without an observed opposite gets a one-sided hypothesis; when no
            // two-sided pair gave a grasp, every first contact does.
            let from = if out.is_empty() { &firsts } else { &unpaired };
            let one_sided = self.one_sided_pairs(points, &normals, &grid, &req.mask.mask, from);
            let one_sided = distinct_pairs(one_sided, points);
            out.extend(evaluate_all(&one_sided));
        }
        // Best first; ties broken by generation order, which is seeded, so the ranking is deterministic.
        out.sort_by(|a, b| b.score.total_cmp(&a.score));
        keep_distinct(out, s.top_k)
    }
}

impl AntipodalGenerator {
    /// Collision and content check of one grasp. Returns (part points between the pads, other points
    /// between the pads, pad coverage) when the gripper, swept along the approach, touches neither
    /// cloud nor table. Pad coverage is the fraction of a 3×3 grid over the pad face that part points
    /// fill: a pinch whose pads bear on the part over their whole face rather than on an end or a
    /// corner, which lets the part pivot in the grip.
    #[allow(clippy::too_many_arguments)]
    fn check(
        &self,
        world_from_tcp: &Iso,
        width: f64,
        points: &[Point3<f64>],
        near: &[usize],
        mask: &[bool],
        table_height: f64,
        view: Option<&super::View>,
    ) -> Option<(usize, usize, f64)> {
        let s = &self.settings;
        let g = &self.gripper;
        let tcp_from_world = world_from_tcp.inverse();
        let swept_palm: Vec<_> = g
            .palm
            .iter()
            .map(|b| b.swept_back(s.approach_distance))
            .collect();
        let mut finger_boxes = Vec::new();
        let mut fingers_at_grasp = Vec::new();
        let mut pads = Vec::new();
        for f in &g.fingers {
            let shift = f.opening_direction * (width / 2.0);
            finger_boxes.extend(
                f.boxes
                    .iter()
                    .map(|b| b.shifted(shift).swept_back(s.approach_distance)),
            );
            fingers_at_grasp.extend(f.boxes.iter().map(|b| b.shifted(shift)));
            pads.extend(f.pads.iter().map(|b| b.shifted(shift)));
        }
        // Table: every corner of every swept box above the table top.
        for b in swept_palm.iter().chain(&finger_boxes) {
            if b.corners()
                .any(|c| (world_from_tcp * Point3::from(c)).z < table_height + s.table_clearance)
            {
                return None;
            }
        }
        // Free space: sample each finger box at the grasp pose; none of it may lie deep behind what the
        // camera saw.
        if let Some(view) = view {
            for b in &fingers_at_grasp {
                for k in 0..27 {
                    let t = Vector3::new(
                        (k % 3) as f64 / 2.0,
                        ((k / 3) % 3) as f64 / 2.0,
                        (k / 9) as f64 / 2.0,
                    );
                    let local = b.min + (b.max - b.min).component_mul(&t);
                    let p = world_from_tcp * Point3::from(local);
                    if view
                        .depth_behind_surface(&p)
                        .is_some_and(|d| d > s.max_hidden_depth)
                    {
                        return None;
                    }
                }
            }
        }
        // The closing region: between the pads' inner faces, over the pads' x/z extent.
        let (mut zmin, mut zmax, mut xmin, mut xmax) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in &pads {
            zmin = zmin.min(p.min.z);
            zmax = zmax.max(p.max.z);
            xmin = xmin.min(p.min.x);
            xmax = xmax.max(p.max.x);
        }
        let half_gap = width / 2.0;
        let mut between_part = 0;
        let mut between_other = 0;
        let mut covered = [false; 9];
        for &i in near {
            let p = (tcp_from_world * points[i]).coords;
            if swept_palm
                .iter()
                .chain(&finger_boxes)
                .any(|b| b.contains(&p, s.collision_margin))
            {
                return None;
            }
            if !mask[i]
                && fingers_at_grasp
                    .iter()
                    .any(|b| b.contains(&p, s.other_part_clearance))
            {
                return None;
            }
            if p.x >= xmin && p.x <= xmax && p.z >= zmin && p.z <= zmax && p.y.abs() < half_gap {
                if mask[i] {
                    between_part += 1;
                    let cell = |v: f64, lo: f64, hi: f64| {
                        (((v - lo) / (hi - lo).max(1e-9) * 3.0) as usize).min(2)
                    };
                    covered[cell(p.x, xmin, xmax) + 3 * cell(p.z, zmin, zmax)] = true;
                } else {
                    between_other += 1;
                }
            }
        }
        let coverage = covered.iter().filter(|c| **c).count() as f64 / 9.0;
        (between_part >= s.min_points_between && between_other <= 1).then_some((
            between_part,
            between_other,
            coverage,
        ))
    }
}

/// The best `top_k` of `ranked` (best first), skipping near-duplicates of a kept one: within 1 cm,
/// approach and closing axes within about 20°.
fn keep_distinct(ranked: Vec<GraspCandidate>, top_k: usize) -> Vec<GraspCandidate> {
    let mut kept: Vec<GraspCandidate> = Vec::new();
    for c in ranked {
        let duplicate = kept.iter().any(|k| {
            let dp =
                (k.world_from_tcp.translation.vector - c.world_from_tcp.translation.vector).norm();
            let dz = k.world_from_tcp.rotation * Vector3::z();
            let cz = c.world_from_tcp.rotation * Vector3::z();
            let dy = (k.world_from_tcp.rotation * Vector3::y())
                .dot(&(c.world_from_tcp.rotation * Vector3::y()))
                .abs();
            dp < 0.01 && dz.dot(&cz) > 0.94 && dy > 0.94
        });
        if !duplicate {
            kept.push(c);
            if kept.len() >= top_k {
                break;
            }
        }
    }
    kept
}
