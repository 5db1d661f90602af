//! `partgrasp objects triangulate`: an object of primitives written out as the mesh asset a user would
//! bring — one OBJ group per part, facets of a chosen edge length — and an object file that imports it.
//! The mesh twin of a library object goes through every step a real mesh does (OBJ reading, convex
//! decomposition, the camera seeing triangles), so comparing the two isolates the import path
//! (`scenarios/grasp20-mesh.toml`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::base::error::{Error, Result};
use crate::model::scene::decompose::TriMesh;
use crate::model::scene::mesh::MeshSource;
use crate::model::scene::{ObjectFile, ObjectSpec};

/// Facets a curved primitive gets around so its edges are about `edge` long (at least 12).
fn sections(shape: &parry3d::shape::SharedShape, edge: f64) -> u32 {
    let radius = if let Some(c) = shape.as_cylinder() {
        c.radius
    } else if let Some(c) = shape.as_capsule() {
        c.radius
    } else if let Some(b) = shape.as_ball() {
        b.radius
    } else {
        return 12;
    } as f64;
    ((std::f64::consts::TAU * radius / edge).ceil() as u32).clamp(12, 512)
}

/// Each part's shapes as one surface (overlapping closed shells, as a modeller's union would leave
/// them before a boolean), split to edges of at most `edge` metres.
pub fn part_meshes(object: &ObjectSpec, edge: f64) -> Vec<(String, TriMesh)> {
    object
        .parts
        .iter()
        .map(|part| {
            let mut mesh = TriMesh::of_shapes(&part.shapes, |s| sections(s, edge));
            mesh.subdivide(edge);
            (part.name.clone(), mesh)
        })
        .collect()
}

/// The OBJ text of `groups` (one `g` per part; coordinates in metres to 10 µm).
pub fn obj_text(header: &str, groups: &[(String, TriMesh)]) -> String {
    let mut out = String::new();
    for line in header.lines() {
        let _ = writeln!(out, "# {line}");
    }
    let mut base = 1;
    for (name, m) in groups {
        let _ = writeln!(out, "g {name}");
        for v in &m.vertices {
            let _ = writeln!(out, "v {:.5} {:.5} {:.5}", v[0], v[1], v[2]);
        }
        for t in &m.triangles {
            let _ = writeln!(out, "f {} {} {}", t[0] + base, t[1] + base, t[2] + base);
        }
        base += m.vertices.len() as u32;
    }
    out
}

/// Writes `<out>/<name>.obj` and `<out>/<name>.toml` for the object file at `path`; returns both.
pub fn triangulate(path: &Path, edge: f64, out: &Path) -> Result<(PathBuf, PathBuf)> {
    if !(edge > 1e-4 && edge < 0.1) {
        return Err(Error::invalid(
            path,
            "edge",
            "an edge length from 0.1 mm to 100 mm",
        ));
    }
    let object = ObjectSpec::load(path)?;
    let mut file = ObjectFile::load(path)?;
    if file.mesh.is_some() {
        return Err(Error::invalid(
            path,
            "mesh",
            "an object of primitives (this one imports a mesh already)",
        ));
    }
    let stem = path
        .file_stem()
        .map_or("object".into(), |s| s.to_string_lossy().to_string());
    let groups = part_meshes(&object, edge);
    let obj = out.join(format!("{stem}.obj"));
    let header = format!(
        "{} triangulated from {} by `partgrasp objects triangulate` ({:.1} mm edges); one group per part",
        file.name,
        path.display(),
        edge * 1e3
    );
    file.mesh = Some(MeshSource {
        file: PathBuf::from(format!("{stem}.obj")),
        package: None,
        scale: 1.0,
        up: None,
        decomposer: None,
        threshold: None,
        max_pieces: None,
        resolution: None,
        pose: None,
    });
    for p in &mut file.parts {
        p.shapes.clear();
        p.mesh_groups.clear();
    }
    let toml_text = toml::to_string(&file).map_err(|e| Error::Toml {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let toml_path = out.join(format!("{stem}.toml"));
    let write = |p: &Path, text: String| {
        std::fs::create_dir_all(out)
            .and_then(|()| std::fs::write(p, text))
            .map_err(|source| Error::Write {
                path: p.to_path_buf(),
                source,
            })
    };
    write(&obj, obj_text(&header, &groups))?;
    write(&toml_path, format!("# {header}\n{toml_text}"))?;
    Ok((obj, toml_path))
}
