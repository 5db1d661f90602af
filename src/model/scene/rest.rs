//! Where a rigid object comes to rest on a table: the faces of its convex hull that its centre of
//! mass stands over, each with the share of directions it would land in.
//!
//! A body on a plane rests on a face of its convex hull, and only on one that the centre of mass
//! projects inside (otherwise it topples). Which stable face a dropped object ends on is commonly
//! estimated quasi-statically (Moll and Erdmann 2002; trimesh's `compute_stable_poses`): a face is
//! as likely as the solid angle it subtends at the centre of mass. We keep the first-order version
//! of that estimate — each stable face's own solid angle, without following the faces that topple
//! onto it — which ranks a mug's base above the dozens of thin facets of its side, as a person
//! setting it down would. Written here because parry gives the hull but nothing about rest; the
//! estimate is a dozen lines over it.

use nalgebra::{Point3, Vector3};

/// One stable face of the hull.
#[derive(Debug, Clone, PartialEq)]
pub struct RestFace {
    /// The face's outward normal in the object's frame: the direction that points down at rest.
    pub down: Vector3<f64>,
    /// The face's solid angle at the centre of mass over 4π: the share of directions it gets.
    pub share: f64,
    /// Height of the centre of mass above the table when resting on it (m).
    pub com_height: f64,
}

/// Coplanar hull triangles merge into one face when their normals are this close (cos 1°).
const SAME_PLANE_COS: f64 = 0.999_85;

/// The stable faces of the convex hull of `points`, most likely first, for a body whose centre of
/// mass is `com` (inside the hull). Empty when the points span no volume.
pub fn rest_faces(points: &[Point3<f64>], com: &Point3<f64>) -> Vec<RestFace> {
    let pts: Vec<_> = points
        .iter()
        .map(|p| parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    if pts.len() < 4 {
        return Vec::new();
    }
    let (vertices, triangles) = parry3d::transformation::convex_hull(&pts);
    let v: Vec<Point3<f64>> = vertices
        .iter()
        .map(|p| Point3::new(p.x as f64, p.y as f64, p.z as f64))
        .collect();
    let faces = merge_coplanar(&v, &triangles);
    let mut out: Vec<RestFace> = faces
        .iter()
        .filter_map(|face| {
            let n = face.normal;
            let height = (v[face.triangles[0][0] as usize] - com).dot(&n);
            let foot = com + n * height;
            let inside = face.triangles.iter().any(|t| {
                in_triangle(
                    &foot,
                    &v[t[0] as usize],
                    &v[t[1] as usize],
                    &v[t[2] as usize],
                    &n,
                )
            });
            let solid: f64 = face
                .triangles
                .iter()
                .map(|t| solid_angle(com, &v[t[0] as usize], &v[t[1] as usize], &v[t[2] as usize]))
                .sum();
            (inside && height > 0.0).then(|| RestFace {
                down: n,
                share: solid / (4.0 * std::f64::consts::PI),
                com_height: height,
            })
        })
        .collect();
    out.sort_by(|a, b| b.share.total_cmp(&a.share));
    out
}

struct Face {
    normal: Vector3<f64>,
    triangles: Vec<[u32; 3]>,
}

/// Hull triangles grouped into planar faces (same outward normal within 1°).
fn merge_coplanar(v: &[Point3<f64>], triangles: &[[u32; 3]]) -> Vec<Face> {
    let mut faces: Vec<Face> = Vec::new();
    for t in triangles {
        let [a, b, c] = t.map(|i| v[i as usize]);
        let Some(n) = (b - a).cross(&(c - a)).try_normalize(1e-18) else {
            continue;
        };
        match faces.iter_mut().find(|f| f.normal.dot(&n) > SAME_PLANE_COS) {
            Some(f) => f.triangles.push(*t),
            None => faces.push(Face {
                normal: n,
                triangles: vec![*t],
            }),
        }
    }
    faces
}

/// Whether `p` (on the plane of a, b, c, whose normal is `n`) lies in the triangle, edges included.
fn in_triangle(
    p: &Point3<f64>,
    a: &Point3<f64>,
    b: &Point3<f64>,
    c: &Point3<f64>,
    n: &Vector3<f64>,
) -> bool {
    let size = (b - a).norm().max((c - a).norm()).max(1e-9);
    let tolerance = -1e-9 * size * size;
    [(a, b), (b, c), (c, a)]
        .iter()
        .all(|(s, e)| (*e - *s).cross(&(p - *s)).dot(n) >= tolerance)
}

/// The solid angle of triangle a, b, c seen from `o` (Van Oosterom and Strackee 1983).
fn solid_angle(o: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> f64 {
    let (ra, rb, rc) = (a - o, b - o, c - o);
    let (la, lb, lc) = (ra.norm(), rb.norm(), rc.norm());
    let numerator = ra.dot(&rb.cross(&rc));
    let denominator = la * lb * lc + ra.dot(&rb) * lc + ra.dot(&rc) * lb + rb.dot(&rc) * la;
    2.0 * numerator.atan2(denominator).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cuboid(half: [f64; 3]) -> Vec<Point3<f64>> {
        let mut p = Vec::new();
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    p.push(Point3::new(sx * half[0], sy * half[1], sz * half[2]));
                }
            }
        }
        p
    }

    #[test]
    fn a_cube_rests_on_six_faces_of_one_sixth_each() {
        let faces = rest_faces(&cuboid([0.05; 3]), &Point3::origin());
        assert_eq!(faces.len(), 6);
        for f in &faces {
            assert!((f.share - 1.0 / 6.0).abs() < 1e-9, "{f:?}");
            assert!((f.com_height - 0.05).abs() < 1e-6);
        }
    }

    #[test]
    fn a_flat_box_rests_on_its_large_faces_most_often() {
        // 20 × 10 × 2 cm: the two large faces take most directions.
        let faces = rest_faces(&cuboid([0.1, 0.05, 0.01]), &Point3::origin());
        assert_eq!(faces.len(), 6);
        assert!(faces[0].down.z.abs() > 0.999 && faces[1].down.z.abs() > 0.999);
        assert!(faces[0].share > 0.35, "{:?}", faces[0]);
    }

    #[test]
    fn a_face_the_centre_of_mass_overhangs_is_not_stable() {
        // A prism whose section is the obtuse triangle (0, 0), (1, 0), (3, 0.3) in x–z: its centroid
        // (1.33, 0.1) stands beyond the short bottom edge, so the body does not rest on its bottom.
        let mut p = Vec::new();
        for y in [-0.2, 0.2] {
            for (x, z) in [(0.0, 0.0), (1.0, 0.0), (3.0, 0.3)] {
                p.push(Point3::new(x, y, z));
            }
        }
        let faces = rest_faces(&p, &Point3::new(4.0 / 3.0, 0.0, 0.1));
        assert!(faces.iter().all(|f| f.down.z > -0.9999), "{faces:?}");
        // It rests on its long slanted underside or top, and on its two ends.
        assert!(!faces.is_empty());
        // Near the +x end of a box, the +x face subtends about half of all directions.
        let faces = rest_faces(&cuboid([0.1, 0.02, 0.02]), &Point3::new(0.099, 0.0, 0.0));
        assert!(
            faces[0].down.x > 0.999 && faces[0].share > 0.4,
            "{:?}",
            faces[0]
        );
    }
}
