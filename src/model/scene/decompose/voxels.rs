//! Solids on a voxel grid, for judging a decomposition against its source: how much volume it adds or
//! loses, and whether it keeps the source's through-holes (a mug handle's loop).
//!
//! A surface is voxelized by casting one vertical ray per column through its triangles and counting
//! the winding number (a face whose outward normal points down is entered, up is left): voxel centres
//! with a positive winding are inside. The non-zero rule makes a union of overlapping closed shells
//! (triangulated primitives, convex pieces) come out as their union, as a solid should.
//!
//! Through-holes are the first Betti number of the solid, b1 = b0 + b2 − χ, with χ the Euler
//! characteristic of the union of closed voxel cubes (V − E + F − C), b0 its 26-connected components
//! and b2 its cavities (6-connected components of the empty voxels, less the outside). A torus has
//! b1 = 1, a mug with a handle 1, a ball 0. Written here because no crate we use computes homology of a
//! voxel set; the formulas are the standard ones for cubical complexes.

use super::TriMesh;

/// An occupancy grid over an axis-aligned box.
#[derive(Debug, Clone)]
pub struct Grid {
    pub origin: [f64; 3],
    pub voxel: f64,
    pub dims: [usize; 3],
    pub filled: Vec<bool>,
}

impl Grid {
    /// An empty grid covering `lo`–`hi` with cubes of edge `voxel`, one empty layer all round.
    pub fn covering(lo: [f64; 3], hi: [f64; 3], voxel: f64) -> Grid {
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / voxel).ceil() as usize).max(1) + 2);
        Grid {
            origin: [0, 1, 2].map(|k| lo[k] - voxel),
            voxel,
            dims,
            filled: vec![false; dims[0] * dims[1] * dims[2]],
        }
    }

    /// The voxels of `lo`–`hi` whose centres `mesh` encloses (see [`Grid::fill`]).
    pub fn solid(lo: [f64; 3], hi: [f64; 3], voxel: f64, mesh: &TriMesh) -> Grid {
        let mut g = Grid::covering(lo, hi, voxel);
        g.fill(mesh);
        g
    }

    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (k * self.dims[1] + j) * self.dims[0] + i
    }

    /// The centre of voxel (i, j, k).
    pub fn center(&self, i: usize, j: usize, k: usize) -> [f64; 3] {
        [
            self.origin[0] + (i as f64 + 0.5) * self.voxel,
            self.origin[1] + (j as f64 + 0.5) * self.voxel,
            self.origin[2] + (k as f64 + 0.5) * self.voxel,
        ]
    }

    /// The voxel holding `p`, if the grid covers it.
    pub fn voxel_of(&self, p: [f64; 3]) -> Option<usize> {
        let mut ijk = [0usize; 3];
        for k in 0..3 {
            let f = (p[k] - self.origin[k]) / self.voxel;
            if !(f >= 0.0 && f < self.dims[k] as f64) {
                return None;
            }
            ijk[k] = f as usize;
        }
        Some(self.index(ijk[0], ijk[1], ijk[2]))
    }

    pub fn count(&self) -> usize {
        self.filled.iter().filter(|f| **f).count()
    }

    pub fn volume(&self) -> f64 {
        self.count() as f64 * self.voxel.powi(3)
    }

    /// Fills every voxel whose centre `mesh` encloses (non-zero winding).
    pub fn fill(&mut self, mesh: &TriMesh) {
        let [nx, ny, nz] = self.dims;
        // Crossings (z, +1 entering / −1 leaving) per column.
        let mut columns: Vec<Vec<(f64, i32)>> = vec![Vec::new(); nx * ny];
        // Column centres sit off the lattice of any mesh built on round numbers, so a ray never
        // runs exactly along an edge shared by two triangles (it would count the crossing twice).
        let jitter = [0.5 + 1.3e-4, 0.5 - 2.9e-4];
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
            let normal_z = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            if normal_z == 0.0 {
                continue;
            }
            let span = |k: usize| {
                let lo = a[k].min(b[k]).min(c[k]);
                let hi = a[k].max(b[k]).max(c[k]);
                let cell = |v: f64| (v - self.origin[k]) / self.voxel - jitter[k];
                (cell(lo).ceil().max(0.0) as usize, cell(hi).floor())
            };
            let (i0, i1) = span(0);
            let (j0, j1) = span(1);
            if i1 < 0.0 || j1 < 0.0 {
                continue;
            }
            for j in j0..=(j1 as usize).min(ny - 1) {
                for i in i0..=(i1 as usize).min(nx - 1) {
                    let x = self.origin[0] + (i as f64 + jitter[0]) * self.voxel;
                    let y = self.origin[1] + (j as f64 + jitter[1]) * self.voxel;
                    if let Some(z) = crossing(a, b, c, normal_z, x, y) {
                        let sign = if normal_z < 0.0 { 1 } else { -1 };
                        columns[j * nx + i].push((z, sign));
                    }
                }
            }
        }
        for (col, crossings) in columns.iter_mut().enumerate() {
            if crossings.is_empty() {
                continue;
            }
            crossings.sort_by(|p, q| p.0.total_cmp(&q.0));
            let (i, j) = (col % nx, col / nx);
            let mut winding = 0;
            let mut next = 0;
            for k in 0..nz {
                let z = self.origin[2] + (k as f64 + 0.5) * self.voxel;
                while next < crossings.len() && crossings[next].0 < z {
                    winding += crossings[next].1;
                    next += 1;
                }
                if winding > 0 {
                    let idx = self.index(i, j, k);
                    self.filled[idx] = true;
                }
            }
        }
    }

    /// Betti numbers (b0 components, b1 through-holes, b2 cavities) of the filled voxels as closed cubes.
    pub fn betti(&self) -> [i64; 3] {
        let b0 = self.components(true) as i64;
        // The outside is one component of the empty voxels (the grid has an empty layer all round).
        let b2 = self.components(false) as i64 - 1;
        [b0, b0 + b2 - self.euler(), b2]
    }

    fn at(&self, i: isize, j: isize, k: isize) -> bool {
        let d = self.dims.map(|d| d as isize);
        if i < 0 || j < 0 || k < 0 || i >= d[0] || j >= d[1] || k >= d[2] {
            return false;
        }
        self.filled[self.index(i as usize, j as usize, k as usize)]
    }

    /// χ = V − E + F − C of the union of the filled closed cubes: a lattice cell of each dimension
    /// belongs to the union when any voxel around it is filled.
    fn euler(&self) -> i64 {
        let d = self.dims.map(|d| d as isize);
        let mut chi = 0i64;
        // Cells indexed on the doubled lattice: coordinate 2n is a lattice plane, 2n+1 a voxel's
        // middle. A cell's dimension is how many odd coordinates it has.
        for z in 0..=2 * d[2] {
            for y in 0..=2 * d[1] {
                for x in 0..=2 * d[0] {
                    let odd = [x, y, z].map(|c| c % 2 == 1);
                    // The voxels around the cell: along an odd axis the voxel itself, along an even
                    // one the two voxels on either side of the plane.
                    let range = |c: isize, o: bool| {
                        if o {
                            (c / 2, c / 2)
                        } else {
                            (c / 2 - 1, c / 2)
                        }
                    };
                    let (rx, ry, rz) = (range(x, odd[0]), range(y, odd[1]), range(z, odd[2]));
                    let mut any = false;
                    'search: for k in rz.0..=rz.1 {
                        for j in ry.0..=ry.1 {
                            for i in rx.0..=rx.1 {
                                if self.at(i, j, k) {
                                    any = true;
                                    break 'search;
                                }
                            }
                        }
                    }
                    if any {
                        let dim = odd.iter().filter(|o| **o).count();
                        chi += if dim % 2 == 0 { 1 } else { -1 };
                    }
                }
            }
        }
        chi
    }

    /// Connected components of the filled voxels (26-connected: closed cubes meeting at a corner
    /// touch) or of the empty ones (6-connected: what separates them is the filled cubes' union).
    fn components(&self, filled: bool) -> usize {
        let [nx, ny, nz] = self.dims.map(|d| d as isize);
        let mut seen = vec![false; self.filled.len()];
        let mut count = 0;
        let mut stack = Vec::new();
        let neighbours: Vec<[isize; 3]> = if filled {
            (-1..=1)
                .flat_map(|a| (-1..=1).flat_map(move |b| (-1..=1).map(move |c| [a, b, c])))
                .filter(|o| *o != [0, 0, 0])
                .collect()
        } else {
            vec![
                [1, 0, 0],
                [-1, 0, 0],
                [0, 1, 0],
                [0, -1, 0],
                [0, 0, 1],
                [0, 0, -1],
            ]
        };
        for start in 0..self.filled.len() {
            if seen[start] || self.filled[start] != filled {
                continue;
            }
            count += 1;
            seen[start] = true;
            stack.push(start);
            while let Some(v) = stack.pop() {
                let (i, j, k) = (
                    (v % nx as usize) as isize,
                    ((v / nx as usize) % ny as usize) as isize,
                    (v / (nx * ny) as usize) as isize,
                );
                for o in &neighbours {
                    let (a, b, c) = (i + o[0], j + o[1], k + o[2]);
                    if a < 0 || b < 0 || c < 0 || a >= nx || b >= ny || c >= nz {
                        continue;
                    }
                    let w = self.index(a as usize, b as usize, c as usize);
                    if !seen[w] && self.filled[w] == filled {
                        seen[w] = true;
                        stack.push(w);
                    }
                }
            }
        }
        count
    }
}

/// Where the vertical line through (x, y) meets triangle abc, if it does (`normal_z`: twice the
/// triangle's signed area projected on xy).
fn crossing(a: [f64; 3], b: [f64; 3], c: [f64; 3], normal_z: f64, x: f64, y: f64) -> Option<f64> {
    let edge = |p: [f64; 3], q: [f64; 3]| (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0]);
    let (w0, w1, w2) = (edge(b, c), edge(c, a), edge(a, b));
    let inside = if normal_z > 0.0 {
        w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0
    } else {
        w0 <= 0.0 && w1 <= 0.0 && w2 <= 0.0
    };
    inside.then(|| (w0 * a[2] + w1 * b[2] + w2 * c[2]) / normal_z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::math::Iso;
    use parry3d::shape::SharedShape;

    fn grid_of(meshes: &[TriMesh], voxel: f64) -> Grid {
        let mut all = TriMesh::default();
        for m in meshes {
            all.append(m);
        }
        let (lo, hi) = all.bounds();
        Grid::solid(lo, hi, voxel, &all)
    }

    fn shape(pose: Iso, s: SharedShape) -> TriMesh {
        TriMesh::of_shape(&pose, &s, 32).unwrap()
    }

    #[test]
    fn a_ball_is_one_solid_without_holes_and_has_its_volume() {
        let ball = shape(Iso::identity(), SharedShape::ball(0.03));
        let g = grid_of(&[ball], 0.001);
        assert_eq!(g.betti(), [1, 0, 0]);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.03f64.powi(3);
        assert!(
            (g.volume() / exact - 1.0).abs() < 0.05,
            "{}",
            g.volume() / exact
        );
    }

    #[test]
    fn a_ring_of_overlapping_capsules_has_one_through_hole_and_a_bar_closes_it() {
        // Four capsules around a 60 mm square: a loop like a mug handle and its body.
        let r = 0.006;
        let side = |x: f64, y: f64, along_x: bool| {
            let rot = if along_x {
                nalgebra::UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0)
            } else {
                nalgebra::UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0)
            };
            shape(
                Iso::from_parts(nalgebra::Translation3::new(x, y, 0.0), rot),
                SharedShape::capsule_z(0.03, r as f32),
            )
        };
        let ring = vec![
            side(0.0, -0.03, true),
            side(0.0, 0.03, true),
            side(-0.03, 0.0, false),
            side(0.03, 0.0, false),
        ];
        assert_eq!(grid_of(&ring, 0.001).betti(), [1, 1, 0]);
        let mut closed = ring.clone();
        closed.push(shape(
            Iso::identity(),
            SharedShape::cuboid(0.03, 0.03, 0.004),
        ));
        assert_eq!(grid_of(&closed, 0.001).betti(), [1, 0, 0]);
    }

    #[test]
    fn a_lying_hexagonal_prism_and_its_overlapping_copy_fill_their_union() {
        // A screwdriver-like handle: a hexagon extruded along x, as a hull; then two overlapping
        // copies, whose union the non-zero rule must count once.
        let hex: Vec<_> = (0..12)
            .map(|k| {
                let a = (k % 6) as f32 * std::f32::consts::PI / 3.0 + 0.1;
                let x = if k < 6 { -0.05 } else { 0.05 };
                parry3d::math::Vector::new(x, 0.012 * a.cos(), 0.012 * a.sin())
            })
            .collect();
        let prism = SharedShape::convex_hull(&hex).unwrap();
        let exact = prism.mass_properties(1.0).mass() as f64;
        let one = shape(Iso::identity(), prism.clone());
        let g = grid_of(std::slice::from_ref(&one), 0.001);
        assert!(
            (g.volume() / exact - 1.0).abs() < 0.03,
            "{}",
            g.volume() / exact
        );
        let shifted = shape(Iso::translation(0.05, 0.0, 0.0), prism);
        let g = grid_of(&[one, shifted], 0.001);
        assert!(
            (g.volume() / (1.5 * exact) - 1.0).abs() < 0.03,
            "{}",
            g.volume() / (1.5 * exact)
        );
    }

    #[test]
    fn a_hollow_box_has_a_cavity_and_two_boxes_two_components() {
        let outer = shape(Iso::identity(), SharedShape::cuboid(0.02, 0.02, 0.02));
        let mut inner = shape(Iso::identity(), SharedShape::cuboid(0.01, 0.01, 0.01));
        // Inward winding: the inner box's faces turned around bound a cavity.
        for t in &mut inner.triangles {
            t.swap(1, 2);
        }
        assert_eq!(grid_of(&[outer.clone(), inner], 0.001).betti(), [1, 0, 1]);
        let apart = shape(
            Iso::translation(0.1, 0.0, 0.0),
            SharedShape::cuboid(0.01, 0.01, 0.01),
        );
        assert_eq!(grid_of(&[outer, apart], 0.002).betti(), [2, 0, 0]);
    }
}
