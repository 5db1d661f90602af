//! Neighbour search and normal estimation for observed clouds.
//!
//! A uniform voxel hash is all the grasp generator needs: queries are fixed-radius (about 1 cm) over a few
//! thousand points already downsampled on a 3 mm grid, so a k-d tree crate would add a dependency without
//! buying speed here.

use std::collections::HashMap;

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

pub struct VoxelGrid {
    cell: f64,
    cells: HashMap<(i64, i64, i64), Vec<usize>>,
}

impl VoxelGrid {
    pub fn new(points: &[Point3<f64>], cell: f64) -> Self {
        let mut cells: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
        for (i, p) in points.iter().enumerate() {
            cells.entry(Self::key(p, cell)).or_default().push(i);
        }
        VoxelGrid { cell, cells }
    }

    fn key(p: &Point3<f64>, cell: f64) -> (i64, i64, i64) {
        (
            (p.x / cell).floor() as i64,
            (p.y / cell).floor() as i64,
            (p.z / cell).floor() as i64,
        )
    }

    /// One point per occupied voxel of side `cell`: the first in `points` order, so the result is
    /// deterministic.
    pub fn thin(points: &[Point3<f64>], cell: f64) -> Vec<Point3<f64>> {
        let mut seen = std::collections::HashSet::new();
        points
            .iter()
            .filter(|p| seen.insert(Self::key(p, cell)))
            .copied()
            .collect()
    }

    /// Calls `f(i)` for every point within `radius` of `center`, in a deterministic order.
    pub fn for_each_within(
        &self,
        points: &[Point3<f64>],
        center: &Point3<f64>,
        radius: f64,
        mut f: impl FnMut(usize),
    ) {
        let r = (radius / self.cell).ceil() as i64;
        let (cx, cy, cz) = Self::key(center, self.cell);
        let r2 = radius * radius;
        for dx in -r..=r {
            for dy in -r..=r {
                for dz in -r..=r {
                    if let Some(ids) = self.cells.get(&(cx + dx, cy + dy, cz + dz)) {
                        for &i in ids {
                            if (points[i] - center).norm_squared() <= r2 {
                                f(i);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Unit normals by PCA over neighbours within `radius`, oriented towards `viewpoint`. Points with fewer
/// than three neighbours get the direction to the viewpoint.
pub fn estimate_normals(
    points: &[Point3<f64>],
    grid: &VoxelGrid,
    radius: f64,
    viewpoint: &Point3<f64>,
) -> Vec<Vector3<f64>> {
    points
        .iter()
        .map(|p| {
            let mut n = 0usize;
            let mut sum = Vector3::zeros();
            let mut outer = Matrix3::zeros();
            grid.for_each_within(points, p, radius, |i| {
                let v = points[i].coords;
                n += 1;
                sum += v;
                outer += v * v.transpose();
            });
            let to_view = (viewpoint - p).normalize();
            if n < 3 {
                return to_view;
            }
            let mean = sum / n as f64;
            let cov = outer / n as f64 - mean * mean.transpose();
            let eig = SymmetricEigen::new(cov);
            let k = eig.eigenvalues.imin();
            let normal: Vector3<f64> = eig.eigenvectors.column(k).into_owned();
            if normal.dot(&to_view) < 0.0 {
                -normal
            } else {
                normal
            }
        })
        .collect()
}
