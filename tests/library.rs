//! The object library and the grasp20 reference evaluation: every reference object loads with a
//! plausible mass and 2–4 synonyms per part, matches its generator, shows its target part to the wrist
//! camera, rests still on the table; imported OBJ and GLB objects load and are grasped.

mod common;

use std::path::Path;

use partgrasp::model::scene::library::{self, Variant};
use partgrasp::model::scene::{ObjectSpec, Scene};
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::physics::{EngineKind, PhysicsSettings};
use partgrasp::stage::segment::resolve_part;
use partgrasp::stage::sensor::raycast::{RayImage, SceneGeometry};
use partgrasp::stage::sensor::HitLabel;

fn reference_objects() -> Vec<(ObjectSpec, &'static str)> {
    library::catalog()
        .map(|(name, part, _)| (common::object(name), part))
        .collect()
}

#[test]
fn catalog_has_the_twenty_reference_objects() {
    assert_eq!(library::catalog().count(), 20);
}

#[test]
fn every_reference_object_loads_with_plausible_mass_and_synonyms() {
    for (o, target) in reference_objects() {
        let m = o.mass();
        assert!((0.005..=2.5).contains(&m), "{}: mass {m} kg", o.name);
        assert!(o.parts.len() >= 2, "{}: needs a distractor part", o.name);
        for p in &o.parts {
            assert!(
                (2..=4).contains(&p.synonyms.len()),
                "{}.{}: {} synonyms",
                o.name,
                p.name,
                p.synonyms.len()
            );
            // Every name and synonym picks out exactly this part.
            for phrase in std::iter::once(&p.name).chain(&p.synonyms) {
                let hits: Vec<_> = o
                    .parts
                    .iter()
                    .filter(|q| {
                        q.name.eq_ignore_ascii_case(phrase)
                            || q.synonyms.iter().any(|s| s.eq_ignore_ascii_case(phrase))
                    })
                    .map(|q| q.name.as_str())
                    .collect();
                assert_eq!(
                    hits,
                    [p.name.as_str()],
                    "{}: `{phrase}` is ambiguous",
                    o.name
                );
            }
        }
        assert!(
            resolve_part(&o, target).is_some(),
            "{}: no {target}",
            o.name
        );
    }
}

#[test]
fn object_files_match_their_generators() {
    for (name, ..) in library::catalog() {
        let g = library::generate(name, Variant::Reference).unwrap();
        let path = common::root().join(format!("scenes/objects/{name}.toml"));
        let on_disk = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            on_disk,
            library::to_toml(name, Variant::Reference, &g),
            "{} is stale: run `partgrasp objects generate`",
            path.display()
        );
    }
}

#[test]
fn seeded_variants_load_within_the_mass_range() {
    for (name, ..) in library::catalog() {
        for seed in 0..5 {
            let g = library::generate(name, Variant::Seed(seed)).unwrap();
            let o = ObjectSpec::from_file(&g.file, Path::new("variant.toml"))
                .unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
            assert!((0.005..=2.5).contains(&o.mass()), "{name} seed {seed}");
        }
    }
}

#[test]
fn unknown_category_is_none() {
    assert!(library::generate("spaceship", Variant::Reference).is_none());
}

/// Target-part pixels the wrist camera sees at the observation pose, beyond min-Z, for 20 placements.
#[test]
fn target_part_visible_from_observation_pose_in_90_percent_of_placements() {
    let layout = common::layout();
    let rig = common::panda_rig(&layout);
    let robot = &rig.robot;
    let links = robot.world_link_poses(&rig.observe_q);
    let world_from_camera = links[robot.camera_link];
    let camera = robot.camera.rig();
    let mut report = Vec::new();
    for (o, target) in reference_objects() {
        let part = resolve_part(&o, target).unwrap() as u16;
        let visible = (0..20u64)
            .filter(|&seed| {
                let scene = Scene::place(&layout, &o, 1000 + seed);
                let geometry = SceneGeometry::new(&scene, &scene.world_from_object, robot, &links);
                let image = RayImage::render(
                    &geometry,
                    &world_from_camera,
                    &camera.intrinsics,
                    camera.max_z(),
                );
                let pixels = (0..image.depth.len())
                    .filter(|&i| {
                        image.label[i] == HitLabel::ObjectPart(part)
                            && image.depth[i] as f64 >= camera.min_z()
                    })
                    .count();
                pixels >= 30
            })
            .count();
        report.push(format!("{} {visible}/20", o.name));
        assert!(visible >= 18, "{}: target visible in {visible}/20", o.name);
    }
    eprintln!("{}", report.join(", "));
}

#[test]
fn every_object_settles_within_one_second_and_stays_put() {
    let layout = common::layout();
    let rig = common::panda_rig(&layout);
    let robot = &rig.robot;
    let mut problems = Vec::new();
    for (o, _) in reference_objects() {
        for seed in [3u64, 11] {
            let scene = Scene::place(&layout, &o, seed);
            let mut engine = EngineKind::Rapier
                .build(&scene, robot, &robot.home, &PhysicsSettings::default())
                .unwrap();
            let dt = engine.dt();
            let steps = |s: f64| (s / dt).round() as usize;
            for _ in 0..steps(1.0) {
                engine.step().unwrap();
            }
            let (v, w) = engine.object_velocity();
            if !(v.norm() < 0.005 && w.norm() < 0.05) {
                problems.push(format!(
                    "{} seed {seed}: still moving after 1 s ({:.4} m/s, {:.3} rad/s)",
                    o.name,
                    v.norm(),
                    w.norm()
                ));
            }
            let start = engine.object_pose();
            for _ in 0..steps(2.0) {
                engine.step().unwrap();
            }
            let drift = (engine.object_pose().translation.vector - start.translation.vector).norm();
            if drift >= 0.002 {
                problems.push(format!(
                    "{} seed {seed}: drift {:.2} mm over 2 s",
                    o.name,
                    drift * 1e3
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn grasp20_runs_both_robots_and_grasp20_quick_the_franka() {
    let s = Scenario::load(&common::root().join("scenarios/grasp20.toml")).unwrap();
    assert_eq!(s.objects.len(), 20);
    // 20 objects × 2 prompt forms × 5 placements on each of the two robots.
    assert_eq!(s.specs.len(), 400);
    for robot in ["franka_panda", "ur5e_shadow"] {
        assert_eq!(s.specs.iter().filter(|e| e.robot == robot).count(), 200);
    }
    assert!(s.unavailable_robots.is_empty());
    let quick = Scenario::load(&common::root().join("scenarios/grasp20-quick.toml")).unwrap();
    assert_eq!(quick.specs.len(), 20);
    assert!(quick.specs.iter().all(|e| e.robot == "franka_panda"));
}

// ---------------------------------------------------------------------------------------------------
// Imported meshes.

/// A closed box mesh: 8 vertices, 12 outward triangles.
fn box_mesh(center: [f64; 3], half: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut v = Vec::new();
    for k in 0..8 {
        let s = |bit: usize| if k & bit != 0 { 1.0 } else { -1.0 };
        v.push([
            center[0] + s(1) * half[0],
            center[1] + s(2) * half[1],
            center[2] + s(4) * half[2],
        ]);
    }
    let t = vec![
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
    ];
    (v, t)
}

/// A named closed triangle mesh: (name, vertices, triangles).
type NamedMesh = (&'static str, Vec<[f64; 3]>, Vec<[u32; 3]>);

/// A mallet lying on the table: a 28 mm square handle along x and a head at its +x end (object
/// frame, z up, metres).
fn mallet_parts() -> Vec<NamedMesh> {
    let (hv, ht) = box_mesh([-0.03, 0.0, 0.014], [0.1, 0.014, 0.014]);
    let (dv, dt) = box_mesh([0.09, 0.0, 0.02], [0.02, 0.04, 0.02]);
    vec![("handle", hv, ht), ("head", dv, dt)]
}

fn write_obj(path: &Path) {
    let mut s = String::from("# mallet, two groups\n");
    let mut base = 1;
    for (name, v, t) in mallet_parts() {
        s.push_str(&format!("g {name}\n"));
        for p in &v {
            s.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
        }
        for f in &t {
            s.push_str(&format!(
                "f {} {} {}\n",
                f[0] + base,
                f[1] + base,
                f[2] + base
            ));
        }
        base += v.len() as u32;
    }
    std::fs::write(path, s).unwrap();
}

/// A GLB with one named node per part, in glTF's y-up frame.
fn write_glb(path: &Path) {
    let mut bin: Vec<u8> = Vec::new();
    let (mut nodes, mut meshes, mut accessors, mut views) = (vec![], vec![], vec![], vec![]);
    for (i, (name, v, t)) in mallet_parts().into_iter().enumerate() {
        // Ours (x, y, z-up) → glTF (x, y-up, z) = (x, z, -y).
        let pos: Vec<[f32; 3]> = v
            .iter()
            .map(|p| [p[0] as f32, p[2] as f32, -p[1] as f32])
            .collect();
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for p in &pos {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let offset = bin.len();
        pos.iter()
            .flatten()
            .for_each(|f| bin.extend(f.to_le_bytes()));
        let pos_len = bin.len() - offset;
        let idx_offset = bin.len();
        t.iter().flatten().for_each(|i| bin.extend(i.to_le_bytes()));
        let idx_len = bin.len() - idx_offset;
        views.push(serde_json::json!({"buffer": 0, "byteOffset": offset, "byteLength": pos_len}));
        views.push(
            serde_json::json!({"buffer": 0, "byteOffset": idx_offset, "byteLength": idx_len}),
        );
        accessors.push(serde_json::json!({"bufferView": 2 * i, "componentType": 5126, "count": pos.len(), "type": "VEC3", "min": lo, "max": hi}));
        accessors.push(serde_json::json!({"bufferView": 2 * i + 1, "componentType": 5125, "count": t.len() * 3, "type": "SCALAR"}));
        meshes.push(serde_json::json!({"name": format!("{name}_mesh"), "primitives": [{"attributes": {"POSITION": 2 * i}, "indices": 2 * i + 1}]}));
        nodes.push(serde_json::json!({"name": name, "mesh": i}));
    }
    let json = serde_json::json!({
        "asset": {"version": "2.0", "generator": "partgrasp tests"},
        "scene": 0,
        "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes, "meshes": meshes, "accessors": accessors, "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    let json = serde_json::to_vec(&json).unwrap();
    std::fs::write(path, common::glb(&json, &bin)).unwrap();
}

/// One VHACD cache directory for the whole test process (the environment is process-wide; tests
/// run in parallel threads).
fn mesh_cache() -> &'static Path {
    static DIR: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    let dir = DIR.get_or_init(|| tempfile::tempdir().unwrap()).path();
    std::env::set_var("PARTGRASP_CACHE_DIR", dir);
    dir
}

fn mallet_toml(mesh_file: &str) -> String {
    format!(
        r#"name = "mallet"
category = "mallet"
friction = 0.6
mesh = {{ file = "{mesh_file}" }}

[[parts]]
name = "handle"
synonyms = ["grip", "shaft"]
mass = 0.1

[[parts]]
name = "head"
synonyms = ["mallet head", "striking face"]
mass = 0.3
"#
    )
}

#[test]
fn obj_and_glb_with_named_parts_load_as_objects_and_are_grasped() {
    let dir = tempfile::tempdir().unwrap();
    let cache = mesh_cache();
    write_obj(&dir.path().join("mallet.obj"));
    write_glb(&dir.path().join("mallet.glb"));
    common::write(dir.path(), "mallet_obj.toml", &mallet_toml("mallet.obj"));
    common::write(dir.path(), "mallet_glb.toml", &mallet_toml("mallet.glb"));
    let mut hulls = Vec::new();
    for stem in ["mallet_obj", "mallet_glb"] {
        let path = dir.path().join(format!("{stem}.toml"));
        let o = ObjectSpec::load(&path).unwrap_or_else(|e| panic!("{stem}: {e}"));
        assert_eq!(o.parts.len(), 2);
        // Boxes decompose into (about) one hull each; the handle's bounds are the mesh's.
        let (lo, hi) = o.aabb(&o.rest_rotation);
        assert!(
            (lo.x + 0.13).abs() < 0.002 && (hi.x - 0.11).abs() < 0.002,
            "{stem}: {lo} {hi}"
        );
        assert!(
            lo.z.abs() < 0.002 && (hi.z - 0.04).abs() < 0.002,
            "{stem}: {lo} {hi}"
        );
        assert_eq!(o.asset_files.len(), 2, "{stem}: the mesh is an input");
        hulls.push(o.parts[0].shapes.len());
    }
    let cached = || {
        std::fs::read_dir(cache.join("decompositions"))
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "json"))
            })
            .count()
    };
    assert_eq!(cached(), 4, "one cached decomposition per part's geometry");
    // A second load reads the cache and builds the same object.
    let again = ObjectSpec::load(&dir.path().join("mallet_obj.toml")).unwrap();
    assert_eq!(again.parts[0].shapes.len(), hulls[0]);
    assert_eq!(cached(), 4);
    // The key is the geometry, not the file's bytes: a comment added to the OBJ (which re-ran the
    // decomposition when the key hashed the file) reuses the entries.
    let obj = dir.path().join("mallet.obj");
    let text = std::fs::read_to_string(&obj).unwrap();
    std::fs::write(&obj, format!("# re-exported, same triangles\n{text}")).unwrap();
    let commented = ObjectSpec::load(&dir.path().join("mallet_obj.toml")).unwrap();
    assert_eq!(commented.parts[0].shapes.len(), hulls[0]);
    assert_eq!(cached(), 4, "a comment is not a new geometry");

    let scenario = common::write(
        dir.path(),
        "mallets.toml",
        &format!(
            r#"name = "mallets"
seed = 5
layout = "{root}/scenes/tabletop.toml"
objects_dir = "."
robots_dir = "{root}/robots"
robots = ["franka_panda"]
segmenter = "oracle"
sensor = "analytic"
prompt_forms = ["{{part}} of a {{object}}"]
placements = 2

[[objects]]
name = "mallet_obj"
part = "handle"

[[objects]]
name = "mallet_glb"
part = "handle"
"#,
            root = common::root().display()
        ),
    );
    let s = Scenario::load(&scenario).unwrap();
    let records: Vec<_> = s.specs.iter().map(|e| s.run_one(e).unwrap()).collect();
    for stem in ["mallet_obj", "mallet_glb"] {
        let ok = records
            .iter()
            .filter(|r| r.object == stem && r.success)
            .count();
        assert!(
            ok >= 1,
            "{stem}: no grasp succeeded: {:?}",
            records
                .iter()
                .filter(|r| r.object == stem)
                .map(|r| (&r.failure, &r.failure_detail))
                .collect::<Vec<_>>()
        );
    }
}

#[test]
fn mesh_group_missing_from_the_file_is_an_error_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    mesh_cache();
    write_obj(&dir.path().join("mallet.obj"));
    let text = mallet_toml("mallet.obj").replace("name = \"head\"", "name = \"claw\"");
    let path = common::write(dir.path(), "bad.toml", &text);
    let e = ObjectSpec::load(&path)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("bad.toml") && e.contains("parts[1].mesh_groups"),
        "{e}"
    );
    assert!(
        e.contains("handle") || e.contains("head"),
        "lists the groups: {e}"
    );
}

#[test]
fn corrupt_mesh_is_an_error_naming_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("mallet.glb"), b"glTF not really").unwrap();
    let path = common::write(dir.path(), "m.toml", &mallet_toml("mallet.glb"));
    let e = ObjectSpec::load(&path)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("mallet.glb"), "{e}");
}

/// grasp20's 200 episodes of `robot` with the oracle segmenter, reported (the table printed).
fn grasp20_with_the_oracle_on(robot: &str) -> partgrasp::output::report::Report {
    let dir = tempfile::tempdir().unwrap();
    let mut s = Scenario::load(&common::root().join("scenarios/grasp20.toml")).unwrap();
    s.specs.retain(|e| e.robot == robot);
    s.set_segmenter(partgrasp::stage::segment::SegmenterKind::Oracle)
        .unwrap();
    let records = s.run(&dir.path().join("episodes.jsonl"), |_| {}).unwrap();
    let report = partgrasp::output::report::Report::new(&records);
    eprintln!("{}", report.table());
    assert_eq!(records.len(), 200);
    report
}

/// The reference evaluation itself on the Franka, on grasp20's engine (MuJoCo): 200 episodes, about
/// 1.5 min in the test profile on 2 cores; `.ci/run` runs it with `--ignored`. Its issue's target is
/// 90 % (180/200 when MuJoCo became the default) with at most 1 % sim faults (1 then).
#[test]
#[ignore]
fn grasp20_with_the_oracle_reaches_90_percent() {
    assert_mujoco_level("franka_panda", 0.9);
}

/// The UR5e + Shadow Hand's 200 grasp20 episodes with the oracle on MuJoCo against the engine
/// issue's 80 %, with at most 1 % sim faults: 156/200 = 78.0 % when MuJoCo became the default, 155/199
/// with the published efforts and the J1 + J2 tendons (issue 39, decision 0002), 163/200 = 81.5 %
/// since a handle's attached end keeps the free end's margin and grips near the points
/// off the part rank last (decision 0009).
#[test]
#[ignore]
fn grasp20_shadow_hand_with_the_oracle_reaches_80_percent() {
    assert_mujoco_level("ur5e_shadow", 0.8);
}

/// grasp20 with the oracle for `robot` ran on MuJoCo, reached `min_success`, and had at most 1 % sim
/// faults (2 of 200).
fn assert_mujoco_level(robot: &str, min_success: f64) {
    let report = grasp20_with_the_oracle_on(robot);
    assert!(
        report
            .objects
            .iter()
            .all(|o| o.engine == EngineKind::Mujoco),
        "{}",
        report.table()
    );
    assert!(report.success_rate >= min_success, "{}", report.headline);
    assert!(report.sim_faults <= 2, "{} sim faults", report.sim_faults);
}

/// CI-sized: the 20 objects once each. A regression guard on the deterministic outcome.
#[test]
fn grasp20_quick_grasps_most_objects() {
    let dir = tempfile::tempdir().unwrap();
    let s = Scenario::load(&common::root().join("scenarios/grasp20-quick.toml")).unwrap();
    let records = s.run(&dir.path().join("episodes.jsonl"), |_| {}).unwrap();
    let ok = records.iter().filter(|r| r.success).count();
    let failed: Vec<_> = records
        .iter()
        .filter(|r| !r.success)
        .map(|r| format!("{} ({:?})", r.object, r.failure))
        .collect();
    assert_eq!(records.len(), 20);
    assert!(ok >= 15, "{ok}/20; failed: {}", failed.join(", "));
}

/// CI-sized, with the shipped native segmenter in the loop: every episode runs to a verdict (no segmenter
/// fault), the masks overlap the true parts, and the grasps still mostly land.
#[test]
fn grasp20_quick_with_the_native_segmenter_runs_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = Scenario::load(&common::root().join("scenarios/grasp20-quick.toml")).unwrap();
    s.set_segmenter(partgrasp::stage::segment::SegmenterKind::Native)
        .unwrap();
    let records = s.run(&dir.path().join("episodes.jsonl"), |_| {}).unwrap();
    assert_eq!(records.len(), 20);
    let report = partgrasp::output::report::Report::new(&records);
    eprintln!("{}", report.table());
    assert!(records
        .iter()
        .all(|r| r.segmenter == partgrasp::stage::segment::SegmenterKind::Native));
    assert!(
        records
            .iter()
            .all(|r| r.failure != Some(partgrasp::stage::score::FailureReason::SegmenterFault)),
        "a segmenter fault"
    );
    let iou = report.mean_seg_iou.unwrap_or(0.0);
    assert!(iou >= 0.7, "mean seg IoU {iou:.3}");
    let ok = records.iter().filter(|r| r.success).count();
    assert!(ok >= 14, "{ok}/20 with the native segmenter");
}

#[test]
fn robot_status_other_than_available_or_planned_is_an_error_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    common::write(
        dir.path(),
        "robots/odd/robot.toml",
        "status = \"soon\"\nreason = \"?\"\n",
    );
    let scenario = common::write(
        dir.path(),
        "s.toml",
        &format!(
            "name = \"s\"\nseed = 1\nlayout = \"{root}/scenes/tabletop.toml\"\nobjects_dir = \"{root}/scenes/objects\"\nrobots_dir = \"robots\"\nrobots = [\"odd\"]\nplacements = 1\n[[objects]]\nname = \"mug\"\npart = \"handle\"\n",
            root = common::root().display()
        ),
    );
    let e = Scenario::load(&scenario)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("robot.toml") && e.contains("`status`"), "{e}");
}
