//! Imported meshes as objects: OBJ groups/objects (`tobj`) or glTF/GLB named nodes/meshes (`gltf`)
//! become parts; an STL file (`stl_io`) is one group named after the file, which boxes
//! ([`super::region`]) can cut into parts. The file may come from a PyPI package ([`super::package`]).
//! Each part keeps two geometries, as simulators with real assets do: its triangles as the surface the
//! camera sees, and their convex decomposition ([`super::decompose`], CoACD by default)
//! as what the engines collide and integrate mass over (a triangle mesh cannot carry mass or collide
//! robustly with other meshes in rapier).
//!
//! CoACD takes 0.1 s to ~2 min per object (a teapot's 10 pieces: 110 s), so decompositions are cached
//! on disk, keyed by the part's geometry after scale and axes and by the method's settings. The cache
//! lives in `$PARTGRASP_CACHE_DIR`, else `$XDG_CACHE_HOME/partgrasp`, else `~/.cache/partgrasp`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix4, Point3};
use parry3d::shape::SharedShape;
use serde::{Deserialize, Serialize};

use super::decompose::{self, Method, Refused, Settings, TriMesh};
use super::region::{self, Region};

use crate::base::error::{Error, Result};
use crate::base::math::{Iso, PoseSpec};

/// Which axis of the file points up. glTF's convention is +y; OBJ has none (we default to +z).
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    Y,
    Z,
}

impl UpAxis {
    pub fn name(self) -> &'static str {
        match self {
            UpAxis::Y => "y",
            UpAxis::Z => "z",
        }
    }
}

/// `mesh = { file = "drill.glb", scale = 0.001 }` in an object file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MeshSource {
    /// Relative to the object file (or, with `package`, a path inside the package). `.obj`, `.stl`,
    /// `.glb` or `.gltf` (with its buffers in files, not data URIs).
    pub file: PathBuf,
    /// A pinned PyPI requirement (`"MyoSuite==2.2.0"`) whose wheel holds `file`: fetched with pip into
    /// the cache on first use ([`super::package`]), so an object file can name a public asset without
    /// the asset being committed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub package: Option<String>,
    /// Multiplies every coordinate: 0.001 for a file in millimetres.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub scale: f64,
    /// Defaults to `y` for glTF (its convention), `z` for OBJ and STL.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up: Option<UpAxis>,
    /// How the parts are made convex: `coacd` (the default) or `vhacd` (no native library).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decomposer: Option<Method>,
    /// CoACD's concavity threshold (0.05 unless given): smaller follows the surface more closely.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
    /// Most convex pieces per part (CoACD; no limit unless given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_pieces: Option<u32>,
    /// VHACD voxel resolution (64 unless given): higher follows concavities more closely, slower.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resolution: Option<u32>,
    /// Where the file's frame sits in the object frame, applied after `scale` and `up`: a part's
    /// own mesh placed as its asset's MJCF places it (`pos`, `euler`), the way asset packages that
    /// ship one STL per part assemble an object.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseSpec>,
}

impl MeshSource {
    /// The decomposition settings the file asks for, defaults filled in.
    pub fn settings(&self) -> Settings {
        let d = Settings::default();
        Settings {
            method: self.decomposer.unwrap_or(d.method),
            threshold: self.threshold.unwrap_or(d.threshold),
            resolution: self.resolution.unwrap_or(d.resolution),
            max_pieces: self.max_pieces.unwrap_or(d.max_pieces),
        }
    }
}

fn one() -> f64 {
    1.0
}
fn is_one(v: &f64) -> bool {
    *v == 1.0
}

/// One group of a mesh file, imported: its surface and its convex pieces, object frame.
pub struct ImportedGroup {
    /// The triangles as the file has them (after scale and axes): what the camera sees.
    pub surface: TriMesh,
    /// The valid convex pieces: what the engines simulate.
    pub pieces: Vec<(Iso, SharedShape)>,
    /// Pieces the decomposer made that no engine would take (left out).
    pub refused: Vec<Refused>,
}

/// Parts decomposed from one mesh file, taken out one by one while the object's parts are built.
pub struct ImportedMesh {
    pub file: PathBuf,
    groups: BTreeMap<String, ImportedGroup>,
    /// What each part with a `region` cut out of its groups, by part name.
    regions: BTreeMap<String, ImportedGroup>,
}

/// A part's `region`: the box, the groups it cuts (all of the file's when empty) and the field errors
/// name (`parts[1].region`).
pub struct RegionClaim<'a> {
    pub part: &'a str,
    pub groups: &'a [String],
    pub region: Region,
    pub field: String,
}

impl ImportedMesh {
    pub fn take(&mut self, name: &str) -> Option<ImportedGroup> {
        self.groups.remove(name)
    }
    /// What the part `name`'s region cut out (once).
    pub fn take_region(&mut self, name: &str) -> Option<ImportedGroup> {
        self.regions.remove(name)
    }
    /// Groups not taken yet.
    pub fn names(&self) -> Vec<String> {
        self.groups.keys().cloned().collect()
    }
}

/// Triangles of one named group, as the file has them.
type Group = TriMesh;

pub fn cache_dir() -> Option<PathBuf> {
    let env = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    env("PARTGRASP_CACHE_DIR")
        .or_else(|| env("XDG_CACHE_HOME").map(|d| d.join("partgrasp")))
        .or_else(|| env("HOME").map(|d| d.join(".cache").join("partgrasp")))
}

/// Most vertices one mesh file may hold (all groups): a scanned object decimated for grasping has
/// 10⁴–10⁵; ten million would take gigabytes and hours to decompose.
pub const MAX_MESH_VERTICES: usize = 2_000_000;
/// Deepest glTF node hierarchy followed: real scenes nest a handful of levels; a node graph that is not
/// a tree (a node among its own descendants) would otherwise be walked forever.
pub const MAX_GLTF_DEPTH: usize = 64;

/// The groups' vertices are finite and at most [`MAX_MESH_VERTICES`] in all.
fn check_vertices(groups: &BTreeMap<String, Group>) -> std::result::Result<(), String> {
    let total: usize = groups.values().map(|g| g.vertices.len()).sum();
    if total > MAX_MESH_VERTICES {
        return Err(format!(
            "{total} vertices, more than the {MAX_MESH_VERTICES} a mesh may have (decimate it)"
        ));
    }
    for (name, g) in groups {
        if let Some(i) = g
            .vertices
            .iter()
            .position(|v| v.iter().any(|c| !c.is_finite()))
        {
            return Err(format!(
                "vertex {i} of group `{name}` is not finite: {:?}",
                g.vertices[i]
            ));
        }
    }
    Ok(())
}

/// Reads the named groups of a mesh file's bytes (`file` gives the format by its extension and anchors
/// a glTF's buffers) without decomposing them: how many groups, and how many vertices in all.
pub fn parse_mesh(bytes: &[u8], file: &Path) -> Result<(usize, usize)> {
    let ext = file
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let groups = match ext.as_deref() {
        Some("obj") => read_obj(bytes),
        Some("stl") => read_stl(bytes, file),
        Some("glb") | Some("gltf") => read_gltf(bytes, file),
        _ => Err("not a .obj, .stl, .glb or .gltf file".to_string()),
    }
    .and_then(|g| check_vertices(&g).map(|()| g))
    .map_err(|message| Error::Mesh {
        path: file.to_path_buf(),
        message,
    })?;
    Ok((
        groups.len(),
        groups.values().map(|g| g.vertices.len()).sum(),
    ))
}

/// The named groups of a mesh file as the file has them (no scale, no axes), and the file format's up
/// axis (+y for glTF, +z for OBJ and STL). `object_file` and `field` (`mesh`) name the field in errors
/// (`mesh.file`).
pub fn read_groups(
    file: &Path,
    object_file: &Path,
    field: &str,
) -> Result<(BTreeMap<String, TriMesh>, UpAxis)> {
    let mesh_err = |message: String| Error::Mesh {
        path: file.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(file).map_err(|source| Error::Io {
        path: file.to_path_buf(),
        source,
    })?;
    let ext = file
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let (groups, default_up) = match ext.as_deref() {
        Some("obj") => (read_obj(&bytes).map_err(mesh_err)?, UpAxis::Z),
        Some("stl") => (read_stl(&bytes, file).map_err(mesh_err)?, UpAxis::Z),
        Some("glb") | Some("gltf") => (read_gltf(&bytes, file).map_err(mesh_err)?, UpAxis::Y),
        _ => {
            return Err(Error::invalid(
                object_file,
                format!("{field}.file"),
                "a .obj, .stl, .glb or .gltf file",
            ))
        }
    };
    if groups.is_empty() {
        return Err(mesh_err(
            "no named group, object, node or mesh with triangles".into(),
        ));
    }
    check_vertices(&groups).map_err(mesh_err)?;
    Ok((groups, default_up))
}

/// Reads `src`'s file (fetching its package first if it names one), cuts the parts' regions out of its
/// groups in the claims' order, and decomposes every region and every group left. `field` is where
/// `src` sits in the object file (`mesh`, `parts[2].meshes[0]`), for errors.
pub fn import(
    src: &MeshSource,
    object_file: &Path,
    field: &str,
    claims: &[RegionClaim],
) -> Result<ImportedMesh> {
    let file = match &src.package {
        Some(req) => super::package::file(req, &src.file).map_err(|message| {
            Error::invalid(
                object_file,
                format!("{field}.package"),
                format!("PyPI's {req} holding {}: {message}", src.file.display()),
            )
        })?,
        None => object_file
            .parent()
            .unwrap_or(Path::new("."))
            .join(&src.file),
    };
    if !file.is_file() {
        return Err(Error::invalid(
            object_file,
            format!("{field}.file"),
            format!(
                "a mesh file, relative to the object file ({} is none)",
                file.display()
            ),
        ));
    }
    if !(src.scale > 0.0 && src.scale.is_finite()) {
        return Err(Error::invalid(
            object_file,
            format!("{field}.scale"),
            "a positive number",
        ));
    }
    let (groups, default_up) = read_groups(&file, object_file, field)?;
    let up = src.up.unwrap_or(default_up);
    let settings = src.settings();
    if !(8..=256).contains(&settings.resolution) {
        return Err(Error::invalid(
            object_file,
            format!("{field}.resolution"),
            "a VHACD resolution from 8 to 256",
        ));
    }
    let placed = src.pose.as_ref().map(PoseSpec::to_iso);
    let mut groups: BTreeMap<String, TriMesh> = groups
        .into_iter()
        .map(|(name, g)| {
            let g = in_object_frame(g, src.scale, up);
            let g = match &placed {
                Some(pose) => moved(g, pose),
                None => g,
            };
            (name, g)
        })
        .collect();
    let cut = cut_regions(&mut groups, claims, object_file)?;
    let decomposer = decompose::decomposer(&settings);
    let cache = cache_dir();
    let decompose_all = |meshes: BTreeMap<String, TriMesh>, what: &str| {
        meshes
            .into_iter()
            .map(|(name, surface)| {
                let g = decompose_group(decomposer.as_ref(), surface, cache.as_deref(), &settings)
                    .map_err(|message| Error::Mesh {
                        path: file.clone(),
                        message: format!("{what} `{name}`: {message}"),
                    })?;
                Ok((name, g))
            })
            .collect::<Result<BTreeMap<_, _>>>()
    };
    let regions = decompose_all(cut, "the region of part")?;
    let groups = decompose_all(groups, "group")?;
    Ok(ImportedMesh {
        file,
        groups,
        regions,
    })
}

/// A part's own mesh file (`parts[i].meshes[k]`, named by `field`): the file it read and every group
/// of it, decomposed.
pub fn import_all(
    src: &MeshSource,
    object_file: &Path,
    field: &str,
) -> Result<(PathBuf, Vec<ImportedGroup>)> {
    let imported = import(src, object_file, field, &[])?;
    Ok((imported.file, imported.groups.into_values().collect()))
}

/// Moves each claim's triangles out of its groups into a mesh of its own (by part name); groups left
/// with no triangle are dropped. A region that holds no triangle is an error: its box is wrong.
fn cut_regions(
    groups: &mut BTreeMap<String, TriMesh>,
    claims: &[RegionClaim],
    object_file: &Path,
) -> Result<BTreeMap<String, TriMesh>> {
    let mut cut = BTreeMap::new();
    for c in claims {
        let mut taken = TriMesh::default();
        for (name, g) in groups.iter_mut() {
            if !c.groups.is_empty() && !c.groups.contains(name) {
                continue;
            }
            let (inside, rest) = region::split(g, &c.region);
            append(&mut taken, inside);
            *g = rest;
        }
        if taken.triangles.is_empty() {
            let scope = if c.groups.is_empty() {
                "the mesh".to_string()
            } else {
                format!("group(s) {}", c.groups.join(", "))
            };
            return Err(Error::invalid(
                object_file,
                &c.field,
                format!(
                    "a box holding the centroid of at least one triangle still free in {scope} \
                     (object frame: metres, z up, before rest_rpy)"
                ),
            ));
        }
        cut.insert(c.part.to_string(), taken);
        groups.retain(|_, g| !g.triangles.is_empty());
    }
    Ok(cut)
}

fn append(to: &mut TriMesh, from: TriMesh) {
    let base = to.vertices.len() as u32;
    to.vertices.extend(from.vertices);
    to.triangles
        .extend(from.triangles.into_iter().map(|t| t.map(|i| base + i)));
}

fn decompose_group(
    decomposer: &dyn decompose::Decomposer,
    surface: TriMesh,
    cache: Option<&Path>,
    settings: &Settings,
) -> std::result::Result<ImportedGroup, String> {
    let d = decompose::decompose_cached(decomposer, &surface, cache)
        .map_err(|why| format!("{} decomposition failed: {why}", settings.method.name()))?;
    let pieces: Vec<_> = d
        .pieces
        .into_iter()
        .map(|p| (Iso::identity(), p.shape))
        .collect();
    if pieces.is_empty() {
        return Err("has no volume to decompose (is it a closed surface?)".into());
    }
    Ok(ImportedGroup {
        surface,
        pieces,
        refused: d.refused,
    })
}

/// A group in the object frame: scaled to metres, z up.
pub fn in_object_frame(mut g: Group, scale: f64, up: UpAxis) -> TriMesh {
    for v in &mut g.vertices {
        let [x, y, z] = *v;
        let [x, y, z] = match up {
            UpAxis::Z => [x, y, z],
            // +90° about x: file +y becomes our +z.
            UpAxis::Y => [x, -z, y],
        };
        *v = [x * scale, y * scale, z * scale];
    }
    g
}

/// `g` moved by `pose` (object_from_file).
fn moved(mut g: TriMesh, pose: &Iso) -> TriMesh {
    for v in &mut g.vertices {
        let p = pose * Point3::new(v[0], v[1], v[2]);
        *v = [p.x, p.y, p.z];
    }
    g
}

fn read_obj(bytes: &[u8]) -> std::result::Result<BTreeMap<String, Group>, String> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _materials) = tobj::load_obj_buf(&mut &bytes[..], &options, |_| {
        // Materials do not matter to geometry; a missing .mtl is not an error.
        Ok(Default::default())
    })
    .map_err(|e| format!("not a valid OBJ file: {e}"))?;
    let mut groups: BTreeMap<String, Group> = BTreeMap::new();
    for m in models {
        if m.mesh.indices.is_empty() {
            continue;
        }
        let g = groups.entry(m.name.clone()).or_default();
        if g.vertices.len() + m.mesh.positions.len() / 3 > MAX_MESH_VERTICES {
            return Err(format!(
                "more than the {MAX_MESH_VERTICES} vertices a mesh may have (decimate it)"
            ));
        }
        let base = g.vertices.len() as u32;
        g.vertices.extend(
            m.mesh
                .positions
                .chunks_exact(3)
                .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]),
        );
        g.triangles.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|t| [base + t[0], base + t[1], base + t[2]]),
        );
    }
    Ok(groups)
}

/// An STL file (binary or ASCII) as one group named after the file's stem: the format has no groups.
fn read_stl(bytes: &[u8], file: &Path) -> std::result::Result<BTreeMap<String, Group>, String> {
    // Both callers bound the vertices and check them finite (`check_vertices`).
    let mesh = stl_io::read_stl(&mut std::io::Cursor::new(bytes))
        .map_err(|e| format!("not a valid STL file: {e}"))?;
    let name = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mesh".into());
    let group = Group {
        vertices: mesh
            .vertices
            .iter()
            .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64])
            .collect(),
        triangles: mesh
            .faces
            .iter()
            .map(|f| f.vertices.map(|i| i as u32))
            .collect(),
    };
    let mut groups = BTreeMap::new();
    if !group.triangles.is_empty() {
        groups.insert(name, group);
    }
    Ok(groups)
}

/// A GLB's 12-byte header must announce a length that covers itself and no more than the file: the
/// `gltf` crate subtracts 12 from it unchecked (a length under 12 underflowed; found by tests/fuzz.rs,
/// `a_glb_whose_header_length_is_under_twelve_is_refused_not_a_panic`).
fn check_glb_header(bytes: &[u8]) -> std::result::Result<(), String> {
    let Some(length) = bytes.get(8..12) else {
        return Err(format!(
            "a GLB header is 12 bytes; the file has {}",
            bytes.len()
        ));
    };
    let length = u32::from_le_bytes([length[0], length[1], length[2], length[3]]) as usize;
    if !(12..=bytes.len()).contains(&length) {
        return Err(format!(
            "the GLB header gives a length of {length} bytes; the file has {}",
            bytes.len()
        ));
    }
    Ok(())
}

/// The glTF document of a `.gltf` or `.glb`, validated. `gltf-json` 1.4.1's validation indexes a
/// primitive's POSITION accessor before checking that it exists (an empty `accessors` array panicked:
/// `a_glb_whose_position_accessor_is_missing_is_refused_not_a_panic`), so those references are checked
/// first; a panic left in the library is still caught and reported as an error for the file.
fn gltf_document(bytes: &[u8]) -> std::result::Result<gltf::Gltf, String> {
    let json: Vec<u8> = if bytes.starts_with(b"glTF") {
        check_glb_header(bytes)?;
        gltf::Glb::from_slice(bytes)
            .map_err(|e| format!("not a valid GLB: {e}"))?
            .json
            .into_owned()
    } else {
        bytes.to_vec()
    };
    let doc: serde_json::Value =
        serde_json::from_slice(&json).map_err(|e| format!("not a valid glTF: {e}"))?;
    let accessors = doc["accessors"].as_array().map_or(0, Vec::len);
    let meshes = doc["meshes"].as_array().map(Vec::as_slice).unwrap_or(&[]);
    for (m, mesh) in meshes.iter().enumerate() {
        let prims = mesh["primitives"]
            .as_array()
            .map(Vec::as_slice)
            .unwrap_or(&[]);
        for (p, prim) in prims.iter().enumerate() {
            let refs = prim["attributes"]
                .as_object()
                .into_iter()
                .flat_map(|a| a.values())
                .chain(prim.get("indices"));
            for r in refs {
                if r.as_u64().is_none_or(|i| (i as usize) >= accessors) {
                    return Err(format!(
                        "mesh {m} primitive {p} refers to accessor {r}, of {accessors}"
                    ));
                }
            }
        }
    }
    std::panic::catch_unwind(|| gltf::Gltf::from_slice(bytes))
        .map_err(|_| "the glTF reader failed on this file (a malformed document)".to_string())?
        .map_err(|e| format!("not a valid glTF/GLB: {e}"))
}

/// The accessor types the glTF reader assumes: positions float VEC3, indices unsigned SCALAR. The
/// `gltf` crate does not check them and reaches `unreachable!()` on float indices (found by
/// tests/fuzz.rs: `a_glb_with_float_indices_is_refused_not_a_panic`), and underflows on an empty
/// accessor.
fn check_accessors(prim: &gltf::Primitive, node: usize) -> std::result::Result<(), String> {
    use gltf::accessor::{DataType, Dimensions};
    if let Some(p) = prim.get(&gltf::Semantic::Positions) {
        if p.data_type() != DataType::F32 || p.dimensions() != Dimensions::Vec3 {
            return Err(format!(
                "node `{node}`: POSITION must be float VEC3, not {:?} {:?}",
                p.data_type(),
                p.dimensions()
            ));
        }
    }
    // An accessor of count 0 underflows `count - 1` inside the crate's reader (found by tests/fuzz.rs).
    for a in prim
        .get(&gltf::Semantic::Positions)
        .into_iter()
        .chain(prim.indices())
    {
        if a.count() == 0 {
            return Err(format!(
                "node `{node}`: accessor {} holds no elements",
                a.index()
            ));
        }
    }
    if let Some(i) = prim.indices() {
        let unsigned = matches!(i.data_type(), DataType::U8 | DataType::U16 | DataType::U32);
        if !unsigned || i.dimensions() != Dimensions::Scalar {
            return Err(format!(
                "node `{node}`: indices must be unsigned integer SCALARs, not {:?} {:?}",
                i.data_type(),
                i.dimensions()
            ));
        }
    }
    Ok(())
}

fn read_gltf(bytes: &[u8], file: &Path) -> std::result::Result<BTreeMap<String, Group>, String> {
    let gltf = gltf_document(bytes)?;
    let dir = file.parent().unwrap_or(Path::new("."));
    let mut buffers = Vec::new();
    for b in gltf.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => gltf
                .blob
                .clone()
                .ok_or("buffer refers to a GLB binary chunk that is missing")?,
            gltf::buffer::Source::Uri(uri) if !uri.starts_with("data:") => {
                std::fs::read(dir.join(uri)).map_err(|e| format!("buffer {uri}: {e}"))?
            }
            gltf::buffer::Source::Uri(_) => {
                return Err("data: URI buffers are not supported; use a .glb or a .bin file".into())
            }
        };
        buffers.push(data);
    }
    let scene = gltf
        .default_scene()
        .or_else(|| gltf.scenes().next())
        .ok_or("the file has no scene")?;
    let mut groups: BTreeMap<String, Group> = BTreeMap::new();
    let mut stack: Vec<(gltf::Node, Matrix4<f64>, usize)> =
        scene.nodes().map(|n| (n, Matrix4::identity(), 0)).collect();
    let mut vertices = 0usize;
    // glTF's nodes form trees: a node reached twice is a cycle (or shared), which would be walked
    // forever (or exponentially often).
    let mut seen = vec![false; gltf.nodes().len()];
    while let Some((node, parent, depth)) = stack.pop() {
        if std::mem::replace(&mut seen[node.index()], true) {
            return Err(format!(
                "node `{}` is reached twice: the node hierarchy must be a tree (a cycle, or a \
                 node with two parents)",
                node.index()
            ));
        }
        if depth > MAX_GLTF_DEPTH {
            return Err(format!(
                "node `{}` is nested more than {MAX_GLTF_DEPTH} levels deep (is a node its own \
                 descendant?)",
                node.index()
            ));
        }
        let local = Matrix4::from_fn(|r, c| node.transform().matrix()[c][r] as f64);
        let world = parent * local;
        if let Some(mesh) = node.mesh() {
            let name = node
                .name()
                .or(mesh.name())
                .map(str::to_string)
                .unwrap_or_else(|| format!("node{}", node.index()));
            let g = groups.entry(name).or_default();
            for prim in mesh.primitives() {
                if prim.mode() != gltf::mesh::Mode::Triangles {
                    continue;
                }
                check_accessors(&prim, node.index())?;
                let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
                let Some(positions) = reader.read_positions() else {
                    continue;
                };
                vertices += positions.len();
                if vertices > MAX_MESH_VERTICES {
                    return Err(format!(
                        "more than the {MAX_MESH_VERTICES} vertices a mesh may have (decimate it)"
                    ));
                }
                let base = g.vertices.len() as u32;
                g.vertices.extend(positions.map(|p| {
                    let q =
                        world.transform_point(&Point3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                    [q.x, q.y, q.z]
                }));
                let n = g.vertices.len() as u32 - base;
                let idx: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..n).collect(),
                };
                if idx.iter().any(|&i| i >= n) {
                    return Err(format!(
                        "mesh of node `{}` indexes past its vertices",
                        node.index()
                    ));
                }
                g.triangles.extend(
                    idx.chunks_exact(3)
                        .map(|t| [base + t[0], base + t[1], base + t[2]]),
                );
            }
        }
        stack.extend(node.children().map(|c| (c, world, depth + 1)));
    }
    groups.retain(|_, g| !g.triangles.is_empty());
    Ok(groups)
}
