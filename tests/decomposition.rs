//! Imported meshes: CoACD's pieces keep a mug handle's loop open, a y-up centimetre mesh comes in in
//! metres with z up, the camera sees the triangles, degenerate pieces never reach an engine, and a
//! missing CoACD library is a clear error naming the fallback. Runs CoACD (fetched from PyPI into the
//! cache on first use, as the binary does).

mod common;

use std::path::Path;

use common::{partgrasp, root, write};
use partgrasp::model::scene::decompose::{decompose_cached, Decomposer, Refused, TriMesh};
use partgrasp::model::scene::ObjectSpec;
use partgrasp::tools::{objects_check, triangulate};

#[test]
fn the_mug_twin_keeps_its_handle_loop_open_and_is_seen_as_triangles() {
    let dir = tempfile::tempdir().unwrap();
    let (obj, toml) =
        triangulate::triangulate(&root().join("scenes/objects/mug.toml"), 0.004, dir.path())
            .unwrap();
    assert!(std::fs::read_to_string(&obj).unwrap().contains("g handle"));
    let c = objects_check::check(&toml, Some(&dir.path().join("check.png"))).unwrap();
    eprintln!("{}", objects_check::table(&c));
    assert_eq!(c.decomposer, "coacd");
    assert_eq!(
        (c.holes_source, c.holes_pieces),
        (1, 1),
        "the handle's loop"
    );
    for p in &c.parts {
        assert_eq!(p.refused, 0, "{p:?}");
        assert!((0.95..1.2).contains(&p.volume_ratio), "{p:?}");
        assert!(p.beyond_mm < 5.0 && p.missed_mm < 5.0, "{p:?}");
    }
    assert!(dir.path().join("check.png").is_file());
    let twin = ObjectSpec::load(&toml).unwrap();
    for part in &twin.parts {
        assert!(
            part.surface.iter().all(|(_, s)| s.as_trimesh().is_some()),
            "{}",
            part.name
        );
        assert!(part
            .shapes
            .iter()
            .all(|(_, s)| s.as_convex_polyhedron().is_some()));
    }
    // The primitive mug itself: the check's point of comparison.
    let c = objects_check::check(&root().join("scenes/objects/mug.toml"), None).unwrap();
    assert_eq!((c.holes_source, c.holes_pieces), (1, 1));
    assert!(c
        .parts
        .iter()
        .all(|p| p.volume_ratio == 1.0 && p.missed_mm < 1e-3));
}

/// A 100 × 40 × 20 mm box written in centimetres with y up (as many glTF and DCC exports are).
fn y_up_centimetre_box(dir: &Path) -> std::path::PathBuf {
    // File axes: x along, y up (0-4 cm), z across (±1 cm); the layers below are z = -1 and z = +1.
    let obj = common::hexahedron_obj(
        "g block",
        [
            (-5.0, 0.0, -1.0),
            (5.0, 0.0, -1.0),
            (5.0, 4.0, -1.0),
            (-5.0, 4.0, -1.0),
            (-5.0, 0.0, 1.0),
            (5.0, 0.0, 1.0),
            (5.0, 4.0, 1.0),
            (-5.0, 4.0, 1.0),
        ],
    );
    write(dir, "block.obj", &obj);
    write(
        dir,
        "block.toml",
        "name = \"block\"\ncategory = \"box\"\nfriction = 0.6\n\
         mesh = { file = \"block.obj\", scale = 0.01, up = \"y\" }\n\n[[parts]]\nname = \"block\"\nmass = 0.1\n",
    )
}

#[test]
fn a_y_up_centimetre_mesh_is_imported_in_metres_with_z_up() {
    let dir = tempfile::tempdir().unwrap();
    let toml = y_up_centimetre_box(dir.path());
    let o = ObjectSpec::load(&toml).unwrap();
    let (lo, hi) = o.aabb(&o.rest_rotation);
    let size = hi - lo;
    assert!(
        (size.x - 0.10).abs() < 1e-6 && (size.z - 0.04).abs() < 1e-6,
        "{size:?}"
    );
    assert!((size.y - 0.02).abs() < 1e-6, "{size:?}");
    let c = objects_check::check(&toml, None).unwrap();
    assert_eq!(c.parts[0].pieces, 1);
    assert!(
        (c.parts[0].volume_ratio - 1.0).abs() < 0.02,
        "{:?}",
        c.parts[0]
    );
    assert!(c.parts[0].missed_mm < 0.5 && c.parts[0].beyond_mm < 0.5);
}

/// A decomposer that returns what it is given to return.
struct Canned(Vec<Vec<[f64; 3]>>);

impl Decomposer for Canned {
    fn key(&self) -> String {
        "canned".into()
    }
    fn decompose(&self, _: &TriMesh) -> Result<Vec<Vec<[f64; 3]>>, String> {
        Ok(self.0.clone())
    }
}

#[test]
fn a_degenerate_piece_from_any_decomposer_is_refused_before_an_engine_sees_it() {
    let tetra = vec![
        [0.0, 0.0, 0.0],
        [0.02, 0.0, 0.0],
        [0.0, 0.02, 0.0],
        [0.0, 0.0, 0.02],
    ];
    let three = tetra[..3].to_vec();
    let flat = vec![
        [0.0, 0.0, 0.0],
        [0.02, 0.0, 0.0],
        [0.0, 0.02, 0.0],
        [0.01, 0.01, 0.0],
    ];
    let nan = vec![
        [f64::NAN, 0.0, 0.0],
        [0.02, 0.0, 0.0],
        [0.0, 0.02, 0.0],
        [0.0, 0.0, 0.02],
    ];
    let d = decompose_cached(
        &Canned(vec![tetra.clone(), three, flat, nan]),
        &TriMesh::default(),
        None,
    )
    .unwrap();
    let kept: Vec<_> = d.pieces.iter().map(|p| p.points.clone()).collect();
    assert_eq!(kept, vec![tetra]);
    assert_eq!(
        d.refused,
        vec![Refused::Flat, Refused::Flat, Refused::NotFinite]
    );
}

#[test]
fn a_flat_mesh_group_is_refused_at_load_naming_the_file_and_group() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "sheet.obj",
        "g sheet\nv 0 0 0\nv 0.1 0 0\nv 0.1 0.1 0\nv 0 0.1 0\nf 1 2 3\nf 1 3 4\n",
    );
    let toml = write(
        dir.path(),
        "sheet.toml",
        "name = \"sheet\"\ncategory = \"box\"\nfriction = 0.6\n\
         mesh = { file = \"sheet.obj\", decomposer = \"vhacd\" }\n\n[[parts]]\nname = \"sheet\"\nmass = 0.1\n",
    );
    let e = ObjectSpec::load(&toml)
        .expect_err("a flat sheet has no volume")
        .to_string();
    assert!(e.contains("sheet.obj") && e.contains("sheet"), "{e}");
}

#[test]
fn without_coacd_the_error_names_every_place_tried_and_the_vhacd_fallback() {
    let dir = tempfile::tempdir().unwrap();
    let toml = y_up_centimetre_box(dir.path());
    let out = partgrasp()
        .args(["objects", "check"])
        .arg(&toml)
        .env("PARTGRASP_CACHE_DIR", dir.path().join("empty-cache"))
        .env("PARTGRASP_COACD_NO_FETCH", "1")
        .env_remove("PARTGRASP_COACD_LIB")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    for needle in [
        "block.obj",
        "lib_coacd.so",
        "the cache",
        "PARTGRASP_COACD_NO_FETCH",
        "vhacd",
    ] {
        assert!(err.contains(needle), "{needle}: {err}");
    }
}

/// Each part's shapes (what the engines get) and its surface (what the camera sees), as one
/// axis-aligned box in the object frame.
fn part_boxes(
    part: &partgrasp::model::scene::Part,
) -> [(nalgebra::Vector3<f32>, nalgebra::Vector3<f32>); 2] {
    [
        common::shapes_aabb(&part.shapes),
        common::shapes_aabb(&part.surface),
    ]
}

#[test]
fn a_part_mesh_is_placed_by_its_pose_in_the_pieces_and_in_what_the_camera_sees() {
    // One 40 × 20 × 20 mm box STL for both parts; the head's copy is turned a quarter about z and
    // moved 50 mm along x, as an asset's MJCF places one STL per part.
    let dir = tempfile::tempdir().unwrap();
    let stl = common::boxes_ascii_stl("rod", &[([-0.02, -0.01, 0.0], [0.02, 0.01, 0.02])]);
    write(dir.path(), "rod.stl", &stl);
    let toml = write(
        dir.path(),
        "rod.toml",
        "name = \"rod\"\ncategory = \"rod\"\nfriction = 0.6\n\n\
         [[parts]]\nname = \"head\"\nmass = 0.05\n\n[[parts.meshes]]\nfile = \"rod.stl\"\n\
         pose = { xyz = [0.05, 0.0, 0.0], rpy = [0.0, 0.0, 1.5707963267948966] }\n\n\
         [[parts]]\nname = \"body\"\nmass = 0.05\nmeshes = [{ file = \"rod.stl\" }]\n",
    );
    let o = ObjectSpec::load(&toml).unwrap();
    let near =
        |a: nalgebra::Vector3<f32>, b: [f32; 3]| (a - nalgebra::Vector3::from(b)).norm() < 1e-4;
    for (which, (lo, hi)) in ["pieces", "surface"].iter().zip(part_boxes(&o.parts[0])) {
        assert!(
            near(lo, [0.04, -0.02, 0.0]) && near(hi, [0.06, 0.02, 0.02]),
            "head {which}: {lo:?} .. {hi:?}"
        );
    }
    for (which, (lo, hi)) in ["pieces", "surface"].iter().zip(part_boxes(&o.parts[1])) {
        assert!(
            near(lo, [-0.02, -0.01, 0.0]) && near(hi, [0.02, 0.01, 0.02]),
            "body {which}: {lo:?} .. {hi:?}"
        );
    }
    // The object file and the STL are its inputs (a run's manifest hashes them), each once.
    assert_eq!(o.asset_files.len(), 2, "{:?}", o.asset_files);
}
