//! `robot.toml` as written: the file's tables, before they are resolved against the URDF model.

use super::*;

// robot.toml

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RobotFile {
    /// Read by the scenario loader (`available`, `experimental`, `planned`); see `scenario.rs`.
    #[allow(dead_code)]
    pub(super) status: Option<String>,
    #[allow(dead_code)]
    pub(super) reason: Option<String>,
    pub(super) name: String,
    pub(super) urdf: PathBuf,
    /// The base link's pose relative to the scene's robot mount (a pedestal or adapter plate).
    #[serde(default)]
    pub(super) base: PoseSpec,
    /// Tools mounted on the arm in order (a hand on the flange, a camera on the hand): each is its
    /// own URDF, joined to a link of what is already mounted through a fixed adapter transform.
    #[serde(default)]
    pub(super) attach: Vec<AttachSpec>,
    /// Which inverse-kinematics solver drives the arm.
    #[serde(default)]
    pub(super) ik: IkKind,
    pub(super) arm_joints: Vec<String>,
    pub(super) tcp: FrameSpec,
    pub(super) camera: crate::model::camera::CameraSpec,
    pub(super) home: Vec<f64>,
    /// A parallel-jaw gripper (the Franka Hand) …
    pub(super) gripper: Option<GripperSpec>,
    /// … or a dexterous hand (the Shadow Hand): exactly one of the two.
    pub(super) hand: Option<DexterousSpec>,
    pub(super) control: ControlSpec,
    pub(super) observe: ObserveSpec,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct AttachSpec {
    pub(super) urdf: PathBuf,
    /// The link (of the arm or of an earlier tool) the tool's root link is bolted to.
    pub(super) parent: String,
    /// Name of the fixed joint created for the adapter.
    pub(super) joint: String,
    /// parent_from_tool_root: the adapter plate.
    #[serde(flatten)]
    pub(super) pose: PoseSpec,
}

/// The arm's inverse-kinematics solver.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IkKind {
    /// Damped least squares with seeded restarts ([`DlsIk`]); any chain.
    #[default]
    Numeric,
    /// The closed form of UR-type arms ([`UrAnalyticIk`]), with the numeric solver as fallback.
    UrAnalytic,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct FrameSpec {
    pub(super) link: String,
    #[serde(flatten)]
    pub(super) pose: PoseSpec,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperSpec {
    /// The finger joints (prismatic), each moving its pad `width / 2` from the centre plane.
    pub joints: Vec<String>,
    pub max_width: f64,
    /// Continuous grasp force per finger (N).
    pub max_force: f64,
    /// Collision shapes (by URDF `<collision name>`) that are the finger pads.
    pub pad_collision: String,
}

/// A dexterous hand: its fingers (each a list of joints from knuckle to tip, the thumb among them)
/// and named pre-shapes. The fingers' joints are servoed with the finger gains; any other joint of
/// the hand (a wrist) is not a finger DOF, so it gets the arm's stiff servos and stays at the zero
/// every hand command gives it. The URDF's mimic joints (J1 following J2) are coupled in physics.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DexterousSpec {
    /// Link whose frame is the palm (pre-shapes and grasps are expressed in it).
    pub palm: String,
    pub fingers: Vec<FingerSpec>,
    /// Closing stops a finger once its servo pushes with this fraction of its effort limit.
    pub stop_effort_fraction: f64,
    /// How far past each pre-shape's `closed` the closing motion continues (a fraction of the
    /// open → closed path), so a finger meeting the part late still squeezes.
    #[serde(default)]
    pub close_overshoot: f64,
    /// Once closed, each stopped finger squeezes with this fraction of its servos' effort limits
    /// (1, the default: commanded to the end of its closing path, the drives saturate).
    #[serde(default = "full_squeeze")]
    pub squeeze_effort_fraction: f64,
    /// How a finger's URDF mimic pair (J1 following J2) is driven where the engine can model it.
    #[serde(default)]
    pub distal_coupling: DistalCoupling,
    /// With `distal_coupling = "tendon"`: a return spring on each joint of a tendon (N m/rad, rest at
    /// 0), so that in free space the tendon's pull splits evenly between J1 and J2 (equal springs
    /// under equal torques) while a blocked joint lets the other conform. 0: no spring.
    #[serde(default)]
    pub tendon_spring: f64,
    pub preshapes: Vec<PreshapeSpec>,
}

/// How a dexterous finger's distal joint follows its middle joint (a URDF mimic pair).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DistalCoupling {
    /// J1 = J2 exactly, each joint with its own servo (a rigid linkage): every engine.
    #[default]
    Rigid,
    /// One tendon drives J1 + J2 and the distal joint conforms on contact: on MuJoCo a fixed tendon
    /// with one position actuator per finger, as Menagerie's Shadow Hand E3M5 (`right_hand.xml`);
    /// rapier, which has no tendons, keeps the rigid coupling.
    Tendon,
}

pub(super) fn full_squeeze() -> f64 {
    1.0
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerSpec {
    pub name: String,
    /// Joints from the knuckle to the tip (mimic followers included).
    pub joints: Vec<String>,
    /// Whether this finger is the thumb (the opposing side of a grasp).
    #[serde(default)]
    pub thumb: bool,
}

/// A grasp pre-shape: joint values when open (before the approach) and fully closed (where the
/// closing motion heads, stopping each finger on contact). Joints not named are 0; mimic followers
/// take their leader's value.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PreshapeSpec {
    pub name: String,
    /// Fingers that close; the others stay at `open`.
    pub fingers: Vec<String>,
    /// The direction the hand moves in along its final approach, in the palm frame.
    pub approach: [f64; 3],
    pub open: std::collections::BTreeMap<String, f64>,
    pub closed: std::collections::BTreeMap<String, f64>,
}

/// Joint-space controller gains. The same gains drive every arm joint; each joint's effort limit
/// comes from its URDF `<limit effort>`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    pub arm_stiffness: f64,
    pub arm_damping: f64,
    pub finger_stiffness: f64,
    pub finger_damping: f64,
    /// Stiffness of the thumb's servos (N·m/rad), where it differs from the other fingers' (same
    /// damping). A hand whose thumb is held as a post while the fingers close needs it stiffer than
    /// fingers that must give on contact; unset, the thumb's servos are the fingers'.
    #[serde(default)]
    pub thumb_stiffness: Option<f64>,
    /// Reflected drive inertia per joint: kg·m² for arm joints, kg for fingers (MuJoCo's `armature`).
    pub arm_armature: f64,
    pub finger_armature: f64,
    /// Peak joint speed of planned moves (rad/s).
    pub max_joint_speed: f64,
    /// Speed of straight-line tool moves (m/s).
    pub tool_speed: f64,
}

/// Where the robot looks from before grasping: the camera is placed `distance` from `target`
/// (in the base frame), tilted `tilt` radians from straight down towards +x of the base.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserveSpec {
    pub target: [f64; 3],
    pub distance: f64,
    pub tilt: f64,
}
