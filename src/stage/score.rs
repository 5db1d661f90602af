//! Scoring one episode: segmentation IoU on the observed points, whether the object was lifted and held,
//! and whether every robot–object contact during the hold lay on the intended part with contacts on both
//! fingers (a lift on the wrong part, or a touch that only looks like a grasp, is not a success).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::model::contact::Contact;
use crate::model::observation::{GroundTruth, PartMask};

/// Why an episode failed (shared by all robots).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureReason {
    /// The segmenter's mask (or the view) holds too few points of any part to grasp.
    NoPartPoints,
    /// The segmenter errored (bad prompt, backend down, garbage output).
    SegmenterFault,
    /// The grasp generator proposed nothing collision-free on the mask.
    NoGrasp,
    /// No candidate had an IK solution for pregrasp, approach and lift.
    Unreachable,
    /// Every reachable candidate would hit the table, or the approach knocked the object away.
    Collision,
    /// The object was not lifted, or fell during the hold.
    Slipped,
    /// The grip held (the grasped point rose and stayed in the hand), but the object turned about it
    /// and still rests on the table: a pan lifted by its handle end while its rim stays down. The
    /// grasp is on the part; it cannot resist the torque of the object's weight about the grip.
    Pivoted,
    /// Lifted, but some contact lay off the target part.
    WrongPart,
    /// The simulation produced non-finite or physically implausible state.
    SimFault,
    /// The prompt named a part the object does not have, and the robot grasped anyway: the segmenter
    /// masked something (the right answer is an empty mask and no grasp).
    FalseGrasp,
}

impl FailureReason {
    pub fn as_str(&self) -> &'static str {
        match self {
            FailureReason::NoPartPoints => "no_part_points",
            FailureReason::SegmenterFault => "segmenter_fault",
            FailureReason::NoGrasp => "no_grasp",
            FailureReason::Unreachable => "unreachable",
            FailureReason::Collision => "collision",
            FailureReason::Slipped => "slipped",
            FailureReason::Pivoted => "pivoted",
            FailureReason::WrongPart => "wrong_part",
            FailureReason::SimFault => "sim_fault",
            FailureReason::FalseGrasp => "false_grasp",
        }
    }
}

/// Intersection over union of the predicted and the true part on the observed points. `None` when both
/// are empty (nothing to judge).
pub fn segmentation_iou(mask: &PartMask, truth: &GroundTruth, target_part: usize) -> Option<f64> {
    let mut inter = 0usize;
    let mut union = 0usize;
    for (m, t) in mask.mask.iter().zip(&truth.part_of_point) {
        let t = *t == Some(target_part as u16);
        inter += (*m && t) as usize;
        union += (*m || t) as usize;
    }
    (union > 0).then(|| inter as f64 / union as f64)
}

/// Thresholds of the physical verdict.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ScoreSettings {
    /// The grasped point (the object point between the pads) must rise at least this much (m) and
    /// still be that high at the end of the hold.
    pub min_rise: f64,
    /// At the end of the hold the whole object must be this far above the table (m), i.e. off it: a
    /// pan lifted by its handle while its rim still rests on the table is not lifted.
    pub min_clearance: f64,
    /// Largest displacement, relative to the TCP, of the object point that was between the pads when the
    /// hold began, that still counts as held (m).
    pub max_hold_slip: f64,
    /// Object displacement before the fingers close beyond which the approach knocked it (m).
    pub max_approach_push: f64,
}

impl Default for ScoreSettings {
    fn default() -> Self {
        ScoreSettings {
            min_rise: 0.10,
            min_clearance: 0.005,
            max_hold_slip: 0.02,
            max_approach_push: 0.02,
        }
    }
}

/// What physics showed during execution.
#[derive(Debug, Clone, Default)]
pub struct ExecutionTrace {
    /// Rise of the grasped point at the end of the hold (m).
    pub rise_end: f64,
    /// Height of the object's lowest point above the table at the end of the hold (m).
    pub clearance_end: f64,
    /// Largest object displacement in the TCP frame over the hold (m).
    pub hold_slip: f64,
    /// Object displacement between capture and closing the fingers (m).
    pub approach_push: f64,
    /// Every robot–object contact sampled during the hold.
    pub hold_contacts: Vec<Contact>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Verdict {
    pub lifted: bool,
    pub on_part: bool,
    pub failure: Option<FailureReason>,
}

/// Which contacts make a grasp an opposing grip on the part.
#[derive(Debug, Clone, Copy)]
pub enum GripRule<'a> {
    /// A parallel jaw: each of these finger links (the first two) must touch the target part.
    Fingers(&'a [usize]),
    /// A dexterous hand: a thumb link and a finger or palm link must both touch the target part and
    /// push against each other (their mean contact normals more than 90° apart).
    Opposition(&'a crate::model::robot::DexterousHand),
}

/// The physical verdict: lifted (risen, clear of the table, not slipped), and on the part (every
/// contact on the target part, and an opposing grip by `grip`'s rule).
pub fn judge(
    trace: &ExecutionTrace,
    target_part: usize,
    grip: GripRule,
    settings: &ScoreSettings,
) -> Verdict {
    // Held: the grasped point rose and stayed in the hand. Lifted: held, and the object off the table.
    let held = trace.rise_end >= settings.min_rise && trace.hold_slip <= settings.max_hold_slip;
    let lifted = held && trace.clearance_end >= settings.min_clearance;
    let off_part = trace.hold_contacts.iter().any(|c| c.part != target_part);
    let opposing = match grip {
        GripRule::Fingers(finger_links) => {
            let fingers_on_part = finger_links
                .iter()
                .filter(|&&l| {
                    trace
                        .hold_contacts
                        .iter()
                        .any(|c| c.robot_link == l && c.part == target_part)
                })
                .count();
            fingers_on_part >= 2.min(finger_links.len())
        }
        GripRule::Opposition(hand) => {
            let mean_normal = |thumb: bool| {
                let n: Vector3<f64> = trace
                    .hold_contacts
                    .iter()
                    .filter(|c| c.part == target_part)
                    .filter(|c| {
                        hand.finger_of_link(c.robot_link)
                            .map_or(!thumb, |f| hand.fingers[f].thumb == thumb)
                    })
                    .map(|c| c.normal_into_object)
                    .sum();
                (n.norm() > 0.0).then(|| n.normalize())
            };
            match (mean_normal(true), mean_normal(false)) {
                (Some(t), Some(o)) => t.dot(&o) < 0.0,
                _ => false,
            }
        }
    };
    let on_part = !trace.hold_contacts.is_empty() && !off_part && opposing;
    let failure = if !lifted {
        if trace.approach_push > settings.max_approach_push {
            Some(FailureReason::Collision)
        } else if held {
            // Risen and not slipped, so only the clearance failed: the object turned in the grip.
            Some(FailureReason::Pivoted)
        } else {
            Some(FailureReason::Slipped)
        }
    } else if off_part {
        Some(FailureReason::WrongPart)
    } else if !on_part {
        // Held without opposing finger contacts on the part (e.g. wedged against the palm).
        Some(FailureReason::Slipped)
    } else {
        None
    };
    Verdict {
        lifted,
        on_part,
        failure,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Vector3};

    fn contact(link: usize, part: usize) -> Contact {
        Contact {
            robot_link: link,
            part,
            point: Point3::origin(),
            normal_into_object: Vector3::x(),
            depth: 0.0,
            impulse: 0.01,
        }
    }

    fn two_finger_hand() -> crate::model::robot::DexterousHand {
        let finger = |name: &str, thumb: bool, link: usize| crate::model::robot::Finger {
            name: name.into(),
            thumb,
            joints: vec![link],
            dofs: vec![link],
            links: vec![link],
        };
        crate::model::robot::DexterousHand {
            palm_link: 1,
            fingers: vec![finger("th", true, 5), finger("ff", false, 6)],
            stop_effort_fraction: 0.9,
            close_overshoot: 0.0,
            squeeze_effort_fraction: 1.0,
            distal_coupling: Default::default(),
            tendon_spring: 0.0,
            preshapes: Vec::new(),
        }
    }

    fn contact_along(link: usize, part: usize, normal: Vector3<f64>) -> Contact {
        Contact {
            normal_into_object: normal,
            ..contact(link, part)
        }
    }

    /// A hand holds by opposition: thumb against a finger (or the palm), pushing from opposite sides.
    #[test]
    fn hand_grip_needs_the_thumb_opposing_a_finger_or_the_palm() {
        let hand = two_finger_hand();
        let lifted = |contacts: Vec<Contact>| ExecutionTrace {
            rise_end: 0.15,
            clearance_end: 0.1,
            hold_contacts: contacts,
            ..Default::default()
        };
        let s = ScoreSettings::default();
        let x = Vector3::x();
        let opposed = lifted(vec![contact_along(5, 1, x), contact_along(6, 1, -x)]);
        assert_eq!(
            judge(&opposed, 1, GripRule::Opposition(&hand), &s).failure,
            None
        );
        // Palm (link 1, in no finger) against the thumb counts too.
        let palm = lifted(vec![contact_along(5, 1, x), contact_along(1, 1, -x)]);
        assert!(judge(&palm, 1, GripRule::Opposition(&hand), &s).on_part);
        // Both pushing the same way: wedged, not gripped.
        let same = lifted(vec![contact_along(5, 1, x), contact_along(6, 1, x)]);
        assert_eq!(
            judge(&same, 1, GripRule::Opposition(&hand), &s).failure,
            Some(FailureReason::Slipped)
        );
        // No thumb contact at all.
        let fingers_only = lifted(vec![contact_along(6, 1, x), contact_along(1, 1, -x)]);
        assert!(!judge(&fingers_only, 1, GripRule::Opposition(&hand), &s).on_part);
        // A finger on another part: wrong part.
        let off = lifted(vec![
            contact_along(5, 1, x),
            contact_along(6, 1, -x),
            contact_along(6, 0, -x),
        ]);
        assert_eq!(
            judge(&off, 1, GripRule::Opposition(&hand), &s).failure,
            Some(FailureReason::WrongPart)
        );
    }

    #[test]
    fn lift_with_both_fingers_on_part_succeeds() {
        let t = ExecutionTrace {
            rise_end: 0.15,
            clearance_end: 0.1,
            hold_contacts: vec![contact(10, 1), contact(11, 1)],
            ..Default::default()
        };
        let v = judge(
            &t,
            1,
            GripRule::Fingers(&[10, 11]),
            &ScoreSettings::default(),
        );
        assert_eq!(
            v,
            Verdict {
                lifted: true,
                on_part: true,
                failure: None
            }
        );
    }

    #[test]
    fn one_finger_off_part_is_wrong_part() {
        let t = ExecutionTrace {
            rise_end: 0.15,
            clearance_end: 0.1,
            hold_contacts: vec![contact(10, 1), contact(11, 0)],
            ..Default::default()
        };
        assert_eq!(
            judge(
                &t,
                1,
                GripRule::Fingers(&[10, 11]),
                &ScoreSettings::default()
            )
            .failure,
            Some(FailureReason::WrongPart)
        );
    }

    #[test]
    fn touching_with_one_finger_is_not_a_grasp() {
        // ManiSkill #1120: "is_grasping" on mere touch. One finger on the part is not a grasp.
        let t = ExecutionTrace {
            rise_end: 0.15,
            clearance_end: 0.1,
            hold_contacts: vec![contact(10, 1)],
            ..Default::default()
        };
        let v = judge(
            &t,
            1,
            GripRule::Fingers(&[10, 11]),
            &ScoreSettings::default(),
        );
        assert!(!v.on_part);
        assert!(v.failure.is_some());
    }

    #[test]
    fn pan_pivoting_on_its_rim_is_not_lifted() {
        // The handle tip rose 15 cm, but the pan's rim never left the table.
        let t = ExecutionTrace {
            rise_end: 0.15,
            clearance_end: 0.0,
            hold_contacts: vec![contact(10, 1), contact(11, 1)],
            ..Default::default()
        };
        let v = judge(
            &t,
            1,
            GripRule::Fingers(&[10, 11]),
            &ScoreSettings::default(),
        );
        assert!(!v.lifted);
        assert_eq!(v.failure, Some(FailureReason::Pivoted));
    }

    /// A grip that held and a grip that let go read differently: `pivoted` only when the grasped
    /// point rose and stayed in the hand, and the object still touches the table.
    #[test]
    fn a_pivot_is_told_apart_from_a_slip() {
        let s = ScoreSettings::default();
        let verdict = |rise_end: f64, hold_slip: f64, clearance_end: f64| {
            let t = ExecutionTrace {
                rise_end,
                clearance_end,
                hold_slip,
                hold_contacts: vec![contact(10, 1), contact(11, 1)],
                ..Default::default()
            };
            judge(&t, 1, GripRule::Fingers(&[10, 11]), &s).failure
        };
        // grasp20's frying pan on the Shadow Hand: risen 146 mm, 6.8 mm of slip, rim on the table.
        assert_eq!(verdict(0.146, 0.0068, 0.0), Some(FailureReason::Pivoted));
        // The hand rose empty: the grasped point stayed on the table.
        assert_eq!(verdict(0.0, 0.15, 0.0), Some(FailureReason::Slipped));
        // Risen, but the object slid 48 mm in the hand on the way.
        assert_eq!(verdict(0.11, 0.048, 0.0), Some(FailureReason::Slipped));
        // Risen, held and clear: a success.
        assert_eq!(verdict(0.146, 0.0068, 0.05), None);
    }

    #[test]
    fn object_left_on_table_slipped_or_knocked() {
        let t = ExecutionTrace::default();
        assert_eq!(
            judge(&t, 0, GripRule::Fingers(&[1, 2]), &ScoreSettings::default()).failure,
            Some(FailureReason::Slipped)
        );
        let t = ExecutionTrace {
            approach_push: 0.05,
            ..Default::default()
        };
        assert_eq!(
            judge(&t, 0, GripRule::Fingers(&[1, 2]), &ScoreSettings::default()).failure,
            Some(FailureReason::Collision)
        );
    }

    #[test]
    fn iou_counts_observed_points() {
        let mask = PartMask {
            mask: vec![true, true, false, false],
        };
        let truth = GroundTruth {
            part_of_point: vec![Some(1), None, Some(1), Some(0)],
        };
        assert_eq!(segmentation_iou(&mask, &truth, 1), Some(1.0 / 3.0));
        let none = PartMask {
            mask: vec![false; 4],
        };
        assert_eq!(segmentation_iou(&none, &truth, 5), None);
    }
}
