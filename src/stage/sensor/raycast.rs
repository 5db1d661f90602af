//! Ray casting over everything a camera can see: one parry [`Bvh`] over the posed shapes of the table,
//! the object's parts and the robot's links (meshes bring their own inner BVH), and a renderer that
//! fills a [`RayImage`] — depth, normal, label, IR albedo per pixel — in parallel over rows, writing
//! into buffers allocated once per image.

use nalgebra::{Point3, Vector3};
use parry3d::bounding_volume::Aabb;
use parry3d::math::{Pose, Vector as GVec};
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::query::Ray;
use parry3d::shape::SharedShape;
use rayon::prelude::*;

use super::{HitLabel, Intrinsics};
use crate::base::math::{to_gvec, to_pose, Iso};
use crate::model::robot::Robot;
use crate::model::scene::Scene;

/// Near-infrared reflectance of robot links: the Panda's white/grey housings (assumed; the D415 sees them
/// at 850 nm, where light plastics reflect roughly half of the light).
pub const ROBOT_ALBEDO: f32 = 0.5;

/// How a surface looks to the IR imagers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    pub label: HitLabel,
    /// Lambertian reflectance at the projector's wavelength, 0–1.
    pub albedo: f32,
    /// Relative amplitude of a fixed value-noise texture on the albedo (0: plain), so a "textured plane"
    /// gives passive stereo something to match besides the projected dots.
    pub texture: f32,
}

impl Surface {
    pub fn plain(label: HitLabel, albedo: f32) -> Self {
        Surface {
            label,
            albedo,
            texture: 0.0,
        }
    }

    /// Albedo at world point `p`: smooth value noise (trilinear between hashed values on a 4 mm lattice),
    /// fixed in the world, no RNG state. Smooth, so it does not alias into the stereo matcher.
    pub fn albedo_at(&self, p: GVec) -> f32 {
        if self.texture == 0.0 {
            return self.albedo;
        }
        const CELL: f32 = 0.004;
        let q = p / CELL;
        let base = [q.x.floor(), q.y.floor(), q.z.floor()];
        let frac = [q.x - base[0], q.y - base[1], q.z - base[2]];
        let smooth = |t: f32| t * t * (3.0 - 2.0 * t);
        let w = [smooth(frac[0]), smooth(frac[1]), smooth(frac[2])];
        let mut value = 0.0;
        for corner in 0..8usize {
            let mut bytes = [0u8; 24];
            let mut weight = 1.0;
            for axis in 0..3 {
                let bit = (corner >> axis) & 1;
                let key = base[axis] as i64 + bit as i64;
                bytes[axis * 8..axis * 8 + 8].copy_from_slice(&key.to_le_bytes());
                weight *= if bit == 1 { w[axis] } else { 1.0 - w[axis] };
            }
            let h = xxhash_rust::xxh3::xxh3_64(&bytes);
            value += weight * ((h >> 40) as f32 / (1u64 << 24) as f32);
        }
        (self.albedo * (1.0 + self.texture * (2.0 * value - 1.0))).clamp(0.0, 1.0)
    }
}

struct Item {
    pose: Pose,
    shape: SharedShape,
    surface: Surface,
    /// Face planes (local normal, offset) of a convex polyhedron, for an exact clipping cast; empty for
    /// other shapes. parry's GJK-based polyhedron cast left hair-like misses and stray hits along
    /// the facet edges of lathe-built objects (a bottle's shoulder, a bucket's rim).
    planes: Vec<(GVec, f32)>,
}

fn face_planes(shape: &SharedShape) -> Vec<(GVec, f32)> {
    let Some(poly) = shape.as_convex_polyhedron() else {
        return Vec::new();
    };
    let (points, adj) = (poly.points(), poly.vertices_adj_to_face());
    poly.faces()
        .iter()
        .map(|f| {
            let p = points[adj[f.first_vertex_or_edge as usize] as usize];
            (f.normal, f.normal.dot(p))
        })
        .collect()
}

/// Ray (local frame) against the intersection of half-spaces n·x ≤ d (Cyrus–Beck clipping): the entry
/// time and the entered face's normal; t = 0 when the origin is inside (solid).
fn ray_planes(ray: &Ray, planes: &[(GVec, f32)], max_t: f32) -> Option<(f32, GVec)> {
    let (mut t_in, mut t_out) = (0.0f32, max_t);
    let mut normal = GVec::ZERO;
    for &(n, d) in planes {
        let denom = n.dot(ray.dir);
        let dist = d - n.dot(ray.origin);
        if denom.abs() < 1e-12 {
            if dist < 0.0 {
                return None;
            }
            continue;
        }
        let t = dist / denom;
        if denom < 0.0 {
            if t > t_in {
                t_in = t;
                normal = n;
            }
        } else if t < t_out {
            t_out = t;
        }
        if t_in > t_out {
            return None;
        }
    }
    if normal == GVec::ZERO {
        // Inside: report the exit face's side as the normal does not matter for t = 0.
        return Some((0.0, -ray.dir.normalize_or_zero()));
    }
    Some((t_in, normal))
}

impl Item {
    /// Ray parameter of the first hit (solid: 0 when the ray starts inside).
    #[inline]
    fn cast(&self, ray: &Ray, max_t: f32) -> Option<f32> {
        if !self.planes.is_empty() {
            return ray_planes(&ray.inverse_transform_by(&self.pose), &self.planes, max_t)
                .map(|h| h.0);
        }
        match self.shape.as_cylinder() {
            Some(c) => ray_cylinder(&ray.inverse_transform_by(&self.pose), c, max_t).map(|h| h.0),
            None => self.shape.cast_ray(&self.pose, ray, max_t, true),
        }
    }

    /// First hit with its world normal.
    #[inline]
    fn cast_with_normal(&self, ray: &Ray, max_t: f32) -> Option<(f32, GVec)> {
        if let Some(c) = self.shape.as_cylinder() {
            return ray_cylinder(&ray.inverse_transform_by(&self.pose), c, max_t)
                .map(|h| (h.0, self.pose.rotation * h.1));
        }
        if !self.planes.is_empty() {
            return ray_planes(&ray.inverse_transform_by(&self.pose), &self.planes, max_t)
                .map(|h| (h.0, self.pose.rotation * h.1));
        }
        if let Some(b) = self.shape.as_cuboid() {
            return ray_box(&ray.inverse_transform_by(&self.pose), b.half_extents, max_t)
                .map(|h| (h.0, self.pose.rotation * h.1));
        }
        self.shape
            .cast_ray_and_get_normal(&self.pose, ray, max_t, true)
            .map(|hit| (hit.time_of_impact, hit.normal))
    }
}

/// Ray against a centred box in its own frame (slab test), with the normal of the face entered; t = 0
/// when the origin is inside. Tables and robot boxes are most of every image, and parry's general
/// cuboid cast with normal cost twice this (measured on the tabletop render).
fn ray_box(ray: &Ray, half: GVec, max_t: f32) -> Option<(f32, GVec)> {
    let (o, d) = (ray.origin, ray.dir);
    let (mut t_near, mut t_far) = (0.0f32, max_t);
    let mut axis = usize::MAX;
    for k in 0..3 {
        let (ok, dk, hk) = (o[k], d[k], half[k]);
        if dk.abs() < 1e-12 {
            if ok.abs() > hk {
                return None;
            }
            continue;
        }
        let inv = 1.0 / dk;
        let (mut t0, mut t1) = ((-hk - ok) * inv, (hk - ok) * inv);
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        if t0 > t_near {
            t_near = t0;
            axis = k;
        }
        t_far = t_far.min(t1);
        if t_near > t_far {
            return None;
        }
    }
    if axis == usize::MAX {
        // Inside (every slab already contains the origin).
        return Some((0.0, -d.normalize()));
    }
    let mut n = GVec::ZERO;
    n[axis] = -d[axis].signum();
    Some((t_near, n))
}

/// Ray against a y-axis cylinder in its own frame, in closed form. parry casts rays on cylinders with
/// its generic GJK support-map loop, which cost 30 % of a tabletop render for a mug covering 7 % of the
/// image (measured); this is a quadratic and two cap tests. Returns (t, outward normal); t = 0 when the
/// origin is inside, as parry's solid casts do.
fn ray_cylinder(ray: &Ray, c: &parry3d::shape::Cylinder, max_t: f32) -> Option<(f32, GVec)> {
    let (o, d) = (ray.origin, ray.dir);
    let (r, hh) = (c.radius, c.half_height);
    let inside_side = o.x * o.x + o.z * o.z <= r * r;
    if inside_side && o.y.abs() <= hh {
        return Some((0.0, -d.normalize()));
    }
    let mut best: Option<(f32, GVec)> = None;
    // Side: |o_xz + t d_xz|² = r².
    let a = d.x * d.x + d.z * d.z;
    if a > 1e-12 {
        let b = o.x * d.x + o.z * d.z;
        let cc = o.x * o.x + o.z * o.z - r * r;
        let disc = b * b - a * cc;
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / a;
            if t >= 0.0 && t <= max_t {
                let y = o.y + t * d.y;
                if y.abs() <= hh {
                    let p = o + d * t;
                    best = Some((t, GVec::new(p.x / r, 0.0, p.z / r)));
                }
            }
        }
    }
    // Caps.
    if d.y.abs() > 1e-12 {
        for (cap, ny) in [(hh, 1.0f32), (-hh, -1.0)] {
            let t = (cap - o.y) / d.y;
            if t >= 0.0 && t <= max_t && best.is_none_or(|b| t < b.0) {
                let p = o + d * t;
                if p.x * p.x + p.z * p.z <= r * r {
                    best = Some((t, GVec::new(0.0, ny, 0.0)));
                }
            }
        }
    }
    best
}

/// The first surface along a ray.
#[derive(Debug, Clone, Copy)]
pub struct Hit {
    /// Ray parameter, in units of the ray direction.
    pub t: f32,
    /// World-frame unit normal, facing the ray's origin.
    pub normal: GVec,
    pub surface: Surface,
}

/// Everything a camera can see, posed in the world.
pub struct SceneGeometry {
    items: Vec<Item>,
    bvh: Bvh,
}

impl SceneGeometry {
    /// The table, the object at `world_from_object`, and the robot at `world_from_links`.
    pub fn new(
        scene: &Scene,
        world_from_object: &Iso,
        robot: &Robot,
        world_from_links: &[Iso],
    ) -> Self {
        let mut items = Self::table_and_object(scene, world_from_object);
        for (li, link) in robot.model.links.iter().enumerate() {
            for c in &link.collisions {
                let (shape, pose) = c.posed(&world_from_links[li]);
                items.push((
                    pose,
                    shape,
                    Surface::plain(HitLabel::RobotLink(li as u16), ROBOT_ALBEDO),
                ));
            }
        }
        Self::from_shapes(items)
    }

    /// The table and the object at `world_from_object`, no robot (the segmenter's data engine).
    pub fn without_robot(scene: &Scene, world_from_object: &Iso) -> Self {
        Self::from_shapes(Self::table_and_object(scene, world_from_object))
    }

    fn table_and_object(
        scene: &Scene,
        world_from_object: &Iso,
    ) -> Vec<(Iso, SharedShape, Surface)> {
        let mut items = Vec::new();
        let (table_pose, table_shape) = scene.layout.table_shape();
        items.push((
            table_pose,
            table_shape,
            Surface::plain(HitLabel::Table, scene.layout.table.albedo as f32),
        ));
        for (pi, part) in scene.object.parts.iter().enumerate() {
            for (local, shape) in &part.surface {
                items.push((
                    world_from_object * local,
                    shape.clone(),
                    Surface::plain(HitLabel::ObjectPart(pi as u16), part.albedo as f32),
                ));
            }
        }
        items
    }

    /// Any set of posed shapes (test scenes: planes, bars).
    pub fn from_shapes(shapes: Vec<(Iso, SharedShape, Surface)>) -> Self {
        let items: Vec<Item> = shapes
            .into_iter()
            .map(|(pose, shape, surface)| Item {
                pose: to_pose(&pose),
                planes: face_planes(&shape),
                shape,
                surface,
            })
            .collect();
        let aabbs: Vec<Aabb> = items
            .iter()
            .map(|it| it.shape.compute_aabb(&it.pose))
            .collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
        SceneGeometry { items, bvh }
    }

    /// Nearest hit along a world ray with its surface normal and material (`dir` need not be unit; `t`
    /// is in units of `dir`).
    pub fn cast_with_normal(&self, origin: GVec, dir: GVec, max_t: f32) -> Option<Hit> {
        let ray = Ray::new(origin, dir);
        let (i, t) = self.nearest(&ray, max_t)?;
        Some(self.hit_of(i, &ray, t))
    }

    /// The hit on item `i` at ray parameter `t`, with its normal.
    fn hit_of(&self, i: usize, ray: &Ray, t: f32) -> Hit {
        let dir = ray.dir;
        let item = &self.items[i];
        // Only the winner pays for its normal.
        let normal = item
            .cast_with_normal(ray, t * 1.0001 + 1e-6)
            .map_or(-dir.normalize(), |h| h.1);
        let normal = if normal.dot(dir) > 0.0 {
            -normal
        } else {
            normal
        };
        Hit {
            t,
            normal,
            surface: item.surface,
        }
    }

    /// Whether anything blocks the straight segment from `from` to `to`, ignoring the last
    /// `end_tolerance` of it (the surface `to` lies on).
    pub fn blocked(&self, from: GVec, to: GVec, end_tolerance: f32) -> bool {
        let dir = to - from;
        let len = dir.length();
        if len <= end_tolerance {
            return false;
        }
        self.nearest(&Ray::new(from, dir), 1.0 - end_tolerance / len)
            .is_some()
    }

    fn nearest(&self, ray: &Ray, max_t: f32) -> Option<(usize, f32)> {
        self.bvh
            .cast_ray(ray, max_t, |leaf, best| {
                let item = &self.items[leaf as usize];
                // t = 0: the ray starts inside this shape (a camera inside its own housing); it cannot
                // see that shape.
                item.cast(ray, best).filter(|t| *t > 0.0)
            })
            .map(|(leaf, t)| (leaf as usize, t))
    }
}

/// Per-pixel ray-cast ground truth of one view: depth along the optical axis (0: nothing within range),
/// the camera-frame normal, what was hit and its albedo.
#[derive(Debug, Clone)]
pub struct RayImage {
    pub intrinsics: Intrinsics,
    pub depth: Vec<f32>,
    pub normal: Vec<[f32; 3]>,
    pub label: Vec<HitLabel>,
    pub albedo: Vec<f32>,
}

impl SceneGeometry {
    /// Each item's pixel rectangle `[u0, u1, v0, v1]` (inclusive) in the view of `k` from
    /// `world_from_camera`: the projection of its world AABB's corners, a pixel wider. Items behind the
    /// camera, or holding the camera's origin (the housing it sits in, which it cannot see), get none;
    /// items reaching behind the image plane cover the whole image.
    fn screen_rects(&self, world_from_camera: &Iso, k: &Intrinsics) -> Vec<Option<[i64; 4]>> {
        let camera_from_world = world_from_camera.inverse();
        let origin = to_gvec(&world_from_camera.translation.vector);
        let (w, h) = (k.width as i64, k.height as i64);
        self.items
            .iter()
            .map(|item| {
                if item.shape.contains_point(&item.pose, origin) {
                    return None;
                }
                let aabb = item.shape.compute_aabb(&item.pose);
                let (lo, hi) = (aabb.mins, aabb.maxs);
                let corners: [Point3<f64>; 8] = std::array::from_fn(|c| {
                    let pick = |bit: usize, a: f32, b: f32| if c >> bit & 1 == 1 { b } else { a };
                    camera_from_world
                        * Point3::new(
                            pick(0, lo.x, hi.x) as f64,
                            pick(1, lo.y, hi.y) as f64,
                            pick(2, lo.z, hi.z) as f64,
                        )
                });
                // The part of the box in front of the plane z = NEAR: its corners there, and where its
                // edges cross the plane (a box reaching behind the camera projects to a finite
                // rectangle this way, instead of the whole image).
                const NEAR: f64 = 1e-3;
                let mut rect = [f64::MAX, f64::MIN, f64::MAX, f64::MIN];
                let mut any = false;
                let mut add = |p: &Point3<f64>| {
                    let (u, v) = (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
                    rect = [
                        rect[0].min(u),
                        rect[1].max(u),
                        rect[2].min(v),
                        rect[3].max(v),
                    ];
                    any = true;
                };
                for (c, p) in corners.iter().enumerate() {
                    if p.z > NEAR {
                        add(p);
                    }
                    for bit in 0..3 {
                        let other = &corners[c | 1 << bit];
                        if c & 1 << bit == 0 && (p.z > NEAR) != (other.z > NEAR) {
                            let t = (NEAR - p.z) / (other.z - p.z);
                            add(&(p + (other - p) * t));
                        }
                    }
                }
                if !any {
                    return None;
                }
                let clamp = |x: f64, n: i64| x.clamp(-1.0, n as f64) as i64;
                let r = [
                    clamp(rect[0].floor() - 1.0, w).max(0),
                    clamp(rect[1].ceil() + 1.0, w).min(w - 1),
                    clamp(rect[2].floor() - 1.0, h).max(0),
                    clamp(rect[3].ceil() + 1.0, h).min(h - 1),
                ];
                (r[0] <= r[1] && r[2] <= r[3]).then_some(r)
            })
            .collect()
    }
}

impl RayImage {
    /// An image of no pixels, to render into.
    pub fn empty() -> Self {
        RayImage {
            intrinsics: Intrinsics::from_fov(0, 0, 1.0, 1.0),
            depth: Vec::new(),
            normal: Vec::new(),
            label: Vec::new(),
            albedo: Vec::new(),
        }
    }

    /// Ray-casts every pixel centre of `k` from `world_from_camera`, out to depth `max_z`.
    ///
    /// Primary rays skip the BVH: each item's screen rectangle (see `screen_rects`) is tested first, so
    /// a pixel casts only against the few shapes that can cover it — measured 4× faster than a BVH
    /// query per pixel on the tabletop scene. Arbitrary rays (shadows) use the BVH.
    pub fn render(
        scene: &SceneGeometry,
        world_from_camera: &Iso,
        k: &Intrinsics,
        max_z: f64,
    ) -> Self {
        let mut image = RayImage::empty();
        image.render_into(scene, world_from_camera, k, max_z);
        image
    }

    /// As [`render`](Self::render), into this image's buffers (reused when the size matches: fresh
    /// multi-megabyte buffers cost page faults on every frame).
    pub fn render_into(
        &mut self,
        scene: &SceneGeometry,
        world_from_camera: &Iso,
        k: &Intrinsics,
        max_z: f64,
    ) {
        let n = k.width * k.height;
        self.intrinsics = *k;
        self.depth.resize(n, 0.0);
        self.normal.resize(n, [0.0; 3]);
        self.label.resize(n, HitLabel::Nothing);
        self.albedo.resize(n, 0.0);
        let image = self;
        let rects = scene.screen_rects(world_from_camera, k);
        let origin = to_gvec(&world_from_camera.translation.vector);
        let camera_from_world = crate::base::math::to_pose(&world_from_camera.inverse()).rotation;
        let rot = world_from_camera.rotation;
        let (w, max_z) = (k.width, max_z as f32);
        image
            .depth
            .par_chunks_mut(w)
            .zip(image.normal.par_chunks_mut(w))
            .zip(image.label.par_chunks_mut(w))
            .zip(image.albedo.par_chunks_mut(w))
            .enumerate()
            .for_each_init(
                Vec::new,
                |row_items: &mut Vec<(usize, i64, i64)>,
                 (v, (((depth, normal), label), albedo))| {
                    row_items.clear();
                    for (i, r) in rects.iter().enumerate() {
                        if let Some([u0, u1, v0, v1]) = *r {
                            if (v0..=v1).contains(&(v as i64)) {
                                row_items.push((i, u0, u1));
                            }
                        }
                    }
                    let y = (v as f64 + 0.5 - k.cy) / k.fy;
                    for u in 0..w {
                        let x = (u as f64 + 0.5 - k.cx) / k.fx;
                        // Unit z in the camera frame: the ray parameter is the depth itself.
                        let dir = to_gvec(&(rot * Vector3::new(x, y, 1.0)));
                        let ray = Ray::new(origin, dir);
                        let mut best: Option<(usize, f32, GVec)> = None;
                        for &(i, u0, u1) in row_items.iter() {
                            let ui = u as i64;
                            if ui < u0 || ui > u1 {
                                continue;
                            }
                            let item = &scene.items[i];
                            let limit = best.map_or(max_z, |b| b.1);
                            if let Some((t, n)) = item.cast_with_normal(&ray, limit) {
                                if t > 0.0 && best.is_none_or(|b| t < b.1) {
                                    best = Some((i, t, n));
                                }
                            }
                        }
                        if let Some((i, t, nw)) = best {
                            let nw = if nw.dot(dir) > 0.0 { -nw } else { nw };
                            let surface = scene.items[i].surface;
                            depth[u] = t;
                            let nc = camera_from_world * nw;
                            normal[u] = [nc.x, nc.y, nc.z];
                            label[u] = surface.label;
                            albedo[u] = surface.albedo_at(origin + dir * t);
                        } else {
                            depth[u] = 0.0;
                            normal[u] = [0.0; 3];
                            label[u] = HitLabel::Nothing;
                            albedo[u] = 0.0;
                        }
                    }
                },
            );
    }

    /// Camera-frame point of pixel `i` (meaningful where `depth[i] > 0`).
    pub fn point(&self, i: usize) -> Vector3<f64> {
        let k = &self.intrinsics;
        let (u, v) = (i % k.width, i / k.width);
        k.point_at(u, v, self.depth[i] as f64).coords
    }

    /// Cosine between the pixel's view ray and the surface normal (1: facing the camera).
    pub fn view_cosine(&self, i: usize) -> f32 {
        let k = &self.intrinsics;
        let (u, v) = (i % k.width, i / k.width);
        let x = ((u as f64 + 0.5 - k.cx) / k.fx) as f32;
        let y = ((v as f64 + 0.5 - k.cy) / k.fy) as f32;
        let [nx, ny, nz] = self.normal[i];
        (-(x * nx + y * ny + nz) / (x * x + y * y + 1.0).sqrt()).max(0.0)
    }
}

/// Pixels of a rectified row that a second viewpoint at `+baseline` along x (positive disparity factor
/// `fb = f·baseline`) may not see: a pixel `u` is a candidate when some pixel to its right, nearer to the
/// camera, lands at or left of `u`'s column in the other view. A cheap, conservative pre-filter: the
/// caller confirms each candidate with a shadow ray. Occluders that the first view cannot see at all are
/// missed (they would have to hide behind a visible surface and still cast a shadow past it).
///
/// For a viewpoint at `-baseline` pass the row mirrored, or use [`occlusion_candidates_leftward`].
pub fn occlusion_candidates(depth: &[f32], fb: f32, out: &mut [bool]) {
    let mut min_shifted = f32::INFINITY; // min over u' > u of (u' − d(u'))
    for u in (0..depth.len()).rev() {
        let z = depth[u];
        out[u] = false;
        if z > 0.0 {
            let shifted = u as f32 - fb / z;
            // Half a pixel of slack: a surface's own right neighbour lands that close only when it is
            // steeply slanted, and the shadow ray then clears it.
            out[u] = shifted > min_shifted - 0.5;
            min_shifted = min_shifted.min(shifted);
        }
    }
}

/// As [`occlusion_candidates`] for a viewpoint at `-baseline` along x (the left imager or projector seen
/// from the right imager).
pub fn occlusion_candidates_leftward(depth: &[f32], fb: f32, out: &mut [bool]) {
    let mut max_shifted = f32::NEG_INFINITY; // max over u' < u of (u' + d(u'))
    for u in 0..depth.len() {
        let z = depth[u];
        out[u] = false;
        if z > 0.0 {
            let shifted = u as f32 + fb / z;
            out[u] = shifted < max_shifted + 0.5;
            max_shifted = max_shifted.max(shifted);
        }
    }
}
