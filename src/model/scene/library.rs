//! Procedural object generators, one per category: `generate(category, Variant::Seed(s))` draws a new
//! instance from realistic ranges; `Variant::Reference` gives the typical instance that the reference
//! scenario uses (the files under `scenes/objects/` are these, written by `partgrasp objects generate`).
//!
//! Every object is built in its natural resting pose (z up, the table at z = 0) with its footprint
//! centred on the origin, so the placement sampler only draws yaw and x/y. Dimensions and masses are
//! "measured typical" household items (a ruler and a kitchen scale on the items named in each
//! generator's comment) unless a product sheet is cited; ranges span the common product sizes.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::object::{ObjectFile, PartFile, ShapeSpec};
use crate::base::math::PoseSpec;

mod first_half;
use first_half::*;

mod second_half;
use second_half::*;

/// Which instance of a category to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// The typical instance: every parameter at its typical value.
    Reference,
    /// Every parameter drawn uniformly from its range with this seed.
    Seed(u64),
}

/// The parameters drawn for one instance, in drawing order (name, value).
pub type Parameters = Vec<(&'static str, f64)>;

/// A generated object and the parameters it was built from.
pub struct Generated {
    pub file: ObjectFile,
    pub parameters: Parameters,
    /// The generator's own note: what the object models and where its numbers come from.
    pub about: &'static str,
}

struct Draw {
    rng: Option<ChaCha8Rng>,
    drawn: Parameters,
}

impl Draw {
    /// A parameter: its typical value for the reference instance, else uniform in [lo, hi].
    fn p(&mut self, name: &'static str, lo: f64, typical: f64, hi: f64) -> f64 {
        debug_assert!(lo <= typical && typical <= hi, "{name}");
        let v = match &mut self.rng {
            None => typical,
            Some(r) => r.random_range(lo..=hi),
        };
        let v = r4(v);
        self.drawn.push((name, v));
        v
    }
}

/// Round to 0.1 mm / 0.1 g: generated files stay readable and the numbers honest about precision.
fn r4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

fn v3(a: [f64; 3]) -> [f64; 3] {
    [r4(a[0]), r4(a[1]), r4(a[2])]
}

fn pose(xyz: [f64; 3], rot: UnitQuaternion<f64>) -> PoseSpec {
    let (r, p, y) = rot.euler_angles();
    PoseSpec {
        xyz: v3(xyz),
        rpy: [
            (r * 1e6).round() / 1e6 + 0.0,
            (p * 1e6).round() / 1e6 + 0.0,
            (y * 1e6).round() / 1e6 + 0.0,
        ],
    }
}

fn at(xyz: [f64; 3]) -> PoseSpec {
    pose(xyz, UnitQuaternion::identity())
}

/// Upright cylinder from z0 to z1 centred at (x, y).
fn cyl(r: f64, x: f64, y: f64, z0: f64, z1: f64) -> ShapeSpec {
    ShapeSpec::Cylinder {
        radius: r4(r),
        half_height: r4((z1 - z0) / 2.0),
        pose: at([x, y, (z0 + z1) / 2.0]),
    }
}

fn cuboid(half: [f64; 3], center: [f64; 3], rot: UnitQuaternion<f64>) -> ShapeSpec {
    ShapeSpec::Box {
        half_extents: v3(half),
        pose: pose(center, rot),
    }
}

fn tube(points: Vec<[f64; 3]>, r: f64) -> ShapeSpec {
    ShapeSpec::Tube {
        points: points.into_iter().map(v3).collect(),
        radius: r4(r),
    }
}

fn lathe(profile: &[[f64; 2]], segments: Option<u32>, p: PoseSpec) -> ShapeSpec {
    ShapeSpec::Lathe {
        profile: profile.iter().map(|&[r, z]| [r4(r), r4(z)]).collect(),
        segments,
        pose: p,
    }
}

fn extrusion(polygon: &[[f64; 2]], thickness: f64, p: PoseSpec) -> ShapeSpec {
    ShapeSpec::Extrusion {
        polygon: polygon.iter().map(|&[x, y]| [r4(x), r4(y)]).collect(),
        thickness: r4(thickness),
        pose: p,
    }
}

/// Points on an arc in the x–z plane (y = `y`) about `center`, from angle a0 to a1 (rad, from +x
/// towards +z).
fn arc_xz(center: [f64; 3], radius: f64, a0: f64, a1: f64, n: usize) -> Vec<[f64; 3]> {
    (0..=n)
        .map(|k| {
            let a = a0 + (a1 - a0) * k as f64 / n as f64;
            [
                center[0] + radius * a.cos(),
                center[1],
                center[2] + radius * a.sin(),
            ]
        })
        .collect()
}

/// Lays a lathe (built about z) along +x, starting at `start`, turned `roll` about its own axis.
fn along_x(start: [f64; 3], roll: f64) -> PoseSpec {
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
    pose(start, rot)
}

fn part(name: &str, synonyms: &[&str], mass: f64, shapes: Vec<ShapeSpec>) -> PartFile {
    PartFile {
        name: name.into(),
        synonyms: synonyms.iter().map(|s| s.to_string()).collect(),
        mass: Some(r4(mass)),
        density: None,
        friction: None,
        albedo: None,
        mesh_groups: Vec::new(),
        region: None,
        meshes: Vec::new(),
        shapes,
    }
}

fn object(
    name: &str,
    category: &str,
    synonyms: &[&str],
    friction: f64,
    parts: Vec<PartFile>,
) -> ObjectFile {
    ObjectFile {
        name: name.into(),
        category: category.into(),
        synonyms: synonyms.iter().map(|s| s.to_string()).collect(),
        friction,
        restitution: 0.0,
        albedo: 0.5,
        density: None,
        rest_rpy: [0.0; 3],
        mesh: None,
        parts,
    }
}

type Generator = fn(&mut Draw) -> ObjectFile;

/// The 20 reference categories: (object name, target part, generator, about).
const CATALOG: &[(&str, &str, Generator, &str)] = &[
    ("mug", "handle", mug, "350 ml ceramic coffee mug"),
    ("teapot", "handle", teapot, "0.5 l porcelain teapot"),
    (
        "kettle",
        "handle",
        kettle,
        "1.5 l stovetop kettle, arched top handle",
    ),
    ("saucepan", "handle", saucepan, "16 cm aluminium saucepan"),
    (
        "frying_pan",
        "handle",
        frying_pan,
        "20 cm aluminium frying pan",
    ),
    (
        "kitchen_knife",
        "handle",
        kitchen_knife,
        "20 cm chef's knife lying on its side",
    ),
    (
        "scissors",
        "handle",
        scissors,
        "21 cm kitchen scissors lying flat",
    ),
    (
        "hammer",
        "handle",
        hammer,
        "16 oz claw hammer lying on its side",
    ),
    (
        "screwdriver",
        "handle",
        screwdriver,
        "flat screwdriver with a hexagonal handle, lying",
    ),
    ("spatula", "handle", spatula, "kitchen turner lying flat"),
    (
        "ladle",
        "handle",
        ladle,
        "stainless soup ladle lying on its bowl",
    ),
    (
        "toothbrush",
        "handle",
        toothbrush,
        "manual toothbrush lying on its back",
    ),
    (
        "bottle",
        "cap",
        bottle,
        "500 ml PET bottle, 300 ml of water in it",
    ),
    ("pot_lid", "knob", pot_lid, "20 cm glass saucepan lid"),
    (
        "power_drill",
        "handle",
        power_drill,
        "18 V cordless drill lying on its side",
    ),
    (
        "bucket",
        "handle",
        bucket,
        "2 l plastic pail with a wire bail and grip",
    ),
    (
        "umbrella",
        "handle",
        umbrella,
        "folded compact umbrella lying",
    ),
    (
        "basket",
        "handle",
        basket,
        "small wicker basket with an arched handle",
    ),
    (
        "watering_can",
        "handle",
        watering_can,
        "1.5 l plastic watering can",
    ),
    (
        "flashlight",
        "body",
        flashlight,
        "aluminium flashlight with a hexagonal anti-roll head, lying",
    ),
];

/// The reference objects: (object name, target part, one-line description).
pub fn catalog() -> impl Iterator<Item = (&'static str, &'static str, &'static str)> {
    CATALOG.iter().map(|&(n, p, _, a)| (n, p, a))
}

/// Builds an instance of `category` (an object name from [`catalog`]); None for an unknown category.
pub fn generate(category: &str, variant: Variant) -> Option<Generated> {
    let &(_, _, generator, about) = CATALOG.iter().find(|(n, ..)| *n == category)?;
    let mut draw = Draw {
        rng: match variant {
            Variant::Reference => None,
            Variant::Seed(s) => Some(ChaCha8Rng::seed_from_u64(s)),
        },
        drawn: Vec::new(),
    };
    let mut file = generator(&mut draw);
    center_footprint(&mut file);
    Some(Generated {
        file,
        parameters: draw.drawn,
        about,
    })
}

/// The TOML text of a generated object, with a header saying how to regenerate it.
pub fn to_toml(category: &str, variant: Variant, g: &Generated) -> String {
    let how = match variant {
        Variant::Reference => format!("partgrasp objects generate {category}"),
        Variant::Seed(s) => format!("partgrasp objects generate {category} --seed {s}"),
    };
    let params: Vec<String> = g
        .parameters
        .iter()
        .map(|(n, v)| format!("{n} = {v}"))
        .collect();
    let body = toml::to_string(&g.file).unwrap_or_default();
    format!(
        "# {} — generated by `{how}`; edit the generator, not this file.\n# Parameters: {}\n{body}",
        g.about,
        params.join(", ")
    )
}

/// Shifts every shape so the object's x/y footprint (of its shape anchors, in its resting pose) is
/// centred on the origin: the placement sampler then puts the middle of a long object, not its end,
/// at the workspace centre.
fn center_footprint(file: &mut ObjectFile) {
    let [r, p, y] = file.rest_rpy;
    let rest = UnitQuaternion::from_euler_angles(r, p, y);
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for s in file.parts.iter_mut().flat_map(|p| p.shapes.iter_mut()) {
        for a in anchors(s) {
            let w = rest * Vector3::from(*a);
            for k in 0..2 {
                lo[k] = lo[k].min(w[k]);
                hi[k] = hi[k].max(w[k]);
            }
        }
    }
    let shift_world = Vector3::new(-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, 0.0);
    if !shift_world.iter().all(|v| v.is_finite()) || shift_world.norm() < 1e-5 {
        return;
    }
    let d = rest.inverse() * shift_world;
    for s in file.parts.iter_mut().flat_map(|p| p.shapes.iter_mut()) {
        for a in anchors(s) {
            *a = v3([a[0] + d.x, a[1] + d.y, a[2] + d.z]);
        }
    }
}

/// The points that place a shape in the object frame (pose origins, end points, vertices).
fn anchors(s: &mut ShapeSpec) -> Vec<&mut [f64; 3]> {
    match s {
        ShapeSpec::Box { pose, .. }
        | ShapeSpec::Cylinder { pose, .. }
        | ShapeSpec::Lathe { pose, .. }
        | ShapeSpec::Extrusion { pose, .. } => vec![&mut pose.xyz],
        ShapeSpec::Capsule { a, b, .. } => vec![a, b],
        ShapeSpec::Sphere { center, .. } => vec![center],
        ShapeSpec::Tube { points, .. } | ShapeSpec::ConvexHull { points } => {
            points.iter_mut().collect()
        }
        ShapeSpec::TriangleMesh { vertices, .. } => vertices.iter_mut().collect(),
    }
}

// ---------------------------------------------------------------------------------------------------
// Generators. Frames: z up, table at z = 0; long objects run along x.

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_vary_and_repeat() {
        for (name, ..) in catalog() {
            let a = generate(name, Variant::Seed(1)).unwrap();
            let b = generate(name, Variant::Seed(1)).unwrap();
            let c = generate(name, Variant::Seed(2)).unwrap();
            assert_eq!(a.file, b.file, "{name}");
            assert_ne!(a.parameters, c.parameters, "{name}");
        }
    }
}
