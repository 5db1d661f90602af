//! parry's VHACD: the fallback decomposition, pure Rust, no native library (`mesh.decomposer = "vhacd"`).

use parry3d::math::Vector as GVec;
use parry3d::transformation::vhacd::{VHACDParameters, VHACD};

use super::{Decomposer, TriMesh};

/// parry's default voxel resolution.
pub const DEFAULT_RESOLUTION: u32 = 64;

pub struct Vhacd {
    pub resolution: u32,
}

impl Decomposer for Vhacd {
    fn key(&self) -> String {
        format!("vhacd-parry0.31-r{}", self.resolution)
    }

    fn decompose(&self, mesh: &TriMesh) -> std::result::Result<Vec<Vec<[f64; 3]>>, String> {
        let verts: Vec<GVec> = mesh
            .vertices
            .iter()
            .map(|&[x, y, z]| GVec::new(x as f32, y as f32, z as f32))
            .collect();
        let params = VHACDParameters {
            resolution: self.resolution,
            ..VHACDParameters::default()
        };
        let decomposition = VHACD::decompose(&params, &verts, &mesh.triangles, true);
        Ok(decomposition
            .compute_exact_convex_hulls(&verts, &mesh.triangles)
            .into_iter()
            .map(|(pts, _)| {
                pts.iter()
                    .map(|p| [p.x as f64, p.y as f64, p.z as f64])
                    .collect()
            })
            .collect())
    }
}
