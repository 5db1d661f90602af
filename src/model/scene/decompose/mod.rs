//! Convex decomposition of an imported part's triangles, so the part can be a dynamic compound in every
//! engine (a triangle mesh carries no mass in rapier, and MuJoCo collides meshes as their convex hulls).
//!
//! Two [`Decomposer`]s: CoACD (collision-aware convex decomposition, Wei et al., SIGGRAPH 2022), the
//! default, through the native library PyPI's `coacd` wheel ships ([`coacd`]); and parry's VHACD, the
//! fallback that needs nothing outside the binary ([`vhacd`]). CoACD cuts along concave creases and checks
//! each cut against the original surface, so a mug handle's loop stays open and a wall stays a wall;
//! VHACD works on voxels and left slits, missing wall strips and sub-4-vertex pieces on real meshes
//! (docs/decisions/0006-coacd-and-mesh-twins.md).
//!
//! Every piece is validated ([`validate_piece`]) before any engine sees it, whichever method made it.
//! Decompositions are cached on disk keyed by the geometry itself (the part's vertices and triangles
//! after scale and axes, the method and its settings), never by the file's bytes: editing a comment in
//! an OBJ or re-exporting it unchanged re-uses the entry.

pub mod coacd;
pub mod vhacd;
pub mod voxels;

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use parry3d::shape::SharedShape;
use serde::{Deserialize, Serialize};
use xxhash_rust::xxh3::Xxh3;

use crate::base::math::Iso;

/// One part's triangles, in metres, z up (the object frame).
#[derive(Debug, Clone, Default)]
pub struct TriMesh {
    pub vertices: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// The surface of a posed shape as triangles (outward winding), curved shapes with `sections`
    /// facets around; `None` for a shape kind that has none (a heightfield, say).
    pub fn of_shape(pose: &Iso, shape: &SharedShape, sections: u32) -> Option<TriMesh> {
        let (vertices, triangles) = if let Some(c) = shape.as_cuboid() {
            c.to_trimesh()
        } else if let Some(c) = shape.as_cylinder() {
            c.to_trimesh(sections)
        } else if let Some(c) = shape.as_capsule() {
            c.to_trimesh(sections, sections / 2)
        } else if let Some(b) = shape.as_ball() {
            b.to_trimesh(sections, sections / 2)
        } else if let Some(p) = shape.as_convex_polyhedron() {
            p.to_trimesh()
        } else if let Some(m) = shape.as_trimesh() {
            (m.vertices().to_vec(), m.indices().to_vec())
        } else {
            return None;
        };
        let vertices = vertices
            .iter()
            .map(|v| {
                let p = pose * Point3::new(v.x as f64, v.y as f64, v.z as f64);
                [p.x, p.y, p.z]
            })
            .collect();
        Some(TriMesh {
            vertices,
            triangles,
        })
    }

    /// Splits every edge longer than `max_edge` at its midpoint until none is, keeping the mesh
    /// conforming (an edge is split or not for both triangles that share it) and its winding.
    pub fn subdivide(&mut self, max_edge: f64) {
        use std::collections::HashMap;
        for _ in 0..32 {
            let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
            let long = |v: &[[f64; 3]], a: u32, b: u32| {
                let (p, q) = (v[a as usize], v[b as usize]);
                ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
                    > max_edge
            };
            let mut split = |v: &mut Vec<[f64; 3]>, a: u32, b: u32| -> Option<u32> {
                if !long(v, a, b) {
                    return None;
                }
                let key = (a.min(b), a.max(b));
                Some(*mid.entry(key).or_insert_with(|| {
                    let (p, q) = (v[a as usize], v[b as usize]);
                    v.push([0, 1, 2].map(|k| (p[k] + q[k]) / 2.0));
                    v.len() as u32 - 1
                }))
            };
            let mut out = Vec::with_capacity(self.triangles.len() * 2);
            let mut changed = false;
            for &[a, b, c] in &self.triangles {
                let m = [
                    split(&mut self.vertices, a, b),
                    split(&mut self.vertices, b, c),
                    split(&mut self.vertices, c, a),
                ];
                changed |= m.iter().any(Option::is_some);
                split_triangle([a, b, c], m, &mut out);
            }
            self.triangles = out;
            if !changed {
                return;
            }
        }
    }

    /// The surfaces of posed shapes as one mesh, each curved shape with `sections(shape)` facets
    /// around (shapes with no surface left out).
    pub fn of_shapes(
        shapes: &[(Iso, SharedShape)],
        sections: impl Fn(&SharedShape) -> u32,
    ) -> TriMesh {
        let mut out = TriMesh::default();
        for (pose, shape) in shapes {
            if let Some(m) = TriMesh::of_shape(pose, shape, sections(shape)) {
                out.append(&m);
            }
        }
        out
    }

    /// Adds `other`'s triangles to these.
    pub fn append(&mut self, other: &TriMesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + base)));
    }

    /// Signed volume enclosed (m³): the divergence theorem over the triangles. Exact for a closed,
    /// consistently wound surface; for an open one it is what the open surface and the origin enclose.
    pub fn volume(&self) -> f64 {
        self.volume_and_centroid().0
    }

    /// Signed volume (as [`volume`](Self::volume)) and the centroid of that volume (the origin when
    /// it is zero): each triangle's tetrahedron with the origin, weighted by its signed volume.
    pub fn volume_and_centroid(&self) -> (f64, Point3<f64>) {
        let (mut volume, mut moment) = (0.0, nalgebra::Vector3::zeros());
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| Point3::from(self.vertices[i as usize]));
            let v = a.coords.dot(&b.coords.cross(&c.coords)) / 6.0;
            volume += v;
            moment += (a.coords + b.coords + c.coords) * (v / 4.0);
        }
        let centroid = if volume != 0.0 {
            Point3::from(moment / volume)
        } else {
            Point3::origin()
        };
        (volume, centroid)
    }

    /// Axis-aligned bounds (lo, hi); zero for an empty mesh.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for v in &self.vertices {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        if self.vertices.is_empty() {
            return ([0.0; 3], [0.0; 3]);
        }
        (lo, hi)
    }
}

/// Triangle `t` with the midpoints `m` of its edges ab, bc, ca (where split) as conforming triangles of
/// the same winding.
fn split_triangle(t: [u32; 3], m: [Option<u32>; 3], out: &mut Vec<[u32; 3]>) {
    // Rotate so the split edges come first: the cases are then none, ab, ab+bc, all three.
    let count = m.iter().filter(|x| x.is_some()).count();
    let rot = (0..3)
        .find(|&r| (0..count).all(|k| m[(r + k) % 3].is_some()))
        .unwrap_or(0);
    let [a, b, c] = [t[rot], t[(rot + 1) % 3], t[(rot + 2) % 3]];
    let mm = [m[rot], m[(rot + 1) % 3], m[(rot + 2) % 3]];
    match (count, mm) {
        (1, [Some(ab), _, _]) => out.extend([[a, ab, c], [ab, b, c]]),
        (2, [Some(ab), Some(bc), _]) => out.extend([[ab, b, bc], [a, ab, bc], [a, bc, c]]),
        (3, [Some(ab), Some(bc), Some(ca)]) => {
            out.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]])
        }
        _ => out.push(t),
    }
}

/// Which decomposition an object file asks for (`mesh.decomposer`).
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// CoACD 1.0.14 (the default).
    #[default]
    Coacd,
    /// parry's VHACD: needs no native library.
    Vhacd,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Coacd => "coacd",
            Method::Vhacd => "vhacd",
        }
    }
}

/// The settings of one decomposition, from the object file's `mesh` table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    pub method: Method,
    /// CoACD's concavity threshold (its default 0.05, relative to the part's bounding box; smaller
    /// follows the surface more closely with more pieces).
    pub threshold: f64,
    /// VHACD's voxel resolution (64).
    pub resolution: u32,
    /// Most pieces per part (CoACD merges down to it; 0: no limit).
    pub max_pieces: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            method: Method::Coacd,
            threshold: coacd::DEFAULT_THRESHOLD,
            resolution: vhacd::DEFAULT_RESOLUTION,
            max_pieces: 0,
        }
    }
}

/// A convex decomposition method.
pub trait Decomposer {
    /// What goes into the cache key besides the geometry: the method, its version and every setting
    /// that changes its output.
    fn key(&self) -> String;
    /// The convex pieces (their points, object frame) covering `mesh`; `Err` says why it failed.
    fn decompose(&self, mesh: &TriMesh) -> std::result::Result<Vec<Vec<[f64; 3]>>, String>;
}

/// The decomposer `settings` name (CoACD's library is located, or fetched, on first use).
pub fn decomposer(settings: &Settings) -> Box<dyn Decomposer> {
    match settings.method {
        Method::Coacd => Box::new(coacd::Coacd {
            threshold: settings.threshold,
            max_pieces: settings.max_pieces,
        }),
        Method::Vhacd => Box::new(vhacd::Vhacd {
            resolution: settings.resolution,
        }),
    }
}

/// Smallest piece volume kept (m³): a 0.46 mm cube. Below it a piece carries no mass worth simulating
/// and MuJoCo's inertia computation refuses it ("mesh volume is too small").
pub const MIN_PIECE_VOLUME: f64 = 1e-10;

/// Why a piece was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Refused {
    NotFinite,
    /// Fewer than 4 points, or all on one plane (to 1 µm): MuJoCo refuses it ("at least 4 vertices
    /// required") and rapier gives it no mass.
    Flat,
    /// Under [`MIN_PIECE_VOLUME`].
    TooSmall,
}

/// A piece every engine accepts — finite, at least 4 non-coplanar points, a hull of some volume — as
/// its convex hull.
pub fn validate_piece(points: &[[f64; 3]]) -> std::result::Result<SharedShape, Refused> {
    if points.iter().flatten().any(|c| !c.is_finite()) {
        return Err(Refused::NotFinite);
    }
    let pts: Vec<Point3<f64>> = points.iter().map(|&p| Point3::from(p)).collect();
    if !super::object::spans_volume(&pts) {
        return Err(Refused::Flat);
    }
    let hull: Vec<_> = pts
        .iter()
        .map(|p| parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    SharedShape::convex_hull(&hull)
        .filter(|s| s.mass_properties(1.0).mass() as f64 >= MIN_PIECE_VOLUME)
        .ok_or(Refused::TooSmall)
}

/// A valid piece: the points the decomposer gave and their hull.
#[derive(Clone)]
pub struct Piece {
    pub points: Vec<[f64; 3]>,
    pub shape: SharedShape,
}

/// The pieces of one part and what was refused on the way.
#[derive(Clone, Default)]
pub struct Decomposition {
    /// Valid pieces only (see [`validate_piece`]).
    pub pieces: Vec<Piece>,
    /// Pieces the method produced that no engine would take, and why.
    pub refused: Vec<Refused>,
    /// Whether it came from the cache.
    pub cached: bool,
}

#[derive(Serialize, Deserialize)]
struct CacheEntry {
    pieces: Vec<Vec<[f64; 3]>>,
}

/// Bump when a method's output or the key's meaning changes, so old entries are ignored.
const CACHE_VERSION: u32 = 2;

/// The cache key of `mesh` under `decomposer`: a hash of the geometry (vertex coordinates and triangle
/// indices, bit for bit) and the decomposer's own key.
pub fn cache_key(decomposer: &dyn Decomposer, mesh: &TriMesh) -> u64 {
    let mut h = Xxh3::new();
    h.update(format!("v{CACHE_VERSION}|{}|", decomposer.key()).as_bytes());
    for v in &mesh.vertices {
        for c in v {
            h.update(&c.to_le_bytes());
        }
    }
    h.update(b"|");
    for t in &mesh.triangles {
        for i in t {
            h.update(&i.to_le_bytes());
        }
    }
    h.digest()
}

fn cache_file(dir: &Path, key: u64) -> PathBuf {
    dir.join("decompositions").join(format!("{key:016x}.json"))
}

/// Decomposes `mesh`, through the cache in `cache` (none: always computed). A damaged entry is
/// recomputed, not trusted; a read-only cache only costs time.
pub fn decompose_cached(
    decomposer: &dyn Decomposer,
    mesh: &TriMesh,
    cache: Option<&Path>,
) -> std::result::Result<Decomposition, String> {
    let entry = cache.map(|d| cache_file(d, cache_key(decomposer, mesh)));
    let cached = entry
        .as_ref()
        .and_then(|p| std::fs::read(p).ok())
        .and_then(|b| serde_json::from_slice::<CacheEntry>(&b).ok());
    let (raw, was_cached) = match cached {
        Some(c) => (c.pieces, true),
        None => {
            let pieces = decomposer.decompose(mesh)?;
            if let Some(p) = &entry {
                let _ = write_atomically(
                    p,
                    &CacheEntry {
                        pieces: pieces.clone(),
                    },
                );
            }
            (pieces, false)
        }
    };
    let mut out = Decomposition {
        cached: was_cached,
        ..Decomposition::default()
    };
    for points in raw {
        match validate_piece(&points) {
            Ok(shape) => out.pieces.push(Piece { points, shape }),
            Err(why) => out.refused.push(why),
        }
    }
    Ok(out)
}

fn write_atomically(path: &Path, entry: &CacheEntry) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    std::fs::write(
        &tmp,
        serde_json::to_vec(entry).map_err(std::io::Error::other)?,
    )?;
    std::fs::rename(tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra(scale: f64) -> Vec<[f64; 3]> {
        vec![
            [0.0, 0.0, 0.0],
            [scale, 0.0, 0.0],
            [0.0, scale, 0.0],
            [0.0, 0.0, scale],
        ]
    }

    #[test]
    fn a_piece_needs_four_non_coplanar_finite_points_and_some_volume() {
        assert!(validate_piece(&tetra(0.01)).is_ok());
        assert_eq!(validate_piece(&tetra(0.01)[..3]).err(), Some(Refused::Flat));
        let mut flat = tetra(0.01);
        flat[3] = [0.005, 0.005, 0.0];
        assert_eq!(validate_piece(&flat).err(), Some(Refused::Flat));
        let mut nan = tetra(0.01);
        nan[1][0] = f64::NAN;
        assert_eq!(validate_piece(&nan).err(), Some(Refused::NotFinite));
        // 1e-3 m edges: 1.7e-10 m³ passes; 5e-4 m: 2e-11 m³ does not.
        assert!(validate_piece(&tetra(1.0e-3)).is_ok());
        assert_eq!(
            validate_piece(&tetra(5.0e-4)).err(),
            Some(Refused::TooSmall)
        );
    }

    #[test]
    fn the_cache_key_follows_the_geometry_and_the_settings_not_anything_else() {
        let mesh = TriMesh {
            vertices: tetra(0.01),
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        let v = |resolution| vhacd::Vhacd { resolution };
        let k = cache_key(&v(64), &mesh);
        assert_eq!(k, cache_key(&v(64), &mesh.clone()));
        assert_ne!(k, cache_key(&v(32), &mesh));
        let mut moved = mesh.clone();
        moved.vertices[3][2] += 1e-9;
        assert_ne!(k, cache_key(&v(64), &moved));
    }

    #[test]
    fn subdividing_keeps_the_volume_and_bounds_every_edge() {
        let mut mesh =
            TriMesh::of_shape(&Iso::identity(), &SharedShape::cuboid(0.05, 0.02, 0.01), 16)
                .unwrap();
        let before = mesh.volume();
        mesh.subdivide(0.004);
        assert!((mesh.volume() - before).abs() < 1e-12 * before.abs().max(1.0));
        assert!((before - 0.1 * 0.04 * 0.02).abs() < 1e-9, "{before}");
        for t in &mesh.triangles {
            for k in 0..3 {
                let (p, q) = (
                    mesh.vertices[t[k] as usize],
                    mesh.vertices[t[(k + 1) % 3] as usize],
                );
                let d =
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                assert!(d <= 0.004 + 1e-12, "{d}");
            }
        }
        // Conforming: every edge is shared by exactly two triangles, in opposite directions.
        let mut edges = std::collections::HashMap::new();
        for t in &mesh.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        assert!(edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1)));
    }

    #[test]
    fn every_shape_kind_is_triangulated_with_outward_winding_and_its_volume() {
        let hull = SharedShape::convex_hull(&[
            parry3d::math::Vector::new(0.0, 0.0, 0.0),
            parry3d::math::Vector::new(0.03, 0.0, 0.0),
            parry3d::math::Vector::new(0.0, 0.02, 0.0),
            parry3d::math::Vector::new(0.0, 0.0, 0.01),
            parry3d::math::Vector::new(0.02, 0.02, 0.01),
        ])
        .unwrap();
        for shape in [
            SharedShape::cuboid(0.02, 0.01, 0.03),
            SharedShape::cylinder(0.02, 0.01),
            SharedShape::capsule_z(0.02, 0.01),
            SharedShape::ball(0.02),
            hull,
        ] {
            let m = TriMesh::of_shape(&Iso::translation(0.1, -0.2, 0.3), &shape, 64).unwrap();
            let exact = shape.mass_properties(1.0).mass() as f64;
            let v = m.volume();
            assert!(
                v > 0.0 && (v / exact - 1.0).abs() < 0.02,
                "{:?}: {v} vs {exact}",
                shape.shape_type()
            );
        }
    }

    #[test]
    fn a_closed_tetrahedron_encloses_its_volume() {
        let mesh = TriMesh {
            vertices: tetra(0.03),
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        assert!((mesh.volume() - 0.03f64.powi(3) / 6.0).abs() < 1e-12);
    }
}
