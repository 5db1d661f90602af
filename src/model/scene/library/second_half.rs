//! The category generators in the catalog's second half: toothbrush, bottle, pot lid, power drill,
//! bucket, umbrella, basket, watering can, flashlight (split from `library.rs` for size only).

use super::*;

/// Manual toothbrush lying on its back: 150 mm handle 14 × 16 mm, head with bristles; 18 g.
pub(super) fn toothbrush(d: &mut Draw) -> ObjectFile {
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
pub(super) fn bottle(d: &mut Draw) -> ObjectFile {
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
pub(super) fn pot_lid(d: &mut Draw) -> ObjectFile {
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
pub(super) fn power_drill(d: &mut Draw) -> ObjectFile {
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
pub(super) fn bucket(d: &mut Draw) -> ObjectFile {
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
pub(super) fn umbrella(d: &mut Draw) -> ObjectFile {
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
pub(super) fn basket(d: &mut Draw) -> ObjectFile {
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
pub(super) fn watering_can(d: &mut Draw) -> ObjectFile {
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
pub(super) fn flashlight(d: &mut Draw) -> ObjectFile {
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
