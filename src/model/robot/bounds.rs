//! The range of every number a `robot.toml` may hold (`base::bounds`). The URDF's numbers are checked
//! where it is converted (`urdf.rs`).
//!
//! Speeds have a floor as well as a ceiling: `max_joint_speed = 0` or `tool_speed = 0` made every
//! motion last forever (the run hung). 0.01 rad/s and 5 mm/s are far slower than any real arm is run,
//! and keep the slowest shipped motion under a few minutes of simulated time.

use crate::base::bounds::{rule, Bound, Rule};

use Bound::{AboveTo, Closed, Int};

const PI: f64 = std::f64::consts::PI;
const TURN: f64 = 2.0 * PI;
/// Robot-frame coordinates (m).
const REACH: f64 = 100.0;

/// `robots/<name>/robot.toml`.
pub const ROBOT_RULES: &[Rule] = &[
    rule("base.xyz[]", Closed(-REACH, REACH), "a coordinate (m)"),
    rule("base.rpy[]", Closed(-TURN, TURN), "an angle (rad)"),
    rule("attach[].xyz[]", Closed(-REACH, REACH), "a coordinate (m)"),
    rule("attach[].rpy[]", Closed(-TURN, TURN), "an angle (rad)"),
    rule(
        "home[]",
        Closed(-2.0 * TURN, 2.0 * TURN),
        "a joint position (rad)",
    ),
    rule("tcp.xyz[]", Closed(-REACH, REACH), "a coordinate (m)"),
    rule("tcp.rpy[]", Closed(-TURN, TURN), "an angle (rad)"),
    rule("camera.mode[]", Int(16, 8192), "an image size (px)"),
    rule(
        "camera.baseline",
        AboveTo(0.0, 1.0),
        "a stereo baseline (m)",
    ),
    rule(
        "camera.projector_offset",
        Closed(-1.0, 1.0),
        "an offset (m)",
    ),
    rule(
        "camera.max_disparity",
        AboveTo(0.0, 4096.0),
        "a disparity range (px)",
    ),
    rule(
        "camera.disparity_shift",
        Closed(0.0, 4096.0),
        "a disparity shift (px)",
    ),
    rule("camera.depth_unit", AboveTo(0.0, 1.0), "a depth unit (m)"),
    rule("camera.max_range", AboveTo(0.0, 1000.0), "a range (m)"),
    rule(
        "camera.calibration.fx",
        AboveTo(0.0, 1e5),
        "a focal length (px)",
    ),
    rule(
        "camera.calibration.fy",
        AboveTo(0.0, 1e5),
        "a focal length (px)",
    ),
    rule(
        "camera.calibration.cx",
        Closed(0.0, 1e5),
        "a principal point (px)",
    ),
    rule(
        "camera.calibration.cy",
        Closed(0.0, 1e5),
        "a principal point (px)",
    ),
    rule("gripper.max_width", AboveTo(0.0, 1.0), "a jaw opening (m)"),
    rule("gripper.max_force", AboveTo(0.0, 1e4), "a grip force (N)"),
    rule(
        "hand.stop_effort_fraction",
        AboveTo(0.0, 1.0),
        "a fraction of a joint's effort",
    ),
    rule("hand.close_overshoot", Closed(0.0, PI), "an angle (rad)"),
    rule(
        "hand.squeeze_effort_fraction",
        AboveTo(0.0, 2.0),
        "a fraction of a joint's effort",
    ),
    rule(
        "hand.tendon_spring",
        Closed(0.0, 100.0),
        "a stiffness (N m/rad)",
    ),
    rule(
        "hand.preshapes[].approach[]",
        Closed(-1.0, 1.0),
        "a direction component",
    ),
    rule(
        "hand.preshapes[].open.*",
        Closed(-TURN, TURN),
        "a joint position (rad)",
    ),
    rule(
        "hand.preshapes[].closed.*",
        Closed(-TURN, TURN),
        "a joint position (rad)",
    ),
    rule(
        "control.arm_stiffness",
        AboveTo(0.0, 1e8),
        "a servo stiffness",
    ),
    rule("control.arm_damping", Closed(0.0, 1e7), "a servo damping"),
    rule(
        "control.finger_stiffness",
        AboveTo(0.0, 1e8),
        "a servo stiffness",
    ),
    rule(
        "control.finger_damping",
        Closed(0.0, 1e7),
        "a servo damping",
    ),
    rule(
        "control.thumb_stiffness",
        AboveTo(0.0, 1e8),
        "a servo stiffness",
    ),
    rule(
        "control.arm_armature",
        Closed(0.0, 100.0),
        "an armature (kg m²)",
    ),
    rule(
        "control.finger_armature",
        Closed(0.0, 100.0),
        "an armature (kg m²)",
    ),
    rule(
        "control.max_joint_speed",
        Closed(0.01, 100.0),
        "a joint speed (rad/s)",
    ),
    rule(
        "control.tool_speed",
        Closed(0.005, 10.0),
        "a tool speed (m/s)",
    ),
    rule(
        "observe.target[]",
        Closed(-REACH, REACH),
        "a coordinate (m)",
    ),
    rule(
        "observe.distance",
        AboveTo(0.0, 10.0),
        "a viewing distance (m)",
    ),
    rule("observe.tilt", Closed(-PI, PI), "an angle (rad)"),
];
