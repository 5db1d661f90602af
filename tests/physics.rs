//! Each engine as a grasp simulator: things at rest stay at rest, things dropped land where they should.
//! The same checks and tolerances run on rapier and, with the (default) `mujoco` feature, on MuJoCo.

mod common;

use nalgebra::{Translation3, UnitQuaternion};
use partgrasp::model::scene::{ObjectSpec, Scene};
use partgrasp::stage::physics::{EngineKind, PhysicsSettings};

/// Object pose after `settle` seconds and after `settle + seconds`, with the robot holding its home pose.
fn simulate(
    engine: EngineKind,
    scene: &Scene,
    settle: f64,
    seconds: f64,
) -> (nalgebra::Isometry3<f64>, nalgebra::Isometry3<f64>) {
    let layout = &scene.layout;
    let rig = common::panda_rig(layout);
    let robot = &rig.robot;
    let mut engine = engine
        .build(scene, robot, &robot.home, &PhysicsSettings::default())
        .unwrap();
    let dt = engine.dt();
    for _ in 0..(settle / dt).round() as usize {
        engine.step().unwrap();
    }
    let start = engine.object_pose();
    for _ in 0..(seconds / dt).round() as usize {
        engine.step().unwrap();
    }
    (start, engine.object_pose())
}

fn box_dropped_on_table_comes_to_rest_at_its_half_height(engine: EngineKind) {
    let dir = tempfile::tempdir().unwrap();
    let path = common::write(
        dir.path(),
        "box.toml",
        r#"name = "box"
category = "box"
friction = 0.6
[[parts]]
name = "box"
mass = 0.2
shapes = [{ type = "box", half_extents = [0.03, 0.02, 0.025] }]
"#,
    );
    let object = ObjectSpec::load(&path).unwrap();
    let layout = common::layout();
    let top = layout.table.top_height;
    let scene = Scene {
        world_from_object: nalgebra::Isometry3::from_parts(
            Translation3::new(0.5, 0.0, top + 0.025 + 0.05),
            UnitQuaternion::identity(),
        ),
        layout,
        object,
    };
    let (_, end) = simulate(engine, &scene, 0.0, 2.0);
    let z = end.translation.z;
    assert!(
        (z - (top + 0.025)).abs() < 1e-3,
        "box centre at {z}, expected {}",
        top + 0.025
    );
    assert!(
        end.rotation.angle() < 0.01,
        "box tipped by {} rad",
        end.rotation.angle()
    );
}

fn objects_left_on_the_table_do_not_drift(engine: EngineKind) {
    let layout = common::layout();
    for name in ["mug", "hammer", "pot_lid"] {
        let object = common::object(name);
        let scene = Scene::place(&layout, &object, 3);
        // Settle from the 0.5 mm spawn gap (as an episode does), then watch for creep.
        let (start, end) = simulate(engine, &scene, 0.5, 2.0);
        let drift = (end.translation.vector - start.translation.vector).norm();
        let turn = (start.rotation.inverse() * end.rotation).angle();
        println!(
            "{}: {name}: drift {:.4} mm, rotation {:.5} rad over 2 s",
            engine.name(),
            drift * 1e3,
            turn
        );
        assert!(drift < 1e-3, "{name} drifted {drift} m in 2 s");
        assert!(turn < 0.01, "{name} turned {turn} rad in 2 s");
    }
}

#[test]
fn rapier_box_dropped_on_table_comes_to_rest_at_its_half_height() {
    box_dropped_on_table_comes_to_rest_at_its_half_height(EngineKind::Rapier);
}

#[test]
fn rapier_objects_left_on_the_table_do_not_drift() {
    objects_left_on_the_table_do_not_drift(EngineKind::Rapier);
}

#[cfg(feature = "mujoco")]
#[test]
fn mujoco_box_dropped_on_table_comes_to_rest_at_its_half_height() {
    box_dropped_on_table_comes_to_rest_at_its_half_height(EngineKind::Mujoco);
}

#[cfg(feature = "mujoco")]
#[test]
fn mujoco_objects_left_on_the_table_do_not_drift() {
    objects_left_on_the_table_do_not_drift(EngineKind::Mujoco);
}
