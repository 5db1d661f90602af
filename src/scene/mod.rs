//! The scene: a table, one object made of named parts, and where the robot stands.
//!
//! Objects are TOML files (`scenes/objects/*.toml`); each part is a set of parry shapes with a mass and a
//! material. The scene is described once here and compiled by each physics engine and by the camera.

use std::path::{Path, PathBuf};

use nalgebra::{Point3, UnitQuaternion, Vector3};
use parry3d::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::error::{Error, Result};
use crate::math::{pt_to_gvec, Iso, PoseSpec};

/// One primitive of a part, in the object frame.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    Box {
        half_extents: [f64; 3],
        #[serde(default)]
        pose: PoseSpec,
    },
    /// Axis along the pose's z.
    Cylinder {
        radius: f64,
        half_height: f64,
        #[serde(default)]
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
    TriangleMesh {
        vertices: Vec<[f64; 3]>,
        triangles: Vec<[u32; 3]>,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PartFile {
    name: String,
    #[serde(default)]
    synonyms: Vec<String>,
    /// kg; give this or `density`.
    mass: Option<f64>,
    /// kg/m³.
    density: Option<f64>,
    friction: Option<f64>,
    /// Near-infrared reflectance (0–1) the depth camera sees; defaults to the object's.
    albedo: Option<f64>,
    shapes: Vec<ShapeSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    name: String,
    category: String,
    #[serde(default)]
    synonyms: Vec<String>,
    /// Coulomb friction of the object's surfaces (a part may override it).
    friction: f64,
    #[serde(default)]
    restitution: f64,
    /// Near-infrared (850 nm) reflectance of the object's surfaces, 0–1 (a part may override it).
    #[serde(default = "default_object_albedo")]
    albedo: f64,
    /// The object's resting orientation on the table (roll, pitch, yaw about the object frame).
    #[serde(default)]
    rest_rpy: [f64; 3],
    parts: Vec<PartFile>,
}

/// A part: its name and synonyms (for prompts), its shapes (object frame) and material.
#[derive(Debug, Clone)]
pub struct Part {
    pub name: String,
    pub synonyms: Vec<String>,
    pub shapes: Vec<(Iso, SharedShape)>,
    pub mass: f64,
    pub friction: f64,
    /// Near-infrared reflectance, 0–1: what the D415's IR imagers see.
    pub albedo: f64,
}

#[derive(Debug, Clone)]
pub struct ObjectSpec {
    pub name: String,
    pub category: String,
    pub synonyms: Vec<String>,
    pub parts: Vec<Part>,
    pub restitution: f64,
    pub rest_rotation: UnitQuaternion<f64>,
    pub source: PathBuf,
}

fn shape_from_spec(path: &Path, field: &str, s: &ShapeSpec) -> Result<(Iso, SharedShape)> {
    let bad = |what: &str| Error::invalid(path, field, what.to_string());
    let pos = |v: f64| v > 0.0 && v.is_finite();
    let p3 = |a: &[f64; 3]| Point3::new(a[0], a[1], a[2]);
    Ok(match s {
        ShapeSpec::Box {
            half_extents: h,
            pose,
        } => {
            if !h.iter().all(|&v| pos(v)) {
                return Err(bad("box half_extents must be three positive numbers"));
            }
            (
                pose.to_iso(),
                SharedShape::cuboid(h[0] as f32, h[1] as f32, h[2] as f32),
            )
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
            (
                pose.to_iso() * y_to_z,
                SharedShape::cylinder(*half_height as f32, *radius as f32),
            )
        }
        ShapeSpec::Capsule { a, b, radius } => {
            if !pos(*radius) || p3(a) == p3(b) {
                return Err(bad(
                    "capsule needs a positive radius and distinct end points a, b",
                ));
            }
            (
                Iso::identity(),
                SharedShape::capsule(pt_to_gvec(&p3(a)), pt_to_gvec(&p3(b)), *radius as f32),
            )
        }
        ShapeSpec::Sphere { radius, center } => {
            if !pos(*radius) {
                return Err(bad("sphere radius must be positive"));
            }
            (
                Iso::translation(center[0], center[1], center[2]),
                SharedShape::ball(*radius as f32),
            )
        }
        ShapeSpec::ConvexHull { points } => {
            let pts: Vec<_> = points.iter().map(|p| pt_to_gvec(&p3(p))).collect();
            let hull = SharedShape::convex_hull(&pts).ok_or_else(|| {
                bad("convex_hull points must span a volume (≥ 4 non-coplanar points)")
            })?;
            (Iso::identity(), hull)
        }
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
            (Iso::identity(), mesh)
        }
    })
}

impl ObjectSpec {
    pub fn load(path: &Path) -> Result<Self> {
        let file: ObjectFile = crate::error::read_toml(path)?;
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
        let mut parts = Vec::new();
        for (i, p) in file.parts.iter().enumerate() {
            let field = |f: &str| format!("parts[{i}].{f}");
            if p.shapes.is_empty() {
                return Err(Error::invalid(path, field("shapes"), "at least one shape"));
            }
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
            let shapes = p
                .shapes
                .iter()
                .enumerate()
                .map(|(k, s)| shape_from_spec(path, &field(&format!("shapes[{k}]")), s))
                .collect::<Result<Vec<_>>>()?;
            let volume: f64 = shapes
                .iter()
                .map(|(_, s)| s.mass_properties(1.0).mass() as f64)
                .sum();
            let albedo = p.albedo.unwrap_or(file.albedo);
            if !(0.0..=1.0).contains(&albedo) {
                return Err(Error::invalid(
                    path,
                    field("albedo"),
                    "a reflectance between 0 and 1",
                ));
            }
            let mass = match (p.mass, p.density) {
                (Some(m), None) if m > 0.0 => m,
                (None, Some(d)) if d > 0.0 => d * volume,
                _ => {
                    return Err(Error::invalid(
                        path,
                        field("mass"),
                        "exactly one of a positive `mass` (kg) or `density` (kg/m³)",
                    ))
                }
            };
            parts.push(Part {
                name: p.name.clone(),
                synonyms: p.synonyms.clone(),
                shapes,
                mass,
                friction: p.friction.unwrap_or(file.friction),
                albedo,
            });
        }
        Ok(ObjectSpec {
            name: file.name,
            category: file.category,
            synonyms: file.synonyms,
            parts,
            restitution: file.restitution,
            rest_rotation: UnitQuaternion::from_euler_angles(
                file.rest_rpy[0],
                file.rest_rpy[1],
                file.rest_rpy[2],
            ),
            source: path.to_path_buf(),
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
        let pose = Iso::from_parts(Default::default(), *rotation);
        self.parts
            .iter()
            .flat_map(|p| p.shapes.iter())
            .map(|(local, s)| {
                s.compute_aabb(&crate::math::to_pose(&(pose * local)))
                    .mins
                    .z as f64
            })
            .fold(f64::INFINITY, f64::min)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Height of the table top above the floor (m).
    pub top_height: f64,
    /// Full size of the table top slab (m).
    pub size: [f64; 3],
    /// Centre of the top, x/y in the world.
    pub center_xy: [f64; 2],
    pub friction: f64,
    /// Near-infrared reflectance of the top, 0–1.
    #[serde(default = "default_table_albedo")]
    pub albedo: f64,
}

/// Light laminate (assumed; the D415 reads such tops well).
fn default_table_albedo() -> f64 {
    0.5
}

/// Household ceramics and plastics at 850 nm: mid-grey (assumed).
fn default_object_albedo() -> f64 {
    0.5
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceSpec {
    /// Nominal object position (x, y) in the world.
    pub center_xy: [f64; 2],
    /// Uniform x/y jitter of the placement (m).
    pub jitter: f64,
    /// Yaw is drawn uniformly from ±yaw_range (rad).
    pub yaw_range: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    name: String,
    table: TableSpec,
    /// The robot mount's pose in the world (on the table top); the robot's own `base` offset applies on top.
    robot_base: PoseSpec,
    workspace: WorkspaceSpec,
}

/// A table-top layout: table, robot mount and the object placement region.
#[derive(Debug, Clone)]
pub struct Layout {
    pub name: String,
    pub table: TableSpec,
    pub world_from_robot_base: Iso,
    pub workspace: WorkspaceSpec,
    /// The file it was loaded from.
    pub source: PathBuf,
}

impl Layout {
    pub fn load(path: &Path) -> Result<Self> {
        let f: SceneFile = crate::error::read_toml(path)?;
        if !(f.table.top_height > 0.0 && f.table.size.iter().all(|&v| v > 0.0)) {
            return Err(Error::invalid(
                path,
                "table",
                "a positive top_height and size",
            ));
        }
        Ok(Layout {
            name: f.name,
            table: f.table,
            world_from_robot_base: f.robot_base.to_iso(),
            workspace: f.workspace,
            source: path.to_path_buf(),
        })
    }

    /// The table slab: its world pose and shape.
    pub fn table_shape(&self) -> (Iso, SharedShape) {
        let t = &self.table;
        let pose = Iso::translation(
            t.center_xy[0],
            t.center_xy[1],
            t.top_height - t.size[2] / 2.0,
        );
        (
            pose,
            SharedShape::cuboid(
                (t.size[0] / 2.0) as f32,
                (t.size[1] / 2.0) as f32,
                (t.size[2] / 2.0) as f32,
            ),
        )
    }
}

/// One concrete scene: layout + object + the object's initial pose.
#[derive(Debug, Clone)]
pub struct Scene {
    pub layout: Layout,
    pub object: ObjectSpec,
    /// Where the object is spawned (resting orientation, a hair above the table).
    pub world_from_object: Iso,
}

/// Gap left between the object and the table at spawn, so that settling starts from free fall of < 1 mm.
const SPAWN_GAP: f64 = 0.0005;

impl Scene {
    /// Places `object` in its resting orientation at a seeded random yaw and x/y offset.
    pub fn place(layout: &Layout, object: &ObjectSpec, placement_seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(placement_seed);
        let w = &layout.workspace;
        let dx = rng.random_range(-w.jitter..=w.jitter);
        let dy = rng.random_range(-w.jitter..=w.jitter);
        let yaw = if w.yaw_range > 0.0 {
            rng.random_range(-w.yaw_range..=w.yaw_range)
        } else {
            0.0
        };
        let rotation =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * object.rest_rotation;
        let z = layout.table.top_height - object.lowest_z(&rotation) + SPAWN_GAP;
        Scene {
            layout: layout.clone(),
            object: object.clone(),
            world_from_object: Iso::from_parts(
                nalgebra::Translation3::new(w.center_xy[0] + dx, w.center_xy[1] + dy, z),
                rotation,
            ),
        }
    }
}
