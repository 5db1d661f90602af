//! Neighbour search and normal estimation for observed clouds.
//!
//! A uniform voxel grid is all the grasp generators need: queries are fixed-radius (1 cm to 25 cm) over a
//! few thousand points already downsampled on a 3 mm grid, and callers depend on a fixed visiting order
//! (their sums and tie-breaks must be bit-identical across runs), which k-d tree crates do not promise.

use std::collections::HashMap;

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

/// Points bucketed by voxel. Queries visit cells in x, y, z order and a cell's points in index order,
/// whichever storage holds them, so every caller sees the same sequence (its sums and tie-breaks are
/// bit-identical).
pub struct VoxelGrid {
    cell: f64,
    /// The lowest occupied cell and the number of cells along each axis of the cloud's bounding box.
    origin: [i64; 3],
    dims: [i64; 3],
    cells: Cells,
}

/// Dense when the bounding box has at most this many cells (4 bytes each): a cropped table-top cloud
/// at the generators' 7–20 mm cells has 10⁴–10⁵. A wider cloud falls back to a hash of occupied cells.
const MAX_DENSE_CELLS: i64 = 1 << 22;

enum Cells {
    /// Compressed rows: the points of cell k are `ids[starts[k]..starts[k + 1]]`, cells numbered with z
    /// fastest, so one x, y column of a query is one contiguous slice. A query of 0.25 m at 7 mm cells
    /// visits up to 73³ cells: the hash this replaced spent 40 % of a Franka episode on SipHash there.
    Dense {
        starts: Vec<u32>,
        ids: Vec<u32>,
    },
    Sparse(HashMap<[i64; 3], Vec<usize>>),
}

impl VoxelGrid {
    pub fn new(points: &[Point3<f64>], cell: f64) -> Self {
        let keys: Vec<[i64; 3]> = points.iter().map(|p| Self::key(p, cell)).collect();
        let mut lo = [i64::MAX; 3];
        let mut hi = [i64::MIN; 3];
        for k in &keys {
            for a in 0..3 {
                lo[a] = lo[a].min(k[a]);
                hi[a] = hi[a].max(k[a]);
            }
        }
        if keys.is_empty() {
            return VoxelGrid {
                cell,
                origin: [0; 3],
                dims: [0; 3],
                cells: Cells::Sparse(HashMap::new()),
            };
        }
        let dims = [0, 1, 2].map(|a| hi[a].saturating_sub(lo[a]).saturating_add(1));
        let total = dims
            .iter()
            .try_fold(1i64, |n, &d| n.checked_mul(d))
            .filter(|&n| n <= MAX_DENSE_CELLS && points.len() < u32::MAX as usize);
        VoxelGrid {
            cell,
            origin: lo,
            dims,
            cells: match total {
                Some(total) => Self::dense(&keys, lo, dims, total as usize),
                None => Self::sparse(keys),
            },
        }
    }

    fn dense(keys: &[[i64; 3]], lo: [i64; 3], dims: [i64; 3], total: usize) -> Cells {
        let index = |k: &[i64; 3]| {
            (((k[0] - lo[0]) * dims[1] + (k[1] - lo[1])) * dims[2] + (k[2] - lo[2])) as usize
        };
        let mut starts = vec![0u32; total + 1];
        for k in keys {
            starts[index(k) + 1] += 1;
        }
        for c in 0..total {
            starts[c + 1] += starts[c];
        }
        let mut fill = starts.clone();
        let mut ids = vec![0u32; keys.len()];
        for (i, k) in keys.iter().enumerate() {
            let c = index(k);
            ids[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        Cells::Dense { starts, ids }
    }

    fn sparse(keys: Vec<[i64; 3]>) -> Cells {
        let mut map: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
        for (i, k) in keys.into_iter().enumerate() {
            map.entry(k).or_default().push(i);
        }
        Cells::Sparse(map)
    }

    #[cfg(test)]
    fn with_sparse_cells(points: &[Point3<f64>], cell: f64) -> Self {
        let grid = Self::new(points, cell);
        let keys = points.iter().map(|p| Self::key(p, cell)).collect();
        VoxelGrid {
            cells: Self::sparse(keys),
            ..grid
        }
    }
    fn key(p: &Point3<f64>, cell: f64) -> [i64; 3] {
        [
            (p.x / cell).floor() as i64,
            (p.y / cell).floor() as i64,
            (p.z / cell).floor() as i64,
        ]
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
        if radius.is_nan() || radius < 0.0 {
            return; // nothing lies within it
        }
        let r = (radius / self.cell).ceil().min(i64::MAX as f64 / 4.0) as i64;
        let c = Self::key(center, self.cell);
        // The query's cells, clipped to the occupied box (cells outside it hold nothing).
        let range = |a: usize| {
            let lo = c[a].saturating_sub(r).max(self.origin[a]);
            let hi = c[a]
                .saturating_add(r)
                .min(self.origin[a] + self.dims[a] - 1);
            (lo, hi)
        };
        let ((x0, x1), (y0, y1), (z0, z1)) = (range(0), range(1), range(2));
        let r2 = radius * radius;
        let mut visit = |i: usize| {
            if (points[i] - center).norm_squared() <= r2 {
                f(i);
            }
        };
        match &self.cells {
            Cells::Dense { starts, ids } => {
                if z0 > z1 {
                    return;
                }
                let [ox, oy, oz] = self.origin;
                let [_, ny, nz] = self.dims;
                for x in x0..=x1 {
                    for y in y0..=y1 {
                        let column = ((x - ox) * ny + (y - oy)) * nz;
                        let first = starts[(column + z0 - oz) as usize] as usize;
                        let last = starts[(column + z1 - oz) as usize + 1] as usize;
                        for &i in &ids[first..last] {
                            visit(i as usize);
                        }
                    }
                }
            }
            Cells::Sparse(map) => {
                for x in x0..=x1 {
                    for y in y0..=y1 {
                        for z in z0..=z1 {
                            for &i in map.get(&[x, y, z]).into_iter().flatten() {
                                visit(i);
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn visits(grid: &VoxelGrid, points: &[Point3<f64>], c: &Point3<f64>, r: f64) -> Vec<usize> {
        let mut out = Vec::new();
        grid.for_each_within(points, c, r, |i| out.push(i));
        out
    }

    /// The dense storage must visit exactly what the hash of occupied cells visits, in the same order:
    /// callers sum and break ties in that order.
    #[test]
    fn dense_and_sparse_cells_visit_the_same_points_in_the_same_order() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let points: Vec<Point3<f64>> = (0..3000)
            .map(|_| {
                Point3::new(
                    rng.random_range(-0.15..0.15),
                    rng.random_range(0.3..0.6),
                    rng.random_range(0.0..0.2),
                )
            })
            .collect();
        let dense = VoxelGrid::new(&points, 0.007);
        assert!(matches!(dense.cells, Cells::Dense { .. }));
        let sparse = VoxelGrid::with_sparse_cells(&points, 0.007);
        for k in 0..200 {
            let c = Point3::new(
                rng.random_range(-0.3..0.3),
                rng.random_range(0.2..0.7),
                rng.random_range(-0.1..0.3),
            );
            let r = [0.005, 0.03, 0.25, 1.0][k % 4];
            let brute: Vec<usize> = (0..points.len())
                .filter(|&i| (points[i] - c).norm_squared() <= r * r)
                .collect();
            let d = visits(&dense, &points, &c, r);
            assert_eq!(d, visits(&sparse, &points, &c, r));
            let mut sorted = d.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, brute);
        }
    }

    /// A cloud spread over kilometres (a stray point) must not allocate its bounding box's cells.
    #[test]
    fn a_cloud_with_a_far_outlier_falls_back_to_hashed_cells() {
        let points = vec![Point3::new(0.0, 0.0, 0.0), Point3::new(5000.0, 0.0, 1.0)];
        let grid = VoxelGrid::new(&points, 0.007);
        assert!(matches!(grid.cells, Cells::Sparse(_)));
        assert_eq!(visits(&grid, &points, &Point3::origin(), 0.01), vec![0]);
        assert!(visits(&grid, &points, &Point3::origin(), f64::NAN).is_empty());
    }
}
