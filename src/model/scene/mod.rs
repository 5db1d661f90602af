//! The scene: a table, one object made of named parts, and where the robot stands.
//!
//! Objects are TOML files (`scenes/objects/*.toml`, see [`object`]), optionally importing a mesh
//! ([`mesh`]); the reference objects come from per-category generators ([`library`]). The scene is
//! described once here and compiled by each physics engine and by the camera.

pub mod bounds;
pub mod decompose;
pub mod library;
pub mod mesh;
mod object;
pub mod package;
pub mod region;
pub mod rest;

use std::path::{Path, PathBuf};

use nalgebra::{UnitQuaternion, Vector3};
use parry3d::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

pub use object::{ObjectFile, ObjectSpec, Part, PartFile, ShapeSpec};

use crate::base::error::{Error, Result};
use crate::base::math::{Iso, PoseSpec};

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

impl TableSpec {
    /// The top's (min, max) corners in x and y (m).
    pub fn extent_xy(&self) -> ([f64; 2], [f64; 2]) {
        let [cx, cy] = self.center_xy;
        let (hx, hy) = (self.size[0] / 2.0, self.size[1] / 2.0);
        ([cx - hx, cy - hy], [cx + hx, cy + hy])
    }
}

/// Light laminate (assumed; the D415 reads such tops well).
fn default_table_albedo() -> f64 {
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
        Self::from_toml(&crate::base::error::read_input(path)?, path)
    }

    /// A layout from the text of `path` (errors name `path`).
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let f: SceneFile =
            crate::base::error::parse_toml_bounded(path, text, &[("", bounds::LAYOUT_RULES)])?;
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
