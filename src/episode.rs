//! One trial, end to end: place the object → settle → move to the observation pose → capture depth →
//! segment → propose grasps → plan (IK for pregrasp, straight approach and lift) → execute in physics
//! (approach, close, lift, hold) → score. Data flows one way; ground truth reaches only the oracle and
//! scoring.

use std::time::Instant;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::grasp::{
    AntipodalGenerator, AntipodalSettings, GraspCandidate, GraspGenerator, GraspRequest,
    GripperModel, View,
};
use crate::grasp::{DexterousGenerator, DexterousSettings, HandModel};
use crate::math::{min_jerk, rotation_from_zy, to_pose, Iso};
use crate::physics::invariants::finger_squeeze;
use crate::physics::{
    EngineKind, InvariantBounds, PhysicsEngine, PhysicsInvariants, PhysicsSettings,
};
use crate::record::{CaptureTrace, EpisodeTrace, GraspTrace, TraceFrame};
use crate::robot::{InverseKinematics, Robot};
use crate::scene::{Layout, ObjectSpec, Scene};
use crate::score::{
    judge, segmentation_iou, ExecutionTrace, FailureReason, GripRule, ScoreSettings,
};
use crate::segment::{
    resolve_part, OracleSegmenter, PartSegmenter, Prompt, PromptForm, SegmenterKind,
};
use crate::sensor::{back_project, CloudSettings, SceneGeometry, SensorKind, SensorSettings};

/// Everything that identifies one episode; derived from a scenario.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeSpec {
    pub episode_id: String,
    pub scenario: String,
    pub object: String,
    pub part: String,
    pub prompt: String,
    pub prompt_form: PromptForm,
    pub robot: String,
    pub engine: EngineKind,
    pub segmenter: SegmenterKind,
    pub sensor: SensorKind,
    pub placement: usize,
    /// Seeds the object placement; shared by every robot and prompt form of the same placement.
    pub placement_seed: u64,
    /// Seeds everything else in the episode (grasp sampling, IK restarts, sensor noise).
    pub seed: u64,
    /// The episode (same scene, another engine) whose grasp plan this one executes (`--engine both`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plan_from: Option<String>,
}

/// Durations and distances of the executed motion.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MotionSettings {
    /// Simulated time for the object to settle before anything moves (s).
    pub settle: f64,
    /// Pause at the observation pose before capture, letting the arm come to rest (s).
    pub observe_pause: f64,
    /// Pregrasp stand-off along the approach (m); matches DexGraspNet 2.0's 10 cm.
    pub pregrasp_distance: f64,
    /// Finger closing time (s) and the pause after it.
    pub close_time: f64,
    pub close_pause: f64,
    /// Lift height (m) and hold time (s).
    pub lift_height: f64,
    pub hold: f64,
    /// Candidates tried (in rank order) before the episode counts as unreachable.
    pub max_candidates: usize,
    /// Waypoint spacing of straight-line tool moves (m).
    pub waypoint_spacing: f64,
    /// Largest joint change (rad) of an IK branch other than the nearest one that the planner tries
    /// when the nearest collides. 3.5, not 2.5: a palm-down hand low over the table often clears it
    /// only on a branch that turns a joint 2.5–3.5 rad from the observation pose (the UR5e's joints
    /// turn ±2π), and the longer swing to the pregrasp costs seconds, not the grasp.
    pub max_branch_change: f64,
    /// Height (m) above the pregrasp of the via point that the move to the pregrasp goes through when
    /// the straight joint-space move would sweep the arm or hand through the table. The transit was
    /// not checked before: on grasp20 the UR5e swung the hand up to 74 mm (link bounding boxes) below
    /// the table top on its way from the observation pose to a low side pregrasp, and the blocked wrist
    /// read as a tracking fault (`joint4 during pregrasp`).
    pub transit_rise: f64,
}

impl Default for MotionSettings {
    fn default() -> Self {
        MotionSettings {
            settle: 0.5,
            observe_pause: 0.3,
            pregrasp_distance: 0.10,
            close_time: 0.5,
            close_pause: 0.3,
            lift_height: 0.15,
            hold: 2.0,
            max_candidates: 16,
            waypoint_spacing: 0.01,
            max_branch_change: 3.5,
            transit_rise: 0.15,
        }
    }
}

/// All settings that shape an episode, with documented defaults.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeSettings {
    pub physics: PhysicsSettings,
    /// Parameters of the depth models (`[settings.sensor.analytic]`, `[settings.sensor.active_stereo]`).
    pub sensor: SensorSettings,
    /// Where to write each episode's capture (depth PNG, PLY clouds, camera.json): `<dir>/<episode id>/`.
    /// Set from the command line, never from a scenario file.
    #[serde(skip)]
    pub capture_dir: Option<std::path::PathBuf>,
    /// End the episode right after the capture (the `render` command).
    #[serde(skip)]
    pub stop_after_capture: bool,
    pub cloud: CloudSettings,
    pub grasp: AntipodalSettings,
    /// The dexterous generator's settings (`[settings.dexterous]`), for robots with a hand.
    pub dexterous: DexterousSettings,
    pub score: ScoreSettings,
    pub motion: MotionSettings,
    /// Bounds of the per-episode physics invariants; crossing one scores the episode `sim_fault`.
    pub invariants: InvariantBounds,
    /// The HTTP segmenter's address and limits (`segmenter = "remote"`).
    pub remote_segmenter: crate::segment::remote::RemoteSettings,
    /// The learned segmenters the run loaded (set by [`crate::scenario::Scenario::load`]).
    #[serde(skip)]
    pub models: crate::segment::SegmenterModels,
}

/// What the grasp generators know about the end effector.
#[derive(Debug, Clone)]
pub enum HandGeometry {
    ParallelJaw(GripperModel),
    Dexterous(Box<HandModel>),
}

/// A robot prepared for episodes in one layout: mounted, with its gripper model and observation pose.
#[derive(Clone)]
pub struct RobotRig {
    pub robot: Robot,
    pub hand: HandGeometry,
    /// Full joint vector at the observation pose.
    pub observe_q: Vec<f64>,
    /// Links whose contacts are finger contacts for scoring (a parallel jaw's two fingers).
    pub finger_links: Vec<usize>,
    pub ik: std::sync::Arc<dyn InverseKinematics + Send + Sync>,
}

impl std::fmt::Debug for RobotRig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotRig")
            .field("robot", &self.robot.name)
            .field("observe_q", &self.observe_q)
            .finish_non_exhaustive()
    }
}

impl RobotRig {
    pub fn new(mut robot: Robot, layout: &Layout) -> Result<Self> {
        robot.world_from_base = layout.world_from_robot_base * robot.mount_from_base;
        let o = robot.observe;
        let base = robot.world_from_base;
        let target = base * Point3::from(o.target);
        let view = base.rotation * Vector3::new(o.tilt.sin(), 0.0, -o.tilt.cos());
        let camera_rot = rotation_from_zy(&view, &(base.rotation * -Vector3::x()));
        let world_from_camera =
            Iso::from_parts((target - view * o.distance).coords.into(), camera_rot);
        let world_from_tcp = world_from_camera * robot.tcp_from_camera().inverse();
        let base_from_tcp = base.inverse() * world_from_tcp;
        let seed = robot.arm_q(&robot.home);
        let ik: std::sync::Arc<dyn InverseKinematics + Send + Sync> = robot.ik()?.into();
        let arm_q = ik.solve(&robot.model, &robot.arm, &base_from_tcp, &seed, 0)?;
        let observe_q = robot.with_hand(&arm_q, &robot.open_hand());
        let (hand, finger_links) = match robot.dexterous() {
            None => (
                HandGeometry::ParallelJaw(GripperModel::from_robot(&robot).ok_or_else(|| {
                    crate::error::Error::Kinematics {
                        message: format!("{} has neither a gripper nor a hand", robot.name),
                    }
                })?),
                robot.finger_joints().map(|j| j.child).collect(),
            ),
            Some(_) => (
                HandGeometry::Dexterous(Box::new(HandModel::from_robot(&robot)?)),
                Vec::new(),
            ),
        };
        Ok(RobotRig {
            hand,
            robot,
            observe_q,
            finger_links,
            ik,
        })
    }
}

/// One line of `episodes.jsonl`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EpisodeRecord {
    pub episode_id: String,
    pub scenario: String,
    pub object: String,
    pub part: String,
    pub prompt: String,
    pub prompt_form: String,
    pub robot: String,
    pub engine: String,
    pub segmenter: String,
    pub sensor: String,
    pub placement: usize,
    pub placement_seed: u64,
    pub seed: u64,
    pub success: bool,
    pub lifted: bool,
    pub on_part: bool,
    /// IoU of predicted vs true part on the observed points; null when neither has points.
    pub seg_iou: Option<f64>,
    pub failure: Option<FailureReason>,
    /// Human-readable detail of the failure (the error message, which check failed).
    pub failure_detail: Option<String>,
    pub cloud_points: usize,
    pub true_part_points: usize,
    pub mask_points: usize,
    pub grasp_candidates: usize,
    /// Rank (0-based) of the candidate executed.
    pub grasp_rank: Option<usize>,
    pub grasp_score: Option<f64>,
    pub grasp_width: Option<f64>,
    /// A dexterous grasp's pre-shape (`pinch`, `tripod`, `wrap`, `hook`); null for a parallel jaw.
    #[serde(default)]
    pub grasp_preshape: Option<String>,
    /// Executed grasp, world_from_tcp as [x, y, z, qx, qy, qz, qw].
    pub grasp_pose: Option<[f64; 7]>,
    /// The object's pose when the camera captured it, as [x, y, z, qx, qy, qz, qw].
    pub object_pose: Option<[f64; 7]>,
    /// Rise of the grasped point (the object point between the pads when the hold began) from capture
    /// to the end of the hold.
    pub object_rise_m: f64,
    /// The object's lowest point above the table at the end of the hold.
    #[serde(default)]
    pub object_clearance_m: f64,
    pub hold_slip_m: f64,
    pub approach_push_m: f64,
    /// Normal force (N) of the hand's contacts with the object at the end of the approach, summed,
    /// before the fingers close. Near 0 when the open hand arrives clear of the object, as planned;
    /// 120-170 N where the arm drove a finger into the part the cloud showed a few millimetres off
    /// (on grasp20, the Shadow Hand's thumb on kitchen-knife and spatula handles).
    #[serde(default)]
    pub approach_contact_n: f64,
    /// Physics invariants measured during the episode (penetration, grip force, tracking, hold speed).
    pub invariants: PhysicsInvariants,
    pub hold_contacts_on_part: usize,
    pub hold_contacts_off_part: usize,
    pub sim_time_s: f64,
    pub settle_ms: f64,
    pub capture_ms: f64,
    pub segment_ms: f64,
    pub grasp_ms: f64,
    pub plan_ms: f64,
    pub execute_ms: f64,
    pub total_ms: f64,
}

impl EpisodeRecord {
    fn new(spec: &EpisodeSpec) -> Self {
        EpisodeRecord {
            episode_id: spec.episode_id.clone(),
            scenario: spec.scenario.clone(),
            object: spec.object.clone(),
            part: spec.part.clone(),
            prompt: spec.prompt.clone(),
            prompt_form: spec.prompt_form.label().to_string(),
            robot: spec.robot.clone(),
            engine: spec.engine.name().to_string(),
            segmenter: spec.segmenter.name().to_string(),
            sensor: spec.sensor.name().to_string(),
            placement: spec.placement,
            placement_seed: spec.placement_seed,
            seed: spec.seed,
            success: false,
            lifted: false,
            on_part: false,
            seg_iou: None,
            failure: None,
            failure_detail: None,
            cloud_points: 0,
            true_part_points: 0,
            mask_points: 0,
            grasp_candidates: 0,
            grasp_rank: None,
            grasp_score: None,
            grasp_width: None,
            grasp_preshape: None,
            grasp_pose: None,
            object_pose: None,
            object_rise_m: 0.0,
            hold_slip_m: 0.0,
            object_clearance_m: 0.0,
            approach_push_m: 0.0,
            approach_contact_n: 0.0,
            invariants: PhysicsInvariants::default(),
            hold_contacts_on_part: 0,
            hold_contacts_off_part: 0,
            sim_time_s: 0.0,
            settle_ms: 0.0,
            capture_ms: 0.0,
            segment_ms: 0.0,
            grasp_ms: 0.0,
            plan_ms: 0.0,
            execute_ms: 0.0,
            total_ms: 0.0,
        }
    }

    fn fail(&mut self, reason: FailureReason, detail: impl Into<String>) {
        self.failure = Some(reason);
        self.failure_detail = Some(detail.into());
    }
}

fn ms(t: Instant) -> f64 {
    (t.elapsed().as_secs_f64() * 1e3 * 1000.0).round() / 1000.0
}

/// A planned grasp: arm configurations for the pregrasp, the straight approach and the lift, and the
/// hand's configurations (full joint vectors; arm entries unused).
#[derive(Debug, Clone)]
pub struct GraspPlan {
    /// Arm configurations the move from the observation pose passes through before the pregrasp
    /// (empty when the straight joint-space move clears the table).
    pub transit: Vec<Vec<f64>>,
    pub pregrasp: Vec<f64>,
    pub approach: Vec<Vec<f64>>,
    pub lift: Vec<Vec<f64>>,
    /// A parallel jaw's opening (0 for a dexterous hand).
    pub width: f64,
    /// The hand during pregrasp and approach.
    pub open_hand: Vec<f64>,
    /// Where closing heads (each finger of a dexterous hand stops on contact).
    pub closed_hand: Vec<f64>,
}

#[derive(Debug)]
enum PlanError {
    Unreachable(String),
    Collision(String),
}

/// Straight tool line from `start` to `end` (base frame), as IK waypoints seeded one from the next.
fn line_ik(
    robot: &Robot,
    ik: &dyn InverseKinematics,
    start: &Iso,
    end: &Iso,
    seed: &[f64],
    spacing: f64,
    rng: u64,
) -> std::result::Result<Vec<Vec<f64>>, String> {
    let length = (end.translation.vector - start.translation.vector).norm();
    let n = ((length / spacing).ceil() as usize).max(2);
    let mut out = Vec::with_capacity(n + 1);
    let mut q = seed.to_vec();
    for k in 0..=n {
        let s = k as f64 / n as f64;
        let pose = start.lerp_slerp(end, s);
        let next = ik
            .solve(&robot.model, &robot.arm, &pose, &q, rng + k as u64)
            .map_err(|e| e.to_string())?;
        let jump = next
            .iter()
            .zip(&q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if k > 0 && jump > 0.2 {
            return Err(format!(
                "joint jump of {jump:.2} rad between waypoints (IK branch switch)"
            ));
        }
        q = next;
        out.push(q.clone());
    }
    Ok(out)
}

/// Least table clearance (m) of every planned arm configuration and of the moves between them.
const MIN_TABLE_CLEARANCE: f64 = 0.002;

/// Lowest table clearance (m, [`table_clearance`]) along the joint-space straight line `from` → `to`,
/// sampled every 0.02 rad of the largest joint change, with the hand at each of `hands` (the move
/// ramps it from one to the other).
fn transit_clearance(
    robot: &Robot,
    from: &[f64],
    to: &[f64],
    hands: &[&[f64]],
    table_height: f64,
) -> f64 {
    let span = from
        .iter()
        .zip(to)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let samples = (span / 0.02).ceil().max(1.0) as usize;
    let mut lowest = f64::INFINITY;
    for i in 0..=samples {
        let t = i as f64 / samples as f64;
        let q: Vec<f64> = from.iter().zip(to).map(|(a, b)| a + (b - a) * t).collect();
        for &hand in hands {
            lowest = lowest.min(table_clearance(robot, &q, hand, table_height));
        }
    }
    lowest
}

/// The waypoints between `start` and `pregrasp` (none when the straight joint-space move clears the
/// table), else one via point `motion.transit_rise` above the pregrasp pose `pre` (base frame), on
/// the IK branch nearest the pregrasp.
#[allow(clippy::too_many_arguments)]
fn plan_transit(
    robot: &Robot,
    ik: &dyn InverseKinematics,
    start: &[f64],
    pregrasp: &[f64],
    pre: &Iso,
    hands: [&[f64]; 2],
    table_height: f64,
    motion: &MotionSettings,
    rng: u64,
) -> std::result::Result<Vec<Vec<f64>>, PlanError> {
    let direct = transit_clearance(robot, start, pregrasp, &hands, table_height);
    if direct >= MIN_TABLE_CLEARANCE {
        return Ok(Vec::new());
    }
    let world_up = robot.world_from_base.inverse().rotation * Vector3::z();
    let via_pose = Iso::from_parts(
        (pre.translation.vector + world_up * motion.transit_rise).into(),
        pre.rotation,
    );
    let collision = |clearance: f64| {
        PlanError::Collision(format!(
            "the move to the pregrasp passes {:.1} mm from the table",
            clearance * 1e3
        ))
    };
    let branches = ik
        .solve_branches(&robot.model, &robot.arm, &via_pose, pregrasp, rng)
        .map_err(|_| collision(direct))?;
    let via = branches
        .into_iter()
        .next()
        .ok_or_else(|| collision(direct))?;
    // The hand is open for the pre-shape by the time the move descends from the via point.
    let via_clearance = transit_clearance(robot, start, &via, &hands, table_height).min(
        transit_clearance(robot, &via, pregrasp, &hands[1..], table_height),
    );
    if via_clearance < MIN_TABLE_CLEARANCE {
        return Err(collision(direct.max(via_clearance)));
    }
    Ok(vec![via])
}

/// Lowest point of the robot's links (except the base group) over the table top (m).
fn table_clearance(robot: &Robot, arm_q: &[f64], hand: &[f64], table_height: f64) -> f64 {
    let q = robot.with_hand(arm_q, hand);
    let poses = robot.world_link_poses(&q);
    let base_group = robot.model.rigid_group(0);
    let mut lowest = f64::INFINITY;
    for (li, link) in robot.model.links.iter().enumerate() {
        if base_group.contains(&li) {
            continue;
        }
        for c in &link.collisions {
            let (shape, pose) = c.posed(&poses[li]);
            let aabb = shape.compute_aabb(&to_pose(&pose));
            lowest = lowest.min(aabb.mins.z as f64 - table_height);
        }
    }
    lowest
}

fn plan_grasp(
    rig: &RobotRig,
    candidate: &GraspCandidate,
    start_q: &[f64],
    table_height: f64,
    motion: &MotionSettings,
    rng: u64,
) -> std::result::Result<GraspPlan, PlanError> {
    let robot = &rig.robot;
    let ik = rig.ik.as_ref();
    let base_from_world = robot.world_from_base.inverse();
    let flip = Iso::rotation(Vector3::z() * std::f64::consts::PI);
    let mut last_err = PlanError::Unreachable("no IK solution".into());
    let mut plans = Vec::new();
    let (open_hand, closed_hand) = match &candidate.hand {
        Some(h) => (h.open.clone(), h.closed.clone()),
        None => (
            robot.hand_for_width(candidate.width),
            robot.hand_for_width(0.0),
        ),
    };
    // A parallel jaw is symmetric under a half turn about the approach: try both, keep the nearer.
    // A hand is not.
    let variants: &[Iso] = if candidate.hand.is_some() {
        &[Iso::identity()]
    } else {
        &[Iso::identity(), flip]
    };
    for (k, variant) in variants.iter().enumerate() {
        let world_from_tcp = candidate.world_from_tcp * variant;
        let approach = candidate
            .hand
            .as_ref()
            .map_or(world_from_tcp.rotation * Vector3::z(), |h| h.approach);
        let grasp = base_from_world * world_from_tcp;
        let pre = base_from_world
            * Iso::from_parts(
                (world_from_tcp.translation.vector - approach * motion.pregrasp_distance).into(),
                world_from_tcp.rotation,
            );
        let lifted = base_from_world
            * Iso::from_parts(
                (world_from_tcp.translation.vector + Vector3::z() * motion.lift_height).into(),
                world_from_tcp.rotation,
            );
        let seed = robot.arm_q(start_q);
        let rng = rng.wrapping_add(1000 * k as u64);
        let pregrasps = match ik.solve_branches(&robot.model, &robot.arm, &pre, &seed, rng) {
            Ok(q) => q,
            Err(e) => {
                last_err = PlanError::Unreachable(format!("pregrasp: {e}"));
                continue;
            }
        };
        // The nearest IK branch first; a closed-form solver's other branches when it collides (an arm
        // whose wrist hangs below a level hand may clear the table with the wrist up).
        for (branch, pregrasp) in pregrasps.into_iter().enumerate() {
            // Another branch only when it is a re-configuration of at most `max_branch_change` rad per
            // joint: beyond that the move swings the arm across the workspace for seconds.
            let change = pregrasp
                .iter()
                .zip(&seed)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if branch > 0 && change > motion.max_branch_change {
                continue;
            }
            let approach_q = match line_ik(
                robot,
                ik,
                &pre,
                &grasp,
                &pregrasp,
                motion.waypoint_spacing,
                rng + 1,
            ) {
                Ok(w) => w,
                Err(e) => {
                    last_err = PlanError::Unreachable(format!("approach: {e}"));
                    continue;
                }
            };
            let grasp_q = approach_q
                .last()
                .cloned()
                .unwrap_or_else(|| pregrasp.clone());
            let lift_q = match line_ik(
                robot,
                ik,
                &grasp,
                &lifted,
                &grasp_q,
                motion.waypoint_spacing,
                rng + 500,
            ) {
                Ok(w) => w,
                Err(e) => {
                    last_err = PlanError::Unreachable(format!("lift: {e}"));
                    continue;
                }
            };
            let clearance = std::iter::once(&pregrasp)
                .chain(&approach_q)
                .chain(&lift_q)
                .map(|q| table_clearance(robot, q, &open_hand, table_height))
                .fold(f64::INFINITY, f64::min);
            if clearance < MIN_TABLE_CLEARANCE {
                last_err = PlanError::Collision(format!(
                    "arm passes {:.1} mm from the table",
                    clearance * 1e3
                ));
                continue;
            }
            let transit = match plan_transit(
                robot,
                ik,
                &seed,
                &pregrasp,
                &pre,
                [&robot.open_hand(), &open_hand],
                table_height,
                motion,
                rng + 700,
            ) {
                Ok(w) => w,
                Err(e) => {
                    last_err = e;
                    continue;
                }
            };
            let dist: f64 = pregrasp
                .iter()
                .zip(&seed)
                .map(|(a, b)| (a - b).powi(2))
                .sum();
            plans.push((
                dist,
                GraspPlan {
                    transit,
                    pregrasp,
                    approach: approach_q,
                    lift: lift_q,
                    width: candidate.width,
                    open_hand: open_hand.clone(),
                    closed_hand: closed_hand.clone(),
                },
            ));
            break;
        }
    }
    plans
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, p)| p)
        .ok_or(last_err)
}

/// Drives the engine along planned motions and watches what physics does.
struct Executor<'a> {
    engine: Box<dyn PhysicsEngine>,
    rig: &'a RobotRig,
    /// Last commanded arm configuration and hand (a full joint vector, arm entries unused).
    arm_cmd: Vec<f64>,
    hand_cmd: Vec<f64>,
    max_penetration: f64,
    /// Where the deepest penetration happened: robot link, object part, phase.
    deepest: Option<(usize, usize, &'static str)>,
    /// The motion phase being executed (for diagnostics).
    phase: &'static str,
    max_tracking_error: f64,
    /// Where the largest tracking error happened: arm joint (index into the arm's joints), phase.
    worst_tracking: Option<(usize, &'static str)>,
    /// Grip samples during the hold: (measured, commanded) squeeze force per finger (N).
    hold_grip: Vec<(f64, f64)>,
    max_hold_relative_speed: Option<f64>,
    /// The object and the table's top, to watch the object's lowest point against it.
    object: &'a ObjectSpec,
    table_height: f64,
    /// Deepest the object's lowest point went below the table's top (m).
    max_table_sink: f64,
    steps: usize,
    /// Filled only when the episode is recorded.
    trace: Option<EpisodeTrace>,
}

#[derive(Clone, Copy)]
enum Fingers<'h> {
    Hold(&'h [f64]),
    Ramp { from: &'h [f64], to: &'h [f64] },
}

impl Executor<'_> {
    fn command(&mut self, arm_q: &[f64], arm_qd: &[f64], hand: &[f64], hand_rate: &[f64]) {
        let robot = &self.rig.robot;
        let q = robot.with_hand(arm_q, hand);
        let qd = robot.with_hand(arm_qd, hand_rate);
        self.engine.set_joint_targets(&q, &qd);
        self.arm_cmd = arm_q.to_vec();
        self.hand_cmd = hand.to_vec();
    }

    fn step(&mut self) -> Result<()> {
        self.engine.step()?;
        self.steps += 1;
        // 50 Hz at dt 1/500: smooth playback, ~700 frames per episode.
        if self.steps.is_multiple_of(10) {
            if let Some(trace) = &mut self.trace {
                trace.frames.push(TraceFrame {
                    time: self.engine.time(),
                    phase: self.phase,
                    world_from_object: self.engine.object_pose(),
                    world_from_links: self.engine.link_poses(),
                });
            }
        }
        if self.steps.is_multiple_of(10) {
            self.max_table_sink = self.max_table_sink.max(-self.object_clearance());
            for c in self.engine.robot_object_contacts() {
                if c.depth > self.max_penetration {
                    self.max_penetration = c.depth;
                    self.deepest = Some((c.robot_link, c.part, self.phase));
                }
            }
        }
        if self.steps.is_multiple_of(5) {
            let q = self.rig.robot.arm_q(&self.engine.joint_positions());
            for (j, (m, c)) in q.iter().zip(&self.arm_cmd).enumerate() {
                if (m - c).abs() > self.max_tracking_error {
                    self.max_tracking_error = (m - c).abs();
                    self.worst_tracking = Some((j, self.phase));
                }
            }
        }
        Ok(())
    }

    /// Normal force (N) of every robot–object contact over the last step, summed.
    fn hand_contact_force(&self) -> f64 {
        let dt = self.engine.dt();
        self.engine
            .robot_object_contacts()
            .iter()
            // A fold from +0.0: `sum` starts at -0.0, which a record with no contact would show.
            .fold(0.0, |total, c| total + c.impulse.max(0.0) / dt)
    }

    /// Squeeze force per finger: measured ([`finger_squeeze`]) and commanded by the finger servos
    /// (their force at the measured position, capped at the force limit), both averaged over the
    /// fingers. `None` unless every finger touches the object.
    fn grip_forces(&self, contacts: &[crate::physics::Contact]) -> Option<(f64, f64)> {
        let robot = &self.rig.robot;
        robot.gripper()?;
        let measured =
            finger_squeeze(robot, &self.engine.link_poses(), contacts, self.engine.dt())?;
        let q = self.engine.joint_positions();
        let target = robot.with_hand(&self.arm_cmd, &self.hand_cmd);
        let commanded: Vec<f64> = robot
            .finger_joints()
            .filter_map(|j| {
                let dof = j.dof?;
                Some(
                    (robot.servo_gains(j).0 * (target[dof] - q[dof]))
                        .abs()
                        .min(j.effort),
                )
            })
            .collect();
        Some((
            measured,
            commanded.iter().sum::<f64>() / commanded.len().max(1) as f64,
        ))
    }

    /// Follows piecewise-linear arm waypoints under a minimum-jerk time scaling.
    fn follow(
        &mut self,
        waypoints: &[Vec<f64>],
        duration: f64,
        fingers: Fingers,
        mut each: impl FnMut(&Self),
    ) -> Result<()> {
        let dt = self.engine.dt();
        let steps = (duration / dt).ceil().max(1.0) as usize;
        let segments = waypoints.len().saturating_sub(1).max(1);
        for k in 1..=steps {
            let tau = k as f64 / steps as f64;
            let (s, ds) = min_jerk(tau);
            let x = s * segments as f64;
            let i = (x.floor() as usize).min(segments - 1);
            let frac = x - i as f64;
            let (a, b) = (
                &waypoints[i.min(waypoints.len() - 1)],
                &waypoints[(i + 1).min(waypoints.len() - 1)],
            );
            let q: Vec<f64> = a.iter().zip(b).map(|(a, b)| a + (b - a) * frac).collect();
            let qd: Vec<f64> = a
                .iter()
                .zip(b)
                .map(|(a, b)| (b - a) * segments as f64 * ds / duration)
                .collect();
            let (w, wd): (Vec<f64>, Vec<f64>) = match fingers {
                Fingers::Hold(w) => (w.to_vec(), vec![0.0; w.len()]),
                Fingers::Ramp { from, to } => from
                    .iter()
                    .zip(to)
                    .map(|(&from, &to)| (from + (to - from) * s, (to - from) * ds / duration))
                    .unzip(),
            };
            self.command(&q, &qd, &w, &wd);
            self.step()?;
            each(self);
        }
        Ok(())
    }

    /// Closes a dexterous hand from `open` towards `closed`: every finger moves at the same rate, and
    /// each stops where it is once one of its servos pushes with `stop_effort_fraction` of its effort
    /// limit (it is blocked: on the object, or on another finger), so a finger that touches first does
    /// not shove the object towards the others. Once the closing time is over, every stopped finger
    /// squeezes with its servos' effort limits through lift and hold.
    fn close_hand(
        &mut self,
        hand: &crate::robot::DexterousHand,
        open: &[f64],
        closed: &[f64],
        duration: f64,
    ) -> Result<()> {
        let rig = self.rig;
        let robot = &rig.robot;
        let dt = self.engine.dt();
        let steps = (duration / dt).ceil().max(1.0) as usize;
        let arm = self.arm_cmd.clone();
        let arm_rate = vec![0.0; arm.len()];
        let mut progress = vec![0.0f64; hand.fingers.len()];
        let mut stopped = vec![false; hand.fingers.len()];
        let mut cmd = open.to_vec();
        // Each finger's joints with their DOFs (every finger joint is movable).
        let joints: Vec<Vec<(&crate::robot::Joint, usize)>> = hand
            .fingers
            .iter()
            .map(|f| {
                f.joints
                    .iter()
                    .map(|&k| &robot.model.joints[k])
                    .filter_map(|j| Some((j, j.dof?)))
                    .collect()
            })
            .collect();
        // Closing runs `close_overshoot` past the pre-shape's `closed` (within the joint limits), so a
        // finger that meets the part only near the end of its path still squeezes it.
        let end = 1.0 + hand.close_overshoot;
        // A joint's command at `t` along the closing path.
        let along = |j: &crate::robot::Joint, d: usize, t: f64| {
            (open[d] + (closed[d] - open[d]) * t).clamp(j.lower, j.upper)
        };
        for _ in 0..steps {
            let mut rate = vec![0.0; cmd.len()];
            for (f, js) in joints.iter().enumerate() {
                if stopped[f] || progress[f] >= end {
                    continue;
                }
                progress[f] = (progress[f] + end / steps as f64).min(end);
                for &(j, d) in js {
                    cmd[d] = along(j, d, progress[f]);
                    rate[d] = (closed[d] - open[d]) * end / duration;
                }
            }
            self.command(&arm, &arm_rate, &cmd, &rate);
            self.step()?;
            let q = self.engine.joint_positions();
            for (f, js) in joints.iter().enumerate() {
                stopped[f] |= js.iter().any(|&(j, d)| {
                    (robot.servo_gains(j).0 * (cmd[d] - q[d])).abs()
                        >= hand.stop_effort_fraction * j.effort
                });
            }
        }
        // Then squeeze: every stopped finger is commanded to the end of its closing path (the others
        // are there already), so each servo that is blocked pushes with its effort limit (the drive
        // saturates) instead of with the few hundredths of a radian it had left when it stopped. A
        // position setpoint held where the finger stopped is a spring with almost no preload: the
        // grip loosened as soon as the part settled a millimetre or two in the hand (measured: pad
        // forces fell from 5-14 N to 1-2 N during the lift). With a `squeeze_effort_fraction` below
        // 1 the setpoint is instead that fraction of the effort limit past where the finger is: the
        // thumb must hold what the fingers push, and at their limits a tripod's first and middle
        // fingers push about twice what the thumb post's servos hold.
        let q = self.engine.joint_positions();
        for (f, js) in joints.iter().enumerate() {
            if !stopped[f] {
                continue;
            }
            for &(j, d) in js {
                let end_of_path = along(j, d, end);
                let closing = (closed[d] - open[d]).signum();
                let squeezing = q[d]
                    + closing * hand.squeeze_effort_fraction * j.effort / robot.servo_gains(j).0;
                cmd[d] = if hand.squeeze_effort_fraction < 1.0
                    && (squeezing - end_of_path) * closing < 0.0
                {
                    squeezing
                } else {
                    end_of_path
                };
            }
        }
        let zero = vec![0.0; cmd.len()];
        self.command(&arm, &arm_rate, &cmd, &zero);
        Ok(())
    }

    fn pause(&mut self, duration: f64, each: impl FnMut(&Self)) -> Result<()> {
        let q = self.arm_cmd.clone();
        let w = self.hand_cmd.clone();
        self.follow(&[q.clone(), q], duration, Fingers::Hold(&w), each)
    }

    /// A joint-space move to `target`, timed so the peak joint speed stays under the limit.
    fn move_to(&mut self, target: &[f64], fingers: Fingers) -> Result<()> {
        self.move_through(&[], target, fingers)
    }

    /// A joint-space move through `via` to `target`, timed so the peak joint speed stays under the
    /// limit.
    fn move_through(&mut self, via: &[Vec<f64>], target: &[f64], fingers: Fingers) -> Result<()> {
        let mut waypoints = vec![self.arm_cmd.clone()];
        waypoints.extend(via.iter().cloned());
        waypoints.push(target.to_vec());
        // `follow` gives every segment the same share of the path parameter, so the longest segment
        // sets the peak speed; a minimum-jerk profile peaks at 1.875 · span / T.
        let segments = (waypoints.len() - 1) as f64;
        let span = waypoints
            .windows(2)
            .flat_map(|w| w[0].iter().zip(&w[1]).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max);
        let duration = (1.875 * segments * span / self.rig.robot.control.max_joint_speed).max(0.6);
        self.follow(&waypoints, duration, fingers, |_| {})
    }

    fn tool_duration(&self, length: f64) -> f64 {
        (1.875 * length / self.rig.robot.control.tool_speed).max(0.6)
    }

    /// The invariants measured so far, naming the link, part and phase of the deepest penetration.
    fn invariants(&self) -> PhysicsInvariants {
        let object = self.object;
        let n = self.hold_grip.len();
        let mean = |f: fn(&(f64, f64)) -> f64| {
            (n > 0).then(|| round6(self.hold_grip.iter().map(f).sum::<f64>() / n as f64))
        };
        PhysicsInvariants {
            max_penetration_m: round6(self.max_penetration),
            deepest_penetration: self.deepest.map(|(link, part, phase)| {
                format!(
                    "{} into {} during {phase}",
                    self.rig.robot.model.links[link].name, object.parts[part].name
                )
            }),
            grip_force_commanded_n: mean(|g| g.1),
            grip_force_peak_n: (n > 0)
                .then(|| round6(self.hold_grip.iter().map(|g| g.0).fold(0.0, f64::max))),
            grip_force_mean_n: mean(|g| g.0),
            max_tracking_error_rad: round6(self.max_tracking_error),
            worst_tracking: self.worst_tracking.map(|(j, phase)| {
                let robot = &self.rig.robot;
                let joint = robot
                    .arm
                    .movable_joints(&robot.model)
                    .nth(j)
                    .map_or("?", |joint| joint.name.as_str());
                format!("{joint} during {phase}")
            }),
            max_hold_relative_speed_mps: self.max_hold_relative_speed.map(round6),
            max_table_sink_m: Some(round6(self.max_table_sink.max(0.0))),
        }
    }

    /// Height of the object's lowest point above the table's top (m; negative once pressed into it).
    fn object_clearance(&self) -> f64 {
        let world_from_object = self.engine.object_pose();
        world_from_object.translation.z + self.object.lowest_z(&world_from_object.rotation)
            - self.table_height
    }

    fn world_from_tcp(&self) -> Iso {
        self.engine.link_poses()[self.rig.robot.tcp_link] * self.rig.robot.tip_from_tcp
    }
}

/// Runs one episode. Never panics on bad input: every failure becomes a reason in the record.
pub fn run_episode(
    spec: &EpisodeSpec,
    rig: &RobotRig,
    layout: &Layout,
    object: &ObjectSpec,
    settings: &EpisodeSettings,
) -> EpisodeRecord {
    run_episode_traced(spec, rig, layout, object, settings, false).0
}

/// As [`run_episode`], also returning the episode's [`EpisodeTrace`] when `traced` (for a recording).
/// Tracing only reads state; the record is the same either way.
pub fn run_episode_traced(
    spec: &EpisodeSpec,
    rig: &RobotRig,
    layout: &Layout,
    object: &ObjectSpec,
    settings: &EpisodeSettings,
    traced: bool,
) -> (EpisodeRecord, Option<EpisodeTrace>) {
    let out = run_episode_following(spec, rig, layout, object, settings, traced, None);
    (out.record, out.trace)
}

/// The grasp an episode chose and planned: what `--engine both` executes again on the second engine.
#[derive(Debug, Clone)]
pub struct ChosenGrasp {
    pub rank: usize,
    pub candidate: GraspCandidate,
    pub plan: GraspPlan,
}

/// The episode another episode follows: the same scene on another engine, executing the leader's grasp
/// plan, so that the two engines are compared on physics alone.
#[derive(Debug, Clone, Copy)]
pub struct Leader<'a> {
    pub record: &'a EpisodeRecord,
    pub grasp: Option<&'a ChosenGrasp>,
}

impl Leader<'_> {
    /// Perception and planning numbers are the leader's: the follower did not perceive.
    fn copy_perception(&self, rec: &mut EpisodeRecord) {
        let l = self.record;
        rec.cloud_points = l.cloud_points;
        rec.true_part_points = l.true_part_points;
        rec.mask_points = l.mask_points;
        rec.seg_iou = l.seg_iou;
        rec.grasp_candidates = l.grasp_candidates;
        rec.grasp_rank = l.grasp_rank;
        rec.grasp_score = l.grasp_score;
        rec.grasp_width = l.grasp_width;
        rec.grasp_preshape = l.grasp_preshape.clone();
        rec.grasp_pose = l.grasp_pose;
    }
}

/// What one episode produced.
pub struct EpisodeOutput {
    pub record: EpisodeRecord,
    pub trace: Option<EpisodeTrace>,
    /// The grasp it executed (None when it never got that far).
    pub grasp: Option<ChosenGrasp>,
}

/// Runs one episode; with a `leader`, skips perception and planning and executes the leader's plan.
pub fn run_episode_following(
    spec: &EpisodeSpec,
    rig: &RobotRig,
    layout: &Layout,
    object: &ObjectSpec,
    settings: &EpisodeSettings,
    traced: bool,
    leader: Option<&Leader>,
) -> EpisodeOutput {
    let start = Instant::now();
    let mut rec = EpisodeRecord::new(spec);
    let mut sim_time = 0.0;
    let mut trace = traced.then(EpisodeTrace::default);
    let mut grasp = None;
    if let Err(e) = run_stages(
        spec,
        rig,
        layout,
        object,
        settings,
        &mut rec,
        &mut sim_time,
        &mut trace,
        leader,
        &mut grasp,
    ) {
        rec.fail(FailureReason::SimFault, e.to_string());
    }
    rec.sim_time_s = (sim_time * 1e6).round() / 1e6;
    rec.total_ms = ms(start);
    EpisodeOutput {
        record: rec,
        trace,
        grasp,
    }
}

#[allow(clippy::too_many_arguments)]
fn run_stages(
    spec: &EpisodeSpec,
    rig: &RobotRig,
    layout: &Layout,
    object: &ObjectSpec,
    settings: &EpisodeSettings,
    rec: &mut EpisodeRecord,
    sim_time: &mut f64,
    trace: &mut Option<EpisodeTrace>,
    leader: Option<&Leader>,
    chosen: &mut Option<ChosenGrasp>,
) -> Result<()> {
    let robot = &rig.robot;
    let Some(target_part) = resolve_part(object, &spec.part) else {
        rec.fail(
            FailureReason::SegmenterFault,
            format!("object {} has no part `{}`", object.name, spec.part),
        );
        return Ok(());
    };
    let scene = Scene::place(layout, object, spec.placement_seed);

    // Settle, then move to the observation pose.
    let t = Instant::now();
    let engine = spec
        .engine
        .build(&scene, robot, &robot.home, &settings.physics)?;
    let mut ex = Executor {
        engine,
        rig,
        arm_cmd: robot.arm_q(&robot.home),
        hand_cmd: robot.open_hand(),
        max_penetration: 0.0,
        deepest: None,
        phase: "settle",
        max_tracking_error: 0.0,
        worst_tracking: None,
        hold_grip: Vec::new(),
        max_hold_relative_speed: None,
        object,
        table_height: layout.table.top_height,
        max_table_sink: 0.0,
        steps: 0,
        trace: trace.take(),
    };
    let result = observe_and_grasp(
        &mut ex,
        spec,
        &scene,
        target_part,
        object,
        settings,
        rec,
        t,
        leader,
        chosen,
    );
    *trace = ex.trace.take();
    *sim_time = ex.engine.time();
    rec.invariants = ex.invariants();
    let violations = rec.invariants.violations(&settings.invariants);
    if !violations.is_empty() {
        rec.success = false;
        rec.fail(FailureReason::SimFault, violations.join("; "));
    }
    result
}

/// Everything after the scene is built: observe, capture, segment, grasp, plan, execute, judge.
#[allow(clippy::too_many_arguments)]
fn observe_and_grasp(
    ex: &mut Executor,
    spec: &EpisodeSpec,
    scene: &Scene,
    target_part: usize,
    object: &ObjectSpec,
    settings: &EpisodeSettings,
    rec: &mut EpisodeRecord,
    t: Instant,
    leader: Option<&Leader>,
    chosen_out: &mut Option<ChosenGrasp>,
) -> Result<()> {
    let rig = ex.rig;
    let robot = &rig.robot;
    let motion = &settings.motion;
    ex.pause(motion.settle, |_| {})?;
    let observe_arm = robot.arm_q(&rig.observe_q);
    ex.phase = "observe";
    let open = robot.open_hand();
    ex.move_to(&observe_arm, Fingers::Hold(&open))?;
    ex.pause(motion.observe_pause, |_| {})?;
    rec.settle_ms = ms(t);

    // Perceive and plan here, or take the plan a leader episode made on another engine.
    let (object_at_capture, chosen) = match leader {
        None => match perceive_and_plan(ex, spec, scene, target_part, object, settings, rec)? {
            Some(found) => found,
            None => return Ok(()),
        },
        Some(leader) => {
            let object_at_capture = ex.engine.object_pose();
            leader.copy_perception(rec);
            rec.object_pose = Some(pose7(&object_at_capture));
            match leader.grasp {
                Some(g) => (object_at_capture, g.clone()),
                None => {
                    rec.fail(
                        leader.record.failure.unwrap_or(FailureReason::NoGrasp),
                        format!(
                            "no grasp plan from the {} episode ({})",
                            leader.record.engine,
                            leader.record.failure_detail.as_deref().unwrap_or("-")
                        ),
                    );
                    return Ok(());
                }
            }
        }
    };
    *chosen_out = Some(chosen.clone());
    let plan = &chosen.plan;
    // Execute: pregrasp, straight approach, close, lift, hold.
    let t = Instant::now();
    ex.phase = "pregrasp";
    let from = ex.hand_cmd.clone();
    ex.move_through(
        &plan.transit,
        &plan.pregrasp,
        Fingers::Ramp {
            from: &from,
            to: &plan.open_hand,
        },
    )?;
    let approach_len = motion.pregrasp_distance;
    ex.phase = "approach";
    ex.follow(
        &plan.approach,
        ex.tool_duration(approach_len),
        Fingers::Hold(&plan.open_hand),
        |_| {},
    )?;
    let push =
        (ex.engine.object_pose().translation.vector - object_at_capture.translation.vector).norm();
    rec.approach_contact_n = round6(ex.hand_contact_force());
    ex.phase = "close";
    match robot.dexterous() {
        None => ex.follow(
            &[ex.arm_cmd.clone(), ex.arm_cmd.clone()],
            motion.close_time,
            Fingers::Ramp {
                from: &plan.open_hand,
                to: &plan.closed_hand,
            },
            |_| {},
        )?,
        Some(hand) => ex.close_hand(hand, &plan.open_hand, &plan.closed_hand, motion.close_time)?,
    }
    ex.pause(motion.close_pause, |_| {})?;
    // Lift and slip are measured at the grasped point: the object point at the TCP (between the pads)
    // once the fingers have closed, followed through lift and hold. The object's origin would count a
    // pendulum swing about a firmly held bail (a basket hanging from its handle) as slip; a missed
    // grasp leaves the point on the table while the hand rises, which reads as slip and no rise.
    // A hand's TCP is its palm frame at the wrist, a hand's length from where it holds: its grasped
    // point is the centroid of its contacts once closed (the TCP when nothing touches).
    // Slip is the grasped point's displacement in the TCP frame, from `in_hand_start`: the origin for
    // a point at the TCP.
    let object_from_world = ex.engine.object_pose().inverse();
    let at_tcp = || {
        let point = Point3::from((object_from_world * ex.world_from_tcp()).translation.vector);
        (point, Vector3::zeros())
    };
    let (grasped_point, in_hand_start) = match robot.dexterous() {
        None => at_tcp(),
        Some(_) => {
            let contacts = ex.engine.robot_object_contacts();
            if contacts.is_empty() {
                at_tcp()
            } else {
                let sum: Vector3<f64> = contacts.iter().map(|c| c.point.coords).sum();
                let point = object_from_world * Point3::from(sum / contacts.len() as f64);
                let tcp_from_object = ex.world_from_tcp().inverse() * ex.engine.object_pose();
                (point, (tcp_from_object * point).coords)
            }
        }
    };
    ex.phase = "lift";
    let closed = ex.hand_cmd.clone();
    ex.follow(
        &plan.lift,
        ex.tool_duration(motion.lift_height),
        Fingers::Hold(&closed),
        |_| {},
    )?;
    let mut slip: f64 = 0.0;
    let mut contacts = Vec::new();
    let mut k = 0usize;
    let sample_every = 10;
    let sample_dt = sample_every as f64 * ex.engine.dt();
    let mut grip = Vec::new();
    let mut speed: Option<f64> = None;
    let mut last = in_hand_start;
    ex.phase = "hold";
    let traced = ex.trace.is_some();
    let mut timed_contacts = Vec::new();
    ex.pause(motion.hold, |e| {
        k += 1;
        if k.is_multiple_of(sample_every) {
            let now =
                (e.world_from_tcp().inverse() * e.engine.object_pose() * grasped_point).coords;
            let moved = (now - in_hand_start).norm();
            slip = slip.max(moved);
            // Speed relative to the hand while the object still counts as held: a real slip out
            // of the hand is scored `slipped`, not an invariant violation.
            if moved <= settings.score.max_hold_slip {
                let v = (now - last).norm() / sample_dt;
                speed = Some(speed.map_or(v, |s: f64| s.max(v)));
            }
            last = now;
            let sample = e.engine.robot_object_contacts();
            if let Some(g) = e.grip_forces(&sample) {
                grip.push(g);
            }
            if traced {
                let now = e.engine.time();
                timed_contacts.extend(sample.iter().map(|c| (now, *c)));
            }
            contacts.extend(sample);
        }
    })?;
    if let Some(tr) = &mut ex.trace {
        tr.contacts = timed_contacts;
    }
    ex.hold_grip = grip;
    ex.max_hold_relative_speed = speed;
    rec.execute_ms = ms(t);

    let object_end = ex.engine.object_pose();
    let trace = ExecutionTrace {
        rise_end: (object_end * grasped_point).z - (object_at_capture * grasped_point).z,
        clearance_end: ex.object_clearance(),
        hold_slip: slip,
        approach_push: push,
        hold_contacts: contacts,
    };
    let grip = match robot.dexterous() {
        None => GripRule::Fingers(&rig.finger_links),
        Some(hand) => GripRule::Opposition(hand),
    };
    let verdict = judge(&trace, target_part, grip, &settings.score);
    rec.lifted = verdict.lifted;
    rec.on_part = verdict.on_part;
    rec.success = verdict.failure.is_none();
    rec.object_rise_m = round6(trace.rise_end);
    rec.object_clearance_m = round6(trace.clearance_end);
    rec.hold_slip_m = round6(trace.hold_slip);
    rec.approach_push_m = round6(trace.approach_push);
    rec.hold_contacts_on_part = trace
        .hold_contacts
        .iter()
        .filter(|c| c.part == target_part)
        .count();
    rec.hold_contacts_off_part = trace.hold_contacts.len() - rec.hold_contacts_on_part;
    if let Some(reason) = verdict.failure {
        let detail = match reason {
            FailureReason::WrongPart => {
                // Each other part touched, with the robot links that touched it: which finger
                // strayed is what a failed grasp's reader looks for first.
                let mut touched: std::collections::BTreeMap<&str, std::collections::BTreeSet<&str>> =
                    Default::default();
                for c in trace.hold_contacts.iter().filter(|c| c.part != target_part) {
                    touched
                        .entry(object.parts[c.part].name.as_str())
                        .or_default()
                        .insert(robot.model.links[c.robot_link].name.as_str());
                }
                let parts: Vec<String> = touched
                    .into_iter()
                    .map(|(part, links)| {
                        format!(
                            "{part} ({})",
                            links.into_iter().collect::<Vec<_>>().join(", ")
                        )
                    })
                    .collect();
                format!("contacts on {}", parts.join(", "))
            }
            FailureReason::Collision => format!("approach pushed the object {:.1} mm", push * 1e3),
            _ => format!(
                "grasped point rose {:.1} mm, object {:.1} mm clear of the table, slipped {:.1} mm in hand",
                trace.rise_end * 1e3,
                trace.clearance_end * 1e3,
                trace.hold_slip * 1e3
            ),
        };
        rec.fail(reason, detail);
    }
    Ok(())
}

/// Capture, segment, propose and plan: the robot's perception and planning, which sees only the
/// depth cloud, the prompt and its own state. Returns the object's pose at capture (for scoring) and
/// the chosen grasp, or None after recording why there is none.
#[allow(clippy::too_many_arguments)]
fn perceive_and_plan(
    ex: &mut Executor,
    spec: &EpisodeSpec,
    scene: &Scene,
    target_part: usize,
    object: &ObjectSpec,
    settings: &EpisodeSettings,
    rec: &mut EpisodeRecord,
) -> Result<Option<(Iso, ChosenGrasp)>> {
    let rig = ex.rig;
    let robot = &rig.robot;
    let motion = &settings.motion;
    let layout = &scene.layout;
    let table_height = layout.table.top_height;
    // Capture: render with the true link poses; back-project with the camera pose the robot believes
    // (forward kinematics of its measured joints), as a real system would.
    let t = Instant::now();
    let sensor = spec.sensor.build(&robot.camera, &settings.sensor);
    let true_links = ex.engine.link_poses();
    let object_at_capture = ex.engine.object_pose();
    let geometry = SceneGeometry::new(scene, &object_at_capture, robot, &true_links);
    let (frame, labels, views) =
        sensor.capture_with_views(&geometry, &true_links[robot.camera_link], spec.seed);
    let believed_camera = robot.world_link_poses(&ex.engine.joint_positions())[robot.camera_link];
    let (cloud, truth) = back_project(
        &frame,
        &labels,
        &believed_camera,
        table_height,
        layout.workspace.center_xy,
        &settings.cloud,
    );
    rec.cloud_points = cloud.len();
    rec.true_part_points = truth
        .part_of_point
        .iter()
        .filter(|p| **p == Some(target_part as u16))
        .count();
    rec.object_pose = Some(pose7(&object_at_capture));
    rec.capture_ms = ms(t);
    if let Some(dir) = &settings.capture_dir {
        crate::sensor::export::CaptureFiles {
            frame: &frame,
            rig: sensor.rig(),
            views: &views,
            cloud: &cloud,
            truth: &truth,
            world_from_camera: &believed_camera,
        }
        .write(&dir.join(&spec.episode_id))?;
    }
    if settings.stop_after_capture {
        return Ok(None);
    }

    // Segment.
    let t = Instant::now();
    let mask = Prompt::parse(&spec.prompt).and_then(|prompt| match spec.segmenter {
        SegmenterKind::Oracle => OracleSegmenter::new(object, &truth).segment(&cloud, &prompt),
        kind => settings.models.get(kind)?.segment(&cloud, &prompt),
    });
    rec.segment_ms = ms(t);
    if let Some(tr) = &mut ex.trace {
        tr.capture = Some(CaptureTrace {
            time: ex.engine.time(),
            world_from_camera: believed_camera,
            intrinsics: frame.intrinsics,
            depth: frame.depth.clone(),
            cloud: cloud.points.clone(),
            mask: mask.as_ref().map(|m| m.mask.clone()).unwrap_or_default(),
            truth: truth
                .part_of_point
                .iter()
                .map(|p| *p == Some(target_part as u16))
                .collect(),
        });
    }
    let mask = match mask {
        Ok(m) => m,
        Err(e) => {
            rec.fail(FailureReason::SegmenterFault, e.to_string());
            return Ok(None);
        }
    };
    if mask.mask.len() != cloud.len() {
        rec.fail(
            FailureReason::SegmenterFault,
            format!(
                "mask has {} entries for {} points",
                mask.mask.len(),
                cloud.len()
            ),
        );
        return Ok(None);
    }
    rec.mask_points = mask.count();
    rec.seg_iou = segmentation_iou(&mask, &truth, target_part);
    if rec.mask_points < settings.grasp.min_points_between {
        rec.fail(
            FailureReason::NoPartPoints,
            format!("mask holds {} points", rec.mask_points),
        );
        return Ok(None);
    }

    // Propose grasps.
    let t = Instant::now();
    let generator: Box<dyn GraspGenerator> = match &rig.hand {
        HandGeometry::ParallelJaw(g) => {
            Box::new(AntipodalGenerator::new(g.clone(), settings.grasp.clone()))
        }
        HandGeometry::Dexterous(h) => Box::new(DexterousGenerator::new(
            h.as_ref().clone(),
            settings.dexterous.clone(),
        )),
    };
    let request = GraspRequest {
        view: Some(View {
            frame: &frame,
            world_from_camera: believed_camera,
        }),
        ..GraspRequest::seen_from(&cloud, &mask, &believed_camera, table_height, spec.seed)
    };
    let mut candidates = generator.generate(&request);
    rec.grasp_ms = ms(t);
    let current = robot.with_hand(&ex.arm_cmd, &ex.hand_cmd);
    // Plan: the first candidate, in rank order, with a reachable and table-free motion.
    let plan_first = |candidates: &[GraspCandidate], first_rank: usize| {
        let mut last = None;
        for (k, c) in candidates.iter().take(motion.max_candidates).enumerate() {
            let rank = first_rank + k;
            match plan_grasp(
                rig,
                c,
                &current,
                table_height,
                motion,
                spec.seed.wrapping_add(rank as u64 * 7919),
            ) {
                Ok(plan) => return Ok((rank, plan)),
                Err(e) => last = Some(e),
            }
        }
        Err(last)
    };
    let t = Instant::now();
    let mut planned = plan_first(&candidates, 0);
    rec.plan_ms = ms(t);
    if planned.is_err() {
        // None of them could be planned, or there were none: the generator's fallback pass tries hand
        // poses the first did not (ranks go on after the first pass's).
        let t = Instant::now();
        let fallback = generator.generate_fallback(&request);
        rec.grasp_ms += ms(t);
        if !fallback.is_empty() {
            let t = Instant::now();
            let tried = candidates.len();
            let second = plan_first(&fallback, tried);
            rec.plan_ms += ms(t);
            candidates.extend(fallback);
            // The fallback's outcome, unless it tried nothing (then the first pass's error stands).
            planned = match (second, planned) {
                (Err(None), first) => first,
                (second, _) => second,
            };
        }
    }
    rec.grasp_candidates = candidates.len();
    if let Some(tr) = &mut ex.trace {
        tr.candidates_time = ex.engine.time();
        tr.candidates = candidates
            .iter()
            .map(|c| GraspTrace {
                world_from_tcp: c.world_from_tcp,
                width: c.width,
                hand: c.hand.as_ref().map(|h| h.grasp.clone()),
            })
            .collect();
    }
    if candidates.is_empty() {
        rec.fail(
            FailureReason::NoGrasp,
            format!("no collision-free {} grasp on the mask", generator.name()),
        );
        return Ok(None);
    }
    let (rank, plan) = match planned {
        Ok(chosen) => chosen,
        Err(last) => {
            match last {
                Some(PlanError::Collision(d)) => rec.fail(FailureReason::Collision, d),
                Some(PlanError::Unreachable(d)) => rec.fail(FailureReason::Unreachable, d),
                None => rec.fail(FailureReason::Unreachable, "no candidate tried"),
            }
            return Ok(None);
        }
    };
    let candidate = &candidates[rank];
    rec.grasp_rank = Some(rank);
    if let Some(tr) = &mut ex.trace {
        tr.chosen = Some(rank);
    }
    rec.grasp_score = Some(candidate.score);
    rec.grasp_width = Some(plan.width);
    rec.grasp_preshape = candidate.hand.as_ref().map(|h| h.preshape.clone());
    rec.grasp_pose = Some(pose7(&candidate.world_from_tcp));
    Ok(Some((
        object_at_capture,
        ChosenGrasp {
            rank,
            candidate: candidate.clone(),
            plan,
        },
    )))
}

fn pose7(p: &Iso) -> [f64; 7] {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w].map(round6)
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}
