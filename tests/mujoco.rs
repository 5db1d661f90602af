//! MuJoCo behind the same `PhysicsEngine` seam (feature `mujoco`, on by default; the build finds or
//! fetches the library): the validation scenes with rapier's tolerances, determinism, and `--engine both`.
#![cfg(feature = "mujoco")]

mod common;

use partgrasp::run::scenario::Scenario;
use partgrasp::stage::physics::{EngineKind, PhysicsSettings};
use partgrasp::tools::validate_physics::{self as validate, Bench};
use serde_json::Value;

fn bench<'a>(
    settings: PhysicsSettings,
    robot: &'a partgrasp::model::robot::Robot,
    layout: &'a partgrasp::model::scene::Layout,
) -> Bench<'a> {
    Bench {
        engine: EngineKind::Mujoco,
        settings,
        robot,
        layout,
    }
}

#[test]
fn every_validation_scene_matches_its_prediction_on_mujoco() {
    let layout = common::layout();
    let robot = common::panda_rig(&layout).robot;
    // Every library object for the rest check: MuJoCo runs the whole set in about a second.
    let objects = common::library_objects();
    assert_eq!(objects.len(), 20);
    let checks = bench(PhysicsSettings::default(), &robot, &layout)
        .all(&objects)
        .unwrap();
    common::assert_every_validation_scene_passes(&checks);
}

/// MuJoCo's default contact time constant (0.02 s) is soft for a 70 N pinch: the stiffness scene
/// must catch it, as it catches rapier's default softness.
#[test]
fn contact_stiffness_check_fails_with_mujoco_default_solref() {
    let layout = common::layout();
    let robot = common::panda_rig(&layout).robot;
    let mut settings = PhysicsSettings::default();
    settings.mujoco.contact_timeconst = 0.02;
    settings.mujoco.solimp = [0.9, 0.95, 0.001, 0.5, 2.0];
    let checks = bench(settings, &robot, &layout)
        .contact_stiffness()
        .unwrap();
    print!("{}", validate::table(&checks));
    assert!(
        checks.iter().any(|c| !c.pass),
        "the stiffness check must catch soft contacts"
    );
}

fn strip_wall_clock(v: &partgrasp::episode::EpisodeRecord) -> Value {
    let mut v = serde_json::to_value(v).unwrap();
    v.as_object_mut()
        .unwrap()
        .retain(|k, _| !k.ends_with("_ms"));
    v
}

fn run(scenario: &Scenario, threads: usize) -> Vec<Value> {
    let dir = tempfile::tempdir().unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| scenario.run(&dir.path().join("episodes.jsonl"), |_| {}))
        .unwrap()
        .iter()
        .map(strip_wall_clock)
        .collect()
}

#[test]
fn same_scenario_twice_gives_identical_mujoco_episodes() {
    let mut scenario = Scenario::load(&common::root().join("scenarios/smoke.toml")).unwrap();
    scenario.set_engine(EngineKind::Mujoco);
    scenario.specs.retain(|s| s.placement < 2);
    assert_eq!(scenario.specs.len(), 6);
    let one = run(&scenario, 1);
    let two = run(&scenario, 2);
    assert_eq!(one, two);
    assert!(one.iter().all(|r| r["engine"] == "mujoco"));
    // Real episodes: physics ran through the hold and most grasps held.
    assert!(one.iter().all(|r| r["sim_time_s"].as_f64().unwrap() > 5.0));
    let ok = one.iter().filter(|r| r["success"] == true).count();
    assert!(ok >= 4, "{ok}/6 succeeded on MuJoCo: {one:#?}");
}

#[test]
fn both_engines_execute_the_same_grasp_plan_and_report_agreement() {
    let mut scenario = Scenario::load(&common::root().join("scenarios/smoke.toml")).unwrap();
    scenario.specs.retain(|s| s.placement == 0);
    scenario.run_on_both_engines();
    assert_eq!(scenario.specs.len(), 6);
    let dir = tempfile::tempdir().unwrap();
    let records = scenario
        .run(&dir.path().join("episodes.jsonl"), |_| {})
        .unwrap();
    assert_eq!(records.len(), 6);
    for pair in records.chunks(2) {
        let (r, m) = (&pair[0], &pair[1]);
        assert_eq!(
            (r.engine, m.engine),
            (EngineKind::Rapier, EngineKind::Mujoco)
        );
        // The pair is linked by a field, not only by the ids' suffixes.
        assert_eq!(m.plan_from.as_deref(), Some(r.episode_id.as_str()));
        assert_eq!(r.plan_from, None);
        assert_eq!(
            r.episode_id.strip_suffix("-rapier"),
            m.episode_id.strip_suffix("-mujoco")
        );
        // The MuJoCo episode executed the rapier episode's plan and inherits its perception.
        assert_eq!(r.grasp_pose, m.grasp_pose);
        assert_eq!(r.grasp_rank, m.grasp_rank);
        assert_eq!(r.seg_iou, m.seg_iou);
        // ... but ran its own physics.
        assert_ne!(r.object_rise_m, m.object_rise_m);
    }
    let report = partgrasp::output::report::Report::new(&records);
    let agreement = report
        .agreement
        .clone()
        .expect("a both-engine run has an agreement table");
    assert_eq!(
        agreement.engines,
        ["rapier".to_string(), "mujoco".to_string()]
    );
    assert_eq!(agreement.pairs, 3);
    let disagreeing = records
        .chunks(2)
        .filter(|p| p[0].success != p[1].success)
        .count();
    assert_eq!(agreement.disagreements.len(), disagreeing);
    assert_eq!(agreement.agreeing, 3 - disagreeing);
    assert!(report.table().contains("agree on"));
    assert!(report.markdown().contains("## Engine agreement"));
}

/// What `partgrasp mjcf` writes is a model MuJoCo itself loads, with every body and actuator.
#[test]
fn the_written_mjcf_loads_in_mujoco() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::write_mjcf(dir.path(), "mug");
    let model = mujoco_rs::prelude::MjModel::from_xml(&out).expect("MuJoCo loads the file");
    let rig = common::panda_rig(&common::layout());
    // World, object and one body per robot link.
    assert_eq!(model.ffi().nbody as usize, 2 + rig.robot.model.links.len());
    assert_eq!(model.ffi().nu, 9, "7 arm joints and 2 fingers");
}

/// MuJoCo answers a diverging or invalid state by counting a warning and resetting the data to the rest
/// pose; the engine turns that into an error instead of letting the episode run on from a state physics
/// never reached.
#[test]
fn a_non_finite_joint_target_is_an_error_not_a_silent_reset() {
    let layout = common::layout();
    let rig = common::panda_rig(&layout);
    let scene = partgrasp::model::scene::Scene::place(&layout, &common::object("mug"), 1);
    let mut engine = EngineKind::Mujoco
        .build(
            &scene,
            &rig.robot,
            &rig.robot.home,
            &PhysicsSettings::default(),
        )
        .unwrap();
    for _ in 0..10 {
        engine.step().unwrap();
    }
    let mut q = rig.robot.home.clone();
    q[0] = f64::NAN;
    engine.set_joint_targets(&q, &vec![0.0; q.len()]);
    let err = (0..10)
        .find_map(|_| engine.step().err())
        .expect("a NaN target must not pass silently");
    assert!(err.to_string().contains("MuJoCo warning"), "{err}");
}
