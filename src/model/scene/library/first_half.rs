//! The category generators in the catalog's first half: mug, teapot, kettle, saucepan, frying pan,
//! kitchen knife, scissors, hammer, screwdriver, spatula, ladle (split from `library.rs` for size only).

use super::*;

/// Ceramic mug: 82 mm × 95 mm, 16 mm round-section loop handle, 0.34 kg.
pub(super) fn mug(d: &mut Draw) -> ObjectFile {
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
pub(super) fn teapot(d: &mut Draw) -> ObjectFile {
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
pub(super) fn kettle(d: &mut Draw) -> ObjectFile {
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
pub(super) fn pan_with_handle(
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
pub(super) fn saucepan(d: &mut Draw) -> ObjectFile {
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
pub(super) fn frying_pan(d: &mut Draw) -> ObjectFile {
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
pub(super) fn kitchen_knife(d: &mut Draw) -> ObjectFile {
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
pub(super) fn scissors(d: &mut Draw) -> ObjectFile {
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
pub(super) fn hammer(d: &mut Draw) -> ObjectFile {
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
pub(super) fn screwdriver(d: &mut Draw) -> ObjectFile {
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
pub(super) fn spatula(d: &mut Draw) -> ObjectFile {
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
pub(super) fn ladle(d: &mut Draw) -> ObjectFile {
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
