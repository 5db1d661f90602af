//! A picture of an object colored by part, for checking the library by eye (`partgrasp objects show`):
//! three ray-cast views (front-left from above, top, side) of the object resting on a grey slab, shaded
//! by the angle to a head light.

use std::path::Path;

use nalgebra::{Point3, Vector3};
use parry3d::shape::SharedShape;

use crate::base::error::Result;
use crate::base::math::{rotation_from_zy, Iso};
use crate::model::scene::ObjectSpec;
use crate::output::palette::PART_COLORS;
use crate::stage::sensor::raycast::{RayImage, SceneGeometry, Surface};
use crate::stage::sensor::{HitLabel, Intrinsics};

const VIEW: (usize, usize) = (400, 300);

/// Renders `object` and writes an RGB PNG; returns (part name, color) for a legend.
pub fn write_part_png(object: &ObjectSpec, path: &Path) -> Result<Vec<(String, [u8; 3])>> {
    let rotation = object.rest_rotation;
    let lift = -object.lowest_z(&rotation);
    let world_from_object = Iso::from_parts(nalgebra::Translation3::new(0.0, 0.0, lift), rotation);
    let (lo, hi) = object.aabb(&rotation);
    let center = Point3::from((lo.coords + hi.coords) / 2.0 + Vector3::new(0.0, 0.0, lift));
    let radius = ((hi - lo).norm() / 2.0).max(0.02);
    let mut shapes = vec![(
        Iso::translation(0.0, 0.0, -0.005),
        SharedShape::cuboid(1.0, 1.0, 0.005),
        Surface::plain(HitLabel::Table, 0.5),
    )];
    for (pi, part) in object.parts.iter().enumerate() {
        for (local, shape) in &part.shapes {
            shapes.push((
                world_from_object * local,
                shape.clone(),
                Surface::plain(HitLabel::ObjectPart(pi as u16), 0.5),
            ));
        }
    }
    let geometry = SceneGeometry::from_shapes(shapes);
    let k = Intrinsics::from_fov(VIEW.0, VIEW.1, 50f64.to_radians(), 39f64.to_radians());
    let distance = radius / (18f64.to_radians()).tan();
    // (azimuth, elevation) of each view, degrees.
    let views = [(-120.0f64, 35.0f64), (-90.0, 85.0), (-90.0, 8.0)];
    let (w, h) = VIEW;
    let mut rgb = vec![255u8; w * views.len() * h * 3];
    for (vi, &(az, el)) in views.iter().enumerate() {
        let (az, el) = (az.to_radians(), el.to_radians());
        let toward_camera = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        let eye = center + toward_camera * distance;
        let forward = -toward_camera;
        let rot = rotation_from_zy(&forward, &-Vector3::z());
        let world_from_camera = Iso::from_parts(eye.coords.into(), rot);
        let image = RayImage::render(&geometry, &world_from_camera, &k, distance * 3.0);
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let base = match image.label[i] {
                    HitLabel::ObjectPart(p) => PART_COLORS[p as usize % PART_COLORS.len()],
                    HitLabel::Table => [200, 200, 200],
                    _ => continue,
                };
                let shade = 0.35 + 0.65 * image.view_cosine(i);
                let o = (v * w * views.len() + vi * w + u) * 3;
                for c in 0..3 {
                    rgb[o + c] = (base[c] as f32 * shade).round().min(255.0) as u8;
                }
            }
        }
    }
    crate::stage::sensor::export::write_rgb_png(path, w * views.len(), h, &rgb)?;
    Ok(object
        .parts
        .iter()
        .enumerate()
        .map(|(i, p)| (p.name.clone(), PART_COLORS[i % PART_COLORS.len()]))
        .collect())
}
