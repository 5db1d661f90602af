//! `partgrasp objects import MESH --name N [--part GROUP=name …]`: a mesh file from an asset package
//! as an object file, with what a person would otherwise fix by hand detected and stated:
//! - **the unit**: a household object a robot grasps is 2–60 cm across, most of them 5–40 cm. The
//!   file's largest extent, read as metres, centimetres, millimetres and inches, gives the readings
//!   that fit; one fitting reading is taken, several are narrowed to the typical range (a metric
//!   reading before inches: asset packages are metric, and both typical happens for every 5–16 cm
//!   object), and what is left tied is asked about (or refused with the choices when nobody is at the
//!   terminal), never guessed. The report gives every reading. glTF is metres by its specification,
//!   so only an implausible size is questioned there.
//! - **the up axis and rest pose**: the stable face of the hull most likely to be landed on
//!   ([`crate::model::scene::rest`]), except that an upright pose as authored — +z or +y up, the
//!   two conventions in use, the file format's own (OBJ +z, glTF +y) first — is kept when its face
//!   is a stable one at least half as likely as the best: a mug is as likely to land on its rim as
//!   on its base, and its author modelled it standing on the base. Faces about as likely as the
//!   best with no authored upright among them are asked about.
//! - **masses** from a density (`--density`, kg/m³), integrated over the convex pieces at load;
//! - the parts (groups renamed with `--part`), synonyms left to fill in, and a preview PNG.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{Point3, UnitQuaternion, Vector3};

use crate::base::error::{Error, Result};
use crate::model::scene::decompose::{Method, TriMesh};
use crate::model::scene::mesh::{self, MeshSource, UpAxis};
use crate::model::scene::rest::{rest_faces, RestFace};
use crate::model::scene::{ObjectFile, ObjectSpec, PartFile};

/// A length unit a mesh file may be in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Unit {
    M,
    Cm,
    Mm,
    In,
}

impl Unit {
    const ALL: [Unit; 4] = [Unit::M, Unit::Cm, Unit::Mm, Unit::In];
    pub fn metres(self) -> f64 {
        match self {
            Unit::M => 1.0,
            Unit::Cm => 0.01,
            Unit::Mm => 0.001,
            Unit::In => 0.0254,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Unit::M => "m",
            Unit::Cm => "cm",
            Unit::Mm => "mm",
            Unit::In => "in",
        }
    }
}

/// Sizes (largest extent, m) a household object a robot grasps has, and the typical ones.
pub const PLAUSIBLE: (f64, f64) = (0.02, 0.60);
pub const TYPICAL: (f64, f64) = (0.05, 0.40);

/// What `objects import` is asked to do.
#[derive(Debug, Clone)]
pub struct ImportRequest {
    pub mesh: PathBuf,
    pub name: String,
    /// (group, part name) renames; groups not named keep their own name as the part's.
    pub parts: Vec<(String, String)>,
    pub unit: Option<Unit>,
    pub up: Option<UpAxis>,
    pub density: f64,
    pub category: Option<String>,
    pub friction: f64,
    pub decomposer: Option<Method>,
    pub out: PathBuf,
    pub force: bool,
}

/// A question the import cannot settle from the mesh: `what` it is, the readings, and the flag that
/// answers it. The asker returns the index of the chosen reading, or None to refuse.
pub struct Question<'a> {
    pub what: &'a str,
    pub choices: &'a [String],
    pub flag: &'a str,
}

/// Settles a [`Question`]: the index of the chosen reading, or None to refuse.
pub type Asker<'a> = &'a mut dyn FnMut(&Question) -> Option<usize>;

/// What the import wrote and found.
pub struct Imported {
    pub toml: PathBuf,
    pub png: PathBuf,
    /// The findings, one line each, for the terminal.
    pub report: String,
}

/// Imports `req.mesh` as `<out>/<name>.toml` and `<out>/<name>.png`. `ask` settles ambiguous readings
/// (None: refuse them with an error naming the choices and the flag).
pub fn import(req: &ImportRequest, ask: Option<Asker>) -> Result<Imported> {
    check_request(req)?;
    let toml_path = req.out.join(format!("{}.toml", req.name));
    if toml_path.exists() && !req.force {
        return Err(Error::invalid(
            &toml_path,
            "name",
            "a new object name (this file exists; --force overwrites it)",
        ));
    }
    let (groups, file_up) = mesh::read_groups(&req.mesh, &req.mesh, "mesh")?;
    let mut report = String::new();
    let vertices: usize = groups.values().map(|g| g.vertices.len()).sum();
    let _ = writeln!(
        report,
        "{}: {} groups ({}), {vertices} vertices",
        req.mesh.display(),
        groups.len(),
        groups.keys().cloned().collect::<Vec<_>>().join(", ")
    );
    let mut ask = ask;
    let gltf = file_up == UpAxis::Y;
    let unit = choose_unit(req, &groups, gltf, &mut ask, &mut report)?;
    let (up, rest_rpy) = choose_rest(req, &groups, unit, file_up, &mut ask, &mut report)?;
    let file = object_file(req, &groups, unit, up, file_up, rest_rpy)?;
    write_object(&toml_path, &file, &report)?;
    let object = ObjectSpec::load(&toml_path)?;
    let png = req.out.join(format!("{}.png", req.name));
    crate::tools::preview::write_part_png(&object, &png)?;
    for p in &object.parts {
        let _ = writeln!(
            report,
            "part {}: {} convex pieces, {:.0} g",
            p.name,
            p.shapes.len(),
            p.mass * 1e3
        );
    }
    let total: f64 = object.parts.iter().map(|p| p.mass).sum();
    let _ = writeln!(
        report,
        "mass {:.0} g from {:.0} kg/m³ (--density: water 1000, ABS 1050, ceramic 2400, glass 2500, steel 7850; \
         a hollow object's mass needs its walls in the mesh)",
        total * 1e3,
        req.density
    );
    if !(0.005..=2.5).contains(&total) {
        let _ = writeln!(
            report,
            "warning: {:.0} g is outside the library's 5 g – 2.5 kg: check the unit and --density",
            total * 1e3
        );
    }
    let _ = writeln!(
        report,
        "to fill in: synonyms of the object and of each part (2–4 each; prompts use them), friction ({})",
        req.friction
    );
    Ok(Imported {
        toml: toml_path,
        png,
        report,
    })
}

fn check_request(req: &ImportRequest) -> Result<()> {
    let bad = |field: &str, expected: &str| Err(Error::invalid(&req.mesh, field, expected));
    let plain = |s: &str| {
        !s.is_empty()
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    };
    if !plain(&req.name) {
        return bad("--name", "a plain name (letters, digits, _ and -)");
    }
    if !(req.density > 1.0 && req.density < 25_000.0) {
        return bad("--density", "a density from 1 to 25000 kg/m³");
    }
    if !(0.0..=2.0).contains(&req.friction) {
        return bad("--friction", "a friction coefficient from 0 to 2");
    }
    Ok(())
}

/// The largest side of the groups' bounding box, in file units.
fn extent(groups: &BTreeMap<String, TriMesh>) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for (l, h) in groups.values().map(TriMesh::bounds) {
        for k in 0..3 {
            lo[k] = lo[k].min(l[k]);
            hi[k] = hi[k].max(h[k]);
        }
    }
    (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max)
}

/// The unit: the flag's, else the one reading of the largest extent that makes a plausible household
/// object (narrowed to typical sizes when several do), else asked.
fn choose_unit(
    req: &ImportRequest,
    groups: &BTreeMap<String, TriMesh>,
    gltf: bool,
    ask: &mut Option<Asker>,
    report: &mut String,
) -> Result<Unit> {
    let e = extent(groups);
    if let Some(u) = req.unit {
        let _ = writeln!(
            report,
            "unit: {} (--unit): {:.1} cm across",
            u.name(),
            e * u.metres() * 100.0
        );
        return Ok(u);
    }
    let within = |u: &Unit, (lo, hi): (f64, f64)| (lo..=hi).contains(&(e * u.metres()));
    let readings = |us: &[Unit]| {
        us.iter()
            .map(|u| format!("{:.1} cm as {}", e * u.metres() * 100.0, u.name()))
            .collect::<Vec<_>>()
    };
    let candidates: Vec<Unit> = if gltf && within(&Unit::M, PLAUSIBLE) {
        vec![Unit::M]
    } else {
        let plausible: Vec<Unit> = Unit::ALL
            .into_iter()
            .filter(|u| within(u, PLAUSIBLE))
            .collect();
        let typical: Vec<Unit> = plausible
            .iter()
            .copied()
            .filter(|u| within(u, TYPICAL))
            .collect();
        let metric: Vec<Unit> = typical.iter().copied().filter(|u| *u != Unit::In).collect();
        if plausible.len() <= 1 {
            plausible
        } else if metric.len() == 1 {
            metric
        } else if typical.len() == 1 {
            typical
        } else {
            plausible
        }
    };
    let chosen = match candidates.as_slice() {
        [u] => *u,
        _ => {
            let choices = if candidates.is_empty() {
                Unit::ALL.to_vec()
            } else {
                candidates.clone()
            };
            let labels = readings(&choices);
            let what = format!("unit ({e:.4} units across)");
            let q = Question {
                what: &what,
                choices: &labels,
                flag: "--unit m|cm|mm|in",
            };
            match ask.as_mut().and_then(|a| a(&q)) {
                Some(k) if k < choices.len() => choices[k],
                _ => return Err(ambiguous(&req.mesh, &q)),
            }
        }
    };
    let _ = writeln!(
        report,
        "unit: {} — the largest extent, {e:.4} units, reads as {} (a household object is {}–{} cm)",
        chosen.name(),
        readings(&Unit::ALL).join(", "),
        PLAUSIBLE.0 * 100.0,
        PLAUSIBLE.1 * 100.0
    );
    Ok(chosen)
}

fn ambiguous(path: &Path, q: &Question) -> Error {
    Error::Ambiguous {
        path: path.to_path_buf(),
        what: q.what.to_string(),
        choices: q.choices.join(", "),
        flag: q.flag.to_string(),
    }
}

/// The centre of mass of uniform-density groups: each closed group by its own volume, a group that is
/// not a closed surface by its convex hull's.
fn centre_of_mass(groups: &[TriMesh]) -> Point3<f64> {
    let (mut mass, mut moment) = (0.0, Vector3::zeros());
    for g in groups {
        let hull = hull_volume(g);
        let (v, c) = match g.volume_and_centroid() {
            closed if closed.0 > 0.05 * hull.0 => closed,
            _ => hull,
        };
        mass += v;
        moment += c.coords * v;
    }
    if mass > 0.0 {
        Point3::from(moment / mass)
    } else {
        Point3::origin()
    }
}

fn hull_volume(g: &TriMesh) -> (f64, Point3<f64>) {
    let pts: Vec<_> = g
        .vertices
        .iter()
        .map(|p| parry3d::math::Vector::new(p[0] as f32, p[1] as f32, p[2] as f32))
        .collect();
    match parry3d::shape::SharedShape::convex_hull(&pts) {
        Some(h) => {
            let m = h.mass_properties(1.0);
            let c = m.local_com;
            (
                m.mass() as f64,
                Point3::new(c.x as f64, c.y as f64, c.z as f64),
            )
        }
        None => (0.0, Point3::origin()),
    }
}

/// The axis `up` in the file's own coordinates.
fn up_vector(up: UpAxis) -> Vector3<f64> {
    match up {
        UpAxis::Z => Vector3::z(),
        UpAxis::Y => Vector3::y(),
    }
}

/// The up axis and the rest rotation: the flag's axis upright, else the stable face chosen as the
/// module doc says (asked about when two unrelated faces are about as likely).
fn choose_rest(
    req: &ImportRequest,
    groups: &BTreeMap<String, TriMesh>,
    unit: Unit,
    file_up: UpAxis,
    ask: &mut Option<Asker>,
    report: &mut String,
) -> Result<(UpAxis, [f64; 3])> {
    if let Some(up) = req.up {
        let _ = writeln!(
            report,
            "up: {} (--up), standing as the file has it",
            up.name()
        );
        return Ok((up, [0.0; 3]));
    }
    // In the file's own axes, scaled to metres.
    let scaled: Vec<TriMesh> = groups
        .values()
        .map(|g| mesh::in_object_frame(g.clone(), unit.metres(), UpAxis::Z))
        .collect();
    let points: Vec<Point3<f64>> = scaled
        .iter()
        .flat_map(|g| g.vertices.iter().map(|v| Point3::from(*v)))
        .collect();
    let faces = rest_faces(&points, &centre_of_mass(&scaled));
    let Some(best) = faces.first() else {
        return Err(Error::Mesh {
            path: req.mesh.clone(),
            message: "its vertices span no volume: nothing to rest on".into(),
        });
    };
    let describe = |f: &RestFace| {
        format!(
            "down [{:.2}, {:.2}, {:.2}] ({:.0} % of directions, centre of mass {:.0} mm up)",
            f.down.x,
            f.down.y,
            f.down.z,
            f.share * 100.0,
            f.com_height * 1e3
        )
    };
    let along = |f: &RestFace, axis: Vector3<f64>| f.down.dot(&-axis) > 2f64.to_radians().cos();
    // Upright as authored: +z or +y up (the two conventions), the file format's own first.
    let other = match file_up {
        UpAxis::Z => UpAxis::Y,
        UpAxis::Y => UpAxis::Z,
    };
    let authored = [file_up, other].into_iter().find_map(|up| {
        faces
            .iter()
            .find(|f| along(f, up_vector(up)) && f.share >= 0.5 * best.share)
    });
    let chosen = match authored {
        Some(f) => f.clone(),
        None => {
            // A face as likely as the best with its centre of mass as high is its mirror image (a
            // box's two large faces): the same pose, not a question.
            let mirror = |f: &RestFace| {
                (f.share - best.share).abs() <= 0.01 * best.share
                    && (f.com_height - best.com_height).abs() <= 1e-3
            };
            let close: Vec<&RestFace> = faces
                .iter()
                .take(3)
                .filter(|f| f.share >= 0.9 * best.share && (std::ptr::eq(*f, best) || !mirror(f)))
                .collect();
            if close.len() > 1 {
                let labels: Vec<String> = close.iter().map(|f| describe(f)).collect();
                let q = Question {
                    what: "resting face",
                    choices: &labels,
                    flag: "--up y|z (the file's axis that points up)",
                };
                match ask.as_mut().and_then(|a| a(&q)) {
                    Some(k) if k < close.len() => close[k].clone(),
                    _ => return Err(ambiguous(&req.mesh, &q)),
                }
            } else {
                best.clone()
            }
        }
    };
    let (up, rpy) = rest_from_face(&chosen, file_up, &along);
    let next: Vec<String> = faces
        .iter()
        .filter(|f| **f != chosen)
        .take(2)
        .map(describe)
        .collect();
    let _ = writeln!(
        report,
        "up: {}, rest_rpy [{:.3}, {:.3}, {:.3}] — resting on the hull face {}{}; next: {}",
        up.name(),
        rpy[0],
        rpy[1],
        rpy[2],
        describe(&chosen),
        if authored.is_some() {
            ", upright as authored"
        } else {
            ""
        },
        if next.is_empty() {
            "none".into()
        } else {
            next.join("; ")
        }
    );
    Ok((up, rpy))
}

/// The object file's `up` and `rest_rpy` that put `face` on the table: an axis when the face is
/// square to one, else the file's axis and a rotation.
fn rest_from_face(
    face: &RestFace,
    file_up: UpAxis,
    along: &dyn Fn(&RestFace, Vector3<f64>) -> bool,
) -> (UpAxis, [f64; 3]) {
    for up in [UpAxis::Z, UpAxis::Y] {
        if along(face, up_vector(up)) {
            return (up, [0.0; 3]);
        }
    }
    // The face's normal in the object frame the file's axis gives, turned to point down.
    let d = face.down;
    let down = match file_up {
        UpAxis::Z => d,
        UpAxis::Y => Vector3::new(d.x, -d.z, d.y),
    };
    let r = UnitQuaternion::rotation_between(&down, &-Vector3::z()).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    let (roll, pitch, yaw) = r.euler_angles();
    // Rounded to a micro-radian; + 0.0 writes -0 as 0.
    (
        file_up,
        [roll, pitch, yaw].map(|a| (a * 1e6).round() / 1e6 + 0.0),
    )
}

/// The object file: one part per group (or per `--part` name), the object's density, the mesh.
fn object_file(
    req: &ImportRequest,
    groups: &BTreeMap<String, TriMesh>,
    unit: Unit,
    up: UpAxis,
    file_up: UpAxis,
    rest_rpy: [f64; 3],
) -> Result<ObjectFile> {
    for (group, _) in &req.parts {
        if !groups.contains_key(group) {
            return Err(Error::invalid(
                &req.mesh,
                "--part",
                format!(
                    "GROUP=name with a group of the mesh ({}), not `{group}`",
                    groups.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            ));
        }
    }
    // Part names in the groups' order, each with the groups it takes.
    let mut named: Vec<(String, Vec<String>)> = Vec::new();
    for group in groups.keys() {
        let name = req
            .parts
            .iter()
            .find(|(g, _)| g == group)
            .map_or(group.clone(), |(_, n)| n.clone());
        match named.iter_mut().find(|(n, _)| *n == name) {
            Some((_, gs)) => gs.push(group.clone()),
            None => named.push((name, vec![group.clone()])),
        }
    }
    let parts = named
        .into_iter()
        .map(|(name, gs)| PartFile {
            // A part that is its own one group needs no list.
            mesh_groups: if gs == [name.clone()] { Vec::new() } else { gs },
            name,
            synonyms: Vec::new(),
            mass: None,
            density: None,
            friction: None,
            albedo: None,
            region: None,
            meshes: Vec::new(),
            shapes: Vec::new(),
        })
        .collect();
    Ok(ObjectFile {
        name: req.name.clone(),
        category: req.category.clone().unwrap_or_else(|| req.name.clone()),
        synonyms: Vec::new(),
        friction: req.friction,
        restitution: 0.0,
        albedo: 0.5,
        density: Some(req.density),
        rest_rpy,
        mesh: Some(MeshSource {
            file: relative_path(&req.mesh, &req.out),
            package: None,
            scale: unit.metres(),
            up: (up != file_up).then_some(up),
            decomposer: req.decomposer,
            threshold: None,
            max_pieces: None,
            resolution: None,
            pose: None,
        }),
        parts,
    })
}

/// `target` as seen from the folder `base` (both made absolute), else `target` absolute.
fn relative_path(target: &Path, base: &Path) -> PathBuf {
    let absolute = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (t, b) = (absolute(target), absolute(base));
    let (tc, bc): (Vec<_>, Vec<_>) = (t.components().collect(), b.components().collect());
    let common = tc.iter().zip(&bc).take_while(|(x, y)| x == y).count();
    if common == 0 {
        return t;
    }
    let mut out = PathBuf::new();
    for _ in common..bc.len() {
        out.push("..");
    }
    for c in &tc[common..] {
        out.push(c);
    }
    out
}

fn write_object(path: &Path, file: &ObjectFile, report: &str) -> Result<()> {
    let text = toml::to_string(file).map_err(|e| Error::Toml {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut header = String::from("# Written by `partgrasp objects import`; what it detected:\n");
    for line in report.lines() {
        let _ = writeln!(header, "# {line}");
    }
    header.push_str("# Fill in the synonyms (2-4 per part and for the object): prompts and segmenters use them.\n");
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|source| Error::Write {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    std::fs::write(path, format!("{header}{text}")).map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })
}
