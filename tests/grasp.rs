//! The antipodal generator on synthetic clouds: it finds the obvious pinch, and never proposes a grasp
//! whose fingers would go through other observed points or the table.

mod common;

use nalgebra::{Point3, Vector3};
use partgrasp::stage::grasp::{
    AntipodalGenerator, AntipodalSettings, GraspGenerator, GraspRequest, GripperModel,
};
use partgrasp::stage::segment::PartMask;
use partgrasp::stage::sensor::PointCloud;

const TABLE: f64 = 0.75;

/// Upper half of a cylinder of `radius` along x, resting on the table, sampled every ~2.5 mm.
fn lying_cylinder(radius: f64, length: f64) -> Vec<Point3<f64>> {
    let mut pts = Vec::new();
    let n_around = ((std::f64::consts::PI * radius) / 0.0025).ceil() as usize;
    let n_along = (length / 0.0025) as usize;
    for i in 0..=n_along {
        let x = 0.5 - length / 2.0 + i as f64 * 0.0025;
        for k in 0..=n_around {
            let a = std::f64::consts::PI * k as f64 / n_around as f64; // 0..π: the visible upper half
            pts.push(Point3::new(
                x,
                radius * a.cos(),
                TABLE + radius + radius * a.sin(),
            ));
        }
    }
    pts
}

fn generator() -> AntipodalGenerator {
    let rig = common::panda_rig(&common::layout());
    AntipodalGenerator::new(
        GripperModel::from_robot(&rig.robot).expect("a parallel jaw"),
        AntipodalSettings::default(),
    )
}

fn generate(
    points: Vec<Point3<f64>>,
    mask: Vec<bool>,
) -> Vec<partgrasp::stage::grasp::GraspCandidate> {
    let cloud = PointCloud { points };
    let mask = PartMask { mask };
    generator().propose(&GraspRequest {
        cloud: &cloud,
        mask: &mask,
        viewpoint: Point3::new(0.5, 0.0, TABLE + 0.5),
        table_height: TABLE,
        view: None,
        seed: 1,
    })
}

#[test]
fn gripper_model_pads_open_to_the_commanded_width() {
    let g = generator().gripper;
    assert_eq!(g.fingers.len(), 2);
    for f in &g.fingers {
        assert_eq!(f.pads.len(), 1);
        let (a, b) = (
            f.pads[0].min.dot(&f.opening_direction),
            f.pads[0].max.dot(&f.opening_direction),
        );
        let inner = a.min(b);
        assert!(
            inner.abs() < 1e-6,
            "pad inner face at {inner} from the centre plane at zero opening"
        );
        // Pads straddle the TCP along the approach.
        assert!(f.pads[0].min.z < 0.0 && f.pads[0].max.z > 0.0);
    }
}

#[test]
fn pinches_a_lying_handle_across_its_axis_from_above() {
    let pts = lying_cylinder(0.014, 0.2);
    let n = pts.len();
    let grasps = generate(pts, vec![true; n]);
    assert!(!grasps.is_empty());
    let best = &grasps[0];
    let r = best.world_from_tcp.rotation;
    let closing = r * Vector3::y();
    let approach = r * Vector3::z();
    assert!(
        closing.x.abs() < 0.2,
        "closing axis {closing:?} should cross the handle"
    );
    assert!(
        approach.z < -0.7,
        "approach {approach:?} should come from above"
    );
    let t = best.world_from_tcp.translation.vector;
    let off_axis = ((t.y).powi(2) + (t.z - (TABLE + 0.014)).powi(2)).sqrt();
    assert!(off_axis < 0.015, "TCP {off_axis} m from the handle axis");
    assert!(best.width <= 0.08 && best.width > 0.028);
}

#[test]
fn no_grasp_when_unmasked_walls_leave_no_room_for_the_fingers() {
    // The same handle in a tight channel: walls of other points 5 mm beside it on both sides.
    let mut pts = lying_cylinder(0.014, 0.2);
    let n_part = pts.len();
    for i in 0..80 {
        for k in 0..20 {
            for side in [-1.0, 1.0] {
                pts.push(Point3::new(
                    0.4 + i as f64 * 0.0025,
                    side * 0.019,
                    TABLE + 0.004 + k as f64 * 0.0025,
                ));
            }
        }
    }
    let mask = (0..pts.len()).map(|i| i < n_part).collect();
    let grasps = generate(pts, mask);
    assert!(
        grasps.is_empty(),
        "{} grasps put a finger into the walls",
        grasps.len()
    );
}

#[test]
fn no_grasp_that_puts_fingers_through_the_table() {
    // A 12 mm rod: graspable when held 3 cm above the table, but lying on the table, pads centred on it
    // would need the fingertips below the table top.
    let raised: Vec<Point3<f64>> = lying_cylinder(0.006, 0.15)
        .into_iter()
        .map(|p| p + Vector3::z() * 0.03)
        .collect();
    let n = raised.len();
    assert!(
        !generate(raised, vec![true; n]).is_empty(),
        "a raised rod is graspable"
    );
    let lying = lying_cylinder(0.006, 0.15);
    let n = lying.len();
    for g in generate(lying, vec![true; n]) {
        let tcp_z = g.world_from_tcp.translation.z;
        let approach = g.world_from_tcp.rotation * Vector3::z();
        // Fingertips reach ~9 mm past the TCP along the approach.
        assert!(
            tcp_z + 0.009 * approach.z > TABLE,
            "grasp at z {tcp_z} reaches through the table"
        );
    }
}

/// A standing knob seen from one side, as single-view D415 depth returns it: the top and the part of the
/// side facing the camera, nothing of its flanks or far side. No two-sided antipodal pair exists; the one-sided fallback closes
/// level across the knob, centred on it, and only that fallback finds a grasp.
#[test]
fn one_sided_pairs_grasp_a_knob_whose_far_side_is_unseen() {
    let (r, h, cx) = (0.015, 0.025, 0.5);
    let mut pts = Vec::new();
    // Top disc.
    let steps = (r / 0.0025) as i32;
    for i in -steps..=steps {
        for j in -steps..=steps {
            let (x, y) = (i as f64 * 0.0025, j as f64 * 0.0025);
            if x * x + y * y <= r * r {
                pts.push(Point3::new(cx + x, y, TABLE + h));
            }
        }
    }
    // The side facing the camera (±43° about −x; the grazing flanks and the far side are holes).
    for k in 0..=12 {
        let a = std::f64::consts::PI - 0.75 + 1.5 * k as f64 / 12.0;
        for z in 1..10 {
            pts.push(Point3::new(
                cx + r * a.cos(),
                r * a.sin(),
                TABLE + z as f64 * 0.0025,
            ));
        }
    }
    let n = pts.len();
    let cloud = PointCloud { points: pts };
    let mask = PartMask {
        mask: vec![true; n],
    };
    let request = GraspRequest {
        cloud: &cloud,
        mask: &mask,
        viewpoint: Point3::new(0.1, 0.0, TABLE + 0.4),
        table_height: TABLE,
        view: None,
        seed: 3,
    };
    let rig = common::panda_rig(&common::layout());
    let make = |one_sided| {
        AntipodalGenerator::new(
            GripperModel::from_robot(&rig.robot).expect("a parallel jaw"),
            AntipodalSettings {
                one_sided,
                ..Default::default()
            },
        )
    };
    assert!(
        make(false).generate(&request).unwrap().is_empty(),
        "the two-sided sampler should find no pair on a half-seen knob"
    );
    let grasps = make(true).generate(&request).unwrap();
    assert!(!grasps.is_empty());
    let best = &grasps[0];
    let closing = best.world_from_tcp.rotation * Vector3::y();
    assert!(closing.z.abs() < 0.2, "closing axis not level: {closing:?}");
    let tcp = best.world_from_tcp.translation.vector;
    let off = ((tcp.x - cx).powi(2) + tcp.y.powi(2)).sqrt();
    assert!(off < 0.01, "grasp centre {off} m off the knob axis");
    assert!(
        best.width >= 2.0 * r && best.width <= 0.08,
        "width {}",
        best.width
    );
}
