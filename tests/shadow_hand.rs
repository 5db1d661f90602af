//! The Shadow Dexterous Hand model (robots/ur5e_shadow/shadow_hand_right.urdf) against Shadow's
//! published kinematics (facts.md): joint count, ranges, the J1–J2 coupling, finger geometry.

mod common;

use std::path::Path;

use nalgebra::Vector3;
use partgrasp::model::robot::{JointKind, RobotModel};

fn hand() -> RobotModel {
    RobotModel::from_urdf(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/ur5e_shadow/shadow_hand_right.urdf"),
    )
    .expect("hand loads")
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

#[test]
fn twenty_four_joints_with_the_published_ranges() {
    let m = hand();
    let movable: Vec<_> = m
        .joints
        .iter()
        .filter(|j| j.kind != JointKind::Fixed)
        .collect();
    assert_eq!(movable.len(), 24);
    let range = |name: &str| {
        let j = &m.joints[m.joint_index(name).unwrap_or_else(|| panic!("{name}"))];
        (j.lower, j.upper)
    };
    let close =
        |(a, b): (f64, f64), (c, d): (f64, f64)| (a - c).abs() < 1e-4 && (b - d).abs() < 1e-4;
    assert!(close(range("WRJ2"), (deg(-30.0), deg(10.0))));
    assert!(close(range("WRJ1"), (deg(-40.0), deg(28.0))));
    for f in ["FF", "MF", "RF", "LF"] {
        assert!(
            close(range(&format!("{f}J4")), (deg(-20.0), deg(20.0))),
            "{f}J4"
        );
        assert!(
            close(range(&format!("{f}J3")), (deg(-15.0), deg(90.0))),
            "{f}J3"
        );
        assert!(close(range(&format!("{f}J2")), (0.0, deg(90.0))), "{f}J2");
        assert!(close(range(&format!("{f}J1")), (0.0, deg(90.0))), "{f}J1");
    }
    assert!(close(range("LFJ5"), (0.0, deg(45.0))));
    assert!(close(range("THJ5"), (deg(-60.0), deg(60.0))));
    assert!(close(range("THJ4"), (0.0, deg(70.0))));
    assert!(close(range("THJ3"), (deg(-12.0), deg(12.0))));
    assert!(close(range("THJ2"), (deg(-40.0), deg(40.0))));
    assert!(close(range("THJ1"), (deg(-15.0), deg(90.0))));
}

#[test]
fn distal_joints_are_coupled_to_the_middle_joints() {
    let m = hand();
    for f in ["FF", "MF", "RF", "LF"] {
        let j1 = &m.joints[m.joint_index(&format!("{f}J1")).unwrap()];
        let mimic = j1.mimic.expect("J1 mimics J2");
        assert_eq!(m.joints[mimic.joint].name, format!("{f}J2"));
        assert_eq!((mimic.multiplier, mimic.offset), (1.0, 0.0));
    }
    // The other 20 joints are each driven on their own.
    let coupled = m.joints.iter().filter(|j| j.mimic.is_some()).count();
    assert_eq!(coupled, 4);
}

#[test]
fn fingertips_sit_where_the_published_lengths_put_them_and_flex_toward_the_palm() {
    let m = hand();
    let palm = m.link_index("palm").unwrap();
    let tip = |q: &[f64], finger: &str| {
        let poses = m.link_poses(q);
        let distal = m.link_index(&format!("{finger}_distal")).unwrap();
        let length = if finger == "TH" { 0.0275 } else { 0.026 };
        (poses[palm].inverse() * poses[distal])
            .transform_point(&nalgebra::Point3::new(0.0, 0.0, length))
    };
    let zero = vec![0.0; m.dof_count];
    // Straight fingers: knuckle + 0.045 + 0.025 + 0.026 along the palm's z.
    let ff = tip(&zero, "FF");
    assert!(
        (ff.coords - Vector3::new(0.033, 0.0, 0.095 + 0.096)).norm() < 1e-6,
        "{ff:?}"
    );
    let mf = tip(&zero, "MF");
    assert!(
        (mf.coords - Vector3::new(0.011, 0.0, 0.099 + 0.096)).norm() < 1e-6,
        "{mf:?}"
    );
    // FFJ3 at 90°: the finger points to the palm side (−y) from its knuckle.
    let mut bent = zero.clone();
    let j3 = m.joint_index("FFJ3").unwrap();
    bent[m.joints[j3].dof.unwrap()] = deg(90.0);
    let b = tip(&bent, "FF");
    assert!(
        (b.z - 0.095).abs() < 1e-6 && (b.y + 0.096).abs() < 1e-6,
        "{b:?}"
    );
}

/// The hand on the UR5e's flange (the arm–hand rig of the paper's second robot): one tree, the arm's
/// joint vector a prefix of the combined one, the palm where the adapter and the forearm put it.
#[test]
fn the_hand_mounts_on_the_ur5e_flange_as_one_tree() {
    use partgrasp::base::math::Iso;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut rig = RobotModel::from_urdf(&root.join("robots/ur5e_shadow/ur5e.urdf")).unwrap();
    let hand = hand();
    let flange = rig.link_index("flange").unwrap();
    // A 10 mm adapter plate, the forearm's axis along the flange's z.
    let adapter = Iso::translation(0.0, 0.0, 0.010);
    rig.attach(&hand, flange, "adapter", adapter).unwrap();
    assert_eq!(rig.dof_count, 6 + hand.dof_count);
    let movable = rig
        .joints
        .iter()
        .filter(|j| j.kind != JointKind::Fixed)
        .count();
    assert_eq!(movable, 30);
    // Coupling survives the index shift: FFJ1 still mimics FFJ2.
    let ffj1 = &rig.joints[rig.joint_index("FFJ1").unwrap()];
    assert_eq!(rig.joints[ffj1.mimic.unwrap().joint].name, "FFJ2");
    let mut q = vec![0.0; rig.dof_count];
    for (i, v) in q.iter_mut().enumerate().take(6) {
        *v = 0.3 * (i as f64 + 1.0) - 1.0;
    }
    let poses = rig.link_poses(&q);
    let palm = poses[rig.link_index("palm").unwrap()];
    // Wrist joints at zero: palm = flange · adapter · (0, −0.010, 0.213 + 0.034).
    let expected = poses[flange] * adapter * Iso::translation(0.0, -0.010, 0.247);
    assert!((palm.translation.vector - expected.translation.vector).norm() < 1e-9);
    // The arm's closed-form IK still sees a UR arm on the combined model.
    let chain = partgrasp::model::robot::SerialChain::new(&rig, flange, Iso::identity());
    assert!(partgrasp::model::robot::UrAnalyticIk::new(&rig, &chain).is_ok());
    // Mounting the same hand twice is an error naming the clash.
    let err = rig
        .attach(&hand, flange, "adapter2", adapter)
        .unwrap_err()
        .to_string();
    assert!(err.contains("forearm"), "{err}");
}

fn ur5e_shadow() -> partgrasp::model::robot::Robot {
    partgrasp::model::robot::Robot::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/ur5e_shadow"),
    )
    .expect("ur5e_shadow loads")
}

/// The assembled robot: arm, hand and camera in one tree, the hand's fingers and pre-shapes resolved,
/// the wrist held by arm servos (not a finger DOF), the closed-form IK selected.
#[test]
fn the_ur5e_shadow_robot_assembles_arm_hand_and_camera() {
    let robot = ur5e_shadow();
    assert_eq!(robot.arm.ndof(), 6);
    assert_eq!(robot.model.dof_count, 30);
    let hand = robot.dexterous().expect("a dexterous hand");
    assert!(robot.gripper().is_none());
    assert_eq!(hand.fingers.len(), 5);
    assert_eq!(hand.fingers.iter().filter(|f| f.thumb).count(), 1);
    let names: Vec<&str> = hand.preshapes.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["pinch", "tripod", "wrap", "hook"]);
    // 22 finger DOFs (24 hand joints less the two wrist joints).
    assert_eq!(robot.finger_dofs.len(), 22);
    for w in ["WRJ1", "WRJ2"] {
        let j = &robot.model.joints[robot.model.joint_index(w).unwrap()];
        assert!(!robot.is_finger_joint(j), "{w} is held by the arm servos");
    }
    // Pre-shape vectors honour the coupling: J1 = J2 in every pre-shape.
    for p in &hand.preshapes {
        for f in ["FF", "MF", "RF", "LF"] {
            let d = |n: &str| {
                robot.model.joints[robot.model.joint_index(n).unwrap()]
                    .dof
                    .unwrap()
            };
            let (j1, j2) = (d(&format!("{f}J1")), d(&format!("{f}J2")));
            assert_eq!(p.closed[j1], p.closed[j2], "{} {f}", p.name);
            assert_eq!(p.open[j1], p.open[j2], "{} {f}", p.name);
        }
    }
}

/// The camera bracket keeps the hand out of the D415's view at the observation pose: no hand link
/// origin within the 65° × 40° field of view.
#[test]
fn the_wrist_camera_does_not_see_the_hand() {
    let layout = partgrasp::model::scene::Layout::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/tabletop.toml"),
    )
    .unwrap();
    let rig = partgrasp::episode::RobotRig::new(ur5e_shadow(), &layout).unwrap();
    let robot = &rig.robot;
    let poses = robot.world_link_poses(&rig.observe_q);
    let camera = poses[robot.camera_link];
    let hand = robot.dexterous().unwrap();
    for f in &hand.fingers {
        for &l in &f.links {
            let p = camera.inverse() * poses[l].translation.vector;
            let p = nalgebra::Vector3::new(p.x, p.y, p.z);
            let in_view = p.z > 0.0
                && (p.x / p.z).abs() < (32.5f64).to_radians().tan()
                && (p.y / p.z).abs() < (20.0f64).to_radians().tan();
            assert!(!in_view, "{} in view at {p:?}", robot.model.links[l].name);
        }
    }
}

/// In physics (rapier), J1 follows J2 and the joint limits hold when the servos push past them.
#[test]
fn hand_coupling_and_limits_hold_in_physics() {
    use partgrasp::stage::physics::{EngineKind, PhysicsSettings};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let layout = partgrasp::model::scene::Layout::load(&root.join("scenes/tabletop.toml")).unwrap();
    let rig = partgrasp::episode::RobotRig::new(ur5e_shadow(), &layout).unwrap();
    let robot = &rig.robot;
    let object =
        partgrasp::model::scene::ObjectSpec::load(&root.join("scenes/objects/mug.toml")).unwrap();
    let scene = partgrasp::model::scene::Scene::place(&layout, &object, 1);
    let mut engine = EngineKind::Rapier
        .build(&scene, robot, &rig.observe_q, &PhysicsSettings::default())
        .unwrap();
    // Every finger joint commanded 0.5 rad past its upper limit: the servos saturate at their
    // effort limits against the joint stops.
    let mut target = rig.observe_q.clone();
    for j in robot.finger_joints() {
        target[j.dof.unwrap()] = j.upper + 0.5;
    }
    let zero = vec![0.0; target.len()];
    engine.set_joint_targets(&target, &zero);
    for _ in 0..500 {
        engine.step().unwrap();
    }
    let q = engine.joint_positions();
    for j in robot.finger_joints() {
        let v = q[j.dof.unwrap()];
        assert!(v <= j.upper + 0.02, "{} at {v} > {}", j.name, j.upper);
        if let Some(m) = j.mimic {
            let leader = &robot.model.joints[m.joint];
            let lv = q[leader.dof.unwrap()];
            assert!(
                (v - lv).abs() < 0.02,
                "{} {v} vs {} {lv}",
                j.name,
                leader.name
            );
        }
    }
    // The fingers did close (not stuck at the open hand).
    let ffj2 = &robot.model.joints[robot.model.joint_index("FFJ2").unwrap()];
    assert!(
        q[ffj2.dof.unwrap()] > 1.4,
        "FFJ2 at {}",
        q[ffj2.dof.unwrap()]
    );
}

/// The error that loading the UR5e + Shadow Hand gives with `from` replaced by `to` (once) in its
/// robot.toml, from a copy in a temporary folder.
fn load_error_with(from: &str, to: &str) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/ur5e_shadow");
    let dir = tempfile::tempdir().unwrap();
    for f in ["ur5e.urdf", "shadow_hand_right.urdf", "d415.urdf"] {
        std::fs::copy(root.join(f), dir.path().join(f)).unwrap();
    }
    let text = std::fs::read_to_string(root.join("robot.toml")).unwrap();
    let bad = text.replacen(from, to, 1);
    assert_ne!(bad, text, "robot.toml has no {from:?}");
    std::fs::write(dir.path().join("robot.toml"), bad).unwrap();
    partgrasp::model::robot::Robot::load(dir.path())
        .unwrap_err()
        .to_string()
}

/// A pre-shape joint value outside the URDF's range names the field and the range.
#[test]
fn a_preshape_outside_the_joint_range_is_an_error_naming_it() {
    let e = load_error_with("FFJ3 = 1.4", "FFJ3 = 2.4");
    assert!(
        e.contains("hand.preshapes[0].closed.FFJ3") && e.contains("limits"),
        "{e}"
    );
}

#[test]
fn a_stop_fraction_outside_0_to_1_is_an_error_naming_it() {
    let e = load_error_with("stop_effort_fraction = 0.9", "stop_effort_fraction = 0.0");
    assert!(
        e.contains("hand.stop_effort_fraction") && e.contains("(0, 1]"),
        "{e}"
    );
}

#[test]
fn a_squeeze_fraction_outside_0_to_1_is_an_error_naming_it() {
    let e = load_error_with(
        "squeeze_effort_fraction = 1.0",
        "squeeze_effort_fraction = 1.5",
    );
    assert!(
        e.contains("hand.squeeze_effort_fraction") && e.contains("(0, 1]"),
        "{e}"
    );
}

/// grasp20 runs both robots, 200 episodes each; grasp20-quick stays the Franka's and shadow-quick
/// is the same 20 episodes on this robot. A robot folder that says `status = "experimental"` is
/// reported as not run unless the scenario opts in (checked on a copy of this robot's folder).
#[test]
fn grasp20_runs_both_robots_and_an_experimental_one_only_where_a_scenario_opts_in() {
    use partgrasp::run::scenario::Scenario;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let grasp20 = Scenario::load(&root.join("scenarios/grasp20.toml")).unwrap();
    assert!(grasp20.unavailable_robots.is_empty());
    for robot in ["franka_panda", "ur5e_shadow"] {
        assert_eq!(
            grasp20.specs.iter().filter(|s| s.robot == robot).count(),
            200,
            "{robot}"
        );
    }
    let quick = Scenario::load(&root.join("scenarios/shadow-quick.toml")).unwrap();
    assert_eq!(quick.specs.len(), 20);
    assert!(quick.specs.iter().all(|s| s.robot == "ur5e_shadow"));
    assert!(quick.unavailable_robots.is_empty());

    let dir = tempfile::tempdir().unwrap();
    let robot_dir = dir.path().join("robots/ur5e_shadow");
    std::fs::create_dir_all(&robot_dir).unwrap();
    let source = root.join("robots/ur5e_shadow");
    for f in ["ur5e.urdf", "shadow_hand_right.urdf", "d415.urdf"] {
        std::fs::copy(source.join(f), robot_dir.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(source.join("robot.toml")).unwrap();
    let experimental = text.replacen(
        "status = \"available\"",
        "status = \"experimental\"\nreason = \"below its target\"",
        1,
    );
    assert_ne!(experimental, text, "robot.toml has no status");
    std::fs::write(robot_dir.join("robot.toml"), experimental).unwrap();
    let scenario = |opt_in: bool| {
        let path = dir.path().join("scenarios/s.toml");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(
            &path,
            format!(
                "name = \"s\"\nseed = 1\nrobots = [\"ur5e_shadow\"]\nexperimental_robots = {opt_in}\nprompt_forms = [\"{{part}}\"]\nplacements = 1\n\
                 layout = \"{}\"\nobjects_dir = \"{}\"\n\n[[objects]]\nname = \"mug\"\npart = \"handle\"\n",
                root.join("scenes/tabletop.toml").display(),
                root.join("scenes/objects").display()
            ),
        )
        .unwrap();
        Scenario::load(&path).unwrap()
    };
    let skipped = scenario(false);
    assert!(skipped.specs.is_empty());
    assert_eq!(skipped.unavailable_robots[0].robot, "ur5e_shadow");
    assert_eq!(skipped.unavailable_robots[0].reason, "below its target");
    assert!(!scenario(true).specs.is_empty());
    // The parallel-jaw model is the Franka's alone.
    assert!(partgrasp::stage::grasp::GripperModel::from_robot(&ur5e_shadow()).is_none());
}

/// Regression: the pinch and tripod thumbs closed across the palm and landed on top of a handle
/// (the knife's contact pushed 63° below the horizontal), so the part was pressed into the table
/// instead of squeezed. The thumb is now a post the fingers close on: its pad does not move, and
/// at `closed` the closing fingers' pads (their mean: the tripod's post sits between the first and
/// middle fingers) face it along the palm's z.
#[test]
fn the_pinch_and_tripod_thumb_is_a_post_the_fingers_press_the_part_against() {
    let robot = ur5e_shadow();
    let model = partgrasp::stage::grasp::HandModel::from_robot(&robot).unwrap();
    let hand = &model.hand;
    let thumb = hand.fingers.iter().position(|f| f.thumb).unwrap();
    let ff = hand.fingers.iter().position(|f| f.name == "ff").unwrap();
    for name in ["pinch", "tripod"] {
        let p = hand.preshapes.iter().find(|p| p.name == name).unwrap();
        let at = |s: f64| {
            let q: Vec<f64> = p
                .open
                .iter()
                .zip(&p.closed)
                .map(|(o, c)| o + (c - o) * s)
                .collect();
            let poses = model.tcp_from_links(&q);
            let fingers: Vec<_> = p.fingers.iter().filter(|&&f| f != thumb).collect();
            let mean = fingers
                .iter()
                .map(|&&f| model.pad(f, &poses).0.coords)
                .sum::<Vector3<f64>>()
                / fingers.len() as f64;
            (model.pad(thumb, &poses).0, model.pad(ff, &poses).0, mean)
        };
        let (thumb_open, ff_open, _) = at(0.0);
        let (thumb_closed, _, fingers_closed) = at(1.0);
        assert!(
            (thumb_open - thumb_closed).norm() < 1e-9,
            "{name}: the thumb moves"
        );
        // At `closed` the pads are still apart along z: the fingers press towards the post, not
        // past it.
        let gap = fingers_closed - thumb_closed.coords;
        assert!(
            gap.z > 0.005 && gap.z > 2.0 * gap.x.abs() && gap.z > 2.0 * gap.y.abs(),
            "{name}: thumb to the closing fingers at closed is {gap:?}, not along the palm's z"
        );
        // Open, the finger is out of the way: more than 8 cm beyond the post.
        assert!((ff_open - thumb_open).norm() > 0.08, "{name}");
    }
}

/// Regression: the first thumb posts reached 22 mm past their pads along the approach, with the pad
/// facing half back towards the palm. A grip from above must keep that tip clear of the table, so on
/// a handle lying on the table the pads sat above its middle, the thumb landed on top of it (contact
/// normals 83-98° below the horizontal, up to 137 N into the table) and the handle stayed behind on
/// the lift. The posts now reach less than 20 mm past their pads (17 and 19 mm), which face the
/// fingers.
#[test]
fn the_thumb_post_ends_near_its_pad_and_faces_the_fingers() {
    let robot = ur5e_shadow();
    let model = partgrasp::stage::grasp::HandModel::from_robot(&robot).unwrap();
    let hand = &model.hand;
    let thumb = hand.fingers.iter().position(|f| f.thumb).unwrap();
    for name in ["pinch", "tripod"] {
        let p = hand.preshapes.iter().find(|p| p.name == name).unwrap();
        let poses = model.tcp_from_links(&p.closed);
        let (pad, normal) = model.pad(thumb, &poses);
        // The deepest point of the thumb along the approach, from its collision shapes' bounds.
        let deepest = model
            .shapes(&p.closed)
            .iter()
            .filter(|s| hand.fingers[thumb].links.contains(&s.link))
            .map(|s| {
                let aabb = s
                    .shape
                    .compute_aabb(&partgrasp::base::math::to_pose(&s.tcp_from_shape));
                // The farthest corner of the bounds along the approach: per axis, the bound the
                // approach points towards.
                (0..3)
                    .map(|i| {
                        let a = p.approach[i];
                        (aabb.mins[i] as f64 * a).max(aabb.maxs[i] as f64 * a)
                    })
                    .sum::<f64>()
            })
            .fold(f64::NEG_INFINITY, f64::max);
        let beyond = deepest - pad.coords.dot(&p.approach);
        assert!(
            beyond < 0.020,
            "{name}: the thumb reaches {:.1} mm past its pad along the approach",
            beyond * 1e3
        );
        assert!(
            normal.z > 0.8,
            "{name}: the thumb pad faces {normal:?}, not the fingers along the palm's z"
        );
    }
}

/// shadow-quick's scenario, a still observation of one of its objects by the UR5e's camera, the
/// oracle's mask of a part and the hand model.
struct PartSeen {
    scenario: partgrasp::run::scenario::Scenario,
    cloud: partgrasp::stage::sensor::PointCloud,
    mask: partgrasp::stage::segment::PartMask,
    camera: partgrasp::base::math::Iso,
    hand: partgrasp::stage::grasp::HandModel,
}

impl PartSeen {
    /// The bench's view: the mug (placement 1) and its handle.
    fn mug_handle() -> Self {
        Self::new("mug", "handle", 1)
    }

    fn new(object: &str, part: &str, placement: u64) -> Self {
        use partgrasp::episode::HandGeometry;
        use partgrasp::stage::segment::{OracleSegmenter, PartSegmenter, Prompt};
        use partgrasp::stage::sensor::IdealDepthCamera;

        let scenario = partgrasp::run::scenario::Scenario::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/shadow-quick.toml"),
        )
        .unwrap();
        let (cloud, truth, camera) = scenario
            .observe_still(
                "ur5e_shadow",
                object,
                placement,
                &IdealDepthCamera::d415(848, 480),
            )
            .unwrap();
        let mask = OracleSegmenter::new(&scenario.objects[object], &truth)
            .segment(&cloud, &Prompt::parse(part).unwrap())
            .unwrap();
        let HandGeometry::Dexterous(hand) = &scenario.rigs["ur5e_shadow"].hand else {
            panic!("the UR5e carries a dexterous hand");
        };
        let hand = hand.as_ref().clone();
        PartSeen {
            scenario,
            cloud,
            mask,
            camera,
            hand,
        }
    }

    /// The observed points outside the part's mask.
    fn off_part_points(&self) -> impl Iterator<Item = &nalgebra::Point3<f64>> {
        self.cloud
            .points
            .iter()
            .zip(&self.mask.mask)
            .filter(|(_, &m)| !m)
            .map(|(p, _)| p)
    }

    /// The generator's request for this view (seed 3).
    fn request(&self) -> partgrasp::stage::grasp::GraspRequest<'_> {
        partgrasp::stage::grasp::GraspRequest::seen_from(
            &self.cloud,
            &self.mask,
            &self.camera,
            self.scenario.layout.table.top_height,
            3,
        )
    }

    /// The generator's first-pass candidates for this view, with the scenario's dexterous settings
    /// changed by `edit`.
    fn generate_with(
        &self,
        edit: impl FnOnce(&mut partgrasp::stage::grasp::DexterousSettings),
    ) -> Vec<partgrasp::stage::grasp::GraspCandidate> {
        use partgrasp::stage::grasp::{DexterousGenerator, GraspGenerator};
        let mut settings = self.scenario.settings.dexterous.clone();
        edit(&mut settings);
        DexterousGenerator::new(self.hand.clone(), settings)
            .generate(&self.request())
            .unwrap()
    }

    /// How far the first-ranked candidate's hand, with the settings `edit` changes, stays from the
    /// observed points off the part ([`nearest_off_part`]).
    fn first_ranked_clearance(
        &self,
        edit: impl FnOnce(&mut partgrasp::stage::grasp::DexterousSettings),
    ) -> f64 {
        let candidates = self.generate_with(edit);
        nearest_off_part(self, candidates.first().expect("a candidate"))
    }
}

/// The generator ranks level grips first when `w_level` dominates: the kettle's chosen grip had its
/// thumb-to-finger axis 53° below the horizontal, and the thumb pressed down on the arch (27.5 N)
/// while the kettle stayed on the table. Checked on the bench's observation of the mug's handle.
#[test]
fn a_steep_grip_axis_ranks_after_a_level_one() {
    let seen = PartSeen::mug_handle();
    let steepness = |w_level: f64| -> Vec<f64> {
        seen.generate_with(|s| s.w_level = w_level)
            .iter()
            .map(|c| {
                let axis = (c.contacts[1] - c.contacts[0]).normalize();
                axis.z * axis.z
            })
            .collect()
    };
    let ranked_by_energy = steepness(0.0);
    let ranked_level_first = steepness(1e6);
    assert!(ranked_level_first.len() > 3, "{ranked_level_first:?}");
    assert!(
        ranked_level_first.windows(2).all(|w| w[0] <= w[1] + 1e-4),
        "with w_level dominating, candidates are not ordered by steepness: {ranked_level_first:?}"
    );
    assert!(
        ranked_by_energy.windows(2).any(|w| w[0] > w[1] + 1e-4),
        "energy alone already orders these candidates by steepness, so this test checks nothing: \
         {ranked_by_energy:?}"
    );
}

/// A point on a knob's axis: the middle of its visible top face (the oracle's mask of `seen`).
fn knob_axis(seen: &PartSeen) -> Vector3<f64> {
    let knob: Vec<_> = seen
        .cloud
        .points
        .iter()
        .zip(&seen.mask.mask)
        .filter(|(_, &m)| m)
        .map(|(p, _)| *p)
        .collect();
    let top = knob.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
    let top_face: Vec<_> = knob.iter().filter(|p| p.z > top - 0.002).collect();
    top_face.iter().map(|p| p.coords).sum::<Vector3<f64>>() / top_face.len() as f64
}

/// The pads of `candidate`'s closing fingers in its grasp configuration (world frame), thumb first
/// as the pre-shape lists it.
fn candidate_pads(
    seen: &PartSeen,
    candidate: &partgrasp::stage::grasp::GraspCandidate,
) -> Vec<nalgebra::Point3<f64>> {
    let hand_grasp = candidate.hand.as_ref().expect("a dexterous candidate");
    let preshape = seen
        .hand
        .hand
        .preshapes
        .iter()
        .find(|p| p.name == hand_grasp.preshape)
        .expect("the candidate's pre-shape");
    let poses = seen.hand.tcp_from_links(&hand_grasp.grasp);
    preshape
        .fingers
        .iter()
        .map(|&f| candidate.world_from_tcp * seen.hand.pad(f, &poses).0)
        .collect()
}

/// How far a tripod's three pads are from pushing a round knob evenly from all sides: the length of
/// the mean of the horizontal unit vectors from each pad towards the knob's axis (0: balanced, 1: all
/// from one side).
fn knob_push_imbalance(
    seen: &PartSeen,
    candidate: &partgrasp::stage::grasp::GraspCandidate,
) -> f64 {
    let axis = knob_axis(seen);
    let pads = candidate_pads(seen, candidate);
    let push: Vector3<f64> = pads
        .iter()
        .map(|pad| Vector3::new(axis.x - pad.x, axis.y - pad.y, 0.0).normalize())
        .sum();
    push.norm() / pads.len() as f64
}

/// Horizontal distance (m) from a knob's axis to the line along which `candidate` closes: from the
/// thumb's pad through the middle of the other pads.
fn grip_line_miss(seen: &PartSeen, candidate: &partgrasp::stage::grasp::GraspCandidate) -> f64 {
    let flat = |v: Vector3<f64>| Vector3::new(v.x, v.y, 0.0);
    let axis = flat(knob_axis(seen));
    let pads = candidate_pads(seen, candidate);
    let thumb = flat(pads[0].coords);
    let fingers =
        flat(pads[1..].iter().map(|p| p.coords).sum::<Vector3<f64>>()) / (pads.len() - 1) as f64;
    let along = (fingers - thumb).normalize();
    let off = axis - thumb;
    (off - along * off.dot(&along)).norm()
}

/// Regression: grasp20's pot lid (rapier) failed 10 of 10, 8 of them with the knob left on the table.
/// A compact part's grasp centre was the middle of a 24 mm slab of the part cut around the sampled
/// point, as for a bar: sampled near the 32 mm knob's rim, that slab's middle is 7-11 mm off the
/// knob's axis, and the grips closed along a line beside it; the first finger pushed the knob sideways
/// past the thumb. A compact part is now closed on across its middle.
#[test]
fn a_grip_on_a_knob_closes_across_its_axis() {
    let seen = PartSeen::new("pot_lid", "knob", 0);
    let candidates = seen.generate_with(|_| {});
    assert!(candidates.len() >= 4, "{} candidates", candidates.len());
    let misses: Vec<f64> = candidates
        .iter()
        .map(|c| grip_line_miss(&seen, c))
        .collect();
    eprintln!("grip lines miss the knob's axis by {misses:.4?} m");
    let worst = misses.iter().copied().fold(0.0, f64::max);
    assert!(worst < 0.005, "worst {worst:.4} m: {misses:.4?}");
}

/// Regression: on the pot lid's knob the first-ranked tripod put the thumb 50° round the knob from
/// opposite the fingers (measured in rapier: the three contact normals summed to 15 N sideways, which
/// the lid's friction on the table held until the lift, when the knob slid out of the grip). The
/// force-closure term summed the pads' own normals, which cancel for any grip with the same closure;
/// it now sums the knob's surface normals where the pads touch it. Since a compact part's grip is
/// centred on it (`a_grip_on_a_knob_closes_across_its_axis`) both terms give a balanced tripod here
/// (measured imbalance 0.207 with surface normals, 0.186 with pad normals), so only the bound is
/// asserted: the first-ranked tripod must push the knob from opposite sides.
#[test]
fn a_tripod_on_a_round_knob_pushes_it_from_opposite_sides() {
    let seen = PartSeen::new("pot_lid", "knob", 0);
    let candidates = seen.generate_with(|s| s.surface_force_closure = true);
    let best = candidates.first().expect("a candidate");
    assert_eq!(
        best.hand.as_ref().map(|h| h.preshape.as_str()),
        Some("tripod")
    );
    let imbalance = knob_push_imbalance(&seen, best);
    assert!(imbalance < 0.25, "imbalance {imbalance:.3}");
}

/// Regression: grasp20's teapot at placement 4 (`{part} of a {object}`) ended a `sim_fault`, the
/// UR5e's wrist 1 lagging its command by 0.057 rad (limit 0.05) on the swing from the observation
/// pose to the pregrasp: the straight joint-space move, which nothing checked, took the hand through
/// the table. The planner now checks that move and goes over the table through a via point above the
/// pregrasp when it would not clear it.
#[test]
fn the_swing_to_the_pregrasp_goes_over_the_table() {
    use partgrasp::stage::score::FailureReason;
    let (s, spec) = grasp20_episode("teapot", 4);
    let record = s.run_one(&spec).unwrap();
    let tracking = record.invariants.max_tracking_error_rad;
    assert!(
        tracking < 0.05 && record.failure != Some(FailureReason::SimFault),
        "tracking error {tracking} rad ({:?}): {record:?}",
        record.invariants.worst_tracking
    );
}

/// The nearest observed point off the part to the palm or a finger of `candidate`'s hand in its
/// grasp configuration (m; negative inside a shape).
fn nearest_off_part(seen: &PartSeen, candidate: &partgrasp::stage::grasp::GraspCandidate) -> f64 {
    let hand_grasp = candidate.hand.as_ref().expect("a dexterous candidate");
    let hand = &seen.hand.hand;
    let mut nearest = f64::INFINITY;
    for shape in seen.hand.shapes(&hand_grasp.grasp) {
        if shape.link != hand.palm_link && hand.finger_of_link(shape.link).is_none() {
            continue;
        }
        let pose =
            partgrasp::base::math::to_pose(&(candidate.world_from_tcp * shape.tcp_from_shape));
        for p in seen.off_part_points() {
            let point = parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32);
            let proj = shape.shape.project_point(&pose, point, false);
            let gap = (proj.point - point).length() as f64;
            nearest = nearest.min(if proj.is_inside { -gap } else { gap });
        }
    }
    nearest
}

/// Regression: on grasp20 (MuJoCo) every wrong-part episode of six handled objects was a distal
/// phalanx touching the object's other part: a pad closed on the handle with its tip a millimetre or
/// two from the body. The energy now counts the points off the part within `off_part_margin` of the
/// hand, and the first-ranked grip on the teapot's handle (shadow-quick's view, placement 0) keeps its
/// palm and fingers off the body. (The view was placement 1 until a compact part's grip was centred on
/// it: that grip is 2.5 mm clear with the term and 2.0 mm without, and no longer tells them apart.)
#[test]
fn the_first_ranked_grip_keeps_the_fingertips_off_the_other_parts() {
    let seen = PartSeen::new("teapot", "handle", 0);
    let clearance = |w_off_part: f64| seen.first_ranked_clearance(|s| s.w_off_part = w_off_part);
    let default = seen.scenario.settings.dexterous.w_off_part;
    let (with_term, without) = (clearance(default), clearance(0.0));
    eprintln!("nearest point off the part: {with_term:.4} m with the term, {without:.4} m without");
    // Measured: 6.7 mm clear with the term, 0.1 mm inside the body without it (at placement 1
    // before the centring: 4.7 mm clear, 0.9 mm inside).
    assert!(
        with_term > 0.003 && with_term > without + 0.003,
        "with the term {with_term:.4} m, without {without:.4} m"
    );
}

/// Regression: on grasp20 (rapier) 6 of the frying pan's 10 episodes lifted it with the thumb's
/// distal phalanx on the pan: a handle's grip centres were kept 20 mm inside its ends, and the pan's
/// centroid pulled them to the end at the pan's rim. An end that meets the rest of the object then
/// kept them 50 mm inside it, which left a folded umbrella's centre of mass far beyond the grip
/// (decision 0009); now the end keeps 20 mm and every candidate whose hand comes within
/// `off_part_clearance` of the points off the part ranks after those that keep it. Checked on
/// shadow-quick's view of the saucepan at placement 4 (at the frying pan's, placement 1, the first
/// grip is 3.4 mm clear either way now): the first-ranked candidate's hand, in its grasp
/// configuration, against the observed points off the handle, with the clearance and without.
#[test]
fn a_handle_is_held_clear_of_the_pan_it_meets() {
    let seen = PartSeen::new("saucepan", "handle", 4);
    let first = |clearance: f64| seen.first_ranked_clearance(|s| s.off_part_clearance = clearance);
    let default = seen.scenario.settings.dexterous.off_part_clearance;
    let (clear, without) = (first(default), first(0.0));
    eprintln!(
        "nearest point off the handle: {clear:.4} m with the clearance, {without:.4} m without"
    );
    // Measured: 11.1 mm clear with the clearance, 2.6 mm without.
    assert!(
        clear >= default && clear > without + 0.005,
        "{clear:.4} m with the clearance vs {without:.4} m without"
    );
}

/// Regression: on grasp20 (rapier) 7 of the teapot's 10 episodes lifted it with a fingertip on the
/// body: a compact part's grip is closed across its middle, and a loop handle's middle is about a
/// finger's width from the body. The grip now moves `body_shift` (10 mm) along the line the fingers lie
/// on, away from the rest of the object. Checked on shadow-quick's view of the teapot (placement 0):
/// the first-ranked grip's middle (between its thumb and finger pads) against the observed points off
/// the handle, and the hand itself against them.
#[test]
fn a_loop_handle_is_held_beyond_the_body() {
    let seen = PartSeen::new("teapot", "handle", 0);
    let measure = |body_shift: f64| {
        let candidates = seen.generate_with(|s| s.body_shift = body_shift);
        let best = candidates.first().expect("a candidate");
        let middle = nalgebra::center(&best.contacts[0], &best.contacts[1]);
        let from_body = seen
            .off_part_points()
            .map(|p| (p - middle).norm())
            .fold(f64::INFINITY, f64::min);
        (from_body, nearest_off_part(&seen, best))
    };
    let default = seen.scenario.settings.dexterous.body_shift;
    let ((shifted, hand_shifted), (centred, hand_centred)) = (measure(default), measure(0.0));
    eprintln!(
        "grip middle {shifted:.4} m from the body shifted, {centred:.4} m centred; hand {hand_shifted:.4} m vs {hand_centred:.4} m"
    );
    // Measured: the middle 32.7 mm from the body against 23.1 mm, the hand 9.0 mm against 6.7 mm.
    assert!(
        shifted > centred + 0.005,
        "{shifted:.4} m shifted vs {centred:.4} m centred"
    );
    assert!(
        hand_shifted >= hand_centred,
        "hand {hand_shifted:.4} m vs {hand_centred:.4} m"
    );
}

/// A shipped scenario and its first episode that `pick` accepts.
fn scenario_episode(
    scenario: &str,
    pick: impl Fn(&partgrasp::episode::EpisodeSpec) -> bool,
) -> (
    partgrasp::run::scenario::Scenario,
    partgrasp::episode::EpisodeSpec,
) {
    let s = partgrasp::run::scenario::Scenario::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(scenario),
    )
    .unwrap();
    let spec = s.specs.iter().find(|e| pick(e)).cloned().unwrap();
    (s, spec)
}

/// shadow-quick's scenario and its episode with `object`.
fn shadow_quick_episode(
    object: &str,
) -> (
    partgrasp::run::scenario::Scenario,
    partgrasp::episode::EpisodeSpec,
) {
    scenario_episode("shadow-quick.toml", |e| e.object == object)
}

/// The episode executed no grip: every candidate was out of reach or put the arm through the table.
fn no_grip_planned(record: &partgrasp::episode::EpisodeRecord) -> bool {
    use partgrasp::stage::score::FailureReason;
    matches!(
        record.failure,
        Some(FailureReason::Collision | FailureReason::Unreachable)
    ) && record.grasp_rank.is_none()
}

/// Regression: the hammer's first-ranked grip (shadow-quick's episode, placement 0) puts the arm
/// through the table on every IK branch within 2.5 rad per joint of the observation pose; none of the
/// other candidates planned either, and the episode ended `collision` (since the completed part,
/// `unreachable`: the last candidate tried is out of reach). The planner now also takes branches up to
/// 3.5 rad away (`[settings.motion] max_branch_change`): the move to the pregrasp is a longer swing,
/// and the first-ranked grip is the one executed.
#[test]
fn a_far_ik_branch_reaches_the_first_ranked_grip() {
    use partgrasp::stage::score::FailureReason;
    let (mut s, spec) = shadow_quick_episode("hammer");
    s.settings.motion.max_branch_change = 2.5;
    let near = s.run_one(&spec).unwrap();
    assert!(no_grip_planned(&near), "{near:?}");
    s.settings.motion.max_branch_change = 3.5;
    let far = s.run_one(&spec).unwrap();
    assert_eq!(far.grasp_rank, Some(0), "{far:?}");
    assert!(
        !matches!(
            far.failure,
            Some(FailureReason::Collision | FailureReason::Unreachable)
        ),
        "{far:?}"
    );
}

/// The fallback pass builds only hand poses the first pass did not try, and the first pass does not
/// depend on the fallback's settings. Checked on the bench's observation of the mug's handle.
#[test]
fn the_fallback_pass_tries_only_what_the_first_did_not() {
    use partgrasp::stage::grasp::{DexterousGenerator, GraspGenerator};

    let seen = PartSeen::mug_handle();
    let (s, hand, request) = (&seen.scenario, &seen.hand, seen.request());
    let generator = |twists: Vec<f64>| {
        let mut settings = s.settings.dexterous.clone();
        settings.fallback_approaches = settings.approaches;
        settings.fallback_twists = twists;
        DexterousGenerator::new(hand.clone(), settings)
    };
    let scores = |c: Vec<partgrasp::stage::grasp::GraspCandidate>| -> Vec<f64> {
        c.iter().map(|c| c.score).collect()
    };
    let with_fallback = generator(vec![1.0, -1.0, 1.4, -1.4]);
    let without = generator(Vec::new());
    assert_eq!(
        scores(with_fallback.generate(&request).unwrap()),
        scores(without.generate(&request).unwrap()),
        "the first pass changed with the fallback's settings"
    );
    assert!(
        !with_fallback
            .generate_fallback(&request)
            .unwrap()
            .is_empty(),
        "the extra twists found no candidate, so this test checks nothing"
    );
    // The first pass's twists listed again as fallback twists are not tried twice.
    let repeated = generator(s.settings.dexterous.twists.clone());
    assert!(repeated.generate_fallback(&request).unwrap().is_empty());
    assert!(without.generate_fallback(&request).unwrap().is_empty());
}

/// shadow-quick's episode with `object` moved to grasp20's `placement` (`{part} of a {object}`):
/// shadow-quick is grasp20's scenario for this robot, with the same seed and settings, so only the
/// placement and the seeds derived from it differ.
fn grasp20_episode(
    object: &str,
    placement: usize,
) -> (
    partgrasp::run::scenario::Scenario,
    partgrasp::episode::EpisodeSpec,
) {
    let (s, mut spec) = shadow_quick_episode(object);
    spec.placement = placement;
    (spec.placement_seed, spec.seed) = partgrasp::run::scenario::episode_seeds(
        s.seed,
        object,
        &spec.robot,
        placement,
        spec.prompt_form,
    );
    spec.episode_id = spec.episode_id.replace("-p0", &format!("-p{placement}"));
    (s, spec)
}

/// grasp20's episode `id`, with the oracle's masks.
fn grasp20_oracle_episode(
    id: &str,
) -> (
    partgrasp::run::scenario::Scenario,
    partgrasp::episode::EpisodeSpec,
) {
    let (s, mut spec) = scenario_episode("grasp20.toml", |e| e.episode_id == id);
    spec.segmenter = partgrasp::stage::segment::SegmenterKind::Oracle;
    (s, spec)
}

/// Regression: shadow-quick's mug episode (placement 0) had candidates, and every one of them put the
/// arm through the table or out of reach: the episode ended `collision`. The fallback pass's grips,
/// twisted 1.0 and 1.4 rad about the approach, put the wrist elsewhere, and one of them is executed.
/// Since the completed part the mug's first pass plans there, and since the open hand's own
/// penetration allowance so does grasp20's hammer at placement 4, which was the next such episode;
/// then grasp20's mug at placement 3, until grips were kept off the rest of the object; then
/// grasp20's toothbrush at placement 3, until the attached-end margin and the off-part clearance
/// (decision 0009). Grasp20's mug at placement 1, `{part}` form, is one now: its first pass has one
/// candidate, out of reach, and the fallback's lifts it.
#[test]
fn grips_out_of_reach_fall_back_to_twisted_ones() {
    use partgrasp::stage::score::FailureReason;
    let (mut s, spec) = grasp20_oracle_episode("mug-handle-ur5e_shadow-part-p1");
    let twists = std::mem::take(&mut s.settings.dexterous.fallback_twists);
    let first_only = s.run_one(&spec).unwrap();
    assert!(no_grip_planned(&first_only), "{first_only:?}");
    s.settings.dexterous.fallback_twists = twists;
    let with_fallback = s.run_one(&spec).unwrap();
    let rank = with_fallback.grasp_rank.expect("a grip is executed");
    assert!(
        rank >= first_only.grasp_candidates,
        "rank {rank} is a first-pass candidate"
    );
    assert!(
        !matches!(
            with_fallback.failure,
            Some(FailureReason::Collision | FailureReason::Unreachable)
        ),
        "{with_fallback:?}"
    );
}

/// Regression: on grasp20 (rapier) every kitchen-knife and spatula episode whose grip came away empty
/// had the open hand's thumb pressing the lying handle into the table as the approach ended
/// (120-170 N), and the record's `approach_contact_n` says so. The open hand had been checked against
/// the cloud with the closed hand's 4 mm penetration allowance, and the tripod's thumb, a post that
/// does not move while the fingers close, went down 2.2 mm into the handle's seen top (the knife at
/// placement 1). With the open hand's own 1 mm allowance that episode arrived clear, until grips were
/// kept off the rest of the object and the knife's grip moved along its handle (it presses with either
/// allowance now). The spatula at placement 2 is the episode now: 0.7 N with 1 mm, 142 N with 4 mm.
#[test]
fn the_open_hand_arrives_clear_of_the_lying_handle_it_used_to_press() {
    let (mut s, mut spec) = grasp20_episode("spatula", 2);
    // Traced on rapier, whose stiff arm drove the thumb on through the handle's top.
    spec.engine = partgrasp::stage::physics::EngineKind::Rapier;
    let clear = s.run_one(&spec).unwrap();
    s.settings.dexterous.open_max_penetration = s.settings.dexterous.max_penetration;
    let pressing = s.run_one(&spec).unwrap();
    assert!(
        pressing.approach_contact_n > 100.0 && clear.approach_contact_n < 5.0,
        "4 mm allowance: {} N, 1 mm: {} N",
        pressing.approach_contact_n,
        clear.approach_contact_n
    );
}

/// A grip that holds while the object turns about it reads `pivoted`, not `slipped`: grasp20's folded
/// umbrella at placement 1 (`{part} of a {object}`), whose tripod grip on the handle rises 157 mm with
/// 4 mm of slip while the canopy's end stays within 3 mm of the table. Before the reason existed, this
/// read `slipped` like a hand that rose empty. (The frying pan at placement 0 pivoted until the hand's
/// published efforts and tendons, at placement 1 until decision 0009; both hold now.)
#[test]
fn an_object_turning_in_a_grip_that_holds_is_scored_pivoted() {
    use partgrasp::stage::score::FailureReason;
    let (s, spec) = grasp20_episode("umbrella", 1);
    assert_eq!(
        (spec.placement_seed, spec.seed),
        (7297775941670848764, 4175721013363036832),
        "not grasp20's episode"
    );
    let record = s.run_one(&spec).unwrap();
    assert_eq!(record.failure, Some(FailureReason::Pivoted), "{record:?}");
    let score = &s.settings.score;
    assert!(
        record.object_rise_m >= score.min_rise
            && record.hold_slip_m <= score.max_hold_slip
            && record.object_clearance_m < score.min_clearance,
        "{record:?}"
    );
}

/// Regression: grasp20's power drill at placement 1 (`{part}`, oracle, MuJoCo) was scored `sim_fault`
/// ("joint tracking error 0.093 rad > 0.050 rad (joint4 during approach)"): the approach drove the hand
/// into the handle at 167 N and the arm stalled against its torque limits. Physics behaved; the grasp
/// failed. It is a `collision` now, the record saying so, with the contact force at the stall.
#[test]
fn an_approach_stalled_against_the_drill_is_a_collision() {
    use partgrasp::stage::score::FailureReason;
    let (s, spec) = grasp20_oracle_episode("power_drill-handle-ur5e_shadow-part-p1");
    let record = s.run_one(&spec).unwrap();
    assert_eq!(record.failure, Some(FailureReason::Collision), "{record:?}");
    let detail = record.failure_detail.as_deref().unwrap_or("");
    assert!(detail.contains("stalled against the object"), "{detail}");
    let force = record.invariants.worst_tracking_contact_n.unwrap_or(0.0);
    assert!(
        force >= partgrasp::stage::physics::invariants::STALL_CONTACT_N,
        "{force} N"
    );
}

/// Regression (decision 0009): grasp20's folded umbrella pivoted in 9 of its 10 Shadow Hand episodes
/// on MuJoCo with the oracle: the grip held (rose ~150 mm, ~3 mm of slip) and the umbrella turned
/// about it, canopy on the table. A handle's grip centres were kept 50 mm inside the end that meets
/// the canopy, which left the 300 g umbrella's centre of mass 115 mm beyond the grip. The attached
/// end now gets the free end's 20 mm, and candidates whose hand comes within `off_part_clearance`
/// of the points off the part rank last instead. At placement 0 (`{part} of a {object}`) the
/// umbrella is lifted; with the old margin and no clearance ranking it pivots.
#[test]
fn a_folded_umbrella_is_held_near_its_canopy_not_50_mm_up_its_handle() {
    use partgrasp::stage::score::FailureReason;
    let (mut s, spec) = grasp20_episode("umbrella", 0);
    assert_eq!(spec.engine, partgrasp::stage::physics::EngineKind::Mujoco);
    let now = s.run_one(&spec).unwrap();
    assert!(now.success, "{now:?}");
    let d = &mut s.settings.dexterous;
    (d.attached_end_margin, d.off_part_clearance) = (0.05, 0.0);
    let before = s.run_one(&spec).unwrap();
    assert_eq!(before.failure, Some(FailureReason::Pivoted), "{before:?}");
}

/// Regression: in pinch and tripod the thumb is a post the fingers press the part against, and with
/// the fingers' servos (10 N·m/rad) it gave way as they squeezed. On grasp20's pot lid (traced at
/// placement 1, rapier) the thumb sat 0.09 rad off its post, its pad slid 19 mm up the knob onto the rim
/// and the hand rose without the lid; the thumb's own stiffer servos (`thumb_stiffness`, 40 N·m/rad)
/// were chosen there. With the published efforts (THJ2 and THJ1 1 N·m, from 1.5) rapier's post gives
/// way at either stiffness on this episode, so this pins it on MuJoCo, the default engine: with the
/// stiff thumb the lid is lifted by the knob alone; with the fingers' stiffness the thumb's pad ends on
/// the lid (`wrong_part`, the thumb's distal link), the same giving way.
#[test]
fn the_thumb_post_holds_against_the_fingers_squeeze() {
    use partgrasp::stage::score::FailureReason;
    let (mut s, mut spec) = grasp20_episode("pot_lid", 0);
    assert_eq!(
        (spec.placement_seed, spec.seed),
        (11029115124726035441, 16847922320451336422),
        "not grasp20's episode"
    );
    spec.engine = partgrasp::stage::physics::EngineKind::Mujoco;
    let stiff = s.run_one(&spec).unwrap();
    let rig = s.rigs.get_mut("ur5e_shadow").unwrap();
    assert_eq!(rig.robot.control.thumb_stiffness, Some(40.0));
    rig.robot.control.thumb_stiffness = None;
    let soft = s.run_one(&spec).unwrap();
    assert!(stiff.success, "{stiff:?}");
    assert_eq!(soft.failure, Some(FailureReason::WrongPart), "{soft:?}");
    assert!(
        soft.failure_detail
            .as_deref()
            .is_some_and(|d| d.contains("TH_")),
        "{soft:?}"
    );
}

/// The thumb's servos are the stiffer ones; every other finger joint keeps the fingers' gains, and
/// the arm its own.
#[test]
fn only_the_thumb_takes_the_thumb_stiffness() {
    let robot = ur5e_shadow();
    let hand = robot.dexterous().unwrap();
    let thumb = hand.fingers.iter().find(|f| f.thumb).unwrap();
    for j in robot.model.joints.iter().filter(|j| j.dof.is_some()) {
        let (k, c) = robot.servo_gains(j);
        let expected = if thumb
            .joints
            .iter()
            .any(|&t| robot.model.joints[t].name == j.name)
        {
            40.0
        } else if robot.is_finger_joint(j) {
            robot.control.finger_stiffness
        } else {
            robot.control.arm_stiffness
        };
        assert_eq!(k, expected, "{}", j.name);
        let damping = if robot.is_finger_joint(j) {
            robot.control.finger_damping
        } else {
            robot.control.arm_damping
        };
        assert_eq!(c, damping, "{}", j.name);
    }
    assert_eq!(thumb.joints.len(), 5);
}

/// One body of the published hand: its pose in the parent body and the axis of the joint it carries
/// (in its own frame), from MuJoCo Menagerie's Shadow Hand E3M5 (`shadow_hand/right_hand.xml`, bodies
/// `rh_*`, joint classes `knuckle` (axis 0 -1 0), `proximal`/`middle_distal`/`thproximal`/`thhub`/
/// `thdistal` (1 0 0), `metacarpal` (0.573576 0 0.819152), `thbase` (0 0 -1), `thmiddle` (0 -1 0); RFJ4
/// and LFJ4 override the knuckle's axis with 0 1 0).
struct PublishedBody {
    joint: &'static str,
    pos: [f64; 3],
    /// (w, x, y, z), as MuJoCo writes it (normalized on use).
    quat: [f64; 4],
    axis: [f64; 3],
}

const fn body(joint: &'static str, pos: [f64; 3], axis: [f64; 3]) -> PublishedBody {
    PublishedBody {
        joint,
        pos,
        quat: [1.0, 0.0, 0.0, 0.0],
        axis,
    }
}

const X: [f64; 3] = [1.0, 0.0, 0.0];

/// A finger's published chain from the palm, its distal link in our model, and the distal length used
/// for the compared tip point.
fn published_finger(f: &str) -> (Vec<PublishedBody>, f64) {
    let j = |n: &str| -> &'static str { Box::leak(format!("{f}{n}").into_boxed_str()) };
    let knuckle_axis = if f == "RF" || f == "LF" {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, -1.0, 0.0]
    };
    let knuckle = match f {
        "FF" => [0.033, 0.0, 0.095],
        "MF" => [0.011, 0.0, 0.099],
        "RF" => [-0.011, 0.0, 0.095],
        _ => [0.0, 0.0, 0.06579], // on the little finger's metacarpal
    };
    let mut chain = Vec::new();
    if f == "LF" {
        chain.push(body(
            j("J5"),
            [-0.033, 0.0, 0.02071],
            [0.573576, 0.0, 0.819152],
        ));
    }
    chain.extend([
        body(j("J4"), knuckle, knuckle_axis),
        body(j("J3"), [0.0; 3], X),
        body(j("J2"), [0.0, 0.0, 0.045], X),
        body(j("J1"), [0.0, 0.0, 0.025], X),
    ]);
    (chain, 0.026)
}

fn published_thumb() -> (Vec<PublishedBody>, f64) {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    (
        vec![
            PublishedBody {
                joint: "THJ5",
                pos: [0.034, -0.00858, 0.029],
                quat: [0.92388, 0.0, 0.382683, 0.0],
                axis: [0.0, 0.0, -1.0],
            },
            body("THJ4", [0.0; 3], X),
            body("THJ3", [0.0, 0.0, 0.038], X),
            body("THJ2", [0.0; 3], [0.0, -1.0, 0.0]),
            PublishedBody {
                joint: "THJ1",
                pos: [0.0, 0.0, 0.032],
                quat: [h, 0.0, 0.0, -h],
                axis: X,
            },
        ],
        0.0275,
    )
}

/// palm_from_tip of a published chain at joint values `q` (by joint name), with the tip `length`
/// along the last body's z.
fn published_tip(
    chain: &[PublishedBody],
    length: f64,
    q: &std::collections::HashMap<String, f64>,
) -> nalgebra::Point3<f64> {
    use nalgebra::{Isometry3, Quaternion, Translation3, Unit, UnitQuaternion};
    let mut palm_from_body = Isometry3::identity();
    for b in chain {
        let [w, x, y, z] = b.quat;
        let parent_from_body = Isometry3::from_parts(
            Translation3::from(Vector3::from(b.pos)),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        );
        let joint = UnitQuaternion::from_axis_angle(
            &Unit::new_normalize(Vector3::from(b.axis)),
            q[b.joint],
        );
        palm_from_body = palm_from_body * parent_from_body * joint;
    }
    palm_from_body * nalgebra::Point3::new(0.0, 0.0, length)
}

/// Our fingertips against the published kinematics over random configurations of every finger,
/// abduction (J4) and the little finger's J5 included: within 0.1 mm (the two models' numbers differ
/// by at most 0.02 mm: the thumb base's −0.0086 against −0.00858, the little finger's 0.0658 against
/// 0.06579). With the ring and little fingers' J4 axes reversed, as the URDF had them, the tips at
/// J4 = 0.3 rad moved 28 mm the wrong way.
#[test]
fn fingertips_follow_the_published_kinematics_including_abduction() {
    use rand::{Rng, SeedableRng};
    let m = hand();
    let palm = m.link_index("palm").unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(39);
    let fingers: Vec<(&str, (Vec<PublishedBody>, f64))> = ["FF", "MF", "RF", "LF"]
        .into_iter()
        .map(|f| (f, published_finger(f)))
        .chain(std::iter::once(("TH", published_thumb())))
        .collect();
    let mut worst = 0.0f64;
    for (f, (chain, length)) in &fingers {
        let distal = m.link_index(&format!("{f}_distal")).unwrap();
        for _ in 0..200 {
            let mut q = vec![0.0; m.dof_count];
            let mut named = std::collections::HashMap::new();
            for b in chain {
                let j = &m.joints[m.joint_index(b.joint).unwrap()];
                let v = rng.random_range(j.lower..=j.upper);
                named.insert(b.joint.to_string(), v);
                if let Some(d) = j.dof {
                    q[d] = v;
                }
            }
            // Our distal joints follow J2 (a mimic); the published J1 is set the same.
            if *f != "TH" {
                let j2 = m.joints[m.joint_index(&format!("{f}J2")).unwrap()]
                    .dof
                    .unwrap();
                named.insert(format!("{f}J1"), q[j2]);
            }
            let poses = m.link_poses(&q);
            let ours =
                poses[palm].inverse() * poses[distal] * nalgebra::Point3::new(0.0, 0.0, *length);
            let theirs = published_tip(chain, *length, &named);
            let miss = (ours - theirs).norm();
            worst = worst.max(miss);
            assert!(
                miss < 1e-4,
                "{f}: tip {:.2} mm from the published one at {named:?}",
                miss * 1e3
            );
        }
    }
    eprintln!("worst fingertip difference {:.4} mm", worst * 1e3);
}

/// On MuJoCo each finger's J1 + J2 is one fixed tendon with one position actuator, force-limited at
/// Menagerie's 1 N m, and no joint equality: the distal joint is free to conform (issue 39).
#[test]
fn the_mujoco_model_drives_each_fingers_j1_and_j2_with_one_tendon() {
    use partgrasp::stage::physics::{mjcf, PhysicsSettings};
    let layout = common::layout();
    let robot = ur5e_shadow();
    let scene = partgrasp::model::scene::Scene::place(&layout, &common::object("mug"), 3);
    let m = mjcf::compile(&scene, &robot, &PhysicsSettings::default()).unwrap();
    assert_eq!(m.tendons.len(), 4, "FF, MF, RF and LF");
    let name = |ji: usize| robot.model.joints[ji].name.clone();
    let mut pairs: Vec<(String, String)> = m
        .tendons
        .iter()
        .map(|(_, l, f)| (name(*l), name(*f)))
        .collect();
    pairs.sort();
    assert_eq!(
        pairs,
        [
            ("FFJ2", "FFJ1"),
            ("LFJ2", "LFJ1"),
            ("MFJ2", "MFJ1"),
            ("RFJ2", "RFJ1")
        ]
        .map(|(a, b)| (a.to_string(), b.to_string()))
    );
    assert_eq!(m.xml.matches("<fixed name=\"tendon").count(), 4);
    assert_eq!(
        m.xml.matches("tendon=\"tendon").count(),
        4,
        "one actuator per tendon"
    );
    for (actuator, _, _) in &m.tendons {
        let line = m
            .xml
            .lines()
            .find(|l| l.contains(&format!("<position name=\"{actuator}\"")))
            .unwrap();
        assert!(line.contains("forcerange=\"-1 1\""), "{line}");
    }
    assert_eq!(
        m.xml.matches("<joint joint1=").count(),
        0,
        "no J1 = J2 equality"
    );
    // J1 and J2 have no servo of their own.
    for (_, l, f) in &m.tendons {
        assert!(!m.actuators.iter().any(|(_, ji)| ji == l || ji == f));
    }
}

/// The published efforts (Menagerie's force ranges): thumb 3 / 2 / 1 / 1 / 1 N m from THJ5 to THJ1,
/// every finger joint 1, the wrist 10 and 5.
#[test]
fn joint_efforts_are_the_published_ones() {
    let robot = ur5e_shadow();
    let effort = |n: &str| {
        let k = robot.model.joint_index(n).unwrap();
        robot.model.joints[k].effort
    };
    for (joint, e) in [
        ("THJ5", 3.0),
        ("THJ4", 2.0),
        ("THJ3", 1.0),
        ("THJ2", 1.0),
        ("THJ1", 1.0),
        ("WRJ2", 10.0),
        ("WRJ1", 5.0),
    ] {
        assert_eq!(effort(joint), e, "{joint}");
    }
    for f in ["FF", "MF", "RF", "LF"] {
        for j in 1..=4 {
            assert_eq!(effort(&format!("{f}J{j}")), 1.0, "{f}J{j}");
        }
    }
    assert_eq!(effort("LFJ5"), 1.0);
}

/// A free finger on MuJoCo: the tendon closes J1 + J2 to its set point and the return springs split
/// it evenly, the J1 = J2 curl the grasp generator plans with.
#[cfg(feature = "mujoco")]
#[test]
fn a_free_tendon_finger_closes_to_its_set_point_split_evenly() {
    use partgrasp::stage::physics::{EngineKind, PhysicsSettings};
    let layout = common::layout();
    let rig = partgrasp::episode::RobotRig::new(ur5e_shadow(), &layout).unwrap();
    let robot = &rig.robot;
    let scene = partgrasp::model::scene::Scene::place(&layout, &common::object("mug"), 3);
    let q0 = rig.observe_q.clone();
    let mut engine = EngineKind::Mujoco
        .build(&scene, robot, &q0, &PhysicsSettings::default())
        .unwrap();
    let dof = |n: &str| {
        robot.model.joints[robot.model.joint_index(n).unwrap()]
            .dof
            .unwrap()
    };
    let (j2, j1) = (dof("FFJ2"), dof("FFJ1"));
    let mut target = q0.clone();
    target[j2] = 0.6;
    target[j1] = 0.6;
    let zero = vec![0.0; q0.len()];
    engine.set_joint_targets(&target, &zero);
    for _ in 0..1000 {
        engine.step().unwrap();
    }
    let q = engine.joint_positions();
    assert!(
        (q[j1] + q[j2] - 1.2).abs() < 0.02,
        "J1 {} + J2 {}",
        q[j1],
        q[j2]
    );
    assert!((q[j1] - q[j2]).abs() < 0.05, "J1 {} J2 {}", q[j1], q[j2]);
    // The tendon's pull is what the closing logic compares with the effort limit, on both joints.
    let e = engine.drive_efforts(robot, &target, &q);
    assert_eq!(e[j1], e[j2]);
}
