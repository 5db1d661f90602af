//! The MuJoCo scene compiler writes the same scene rapier builds: checked on every machine, with or
//! without the `mujoco` feature (which only adds the engine that loads the MJCF).

mod common;

use partgrasp::model::robot::JointKind;
use partgrasp::model::scene::Scene;
use partgrasp::stage::physics::mjcf;
use partgrasp::stage::physics::{EngineKind, PhysicsSettings};

#[test]
fn every_library_object_compiles_to_one_geom_per_shape_with_its_own_table_pair() {
    let layout = common::layout();
    let rig = common::panda_rig(&layout);
    let robot = &rig.robot;
    let movable = robot
        .model
        .joints
        .iter()
        .filter(|j| j.kind != JointKind::Fixed)
        .count();
    let mimics = robot
        .model
        .joints
        .iter()
        .filter(|j| j.mimic.is_some())
        .count();
    assert!(mimics >= 1, "the Franka's second finger mimics the first");
    let mut compiled = 0;
    for object in common::library_objects() {
        let scene = Scene::place(&layout, &object, 7);
        let m = mjcf::compile(&scene, robot, &PhysicsSettings::default()).unwrap();
        let shapes: usize = object.parts.iter().map(|p| p.shapes.len()).sum();
        let part_geoms: Vec<_> = m
            .geoms
            .iter()
            .filter(|(_, o)| matches!(o, mjcf::GeomOwner::Object { .. }))
            .collect();
        assert_eq!(part_geoms.len(), shapes, "{}", object.name);
        assert_eq!(m.xml.matches("<geom name=\"part").count(), shapes);
        assert_eq!(m.xml.matches("<pair ").count(), shapes, "{}", object.name);
        // Every part is reachable from its geoms, so every contact names its part.
        for p in 0..object.parts.len() {
            assert!(part_geoms
                .iter()
                .any(|(_, o)| *o == mjcf::GeomOwner::Object { part: p }));
        }
        assert_eq!(m.actuators.len(), movable);
        assert_eq!(m.xml.matches("<position ").count(), movable);
        assert_eq!(m.xml.matches("<joint joint1=").count(), mimics);
        assert_eq!(m.link_bodies.len(), robot.model.links.len());
        assert!(
            m.xml.contains("cone=\"elliptic\"") && m.xml.contains("integrator=\"implicitfast\"")
        );
        // The object's mass is the sum of its parts, as rapier integrates it.
        let mass: f64 = object.parts.iter().map(|p| p.mass).sum();
        let written = m
            .xml
            .split("<body name=\"object\"")
            .nth(1)
            .and_then(|b| b.split("mass=\"").nth(1))
            .and_then(|v| v.split('"').next())
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap();
        assert!(
            (written - mass).abs() < 1e-4 * mass,
            "{}: {written} vs {mass}",
            object.name
        );
        compiled += 1;
    }
    assert_eq!(compiled, 20);
}

#[cfg(not(feature = "mujoco"))]
#[test]
fn mujoco_without_the_feature_is_a_clear_error() {
    let layout = common::layout();
    let rig = common::panda_rig(&layout);
    let scene = Scene::place(&layout, &common::object("mug"), 1);
    let err = EngineKind::Mujoco
        .build(
            &scene,
            &rig.robot,
            &rig.robot.home,
            &PhysicsSettings::default(),
        )
        .err()
        .expect("no MuJoCo in this build");
    assert!(err.to_string().contains("--engine rapier"), "{err}");
    let out = common::partgrasp()
        .args([
            "run",
            "scenarios/smoke.toml",
            "--engine",
            "both",
            "--quiet",
            "--out",
        ])
        .arg(tempfile::tempdir().unwrap().path().join("run"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("this build has no MuJoCo"), "{stderr}");
}

/// The shipped scenarios name MuJoCo; a rapier-only build refuses them up front (a run error, exit
/// non-zero, no episode scored) and says how to get MuJoCo or run on rapier.
#[cfg(not(feature = "mujoco"))]
#[test]
fn a_scenario_on_mujoco_in_a_rapier_only_build_is_a_run_error() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let out = common::partgrasp()
        .args(["run", "scenarios/smoke.toml", "--quiet", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("smoke.toml"), "{stderr}");
    assert!(stderr.contains("--engine rapier"), "{stderr}");
    assert!(!run.join("episodes.jsonl").exists());
    // ... and runs on rapier when asked.
    let out = common::partgrasp()
        .args([
            "run",
            "scenarios/smoke.toml",
            "--engine",
            "rapier",
            "--only",
            "mug",
            "--quiet",
            "--out",
        ])
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn the_engine_kind_round_trips_through_scenario_files() {
    for (text, kind) in [
        ("rapier", EngineKind::Rapier),
        ("mujoco", EngineKind::Mujoco),
    ] {
        let parsed: EngineKind = serde_json::from_value(serde_json::json!(text)).unwrap();
        assert_eq!(parsed, kind);
        assert_eq!(kind.name(), text);
    }
}

#[test]
fn the_mjcf_command_writes_an_episodes_scene() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::write_mjcf(dir.path(), "hammer");
    let xml = std::fs::read_to_string(&out).unwrap();
    assert!(xml.starts_with("<mujoco model=\"partgrasp\">"));
    let hammer = common::object("hammer");
    let shapes: usize = hammer.parts.iter().map(|p| p.shapes.len()).sum();
    assert_eq!(xml.matches("<geom name=\"part").count(), shapes);
    let missing = common::partgrasp()
        .args([
            "mjcf",
            "scenarios/smoke.toml",
            "--episode",
            "no-such-episode",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no-such-episode"));
}

/// `--only …-mujoco` on an `--engine both` run: the MuJoCo episode executes its rapier leader's plan,
/// so the leader must stay in the run (before, the follower was silently never run).
#[test]
fn only_keeps_the_leader_of_a_kept_follower() {
    let mut scenario =
        partgrasp::run::scenario::Scenario::load(&common::root().join("scenarios/smoke.toml"))
            .unwrap();
    scenario.run_on_both_engines();
    scenario.retain_matching("mug-handle-franka_panda-part_of_object-p0-mujoco");
    let ids: Vec<&str> = scenario
        .specs
        .iter()
        .map(|s| s.episode_id.as_str())
        .collect();
    assert_eq!(
        ids,
        [
            "mug-handle-franka_panda-part_of_object-p0-rapier",
            "mug-handle-franka_panda-part_of_object-p0-mujoco"
        ]
    );
    // A plain filter still keeps exactly the matching episodes.
    scenario.retain_matching("-rapier");
    assert_eq!(scenario.specs.len(), 1);
}
