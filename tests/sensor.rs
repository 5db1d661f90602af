//! The D415 depth models against closed-form predictions (planes, a bar before a wall), their
//! determinism, our closed-form ray casts against parry's, and the PNG/PLY exports.

use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::shape::SharedShape;
use partgrasp::base::math::Iso;
use partgrasp::stage::sensor::export::{read_depth_png, write_depth_png, write_ply};
use partgrasp::stage::sensor::{
    ActiveStereoD415, AnalyticD415, AnalyticSettings, DepthSensor, HitLabel, SceneGeometry,
    SensorKind, Surface,
};
use partgrasp::tools::validate_sensor::{
    self as validate, bar_scene, measure_band, plane_scene, reference_camera,
};
use rand::{Rng, SeedableRng};

/// Acceptance: every check of `partgrasp validate-sensor` holds (RMS within ±25 % / ×2 of Z²·s/(f·B) at
/// 0.5, 1 and 2 m, fill ≥ 95 %, ~0 % below min-Z, occlusion band on the bar's left within ±2 / ±4 px).
#[test]
fn validation_scenes_pass_on_both_d415_models() {
    let checks = validate::run_all(Default::default(), Default::default(), 7);
    print!("{}", validate::table(&checks));
    assert_eq!(checks.len(), 16);
    let failed: Vec<_> = checks.iter().filter(|c| !c.pass).collect();
    assert!(failed.is_empty(), "failed: {failed:#?}");
}

/// The band is the strip of wall the right imager cannot see past the bar, so it follows the depth step:
/// f·B·(1/z_near − 1/z_far) is 37 px for a bar 0.4 m before the wall and 6 px for one 0.1 m before it.
#[test]
fn occlusion_band_shrinks_with_the_depth_step() {
    let rig = reference_camera().rig();
    let sensor = AnalyticD415::new(rig, AnalyticSettings::default());
    let camera = Iso::identity();
    let (deep, _) = sensor.capture(&bar_scene(0.6, 1.0, 0.03), &camera, 1);
    let (shallow, _) = sensor.capture(&bar_scene(0.9, 1.0, 0.03), &camera, 1);
    let deep = measure_band(&deep, &rig, 0.6, 1.0);
    let shallow = measure_band(&shallow, &rig, 0.9, 1.0);
    assert!((deep.left_px - deep.predicted_px).abs() <= 2.0, "{deep:?}");
    assert!(
        (shallow.left_px - shallow.predicted_px).abs() <= 2.0,
        "{shallow:?}"
    );
    assert!(
        shallow.left_px < deep.left_px / 3.0,
        "{shallow:?} vs {deep:?}"
    );
}

fn frame_bits(
    sensor: &dyn DepthSensor,
    scene: &SceneGeometry,
    camera: &Iso,
    seed: u64,
) -> Vec<u32> {
    sensor
        .capture(scene, camera, seed)
        .0
        .depth
        .iter()
        .map(|z| z.to_bits())
        .collect()
}

/// Same seed → bit-identical depth, whatever the thread count; another seed → another image.
#[test]
fn same_seed_gives_bit_identical_depth_on_any_thread_count() {
    let rig = partgrasp::stage::sensor::CameraSpec::d415("", 640, 360).rig();
    let scene = bar_scene(0.5, 0.8, 0.04);
    let camera = Iso::identity();
    let models: Vec<Box<dyn DepthSensor>> = vec![
        Box::new(AnalyticD415::new(rig, Default::default())),
        Box::new(ActiveStereoD415::new(rig, Default::default())),
    ];
    for sensor in &models {
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| frame_bits(sensor.as_ref(), &scene, &camera, 42))
        };
        let one = on(1);
        assert_eq!(one, on(2), "{}: 1 vs 2 threads", sensor.name());
        assert_eq!(one, on(3), "{}: 1 vs 3 threads", sensor.name());
        assert_ne!(
            one,
            frame_bits(sensor.as_ref(), &scene, &camera, 43),
            "{}: the seed must matter",
            sensor.name()
        );
    }
}

/// First entry of the ray into `shape` by stepping and bisecting on point containment: the ground truth
/// both ray casts are held to.
fn entry_by_containment(
    shape: &SharedShape,
    pose: &parry3d::math::Pose,
    origin: parry3d::math::Vector,
    dir: parry3d::math::Vector,
) -> Option<f32> {
    let inside = |t: f32| shape.contains_point(pose, origin + dir * t);
    let step = 2e-4;
    let first = (1..20_000).map(|i| i as f32 * step).find(|t| inside(*t))?;
    let (mut lo, mut hi) = (first - step, first);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if inside(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// Our closed-form cylinder and box casts (used instead of parry's for speed) find the same entry point
/// as stepping along the ray with point-containment tests, and a normal perpendicular to the surface
/// there. (parry 0.31's GJK cylinder cast, the thing replaced, came back up to 1 cm short on some of
/// these rays.)
#[test]
fn closed_form_ray_casts_match_point_containment() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let shapes = [
        SharedShape::cylinder(0.05, 0.03),
        SharedShape::cuboid(0.04, 0.02, 0.07),
    ];
    let mut hits = 0;
    for shape in shapes {
        for _ in 0..20 {
            let pose = Iso::from_parts(
                Translation3::new(rng.random_range(-0.1..0.1), 0.0, 0.5),
                UnitQuaternion::from_euler_angles(
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                ),
            );
            let ppose = partgrasp::base::math::to_pose(&pose);
            let scene = SceneGeometry::from_shapes(vec![(
                pose,
                shape.clone(),
                Surface::plain(HitLabel::Table, 0.5),
            )]);
            for _ in 0..20 {
                // Aim near the shape so most rays hit, some graze, some miss.
                let target = Vector3::new(
                    pose.translation.x + rng.random_range(-0.08..0.08),
                    rng.random_range(-0.08..0.08),
                    0.5,
                );
                let dir = partgrasp::base::math::to_gvec(&target);
                let origin = parry3d::math::Vector::ZERO;
                let truth = entry_by_containment(&shape, &ppose, origin, dir);
                let mine = scene.cast_with_normal(origin, dir, 10.0);
                match (truth, mine) {
                    (None, None) => {}
                    (Some(t), Some(m)) => {
                        hits += 1;
                        assert!(
                            (t - m.t).abs() < 1e-4,
                            "{:?}: entry {t} vs {m:?}",
                            shape.shape_type()
                        );
                        // The normal faces the ray and is the surface's: a step along it leaves the shape.
                        let p = origin + dir * m.t;
                        assert!(m.normal.dot(dir) < 0.0);
                        assert!(!shape.contains_point(&ppose, p + m.normal * 1e-4));
                        assert!(shape.contains_point(&ppose, p - m.normal * 1e-4 + dir * 1e-5));
                    }
                    (t, m) => {
                        // Only a ray grazing the surface may be seen by one and missed by the other.
                        let t = t.or(m.map(|m| m.t)).unwrap_or(0.0);
                        let dist = shape.distance_to_point(&ppose, origin + dir * t, true);
                        assert!(
                            dist < 1e-3,
                            "{:?}: hit/miss disagreement off a tangent",
                            shape.shape_type()
                        );
                    }
                }
            }
        }
    }
    assert!(
        hits > 200,
        "only {hits} of 800 rays hit: the test would prove little"
    );
}

/// The 16-bit PNG stores depth in the camera's units and reads back to within half a unit.
#[test]
fn depth_png_round_trips_in_depth_units() {
    let rig = reference_camera().rig();
    let sensor = AnalyticD415::new(rig, Default::default());
    let (frame, _) = sensor.capture(&plane_scene(1.0), &Iso::identity(), 3);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("depth.png");
    write_depth_png(&path, &frame, &rig).unwrap();
    let (w, h, back) = read_depth_png(&path, rig.depth_unit).unwrap();
    assert_eq!((w, h), (1280, 720));
    let worst = frame
        .depth
        .iter()
        .zip(&back)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= 0.5e-3, "worst round-trip error {worst} m");
    assert!(back.iter().filter(|z| **z > 0.0).count() > 800_000);
}

#[test]
fn ply_has_a_header_that_counts_its_points() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cloud.ply");
    let points = vec![Point3::new(0.1, 0.2, 0.3), Point3::new(-1.0, 0.0, 2.0)];
    write_ply(&path, &points, Some(&[Some(2), None])).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.starts_with("ply\nformat binary_little_endian 1.0\n"));
    assert!(text.contains("element vertex 2\n"));
    assert!(text.contains("property int part\n"));
    let body = &bytes[text.find("end_header\n").unwrap() + "end_header\n".len()..];
    assert_eq!(body.len(), 2 * 16);
    assert_eq!(f32::from_le_bytes(body[0..4].try_into().unwrap()), 0.1);
    assert_eq!(i32::from_le_bytes(body[28..32].try_into().unwrap()), -1);
}

/// Scenarios default to the analytic D415; the ideal camera is there for ablations.
#[test]
fn episodes_default_to_the_analytic_d415() {
    assert_eq!(SensorKind::default(), SensorKind::Analytic);
}

/// The options that change the model: 8 SGM paths still measure a plane; flying-pixel edges put points
/// between foreground and background where fattening puts none.
#[test]
fn eight_paths_and_flying_pixels_behave() {
    let rig = partgrasp::stage::sensor::CameraSpec::d415("", 640, 360).rig();
    let camera = Iso::identity();
    let eight = ActiveStereoD415::new(
        rig,
        partgrasp::stage::sensor::StereoSettings {
            paths: 8,
            ..Default::default()
        },
    );
    let (frame, _) = eight.capture(&plane_scene(0.6), &camera, 2);
    let stats = validate::measure_plane(&frame, &rig, 0.6);
    assert!(stats.fill_rate >= 0.95, "{stats:?}");
    assert!(stats.rms <= 2.0 * stats.predicted_rms, "{stats:?}");

    let between = |mode| {
        let sensor = AnalyticD415::new(
            rig,
            AnalyticSettings {
                edge_mode: mode,
                edge_width: 2,
                ..Default::default()
            },
        );
        let (frame, _) = sensor.capture(&bar_scene(0.5, 0.9, 0.04), &camera, 2);
        frame
            .depth
            .iter()
            .filter(|z| **z > 0.55 && **z < 0.85)
            .count()
    };
    assert_eq!(between(partgrasp::stage::sensor::EdgeMode::Fatten), 0);
    assert!(between(partgrasp::stage::sensor::EdgeMode::Flying) > 100);
}
