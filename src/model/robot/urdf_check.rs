//! Every number of a URDF held to its physical range before conversion (issue 36): `<mass
//! value="NaN"/>` made a link silently massless and `ixx="-1"` gave successful grasps; NaN joint origins
//! surfaced as "IK did not converge … NaN" without the file or the element; a mimic cycle overflowed the
//! stack. Errors name the file and the element (`joint[@name=j2]/origin`).

use std::collections::HashMap;
use std::path::Path;

use nalgebra::Matrix3;

use crate::base::error::{Error, Result};

/// Largest coordinate of an origin (m) and largest mass (kg) a robot's URDF may hold.
const MAX_OFFSET: f64 = 100.0;
const MAX_MASS: f64 = 1e4;
/// Largest effort (N or N m) and velocity (m/s or rad/s) limits.
const MAX_EFFORT: f64 = 1e6;
const MAX_VELOCITY: f64 = 1e3;

fn err(path: &Path, element: String, message: String) -> Error {
    Error::Urdf {
        path: path.to_path_buf(),
        element,
        message,
    }
}

fn finite_pose(path: &Path, element: String, pose: &urdf_rs::Pose) -> Result<()> {
    let ok = |v: &[f64; 3], max: f64| v.iter().all(|x| x.is_finite() && x.abs() <= max);
    if !ok(&pose.xyz.0, MAX_OFFSET) {
        return Err(err(
            path,
            format!("{element}/origin"),
            format!(
                "xyz must be finite, within {MAX_OFFSET} m: {:?}",
                pose.xyz.0
            ),
        ));
    }
    if !ok(&pose.rpy.0, 100.0) {
        return Err(err(
            path,
            format!("{element}/origin"),
            format!("rpy must be finite angles (rad): {:?}", pose.rpy.0),
        ));
    }
    Ok(())
}

/// The numbers of every link and joint of `robot`, and its mimic graph (no cycle).
pub(super) fn check(path: &Path, robot: &urdf_rs::Robot) -> Result<()> {
    for l in &robot.links {
        check_link(path, l)?;
    }
    for j in &robot.joints {
        check_joint(path, j)?;
    }
    check_mimic_chains(path, robot)
}

fn check_link(path: &Path, l: &urdf_rs::Link) -> Result<()> {
    let elem = format!("link[@name={}]", l.name);
    let i = &l.inertial;
    let mass = i.mass.value;
    if !(mass.is_finite() && (0.0..=MAX_MASS).contains(&mass)) {
        return Err(err(
            path,
            format!("{elem}/inertial/mass"),
            format!("a mass in [0, {MAX_MASS}] kg, not {mass}"),
        ));
    }
    finite_pose(path, format!("{elem}/inertial"), &i.origin)?;
    let t = &i.inertia;
    let m = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    if m.iter().any(|v| !v.is_finite()) {
        return Err(err(
            path,
            format!("{elem}/inertial/inertia"),
            format!("finite moments (kg m²), not {t:?}"),
        ));
    }
    if mass > 0.0 {
        // A rigid body's inertia tensor has principal moments ≥ 0 that obey the triangle inequality
        // (each at most the sum of the other two).
        let mut p: Vec<f64> = m.symmetric_eigen().eigenvalues.iter().copied().collect();
        p.sort_by(f64::total_cmp);
        let tol = 1e-9 * p[2].abs().max(1e-12);
        if p[0] < -tol || p[2] > p[0] + p[1] + tol {
            return Err(err(
                path,
                format!("{elem}/inertial/inertia"),
                format!(
                    "a physical inertia: principal moments ≥ 0 with each at most the sum of the other \
                     two, not {:.3e}, {:.3e}, {:.3e} (from ixx {}, iyy {}, izz {})",
                    p[0], p[1], p[2], t.ixx, t.iyy, t.izz
                ),
            ));
        }
    }
    for (k, c) in l.collision.iter().enumerate() {
        finite_pose(path, format!("{elem}/collision[{k}]"), &c.origin)?;
    }
    Ok(())
}

fn check_joint(path: &Path, j: &urdf_rs::Joint) -> Result<()> {
    let elem = format!("joint[@name={}]", j.name);
    finite_pose(path, elem.clone(), &j.origin)?;
    if j.axis.xyz.0.iter().any(|v| !v.is_finite()) {
        return Err(err(
            path,
            format!("{elem}/axis"),
            format!("a finite direction, not {:?}", j.axis.xyz.0),
        ));
    }
    let l = &j.limit;
    let moving = matches!(
        j.joint_type,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
    );
    if moving && !(l.lower.is_finite() && l.upper.is_finite()) {
        return Err(err(
            path,
            format!("{elem}/limit"),
            format!(
                "finite lower and upper limits, not {} and {}",
                l.lower, l.upper
            ),
        ));
    }
    if !(l.effort.is_finite() && (0.0..=MAX_EFFORT).contains(&l.effort)) {
        return Err(err(
            path,
            format!("{elem}/limit"),
            format!("an effort in [0, {MAX_EFFORT}], not {}", l.effort),
        ));
    }
    if !(l.velocity.is_finite() && (0.0..=MAX_VELOCITY).contains(&l.velocity)) {
        return Err(err(
            path,
            format!("{elem}/limit"),
            format!("a velocity in [0, {MAX_VELOCITY}], not {}", l.velocity),
        ));
    }
    if let Some(d) = &j.dynamics {
        if !(d.damping.is_finite()
            && d.damping >= 0.0
            && d.friction.is_finite()
            && d.friction >= 0.0)
        {
            return Err(err(
                path,
                format!("{elem}/dynamics"),
                format!(
                    "damping and friction finite and ≥ 0, not {} and {}",
                    d.damping, d.friction
                ),
            ));
        }
    }
    if let Some(m) = &j.mimic {
        let finite = |v: Option<f64>| v.is_none_or(|v| v.is_finite() && v.abs() <= 1e3);
        if !(finite(m.multiplier) && finite(m.offset)) {
            return Err(err(
                path,
                format!("{elem}/mimic"),
                format!(
                    "a finite multiplier and offset, not {:?} and {:?}",
                    m.multiplier, m.offset
                ),
            ));
        }
    }
    Ok(())
}

/// A mimic joint follows its leader, which may itself be a mimic; the chain must end at a joint that
/// moves on its own (a cycle made the displacement's recursion overflow the stack).
fn check_mimic_chains(path: &Path, robot: &urdf_rs::Robot) -> Result<()> {
    let leader: HashMap<&str, &str> = robot
        .joints
        .iter()
        .filter_map(|j| {
            j.mimic
                .as_ref()
                .map(|m| (j.name.as_str(), m.joint.as_str()))
        })
        .collect();
    for start in leader.keys() {
        let mut at = *start;
        for _ in 0..=leader.len() {
            match leader.get(at) {
                Some(next) => at = next,
                None => break,
            }
        }
        if leader.contains_key(at) {
            return Err(err(
                path,
                format!("joint[@name={start}]/mimic"),
                "a chain of mimic joints that ends at a joint moving on its own; this one is a cycle"
                    .into(),
            ));
        }
    }
    Ok(())
}
