//! A convex hull whose contact feature spans its whole face, for rapier.
//!
//! parry 0.31 builds a contact manifold between two convex polyhedra from their support *features*,
//! and `ConvexPolyhedron::local_support_feature` keeps the **first four vertices** of a face with more
//! (its own comment: "TODO: if there are more than 4 vertices, we need to select four vertices that
//! maximize the area"). A mesh piece resting on a 256-gon base is then supported by a 4° sliver of its
//! rim on one side: it rocks and creeps, and a pad on a many-sided face touches only near one corner.
//! Measured on rapier (decision 0006): one n-gon prism, 5 s at rest, drifts 0.11 / 18.3 / 91.2 mm for
//! n = 16 / 65 / 256, while MuJoCo holds all three still. parry's own cylinder does what the TODO asks,
//! an inscribed square for its cap, and the primitive mug drifts 0.2 mm.
//!
//! [`WideFaceHull`] wraps a hull and answers the support feature with four vertices spanning the
//! region that bears the contact — every hull vertex within [`BEARING`] of the support plane, since
//! a triangulated flat comes out of a hull as many faces a fraction of a degree apart: the two
//! farthest apart along the region's long axis and the two extremes across it, an inscribed
//! quadrilateral much as parry's cylinder cap is. Everything else is the wrapped hull's. Written here
//! because the fix belongs in parry and a fork of the crate for fifteen lines would cost more than
//! this wrapper; it applies to hulls of more than 8 vertices (imported mesh pieces), in rapier only.

use parry3d::bounding_volume::{Aabb, BoundingSphere};
use parry3d::mass_properties::MassProperties;
use parry3d::math::{Pose, Real, Vector};
use parry3d::query::{PointProjection, PointQuery, Ray, RayCast, RayIntersection};
use parry3d::shape::{
    ConvexPolyhedron, FeatureId, PackedFeatureId, PolygonalFeature, PolygonalFeatureMap, Shape,
    ShapeType, SharedShape, SubShapeId, SupportMap, TypedShape,
};

/// A convex hull whose support feature is four vertices spread around the face (see the module doc).
#[derive(Clone, Debug)]
pub struct WideFaceHull(pub ConvexPolyhedron);

/// `shape` itself, or wrapped in a [`WideFaceHull`] when it is a hull of more than 8 vertices (a box's
/// hull, whose faces parry's feature covers, is left alone).
pub fn widen(shape: &SharedShape) -> SharedShape {
    match shape.as_convex_polyhedron() {
        Some(hull) if hull.points().len() > 8 => SharedShape::new(WideFaceHull(hull.clone())),
        _ => shape.clone(),
    }
}

/// How far (m) inside the supporting plane a hull vertex may lie and still bear the contact. A
/// triangulated flat comes out of a hull as several faces a fraction of a degree apart (a saucepan
/// twin's base: 34 faces within 8° of straight down, one of them 150-sided), but its vertices, written
/// to 10 µm (an OBJ's five decimals in metres), lie within 0.1 mm of one plane. Chosen by measuring
/// the saucepan twin's drift over 5 s at rest against the band: 0.14 / 0.60 / 0.62 / 3.8 / 3.7 mm for
/// 0.1 / 0.3 / 0.5 / 1 / 3 mm (the mug twin: 0.11 mm throughout). A wider band takes in vertices of
/// the base's rounded rim that do not touch the table, and the body rocks on them.
const BEARING: Real = 1e-4;

impl WideFaceHull {
    /// The hull's vertices within [`BEARING`] of its support plane towards `dir` (unit), as indices.
    fn bearing(&self, dir: Vector) -> Vec<usize> {
        let points = self.0.points();
        let top = points
            .iter()
            .map(|p| p.dot(dir))
            .fold(Real::NEG_INFINITY, Real::max);
        (0..points.len())
            .filter(|&i| points[i].dot(dir) >= top - BEARING)
            .collect()
    }

    /// Four of `near` spanning them, counter-clockwise about `dir`: the two farthest apart along
    /// their long axis, and the two extremes across it (duplicates dropped).
    fn spanning(&self, near: &[usize], dir: Vector) -> Vec<usize> {
        let p = |i: usize| self.0.points()[i];
        let flat = |v: Vector| v - dir * v.dot(dir);
        let centre = near.iter().map(|&i| p(i)).sum::<Vector>() / near.len() as Real;
        let far = |from: Vector| {
            near.iter()
                .copied()
                .max_by(|&a, &b| {
                    flat(p(a) - from)
                        .length_squared()
                        .total_cmp(&flat(p(b) - from).length_squared())
                })
                .unwrap_or(near[0])
        };
        let a = far(centre);
        let b = far(p(a));
        let Some(u) = flat(p(b) - p(a)).try_normalize() else {
            return vec![a];
        };
        let v = dir.cross(u);
        let extreme = |axis: Vector| {
            near.iter()
                .copied()
                .max_by(|&i, &j| p(i).dot(axis).total_cmp(&p(j).dot(axis)))
                .unwrap_or(a)
        };
        let mut quad = Vec::with_capacity(4);
        for i in [extreme(u), extreme(v), extreme(-u), extreme(-v)] {
            if !quad.contains(&i) {
                quad.push(i);
            }
        }
        quad
    }
}

impl SupportMap for WideFaceHull {
    fn local_support_point(&self, dir: Vector) -> Vector {
        self.0.local_support_point(dir)
    }
}

impl PolygonalFeatureMap for WideFaceHull {
    fn local_support_feature(&self, dir: Vector, out: &mut PolygonalFeature) {
        let hull = &self.0;
        hull.local_support_feature(dir, out);
        let Some(d) = dir.try_normalize() else {
            return;
        };
        let near = self.bearing(d);
        if near.len() <= 4 {
            return;
        }
        let quad = self.spanning(&near, d);
        if quad.len() < 3 {
            return;
        }
        let face = out.fid;
        for (k, &i) in quad.iter().enumerate() {
            out.vertices[k] = hull.points()[i];
            out.vids[k] = PackedFeatureId::vertex(i as u32);
            // The sides are chords, not edges of the hull: an id per side, from its first corner, lets
            // the manifold match contacts between steps.
            out.eids[k] = PackedFeatureId::edge(i as u32);
        }
        out.fid = face;
        out.num_vertices = quad.len();
    }
}

impl RayCast for WideFaceHull {
    fn cast_local_ray_and_get_normal(
        &self,
        ray: &Ray,
        max_time_of_impact: Real,
        solid: bool,
    ) -> Option<RayIntersection> {
        self.0
            .cast_local_ray_and_get_normal(ray, max_time_of_impact, solid)
    }
}

impl PointQuery for WideFaceHull {
    fn project_local_point(&self, pt: Vector, solid: bool) -> PointProjection {
        self.0.project_local_point(pt, solid)
    }

    fn project_local_point_and_get_feature(&self, pt: Vector) -> (PointProjection, FeatureId) {
        self.0.project_local_point_and_get_feature(pt)
    }
}

impl Shape for WideFaceHull {
    fn compute_local_aabb(&self) -> Aabb {
        self.0.compute_local_aabb()
    }

    fn compute_local_bounding_sphere(&self) -> BoundingSphere {
        self.0.compute_local_bounding_sphere()
    }

    fn compute_aabb(&self, position: &Pose) -> Aabb {
        self.0.compute_aabb(position)
    }

    fn clone_dyn(&self) -> Box<dyn Shape> {
        Box::new(self.clone())
    }

    fn scale_dyn(&self, scale: Vector, _num_subdivisions: u32) -> Option<Box<dyn Shape>> {
        Some(Box::new(WideFaceHull(self.0.clone().scaled(scale)?)))
    }

    fn mass_properties(&self, density: Real) -> MassProperties {
        self.0.mass_properties(density)
    }

    fn is_convex(&self) -> bool {
        true
    }

    fn shape_type(&self) -> ShapeType {
        ShapeType::Custom
    }

    fn as_typed_shape(&self) -> TypedShape<'_> {
        TypedShape::Custom(self)
    }

    fn ccd_thickness(&self) -> Real {
        self.0.ccd_thickness()
    }

    fn ccd_angular_thickness(&self) -> Real {
        self.0.ccd_angular_thickness()
    }

    fn as_support_map(&self) -> Option<&dyn SupportMap> {
        Some(self as &dyn SupportMap)
    }

    fn as_polygonal_feature_map(&self) -> Option<(&dyn PolygonalFeatureMap, Real)> {
        Some((self as &dyn PolygonalFeatureMap, 0.0))
    }

    fn feature_normal_at_point(
        &self,
        subshape: SubShapeId,
        feature: FeatureId,
        point: Vector,
    ) -> Option<Vector> {
        self.0.feature_normal_at_point(subshape, feature, point)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A prism on a regular `n`-gon of radius 0.04 m, 0.1 m tall.
    fn prism(n: usize) -> SharedShape {
        let mut points = Vec::new();
        for k in 0..n {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            for z in [0.0, 0.1] {
                points.push(Vector::new(0.04 * a.cos(), 0.04 * a.sin(), z));
            }
        }
        SharedShape::convex_hull(&points).unwrap()
    }

    #[test]
    fn a_many_sided_base_is_supported_across_its_width() {
        let shape = prism(256);
        let hull = shape.as_convex_polyhedron().unwrap();
        let mut truncated = PolygonalFeature::default();
        hull.local_support_feature(-Vector::Z, &mut truncated);
        let span = |f: &PolygonalFeature| {
            let v = &f.vertices[..f.num_vertices];
            v.iter()
                .flat_map(|a| v.iter().map(move |b| (*a - *b).length()))
                .fold(0.0f32, f32::max)
        };
        // parry's own feature: four neighbouring rim vertices, 3 mm apart at most.
        assert!(span(&truncated) < 0.004, "{}", span(&truncated));
        let wide = widen(&shape);
        let (pfm, _) = wide.as_polygonal_feature_map().unwrap();
        let mut feature = PolygonalFeature::default();
        pfm.local_support_feature(-Vector::Z, &mut feature);
        assert_eq!(feature.num_vertices, 4);
        // Ours spans the base: its diagonal is the diameter.
        assert!((span(&feature) - 0.08).abs() < 1e-4, "{}", span(&feature));
        for v in &feature.vertices {
            assert!(v.z.abs() < 1e-6, "on the base");
        }
    }

    #[test]
    fn hulls_whose_faces_have_at_most_four_vertices_are_left_alone() {
        let cube = SharedShape::cuboid(0.1, 0.1, 0.1);
        assert_eq!(widen(&cube).shape_type(), ShapeType::Cuboid);
        let box_hull = prism(4);
        assert_eq!(widen(&box_hull).shape_type(), ShapeType::ConvexPolyhedron);
        assert_eq!(widen(&prism(16)).shape_type(), ShapeType::Custom);
    }
}
