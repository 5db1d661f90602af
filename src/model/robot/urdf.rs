//! URDF → [`RobotModel`] conversion, isolated here so that the rest of the crate never sees `urdf_rs` types.
//! Errors name the file and the URDF element (link or joint) that is wrong.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix3, Unit, Vector3};

use super::{CollisionGeometry, CollisionShape, Inertial, Joint, JointKind, Link, RobotModel};
use crate::base::error::{Error, Result};
use crate::base::math::iso_from_xyz_rpy;

fn urdf_err(path: &Path, element: impl Into<String>, message: impl Into<String>) -> Error {
    Error::Urdf {
        path: path.to_path_buf(),
        element: element.into(),
        message: message.into(),
    }
}

/// Loads and converts a URDF file.
pub fn load(path: &Path) -> Result<RobotModel> {
    from_str(&crate::base::error::read_input(path)?, path)
}

/// Converts URDF text (errors name `path`).
pub fn from_str(text: &str, path: &Path) -> Result<RobotModel> {
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| urdf_err(path, "robot", format!("does not parse: {e}")))?;
    convert(path, &robot)
}

fn convert(path: &Path, robot: &urdf_rs::Robot) -> Result<RobotModel> {
    if robot.links.is_empty() {
        return Err(urdf_err(path, "robot", "has no <link>"));
    }
    super::urdf_check::check(path, robot)?;
    let tree = Tree::of(path, robot)?;
    let new_index: HashMap<usize, usize> = tree
        .order
        .iter()
        .enumerate()
        .map(|(n, &o)| (o, n))
        .collect();
    let mut links = Vec::with_capacity(tree.order.len());
    for &o in &tree.order {
        links.push(convert_link(path, &robot.links[o])?);
    }
    let (joints, dof) = convert_joints(path, robot, &tree, &new_index)?;
    Ok(RobotModel {
        name: robot.name.clone(),
        links,
        joints,
        dof_count: dof,
    })
}

/// The URDF's link tree: each link's index by name, its parent joint, and a topological order.
struct Tree<'r> {
    by_name: HashMap<&'r str, usize>,
    parent_joint: Vec<Option<usize>>,
    /// Breadth-first from the root, so parents always precede children.
    order: Vec<usize>,
}

impl<'r> Tree<'r> {
    fn of(path: &Path, robot: &'r urdf_rs::Robot) -> Result<Self> {
        let mut by_name: HashMap<&str, usize> = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if by_name.insert(l.name.as_str(), i).is_some() {
                return Err(urdf_err(
                    path,
                    format!("link[@name={}]", l.name),
                    "duplicate link name",
                ));
            }
        }
        // Which link is a child of which joint; the root is the one link that is nobody's child.
        let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
        for (j, joint) in robot.joints.iter().enumerate() {
            let elem = || format!("joint[@name={}]", joint.name);
            let p = *by_name.get(joint.parent.link.as_str()).ok_or_else(|| {
                urdf_err(
                    path,
                    elem(),
                    format!("parent link `{}` does not exist", joint.parent.link),
                )
            })?;
            let c = *by_name.get(joint.child.link.as_str()).ok_or_else(|| {
                urdf_err(
                    path,
                    elem(),
                    format!("child link `{}` does not exist", joint.child.link),
                )
            })?;
            if p == c {
                return Err(urdf_err(path, elem(), "parent and child are the same link"));
            }
            if parent_joint[c].replace(j).is_some() {
                return Err(urdf_err(
                    path,
                    elem(),
                    format!("link `{}` has two parent joints", joint.child.link),
                ));
            }
        }
        let roots: Vec<usize> = (0..robot.links.len())
            .filter(|&i| parent_joint[i].is_none())
            .collect();
        if roots.len() != 1 {
            return Err(urdf_err(
                path,
                "robot",
                format!("expected exactly one root link, found {}", roots.len()),
            ));
        }
        // Topological order: breadth-first from the root, so parents always precede children.
        let mut order = vec![roots[0]];
        let mut k = 0;
        while k < order.len() {
            let l = order[k];
            for joint in &robot.joints {
                if by_name[joint.parent.link.as_str()] == l {
                    let c = by_name[joint.child.link.as_str()];
                    if order.contains(&c) {
                        return Err(urdf_err(
                            path,
                            format!("joint[@name={}]", joint.name),
                            "forms a cycle",
                        ));
                    }
                    order.push(c);
                }
            }
            k += 1;
        }
        if order.len() != robot.links.len() {
            return Err(urdf_err(
                path,
                "robot",
                "links are not all connected to the root",
            ));
        }
        Ok(Tree {
            by_name,
            parent_joint,
            order,
        })
    }
}

/// The joints in the order of their child links (so joint order is topological too), with their DOF
/// indices and mimic couplings; and the DOF count.
fn convert_joints(
    path: &Path,
    robot: &urdf_rs::Robot,
    tree: &Tree,
    new_index: &HashMap<usize, usize>,
) -> Result<(Vec<Joint>, usize)> {
    let mut joints = Vec::new();
    let mut dof = 0;
    let mut joint_names: HashMap<String, usize> = HashMap::new();
    // Joints in the order of their child links (so joint order is topological too).
    for &o in tree.order.iter().skip(1) {
        let j = tree.parent_joint[o].ok_or_else(|| {
            urdf_err(
                path,
                "robot",
                "a link other than the root has no parent joint",
            )
        })?;
        let uj = &robot.joints[j];
        let elem = format!("joint[@name={}]", uj.name);
        let kind = match uj.joint_type {
            urdf_rs::JointType::Fixed => JointKind::Fixed,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            ref other => {
                return Err(urdf_err(path, elem, format!("joint type {other:?} is not supported (fixed, revolute, continuous, prismatic)")))
            }
        };
        let axis = Vector3::from(uj.axis.xyz.0);
        if kind != JointKind::Fixed && axis.norm() < 1e-9 {
            return Err(urdf_err(path, elem, "axis must be a non-zero vector"));
        }
        let (lower, upper) = match (kind, &uj.joint_type) {
            (_, urdf_rs::JointType::Continuous) => (f64::NEG_INFINITY, f64::INFINITY),
            (JointKind::Fixed, _) => (0.0, 0.0),
            _ => (uj.limit.lower, uj.limit.upper),
        };
        if lower.is_nan() || upper.is_nan() || lower > upper {
            return Err(urdf_err(
                path,
                format!("{elem}/limit"),
                format!("lower {lower} must not exceed upper {upper}"),
            ));
        }
        let dof_index = if kind == JointKind::Fixed {
            None
        } else {
            dof += 1;
            Some(dof - 1)
        };
        joint_names.insert(uj.name.clone(), joints.len());
        joints.push(Joint {
            name: uj.name.clone(),
            kind,
            parent: new_index[&tree.by_name[uj.parent.link.as_str()]],
            child: new_index[&o],
            parent_from_joint: iso_from_xyz_rpy(uj.origin.xyz.0, uj.origin.rpy.0),
            axis: Unit::new_normalize(if axis.norm() < 1e-9 {
                Vector3::z()
            } else {
                axis
            }),
            lower,
            upper,
            effort: uj.limit.effort,
            velocity: uj.limit.velocity,
            dof: dof_index,
            mimic: None,
        });
    }
    // Mimic joints (e.g. coupled finger joints) refer to another joint by name.
    for uj in &robot.joints {
        if let Some(m) = &uj.mimic {
            let me = joint_names[&uj.name];
            let leader = *joint_names.get(&m.joint).ok_or_else(|| {
                urdf_err(
                    path,
                    format!("joint[@name={}]/mimic", uj.name),
                    format!("mimics unknown joint `{}`", m.joint),
                )
            })?;
            joints[me].mimic = Some(super::Mimic {
                joint: leader,
                multiplier: m.multiplier.unwrap_or(1.0),
                offset: m.offset.unwrap_or(0.0),
            });
        }
    }
    Ok((joints, dof))
}

fn convert_link(path: &Path, l: &urdf_rs::Link) -> Result<Link> {
    let elem = format!("link[@name={}]", l.name);
    let i = &l.inertial;
    let inertial = if i.mass.value > 0.0 {
        let m = Matrix3::new(
            i.inertia.ixx,
            i.inertia.ixy,
            i.inertia.ixz, //
            i.inertia.ixy,
            i.inertia.iyy,
            i.inertia.iyz, //
            i.inertia.ixz,
            i.inertia.iyz,
            i.inertia.izz,
        );
        let origin = iso_from_xyz_rpy(i.origin.xyz.0, i.origin.rpy.0);
        let r = origin.rotation.to_rotation_matrix();
        // Inertia about the COM, expressed in the link frame.
        let inertia = r.matrix() * m * r.matrix().transpose();
        Some(Inertial {
            mass: i.mass.value,
            com: origin.translation.vector,
            inertia,
        })
    } else if i.mass.value < 0.0 {
        return Err(urdf_err(
            path,
            format!("{elem}/inertial/mass"),
            "mass must not be negative",
        ));
    } else {
        None
    };
    let mut collisions = Vec::new();
    for (k, c) in l.collision.iter().enumerate() {
        let cel = || format!("{elem}/collision[{k}]");
        let positive = |v: f64, what: &str| -> Result<f64> {
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(urdf_err(
                    path,
                    cel(),
                    format!("{what} must be positive, got {v}"),
                ))
            }
        };
        let geometry = match &c.geometry {
            urdf_rs::Geometry::Box { size } => CollisionGeometry::Box {
                half_extents: Vector3::new(
                    positive(size.0[0], "box size x")? / 2.0,
                    positive(size.0[1], "box size y")? / 2.0,
                    positive(size.0[2], "box size z")? / 2.0,
                ),
            },
            urdf_rs::Geometry::Cylinder { radius, length } => CollisionGeometry::Cylinder {
                radius: positive(*radius, "cylinder radius")?,
                half_length: positive(*length, "cylinder length")? / 2.0,
            },
            urdf_rs::Geometry::Capsule { radius, length } => CollisionGeometry::Capsule {
                radius: positive(*radius, "capsule radius")?,
                half_length: positive(*length, "capsule length")? / 2.0,
            },
            urdf_rs::Geometry::Sphere { radius } => CollisionGeometry::Sphere {
                radius: positive(*radius, "sphere radius")?,
            },
            urdf_rs::Geometry::Mesh { filename, .. } => {
                return Err(urdf_err(
                    path,
                    cel(),
                    format!("mesh collision geometry ({filename}) is not supported for robots; use primitives"),
                ))
            }
        };
        collisions.push(CollisionShape {
            name: c.name.clone().unwrap_or_default(),
            link_from_shape: iso_from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0),
            geometry,
        });
    }
    Ok(Link {
        name: l.name.clone(),
        inertial,
        collisions,
    })
}
