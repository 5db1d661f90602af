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
use crate::math::PoseSpec;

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

/// Ceramic mug: 82 mm × 95 mm, 16 mm round-section loop handle, 0.34 kg.
fn mug(d: &mut Draw) -> ObjectFile {
    let r = d.p("body_radius", 0.037, 0.041, 0.045);
    let h = d.p("height", 0.085, 0.095, 0.105);
    let hr = d.p("handle_section_radius", 0.006, 0.008, 0.009);
    let reach = d.p("handle_reach", 0.026, 0.032, 0.036);
    let (x0, x1) = (r - 0.005, r - 0.005 + reach);
    let (z0, z1) = (0.3 * h, 0.82 * h);
    object(
        "mug",
        "mug",
        &["cup", "coffee mug", "coffee cup"],
        0.6,
        vec![
            part(
                "body",
                &["cup body", "vessel", "side"],
                0.30 * (r / 0.041).powi(2) * h / 0.095,
                vec![cyl(r, 0.0, 0.0, 0.0, h)],
            ),
            part(
                "handle",
                &["grip", "loop", "mug handle"],
                0.04,
                vec![tube(
                    vec![[x0, 0.0, z1], [x1, 0.0, z1], [x1, 0.0, z0], [x0, 0.0, z0]],
                    hr,
                )],
            ),
        ],
    )
}

/// Small porcelain teapot: bulbous body 136 mm wide, 0.41 kg with lid, 20 mm loop handle, spout.
fn teapot(d: &mut Draw) -> ObjectFile {
    let s = d.p("scale", 0.9, 1.0, 1.12);
    let hr = d.p("handle_section_radius", 0.008, 0.01, 0.012);
    let body = [
        [0.045, 0.0],
        [0.062, 0.02],
        [0.068, 0.05],
        [0.06, 0.08],
        [0.04, 0.095],
    ]
    .map(|[r, z]| [r * s, z * s]);
    let m = s.powi(3);
    let handle: Vec<[f64; 3]> = [
        [-0.055, 0.0, 0.082],
        [-0.085, 0.0, 0.082],
        [-0.1, 0.0, 0.062],
        [-0.092, 0.0, 0.036],
        [-0.06, 0.0, 0.026],
    ]
    .iter()
    .map(|p| [p[0] * s, 0.0, p[2] * s])
    .collect();
    object(
        "teapot",
        "teapot",
        &["tea pot", "teakettle", "pot"],
        0.6,
        vec![
            part(
                "body",
                &["belly", "vessel", "teapot body"],
                0.30 * m,
                vec![lathe(&body, None, at([0.0; 3]))],
            ),
            part(
                "lid",
                &["cover", "top", "teapot lid"],
                0.05 * m,
                vec![
                    lathe(
                        &[[0.04 * s, 0.095 * s], [0.03 * s, 0.105 * s]],
                        None,
                        at([0.0; 3]),
                    ),
                    ShapeSpec::Sphere {
                        radius: r4(0.01 * s),
                        center: v3([0.0, 0.0, 0.113 * s]),
                    },
                ],
            ),
            part(
                "handle",
                &["grip", "loop", "teapot handle"],
                0.03 * m,
                vec![tube(handle, hr)],
            ),
            part(
                "spout",
                &["nozzle", "pouring spout", "snout"],
                0.03 * m,
                vec![tube(
                    vec![
                        [0.055 * s, 0.0, 0.03 * s],
                        [0.09 * s, 0.0, 0.06 * s],
                        [0.11 * s, 0.0, 0.088 * s],
                    ],
                    0.009 * s,
                )],
            ),
        ],
    )
}

/// Stovetop kettle, 170 mm wide, handle arched front-to-back over the lid, 0.74 kg.
fn kettle(d: &mut Draw) -> ObjectFile {
    let r = d.p("body_radius", 0.075, 0.085, 0.095);
    let hh = d.p("handle_height", 0.18, 0.195, 0.21);
    let hr = d.p("handle_section_radius", 0.009, 0.011, 0.013);
    let top = 0.12;
    object(
        "kettle",
        "kettle",
        &["tea kettle", "stovetop kettle", "water kettle"],
        0.6,
        vec![
            part(
                "body",
                &["vessel", "kettle body", "boiler"],
                0.55 * (r / 0.085).powi(2),
                vec![lathe(
                    &[[r, 0.0], [r, 0.04], [r - 0.01, 0.10], [0.05, top]],
                    None,
                    at([0.0; 3]),
                )],
            ),
            part(
                "lid",
                &["cover", "top", "kettle lid"],
                0.06,
                vec![
                    lathe(&[[0.05, top], [0.035, top + 0.01]], None, at([0.0; 3])),
                    cyl(0.012, 0.0, 0.0, top + 0.01, top + 0.025),
                ],
            ),
            part(
                "handle",
                &["grip", "top handle", "kettle handle"],
                0.08,
                vec![tube(
                    vec![
                        [-0.055, 0.0, top - 0.01],
                        [-0.05, 0.0, hh - 0.025],
                        [-0.03, 0.0, hh],
                        [0.03, 0.0, hh],
                        [0.05, 0.0, hh - 0.025],
                        [0.055, 0.0, top - 0.01],
                    ],
                    hr,
                )],
            ),
            part(
                "spout",
                &["nozzle", "pouring spout", "snout"],
                0.05,
                vec![tube(
                    vec![
                        [r - 0.015, 0.0, 0.03],
                        [r + 0.035, 0.0, 0.08],
                        [r + 0.05, 0.0, 0.1],
                    ],
                    0.012,
                )],
            ),
        ],
    )
}

/// A pan with a straight round-section side handle (a tube), rising `rise` rad from the horizontal.
fn pan_with_handle(
    name: &str,
    synonyms: &[&str],
    body: PartFile,
    (rim_x, handle_z, len, radius, rise): (f64, f64, f64, f64, f64),
    handle_mass: f64,
) -> ObjectFile {
    let start = [rim_x - 0.01, 0.0, handle_z];
    let end = [
        start[0] + len * rise.cos(),
        0.0,
        start[2] + len * rise.sin(),
    ];
    object(
        name,
        name.replace('_', " ").as_str(),
        synonyms,
        0.6,
        vec![
            body,
            part(
                "handle",
                &["grip", "pan handle", "long handle"],
                handle_mass,
                vec![tube(vec![start, end], radius)],
            ),
        ],
    )
}

/// 16 cm aluminium saucepan, 85 mm deep, 170 mm tubular handle 22 mm thick; 0.57 kg.
fn saucepan(d: &mut Draw) -> ObjectFile {
    let r = d.p("body_radius", 0.07, 0.08, 0.09);
    let len = d.p("handle_length", 0.15, 0.17, 0.19);
    let hr = d.p("handle_radius", 0.009, 0.011, 0.013);
    pan_with_handle(
        "saucepan",
        &["sauce pan", "pot", "cooking pot"],
        part(
            "body",
            &["pot body", "vessel", "bowl"],
            0.45 * (r / 0.08).powi(2),
            vec![cyl(r, 0.0, 0.0, 0.0, 0.085)],
        ),
        (r, 0.07, len, hr, 0.15),
        0.12,
    )
}

/// 20 cm aluminium frying pan, flared 40 mm deep, 180 mm round handle 24 mm thick; 0.62 kg.
fn frying_pan(d: &mut Draw) -> ObjectFile {
    let r = d.p("rim_radius", 0.09, 0.1, 0.12);
    let len = d.p("handle_length", 0.16, 0.18, 0.2);
    let hr = d.p("handle_radius", 0.01, 0.012, 0.014);
    pan_with_handle(
        "frying_pan",
        &["skillet", "frypan", "pan"],
        part(
            "pan",
            &["cooking surface", "pan body", "bowl"],
            0.5 * (r / 0.1).powi(2),
            vec![lathe(
                &[[r - 0.018, 0.0], [r - 0.018, 0.004], [r, 0.04]],
                Some(32),
                at([0.0; 3]),
            )],
        ),
        (r, 0.035, len, hr, 0.2),
        0.12,
    )
}

/// Chef's knife lying on its side: 120 × 22 × 19 mm handle, 195 mm blade 45 mm deep, 2 mm thick.
fn kitchen_knife(d: &mut Draw) -> ObjectFile {
    let hl = d.p("handle_length", 0.10, 0.12, 0.13);
    let ht = d.p("handle_thickness", 0.017, 0.019, 0.022);
    let bl = d.p("blade_length", 0.15, 0.195, 0.22);
    let bd = d.p("blade_depth", 0.035, 0.045, 0.05);
    let zc = ht / 2.0;
    let spine = 0.011;
    let blade = [
        [0.0, spine],
        [0.0, spine - bd],
        [bl * 0.55, spine - bd],
        [bl * 0.85, spine - bd * 0.6],
        [bl, spine - 0.003],
        [bl * 0.6, spine],
    ];
    object(
        "kitchen_knife",
        "knife",
        &["knife", "chef's knife", "chef knife"],
        0.5,
        vec![
            part(
                "handle",
                &["grip", "knife handle", "hilt"],
                0.07,
                vec![cuboid(
                    [hl / 2.0, 0.011, ht / 2.0],
                    [-hl / 2.0, 0.0, zc],
                    UnitQuaternion::identity(),
                )],
            ),
            part(
                "blade",
                &["edge", "knife blade", "cutting edge"],
                0.10,
                vec![extrusion(&blade, 0.002, at([0.0, 0.0, zc]))],
            ),
        ],
    )
}

/// Kitchen scissors lying flat: two 12 mm-thick plastic loops (34 mm rings), 95 mm blades.
fn scissors(d: &mut Draw) -> ObjectFile {
    let ring = d.p("loop_radius", 0.014, 0.017, 0.02);
    let band = d.p("loop_section_radius", 0.005, 0.006, 0.007);
    let bl = d.p("blade_length", 0.08, 0.095, 0.11);
    let z = band;
    let loop_at = |cy: f64| -> Vec<[f64; 3]> {
        (0..=12)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 12.0;
                [-0.03 - ring + ring * a.cos(), cy + ring * a.sin(), z]
            })
            .collect()
    };
    let cy = ring + 0.004;
    let blade = |side: f64| {
        extrusion(
            &[
                [-0.01, side * 0.002],
                [bl * 0.15, side * 0.011],
                [bl, side * 0.002],
                [bl, 0.0],
                [-0.01, 0.0],
            ],
            0.003,
            at([0.0, 0.0, 0.0015 + if side > 0.0 { 0.003 } else { 0.0 }]),
        )
    };
    object(
        "scissors",
        "scissors",
        &["shears", "kitchen scissors", "kitchen shears"],
        0.5,
        vec![
            part(
                "handle",
                &["grip", "finger loops", "handles"],
                0.045,
                vec![
                    tube(loop_at(cy), band),
                    tube(loop_at(-cy), band),
                    tube(vec![[-0.03, cy * 0.5, z], [-0.005, 0.003, z]], band * 0.8),
                    tube(vec![[-0.03, -cy * 0.5, z], [-0.005, -0.003, z]], band * 0.8),
                ],
            ),
            part(
                "blades",
                &["blade", "cutting edge", "scissor blades"],
                0.05,
                vec![blade(1.0), blade(-1.0)],
            ),
        ],
    )
}

/// 16 oz claw hammer on its side: 0.45 kg steel head (100 × 24 × 35 mm), 28 mm wooden handle.
fn hammer(d: &mut Draw) -> ObjectFile {
    let hr = d.p("handle_radius", 0.012, 0.014, 0.016);
    let len = d.p("handle_length", 0.2, 0.24, 0.28);
    let head = d.p("head_mass", 0.3, 0.45, 0.57);
    object(
        "hammer",
        "hammer",
        &["claw hammer", "mallet"],
        0.6,
        vec![
            part(
                "handle",
                &["grip", "shaft", "hammer handle"],
                0.12 * len / 0.24,
                vec![ShapeSpec::Capsule {
                    a: v3([0.10 - len, 0.0, hr]),
                    b: v3([0.10, 0.0, hr]),
                    radius: hr,
                }],
            ),
            part(
                "head",
                &["hammer head", "striking face", "claw"],
                head,
                vec![cuboid(
                    [0.012, 0.05, 0.0175],
                    [0.12, 0.0, 0.0175],
                    UnitQuaternion::identity(),
                )],
            ),
        ],
    )
}

/// Flat screwdriver: 100 mm hexagonal handle 30 mm across corners, 6 mm shaft 100 mm long; lying on a flat.
fn screwdriver(d: &mut Draw) -> ObjectFile {
    let r = d.p("handle_radius", 0.013, 0.015, 0.018);
    let hl = d.p("handle_length", 0.085, 0.1, 0.115);
    let sl = d.p("shaft_length", 0.075, 0.1, 0.15);
    let zc = r * (std::f64::consts::PI / 6.0).cos();
    // The hexagon's vertices sit at 0°, 60°…; turned 30° a flat faces down after laying along x.
    let flat_down = std::f64::consts::PI / 6.0;
    object(
        "screwdriver",
        "screwdriver",
        &["flat screwdriver", "flathead screwdriver", "driver"],
        0.6,
        vec![
            part(
                "handle",
                &["grip", "screwdriver handle", "hilt"],
                0.06,
                vec![lathe(
                    &[[r * 0.8, 0.0], [r, 0.015], [r, hl - 0.01], [r * 0.75, hl]],
                    Some(6),
                    along_x([-hl, 0.0, zc], flat_down),
                )],
            ),
            part(
                "shaft",
                &["blade", "tip", "shank"],
                0.03,
                vec![lathe(
                    &[[0.003, 0.0], [0.003, sl - 0.006], [0.001, sl]],
                    Some(12),
                    along_x([0.0, 0.0, zc], 0.0),
                )],
            ),
        ],
    )
}

/// Kitchen turner lying flat: 140 × 22 × 18 mm handle, 90 × 75 mm blade 3 mm thick; 90 g.
fn spatula(d: &mut Draw) -> ObjectFile {
    let hl = d.p("handle_length", 0.12, 0.14, 0.16);
    let ht = d.p("handle_thickness", 0.016, 0.018, 0.021);
    let bw = d.p("blade_width", 0.06, 0.075, 0.09);
    object(
        "spatula",
        "spatula",
        &["turner", "flipper", "kitchen spatula"],
        0.5,
        vec![
            part(
                "handle",
                &["grip", "spatula handle", "shaft"],
                0.05,
                vec![cuboid(
                    [hl / 2.0, 0.011, ht / 2.0],
                    [-hl / 2.0, 0.0, ht / 2.0],
                    UnitQuaternion::identity(),
                )],
            ),
            part(
                "blade",
                &["head", "flipper blade", "turner blade"],
                0.04,
                vec![
                    // The neck rises from the blade on the table to the handle's mid-height.
                    tube(vec![[0.0, 0.0, ht / 2.0], [0.04, 0.0, 0.004]], 0.004),
                    cuboid(
                        [0.045, bw / 2.0, 0.0015],
                        [0.085, 0.0, 0.0015],
                        UnitQuaternion::identity(),
                    ),
                ],
            ),
        ],
    )
}

/// Soup ladle resting on its bowl's 24 mm flat and the handle end: 80 mm bowl, 250 mm handle; 130 g.
fn ladle(d: &mut Draw) -> ObjectFile {
    let br = d.p("bowl_radius", 0.035, 0.04, 0.045);
    let hl = d.p("handle_length", 0.22, 0.25, 0.28);
    let hw = d.p("handle_section_radius", 0.005, 0.006, 0.007);
    let bh = 0.035;
    object(
        "ladle",
        "ladle",
        &["soup ladle", "serving ladle", "dipper"],
        0.5,
        vec![
            part(
                "bowl",
                &["cup", "scoop", "ladle bowl"],
                0.06,
                vec![lathe(
                    &[
                        [0.012, 0.0],
                        [0.012, 0.003],
                        [br * 0.7, 0.008],
                        [br, bh * 0.6],
                        [br, bh],
                    ],
                    None,
                    at([0.0; 3]),
                )],
            ),
            part(
                "handle",
                &["grip", "ladle handle", "shaft"],
                0.07,
                vec![tube(
                    vec![
                        [br - 0.005, 0.0, bh],
                        [br + 0.04, 0.0, bh + 0.012],
                        [br + hl, 0.0, hw],
                    ],
                    hw,
                )],
            ),
        ],
    )
}

/// Manual toothbrush lying on its back: 150 mm handle 14 × 16 mm, head with bristles; 18 g.
fn toothbrush(d: &mut Draw) -> ObjectFile {
    let hl = d.p("handle_length", 0.13, 0.15, 0.16);
    let ht = d.p("handle_thickness", 0.014, 0.016, 0.018);
    object(
        "toothbrush",
        "toothbrush",
        &["tooth brush", "brush", "manual toothbrush"],
        0.5,
        vec![
            part(
                "handle",
                &["grip", "toothbrush handle", "stem"],
                0.014,
                vec![cuboid(
                    [hl / 2.0, 0.007, ht / 2.0],
                    [-hl / 2.0, 0.0, ht / 2.0],
                    UnitQuaternion::identity(),
                )],
            ),
            part(
                "head",
                &["bristles", "brush head", "bristle head"],
                0.004,
                vec![
                    cuboid(
                        [0.015, 0.006, 0.003],
                        [0.015, 0.0, 0.003],
                        UnitQuaternion::identity(),
                    ),
                    cuboid(
                        [0.012, 0.005, 0.005],
                        [0.016, 0.0, 0.011],
                        UnitQuaternion::identity(),
                    ),
                ],
            ),
        ],
    )
}

/// 500 ml PET bottle, 66 mm × 185 mm, 30 mm cap; 300 ml of water in it (0.32 kg).
fn bottle(d: &mut Draw) -> ObjectFile {
    let r = d.p("body_radius", 0.03, 0.033, 0.036);
    let h = d.p("shoulder_height", 0.13, 0.15, 0.17);
    let fill = d.p("water_kg", 0.1, 0.3, 0.45);
    // PCO-1881 finish: a 25 mm neck under a 30 mm cap; the shoulder ends 8 mm below the cap.
    let neck = h + 0.04;
    object(
        "bottle",
        "bottle",
        &["water bottle", "plastic bottle", "drink bottle"],
        0.5,
        vec![
            part(
                "body",
                &["bottle body", "label", "container"],
                0.02 + fill,
                vec![lathe(
                    &[[r, 0.0], [r, h], [0.0125, neck - 0.008], [0.0125, neck]],
                    None,
                    at([0.0; 3]),
                )],
            ),
            part(
                "cap",
                &["lid", "bottle cap", "screw cap"],
                0.003,
                vec![cyl(0.015, 0.0, 0.0, neck, neck + 0.02)],
            ),
        ],
    )
}

/// Glass saucepan lid, 200 mm, with a 32 mm knob on a short stem.
fn pot_lid(d: &mut Draw) -> ObjectFile {
    let r = d.p("lid_radius", 0.08, 0.1, 0.12);
    let kr = d.p("knob_radius", 0.013, 0.016, 0.02);
    let kh = d.p("knob_height", 0.022, 0.026, 0.03);
    object(
        "pot_lid",
        "pot lid",
        &["lid", "saucepan lid", "cover"],
        0.6,
        vec![
            part(
                "lid",
                &["cover", "glass", "rim"],
                0.45 * (r / 0.1).powi(2),
                vec![cyl(r, 0.0, 0.0, 0.0, 0.008)],
            ),
            part(
                "knob",
                &["handle", "top knob", "grip"],
                0.03,
                vec![
                    cyl(0.008, 0.0, 0.0, 0.008, 0.013),
                    cyl(kr, 0.0, 0.0, 0.013, 0.013 + kh),
                ],
            ),
        ],
    )
}

/// 18 V cordless drill lying on its side: 36 × 44 mm grip between the battery and the motor housing
/// with its chuck; 1.3 kg.
fn power_drill(d: &mut Draw) -> ObjectFile {
    let gw = d.p("grip_thickness", 0.032, 0.036, 0.042);
    let gh = d.p("grip_height", 0.08, 0.09, 0.1);
    let battery = d.p("battery_kg", 0.3, 0.45, 0.65);
    let bz = 0.06;
    let axis_z = bz + gh + 0.028;
    let mut drill = object(
        "power_drill",
        "drill",
        &["drill", "cordless drill", "drill driver"],
        0.6,
        vec![
            part(
                "battery",
                &["battery pack", "base", "pack"],
                battery,
                vec![cuboid(
                    [0.045, 0.04, bz / 2.0],
                    [0.0, 0.0, bz / 2.0],
                    UnitQuaternion::identity(),
                )],
            ),
            part(
                "handle",
                &["grip", "pistol grip", "drill handle"],
                0.2,
                vec![cuboid(
                    [gw / 2.0, 0.022, gh / 2.0 + 0.005],
                    [-0.01, 0.0, bz + gh / 2.0],
                    UnitQuaternion::identity(),
                )],
            ),
            part(
                "body",
                &["motor housing", "housing", "drill body"],
                0.5,
                vec![lathe(
                    &[[0.03, 0.0], [0.032, 0.1], [0.026, 0.14]],
                    None,
                    along_x([-0.07, 0.0, axis_z], 0.0),
                )],
            ),
            part(
                "chuck",
                &["drill chuck", "bit holder", "nose"],
                0.15,
                vec![lathe(
                    &[[0.02, 0.0], [0.02, 0.035], [0.012, 0.05]],
                    None,
                    along_x([0.07, 0.0, axis_z], 0.0),
                )],
            ),
        ],
    );
    // On its side, as drills are left on a bench: from the wrist camera, the grip of a drill standing
    // on its battery is hidden under the motor housing.
    drill.rest_rpy = [std::f64::consts::FRAC_PI_2, 0.0, 0.0];
    drill
}

/// Small plastic pail, 150 mm top, 140 mm deep, 7 mm wire bail with a 25 mm grip; 0.3 kg.
fn bucket(d: &mut Draw) -> ObjectFile {
    let r = d.p("top_radius", 0.07, 0.08, 0.09);
    let h = d.p("depth", 0.12, 0.14, 0.15);
    let pivot = h - 0.015;
    let bail = arc_xz([0.0, 0.0, pivot], r + 0.004, 0.0, std::f64::consts::PI, 12);
    let top = pivot + r + 0.004;
    object(
        "bucket",
        "bucket",
        &["pail", "plastic bucket", "bucket with handle"],
        0.6,
        vec![
            part(
                "body",
                &["pail body", "container", "tub"],
                0.25,
                vec![lathe(
                    &[[r - 0.015, 0.0], [r - 0.015, 0.004], [r, h]],
                    None,
                    at([0.0; 3]),
                )],
            ),
            part(
                "handle",
                &["bail", "grip", "bucket handle"],
                0.04,
                vec![
                    tube(bail, 0.0035),
                    tube(
                        vec![[-0.04, 0.0, top - 0.006], [0.04, 0.0, top - 0.006]],
                        0.0125,
                    ),
                ],
            ),
        ],
    )
}

/// Folded compact umbrella lying: 8-panel folded canopy 48 mm across, 32 mm octagonal grip; 0.3 kg.
fn umbrella(d: &mut Draw) -> ObjectFile {
    let cr = d.p("canopy_radius", 0.022, 0.025, 0.028);
    let cl = d.p("canopy_length", 0.2, 0.22, 0.25);
    let gr = d.p("grip_radius", 0.014, 0.016, 0.018);
    let oct = (std::f64::consts::PI / 8.0).cos();
    let zc = cr * oct;
    let flat_down = std::f64::consts::PI / 8.0;
    object(
        "umbrella",
        "umbrella",
        &["compact umbrella", "folding umbrella", "brolly"],
        0.6,
        vec![
            part(
                "canopy",
                &["folded canopy", "cover", "fabric"],
                0.22,
                vec![lathe(
                    &[[cr * 0.8, 0.0], [cr, 0.02], [cr, cl - 0.03], [cr * 0.5, cl]],
                    Some(8),
                    along_x([0.0, 0.0, zc], flat_down),
                )],
            ),
            part(
                "handle",
                &["grip", "handgrip", "umbrella handle"],
                0.08,
                vec![lathe(
                    &[[gr * 0.8, 0.0], [gr, 0.01], [gr, 0.09]],
                    Some(8),
                    along_x([-0.09, 0.0, zc], flat_down),
                )],
            ),
        ],
    )
}

/// Small wicker basket, 200 × 140 × 100 mm, arched handle end to end; 0.36 kg.
fn basket(d: &mut Draw) -> ObjectFile {
    let hx = d.p("half_length", 0.085, 0.1, 0.115);
    let hz = d.p("depth", 0.08, 0.1, 0.11);
    let hr = d.p("handle_section_radius", 0.007, 0.009, 0.011);
    let arch = arc_xz([0.0, 0.0, hz], hx - 0.01, 0.0, std::f64::consts::PI, 12);
    object(
        "basket",
        "basket",
        &["wicker basket", "picnic basket", "hamper"],
        0.6,
        vec![
            part(
                "body",
                &["container", "basket body", "weave"],
                0.3,
                vec![cuboid(
                    [hx, 0.07, hz / 2.0],
                    [0.0, 0.0, hz / 2.0],
                    UnitQuaternion::identity(),
                )],
            ),
            part(
                "handle",
                &["grip", "arched handle", "basket handle"],
                0.06,
                vec![tube(arch, hr)],
            ),
        ],
    )
}

/// 1.5 l plastic watering can: 140 mm body 150 mm tall, top handle, long spout with rose; 0.3 kg.
fn watering_can(d: &mut Draw) -> ObjectFile {
    let r = d.p("body_radius", 0.06, 0.07, 0.08);
    let h = d.p("height", 0.13, 0.15, 0.17);
    let sl = d.p("spout_reach", 0.11, 0.14, 0.17);
    object(
        "watering_can",
        "watering can",
        &["watering pot", "sprinkling can", "can"],
        0.6,
        vec![
            part(
                "body",
                &["tank", "container", "reservoir"],
                0.2,
                vec![cyl(r, 0.0, 0.0, 0.0, h)],
            ),
            part(
                "handle",
                &["grip", "top handle", "carrying handle"],
                0.05,
                vec![tube(
                    vec![
                        [-r + 0.015, 0.0, h - 0.01],
                        [-r * 0.5, 0.0, h + 0.045],
                        [r * 0.3, 0.0, h + 0.045],
                        [r * 0.6, 0.0, h - 0.01],
                    ],
                    0.011,
                )],
            ),
            part(
                "spout",
                &["nozzle", "rose", "pouring spout"],
                0.05,
                vec![
                    tube(vec![[r - 0.01, 0.0, 0.03], [r + sl, 0.0, h - 0.01]], 0.01),
                    cyl(0.022, r + sl, 0.0, h - 0.015, h + 0.005),
                ],
            ),
        ],
    )
}

/// Flashlight lying: 26 mm aluminium barrel 120 mm long, 40 mm hexagonal anti-roll head; 0.2 kg.
fn flashlight(d: &mut Draw) -> ObjectFile {
    let br = d.p("barrel_radius", 0.011, 0.013, 0.016);
    let bl = d.p("barrel_length", 0.1, 0.12, 0.15);
    let hr = d.p("head_radius", 0.018, 0.02, 0.024);
    let zc = hr * (std::f64::consts::PI / 6.0).cos();
    object(
        "flashlight",
        "flashlight",
        &["torch", "flash light", "electric torch"],
        0.5,
        vec![
            part(
                "body",
                &["barrel", "tube", "grip"],
                0.14,
                vec![lathe(
                    &[[br, 0.0], [br, bl]],
                    None,
                    along_x([-bl, 0.0, zc], 0.0),
                )],
            ),
            part(
                "head",
                &["bezel", "lamp head", "lens"],
                0.06,
                vec![lathe(
                    &[[br, 0.0], [hr, 0.015], [hr, 0.04]],
                    Some(6),
                    along_x([0.0, 0.0, zc], std::f64::consts::PI / 6.0),
                )],
            ),
        ],
    )
}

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
