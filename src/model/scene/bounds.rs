//! The range of every number an object file and a layout file may hold (`base::bounds`).
//!
//! Lengths are bounded at 10 m in an object's frame and 100 m in the world: far beyond any tabletop
//! object or room, and far below what overflows the geometry's arithmetic. Masses run to 1000 kg and
//! densities to 10⁵ kg/m³ (osmium, the densest element, is 22 590). A mass or a density must be
//! positive: a massless dynamic part has no physics (`mass = inf` and `NaN` gave successful grasps).

use crate::base::bounds::{rule, Bound, Rule};

use Bound::{AboveTo, Closed, Int};

const TURN: f64 = 2.0 * std::f64::consts::PI;
/// Object-frame coordinates and sizes (m).
const OBJECT_SIZE: f64 = 10.0;
/// World coordinates and sizes (m).
const WORLD_SIZE: f64 = 100.0;

/// `scenes/objects/<name>.toml`.
pub const OBJECT_RULES: &[Rule] = &[
    rule(
        "friction",
        Closed(0.0, 10.0),
        "a Coulomb friction coefficient",
    ),
    rule(
        "restitution",
        Closed(0.0, 1.0),
        "a coefficient of restitution",
    ),
    rule("albedo", Closed(0.0, 1.0), "a near-infrared reflectance"),
    rule("density", AboveTo(0.0, 1e5), "a density (kg/m³)"),
    rule("rest_rpy[]", Closed(-TURN, TURN), "an angle (rad)"),
    rule("mesh.scale", AboveTo(0.0, 1e3), "a scale factor"),
    rule("mesh.resolution", Int(8, 256), "a VHACD voxel resolution"),
    // CoACD's own range for its concavity threshold is 0.01–1 (its README).
    rule(
        "mesh.threshold",
        Closed(0.01, 1.0),
        "a CoACD concavity threshold",
    ),
    rule(
        "mesh.max_pieces",
        Int(0, 1024),
        "a number of convex pieces (0: no limit)",
    ),
    rule("parts[].mass", AboveTo(0.0, 1000.0), "a part's mass (kg)"),
    rule(
        "parts[].region.x[]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "parts[].region.y[]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "parts[].region.z[]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule("parts[].density", AboveTo(0.0, 1e5), "a density (kg/m³)"),
    rule(
        "parts[].friction",
        Closed(0.0, 10.0),
        "a Coulomb friction coefficient",
    ),
    rule(
        "parts[].albedo",
        Closed(0.0, 1.0),
        "a near-infrared reflectance",
    ),
    rule(
        "parts[].shapes[].half_extents[]",
        AboveTo(0.0, OBJECT_SIZE),
        "a half extent (m)",
    ),
    rule(
        "parts[].shapes[].radius",
        AboveTo(0.0, OBJECT_SIZE),
        "a radius (m)",
    ),
    rule(
        "parts[].shapes[].half_height",
        AboveTo(0.0, OBJECT_SIZE),
        "a half height (m)",
    ),
    rule(
        "parts[].shapes[].thickness",
        AboveTo(0.0, OBJECT_SIZE),
        "a thickness (m)",
    ),
    rule(
        "parts[].shapes[].a[]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "parts[].shapes[].b[]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "parts[].shapes[].center[]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "parts[].shapes[].points[][]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "parts[].shapes[].vertices[][]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "parts[].shapes[].profile[][]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a (radius, z) value (m)",
    ),
    rule(
        "parts[].shapes[].polygon[][]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "parts[].shapes[].segments",
        Int(3, 256),
        "facets around a lathe",
    ),
    rule(
        "parts[].shapes[].triangles[][]",
        Int(0, u32::MAX as i64),
        "a vertex index",
    ),
    rule(
        "parts[].shapes[].pose.xyz[]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "parts[].shapes[].pose.rpy[]",
        Closed(-TURN, TURN),
        "an angle (rad)",
    ),
    rule(
        "mesh.pose.xyz[]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule("mesh.pose.rpy[]", Closed(-TURN, TURN), "an angle (rad)"),
    // A part's own meshes (`[[parts.meshes]]`) take the object-level mesh's ranges.
    rule(
        "parts[].meshes[].scale",
        AboveTo(0.0, 1e3),
        "a scale factor",
    ),
    rule(
        "parts[].meshes[].resolution",
        Int(8, 256),
        "a VHACD voxel resolution",
    ),
    rule(
        "parts[].meshes[].threshold",
        Closed(0.01, 1.0),
        "a CoACD concavity threshold",
    ),
    rule(
        "parts[].meshes[].max_pieces",
        Int(0, 1024),
        "a number of convex pieces (0: no limit)",
    ),
    rule(
        "parts[].meshes[].pose.xyz[]",
        Closed(-OBJECT_SIZE, OBJECT_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "parts[].meshes[].pose.rpy[]",
        Closed(-TURN, TURN),
        "an angle (rad)",
    ),
];

/// `scenes/<layout>.toml`.
pub const LAYOUT_RULES: &[Rule] = &[
    rule("table.top_height", Closed(0.0, WORLD_SIZE), "a height (m)"),
    rule("table.size[]", AboveTo(0.0, WORLD_SIZE), "a size (m)"),
    rule(
        "table.center_xy[]",
        Closed(-WORLD_SIZE, WORLD_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "table.friction",
        Closed(0.0, 10.0),
        "a Coulomb friction coefficient",
    ),
    rule(
        "table.albedo",
        Closed(0.0, 1.0),
        "a near-infrared reflectance",
    ),
    rule(
        "robot_base.xyz[]",
        Closed(-WORLD_SIZE, WORLD_SIZE),
        "a coordinate (m)",
    ),
    rule("robot_base.rpy[]", Closed(-TURN, TURN), "an angle (rad)"),
    rule(
        "workspace.center_xy[]",
        Closed(-WORLD_SIZE, WORLD_SIZE),
        "a coordinate (m)",
    ),
    rule(
        "workspace.jitter",
        Closed(0.0, 10.0),
        "a placement jitter (m)",
    ),
    rule(
        "workspace.yaw_range",
        Closed(0.0, TURN),
        "a yaw range (rad)",
    ),
];
