//! Issue 37, item 4: the observation sees a tall object's top. The wrist camera's observation pose puts
//! the D415 0.52 m above the table and it measures nothing nearer than min-Z (0.29 m at 848 × 480), so
//! the cork of a 318 mm wine bottle was a hole in every capture and every episode `no_part_points`.
//! The episode now backs off along the view axis while the capture shows the rim of a surface nearer
//! than min-Z (`stage::sensor::near`), decided from the depth image alone.

mod common;

use partgrasp::episode::EpisodeRecord;
use partgrasp::model::scene::Scene;
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::score::FailureReason;
use partgrasp::stage::sensor::coverage::ABOVE_TABLE;
use partgrasp::stage::sensor::{
    coverage, CloudSettings, CoverageRule, SceneGeometry, SensorKind, SensorSettings,
};

fn wine_bottle_episodes(max_backoffs: usize) -> Vec<EpisodeRecord> {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::write(
        dir.path(),
        "tall.toml",
        &format!(
            r#"name = "tall"
seed = 3
layout = "{root}/scenes/tabletop.toml"
objects_dir = "{root}/tests/data/objects"
robots_dir = "{root}/robots"
robots = ["franka_panda"]
segmenter = "oracle"
sensor = "analytic"
engine = "mujoco"
prompt_forms = ["{{part}} of a {{object}}"]
placements = 3

[settings.motion]
observe_max_backoffs = {max_backoffs}

[[objects]]
name = "wine_bottle"
part = "cork"
"#,
            root = common::root().display()
        ),
    );
    let s = Scenario::load(&scenario).unwrap();
    s.specs.iter().map(|e| s.run_one(e).unwrap()).collect()
}

#[test]
fn a_wine_bottle_taller_than_30_cm_has_its_cork_observed() {
    // The cause, measured: from the fixed observation pose the cork is never in the cloud, and the
    // capture shows why (the bottle runs out of the view, or into min-Z).
    for r in wine_bottle_episodes(0) {
        eprintln!(
            "fixed view: {} rim {} edge {} cork points {} {:?}",
            r.episode_id, r.near_rim_pixels, r.edge_cut_pixels, r.true_part_points, r.failure
        );
        assert_eq!(r.observe_backoffs, 0);
        assert!(r.true_part_points < 30, "{}", r.episode_id);
        assert_eq!(r.failure, Some(FailureReason::NoPartPoints));
        assert!(
            r.near_rim_pixels >= 40 || r.edge_cut_pixels >= 40,
            "{}: the capture shows what it misses",
            r.episode_id
        );
    }
    // Backing off on what the capture shows, the cork is seen and the episode goes on to a grasp.
    for r in wine_bottle_episodes(3) {
        eprintln!(
            "backing off: {} backoffs {} rim {} edge {} cork points {} {:?} {:?}",
            r.episode_id,
            r.observe_backoffs,
            r.near_rim_pixels,
            r.edge_cut_pixels,
            r.true_part_points,
            r.failure,
            r.failure_detail
        );
        assert!(r.observe_backoffs >= 1, "{}", r.episode_id);
        assert!(r.true_part_points >= 20, "{}", r.episode_id);
        assert_ne!(r.failure, Some(FailureReason::NoPartPoints));
    }
}

/// The library's objects are all low enough to stay beyond min-Z from the observation pose: none shows
/// a rim (on analytic depth, 5 placements each).
#[test]
fn library_objects_stay_beyond_min_z_at_the_observation_pose() {
    let layout = common::layout();
    let rig = common::panda_rig(&layout);
    let robot = &rig.robot;
    let links = robot.world_link_poses(&rig.observe_q);
    let world_from_camera = links[robot.camera_link];
    let sensor = SensorKind::Analytic.build(&robot.camera, &SensorSettings::default());
    let motion = partgrasp::episode::MotionSettings::default();
    let rule = CoverageRule {
        min_z: robot.camera.rig().min_z(),
        band: motion.observe_rim_band,
        table_height: layout.table.top_height,
        min_height: ABOVE_TABLE,
        workspace_center: layout.workspace.center_xy,
        workspace_radius: CloudSettings::default().crop_radius,
    };
    let (mut rim, mut edge) = ((0, String::new()), (0, String::new()));
    for o in common::library_objects() {
        for seed in 0..5u64 {
            let scene = Scene::place(&layout, &o, 2000 + seed);
            let geometry = SceneGeometry::new(&scene, &scene.world_from_object, robot, &links);
            let (frame, _) = sensor.capture(&geometry, &world_from_camera, seed);
            let seen = coverage(&frame, &world_from_camera, &rule);
            let at = format!("{} placement {seed}", o.name);
            if seen.near_rim >= rim.0 {
                rim = (seen.near_rim, at.clone());
            }
            if seen.cut_at_edge >= edge.0 {
                edge = (seen.cut_at_edge, at);
            }
        }
    }
    eprintln!(
        "largest rim: {} ({}); largest edge cut: {} ({})",
        rim.0, rim.1, edge.0, edge.1
    );
    assert!(
        rim.0 < motion.observe_rim_pixels,
        "{}: {} rim pixels",
        rim.1,
        rim.0
    );
    // Long objects (a frying pan, an umbrella) run out of the view at some placements; their part is
    // in view, so their episodes do not back off for it.
    assert!(edge.0 > 0, "the edge test finds what runs out of the view");
}
