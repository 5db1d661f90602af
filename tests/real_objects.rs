//! The real-mesh set (`scenes/objects-real`, issue 37): MyoSuite 2.2.0's object_sim models, fetched from
//! PyPI into the cache on first use and cut into parts by the boxes their object files write down, and
//! Meta-World 3.1.2's, one STL per part placed as its MJCF places them. The tests that need a wheel
//! are `#[ignore]`d in a plain `cargo test` (downloads of 52 and 37 MB); `.ci/run` runs them. They
//! decompose four objects, the knife, the frying pan, the hammer and the cup: about 4 min of CoACD from
//! a cold cache (docs/decisions/0010-real-objects.md).

mod common;

use std::path::Path;

use partgrasp::model::scene::ObjectSpec;

fn real(name: &str) -> ObjectSpec {
    ObjectSpec::load(&common::root().join(format!("scenes/objects-real/{name}.toml")))
        .expect("real object loads")
}

#[test]
fn a_package_missing_from_the_cache_is_an_error_naming_its_package_field_when_fetching_is_off() {
    let cache = tempfile::tempdir().unwrap();
    let out = common::partgrasp()
        .args(["objects", "list", "--dir", "scenes/objects-real"])
        .env("RUST_BACKTRACE", "0")
        .env("PARTGRASP_CACHE_DIR", cache.path())
        .env("PARTGRASP_PACKAGE_NO_FETCH", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    // The first object listed that needs a wheel: an object-level `mesh.package` (MyoSuite) or a
    // part's `parts[i].meshes[k].package` (Meta-World).
    for want in [
        "objects-real/",
        "package`: PyPI's ",
        "==",
        "not in the cache",
        "PARTGRASP_PACKAGE_NO_FETCH",
    ] {
        assert!(stderr.contains(want), "`{want}` not in: {stderr}");
    }
    assert!(
        stderr.contains("`mesh.package`") || stderr.contains(".meshes[0].package`"),
        "{stderr}"
    );
}

#[test]
#[ignore = "fetches MyoSuite 2.2.0 from PyPI (52 MB) and decomposes its objects with CoACD; .ci/run runs it"]
fn the_knife_and_the_frying_pan_are_cut_into_their_parts_with_every_piece_valid() {
    for (name, cut, rest) in [("knife", "handle", "blade"), ("fryingpan", "handle", "pan")] {
        let o = real(name);
        let names: Vec<_> = o.parts.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, [cut, rest], "{name}");
        for p in &o.parts {
            assert!(!p.shapes.is_empty(), "{name}/{}: no pieces", p.name);
            assert_eq!(p.refused_pieces, 0, "{name}/{}", p.name);
        }
        // The box took the handle: every handle piece lies on the handle's side of the cut (within 5 mm:
        // a triangle whose centroid is inside may reach past the plane, and CoACD remeshes the surface).
        let rotation = nalgebra::UnitQuaternion::identity();
        let handle = &o.parts[0];
        let (axis, cut_at) = if name == "knife" {
            (1, -0.028)
        } else {
            (0, 0.036)
        };
        for (pose, shape) in &handle.shapes {
            let b = shape.compute_aabb(&partgrasp::base::math::to_pose(&(rotation * pose)));
            let (lo, hi) = (b.mins[axis] as f64, b.maxs[axis] as f64);
            let inside = if name == "knife" {
                hi <= cut_at + 0.005
            } else {
                lo >= cut_at - 0.005
            };
            assert!(
                inside,
                "{name}: a handle piece spans [{lo}, {hi}] across the cut at {cut_at}"
            );
        }
    }
}

#[test]
#[ignore = "fetches Meta-World 3.1.2 from PyPI (37 MB) and decomposes its cup with CoACD; .ci/run runs it"]
fn the_meta_world_cup_is_assembled_from_one_file_per_part_with_its_handle_on_its_body() {
    // Each part is its own STL placed by the pose Meta-World's mug.xml gives its geom; a wrong pose
    // (or none) leaves the handle inside the body, floating beside it, or lying flat.
    let o = real("cup");
    let names: Vec<_> = o.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["handle", "body"]);
    for p in &o.parts {
        assert!(!p.shapes.is_empty(), "{}: no pieces", p.name);
        assert_eq!(p.refused_pieces, 0, "{}", p.name);
    }
    let pose = |iso: &partgrasp::base::math::Iso| partgrasp::base::math::to_pose(iso);
    // The handle touches the body: its nearest piece within 2 mm of a body piece.
    let gap = o.parts[0]
        .shapes
        .iter()
        .flat_map(|(a, sa)| {
            o.parts[1].shapes.iter().map(move |(b, sb)| {
                parry3d::query::distance(&pose(a), sa.as_ref(), &pose(b), sb.as_ref())
                    .expect("convex pieces")
                    .distance
            })
        })
        .fold(f32::MAX, f32::min);
    assert!(gap < 0.002, "the handle is {gap} m from the body");
    // It stands out from the body's 27 mm radius along +x as a vertical loop: 10 mm thick in y, taller
    // than it is thick.
    let (lo, hi) = common::shapes_aabb(&o.parts[0].shapes);
    assert!(
        hi[0] > 0.05 && lo[0] > 0.015,
        "handle x {} .. {}",
        lo[0],
        hi[0]
    );
    assert!(hi[1] - lo[1] < 0.015, "handle y {} .. {}", lo[1], hi[1]);
    assert!(hi[2] - lo[2] > 0.03, "handle z {} .. {}", lo[2], hi[2]);
}

/// Runs `objects` of the real-mesh set by their handles with the oracle on both robots, both prompt
/// forms, 3 placements (grasp-real's seed), only the episodes whose id contains `only` (all when
/// empty); returns the records. A scenario of its own, so only these objects are loaded (and
/// decomposed on a cold cache).
fn run_oracle(dir: &Path, objects: &[&str], only: &str) -> Vec<serde_json::Value> {
    let root = common::root();
    let mut text = format!(
        "name = \"real-ci\"\nseed = 20261224\nlayout = \"{}\"\nobjects_dir = \"{}\"\n\
         robots_dir = \"{}\"\nrobots = [\"franka_panda\", \"ur5e_shadow\"]\nsegmenter = \"oracle\"\n\
         prompt_forms = [\"{{part}}\", \"{{part}} of a {{object}}\"]\nplacements = 3\n",
        root.join("scenes/tabletop.toml").display(),
        root.join("scenes/objects-real").display(),
        root.join("robots").display(),
    );
    for o in objects {
        text += &format!("\n[[objects]]\nname = \"{o}\"\npart = \"handle\"\n");
    }
    let scenario = common::write(dir, "real.toml", &text);
    let run = dir.join("run");
    let mut cmd = common::partgrasp();
    cmd.args(["run", "--quiet", "--out"])
        .arg(&run)
        .arg(&scenario);
    if !only.is_empty() {
        cmd.args(["--only", only]);
    }
    let out = cmd.env("RUST_BACKTRACE", "0").output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read_to_string(run.join("episodes.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
#[ignore = "fetches MyoSuite 2.2.0 from PyPI (52 MB) and decomposes its objects with CoACD; .ci/run runs it"]
fn the_knife_and_the_frying_pan_are_lifted_by_their_handles_with_the_oracle_on_both_robots() {
    let dir = tempfile::tempdir().unwrap();
    let records = run_oracle(dir.path(), &["knife", "fryingpan"], "");
    assert_eq!(records.len(), 24);
    let failure = |r: &serde_json::Value| r["failure"].as_str().unwrap_or("").to_string();
    let faults: Vec<_> = records
        .iter()
        .filter(|r| failure(r).contains("fault"))
        .map(|r| format!("{}: {}", r["episode_id"], r["failure_detail"]))
        .collect();
    assert!(faults.is_empty(), "{faults:?}");
    let lifted = records.iter().filter(|r| r["success"] == true).count();
    // Measured 23/24 (the frying pan pivoted once in the Franka's grip).
    assert!(lifted >= 20, "{lifted}/24 lifted by the handle");
}

/// The position of the grasp in the object's frame, from a record's `grasp_pose` and `object_pose`
/// (`[x, y, z, qx, qy, qz, qw]`, world).
fn grasp_in_object_frame(r: &serde_json::Value) -> nalgebra::Vector3<f64> {
    let v = |k: &str| -> Vec<f64> {
        r[k].as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let (g, o) = (v("grasp_pose"), v("object_pose"));
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        o[6], o[3], o[4], o[5],
    ));
    q.inverse()
        * (nalgebra::Vector3::new(g[0], g[1], g[2]) - nalgebra::Vector3::new(o[0], o[1], o[2]))
}

#[test]
#[ignore = "fetches MyoSuite 2.2.0 from PyPI (52 MB) and decomposes its objects with CoACD; .ci/run runs it"]
fn a_real_hammer_is_pinched_near_its_centre_of_mass_not_at_the_rounded_end_of_its_handle() {
    // With one-sided pairs tried only when no two-sided pair gave a grasp, the Franka pinched the real
    // hammer's flat handle at its rounded end, 15 cm from the centre of mass, and the hammer pivoted
    // about the closing axis (decision 0010).
    let dir = tempfile::tempdir().unwrap();
    let records = run_oracle(
        dir.path(),
        &["hammer"],
        "hammer-handle-franka_panda-part-p0",
    );
    assert_eq!(records.len(), 1);
    let r = &records[0];
    // The centre of mass from the object file's parts: the 200 g head about x = -87 mm, the 100 g
    // handle about x = +15 mm.
    let com_x = (0.2 * -0.087 + 0.1 * 0.015) / 0.3;
    let along = (grasp_in_object_frame(r).x - com_x).abs();
    assert!(
        along < 0.10,
        "grasped {:.0} mm from the centre of mass",
        along * 1e3
    );
    assert_eq!(
        r["success"], true,
        "{}: {}",
        r["failure"], r["failure_detail"]
    );
}
