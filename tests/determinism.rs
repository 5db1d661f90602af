//! Same scenario and seed → the same episodes, bit for bit, whatever the thread count: on MuJoCo (the
//! shipped scenarios' engine) and on rapier.

mod common;

use partgrasp::run::scenario::Scenario;
use partgrasp::stage::physics::EngineKind;
use serde_json::Value;

/// A record without its wall-clock fields (those ending in `_ms`).
fn strip_wall_clock(line: &str) -> Value {
    let mut v: Value = serde_json::from_str(line).unwrap();
    v.as_object_mut()
        .unwrap()
        .retain(|k, _| !k.ends_with("_ms"));
    v
}

fn run_in_pool(scenario: &Scenario, threads: usize, dir: &std::path::Path) -> Vec<Value> {
    let episodes = dir.join("episodes.jsonl");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| scenario.run(&episodes, |_| {})).unwrap();
    // Lines are written in completion order; compare them keyed by episode id.
    let mut lines: Vec<Value> = std::fs::read_to_string(&episodes)
        .unwrap()
        .lines()
        .map(strip_wall_clock)
        .collect();
    lines.sort_by(|a, b| a["episode_id"].as_str().cmp(&b["episode_id"].as_str()));
    lines
}

/// The smoke scenario's three placement-0 episodes on one and on two threads, on `engine` (None: the
/// scenario's own, MuJoCo): identical, and real work was done there.
fn smoke_is_identical_across_thread_counts(engine: Option<EngineKind>, expected: &str) {
    let mut scenario = Scenario::load(&common::root().join("scenarios/smoke.toml")).unwrap();
    // One placement per object keeps this test quick; all three objects and every stage still run.
    scenario.specs.retain(|s| s.placement == 0);
    if let Some(engine) = engine {
        scenario.set_engine(engine);
    }
    assert_eq!(scenario.specs.len(), 3);
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let one = run_in_pool(&scenario, 1, a.path());
    let two = run_in_pool(&scenario, 2, b.path());
    assert_eq!(one.len(), 3);
    assert_eq!(one, two);
    // The runs did real work: physics time advanced and grasps were attempted.
    assert!(
        one.iter()
            .all(|r| r["sim_time_s"].as_f64().unwrap() > 1.0 && r["engine"] == expected),
        "{one:?}"
    );
}

#[test]
fn two_runs_give_identical_episodes_across_thread_counts() {
    smoke_is_identical_across_thread_counts(None, "mujoco");
}

#[test]
fn rapier_episodes_are_identical_across_thread_counts() {
    smoke_is_identical_across_thread_counts(Some(EngineKind::Rapier), "rapier");
}

#[test]
fn episode_seeds_do_not_depend_on_other_objects() {
    let scenario = Scenario::load(&common::root().join("scenarios/smoke.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(common::root().join("scenarios/smoke.toml")).unwrap();
    // Drop the first object: the remaining episodes keep their seeds and placements.
    let trimmed = text.replacen("[[objects]]\nname = \"mug\"\npart = \"handle\"\n", "", 1);
    assert_ne!(trimmed, text);
    let root = common::root();
    let with_paths = format!(
        "layout = {:?}\nobjects_dir = {:?}\nrobots_dir = {:?}\n{trimmed}",
        root.join("scenes/tabletop.toml"),
        root.join("scenes/objects"),
        root.join("robots")
    );
    let path = dir.path().join("smoke_trimmed.toml");
    std::fs::write(&path, with_paths).unwrap();
    let trimmed = Scenario::load(&path).unwrap();
    for spec in &trimmed.specs {
        let same = scenario
            .specs
            .iter()
            .find(|s| s.episode_id == spec.episode_id)
            .unwrap();
        assert_eq!(
            (same.seed, same.placement_seed),
            (spec.seed, spec.placement_seed)
        );
    }
    assert_eq!(trimmed.specs.len(), 10);
}

#[test]
fn a_run_directory_is_never_appended_to() {
    let mut scenario = Scenario::load(&common::root().join("scenarios/smoke.toml")).unwrap();
    scenario.specs.truncate(1);
    let dir = tempfile::tempdir().unwrap();
    let episodes = dir.path().join("episodes.jsonl");
    std::fs::write(&episodes, "{}\n").unwrap();
    assert!(scenario.run(&episodes, |_| {}).is_err());
    assert_eq!(std::fs::read_to_string(&episodes).unwrap(), "{}\n");
}

/// The dexterous robot too: the generator's seeded search, the per-finger closing and the hand's
/// contacts give the same episodes on one and two threads (two grasp attempts: the hammer, the bottle).
#[test]
fn ur5e_shadow_episodes_are_identical_across_thread_counts() {
    let mut scenario = Scenario::load(&common::root().join("scenarios/shadow-quick.toml")).unwrap();
    scenario
        .specs
        .retain(|s| s.object == "hammer" || s.object == "bottle");
    assert_eq!(scenario.specs.len(), 2);
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let one = run_in_pool(&scenario, 1, a.path());
    let two = run_in_pool(&scenario, 2, b.path());
    assert_eq!(one, two);
    assert!(
        one.iter().all(|r| r["robot"] == "ur5e_shadow"
            && r["engine"] == "mujoco"
            && r["cloud_points"].as_u64().unwrap() > 100),
        "{one:?}"
    );
}
