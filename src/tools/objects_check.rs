//! `partgrasp objects check NAME`: how faithful an object's collision geometry is to the surface the
//! camera sees. Per part: the convex pieces (and any the decomposer made that no engine would take),
//! the volume of their union against the source's, and two one-sided Hausdorff distances: how far the
//! pieces reach beyond the source solid (a grip closes on air there) and how far any of the source
//! surface lies outside every piece (a slit or a missing wall: a finger passes through there). For the
//! whole object: the source's through-holes (b1 of its voxelized solid, a mug handle's loop is one) and
//! the pieces'; a decomposition that fills a loop cannot be hooked. It renders the source, colored by
//! part, above the pieces, one color per piece.
//!
//! For an object of primitives the source and the pieces are the same shapes: it reports 1.0 and 0 mm,
//! which is the point of comparison for an imported one.

use std::path::Path;

use serde::Serialize;

use crate::base::error::Result;
use crate::base::math::Iso;
use crate::model::scene::decompose::voxels::Grid;
use crate::model::scene::decompose::TriMesh;
use crate::model::scene::ObjectSpec;

/// Facets around curved primitives when they are triangulated for the comparison.
const SECTIONS: u32 = 48;
/// Voxels along the object's longest side (and no finer than 0.4 mm).
const VOXELS_ACROSS: f64 = 200.0;

#[derive(Debug, Clone, Serialize)]
pub struct PartCheck {
    pub part: String,
    pub pieces: usize,
    /// Pieces the decomposer produced that were refused (flat, not finite, or too small).
    pub refused: usize,
    /// Volume of the source solid and of the pieces' union (cm³, by voxels).
    pub source_cm3: f64,
    pub pieces_cm3: f64,
    /// Union of the pieces over the source solid.
    pub volume_ratio: f64,
    /// Farthest a piece's surface reaches outside the source solid (mm).
    pub beyond_mm: f64,
    /// Farthest a point of the source surface lies outside every piece (mm).
    pub missed_mm: f64,
    /// The voxel edge used for this part's volumes (mm).
    pub voxel_mm: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct ObjectCheck {
    pub object: String,
    /// `coacd`, `vhacd`, or `primitives`.
    pub decomposer: String,
    pub parts: Vec<PartCheck>,
    /// Through-holes of the source solid and of the pieces' union.
    pub holes_source: i64,
    pub holes_pieces: i64,
    pub voxel_mm: f64,
}

impl ObjectCheck {
    /// The pieces keep every through-hole of the source (more is not closing one: gaps between
    /// pieces can make tunnels of their own, which the distances above show).
    pub fn holes_kept(&self) -> bool {
        self.holes_pieces >= self.holes_source
    }
}

/// Checks the object file at `path`, rendering source and pieces to `png` when given.
pub fn check(path: &Path, png: Option<&Path>) -> Result<ObjectCheck> {
    let object = ObjectSpec::load(path)?;
    let file = crate::model::scene::ObjectFile::load(path)?;
    // The object's mesh, else a part's own (`[[parts.meshes]]`).
    let decomposer = file
        .mesh
        .iter()
        .chain(file.parts.iter().flat_map(|p| &p.meshes))
        .next()
        .map_or("primitives".to_string(), |m| {
            m.settings().method.name().to_string()
        });
    let (lo, hi) = object.aabb(&nalgebra::UnitQuaternion::identity());
    let longest = (hi - lo).max();
    let voxel = (longest / VOXELS_ACROSS).max(4e-4);
    let mut whole_source = TriMesh::default();
    let mut whole_pieces = TriMesh::default();
    let mut parts = Vec::new();
    for part in &object.parts {
        let source = TriMesh::of_shapes(&part.surface, |_| SECTIONS);
        let pieces = TriMesh::of_shapes(&part.shapes, |_| SECTIONS);
        whole_source.append(&source);
        whole_pieces.append(&pieces);
        parts.push(part_check(part, &source, &pieces, voxel));
    }
    let holes = |m: &TriMesh| {
        let (lo, hi) = m.bounds();
        Grid::solid(lo, hi, voxel, m).betti()[1]
    };
    if let Some(png) = png {
        render(&object, png)?;
    }
    Ok(ObjectCheck {
        object: object.name.clone(),
        decomposer,
        parts,
        holes_source: holes(&whole_source),
        holes_pieces: holes(&whole_pieces),
        voxel_mm: voxel * 1e3,
    })
}

fn part_check(
    part: &crate::model::scene::Part,
    source: &TriMesh,
    pieces: &TriMesh,
    voxel: f64,
) -> PartCheck {
    let (lo, hi) = {
        let (a, b) = source.bounds();
        let (c, d) = pieces.bounds();
        (
            [0, 1, 2].map(|k| a[k].min(c[k])),
            [0, 1, 2].map(|k| b[k].max(d[k])),
        )
    };
    // A thin part (a screwdriver's 6 mm shaft) gets finer voxels than the object's: at least 24
    // across its thinnest side, within 4 million voxels. At 6 voxels across, the same shaft's
    // volume came out 20 % off either way.
    let extent = [0, 1, 2].map(|k| hi[k] - lo[k]);
    let thinnest = extent.iter().copied().fold(f64::INFINITY, f64::min);
    let floor = (extent.iter().product::<f64>() / 4e6).cbrt();
    let voxel = voxel.min(thinnest / 24.0).max(floor).max(1e-5);
    let (solid, union) = (
        Grid::solid(lo, hi, voxel, source),
        Grid::solid(lo, hi, voxel, pieces),
    );
    let solids: Vec<Solid> = part.shapes.iter().filter_map(Solid::of).collect();
    let surface = triangle_shape(source);
    // A piece's surface point inside the source solid is a cut face between pieces, not an error.
    // Samples two voxels apart: the distances are judged to a voxel's diagonal anyway.
    let beyond = samples(pieces, 2.0 * voxel)
        .into_iter()
        .filter(|p| solid.voxel_of(*p).is_none_or(|v| !solid.filled[v]))
        .map(|p| {
            surface
                .as_ref()
                .map_or(f64::INFINITY, |s| surface_distance(s, p))
        })
        .fold(0.0, f64::max);
    let missed = samples(source, 2.0 * voxel)
        .into_iter()
        .map(|p| distance_to(&solids, p))
        .fold(0.0, f64::max);
    PartCheck {
        part: part.name.clone(),
        pieces: part.shapes.len(),
        refused: part.refused_pieces,
        source_cm3: solid.volume() * 1e6,
        pieces_cm3: union.volume() * 1e6,
        volume_ratio: union.volume() / solid.volume().max(f64::MIN_POSITIVE),
        // The inside test is by voxel: a point within a voxel's diagonal of the source surface may
        // be counted outside, so values under that diagonal are noise (docs/objects.md).
        beyond_mm: beyond * 1e3,
        missed_mm: missed * 1e3,
        voxel_mm: voxel * 1e3,
    }
}

/// Points on `mesh`'s triangles, spaced about `spacing` apart (every vertex, and a barycentric lattice
/// on each triangle larger than that).
fn samples(mesh: &TriMesh, spacing: f64) -> Vec<[f64; 3]> {
    let mut out = mesh.vertices.clone();
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| nalgebra::Point3::from(mesh.vertices[i as usize]));
        let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
        let n = ((longest / spacing).ceil() as usize).clamp(1, 64);
        for i in 0..=n {
            for j in 0..=(n - i) {
                let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                let p = a + (b - a) * u + (c - a) * v;
                out.push([p.x, p.y, p.z]);
            }
        }
    }
    out
}

/// A convex piece or primitive as its face planes and its surface: distances to it are exact.
/// (parry's GJK-based point query on a hull of many nearly coplanar faces, as CoACD makes of a
/// faceted cylinder, put points of the hull's own rim 14 mm outside it.)
struct Solid {
    planes: Vec<(nalgebra::Vector3<f64>, f64)>,
    surface: parry3d::shape::SharedShape,
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Solid {
    fn of((pose, shape): &(Iso, parry3d::shape::SharedShape)) -> Option<Solid> {
        let m = TriMesh::of_shape(pose, shape, SECTIONS)?;
        // Each face plane turned to face away from the centroid: a convex set lies behind all of
        // them whatever winding its triangulation has.
        let centroid = m
            .vertices
            .iter()
            .fold(nalgebra::Vector3::zeros(), |acc, v| {
                acc + nalgebra::Vector3::from(*v)
            })
            / m.vertices.len().max(1) as f64;
        let planes = m
            .triangles
            .iter()
            .filter_map(|t| {
                let [a, b, c] = t.map(|i| nalgebra::Point3::from(m.vertices[i as usize]));
                let n = (b - a).cross(&(c - a));
                (n.norm() > 1e-12).then(|| {
                    let n = n.normalize();
                    let d = n.dot(&a.coords);
                    if n.dot(&centroid) > d {
                        (-n, -d)
                    } else {
                        (n, d)
                    }
                })
            })
            .collect::<Vec<_>>();
        // A hull of a faceted surface has many coplanar triangles: one plane each is enough.
        let mut planes = planes;
        planes.sort_by(|a, b| {
            (a.0.x, a.0.y, a.0.z, a.1)
                .partial_cmp(&(b.0.x, b.0.y, b.0.z, b.1))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        planes.dedup_by(|a, b| (a.0 - b.0).norm() < 1e-9 && (a.1 - b.1).abs() < 1e-9);
        let surface = triangle_shape(&m)?;
        let (lo, hi) = m.bounds();
        Some(Solid {
            planes,
            surface,
            lo,
            hi,
        })
    }

    /// Distance from `p` to the box around the solid: never more than the distance to the solid.
    fn lower_bound(&self, p: [f64; 3]) -> f64 {
        (0..3)
            .map(|k| (self.lo[k] - p[k]).max(p[k] - self.hi[k]).max(0.0).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    fn distance(&self, p: [f64; 3]) -> f64 {
        let v = nalgebra::Vector3::from(p);
        if self.planes.iter().all(|(n, d)| n.dot(&v) <= d + 1e-7) {
            return 0.0;
        }
        surface_distance(&self.surface, p)
    }
}

fn triangle_shape(m: &TriMesh) -> Option<parry3d::shape::SharedShape> {
    let verts = m
        .vertices
        .iter()
        .map(|v| parry3d::math::Vector::new(v[0] as f32, v[1] as f32, v[2] as f32))
        .collect();
    parry3d::shape::SharedShape::trimesh(verts, m.triangles.clone()).ok()
}

/// Distance from `p` to the nearest of `solids` (0 inside one).
fn distance_to(solids: &[Solid], p: [f64; 3]) -> f64 {
    let mut best = f64::INFINITY;
    for s in solids {
        if s.lower_bound(p) < best {
            best = best.min(s.distance(p));
        }
        if best == 0.0 {
            break;
        }
    }
    best
}

/// Distance from `p` to the triangles of `surface` (object frame).
fn surface_distance(surface: &parry3d::shape::SharedShape, p: [f64; 3]) -> f64 {
    let point = parry3d::math::Vector::new(p[0] as f32, p[1] as f32, p[2] as f32);
    surface
        .project_point(&Default::default(), point, false)
        .point
        .distance(point) as f64
}

/// The source colored by part (top row) and the pieces colored one by one (bottom row).
fn render(object: &ObjectSpec, png: &Path) -> Result<()> {
    use super::preview::Row;
    let source = super::preview::surface_by_part(object);
    let pieces: Row = object
        .parts
        .iter()
        .flat_map(|p| p.shapes.iter())
        .enumerate()
        .map(|(k, (l, s))| (*l, s.clone(), k as u16))
        .collect();
    super::preview::write_rows_png(object, &[source, pieces], png)
}

/// The report as a table.
pub fn table(c: &ObjectCheck) -> String {
    let mut out = format!(
        "{} ({}; voxels {:.2} mm)\n| part | pieces | refused | volume ratio | beyond (mm) | missed (mm) |\n|---|---:|---:|---:|---:|---:|\n",
        c.object, c.decomposer, c.voxel_mm
    );
    for p in &c.parts {
        out += &format!(
            "| {} | {} | {} | {:.3} | {:.1} | {:.1} |\n",
            p.part, p.pieces, p.refused, p.volume_ratio, p.beyond_mm, p.missed_mm
        );
    }
    out += &format!(
        "through-holes: source {}, pieces {} ({})\n",
        c.holes_source,
        c.holes_pieces,
        match c.holes_pieces.cmp(&c.holes_source) {
            std::cmp::Ordering::Equal => "kept",
            std::cmp::Ordering::Less => "CLOSED",
            std::cmp::Ordering::Greater => "kept, and gaps between pieces make more",
        }
    );
    out
}
