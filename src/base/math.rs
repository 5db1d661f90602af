//! Small math helpers and the one place where our nalgebra (f64) kinematics meets the glam (f32) types
//! of parry/rapier. Keep every conversion here so frames cannot be mixed up elsewhere.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Rotation, Vector as GVec};
use serde::{Deserialize, Serialize};

pub type Iso = Isometry3<f64>;

/// A pose as written in our TOML files: translation and roll-pitch-yaw (URDF convention,
/// R = Rz(yaw)·Ry(pitch)·Rx(roll)), both optional.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    #[serde(default)]
    pub xyz: [f64; 3],
    #[serde(default)]
    pub rpy: [f64; 3],
}

impl PoseSpec {
    pub fn is_identity(&self) -> bool {
        self.xyz == [0.0; 3] && self.rpy == [0.0; 3]
    }

    pub fn to_iso(&self) -> Iso {
        iso_from_xyz_rpy(self.xyz, self.rpy)
    }
}

pub fn iso_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Iso {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

pub fn to_gvec(v: &Vector3<f64>) -> GVec {
    GVec::new(v.x as f32, v.y as f32, v.z as f32)
}

pub fn pt_to_gvec(p: &Point3<f64>) -> GVec {
    GVec::new(p.x as f32, p.y as f32, p.z as f32)
}

pub fn from_gvec(v: GVec) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

pub fn to_pose(iso: &Iso) -> Pose {
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        to_gvec(&iso.translation.vector),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

pub fn from_pose(p: &Pose) -> Iso {
    let r = p.rotation;
    Isometry3::from_parts(
        Translation3::from(from_gvec(p.translation)),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            r.w as f64, r.x as f64, r.y as f64, r.z as f64,
        )),
    )
}

/// The rotation that maps the x axis onto `axis` (used to build joint frames whose x is the joint axis).
pub fn rotation_x_to(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    let x = Vector3::x();
    UnitQuaternion::rotation_between(&x, axis).unwrap_or_else(|| {
        // Antiparallel: any half turn about an axis orthogonal to x.
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

/// Position and rotation distance between two poses.
pub fn pose_error(a: &Iso, b: &Iso) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dr = (a.rotation.inverse() * b.rotation).angle();
    (dp, dr)
}

/// A right-handed rotation whose columns are the given x, y, z axes (orthonormalised from z and y).
pub fn rotation_from_zy(z: &Vector3<f64>, y_hint: &Vector3<f64>) -> UnitQuaternion<f64> {
    let z = z.normalize();
    let mut y = y_hint - z * z.dot(y_hint);
    if y.norm() < 1e-9 {
        y = z.cross(&Vector3::x());
        if y.norm() < 1e-9 {
            y = z.cross(&Vector3::y());
        }
    }
    let y = y.normalize();
    let x = y.cross(&z);
    let m = nalgebra::Matrix3::from_columns(&[x, y, z]);
    UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m))
}

/// Minimum-jerk time scaling: s(τ) and ds/dτ for τ ∈ [0, 1].
pub fn min_jerk(tau: f64) -> (f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let s = t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
    let ds = 30.0 * t * t * (1.0 - 2.0 * t + t * t);
    (s, ds)
}
