//! The executor: drives the engine along planned motions (minimum-jerk joint trajectories, finger
//! closing that stops on contact) and watches what physics does (penetration, tracking, grip force).

use super::*;

/// Drives the engine along planned motions and watches what physics does.
pub(super) struct Executor<'a> {
    pub(super) engine: Box<dyn PhysicsEngine>,
    pub(super) rig: &'a RobotRig,
    /// Last commanded arm configuration and hand (a full joint vector, arm entries unused).
    pub(super) arm_cmd: Vec<f64>,
    pub(super) hand_cmd: Vec<f64>,
    pub(super) max_penetration: f64,
    /// Where the deepest penetration happened: robot link, object part, phase.
    pub(super) deepest: Option<(usize, usize, Phase)>,
    /// The motion phase being executed (for diagnostics).
    pub(super) phase: Phase,
    pub(super) max_tracking_error: f64,
    /// Where the largest tracking error happened: arm joint (index into the arm's joints), phase,
    /// and, on the way to the grasp, the hand's contact force on the object then (N).
    pub(super) worst_tracking: Option<(usize, Phase, Option<f64>)>,
    /// Grip samples during the hold: (measured, commanded) squeeze force per finger (N).
    pub(super) hold_grip: Vec<(f64, f64)>,
    pub(super) max_hold_relative_speed: Option<f64>,
    /// The object and the table's top, to watch the object's lowest point against it.
    pub(super) object: &'a ObjectSpec,
    pub(super) table_height: f64,
    /// The table top's extent in x and y: (min, max) corners (m).
    pub(super) table_xy: ([f64; 2], [f64; 2]),
    /// Deepest the object's lowest point went below the table's top while over it (m).
    pub(super) max_table_sink: f64,
    pub(super) steps: usize,
    /// Filled only when the episode is recorded.
    pub(super) trace: Option<EpisodeTrace>,
}

#[derive(Clone, Copy)]
pub(super) enum Fingers<'h> {
    Hold(&'h [f64]),
    Ramp { from: &'h [f64], to: &'h [f64] },
}

impl Executor<'_> {
    pub(super) fn command(
        &mut self,
        arm_q: &[f64],
        arm_qd: &[f64],
        hand: &[f64],
        hand_rate: &[f64],
    ) {
        let robot = &self.rig.robot;
        let q = robot.with_hand(arm_q, hand);
        let qd = robot.with_hand(arm_qd, hand_rate);
        self.engine.set_joint_targets(&q, &qd);
        self.arm_cmd = arm_q.to_vec();
        self.hand_cmd = hand.to_vec();
    }

    pub(super) fn step(&mut self) -> Result<()> {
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
            // Below the top and over it is through the table; past its edge the object is falling to
            // the floor the scene does not model (knocked or flung off: a grasp failure, not physics
            // misbehaving).
            if self.over_table() {
                self.max_table_sink = self.max_table_sink.max(-self.object_clearance());
            }
            for c in self.engine.robot_object_contacts() {
                if c.depth > self.max_penetration {
                    self.max_penetration = c.depth;
                    self.deepest = Some((c.robot_link, c.part, self.phase));
                }
            }
        }
        if self.steps.is_multiple_of(5) {
            let q = self.rig.robot.arm_q(&self.engine.joint_positions());
            let mut worst = None;
            for (j, (m, c)) in q.iter().zip(&self.arm_cmd).enumerate() {
                if (m - c).abs() > self.max_tracking_error {
                    self.max_tracking_error = (m - c).abs();
                    worst = Some(j);
                }
            }
            if let Some(j) = worst {
                // On the way to the grasp the hand should touch nothing: what it presses then is
                // what the arm stalled against ([`PhysicsInvariants::stall`]).
                let pressing = matches!(self.phase, Phase::Pregrasp | Phase::Approach)
                    .then(|| self.hand_contact_force());
                self.worst_tracking = Some((j, self.phase, pressing));
            }
        }
        Ok(())
    }

    /// Normal force (N) of every robot–object contact over the last step, summed.
    pub(super) fn hand_contact_force(&self) -> f64 {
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
    pub(super) fn grip_forces(
        &self,
        contacts: &[crate::stage::physics::Contact],
    ) -> Option<(f64, f64)> {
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
    pub(super) fn follow(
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
    pub(super) fn close_hand(
        &mut self,
        hand: &crate::model::robot::DexterousHand,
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
        let joints: Vec<Vec<(&crate::model::robot::Joint, usize)>> = hand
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
        let along = |j: &crate::model::robot::Joint, d: usize, t: f64| {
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
            let efforts = self.engine.drive_efforts(robot, &cmd, &q);
            for (f, js) in joints.iter().enumerate() {
                stopped[f] |= js
                    .iter()
                    .any(|&(j, d)| efforts[d].abs() >= hand.stop_effort_fraction * j.effort);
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

    pub(super) fn pause(&mut self, duration: f64, each: impl FnMut(&Self)) -> Result<()> {
        let q = self.arm_cmd.clone();
        let w = self.hand_cmd.clone();
        self.follow(&[q.clone(), q], duration, Fingers::Hold(&w), each)
    }

    /// A joint-space move to `target`, timed so the peak joint speed stays under the limit.
    pub(super) fn move_to(&mut self, target: &[f64], fingers: Fingers) -> Result<()> {
        self.move_through(&[], target, fingers)
    }

    /// A joint-space move through `via` to `target`, timed so the peak joint speed stays under the
    /// limit.
    pub(super) fn move_through(
        &mut self,
        via: &[Vec<f64>],
        target: &[f64],
        fingers: Fingers,
    ) -> Result<()> {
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

    pub(super) fn tool_duration(&self, length: f64) -> f64 {
        (1.875 * length / self.rig.robot.control.tool_speed).max(0.6)
    }

    /// The invariants measured so far, naming the link, part and phase of the deepest penetration.
    pub(super) fn invariants(&self) -> PhysicsInvariants {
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
            worst_tracking_contact_n: self.worst_tracking.and_then(|(_, _, f)| f.map(round6)),
            worst_tracking: self.worst_tracking.map(|(j, phase, _)| {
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
    pub(super) fn object_clearance(&self) -> f64 {
        let world_from_object = self.engine.object_pose();
        world_from_object.translation.z + self.object.lowest_z(&world_from_object.rotation)
            - self.table_height
    }

    /// Whether the object's origin lies over the table top.
    fn over_table(&self) -> bool {
        let p = self.engine.object_pose().translation.vector;
        let (lo, hi) = self.table_xy;
        (lo[0]..=hi[0]).contains(&p.x) && (lo[1]..=hi[1]).contains(&p.y)
    }

    pub(super) fn world_from_tcp(&self) -> Iso {
        self.engine.link_poses()[self.rig.robot.tcp_link] * self.rig.robot.tip_from_tcp
    }
}
