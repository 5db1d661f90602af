//! Object files (`scenes/objects/*.toml`): named parts, each a set of shapes with a mass and a material.
//!
//! A part's geometry is any mix of primitives (box, cylinder, capsule, sphere, convex hull), procedural
//! solids that compile to convex pieces (a `tube` swept along a polyline, a `lathe` solid of revolution,
//! an `extrusion` of a polygon) and, at the object level, an imported mesh whose groups or named nodes
//! become parts (see [`super::mesh`]). Every piece a part compiles to is convex or a primitive, so each
//! physics engine simulates it as a compound of convex colliders and the camera renders the same pieces.

use std::path::{Path, PathBuf};

use nalgebra::{Point3, UnitQuaternion, Vector3};
use parry3d::shape::SharedShape;
use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::base::math::{pt_to_gvec, Iso, PoseSpec};

/// One piece of a part's geometry, in the object frame.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    Box {
        half_extents: [f64; 3],
        #[serde(default, skip_serializing_if = "PoseSpec::is_identity")]
        pose: PoseSpec,
    },
    /// Axis along the pose's z.
    Cylinder {
        radius: f64,
        half_height: f64,
        #[serde(default, skip_serializing_if = "PoseSpec::is_identity")]
        pose: PoseSpec,
    },
    /// Segment from `a` to `b`, object frame.
    Capsule {
        a: [f64; 3],
        b: [f64; 3],
        radius: f64,
    },
    Sphere {
        radius: f64,
        #[serde(default)]
        center: [f64; 3],
    },
    ConvexHull {
        points: Vec<[f64; 3]>,
    },
    /// A round tube of `radius` swept along the polyline `points` (object frame): handles, bails,
    /// spouts. Compiles to one capsule per segment, which is the exact swept solid.
    Tube {
        points: Vec<[f64; 3]>,
        radius: f64,
    },
    /// A solid of revolution about the pose's z axis: `profile` is (radius, z) pairs with z
    /// increasing; radius 0 closes an end. Compiles to one convex frustum per profile segment, with
    /// `segments` facets around (24 unless given); with 16 or more, a segment of constant radius is
    /// an exact cylinder.
    Lathe {
        profile: Vec<[f64; 2]>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        segments: Option<u32>,
        #[serde(default, skip_serializing_if = "PoseSpec::is_identity")]
        pose: PoseSpec,
    },
    /// A prism: the simple polygon `polygon` (counter-clockwise or not) in the pose's xy plane,
    /// extruded `thickness` along the pose's z, centred on z = 0. A convex polygon is one piece; a
    /// concave one is split into triangles (ear clipping), each a prism.
    Extrusion {
        polygon: Vec<[f64; 2]>,
        thickness: f64,
        #[serde(default, skip_serializing_if = "PoseSpec::is_identity")]
        pose: PoseSpec,
    },
    /// Static geometry only: a triangle mesh cannot carry mass in rapier. Use `mesh` import (which
    /// decomposes into convex pieces) for meshes of dynamic objects.
    TriangleMesh {
        vertices: Vec<[f64; 3]>,
        triangles: Vec<[u32; 3]>,
    },
}

/// One `[[parts]]` table.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PartFile {
    pub name: String,
    #[serde(default)]
    pub synonyms: Vec<String>,
    /// kg; give this or `density` (or the object's `density`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// kg/m³.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    /// Near-infrared reflectance (0–1) the depth camera sees; defaults to the object's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub albedo: Option<f64>,
    /// The mesh group / node names (see the object's `mesh`) that make this part; defaults to the
    /// part's own name.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mesh_groups: Vec<String>,
    /// A box (object frame, metres) that cuts this part's triangles out of its `mesh_groups` (all of
    /// the mesh's when none are named): for a mesh that comes as one piece ([`super::region`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<super::region::Region>,
    /// Mesh files of this part alone, each placed by its `pose` (every group of each is this part's):
    /// for asset packages that ship one STL per part.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub meshes: Vec<super::mesh::MeshSource>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shapes: Vec<ShapeSpec>,
}

/// A whole object file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObjectFile {
    pub name: String,
    pub category: String,
    #[serde(default)]
    pub synonyms: Vec<String>,
    /// Coulomb friction of the object's surfaces (a part may override it).
    pub friction: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub restitution: f64,
    /// Near-infrared (850 nm) reflectance of the object's surfaces, 0–1 (a part may override it).
    #[serde(default = "default_object_albedo")]
    pub albedo: f64,
    /// Default density (kg/m³) for parts that give neither `mass` nor `density`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    /// The object's resting orientation on the table (roll, pitch, yaw about the object frame).
    #[serde(default)]
    pub rest_rpy: [f64; 3],
    /// An imported mesh whose groups (OBJ) or named nodes/meshes (glTF) become parts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<super::mesh::MeshSource>,
    pub parts: Vec<PartFile>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Household ceramics and plastics at 850 nm: mid-grey (assumed).
fn default_object_albedo() -> f64 {
    0.5
}

/// A part: its name and synonyms (for prompts), its shapes (object frame) and material.
#[derive(Debug, Clone)]
pub struct Part {
    pub name: String,
    pub synonyms: Vec<String>,
    /// What the engines simulate: convex pieces and primitives.
    pub shapes: Vec<(Iso, SharedShape)>,
    /// What the camera sees: the same shapes, except that an imported mesh group is seen as its own
    /// triangles rather than as its convex pieces (a real sensor sees the real surface).
    pub surface: Vec<(Iso, SharedShape)>,
    /// Pieces its mesh groups' decomposition made that no engine would take (left out of `shapes`).
    pub refused_pieces: usize,
    pub mass: f64,
    pub friction: f64,
    /// Near-infrared reflectance, 0–1: what the D415's IR imagers see.
    pub albedo: f64,
}

/// Volume of a set of posed shapes (m³), as parry integrates it.
pub fn shapes_volume(shapes: &[(Iso, SharedShape)]) -> f64 {
    shapes
        .iter()
        .map(|(_, s)| s.mass_properties(1.0).mass() as f64)
        .sum()
}

impl Part {
    /// The density that gives the part its mass over its shapes (kg/m³): what every engine
    /// integrates, so the part masses come out as specified.
    pub fn density(&self) -> f64 {
        self.mass / shapes_volume(&self.shapes).max(1e-12)
    }
}

#[derive(Debug, Clone)]
pub struct ObjectSpec {
    pub name: String,
    pub category: String,
    pub synonyms: Vec<String>,
    pub parts: Vec<Part>,
    pub restitution: f64,
    pub rest_rotation: UnitQuaternion<f64>,
    /// The file it was loaded from (an imported mesh is hashed with it, see `asset_files`).
    pub source: PathBuf,
    /// Every file the object was built from: the TOML and any mesh it imports.
    pub asset_files: Vec<PathBuf>,
}

/// Facets around a lathe unless the file says otherwise: the chord error of a 41 mm mug is 0.35 mm.
const DEFAULT_LATHE_SEGMENTS: u32 = 24;

fn p3(a: &[f64; 3]) -> Point3<f64> {
    Point3::new(a[0], a[1], a[2])
}

fn hull(points: &[Point3<f64>]) -> Option<SharedShape> {
    if !spans_volume(points) {
        return None;
    }
    let pts: Vec<_> = points.iter().map(pt_to_gvec).collect();
    SharedShape::convex_hull(&pts)
}

/// Whether `points` are finite and span a volume: at least 4 of them, not all on one plane (to 1 µm).
/// parry builds a flat "hull" from 3 points, which no engine can give mass or a contact normal.
pub(crate) fn spans_volume(points: &[Point3<f64>]) -> bool {
    const TOL: f64 = 1e-6;
    if points.len() < 4
        || points
            .iter()
            .any(|p| !p.coords.iter().all(|v| v.is_finite()))
    {
        return false;
    }
    let a = points[0];
    let farthest = |score: &dyn Fn(&Point3<f64>) -> f64| {
        points
            .iter()
            .copied()
            .max_by(|p, q| score(p).total_cmp(&score(q)))
            .map(|p| (p, score(&p)))
    };
    let Some((b, ab)) = farthest(&|p| (p - a).norm()) else {
        return false;
    };
    let line = (b - a) / ab.max(f64::MIN_POSITIVE);
    let Some((c, off_line)) = farthest(&|p| (p - a).cross(&line).norm()) else {
        return false;
    };
    if ab < TOL || off_line < TOL {
        return false;
    }
    let normal = (b - a).cross(&(c - a)).normalize();
    farthest(&|p| (p - a).dot(&normal).abs()).is_some_and(|(_, d)| d >= TOL)
}

/// An imported group's triangles as a shape the camera's rays can hit.
fn surface_shape(path: &Path, field: &str, mesh: super::decompose::TriMesh) -> Result<SharedShape> {
    let verts = mesh
        .vertices
        .iter()
        .map(|&v| pt_to_gvec(&Point3::from(v)))
        .collect();
    SharedShape::trimesh(verts, mesh.triangles).map_err(|e| {
        Error::invalid(
            path,
            field,
            format!("a mesh group whose triangles form a valid surface ({e})"),
        )
    })
}

/// Compiles one shape spec into convex pieces / primitives (object frame).
pub(crate) fn compile_shape(
    path: &Path,
    field: &str,
    s: &ShapeSpec,
) -> Result<Vec<(Iso, SharedShape)>> {
    let bad = |what: &str| Error::invalid(path, field, what.to_string());
    let pos = |v: f64| v > 0.0 && v.is_finite();
    Ok(match s {
        ShapeSpec::Box {
            half_extents: h,
            pose,
        } => {
            if !h.iter().all(|&v| pos(v)) {
                return Err(bad("box half_extents must be three positive numbers"));
            }
            vec![(
                pose.to_iso(),
                SharedShape::cuboid(h[0] as f32, h[1] as f32, h[2] as f32),
            )]
        }
        ShapeSpec::Cylinder {
            radius,
            half_height,
            pose,
        } => {
            if !(pos(*radius) && pos(*half_height)) {
                return Err(bad("cylinder radius and half_height must be positive"));
            }
            // parry's cylinder runs along y; ours along z.
            let y_to_z = Iso::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
            vec![(
                pose.to_iso() * y_to_z,
                SharedShape::cylinder(*half_height as f32, *radius as f32),
            )]
        }
        ShapeSpec::Capsule { a, b, radius } => {
            if !pos(*radius) || p3(a) == p3(b) {
                return Err(bad(
                    "capsule needs a positive radius and distinct end points a, b",
                ));
            }
            vec![(
                Iso::identity(),
                SharedShape::capsule(pt_to_gvec(&p3(a)), pt_to_gvec(&p3(b)), *radius as f32),
            )]
        }
        ShapeSpec::Sphere { radius, center } => {
            if !pos(*radius) {
                return Err(bad("sphere radius must be positive"));
            }
            vec![(
                Iso::translation(center[0], center[1], center[2]),
                SharedShape::ball(*radius as f32),
            )]
        }
        ShapeSpec::ConvexHull { points } => {
            let pts: Vec<_> = points.iter().map(p3).collect();
            let h = hull(&pts).ok_or_else(|| {
                bad("convex_hull points must span a volume (≥ 4 non-coplanar points)")
            })?;
            vec![(Iso::identity(), h)]
        }
        ShapeSpec::Tube { points, radius } => {
            if !pos(*radius) || points.len() < 2 {
                return Err(bad("tube needs a positive radius and at least 2 points"));
            }
            let mut pieces = Vec::new();
            for w in points.windows(2) {
                let (a, b) = (p3(&w[0]), p3(&w[1]));
                if (a - b).norm() < 1e-9 {
                    return Err(bad("tube points must be distinct from their neighbours"));
                }
                pieces.push((
                    Iso::identity(),
                    SharedShape::capsule(pt_to_gvec(&a), pt_to_gvec(&b), *radius as f32),
                ));
            }
            pieces
        }
        ShapeSpec::Lathe {
            profile,
            segments,
            pose,
        } => lathe(profile, *segments, pose, &bad)?,
        ShapeSpec::Extrusion {
            polygon,
            thickness,
            pose,
        } => extrusion(polygon, *thickness, pose, &bad)?,
        ShapeSpec::TriangleMesh {
            vertices,
            triangles,
        } => {
            if let Some(t) = triangles
                .iter()
                .find(|t| t.iter().any(|&i| i as usize >= vertices.len()))
            {
                return Err(bad(&format!(
                    "triangle {t:?} indexes past the {} vertices",
                    vertices.len()
                )));
            }
            let verts: Vec<_> = vertices.iter().map(|p| pt_to_gvec(&p3(p))).collect();
            let mesh = SharedShape::trimesh(verts, triangles.clone())
                .map_err(|e| bad(&format!("triangle mesh is invalid: {e}")))?;
            vec![(Iso::identity(), mesh)]
        }
    })
}

/// A lathe: each profile segment a cylinder (a straight segment of a round lathe) or the convex hull
/// of its two rings.
fn lathe(
    profile: &[[f64; 2]],
    segments: Option<u32>,
    pose: &PoseSpec,
    bad: &dyn Fn(&str) -> Error,
) -> Result<Vec<(Iso, SharedShape)>> {
    let n = segments.unwrap_or(DEFAULT_LATHE_SEGMENTS);
    if profile.len() < 2 || !(6..=128).contains(&n) {
        return Err(bad(
            "lathe needs ≥ 2 profile points [radius, z] and 6–128 segments",
        ));
    }
    if profile
        .iter()
        .any(|&[r, z]| !(r >= 0.0 && r.is_finite() && z.is_finite()))
        || profile.windows(2).any(|w| w[1][1] <= w[0][1])
    {
        return Err(bad(
            "lathe profile points are [radius ≥ 0, z] with z strictly increasing",
        ));
    }
    let ring = |r: f64, z: f64| -> Vec<Point3<f64>> {
        if r == 0.0 {
            return vec![Point3::new(0.0, 0.0, z)];
        }
        (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                Point3::new(r * a.cos(), r * a.sin(), z)
            })
            .collect()
    };
    let mut pieces = Vec::new();
    for w in profile.windows(2) {
        if w[0][0] == 0.0 && w[1][0] == 0.0 {
            return Err(bad("lathe profile has two consecutive zero radii"));
        }
        // A straight segment of a round lathe is a cylinder: exact, and a flat base then
        // rests on the table through parry's cylinder contact. A 24-gon base rocked and
        // crept (5 mm in 2 s) on rapier's polyhedron–box manifold. Deliberately faceted
        // lathes (a hexagonal handle, < 16 segments) keep their flats.
        if w[0][0] == w[1][0] && n >= 16 {
            let half = (w[1][1] - w[0][1]) / 2.0;
            let y_to_z = Iso::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
            pieces.push((
                pose.to_iso() * Iso::translation(0.0, 0.0, w[0][1] + half) * y_to_z,
                SharedShape::cylinder(half as f32, w[0][0] as f32),
            ));
            continue;
        }
        let mut pts = ring(w[0][0], w[0][1]);
        pts.extend(ring(w[1][0], w[1][1]));
        let h = hull(&pts).ok_or_else(|| bad("lathe segment is degenerate"))?;
        pieces.push((pose.to_iso(), h));
    }
    Ok(pieces)
}

/// An extrusion: the polygon (ear-clipped into convex pieces when it is not convex) swept
/// `thickness` along z, one hull per piece.
fn extrusion(
    polygon: &[[f64; 2]],
    thickness: f64,
    pose: &PoseSpec,
    bad: &dyn Fn(&str) -> Error,
) -> Result<Vec<(Iso, SharedShape)>> {
    if polygon.len() < 3 || !(thickness > 0.0 && thickness.is_finite()) {
        return Err(bad(
            "extrusion needs ≥ 3 polygon points and a positive thickness",
        ));
    }
    let pieces = if is_convex(polygon) {
        vec![polygon.to_vec()]
    } else {
        ear_clip(polygon)
            .ok_or_else(|| bad("extrusion polygon must be simple (no self-crossings)"))?
    };
    let hz = thickness / 2.0;
    pieces
        .iter()
        .map(|poly| {
            let pts: Vec<_> = poly
                .iter()
                .flat_map(|&[x, y]| [Point3::new(x, y, -hz), Point3::new(x, y, hz)])
                .collect();
            hull(&pts)
                .map(|h| (pose.to_iso(), h))
                .ok_or_else(|| bad("extrusion polygon has no area"))
        })
        .collect::<Result<Vec<_>>>()
}

fn cross2(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn signed_area(p: &[[f64; 2]]) -> f64 {
    (0..p.len())
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % p.len()]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

fn is_convex(p: &[[f64; 2]]) -> bool {
    let n = p.len();
    let s = signed_area(p).signum();
    s != 0.0 && (0..n).all(|i| cross2(p[i], p[(i + 1) % n], p[(i + 2) % n]) * s >= -1e-12)
}

/// No two non-adjacent edges touch.
fn is_simple(p: &[[f64; 2]]) -> bool {
    let n = p.len();
    let crosses = |a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]| {
        let (d1, d2) = (cross2(a, b, c), cross2(a, b, d));
        let (d3, d4) = (cross2(c, d, a), cross2(c, d, b));
        d1 * d2 <= 0.0 && d3 * d4 <= 0.0
    };
    (0..n).all(|i| {
        (i + 2..n)
            .all(|j| (i == 0 && j == n - 1) || !crosses(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n]))
    })
}

/// Ear clipping of a simple polygon into triangles. Our own: the polygons are tiny (≤ a few dozen
/// points), and the triangulation crates either pull in a 2D geometry stack or return indices into
/// flattened buffers for the same ~40 lines. Returns None when no ear can be found (self-crossing).
fn ear_clip(poly: &[[f64; 2]]) -> Option<Vec<Vec<[f64; 2]>>> {
    if !is_simple(poly) {
        return None;
    }
    let mut idx: Vec<usize> = (0..poly.len()).collect();
    if signed_area(poly) < 0.0 {
        idx.reverse();
    }
    // On an edge counts as inside: a reflex vertex on a candidate ear's diagonal blocks it.
    let inside = |p: [f64; 2], a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        cross2(a, b, p) >= 0.0 && cross2(b, c, p) >= 0.0 && cross2(c, a, p) >= 0.0
    };
    let mut out = Vec::new();
    while idx.len() > 3 {
        let n = idx.len();
        let ear = (0..n).find(|&i| {
            let (a, b, c) = (
                poly[idx[(i + n - 1) % n]],
                poly[idx[i]],
                poly[idx[(i + 1) % n]],
            );
            cross2(a, b, c) > 1e-12
                && idx
                    .iter()
                    .all(|&j| [a, b, c].contains(&poly[j]) || !inside(poly[j], a, b, c))
        })?;
        out.push(vec![
            poly[idx[(ear + n - 1) % n]],
            poly[idx[ear]],
            poly[idx[(ear + 1) % n]],
        ]);
        idx.remove(ear);
    }
    out.push(idx.iter().map(|&i| poly[i]).collect());
    Some(out)
}

impl ObjectFile {
    /// The object file at `path`, parsed and its numbers checked against their ranges.
    pub fn load(path: &Path) -> Result<Self> {
        Self::from_toml(&crate::base::error::read_input(path)?, path)
    }

    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        crate::base::error::parse_toml_bounded(path, text, &[("", super::bounds::OBJECT_RULES)])
    }
}

/// The parts' regions, in file order, each checked; a region needs an object-level `mesh` to cut.
fn region_claims<'a>(
    file: &'a ObjectFile,
    path: &Path,
) -> Result<Vec<super::mesh::RegionClaim<'a>>> {
    let mut claims = Vec::new();
    for (i, p) in file.parts.iter().enumerate() {
        let Some(region) = p.region else { continue };
        let field = format!("parts[{i}].region");
        if file.mesh.is_none() {
            return Err(Error::invalid(
                path,
                field,
                "an object-level `mesh` for the box to cut",
            ));
        }
        if let Some(axis) = region.invalid_axis() {
            return Err(Error::invalid(
                path,
                format!("{field}.{axis}"),
                "a range [lower, upper] of finite metres, lower < upper (and at least one of x, y, z)",
            ));
        }
        claims.push(super::mesh::RegionClaim {
            part: &p.name,
            groups: &p.mesh_groups,
            region,
            field,
        });
    }
    Ok(claims)
}

impl ObjectSpec {
    pub fn load(path: &Path) -> Result<Self> {
        Self::from_toml(&crate::base::error::read_input(path)?, path)
    }

    /// An object from the text of `path` (errors name `path`; meshes are relative to it).
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        Self::from_file(&ObjectFile::from_toml(text, path)?, path)
    }

    /// Builds an object from its parsed file; `path` names the file in errors and anchors relative
    /// mesh paths.
    pub fn from_file(file: &ObjectFile, path: &Path) -> Result<Self> {
        // Every number against its range, whether the file came from disk or from a generator: the
        // file as a document has the paths the user wrote (defaults left out).
        let doc = toml::Value::try_from(file).map_err(|e| Error::Toml {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        crate::base::bounds::check_document(path, &doc, super::bounds::OBJECT_RULES)?;
        if file.parts.is_empty() {
            return Err(Error::invalid(
                path,
                "parts",
                "at least one [[parts]] table",
            ));
        }
        if !(file.friction >= 0.0 && file.friction.is_finite()) {
            return Err(Error::invalid(path, "friction", "a non-negative number"));
        }
        if file.name.trim().is_empty() || file.category.trim().is_empty() {
            return Err(Error::invalid(
                path,
                "name",
                "a non-empty name and category",
            ));
        }
        let mut asset_files = vec![path.to_path_buf()];
        let claims = region_claims(file, path)?;
        let mut mesh_parts = match &file.mesh {
            Some(m) => {
                let imported = super::mesh::import(m, path, "mesh", &claims)?;
                asset_files.push(imported.file.clone());
                Some(imported)
            }
            None => None,
        };
        let mut parts = Vec::new();
        for (i, p) in file.parts.iter().enumerate() {
            let field = |f: &str| format!("parts[{i}].{f}");
            if parts
                .iter()
                .any(|q: &Part| q.name.eq_ignore_ascii_case(&p.name))
            {
                return Err(Error::invalid(
                    path,
                    field("name"),
                    format!("a unique part name (`{}` repeats)", p.name),
                ));
            }
            let mut shapes = Vec::new();
            for (k, s) in p.shapes.iter().enumerate() {
                shapes.extend(compile_shape(path, &field(&format!("shapes[{k}]")), s)?);
            }
            let mut surface = shapes.clone();
            let mut refused_pieces = 0;
            // An imported group (or region) adds its pieces to the physics and its triangles to what
            // the camera sees.
            let mut add = |group: super::mesh::ImportedGroup, f: &str| -> Result<()> {
                shapes.extend(group.pieces);
                refused_pieces += group.refused.len();
                surface.push((
                    Iso::identity(),
                    surface_shape(path, &field(f), group.surface)?,
                ));
                Ok(())
            };
            for (k, m) in p.meshes.iter().enumerate() {
                let imported = super::mesh::import_all(m, path, &field(&format!("meshes[{k}]")))?;
                if !asset_files.contains(&imported.0) {
                    asset_files.push(imported.0);
                }
                for group in imported.1 {
                    add(group, "meshes")?;
                }
            }
            if let Some(group) = mesh_parts.as_mut().and_then(|m| m.take_region(&p.name)) {
                add(group, "region")?;
            } else if let Some(imported) = mesh_parts.as_mut() {
                let groups = if p.mesh_groups.is_empty() {
                    vec![p.name.clone()]
                } else {
                    p.mesh_groups.clone()
                };
                for g in &groups {
                    match imported.take(g) {
                        Some(group) => add(group, "mesh_groups")?,
                        // A part named only for its shapes is fine; a named group must exist.
                        None if !p.mesh_groups.is_empty()
                            || (p.shapes.is_empty() && p.meshes.is_empty()) =>
                        {
                            return Err(Error::invalid(
                                path,
                                field("mesh_groups"),
                                format!(
                                    "a group of {} (it has: {})",
                                    imported.file.display(),
                                    imported.names().join(", ")
                                ),
                            ))
                        }
                        None => {}
                    }
                }
            } else if !p.mesh_groups.is_empty() {
                return Err(Error::invalid(
                    path,
                    field("mesh_groups"),
                    "an object-level `mesh` to take the groups from",
                ));
            }
            if shapes.is_empty() {
                return Err(Error::invalid(path, field("shapes"), "at least one shape"));
            }
            let albedo = p.albedo.unwrap_or(file.albedo);
            if !(0.0..=1.0).contains(&albedo) {
                return Err(Error::invalid(
                    path,
                    field("albedo"),
                    "a reflectance between 0 and 1",
                ));
            }
            let volume = shapes_volume(&shapes);
            let mass = match (p.mass, p.density.or(file.density)) {
                (Some(m), _) if m > 0.0 && p.density.is_none() => m,
                (None, Some(d)) if d > 0.0 => d * volume,
                _ => {
                    return Err(Error::invalid(
                        path,
                        field("mass"),
                        "exactly one of a positive `mass` (kg) or `density` (kg/m³), or an object `density`",
                    ))
                }
            };
            parts.push(Part {
                name: p.name.clone(),
                synonyms: p.synonyms.clone(),
                shapes,
                surface,
                refused_pieces,
                mass,
                friction: p.friction.unwrap_or(file.friction),
                albedo,
            });
        }
        if let Some(imported) = mesh_parts {
            if let Some(left) = imported.names().first() {
                return Err(Error::invalid(
                    path,
                    "parts",
                    format!(
                        "a [[parts]] entry for every group of {} (`{left}` has none)",
                        imported.file.display()
                    ),
                ));
            }
        }
        Ok(ObjectSpec {
            name: file.name.clone(),
            category: file.category.clone(),
            synonyms: file.synonyms.clone(),
            parts,
            restitution: file.restitution,
            rest_rotation: UnitQuaternion::from_euler_angles(
                file.rest_rpy[0],
                file.rest_rpy[1],
                file.rest_rpy[2],
            ),
            source: path.to_path_buf(),
            asset_files,
        })
    }

    pub fn mass(&self) -> f64 {
        self.parts.iter().map(|p| p.mass).sum()
    }

    pub fn part_index(&self, name: &str) -> Option<usize> {
        self.parts
            .iter()
            .position(|p| p.name.eq_ignore_ascii_case(name))
    }

    /// Lowest z of the object's shapes when posed by `rotation` about its origin.
    pub fn lowest_z(&self, rotation: &UnitQuaternion<f64>) -> f64 {
        self.aabb(rotation).0.z
    }

    /// Axis-aligned bounds (min, max) of the object's shapes when posed by `rotation` about its origin.
    pub fn aabb(&self, rotation: &UnitQuaternion<f64>) -> (Point3<f64>, Point3<f64>) {
        let pose = Iso::from_parts(Default::default(), *rotation);
        let mut lo = Point3::from(Vector3::repeat(f64::INFINITY));
        let mut hi = Point3::from(Vector3::repeat(f64::NEG_INFINITY));
        for (local, s) in self.parts.iter().flat_map(|p| p.shapes.iter()) {
            let b = s.compute_aabb(&crate::base::math::to_pose(&(pose * local)));
            let (mn, mx) = (
                crate::base::math::from_gvec(b.mins),
                crate::base::math::from_gvec(b.maxs),
            );
            lo = lo.inf(&Point3::from(mn));
            hi = hi.sup(&Point3::from(mx));
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lathe_frustum_volume_matches_within_facet_error_and_straight_segment_is_a_cylinder() {
        let (r0, r1, h) = (0.05, 0.03, 0.1);
        let frustum = ShapeSpec::Lathe {
            profile: vec![[r0, 0.0], [r1, h]],
            segments: Some(48),
            pose: PoseSpec::default(),
        };
        let v = shapes_volume(&compile_shape(Path::new("x"), "s", &frustum).unwrap());
        let exact = std::f64::consts::PI * h / 3.0 * (r0 * r0 + r0 * r1 + r1 * r1);
        // A 48-gon inscribed in the circle has area n/2·sin(2π/n)·r² = 0.99715 πr².
        assert!((v / exact - 0.99715).abs() < 1e-3, "{v} vs {exact}");
        let straight = ShapeSpec::Lathe {
            profile: vec![[r0, 0.0], [r0, h]],
            segments: None,
            pose: PoseSpec::default(),
        };
        let pieces = compile_shape(Path::new("x"), "s", &straight).unwrap();
        assert!(pieces[0].1.as_cylinder().is_some());
        let exact = std::f64::consts::PI * r0 * r0 * h;
        assert!((shapes_volume(&pieces) / exact - 1.0).abs() < 1e-4);
    }

    #[test]
    fn concave_extrusion_splits_into_triangles_of_the_same_area() {
        // An L of area 3 (unit squares), thickness 1.
        let l = vec![
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
        ];
        assert!(!is_convex(&l));
        let s = ShapeSpec::Extrusion {
            polygon: l,
            thickness: 1.0,
            pose: PoseSpec::default(),
        };
        let pieces = compile_shape(Path::new("x"), "s", &s).unwrap();
        assert_eq!(pieces.len(), 4);
        assert!((shapes_volume(&pieces) - 3.0).abs() < 1e-4);
    }

    #[test]
    fn self_crossing_extrusion_is_an_error_naming_the_field() {
        let bowtie = vec![[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0], [0.5, 2.0]];
        let s = ShapeSpec::Extrusion {
            polygon: bowtie,
            thickness: 1.0,
            pose: PoseSpec::default(),
        };
        let e = compile_shape(Path::new("obj.toml"), "parts[0].shapes[1]", &s)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains("obj.toml") && e.contains("parts[0].shapes[1]"),
            "{e}"
        );
    }

    #[test]
    fn tube_is_one_capsule_per_segment() {
        let s = ShapeSpec::Tube {
            points: vec![[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.0, 0.1]],
            radius: 0.01,
        };
        assert_eq!(compile_shape(Path::new("x"), "s", &s).unwrap().len(), 2);
    }
}
