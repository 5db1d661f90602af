//! Physics that tells the truth: every validation scene matches its closed-form prediction on rapier,
//! the checks fail where the physics is wrong (rapier's default contact softness), and the per-episode
//! invariants turn such an episode into `sim_fault` instead of a success.

mod common;

use nalgebra::Vector3;
use parry3d::shape::SharedShape;
use partgrasp::episode::EpisodeSettings;
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::physics::{EngineKind, PhysicsInvariants, PhysicsSettings};
use partgrasp::stage::score::FailureReason;
use partgrasp::tools::validate_physics::{self as validate, box_object, Bench};

fn bench_with<'a>(
    settings: PhysicsSettings,
    robot: &'a partgrasp::model::robot::Robot,
    layout: &'a partgrasp::model::scene::Layout,
) -> Bench<'a> {
    Bench {
        engine: EngineKind::Rapier,
        settings,
        robot,
        layout,
    }
}

/// rapier's own defaults for contact softness (30 Hz, damping ratio 10), as measured in
/// dependencies.md: a pad sank ~25 mm and the grip halved while lifts still "passed".
fn rapier_default_softness() -> PhysicsSettings {
    PhysicsSettings {
        contact_natural_frequency: 30.0,
        contact_damping_ratio: 10.0,
        ..PhysicsSettings::default()
    }
}

#[test]
fn every_validation_scene_matches_its_prediction() {
    let layout = common::layout();
    let robot = common::panda_rig(&layout).robot;
    let objects: Vec<_> = ["mug", "hammer", "pot_lid"]
        .iter()
        .map(|n| common::object(n))
        .collect();
    let checks = bench_with(PhysicsSettings::default(), &robot, &layout)
        .all(&objects)
        .unwrap();
    common::assert_every_validation_scene_passes(&checks);
}

#[test]
fn contact_stiffness_check_fails_with_rapier_default_softness() {
    let layout = common::layout();
    let robot = common::panda_rig(&layout).robot;
    let checks = bench_with(rapier_default_softness(), &robot, &layout)
        .contact_stiffness()
        .unwrap();
    print!("{}", validate::table(&checks));
    assert!(
        checks.iter().any(|c| !c.pass),
        "the stiffness check must catch soft contacts"
    );
}

/// rapier softens contacts with fixed bodies separately (60 Hz / 10 by default, kept: see
/// `PhysicsSettings::fixed_contact_natural_frequency`); the Shadow Hand's fingers press thin handles
/// 8–11 mm into that table on grasp20. The table-stiffness scene catches that softness and passes
/// with the stiff table a scenario can choose.
#[test]
fn table_stiffness_check_catches_the_soft_table_and_passes_a_stiff_one() {
    let layout = common::layout();
    let robot = common::panda_rig(&layout).robot;
    let soft = PhysicsSettings::default();
    assert_eq!(
        (
            soft.fixed_contact_natural_frequency,
            soft.fixed_contact_damping_ratio
        ),
        (60.0, 10.0)
    );
    let check = bench_with(soft, &robot, &layout).table_stiffness().unwrap();
    print!("{}", validate::table(std::slice::from_ref(&check)));
    assert!(
        !check.pass,
        "the table-stiffness check must catch a soft table: {check:?}"
    );
    let stiff = PhysicsSettings {
        fixed_contact_natural_frequency: 200.0,
        fixed_contact_damping_ratio: 3.0,
        ..PhysicsSettings::default()
    };
    let held = bench_with(stiff, &robot, &layout)
        .table_stiffness()
        .unwrap();
    assert!(held.pass, "{held:?}");
}

#[test]
fn stale_manifold_impulses_do_not_inflate_grip_force() {
    // Tracked manifold points that are not solver contacts keep last step's impulse: summing them
    // read a 70 N grip on a 28 mm round handle as 97 N.
    let layout = common::layout();
    let robot = common::panda_rig(&layout).robot;
    let bench = bench_with(PhysicsSettings::default(), &robot, &layout);
    for radius in [0.014f32, 0.008] {
        let mut handle = box_object("handle", Vector3::new(0.01, 0.01, 0.01), 0.3, 0.6);
        handle.parts[0].shapes[0].1 = SharedShape::capsule_x(0.1, radius);
        let trace = bench.grip(handle, 2.0 * radius as f64, 70.0, 1.0).unwrap();
        assert!(
            (trace.mean_force - 70.0).abs() < 3.5 && trace.peak_force < 77.0,
            "radius {radius}: grip read {:.1} N (peak {:.1}) for 70 N commanded",
            trace.mean_force,
            trace.peak_force
        );
        assert!(trace.max_penetration < 0.001);
    }
}

#[test]
fn coupled_fingers_keep_a_squeezed_box_centred() {
    // Two independently force-limited fingers let a box drift 10 mm along the closing axis in 2 s;
    // the mimic coupling holds it.
    let layout = common::layout();
    let robot = common::panda_rig(&layout).robot;
    let trace = bench_with(PhysicsSettings::default(), &robot, &layout)
        .grip_box(10.0, 0.3, 0.2, 2.0)
        .unwrap();
    assert!(
        trace.max_slip < 0.002,
        "box moved {:.2} mm in the hand",
        trace.max_slip * 1e3
    );
}

#[test]
fn invariants_turn_a_soft_contact_episode_into_sim_fault() {
    let scenario = Scenario::load(&common::root().join("scenarios/smoke.toml")).unwrap();
    let mut spec = scenario
        .specs
        .iter()
        .find(|s| s.episode_id.starts_with("hammer") && s.placement == 0)
        .unwrap()
        .clone();
    // rapier's default contact softness is the trap this guards (dependencies.md).
    spec.engine = EngineKind::Rapier;
    let stiff = scenario.run_one(&spec).unwrap();
    assert!(stiff.success, "the reference episode succeeds: {stiff:?}");
    let bounds = EpisodeSettings::default().invariants;
    assert!(stiff.invariants.violations(&bounds).is_empty());

    let mut soft = scenario;
    soft.settings.physics = rapier_default_softness();
    let rec = soft.run_one(&spec).unwrap();
    println!("{:?}", rec.invariants);
    assert_eq!(rec.failure, Some(FailureReason::SimFault), "{rec:?}");
    assert!(!rec.success);
    assert!(
        rec.failure_detail
            .as_deref()
            .is_some_and(|d| d.contains("penetration")),
        "{:?}",
        rec.failure_detail
    );
}

#[test]
fn violations_name_each_crossed_bound() {
    let bounds = EpisodeSettings::default().invariants;
    let fine = PhysicsInvariants {
        max_penetration_m: 0.0005,
        grip_force_commanded_n: Some(70.0),
        grip_force_mean_n: Some(69.0),
        grip_force_peak_n: Some(71.0),
        max_tracking_error_rad: 0.002,
        max_hold_relative_speed_mps: Some(0.01),
        max_table_sink_m: Some(0.0003),
        ..Default::default()
    };
    assert!(fine.violations(&bounds).is_empty());
    let bad = PhysicsInvariants {
        max_penetration_m: 0.025,
        grip_force_mean_n: Some(35.0),
        max_tracking_error_rad: 0.3,
        max_hold_relative_speed_mps: Some(3.0),
        max_table_sink_m: Some(0.05),
        ..fine.clone()
    };
    let v = bad.violations(&bounds);
    assert_eq!(v.len(), 5, "{v:?}");
    assert!(v[4].contains("sank 50.0 mm into the table"), "{v:?}");
}

/// Regression: on grasp20 (oracle, MuJoCo) the Shadow Hand's approach drove its hand into a power
/// drill's handle and a pot lid's knob at 160-175 N; the UR5e's wrist joint fell 0.08-0.09 rad behind
/// its command against its torque limit, and the episodes were scored `sim_fault`. Physics did what it
/// should: the arm stalled against the object. That is a `collision`. A lag with the hand free of the
/// object (or touching it lightly) is still a sim fault.
#[test]
fn an_arm_stalled_against_the_object_is_a_collision_not_a_sim_fault() {
    let bounds = EpisodeSettings::default().invariants;
    let stalled = PhysicsInvariants {
        max_tracking_error_rad: 0.093,
        worst_tracking: Some("joint4 during approach".into()),
        worst_tracking_contact_n: Some(167.1),
        ..Default::default()
    };
    assert!(stalled.violations(&bounds).is_empty());
    let why = stalled.stall(&bounds).expect("a stall");
    assert!(
        why.contains("joint4 during approach") && why.contains("167 N"),
        "{why}"
    );
    for free in [Some(3.3), None] {
        let lagging = PhysicsInvariants {
            worst_tracking_contact_n: free,
            ..stalled.clone()
        };
        assert_eq!(lagging.violations(&bounds).len(), 1, "{free:?}");
        assert!(lagging.stall(&bounds).is_none(), "{free:?}");
    }
    let within = PhysicsInvariants {
        max_tracking_error_rad: 0.01,
        ..stalled.clone()
    };
    assert!(within.stall(&bounds).is_none() && within.violations(&bounds).is_empty());
}

/// Regression (issue 40): grasp20-parts' Franka closed onto a ladle bowl's rim until its fingers reached
/// their target; commanded 0.05 N, measured 0.1 N, the ratio 1.95 was scored `sim_fault` ("grip force
/// 0.1 N is 1.95× the commanded 0.0 N"). Fingers commanded next to nothing squeeze nothing to check.
#[test]
fn a_grip_commanded_at_next_to_nothing_is_not_a_sim_fault() {
    let bounds = EpisodeSettings::default().invariants;
    let settled = PhysicsInvariants {
        grip_force_commanded_n: Some(0.05),
        grip_force_mean_n: Some(0.0975),
        ..Default::default()
    };
    assert!(settled.violations(&bounds).is_empty());
    let weak = PhysicsInvariants {
        grip_force_commanded_n: Some(70.0),
        grip_force_mean_n: Some(46.7),
        ..Default::default()
    };
    assert_eq!(
        weak.violations(&bounds).len(),
        1,
        "a real grip below its band still is"
    );
}

/// Regression: MuJoCo dropped grasp20's bottle 51 m through the table while the hand closed on its cap,
/// and the episode was scored `slipped` (the grasped point "rose -50964.6 mm"). An object that sinks
/// into the table is a physics fault; records written before the sink was measured carry none.
#[test]
fn an_object_through_the_table_is_a_sim_fault_not_a_slip() {
    let bounds = EpisodeSettings::default().invariants;
    let through = PhysicsInvariants {
        max_table_sink_m: Some(50.889),
        ..Default::default()
    };
    let v = through.violations(&bounds);
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(v[0].contains("sank 50889.0 mm into the table"), "{v:?}");
    let old: PhysicsInvariants = serde_json::from_str(
        r#"{"max_penetration_m":0.0,"deepest_penetration":null,"grip_force_commanded_n":null,"grip_force_peak_n":null,"grip_force_mean_n":null,"max_tracking_error_rad":0.002,"max_hold_relative_speed_mps":null}"#,
    )
    .unwrap();
    assert_eq!(old.max_table_sink_m, None);
    assert!(old.violations(&bounds).is_empty());
}

/// Regression (issue 37): parry 0.31 gives a convex hull's contact feature as the first four vertices
/// of its face, so on rapier a mug body imported as one 256-gon prism stood on a 4° sliver of its rim
/// and crept 91 mm in 5 s (65-gon: 18 mm; 16-gon: 0.11 mm). `stage::physics::wide_faces` spans the
/// bearing face instead.
#[test]
fn a_hull_resting_on_a_many_sided_face_does_not_creep_on_rapier() {
    let layout = common::layout();
    let robot =
        partgrasp::model::robot::Robot::load(&common::root().join("robots/franka_panda")).unwrap();
    let bench = bench_with(PhysicsSettings::default(), &robot, &layout);
    for n in [16usize, 65, 256] {
        let points: Vec<String> = (0..n)
            .flat_map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                let (x, y) = (0.041 * a.cos(), 0.041 * a.sin());
                [
                    format!("[{x:.6}, {y:.6}, 0.0]"),
                    format!("[{x:.6}, {y:.6}, 0.095]"),
                ]
            })
            .collect();
        let text = format!(
            "name = \"prism{n}\"\ncategory = \"mug\"\nfriction = 0.5\n\n[[parts]]\nname = \"body\"\n\
             mass = 0.34\n\n[[parts.shapes]]\ntype = \"convex_hull\"\npoints = [{}]\n",
            points.join(", ")
        );
        let object = partgrasp::model::scene::ObjectSpec::from_toml(
            &text,
            std::path::Path::new("prism.toml"),
        )
        .unwrap();
        let check = bench.rest(&object).unwrap();
        eprintln!("{n}-gon: {} mm", check.measured);
        assert!(
            check.pass,
            "{n}-gon prism crept {} mm in 5 s",
            check.measured
        );
    }
}
