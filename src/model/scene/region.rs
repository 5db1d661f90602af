//! Parts cut out of a mesh by a box: `region = { x = [0.045, 0.2] }` on a `[[parts]]` table takes the
//! triangles of its groups whose centroid lies in the box. Real assets often come as one piece (a
//! scanned mug is one surface, handle and body together); a box per part is the simplest rule a person
//! can write down, check in `objects show` and review, and it is deterministic: the same file and
//! rules give the same split on every machine.
//!
//! The box is in the object frame: metres, z up, after the mesh's `scale` and `up`, before `rest_rpy`.
//! Parts with a region take their triangles first, in file order (an earlier region wins where boxes
//! overlap); a part without one takes what is left of its groups.

use serde::{Deserialize, Serialize};

use super::decompose::TriMesh;

/// A box in the object frame, open on the axes it leaves out. Bounds are closed: a centroid on a face
/// is inside.
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Region {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z: Option<[f64; 2]>,
}

impl Region {
    /// The first axis whose range is not two finite numbers, lower first; or none given at all.
    pub fn invalid_axis(&self) -> Option<&'static str> {
        let axes = [("x", self.x), ("y", self.y), ("z", self.z)];
        if axes.iter().all(|(_, r)| r.is_none()) {
            return Some("x");
        }
        axes.into_iter()
            .find(|(_, r)| r.is_some_and(|[lo, hi]| !(lo.is_finite() && hi.is_finite() && lo < hi)))
            .map(|(name, _)| name)
    }

    pub fn contains(&self, p: [f64; 3]) -> bool {
        [self.x, self.y, self.z]
            .iter()
            .zip(p)
            .all(|(r, c)| r.is_none_or(|[lo, hi]| (lo..=hi).contains(&c)))
    }
}

/// Splits `mesh` into the triangles whose centroid `region` holds and the rest, each with only the
/// vertices its triangles use (in their first-use order, so the split is deterministic).
pub fn split(mesh: &TriMesh, region: &Region) -> (TriMesh, TriMesh) {
    let (mut inside, mut outside) = (Builder::default(), Builder::default());
    for t in &mesh.triangles {
        let corners = t.map(|i| mesh.vertices[i as usize]);
        let centroid = [0, 1, 2].map(|k| corners.iter().map(|c| c[k]).sum::<f64>() / 3.0);
        if region.contains(centroid) {
            inside.push(mesh, t);
        } else {
            outside.push(mesh, t);
        }
    }
    (inside.mesh, outside.mesh)
}

#[derive(Default)]
struct Builder {
    mesh: TriMesh,
    index: std::collections::HashMap<u32, u32>,
}

impl Builder {
    fn push(&mut self, from: &TriMesh, t: &[u32; 3]) {
        let tri = t.map(|i| {
            *self.index.entry(i).or_insert_with(|| {
                self.mesh.vertices.push(from.vertices[i as usize]);
                (self.mesh.vertices.len() - 1) as u32
            })
        });
        self.mesh.triangles.push(tri);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_triangles() -> TriMesh {
        TriMesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [0.1, 0.0, 0.0],
                [0.0, 0.1, 0.0],
                [0.3, 0.0, 0.0],
                [0.3, 0.1, 0.0],
            ],
            triangles: vec![[0, 1, 2], [1, 3, 4]],
        }
    }

    #[test]
    fn a_region_takes_the_triangles_whose_centroid_it_holds_with_their_vertices_only() {
        let r = Region {
            x: Some([0.1, 1.0]),
            ..Default::default()
        };
        let (inside, outside) = split(&two_triangles(), &r);
        assert_eq!(inside.triangles, vec![[0, 1, 2]]);
        assert_eq!(
            inside.vertices,
            vec![[0.1, 0.0, 0.0], [0.3, 0.0, 0.0], [0.3, 0.1, 0.0]]
        );
        assert_eq!(outside.triangles, vec![[0, 1, 2]]);
        assert_eq!(outside.vertices.len(), 3);
    }

    #[test]
    fn a_region_needs_an_axis_and_ordered_finite_bounds() {
        assert_eq!(Region::default().invalid_axis(), Some("x"));
        let reversed = Region {
            z: Some([0.2, 0.1]),
            ..Default::default()
        };
        assert_eq!(reversed.invalid_axis(), Some("z"));
        let nan = Region {
            x: Some([0.0, 1.0]),
            y: Some([f64::NAN, 1.0]),
            ..Default::default()
        };
        assert_eq!(nan.invalid_axis(), Some("y"));
        let ok = Region {
            y: Some([-0.1, 0.1]),
            ..Default::default()
        };
        assert_eq!(ok.invalid_axis(), None);
        assert!(ok.contains([5.0, 0.1, -3.0]) && !ok.contains([0.0, 0.11, 0.0]));
    }
}
