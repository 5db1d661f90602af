//! Depth-sensor hot paths on the table + mug + robot scene the episode captures, at the D415's 848×480:
//! ray casting, the ideal, analytic and active-stereo models, census/SGM matching alone, and the check
//! of what a capture misses (`coverage`, once per view of every episode).
//!
//! Run: `cargo bench --bench sensor` (targets: analytic ≥ 30 frames/s, active stereo ≥ 5 frames/s on
//! 2 cores).

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use partgrasp::model::scene::Scene;
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::sensor::{
    coverage, ActiveStereoD415, AnalyticD415, CameraSpec, CoverageRule, DepthSensor,
    IdealDepthCamera, RayImage, SceneGeometry,
};

fn benches(c: &mut Criterion) {
    let s = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/smoke.toml"))
        .expect("smoke scenario");
    let rig = &s.rigs["franka_panda"];
    let scene = Scene::place(&s.layout, &s.objects["mug"], 1);
    let links = rig.robot.world_link_poses(&rig.observe_q);
    let camera = links[rig.robot.camera_link];
    let geometry = SceneGeometry::new(&scene, &scene.world_from_object, &rig.robot, &links);
    let stereo_rig = CameraSpec::d415("", 848, 480).rig();
    let ideal = IdealDepthCamera::new(stereo_rig);
    let analytic = AnalyticD415::new(stereo_rig, Default::default());
    let stereo = ActiveStereoD415::new(stereo_rig, Default::default());
    let (_, _, views) = stereo.capture_with_views(&geometry, &camera, 0);

    let mut g = c.benchmark_group("sensor_848x480");
    g.sample_size(20).measurement_time(Duration::from_secs(8));
    g.bench_function("raycast", |b| {
        b.iter(|| RayImage::render(&geometry, &camera, &stereo_rig.intrinsics, 10.0))
    });
    g.bench_function("ideal", |b| b.iter(|| ideal.capture(&geometry, &camera, 0)));
    g.bench_function("analytic", |b| {
        b.iter(|| analytic.capture(&geometry, &camera, 0))
    });
    g.bench_function("active_stereo", |b| {
        b.iter(|| stereo.capture(&geometry, &camera, 0))
    });
    g.bench_function("census_sgm_only", |b| {
        b.iter(|| stereo.match_pair(&views[0].pixels, &views[1].pixels))
    });
    let (frame, _) = analytic.capture(&geometry, &camera, 0);
    let rule = CoverageRule {
        min_z: stereo_rig.min_z(),
        band: 0.02,
        table_height: s.layout.table.top_height,
        min_height: partgrasp::stage::sensor::coverage::ABOVE_TABLE,
        workspace_center: s.layout.workspace.center_xy,
        workspace_radius: 0.35,
    };
    g.bench_function("coverage", |b| b.iter(|| coverage(&frame, &camera, &rule)));
    g.finish();
}

criterion_group!(all, benches);
criterion_main!(all);
