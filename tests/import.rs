//! `partgrasp objects import` (issue 37, item 3): a mesh as an asset package ships it — in centimetres,
//! +y up, lying in whatever pose its author left it — becomes an object file with the unit, the up
//! axis and the rest pose detected, or a clear question when they cannot be told.

mod common;

use std::path::Path;

use partgrasp::base::error::Error;
use partgrasp::model::scene::mesh::UpAxis;
use partgrasp::model::scene::{ObjectFile, ObjectSpec};
use partgrasp::tools::import::{import, ImportRequest, Question, Unit};

fn request(mesh: &Path, name: &str, out: &Path) -> ImportRequest {
    ImportRequest {
        mesh: mesh.to_path_buf(),
        name: name.into(),
        parts: Vec::new(),
        unit: None,
        up: None,
        density: 1000.0,
        category: None,
        friction: 0.5,
        decomposer: None,
        out: out.to_path_buf(),
        force: false,
    }
}

/// The library mug as an OBJ (one group per part), with its coordinates mapped by `f`.
fn mug_obj(path: &Path, f: impl Fn([f64; 3]) -> [f64; 3]) {
    let mug = common::object("mug");
    let groups: Vec<_> = partgrasp::tools::triangulate::part_meshes(&mug, 0.004)
        .into_iter()
        .map(|(name, mut m)| {
            for v in &mut m.vertices {
                *v = f(*v);
            }
            (name, m)
        })
        .collect();
    let text = partgrasp::tools::triangulate::obj_text("mug", &groups);
    std::fs::write(path, text).unwrap();
}

#[test]
fn a_y_up_centimetre_mug_imports_upright_in_metres_with_its_handle_open() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("mug_cm_yup.obj");
    // +y up, centimetres: (x, y, z) in metres, z up → (100 x, 100 z, -100 y).
    mug_obj(&mesh, |[x, y, z]| [100.0 * x, 100.0 * z, -100.0 * y]);
    let mut req = request(&mesh, "imported_mug", dir.path());
    req.parts = vec![("handle".into(), "grip".into())];
    let done = import(&req, None).unwrap();
    eprint!("{}", done.report);
    assert!(done.png.exists());
    let file = ObjectFile::load(&done.toml).unwrap();
    let m = file.mesh.as_ref().unwrap();
    assert_eq!(m.scale, Unit::Cm.metres(), "centimetres detected");
    assert_eq!(m.up, Some(UpAxis::Y), "+y up detected");
    assert_eq!(file.rest_rpy, [0.0; 3], "upright as authored");
    let names: Vec<&str> = file.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["body", "grip"]);
    assert_eq!(file.parts[1].mesh_groups, ["handle"]);
    // It loads as the library's mug stands: same bounds at rest, within a facet.
    let imported = ObjectSpec::load(&done.toml).unwrap();
    let original = common::object("mug");
    let (lo, hi) = imported.aabb(&imported.rest_rotation);
    let (olo, ohi) = original.aabb(&original.rest_rotation);
    assert!(
        (lo - olo).norm() < 0.002 && (hi - ohi).norm() < 0.002,
        "{lo} {hi} vs {olo} {ohi}"
    );
    // The handle's loop stays open through the import's decomposition.
    let check = partgrasp::tools::objects_check::check(&done.toml, None).unwrap();
    assert_eq!((check.holes_source, check.holes_pieces), (1, 1));
    // A second import under the same name is refused unless forced.
    assert!(import(&req, None).is_err());
    req.force = true;
    import(&req, None).unwrap();
}

/// A 20 × 10 × 2 cm block standing on its 10 × 2 end as authored (+z up) rests on a large face.
#[test]
fn a_block_standing_on_its_end_is_laid_on_a_large_face() {
    let dir = tempfile::tempdir().unwrap();
    let (x, y, z) = (0.02, 0.10, 0.20);
    let corners = [
        (0.0, 0.0, 0.0),
        (x, 0.0, 0.0),
        (x, y, 0.0),
        (0.0, y, 0.0),
        (0.0, 0.0, z),
        (x, 0.0, z),
        (x, y, z),
        (0.0, y, z),
    ];
    let mesh = common::write(
        dir.path(),
        "block.obj",
        &common::hexahedron_obj("g block", corners),
    );
    let mut req = request(&mesh, "block", dir.path());
    req.decomposer = Some(partgrasp::model::scene::decompose::Method::Vhacd);
    let done = import(&req, None).unwrap();
    eprint!("{}", done.report);
    let o = ObjectSpec::load(&done.toml).unwrap();
    assert_eq!(
        ObjectFile::load(&done.toml).unwrap().mesh.unwrap().scale,
        1.0
    );
    let (lo, hi) = o.aabb(&o.rest_rotation);
    assert!((hi.z - lo.z - 0.02).abs() < 1e-3, "lying flat: {lo} {hi}");
    // 400 g of a water-dense block: the mass comes from the density.
    let mass: f64 = o.parts.iter().map(|p| p.mass).sum();
    assert!((mass - 1000.0 * x * y * z).abs() < 0.05 * mass, "{mass}");
}

/// A 45 × 20 × 10 unit box: 45 cm or 4.5 cm across, neither a typical size; nothing says which.
fn tray(dir: &Path) -> std::path::PathBuf {
    let s = 45.0;
    let corners = [
        (0.0, 0.0, 0.0),
        (s, 0.0, 0.0),
        (s, 20.0, 0.0),
        (0.0, 20.0, 0.0),
        (0.0, 0.0, 10.0),
        (s, 0.0, 10.0),
        (s, 20.0, 10.0),
        (0.0, 20.0, 10.0),
    ];
    common::write(dir, "tray.obj", &common::hexahedron_obj("g tray", corners))
}

#[test]
fn a_size_that_reads_as_two_units_is_asked_about_or_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = tray(dir.path());
    let mut req = request(&mesh, "tray", dir.path());
    req.decomposer = Some(partgrasp::model::scene::decompose::Method::Vhacd);
    match import(&req, None) {
        Err(Error::Ambiguous {
            what,
            choices,
            flag,
            ..
        }) => {
            assert!(what.starts_with("unit"), "{what}");
            assert!(
                choices.contains("as cm") && choices.contains("as mm"),
                "{choices}"
            );
            assert!(flag.contains("--unit"), "{flag}");
        }
        other => panic!("expected the unit to be asked about: {:?}", other.err()),
    }
    assert!(!dir.path().join("tray.toml").exists(), "nothing written");
    // Asked, the answer is taken.
    let mut asked = Vec::new();
    let mut answer = |q: &Question| {
        asked.push(q.choices.to_vec());
        q.choices.iter().position(|c| c.ends_with("as mm"))
    };
    let done = import(&req, Some(&mut answer)).unwrap();
    assert_eq!(asked.len(), 1);
    let file = ObjectFile::load(&done.toml).unwrap();
    assert_eq!(file.mesh.unwrap().scale, Unit::Mm.metres());
    // Given, the flag settles it without asking.
    req.unit = Some(Unit::Cm);
    req.force = true;
    let done = import(&req, None).unwrap();
    assert_eq!(
        ObjectFile::load(&done.toml).unwrap().mesh.unwrap().scale,
        0.01
    );
}

#[test]
fn a_part_naming_a_group_the_mesh_lacks_is_an_error_listing_its_groups() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("mug.obj");
    mug_obj(&mesh, |v| v);
    let mut req = request(&mesh, "mug2", dir.path());
    req.parts = vec![("handel".into(), "handle".into())];
    let e = import(&req, None).err().unwrap().to_string();
    assert!(e.contains("--part") && e.contains("body, handle"), "{e}");
}

/// Through the binary with no terminal to ask at: the ambiguity is an error naming the flag, and the
/// flag settles it.
#[test]
fn the_command_refuses_an_ambiguous_unit_without_a_terminal_and_takes_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = tray(dir.path());
    let run = |extra: &[&str]| {
        common::partgrasp()
            .args(["objects", "import"])
            .arg(&mesh)
            .args(["--name", "tray", "--decomposer", "vhacd", "--out"])
            .arg(dir.path())
            .args(extra)
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap()
    };
    let refused = run(&[]);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.contains("ambiguous") && err.contains("--unit"), "{err}");
    let taken = run(&["--unit", "mm"]);
    assert!(
        taken.status.success(),
        "{}",
        String::from_utf8_lossy(&taken.stderr)
    );
    assert!(String::from_utf8_lossy(&taken.stdout).contains("unit: mm (--unit)"));
}
