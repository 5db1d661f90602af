//! The episode after its scene is built: observe, capture, segment, propose, plan, execute, judge.
//! Perception and planning see only the depth cloud, the prompt and the robot's state; each step
//! returns its result or a [`Stop`] saying why the episode ends there.

use super::*;
use crate::model::contact::Contact;
use crate::model::observation::{DepthFrame, GroundTruth, PartMask, PointCloud};
use crate::stage::sensor::coverage::{coverage, CoverageRule, ABOVE_TABLE};

/// What every step of one episode reads: the episode, its scene, the target part, the settings.
pub(super) struct Context<'a> {
    pub(super) spec: &'a EpisodeSpec,
    pub(super) scene: &'a Scene,
    /// `None`: the prompt names a part the object does not have (an absent-part episode).
    pub(super) target_part: Option<usize>,
    pub(super) object: &'a ObjectSpec,
    pub(super) settings: &'a EpisodeSettings,
    pub(super) resources: &'a EpisodeResources,
}

/// Everything after the scene is built: observe, perceive and plan (or take a leader's plan),
/// execute, judge. `t` is when settling began (for `settle_ms`).
pub(super) fn observe_and_grasp(
    ex: &mut Executor,
    cx: &Context,
    rec: &mut EpisodeRecord,
    t: Instant,
    leader: Option<&Leader>,
    chosen_out: &mut Option<ChosenGrasp>,
) -> StageResult<()> {
    observe(ex, cx.settings)?;
    rec.settle_ms = ms(t);
    let (object_at_capture, chosen) = match leader {
        None => match perceive_and_plan(ex, cx, rec) {
            // An absent part's right answer: too little mask to grasp, so no grasp is tried.
            Err(Stop::Failed(FailureReason::NoPartPoints, _)) if cx.target_part.is_none() => {
                rec.success = true;
                return Ok(());
            }
            planned => planned?,
        },
        Some(leader) => follow(ex, leader, rec)?,
    };
    *chosen_out = Some(chosen.clone());
    let t = Instant::now();
    let trace = execute(ex, cx.settings, &chosen.plan, &object_at_capture, rec)?;
    rec.execute_ms = ms(t);
    judge_episode(ex.rig, cx, &trace, rec);
    Ok(())
}

/// Settle, then move to the observation pose and let the arm come to rest.
fn observe(ex: &mut Executor, settings: &EpisodeSettings) -> Result<()> {
    let robot = &ex.rig.robot;
    let motion = &settings.motion;
    ex.pause(motion.settle, |_| {})?;
    let observe_arm = robot.arm_q(&ex.rig.observe_q);
    let open = robot.open_hand();
    ex.phase = Phase::Observe;
    ex.move_to(&observe_arm, Fingers::Hold(&open))?;
    ex.pause(motion.observe_pause, |_| {})
}

/// A follower's plan: the leader's (the same scene on another engine), with its perception numbers.
fn follow(
    ex: &mut Executor,
    leader: &Leader,
    rec: &mut EpisodeRecord,
) -> StageResult<(Iso, ChosenGrasp)> {
    let object_at_capture = ex.engine.object_pose();
    leader.copy_perception(rec);
    rec.object_pose = Some(pose7(&object_at_capture));
    match leader.grasp {
        Some(g) => Ok((object_at_capture, g.clone())),
        None => Err(Stop::Failed(
            leader.record.failure.unwrap_or(FailureReason::NoGrasp),
            format!(
                "no grasp plan from the {} episode ({})",
                leader.record.engine,
                leader.record.failure_detail.as_deref().unwrap_or("-")
            ),
        )),
    }
}

/// Pregrasp, straight approach, close, lift, hold; what the hold measured, for the verdict.
fn execute(
    ex: &mut Executor,
    settings: &EpisodeSettings,
    plan: &GraspPlan,
    object_at_capture: &Iso,
    rec: &mut EpisodeRecord,
) -> Result<ExecutionTrace> {
    let motion = &settings.motion;
    ex.phase = Phase::Pregrasp;
    let from = ex.hand_cmd.clone();
    ex.move_through(
        &plan.transit,
        &plan.pregrasp,
        Fingers::Ramp {
            from: &from,
            to: &plan.open_hand,
        },
    )?;
    ex.phase = Phase::Approach;
    ex.follow(
        &plan.approach,
        ex.tool_duration(motion.pregrasp_distance),
        Fingers::Hold(&plan.open_hand),
        |_| {},
    )?;
    let push =
        (ex.engine.object_pose().translation.vector - object_at_capture.translation.vector).norm();
    rec.approach_contact_n = round6(ex.hand_contact_force());
    close(ex, motion, plan)?;
    let (grasped_point, in_hand_start) = grasped_point(ex);
    ex.phase = Phase::Lift;
    let closed = ex.hand_cmd.clone();
    ex.follow(
        &plan.lift,
        ex.tool_duration(motion.lift_height),
        Fingers::Hold(&closed),
        |_| {},
    )?;
    let (slip, contacts) = hold(ex, settings, &grasped_point, in_hand_start)?;
    let object_end = ex.engine.object_pose();
    Ok(ExecutionTrace {
        rise_end: (object_end * grasped_point).z - (object_at_capture * grasped_point).z,
        clearance_end: ex.object_clearance(),
        hold_slip: slip,
        approach_push: push,
        hold_contacts: contacts,
    })
}

/// Close the gripper along its ramp, or the hand finger by finger, then pause.
fn close(ex: &mut Executor, motion: &MotionSettings, plan: &GraspPlan) -> Result<()> {
    ex.phase = Phase::Close;
    match ex.rig.robot.dexterous() {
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
    ex.pause(motion.close_pause, |_| {})
}

/// Where lift and slip are measured, in the object frame, and its start in the TCP frame.
///
/// Lift and slip are measured at the grasped point: the object point at the TCP (between the pads)
/// once the fingers have closed, followed through lift and hold. The object's origin would count a
/// pendulum swing about a firmly held bail (a basket hanging from its handle) as slip; a missed
/// grasp leaves the point on the table while the hand rises, which reads as slip and no rise.
/// A hand's TCP is its palm frame at the wrist, a hand's length from where it holds: its grasped
/// point is the centroid of its contacts once closed (the TCP when nothing touches).
/// Slip is the grasped point's displacement in the TCP frame, from `in_hand_start`: the origin for
/// a point at the TCP.
fn grasped_point(ex: &Executor) -> (Point3<f64>, Vector3<f64>) {
    let object_from_world = ex.engine.object_pose().inverse();
    let at_tcp = || {
        let point = Point3::from((object_from_world * ex.world_from_tcp()).translation.vector);
        (point, Vector3::zeros())
    };
    if ex.rig.robot.dexterous().is_none() {
        return at_tcp();
    }
    let contacts = ex.engine.robot_object_contacts();
    if contacts.is_empty() {
        return at_tcp();
    }
    let sum: Vector3<f64> = contacts.iter().map(|c| c.point.coords).sum();
    let point = object_from_world * Point3::from(sum / contacts.len() as f64);
    let tcp_from_object = ex.world_from_tcp().inverse() * ex.engine.object_pose();
    (point, (tcp_from_object * point).coords)
}

/// The hold: the largest slip of the grasped point in the hand and every contact, sampled every 10
/// steps; the grip forces and the hold speed go to the executor's invariants.
fn hold(
    ex: &mut Executor,
    settings: &EpisodeSettings,
    grasped_point: &Point3<f64>,
    in_hand_start: Vector3<f64>,
) -> Result<(f64, Vec<Contact>)> {
    let mut slip: f64 = 0.0;
    let mut contacts = Vec::new();
    let mut k = 0usize;
    let sample_every = 10;
    let sample_dt = sample_every as f64 * ex.engine.dt();
    let mut grip = Vec::new();
    let mut speed: Option<f64> = None;
    let mut last = in_hand_start;
    ex.phase = Phase::Hold;
    let traced = ex.trace.is_some();
    let mut timed_contacts = Vec::new();
    ex.pause(settings.motion.hold, |e| {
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
    Ok((slip, contacts))
}

/// An object whose lowest point ends this far below the table top (m) while no sink was measured over
/// the table has gone over its edge: the table slab is 4 cm thick.
const OFF_THE_TABLE: f64 = 0.05;

/// The verdict of what the hold measured, into the record.
fn judge_episode(rig: &RobotRig, cx: &Context, trace: &ExecutionTrace, rec: &mut EpisodeRecord) {
    let robot = &rig.robot;
    let grip = match robot.dexterous() {
        None => GripRule::Fingers(&rig.finger_links),
        Some(hand) => GripRule::Opposition(hand),
    };
    // An absent part has no index: every contact is off it, and any grasp of the object is false.
    let target = cx.target_part.unwrap_or(usize::MAX);
    let mut verdict = judge(trace, target, grip, &cx.settings.score);
    if cx.target_part.is_none() {
        verdict.failure = Some(FailureReason::FalseGrasp);
    }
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
        .filter(|c| Some(c.part) == cx.target_part)
        .count();
    rec.hold_contacts_off_part = trace.hold_contacts.len() - rec.hold_contacts_on_part;
    if let Some(reason) = verdict.failure {
        let detail = match reason {
            FailureReason::WrongPart => wrong_part_detail(robot, cx, trace),
            FailureReason::FalseGrasp => format!(
                "the {} has no {}, and the robot grasped it anyway ({}; grasped point rose {:.1} mm)",
                cx.object.name,
                cx.spec.part,
                if trace.hold_contacts.is_empty() {
                    "no contact at the end of the hold".to_string()
                } else {
                    wrong_part_detail(robot, cx, trace)
                },
                trace.rise_end * 1e3
            ),
            FailureReason::Collision => {
                format!("approach pushed the object {:.1} mm", trace.approach_push * 1e3)
            }
            // Far below the top without the sink invariant firing: it went over the edge.
            _ if trace.clearance_end < -OFF_THE_TABLE => format!(
                "the object fell off the table (its lowest point ends {:.2} m below the top)",
                -trace.clearance_end
            ),
            _ => format!(
                "grasped point rose {:.1} mm, object {:.1} mm clear of the table, slipped {:.1} mm in hand",
                trace.rise_end * 1e3,
                trace.clearance_end * 1e3,
                trace.hold_slip * 1e3
            ),
        };
        rec.fail(reason, detail);
    }
}

/// Each other part touched, with the robot links that touched it: which finger strayed is what a
/// failed grasp's reader looks for first.
fn wrong_part_detail(robot: &Robot, cx: &Context, trace: &ExecutionTrace) -> String {
    let mut touched: std::collections::BTreeMap<&str, std::collections::BTreeSet<&str>> =
        Default::default();
    for c in trace
        .hold_contacts
        .iter()
        .filter(|c| Some(c.part) != cx.target_part)
    {
        touched
            .entry(cx.object.parts[c.part].name.as_str())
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

/// Whether a point's true part is the prompt's (never, for an absent part).
fn is_target(cx: &Context, part: Option<u16>) -> bool {
    cx.target_part.is_some_and(|t| part == Some(t as u16))
}

/// What the camera captured, in the forms the next steps need.
struct Capture {
    frame: DepthFrame,
    cloud: PointCloud,
    truth: GroundTruth,
    /// The camera pose the robot believes (forward kinematics of its measured joints).
    believed_camera: Iso,
    object_at_capture: Iso,
}

/// Capture, segment, propose and plan: the robot's perception and planning, which sees only the
/// depth cloud, the prompt and its own state. Returns the object's pose at capture (for scoring) and
/// the chosen grasp.
fn perceive_and_plan(
    ex: &mut Executor,
    cx: &Context,
    rec: &mut EpisodeRecord,
) -> StageResult<(Iso, ChosenGrasp)> {
    let (capture, mask) = observe_part(ex, cx, rec)?;
    let chosen = propose_and_plan(ex, cx, &capture, &mask, rec)?;
    Ok((capture.object_at_capture, chosen))
}

/// Capture and segment, looking again from farther back along the view axis when the capture misses
/// part of the object: at once when it shows the rim of something nearer than the camera's min-Z;
/// when the object runs out of the view, only if the part was not found in it (what the camera
/// missed may be no part of the prompt's). At most `observe_max_backoffs` times, and only as far as
/// the arm reaches. Decided from the depth image, the segmenter's mask, the believed camera pose,
/// the camera's datasheet min-Z and the table: what the robot has.
fn observe_part(
    ex: &mut Executor,
    cx: &Context,
    rec: &mut EpisodeRecord,
) -> StageResult<(Capture, PartMask)> {
    let motion = &cx.settings.motion;
    let layout = &cx.scene.layout;
    let rule = CoverageRule {
        min_z: ex.rig.robot.camera.rig().min_z(),
        band: motion.observe_rim_band,
        table_height: layout.table.top_height,
        min_height: ABOVE_TABLE,
        workspace_center: layout.workspace.center_xy,
        workspace_radius: cx.settings.cloud.crop_radius,
    };
    loop {
        let capture = capture(ex, cx, rec)?;
        let seen = coverage(&capture.frame, &capture.believed_camera, &rule);
        rec.near_rim_pixels = seen.near_rim;
        rec.edge_cut_pixels = seen.cut_at_edge;
        let may_back_off = rec.observe_backoffs < motion.observe_max_backoffs;
        if seen.near_rim >= motion.observe_rim_pixels && may_back_off && back_off(ex, cx, rec)? {
            continue;
        }
        if cx.resources.stop_after_capture {
            return Err(Stop::Finished);
        }
        let mask = segment(ex, cx, &capture, rec);
        let unseen = matches!(mask, Err(Stop::Failed(FailureReason::NoPartPoints, _)));
        if unseen
            && seen.cut_at_edge >= motion.observe_edge_pixels
            && may_back_off
            && back_off(ex, cx, rec)?
        {
            continue;
        }
        return mask.map(|m| (capture, m));
    }
}

/// Moves the camera `observe_backoff` farther back along its view axis than the last view and lets
/// the arm come to rest; false (not moving) when the arm does not reach that far.
fn back_off(ex: &mut Executor, cx: &Context, rec: &mut EpisodeRecord) -> Result<bool> {
    let motion = &cx.settings.motion;
    let extra = motion.observe_backoff * (rec.observe_backoffs + 1) as f64;
    let seed = ex.arm_cmd.clone();
    let Ok(arm) = ex.rig.observe_arm_backed_off(extra, &seed) else {
        return Ok(false);
    };
    let open = ex.rig.robot.open_hand();
    ex.phase = Phase::Observe;
    ex.move_to(&arm, Fingers::Hold(&open))?;
    ex.pause(motion.observe_pause, |_| {})?;
    rec.observe_backoffs += 1;
    Ok(true)
}

/// Render with the true link poses; back-project with the camera pose the robot believes, as a real
/// system would. Writes the capture's files when the run asks for them.
fn capture(ex: &Executor, cx: &Context, rec: &mut EpisodeRecord) -> Result<Capture> {
    let robot = &ex.rig.robot;
    let layout = &cx.scene.layout;
    let t = Instant::now();
    let sensor = cx.spec.sensor.build(&robot.camera, &cx.settings.sensor);
    let true_links = ex.engine.link_poses();
    let object_at_capture = ex.engine.object_pose();
    let geometry = SceneGeometry::new(cx.scene, &object_at_capture, robot, &true_links);
    let (frame, labels, views) =
        sensor.capture_with_views(&geometry, &true_links[robot.camera_link], cx.spec.seed);
    let believed_camera = robot.world_link_poses(&ex.engine.joint_positions())[robot.camera_link];
    let (cloud, truth) = back_project(
        &frame,
        &labels,
        &believed_camera,
        layout.table.top_height,
        layout.workspace.center_xy,
        &cx.settings.cloud,
    );
    rec.cloud_points = cloud.len();
    rec.true_part_points = truth
        .part_of_point
        .iter()
        .filter(|p| is_target(cx, **p))
        .count();
    rec.object_pose = Some(pose7(&object_at_capture));
    rec.capture_ms += ms(t);
    if let Some(dir) = &cx.resources.capture_dir {
        crate::stage::sensor::export::CaptureFiles {
            frame: &frame,
            rig: sensor.rig(),
            views: &views,
            cloud: &cloud,
            truth: &truth,
            world_from_camera: &believed_camera,
        }
        .write(&dir.join(&cx.spec.episode_id))?;
    }
    Ok(Capture {
        frame,
        cloud,
        truth,
        believed_camera,
        object_at_capture,
    })
}

/// The segmenter's mask of the prompt's part; a segmenter that fails or answers for the wrong number
/// of points is `segmenter_fault`, a mask too small to grasp `no_part_points`.
fn segment(
    ex: &mut Executor,
    cx: &Context,
    capture: &Capture,
    rec: &mut EpisodeRecord,
) -> StageResult<PartMask> {
    let Capture { cloud, truth, .. } = capture;
    let t = Instant::now();
    let mask = Prompt::parse(&cx.spec.prompt).and_then(|prompt| match cx.spec.segmenter {
        SegmenterKind::Oracle => OracleSegmenter::new(cx.object, truth).segment(cloud, &prompt),
        kind => cx.resources.models.get(kind)?.segment(cloud, &prompt),
    });
    let mask = match (&cx.spec.corruption, cx.spec.segmenter, cx.target_part) {
        (Some(c), SegmenterKind::Oracle, Some(target)) => mask.map(|m| {
            let out = corrupt(&m, cloud, truth, target as u16, c);
            rec.corruption_part = out
                .other_part
                .and_then(|p| cx.object.parts.get(p as usize))
                .map(|p| p.name.clone());
            out.mask
        }),
        _ => mask,
    };
    rec.segment_ms += ms(t);
    if let Some(tr) = &mut ex.trace {
        tr.capture = Some(CaptureTrace {
            time: ex.engine.time(),
            world_from_camera: capture.believed_camera,
            intrinsics: capture.frame.intrinsics,
            depth: capture.frame.depth.clone(),
            cloud: cloud.points.clone(),
            mask: mask.as_ref().map(|m| m.mask.clone()).unwrap_or_default(),
            truth: truth
                .part_of_point
                .iter()
                .map(|p| is_target(cx, *p))
                .collect(),
        });
    }
    let mask = mask.map_err(|e| Stop::Failed(FailureReason::SegmenterFault, e.to_string()))?;
    if mask.mask.len() != cloud.len() {
        return Err(Stop::Failed(
            FailureReason::SegmenterFault,
            format!(
                "mask has {} entries for {} points",
                mask.mask.len(),
                cloud.len()
            ),
        ));
    }
    rec.mask_points = mask.count();
    // An absent part has no IoU: its right mask is empty (the report counts those apart).
    rec.seg_iou = cx
        .target_part
        .and_then(|t| segmentation_iou(&mask, truth, t));
    if rec.mask_points < cx.settings.grasp.min_points_between {
        return Err(Stop::Failed(
            FailureReason::NoPartPoints,
            format!("mask holds {} points", rec.mask_points),
        ));
    }
    Ok(mask)
}

/// Propose grasps on the mask and plan the first one, in rank order, with a reachable and table-free
/// motion; when none plans (or there are none), the generator's fallback pass.
fn propose_and_plan(
    ex: &mut Executor,
    cx: &Context,
    capture: &Capture,
    mask: &PartMask,
    rec: &mut EpisodeRecord,
) -> StageResult<ChosenGrasp> {
    let rig = ex.rig;
    let t = Instant::now();
    let generator = episode_generator(rig, cx);
    let request = GraspRequest {
        view: Some(View {
            frame: &capture.frame,
            world_from_camera: capture.believed_camera,
        }),
        ..GraspRequest::seen_from(
            &capture.cloud,
            mask,
            &capture.believed_camera,
            cx.scene.layout.table.top_height,
            cx.spec.seed,
        )
    };
    // A generator that cannot answer (a remote server down) is a run error, never a grasp failure.
    let mut candidates = generator.generate(&request).map_err(Stop::Error)?;
    rec.grasp_ms = ms(t);
    let current = rig.robot.with_hand(&ex.arm_cmd, &ex.hand_cmd);
    let t = Instant::now();
    let mut planned = plan_first(rig, cx, &current, &candidates, 0);
    rec.plan_ms = ms(t);
    if planned.is_err() {
        // None of them could be planned, or there were none: the generator's fallback pass tries hand
        // poses the first did not (ranks go on after the first pass's).
        let t = Instant::now();
        let fallback = generator.generate_fallback(&request).map_err(Stop::Error)?;
        rec.grasp_ms += ms(t);
        if !fallback.is_empty() {
            let t = Instant::now();
            let second = plan_first(rig, cx, &current, &fallback, candidates.len());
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
        return Err(Stop::Failed(
            FailureReason::NoGrasp,
            format!("no collision-free {} grasp on the mask", generator.name()),
        ));
    }
    let (rank, plan) = planned.map_err(|last| match last {
        Some(PlanError::Collision(d)) => Stop::Failed(FailureReason::Collision, d),
        Some(PlanError::Unreachable(d)) => Stop::Failed(FailureReason::Unreachable, d),
        None => Stop::Failed(FailureReason::Unreachable, "no candidate tried".into()),
    })?;
    let candidate = &candidates[rank];
    rec.grasp_rank = Some(rank);
    if let Some(tr) = &mut ex.trace {
        tr.chosen = Some(rank);
    }
    rec.grasp_score = Some(candidate.score);
    rec.grasp_width = Some(plan.width);
    rec.grasp_preshape = candidate.hand.as_ref().map(|h| h.preshape.clone());
    rec.grasp_pose = Some(pose7(&candidate.world_from_tcp));
    Ok(ChosenGrasp {
        rank,
        candidate: candidate.clone(),
        plan,
    })
}

/// The episode's grasp generator: the robot's built-in one, or the grasp server's client.
fn episode_generator(rig: &RobotRig, cx: &Context) -> Box<dyn GraspGenerator> {
    match cx.spec.grasp {
        GraspKind::Builtin => grasp_generator(rig, cx.settings),
        GraspKind::Remote => Box::new(RemoteGraspGenerator::new(
            &cx.settings.remote_grasp,
            &rig.robot.name,
            gripper_description(rig),
        )),
    }
}

/// The robot's gripper as the grasp protocol describes it.
pub fn gripper_description(rig: &RobotRig) -> GripperDescription {
    match &rig.hand {
        HandGeometry::ParallelJaw(g) => GripperDescription::ParallelJaw {
            max_width: g.max_width,
        },
        HandGeometry::Dexterous(h) => {
            let model = &rig.robot.model;
            let mut joint_names = vec![String::new(); model.dof_count];
            for j in &model.joints {
                if let Some(d) = j.dof {
                    joint_names[d] = j.name.clone();
                }
            }
            GripperDescription::Dexterous {
                joint_names,
                preshapes: h.hand.preshapes.iter().map(|p| p.name.clone()).collect(),
            }
        }
    }
}

/// The robot's built-in grasp generator: antipodal for a parallel jaw, dexterous for a hand.
pub fn grasp_generator(rig: &RobotRig, settings: &EpisodeSettings) -> Box<dyn GraspGenerator> {
    match &rig.hand {
        HandGeometry::ParallelJaw(g) => {
            Box::new(AntipodalGenerator::new(g.clone(), settings.grasp.clone()))
        }
        HandGeometry::Dexterous(h) => Box::new(DexterousGenerator::new(
            h.as_ref().clone(),
            settings.dexterous.clone(),
        )),
    }
}

/// The first of `candidates` (ranks from `first_rank`) whose motion plans, or the last planning error
/// (None when none was tried).
fn plan_first(
    rig: &RobotRig,
    cx: &Context,
    current: &[f64],
    candidates: &[GraspCandidate],
    first_rank: usize,
) -> std::result::Result<(usize, GraspPlan), Option<PlanError>> {
    let motion = &cx.settings.motion;
    let mut last = None;
    for (k, c) in candidates.iter().take(motion.max_candidates).enumerate() {
        let rank = first_rank + k;
        match plan_grasp(
            &rig.robot,
            rig.ik.as_ref(),
            c,
            current,
            cx.scene.layout.table.top_height,
            motion,
            cx.spec.seed.wrapping_add(rank as u64 * 7919),
        ) {
            Ok(plan) => return Ok((rank, plan)),
            Err(e) => last = Some(e),
        }
    }
    Err(last)
}
