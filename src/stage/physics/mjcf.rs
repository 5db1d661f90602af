//! The scene compiler for MuJoCo: the same [`Scene`] and [`Robot`] the rapier engine builds from,
//! written as MJCF in memory. Nothing here is a second copy of robot or object data: bodies, joints,
//! limits, efforts, inertias and collision primitives all come from the parsed URDF and object files.
//!
//! Compiled without the `mujoco` feature too, so the MJCF it writes is tested on every machine.
//!
//! Conventions of the generated model (the reason for each is in [`MujocoSettings`]):
//! - one body per URDF link, nested as the kinematic tree; a link's body frame is the URDF link frame,
//!   so body poses read back directly as `world_from_link`;
//! - one geom per object shape, named `part{p}_{k}`, so every contact names its part;
//! - a position actuator per movable joint (`kp`, `kv` from `robot.toml`, force range from the URDF
//!   effort), URDF mimic joints as `<equality><joint>` couplings;
//! - robot geoms never collide with each other (rapier's multibody ignores self-contacts the same way).

use std::fmt::Write;

use nalgebra::{UnitQuaternion, Vector3};
use parry3d::mass_properties::MassProperties;
use parry3d::shape::SharedShape;

use super::{pair_friction, PhysicsSettings};
use crate::base::error::{Error, Result};
use crate::base::math::{from_gvec, to_pose, Iso};
use crate::model::robot::{CollisionGeometry, JointKind, Robot};
use crate::model::scene::Scene;

/// Contact and solver parameters of the MuJoCo model that rapier has no counterpart for
/// (`[settings.physics.mujoco]`); time step, gravity and friction are shared in [`PhysicsSettings`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MujocoSettings {
    /// Contact `solref` (time constant s, damping ratio). MuJoCo's default 0.02 s let a 70 N pinch sink
    /// a pad several mm into a light part (its softness is an acceleration, so a hard squeeze of a
    /// light object goes deep); 2·dt, the smallest time constant MuJoCo's docs recommend, is what the
    /// contact-stiffness validation scene needs.
    pub contact_timeconst: f64,
    pub contact_dampratio: f64,
    /// Contact `solimp` (d0, dwidth, width m, midpoint, power): impedance rising from 0.95 to 0.99 over
    /// the first 1 mm of penetration.
    pub solimp: [f64; 5],
    /// `impratio`: friction-to-normal impedance ratio. 10 makes elliptic-cone friction nearly hard,
    /// which stops the slow creep of a held object that soft friction allows (MuJoCo's own grasping
    /// examples use 10).
    pub impratio: f64,
    /// Torsional friction of robot–object contacts (m): `condim` 4. A rubber pad touches over a patch;
    /// Coulomb friction over a disc of radius a resists twist with μ·N·(2/3)a, and a ≈ 4.5 mm for a
    /// Franka pad pressed on a handle gives 3 mm. rapier has no torsional friction (one point per
    /// contact), which is a known source of disagreement on long overhanging parts.
    pub torsional_friction: f64,
    /// Newton solver iterations per step (MuJoCo's default 100; it stops at tolerance 1e-8, in a few
    /// iterations on these scenes). rapier's PGS iteration count does not carry over.
    pub iterations: usize,
}

impl Default for MujocoSettings {
    fn default() -> Self {
        MujocoSettings {
            contact_timeconst: 0.004,
            contact_dampratio: 1.0,
            solimp: [0.95, 0.99, 0.001, 0.5, 2.0],
            impratio: 10.0,
            torsional_friction: 0.003,
            iterations: 100,
        }
    }
}

/// What a MuJoCo geom belongs to; index = geom id after compilation (names map back to these).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeomOwner {
    Table,
    Object { part: usize },
    Robot { link: usize },
}

/// A compiled scene: the MJCF text and the names the engine looks up after MuJoCo compiles it.
#[derive(Debug, Clone)]
pub struct Mjcf {
    pub xml: String,
    /// (geom name, owner) for every geom.
    pub geoms: Vec<(String, GeomOwner)>,
    /// MJCF joint name of each URDF joint that moves (index = URDF joint index).
    pub joint_names: Vec<Option<String>>,
    /// MJCF body name of each URDF link.
    pub link_bodies: Vec<String>,
    /// (actuator name, URDF joint index) in actuator order: the joint servos.
    pub actuators: Vec<(String, usize)>,
    /// (actuator name, leader, follower URDF joint indices): one position actuator on a fixed tendon
    /// `q_leader + q_follower` per [`Robot::tendon_pairs`] pair, after the joint servos.
    pub tendons: Vec<(String, usize, usize)>,
}

pub const OBJECT_BODY: &str = "object";

fn v3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", v.x, v.y, v.z)
}

/// MuJoCo quaternions are w x y z.
fn quat(q: &UnitQuaternion<f64>) -> String {
    format!("{} {} {} {}", q.w, q.i, q.j, q.k)
}

fn pose_attrs(iso: &Iso) -> String {
    format!(
        "pos=\"{}\" quat=\"{}\"",
        v3(&iso.translation.vector),
        quat(&iso.rotation)
    )
}

/// `<inertial>` from parry mass properties (the same numbers rapier gets).
fn inertial(m: &MassProperties) -> String {
    let com = from_gvec(m.local_com);
    let i = from_gvec(m.principal_inertia());
    let f = m.principal_inertia_local_frame;
    let frame = UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
        f.w as f64, f.x as f64, f.y as f64, f.z as f64,
    ));
    // MuJoCo rejects a zero principal moment (a point mass on a moving body); parry reports exact zeros
    // only for degenerate shapes, which the object loader already refuses.
    let floor = 1e-9;
    format!(
        "<inertial pos=\"{}\" quat=\"{}\" mass=\"{}\" diaginertia=\"{} {} {}\"/>",
        v3(&com),
        quat(&frame),
        m.mass(),
        i.x.max(floor),
        i.y.max(floor),
        i.z.max(floor)
    )
}

/// The geom element (and any mesh asset it needs) for one parry shape posed at `body_from_shape`.
fn shape_geom(
    name: &str,
    shape: &SharedShape,
    body_from_shape: &Iso,
    attrs: &str,
    assets: &mut String,
) -> Result<String> {
    if let Some(c) = shape.as_cuboid() {
        let h = from_gvec(c.half_extents);
        return Ok(format!(
            "<geom name=\"{name}\" type=\"box\" size=\"{}\" {} {attrs}/>",
            v3(&h),
            pose_attrs(body_from_shape)
        ));
    }
    if let Some(b) = shape.as_ball() {
        return Ok(format!(
            "<geom name=\"{name}\" type=\"sphere\" size=\"{}\" {} {attrs}/>",
            b.radius,
            pose_attrs(body_from_shape)
        ));
    }
    if let Some(c) = shape.as_capsule() {
        let a = body_from_shape * nalgebra::Point3::from(from_gvec(c.segment.a));
        let b = body_from_shape * nalgebra::Point3::from(from_gvec(c.segment.b));
        if (b - a).norm() < 1e-9 {
            return Ok(format!(
                "<geom name=\"{name}\" type=\"sphere\" size=\"{}\" pos=\"{}\" {attrs}/>",
                c.radius,
                v3(&a.coords)
            ));
        }
        return Ok(format!(
            "<geom name=\"{name}\" type=\"capsule\" size=\"{}\" fromto=\"{} {}\" {attrs}/>",
            c.radius,
            v3(&a.coords),
            v3(&b.coords)
        ));
    }
    if let Some(c) = shape.as_cylinder() {
        // parry cylinders run along y, MuJoCo's along z: a quarter turn about x maps z onto y.
        let z_to_y = Iso::rotation(Vector3::x() * -std::f64::consts::FRAC_PI_2);
        return Ok(format!(
            "<geom name=\"{name}\" type=\"cylinder\" size=\"{} {}\" {} {attrs}/>",
            c.radius,
            c.half_height,
            pose_attrs(&(body_from_shape * z_to_y))
        ));
    }
    let vertices: Vec<Vector3<f64>> = if let Some(p) = shape.as_convex_polyhedron() {
        p.points().iter().map(|v| from_gvec(*v)).collect()
    } else if let Some(m) = shape.as_trimesh() {
        // MuJoCo collides a mesh geom as its convex hull; triangle meshes are meant for static or
        // visual use, and the object loader decomposes concave meshes before they get here.
        m.vertices().iter().map(|v| from_gvec(*v)).collect()
    } else {
        return Err(Error::Physics {
            message: format!(
                "geom {name}: shape type {:?} has no MJCF form",
                shape.shape_type()
            ),
        });
    };
    let mut list = String::new();
    for v in &vertices {
        let _ = write!(list, "{} ", v3(v));
    }
    // `inertia="shell"` keeps the compiler from failing on a sliver hull's tiny volume; the body's
    // inertia is given explicitly anyway.
    let _ = writeln!(
        assets,
        "    <mesh name=\"{name}_mesh\" vertex=\"{}\" inertia=\"shell\"/>",
        list.trim_end()
    );
    Ok(format!(
        "<geom name=\"{name}\" type=\"mesh\" mesh=\"{name}_mesh\" {} {attrs}/>",
        pose_attrs(body_from_shape)
    ))
}

fn robot_geom(c: &crate::model::robot::CollisionShape) -> String {
    let pose = pose_attrs(&c.link_from_shape);
    match &c.geometry {
        CollisionGeometry::Box { half_extents } => {
            format!("type=\"box\" size=\"{}\" {pose}", v3(half_extents))
        }
        CollisionGeometry::Cylinder {
            radius,
            half_length,
        } => format!("type=\"cylinder\" size=\"{radius} {half_length}\" {pose}"),
        CollisionGeometry::Capsule {
            radius,
            half_length,
        } => format!("type=\"capsule\" size=\"{radius} {half_length}\" {pose}"),
        CollisionGeometry::Sphere { radius } => format!("type=\"sphere\" size=\"{radius}\" {pose}"),
    }
}

// Collision bits: robot geoms (type 2) collide with the object (affinity 2) and the table (affinity 2)
// but not with each other (robot affinity 0); object–table contacts come only from explicit pairs
// (object type 1 & table affinity 2 = 0), so each pair carries its own mean friction.
const ROBOT_BITS: &str = "contype=\"2\" conaffinity=\"0\"";
const OBJECT_BITS: &str = "contype=\"1\" conaffinity=\"2\"";
const TABLE_BITS: &str = "contype=\"4\" conaffinity=\"2\"";

/// Compiles `scene` and `robot` to MJCF. The robot starts at its zero configuration in the file; the
/// engine sets `q0` after loading.
pub fn compile(scene: &Scene, robot: &Robot, settings: &PhysicsSettings) -> Result<Mjcf> {
    let mj = &settings.mujoco;
    let model = &robot.model;
    let mut assets = String::new();
    let mut body = String::new();
    let mut geoms = Vec::new();
    let mut joint_names = vec![None; model.joints.len()];
    let mut link_bodies = vec![String::new(); model.links.len()];
    let mut actuators = Vec::new();
    let solref = format!("{} {}", mj.contact_timeconst, mj.contact_dampratio);
    let solimp = mj
        .solimp
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(" ");

    // Table: a static box in the world body. Its friction applies to robot–table contacts (priority
    // 2); object–table contacts use explicit pairs below.
    let (table_pose, table_shape) = scene.layout.table_shape();
    let table_friction = scene.layout.table.friction;
    let table_geom = shape_geom(
        "table",
        &table_shape,
        &table_pose,
        &format!("{TABLE_BITS} priority=\"2\" friction=\"{table_friction} 0 0\""),
        &mut assets,
    )?;
    let _ = writeln!(body, "    {table_geom}");
    geoms.push(("table".to_string(), GeomOwner::Table));

    // Object: one free body. The inertial is the sum of the parts' parry mass properties at each
    // part's own density (what rapier integrates); geoms carry no mass of their own.
    let mut mprops = MassProperties::default();
    let mut object_geoms = String::new();
    let mut pairs = String::new();
    for (pi, part) in scene.object.parts.iter().enumerate() {
        let density = part.density() as f32;
        // Robot–object friction: the object geom has the higher priority, so MuJoCo uses its
        // coefficients for the pair; writing the pair's combined value there gives the same friction
        // as rapier's combine rule.
        let mu = pair_friction(part.friction, settings.robot_friction);
        let mu_table = pair_friction(part.friction, table_friction);
        for (k, (local, shape)) in part.shapes.iter().enumerate() {
            mprops += shape.mass_properties(density).transform_by(&to_pose(local));
            let name = format!("part{pi}_{k}");
            let g = shape_geom(
                &name,
                shape,
                local,
                &format!(
                    "{OBJECT_BITS} priority=\"1\" condim=\"4\" friction=\"{mu} {} 0.0001\"",
                    mj.torsional_friction
                ),
                &mut assets,
            )?;
            let _ = writeln!(object_geoms, "      {g}");
            let _ = writeln!(
                pairs,
                "    <pair geom1=\"{name}\" geom2=\"table\" condim=\"3\" friction=\"{mu_table} {mu_table} 0 0 0\" solref=\"{solref}\" solimp=\"{solimp}\"/>"
            );
            geoms.push((name, GeomOwner::Object { part: pi }));
        }
    }
    if mprops.mass() <= 0.0 {
        return Err(Error::Physics {
            message: format!("object {} has no mass", scene.object.name),
        });
    }
    let _ = writeln!(
        body,
        "    <body name=\"{OBJECT_BODY}\" {}>\n      <freejoint name=\"object_free\"/>\n      {}",
        pose_attrs(&scene.world_from_object),
        inertial(&mprops)
    );
    body.push_str(&object_geoms);
    body.push_str("    </body>\n");

    let tendons: Vec<(String, usize, usize)> = robot
        .tendon_pairs()
        .into_iter()
        .map(|(leader, follower)| (format!("tendon{follower}"), leader, follower))
        .collect();
    let tendon_joints: Vec<usize> = tendons.iter().flat_map(|(_, l, f)| [*l, *f]).collect();
    // Robot: the kinematic tree from the base link, each body at its URDF joint origin.
    let mut tree = TreeWriter {
        robot,
        robot_friction: settings.robot_friction,
        robot_margin: settings.robot_contact_skin,
        out: &mut body,
        geoms: &mut geoms,
        joint_names: &mut joint_names,
        link_bodies: &mut link_bodies,
        actuators: &mut actuators,
        tendon_joints: &tendon_joints,
    };
    tree.link(0, &robot.world_from_base, 0);

    let mut actuator_xml = actuator_xml(robot, &joint_names, &actuators);
    let tendon_xml = tendon_xml(robot, &joint_names, &tendons, &mut actuator_xml);
    let equality = equality_xml(robot, &joint_names, &tendons, &solref);

    let g = settings.gravity;
    let xml = format!(
        r#"<mujoco model="partgrasp">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false" boundmass="1e-6" boundinertia="1e-10"/>
  <option timestep="{dt}" gravity="0 0 {ng}" integrator="implicitfast" cone="elliptic" impratio="{impratio}" iterations="{iters}"/>
  <default>
    <geom solref="{solref}" solimp="{solimp}" condim="3"/>
  </default>
  <asset>
{assets}  </asset>
  <worldbody>
{body}  </worldbody>
  <contact>
{pairs}  </contact>
  <tendon>
{tendon_xml}  </tendon>
  <actuator>
{actuator_xml}  </actuator>
  <equality>
{equality}  </equality>
</mujoco>
"#,
        dt = settings.dt,
        ng = -g,
        impratio = mj.impratio,
        iters = mj.iterations,
    );
    Ok(Mjcf {
        xml,
        geoms,
        joint_names,
        link_bodies,
        actuators,
        tendons,
    })
}

/// A fixed tendon per tendon-driven pair (`q_leader + q_follower`, as Menagerie's `rh_FFJ0` …), and
/// its position actuator appended to `actuator_xml`: the leader's gains and effort limit, which the
/// tendon's force cannot exceed (Menagerie: `forcerange="-1 1"` on every finger tendon).
fn tendon_xml(
    robot: &Robot,
    joint_names: &[Option<String>],
    tendons: &[(String, usize, usize)],
    actuator_xml: &mut String,
) -> String {
    let mut xml = String::new();
    for (name, leader, follower) in tendons {
        let j = &robot.model.joints[*leader];
        let (kp, kv) = robot.servo_gains(j);
        let (l, f) = (
            joint_names[*leader].as_deref().unwrap_or_default(),
            joint_names[*follower].as_deref().unwrap_or_default(),
        );
        let _ = writeln!(
            xml,
            "    <fixed name=\"{name}\"><joint joint=\"{l}\" coef=\"1\"/><joint joint=\"{f}\" coef=\"1\"/></fixed>"
        );
        let _ = writeln!(
            actuator_xml,
            "    <position name=\"{name}\" tendon=\"{name}\" kp=\"{kp}\" kv=\"{kv}\" ctrllimited=\"false\" forcelimited=\"true\" forcerange=\"{} {}\"/>",
            -j.effort, j.effort
        );
    }
    xml
}

/// A position servo per actuated joint, with the robot's gains and the URDF effort as force range.
fn actuator_xml(
    robot: &Robot,
    joint_names: &[Option<String>],
    actuators: &[(String, usize)],
) -> String {
    let model = &robot.model;
    let mut actuator_xml = String::new();
    for (name, ji) in actuators {
        let j = &model.joints[*ji];
        let (kp, kv) = robot.servo_gains(j);
        let jname = joint_names[*ji].as_deref().unwrap_or_default();
        let _ = writeln!(
            actuator_xml,
            "    <position name=\"{name}\" joint=\"{jname}\" kp=\"{kp}\" kv=\"{kv}\" ctrllimited=\"false\" forcelimited=\"true\" forcerange=\"{} {}\"/>",
            -j.effort, j.effort
        );
    }
    actuator_xml
}

/// A joint equality per URDF mimic joint, except the tendon-driven ones.
fn equality_xml(
    robot: &Robot,
    joint_names: &[Option<String>],
    tendons: &[(String, usize, usize)],
    solref: &str,
) -> String {
    let model = &robot.model;
    let tendon_driven: Vec<usize> = tendons.iter().map(|t| t.2).collect();
    let mut equality = String::new();
    for (ji, j) in model.joints.iter().enumerate() {
        if tendon_driven.contains(&ji) {
            continue; // the tendon couples it, and lets it conform
        }
        let (Some(mimic), Some(follower)) = (j.mimic, joint_names[ji].as_deref()) else {
            continue;
        };
        let Some(leader) = joint_names[mimic.joint].as_deref() else {
            continue;
        };
        // q_follower = offset + multiplier · q_leader, solved with the contacts (a rack or tendon).
        let _ = writeln!(
            equality,
            "    <joint joint1=\"{follower}\" joint2=\"{leader}\" polycoef=\"{} {} 0 0 0\" solref=\"{solref}\"/>",
            mimic.offset, mimic.multiplier
        );
    }
    equality
}

/// Writes the robot's body tree, collecting the names the engine looks up.
struct TreeWriter<'a> {
    robot: &'a Robot,
    robot_friction: f64,
    /// rapier's robot contact skin: contacts act this far before the surfaces touch.
    robot_margin: f64,
    out: &'a mut String,
    geoms: &'a mut Vec<(String, GeomOwner)>,
    joint_names: &'a mut [Option<String>],
    link_bodies: &'a mut [String],
    actuators: &'a mut Vec<(String, usize)>,
    /// URDF joints on a tendon (driven by the tendon's actuator, not their own).
    tendon_joints: &'a [usize],
}

impl TreeWriter<'_> {
    fn link(&mut self, link: usize, parent_from_link: &Iso, depth: usize) {
        let robot = self.robot;
        let model = &robot.model;
        let indent = "  ".repeat(depth + 2);
        let name = format!("link{link}");
        let _ = writeln!(
            self.out,
            "{indent}<body name=\"{name}\" {}>",
            pose_attrs(parent_from_link)
        );
        self.link_bodies[link] = name;
        if let Some((ji, j)) = model
            .joints
            .iter()
            .enumerate()
            .find(|(_, j)| j.child == link && j.kind != JointKind::Fixed)
        {
            let jname = format!("joint{ji}");
            let kind = match j.kind {
                JointKind::Revolute => "hinge",
                _ => "slide",
            };
            let armature = if robot.is_finger_joint(j) {
                robot.control.finger_armature
            } else {
                robot.control.arm_armature
            };
            let range = if j.lower.is_finite() && j.upper.is_finite() {
                format!("limited=\"true\" range=\"{} {}\"", j.lower, j.upper)
            } else {
                "limited=\"false\"".to_string()
            };
            let on_tendon = self.tendon_joints.contains(&ji);
            // A tendon's actuator damps the pair's sum only; each joint's own damping (the finger
            // servos' 0.05 N m s/rad, Menagerie's joint damping) damps how the pair splits.
            let damping = match robot.dexterous().filter(|_| on_tendon) {
                Some(hand) => format!(
                    " damping=\"{}\" stiffness=\"{}\" springref=\"0\"",
                    robot.control.finger_damping, hand.tendon_spring
                ),
                None => String::new(),
            };
            let _ = writeln!(
                self.out,
                "{indent}  <joint name=\"{jname}\" type=\"{kind}\" axis=\"{}\" armature=\"{armature}\"{damping} {range}/>",
                v3(&j.axis.into_inner())
            );
            self.joint_names[ji] = Some(jname);
            if !on_tendon {
                self.actuators.push((format!("act{ji}"), ji));
            }
        }
        if let Some(i) = &model.links[link].inertial {
            let m = &i.inertia;
            let _ = writeln!(
                self.out,
                "{indent}  <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
                v3(&i.com),
                i.mass,
                m[(0, 0)],
                m[(1, 1)],
                m[(2, 2)],
                m[(0, 1)],
                m[(0, 2)],
                m[(1, 2)]
            );
        }
        for (k, c) in model.links[link].collisions.iter().enumerate() {
            let gname = format!("link{link}_{k}");
            let _ = writeln!(
                self.out,
                "{indent}  <geom name=\"{gname}\" {} {ROBOT_BITS} friction=\"{} 0 0\" margin=\"{}\"/>",
                robot_geom(c),
                self.robot_friction,
                self.robot_margin
            );
            self.geoms.push((gname, GeomOwner::Robot { link }));
        }
        for j in model.joints.iter().filter(|j| j.parent == link) {
            self.link(j.child, &j.parent_from_joint, depth + 1);
        }
        let _ = writeln!(self.out, "{indent}</body>");
    }
}
