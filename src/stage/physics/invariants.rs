//! Physics invariants measured during every episode. A success-rate test cannot see a pad sunk 25 mm
//! into a handle or a grip at half the commanded force; these numbers can. An episode that crosses a
//! bound is scored `sim_fault` instead of success or failure, because its verdict is not trustworthy.

use serde::{Deserialize, Serialize};

use super::Contact;
use crate::base::math::Iso;
use crate::model::robot::Robot;

/// Squeeze force per finger (N): each finger's contact normal forces projected on its closing axis,
/// averaged over the fingers. `None` unless every finger touches the object. The validation scenes
/// and the per-episode grip invariant both measure the grip with this.
pub fn finger_squeeze(robot: &Robot, links: &[Iso], contacts: &[Contact], dt: f64) -> Option<f64> {
    let mut total = 0.0;
    let mut fingers = 0usize;
    for j in robot.finger_joints() {
        let world_axis = links[j.parent] * j.parent_from_joint * j.axis.into_inner();
        let mut touching = false;
        for c in contacts.iter().filter(|c| c.robot_link == j.child) {
            touching |= c.impulse > 0.0;
            total += c.impulse / dt * c.normal_into_object.dot(&world_axis).abs();
        }
        if !touching {
            return None;
        }
        fingers += 1;
    }
    (fingers > 0).then(|| total / fingers as f64)
}

/// Below this mean commanded grip force (N) the fingers are at their target and the grip-force ratio
/// is not checked: 1 N is under 1.5 % of the Franka's 70 N and far above a settled finger's
/// servo residual.
pub const MIN_GRIP_COMMAND_N: f64 = 1.0;

/// Hand–object contact force (N) above which an arm that falls behind its command is stalled against
/// the object, not a simulation misbehaving. The UR5e's wrist joints (28 N·m) stall once the hand
/// presses about 100 N; the stalled approaches on grasp20 pressed 124-180 N, and an approach that
/// arrives clear touches under 1 N (every grasp20 success on rapier's knife and spatula, decision
/// 0002; `approach_contact_n`).
pub const STALL_CONTACT_N: f64 = 50.0;

/// Bounds of the per-episode invariants. Defaults come from the validation scenes
/// (`partgrasp validate-physics`; table in docs/physics.md), with margin for contact on curved parts.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct InvariantBounds {
    /// Deepest robot–object penetration (m). Validation: < 1 mm under the full 70 N grip on a box
    /// face; thin curved handles pinched by a pad edge reach a little more, hence 3 mm. rapier's default
    /// contact softness sinks pads ~25 mm.
    pub max_penetration: f64,
    /// Mean grip normal force over the hold, as a fraction of the commanded force: [low, high].
    /// Validation: within 10 % on a box face; a curved part splits the force over tilted normals and
    /// friction carries some of it, hence the wide band. The soft default contacts gave ~0.5.
    pub grip_force_ratio: [f64; 2],
    /// Largest arm joint-tracking error anywhere in the episode (rad). Validation: see
    /// `tracking_bound` in the table of docs/physics.md; contact loads during closing add to it.
    pub max_tracking_error: f64,
    /// Largest speed of the object relative to the hand during the hold while it is still held
    /// (m/s). A real slip of 20 mm under gravity reaches ~0.63 m/s; faster means the contact solver
    /// is shaking the object.
    pub max_hold_relative_speed: f64,
    /// Deepest the object's lowest point may go below the table's top (m). A resting object sinks
    /// under 0.3 mm; rapier's soft table lets a grip press a light handle 8–18 mm into it, and MuJoCo
    /// once dropped grasp20's bottle 51 m through it (that episode read `slipped`, "grasped point rose
    /// -50964.6 mm"). 10 mm flags the second and the worst of the first.
    pub max_table_sink: f64,
}

impl Default for InvariantBounds {
    fn default() -> Self {
        InvariantBounds {
            max_penetration: 0.003,
            grip_force_ratio: [0.7, 1.5],
            max_tracking_error: 0.05,
            max_hold_relative_speed: 1.0,
            max_table_sink: 0.01,
        }
    }
}

/// The invariants measured in one episode; `None` where the episode never reached that phase.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct PhysicsInvariants {
    pub max_penetration_m: f64,
    /// Which robot link sank into which part, in which phase.
    pub deepest_penetration: Option<String>,
    /// Commanded grip force per finger over the hold (N): the finger servo's force at its measured
    /// position, capped at the force limit.
    pub grip_force_commanded_n: Option<f64>,
    /// Measured normal force per finger (mean of the fingers), peak and mean over the hold (N).
    pub grip_force_peak_n: Option<f64>,
    pub grip_force_mean_n: Option<f64>,
    pub max_tracking_error_rad: f64,
    /// Which arm joint lagged its command most, in which phase; `None` in records written before it
    /// was named.
    pub worst_tracking: Option<String>,
    /// The hand's contact force on the object (N) at the step where the arm lagged its command most,
    /// when that was on the way to the grasp (pregrasp or approach), where the hand should touch
    /// nothing; `None` when the worst lag came in another phase (a loaded lift lags with the grip
    /// pressing the object by design) and in records written before it was measured.
    #[serde(default)]
    pub worst_tracking_contact_n: Option<f64>,
    pub max_hold_relative_speed_mps: Option<f64>,
    /// Deepest the object's lowest point went below the table's top (m), sampled at 50 Hz; `None` in
    /// records written before it was measured.
    pub max_table_sink_m: Option<f64>,
}

impl PhysicsInvariants {
    /// On the way to the grasp the arm fell behind its command by more than the tracking bound while
    /// the hand pressed the object with at least [`STALL_CONTACT_N`]: the motion drove the hand into the object and the
    /// arm's joints met their torque limits. That is physics doing what it should, and a grasp failure
    /// (`collision`), not a `sim_fault`; the sentence says so.
    pub fn stall(&self, bounds: &InvariantBounds) -> Option<String> {
        let force = self.worst_tracking_contact_n?;
        (self.max_tracking_error_rad > bounds.max_tracking_error && force >= STALL_CONTACT_N).then(
            || {
                format!(
                    "the arm stalled against the object: {:.3} rad behind its command ({}) with \
                     the hand pressing it at {force:.0} N",
                    self.max_tracking_error_rad,
                    self.worst_tracking.as_deref().unwrap_or("?")
                )
            },
        )
    }

    /// The bounds this episode crossed, each as a sentence (a stall against the object is not one:
    /// [`Self::stall`]).
    pub fn violations(&self, bounds: &InvariantBounds) -> Vec<String> {
        let mut out = Vec::new();
        if self.max_penetration_m > bounds.max_penetration {
            out.push(format!(
                "penetration {:.1} mm > {:.1} mm ({})",
                self.max_penetration_m * 1e3,
                bounds.max_penetration * 1e3,
                self.deepest_penetration.as_deref().unwrap_or("?")
            ));
        }
        if let (Some(cmd), Some(mean)) = (self.grip_force_commanded_n, self.grip_force_mean_n) {
            // Only a grip that touches on both sides is a grip; an empty hand has nothing to check.
            // Nor does a hand whose fingers reached their target: closed onto a rim thinner than their
            // travel left, they are commanded next to nothing (grasp20-parts' ladle bowl: 0.05 N
            // commanded, 0.1 N measured), and the ratio of two such numbers is noise, not physics.
            if cmd >= MIN_GRIP_COMMAND_N && mean > 0.0 {
                let ratio = mean / cmd;
                let [lo, hi] = bounds.grip_force_ratio;
                if !(lo..=hi).contains(&ratio) {
                    out.push(format!(
                        "grip force {mean:.1} N is {ratio:.2}× the commanded {cmd:.1} N (allowed {lo:.2}–{hi:.2})"
                    ));
                }
            }
        }
        if self.max_tracking_error_rad > bounds.max_tracking_error && self.stall(bounds).is_none() {
            out.push(format!(
                "joint tracking error {:.3} rad > {:.3} rad ({})",
                self.max_tracking_error_rad,
                bounds.max_tracking_error,
                self.worst_tracking.as_deref().unwrap_or("?")
            ));
        }
        if let Some(v) = self.max_hold_relative_speed_mps {
            if v > bounds.max_hold_relative_speed {
                out.push(format!(
                    "object moved {v:.2} m/s relative to the hand while held (> {:.2})",
                    bounds.max_hold_relative_speed
                ));
            }
        }
        if let Some(sink) = self.max_table_sink_m {
            if sink > bounds.max_table_sink {
                out.push(format!(
                    "the object sank {:.1} mm into the table (> {:.1} mm)",
                    sink * 1e3,
                    bounds.max_table_sink * 1e3
                ));
            }
        }
        out
    }
}
