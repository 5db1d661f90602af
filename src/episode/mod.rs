//! One trial, end to end: place the object → settle → move to the observation pose → capture depth →
//! segment → propose grasps → plan (IK for pregrasp, straight approach and lift) → execute in physics
//! (approach, close, lift, hold) → score. Data flows one way; ground truth reaches only the oracle and
//! scoring.

pub mod bounds;
mod execute;
mod perceive;
mod record;
pub mod trace;

use std::time::Instant;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::base::math::{min_jerk, rotation_from_zy, Iso};
use crate::model::robot::{InverseKinematics, Robot};
use crate::model::scene::{Layout, ObjectSpec, Scene};
use crate::stage::grasp::remote::{
    GraspKind, GripperDescription, RemoteGraspGenerator, RemoteGraspSettings,
};
use crate::stage::grasp::{
    AntipodalGenerator, AntipodalSettings, GraspCandidate, GraspGenerator, GraspRequest,
    GripperModel, View,
};
use crate::stage::grasp::{DexterousGenerator, DexterousSettings, HandModel};

fn is_default_remote_grasp(s: &RemoteGraspSettings) -> bool {
    *s == RemoteGraspSettings::default()
}
use crate::stage::physics::invariants::finger_squeeze;
use crate::stage::physics::{
    EngineKind, InvariantBounds, PhysicsEngine, PhysicsInvariants, PhysicsSettings,
};
pub use crate::stage::plan::MotionSettings;
use crate::stage::plan::{plan_grasp, GraspPlan, PlanError};
use crate::stage::score::{
    judge, segmentation_iou, ExecutionTrace, FailureReason, GripRule, ScoreSettings,
};
use crate::stage::segment::corrupt::{corrupt, Corruption, CorruptionSweep};
use crate::stage::segment::{
    resolve_part, OracleSegmenter, PartSegmenter, Prompt, PromptForm, SegmenterKind,
};
use crate::stage::sensor::{
    back_project, CloudSettings, SceneGeometry, SensorKind, SensorSettings,
};
use execute::{Executor, Fingers};
pub use perceive::{grasp_generator, gripper_description};
use perceive::{observe_and_grasp, Context};
pub use record::EpisodeRecord;
use record::{pose7, round6};
use trace::{CaptureTrace, EpisodeTrace, GraspTrace, Phase, TraceFrame};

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
    /// The corruption of the oracle's mask this episode runs under (`[settings.corruption]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub corruption: Option<Corruption>,
    /// The prompt names a part the object does not have (`absent = true`).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub absent_part: bool,
    /// The built-in grasp generator, or a server speaking the grasp protocol.
    #[serde(skip_serializing_if = "is_builtin")]
    pub grasp: GraspKind,
}

/// Serde's test for the default grasp generator (left out of specs and records).
pub fn is_builtin(kind: &GraspKind) -> bool {
    *kind == GraspKind::Builtin
}

/// All settings that shape an episode, with documented defaults.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeSettings {
    pub physics: PhysicsSettings,
    /// Parameters of the depth models (`[settings.sensor.analytic]`, `[settings.sensor.active_stereo]`).
    pub sensor: SensorSettings,
    pub cloud: CloudSettings,
    pub grasp: AntipodalSettings,
    /// The dexterous generator's settings (`[settings.dexterous]`), for robots with a hand.
    pub dexterous: DexterousSettings,
    pub score: ScoreSettings,
    pub motion: MotionSettings,
    /// Bounds of the per-episode physics invariants; crossing one scores the episode `sim_fault`.
    pub invariants: InvariantBounds,
    /// The HTTP segmenter's address and limits (`segmenter = "remote"`).
    pub remote_segmenter: crate::stage::segment::remote::RemoteSettings,
    /// The grasp server's address and limits (`grasp = "remote"`).
    #[serde(skip_serializing_if = "is_default_remote_grasp")]
    pub remote_grasp: RemoteGraspSettings,
    /// The oracle-mask corruptions a run sweeps (`[settings.corruption]`); none by default.
    #[serde(skip_serializing_if = "CorruptionSweep::is_empty")]
    pub corruption: CorruptionSweep,
}

impl EpisodeSettings {
    /// Every number against its range ([`bounds::SETTINGS_RULES`]), as for a scenario's
    /// `[settings.*]`; the error names the field (`physics.dt`).
    pub fn check(&self) -> Result<()> {
        let path = std::path::Path::new("EpisodeSettings");
        let doc = toml::Value::try_from(self).map_err(|e| crate::base::error::Error::Toml {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        crate::base::bounds::check_document(path, &doc, bounds::SETTINGS_RULES)
    }
}

/// What a run hands its episodes besides their configuration: the loaded models and where captures
/// go. Apart from [`EpisodeSettings`], which is configuration (read from a scenario, written to the
/// manifest, compared), because these are neither.
#[derive(Debug, Clone, Default)]
pub struct EpisodeResources {
    /// The learned segmenters the run loaded (set by [`crate::run::scenario::Scenario::load`]).
    pub models: crate::stage::segment::SegmenterModels,
    /// Where to write each episode's capture (depth PNG, PLY clouds, camera.json): `<dir>/<episode id>/`.
    /// Set from the command line, never from a scenario file.
    pub capture_dir: Option<std::path::PathBuf>,
    /// End the episode right after the capture (the `render` command).
    pub stop_after_capture: bool,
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
        let seed = robot.arm_q(&robot.home);
        let ik: std::sync::Arc<dyn InverseKinematics + Send + Sync> = robot.ik()?.into();
        let arm_q = ik.solve(
            &robot.model,
            &robot.arm,
            &base_from_observing_tcp(&robot, 0.0),
            &seed,
            0,
        )?;
        let observe_q = robot.with_hand(&arm_q, &robot.open_hand());
        let (hand, finger_links) = match robot.dexterous() {
            None => (
                HandGeometry::ParallelJaw(GripperModel::from_robot(&robot).ok_or_else(|| {
                    crate::base::error::Error::Kinematics {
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

impl RobotRig {
    /// The arm's joints at the observation pose backed off `extra` (m) along the camera's view axis
    /// (same target, same tilt), by IK from the arm joints `seed`.
    pub fn observe_arm_backed_off(&self, extra: f64, seed: &[f64]) -> Result<Vec<f64>> {
        let robot = &self.robot;
        let target = base_from_observing_tcp(robot, extra);
        self.ik.solve(&robot.model, &robot.arm, &target, seed, 0)
    }
}

/// base_from_tcp with the camera at the robot's observation pose, `extra` (m) farther back along its
/// view axis.
fn base_from_observing_tcp(robot: &Robot, extra: f64) -> Iso {
    let o = robot.observe;
    let base = robot.world_from_base;
    let target = base * Point3::from(o.target);
    let view = base.rotation * Vector3::new(o.tilt.sin(), 0.0, -o.tilt.cos());
    let camera_rot = rotation_from_zy(&view, &(base.rotation * -Vector3::x()));
    let world_from_camera = Iso::from_parts(
        (target - view * (o.distance + extra)).coords.into(),
        camera_rot,
    );
    let world_from_tcp = world_from_camera * robot.tcp_from_camera().inverse();
    base.inverse() * world_from_tcp
}

/// Why an episode ends before its verdict.
#[derive(Debug)]
pub enum Stop {
    /// The episode ends with this failure (a grasp failure, `segmenter_fault`) and its detail.
    Failed(FailureReason, String),
    /// The episode was asked to end here (`render` stops after the capture).
    Finished,
    /// Something went wrong: physics misbehaving is scored `sim_fault`; any other error stops the run.
    Error(Error),
}

impl From<Error> for Stop {
    fn from(e: Error) -> Self {
        Stop::Error(e)
    }
}

/// What a step of the episode returns: its result, or why the episode stops there.
pub type StageResult<T> = std::result::Result<T, Stop>;

fn ms(t: Instant) -> f64 {
    (t.elapsed().as_secs_f64() * 1e3 * 1000.0).round() / 1000.0
}

/// One episode to run: its spec and everything it runs in.
#[derive(Clone, Copy)]
pub struct Episode<'a> {
    pub spec: &'a EpisodeSpec,
    pub rig: &'a RobotRig,
    pub layout: &'a Layout,
    pub object: &'a ObjectSpec,
    pub settings: &'a EpisodeSettings,
    pub resources: &'a EpisodeResources,
}

impl Episode<'_> {
    /// Runs the episode. Never panics on bad input. Every way the episode can end is a verdict in the
    /// record (physics misbehaving is `sim_fault`); an `Err` is a fault of the run, not of the
    /// episode — a capture that cannot be written — and is never scored.
    pub fn run(&self) -> Result<EpisodeRecord> {
        Ok(self.run_following(false, None)?.record)
    }

    /// Runs the episode; with `traced`, also collects its [`EpisodeTrace`] (for a recording; tracing
    /// only reads state, so the record is the same either way); with a `leader`, skips perception and
    /// planning and executes the leader's plan.
    pub fn run_following(&self, traced: bool, leader: Option<&Leader>) -> Result<EpisodeOutput> {
        // Settings from a scenario file were checked at load; these may have been built in code.
        self.settings.check()?;
        let start = Instant::now();
        let mut rec = EpisodeRecord::new(self.spec);
        let mut trace = traced.then(EpisodeTrace::default);
        let mut grasp = None;
        let sim_time = match self.run_stages(&mut rec, &mut trace, leader, &mut grasp) {
            Ok(sim_time) => sim_time,
            // Only physics misbehaving is the episode's verdict; anything else stops the run.
            Err((e, _)) if !e.is_physics_fault() => return Err(e),
            Err((e, sim_time)) => {
                rec.fail(FailureReason::SimFault, e.to_string());
                sim_time
            }
        };
        rec.sim_time_s = (sim_time * 1e6).round() / 1e6;
        rec.total_ms = ms(start);
        Ok(EpisodeOutput {
            record: rec,
            trace,
            grasp,
        })
    }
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

impl Episode<'_> {
    /// The stages in order; the simulated time reached, with the error when one stopped the episode.
    fn run_stages(
        &self,
        rec: &mut EpisodeRecord,
        trace: &mut Option<EpisodeTrace>,
        leader: Option<&Leader>,
        chosen: &mut Option<ChosenGrasp>,
    ) -> std::result::Result<f64, (Error, f64)> {
        let Episode {
            spec,
            rig,
            layout,
            object,
            settings,
            resources,
        } = *self;
        let robot = &rig.robot;
        let target_part = resolve_part(object, &spec.part);
        // A scenario checks this at load; a spec built in code is a run error, never a verdict.
        if target_part.is_some() == spec.absent_part {
            let message = match target_part {
                Some(p) => format!(
                    "is marked absent, but the {} has it ({})",
                    object.name, object.parts[p].name
                ),
                None => format!(
                    "names part `{}`, which the {} does not have",
                    spec.part, object.name
                ),
            };
            let prompt = spec.prompt.clone();
            return Err((Error::Prompt { prompt, message }, 0.0));
        }
        let scene = Scene::place(layout, object, spec.placement_seed);

        // Settle, then move to the observation pose.
        let t = Instant::now();
        let engine = spec
            .engine
            .build(&scene, robot, &robot.home, &settings.physics)
            .map_err(|e| (e, 0.0))?;
        let mut ex = Executor {
            engine,
            rig,
            arm_cmd: robot.arm_q(&robot.home),
            hand_cmd: robot.open_hand(),
            max_penetration: 0.0,
            deepest: None,
            phase: Phase::Settle,
            max_tracking_error: 0.0,
            worst_tracking: None,
            hold_grip: Vec::new(),
            max_hold_relative_speed: None,
            object,
            table_height: layout.table.top_height,
            table_xy: layout.table.extent_xy(),
            max_table_sink: 0.0,
            steps: 0,
            trace: trace.take(),
        };
        let cx = Context {
            spec,
            scene: &scene,
            target_part,
            object,
            settings,
            resources,
        };
        // A stop with a verdict is recorded before the invariants are checked: crossing a physics bound
        // overrides any verdict with `sim_fault`.
        let result = match observe_and_grasp(&mut ex, &cx, rec, t, leader, chosen) {
            Ok(()) | Err(Stop::Finished) => Ok(()),
            Err(Stop::Failed(reason, detail)) => {
                rec.fail(reason, detail);
                Ok(())
            }
            Err(Stop::Error(e)) => Err(e),
        };
        *trace = ex.trace.take();
        let sim_time = ex.engine.time();
        rec.invariants = ex.invariants();
        let violations = rec.invariants.violations(&settings.invariants);
        if !violations.is_empty() {
            rec.success = false;
            rec.fail(FailureReason::SimFault, violations.join("; "));
        } else if let Some(stall) = rec.invariants.stall(&settings.invariants) {
            rec.success = false;
            rec.fail(FailureReason::Collision, stall);
        }
        result.map(|()| sim_time).map_err(|e| (e, sim_time))
    }
}
