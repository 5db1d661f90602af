//! Pictures of an object for checking it by eye: `partgrasp objects show` (colored by part) and
//! `objects check` (the source surface beside its convex pieces, one color per piece). Each row is three
//! ray-cast views (front-left from above, top, side) of shapes resting on a grey slab, shaded by the
//! angle to a head light.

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
/// (azimuth, elevation) of each view, degrees.
const VIEWS: [(f64, f64); 3] = [(-120.0, 35.0), (-90.0, 85.0), (-90.0, 8.0)];

/// Shapes in the object frame, each with a color index.
pub type Row = Vec<(Iso, SharedShape, u16)>;

/// Renders `object` colored by part and writes an RGB PNG; returns (part name, color) for a legend.
pub fn write_part_png(object: &ObjectSpec, path: &Path) -> Result<Vec<(String, [u8; 3])>> {
    write_rows_png(object, &[surface_by_part(object)], path)?;
    Ok(object
        .parts
        .iter()
        .enumerate()
        .map(|(i, p)| (p.name.clone(), color(i)))
        .collect())
}

/// What the camera sees of `object`, colored by part.
pub fn surface_by_part(object: &ObjectSpec) -> Row {
    object
        .parts
        .iter()
        .enumerate()
        .flat_map(|(pi, part)| {
            part.surface
                .iter()
                .map(move |(local, shape)| (*local, shape.clone(), pi as u16))
        })
        .collect()
}

/// The color of index `i`.
pub fn color(i: usize) -> [u8; 3] {
    PART_COLORS[i % PART_COLORS.len()]
}

/// Writes one row of three views per entry of `rows`, all framed on `object` at rest.
pub fn write_rows_png(object: &ObjectSpec, rows: &[Row], path: &Path) -> Result<()> {
    let rotation = object.rest_rotation;
    let lift = -object.lowest_z(&rotation);
    let world_from_object = Iso::from_parts(nalgebra::Translation3::new(0.0, 0.0, lift), rotation);
    let (lo, hi) = object.aabb(&rotation);
    let center = Point3::from((lo.coords + hi.coords) / 2.0 + Vector3::new(0.0, 0.0, lift));
    let radius = ((hi - lo).norm() / 2.0).max(0.02);
    let (w, h) = VIEW;
    let width = w * VIEWS.len();
    let mut rgb = vec![255u8; width * h * rows.len() * 3];
    for (ri, row) in rows.iter().enumerate() {
        let mut shapes = vec![(
            Iso::translation(0.0, 0.0, -0.005),
            SharedShape::cuboid(1.0, 1.0, 0.005),
            Surface::plain(HitLabel::Table, 0.5),
        )];
        shapes.extend(row.iter().map(|(local, shape, c)| {
            (
                world_from_object * local,
                shape.clone(),
                Surface::plain(HitLabel::ObjectPart(*c), 0.5),
            )
        }));
        let geometry = SceneGeometry::from_shapes(shapes);
        let out = &mut rgb[ri * width * h * 3..(ri + 1) * width * h * 3];
        render_row(&geometry, center, radius, out);
    }
    crate::stage::sensor::export::write_rgb_png(path, width, h * rows.len(), &rgb)
}

/// Three views of `geometry` into `rgb` (one row of `VIEWS.len()` images, side by side).
fn render_row(geometry: &SceneGeometry, center: Point3<f64>, radius: f64, rgb: &mut [u8]) {
    let k = Intrinsics::from_fov(VIEW.0, VIEW.1, 50f64.to_radians(), 39f64.to_radians());
    let distance = radius / (18f64.to_radians()).tan();
    let (w, h) = VIEW;
    for (vi, &(az, el)) in VIEWS.iter().enumerate() {
        let (az, el) = (az.to_radians(), el.to_radians());
        let toward_camera = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        let eye = center + toward_camera * distance;
        let forward = -toward_camera;
        let rot = rotation_from_zy(&forward, &-Vector3::z());
        let world_from_camera = Iso::from_parts(eye.coords.into(), rot);
        let image = RayImage::render(geometry, &world_from_camera, &k, distance * 3.0);
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let base = match image.label[i] {
                    HitLabel::ObjectPart(p) => color(p as usize),
                    HitLabel::Table => [200, 200, 200],
                    _ => continue,
                };
                let shade = 0.35 + 0.65 * image.view_cosine(i);
                let o = (v * w * VIEWS.len() + vi * w + u) * 3;
                for c in 0..3 {
                    rgb[o + c] = (base[c] as f32 * shade).round().min(255.0) as u8;
                }
            }
        }
    }
}
