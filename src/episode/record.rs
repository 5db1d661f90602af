//! `EpisodeRecord`: one line of `episodes.jsonl`, what an episode measured and how it ended.

use super::*;

/// One line of `episodes.jsonl`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EpisodeRecord {
    pub episode_id: String,
    pub scenario: String,
    pub object: String,
    pub part: String,
    pub prompt: String,
    /// `part` or `part_of_object` (the form's label, as in episode ids).
    #[serde(with = "prompt_form_label")]
    pub prompt_form: PromptForm,
    pub robot: String,
    pub engine: EngineKind,
    pub segmenter: SegmenterKind,
    pub sensor: SensorKind,
    /// In an `--engine both` run, the episode on the other engine whose grasp plan this one executed
    /// (absent otherwise): what pairs the two for the agreement table.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_from: Option<String>,
    /// The corruption of the oracle's mask the episode ran under (absent when none); its achieved IoU
    /// is `seg_iou`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corruption: Option<Corruption>,
    /// The other part a `bleed` or `swap` corruption used (the distractor, the wrong part).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corruption_part: Option<String>,
    /// The prompt named a part the object does not have: success is an empty mask and no grasp.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub absent_part: bool,
    /// `remote` when the grasps came from a server speaking the grasp protocol (absent: built in).
    #[serde(default, skip_serializing_if = "is_builtin")]
    pub grasp: GraspKind,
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
    /// Times the observation backed off along the view axis because its capture missed part of the
    /// object (`stage::sensor::coverage`): 0 for every library object.
    #[serde(default)]
    pub observe_backoffs: usize,
    /// In the capture the episode used: measured pixels on the rim of a surface nearer than min-Z, and
    /// object pixels at the edge of the view.
    #[serde(default)]
    pub near_rim_pixels: usize,
    #[serde(default)]
    pub edge_cut_pixels: usize,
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
    pub(super) fn new(spec: &EpisodeSpec) -> Self {
        EpisodeRecord {
            episode_id: spec.episode_id.clone(),
            scenario: spec.scenario.clone(),
            object: spec.object.clone(),
            part: spec.part.clone(),
            prompt: spec.prompt.clone(),
            prompt_form: spec.prompt_form,
            robot: spec.robot.clone(),
            engine: spec.engine,
            segmenter: spec.segmenter,
            sensor: spec.sensor,
            plan_from: spec.plan_from.clone(),
            corruption: spec.corruption,
            corruption_part: None,
            absent_part: spec.absent_part,
            grasp: spec.grasp,
            placement: spec.placement,
            placement_seed: spec.placement_seed,
            seed: spec.seed,
            success: false,
            lifted: false,
            on_part: false,
            seg_iou: None,
            failure: None,
            failure_detail: None,
            observe_backoffs: 0,
            near_rim_pixels: 0,
            edge_cut_pixels: 0,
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

    pub(super) fn fail(&mut self, reason: FailureReason, detail: impl Into<String>) {
        self.failure = Some(reason);
        self.failure_detail = Some(detail.into());
    }
}

pub(super) fn pose7(p: &Iso) -> [f64; 7] {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w].map(round6)
}

pub(super) fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// A prompt form as its label (`part`, `part_of_object`): how records have always spelled it.
mod prompt_form_label {
    use serde::{Deserialize, Deserializer, Serializer};

    use crate::stage::segment::PromptForm;

    pub fn serialize<S: Serializer>(form: &PromptForm, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(form.label())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<PromptForm, D::Error> {
        let label = String::deserialize(d)?;
        PromptForm::from_label(&label).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "prompt_form {label:?}: expected \"part\" or \"part_of_object\""
            ))
        })
    }
}
