//! Motion planning for a chosen grasp: IK for the pregrasp (trying the solver's other branches when the
//! nearest collides), the straight approach and lift as IK waypoint lines, a via point when the move to
//! the pregrasp would sweep through the table, and a table-clearance check of all of it.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::base::math::{to_pose, Iso};
use crate::model::grasp::GraspCandidate;
use crate::model::robot::{InverseKinematics, Robot};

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
    /// The observation backs off along the camera's view axis, by `observe_backoff` (m) at a time and
    /// at most `observe_max_backoffs` times, while its capture shows at least `observe_rim_pixels`
    /// measured pixels within `observe_rim_band` (m) beyond the camera's min-Z beside unmeasured ones
    /// (the rim of a surface nearer than the camera measures), or, when the segmenter found no part
    /// in it, at least `observe_edge_pixels` object pixels at the edge of the view (the top of a
    /// 32 cm bottle leaving the image). See `stage::sensor::coverage`.
    pub observe_rim_band: f64,
    pub observe_rim_pixels: usize,
    pub observe_edge_pixels: usize,
    pub observe_backoff: f64,
    pub observe_max_backoffs: usize,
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
            observe_rim_band: 0.02,
            observe_rim_pixels: 40,
            observe_edge_pixels: 40,
            observe_backoff: 0.1,
            observe_max_backoffs: 3,
        }
    }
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

/// Why no plan was found.
#[derive(Debug)]
pub enum PlanError {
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

#[allow(clippy::too_many_arguments)]
pub fn plan_grasp(
    robot: &Robot,
    ik: &dyn InverseKinematics,
    candidate: &GraspCandidate,
    start_q: &[f64],
    table_height: f64,
    motion: &MotionSettings,
    rng: u64,
) -> std::result::Result<GraspPlan, PlanError> {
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
            let moves = Moves {
                pre: &pre,
                grasp: &grasp,
                lifted: &lifted,
            };
            let (transit, approach_q, lift_q) = match plan_moves(
                robot,
                ik,
                &seed,
                &pregrasp,
                &moves,
                &open_hand,
                table_height,
                motion,
                rng,
            ) {
                Ok(m) => m,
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

/// Arm configurations along a move.
type Waypoints = Vec<Vec<f64>>;

/// The tool poses of one grasp, in the base frame.
struct Moves<'a> {
    pre: &'a Iso,
    grasp: &'a Iso,
    lifted: &'a Iso,
}

/// From a pregrasp configuration: the straight approach and lift as IK waypoints, their table
/// clearance with the open hand, and the transit from `seed` to the pregrasp.
#[allow(clippy::too_many_arguments)]
fn plan_moves(
    robot: &Robot,
    ik: &dyn InverseKinematics,
    seed: &[f64],
    pregrasp: &[f64],
    moves: &Moves,
    open_hand: &[f64],
    table_height: f64,
    motion: &MotionSettings,
    rng: u64,
) -> std::result::Result<(Waypoints, Waypoints, Waypoints), PlanError> {
    let approach_q = line_ik(
        robot,
        ik,
        moves.pre,
        moves.grasp,
        pregrasp,
        motion.waypoint_spacing,
        rng + 1,
    )
    .map_err(|e| PlanError::Unreachable(format!("approach: {e}")))?;
    let grasp_q = approach_q
        .last()
        .cloned()
        .unwrap_or_else(|| pregrasp.to_vec());
    let lift_q = line_ik(
        robot,
        ik,
        moves.grasp,
        moves.lifted,
        &grasp_q,
        motion.waypoint_spacing,
        rng + 500,
    )
    .map_err(|e| PlanError::Unreachable(format!("lift: {e}")))?;
    let clearance = std::iter::once(pregrasp)
        .chain(approach_q.iter().map(Vec::as_slice))
        .chain(lift_q.iter().map(Vec::as_slice))
        .map(|q| table_clearance(robot, q, open_hand, table_height))
        .fold(f64::INFINITY, f64::min);
    if clearance < MIN_TABLE_CLEARANCE {
        return Err(PlanError::Collision(format!(
            "arm passes {:.1} mm from the table",
            clearance * 1e3
        )));
    }
    let transit = plan_transit(
        robot,
        ik,
        seed,
        pregrasp,
        moves.pre,
        [&robot.open_hand(), open_hand],
        table_height,
        motion,
        rng + 700,
    )?;
    Ok((transit, approach_q, lift_q))
}
