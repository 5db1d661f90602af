//! What a run held fixed: the engines, depth models, segmenters, grasp generators and prompt forms
//! of its episodes. `compare` reads them to say which dimension changed between two runs and what was
//! held equal, and to refuse a comparison that claims to change one dimension while another changed too.

use serde::{Deserialize, Serialize};

use crate::episode::EpisodeRecord;

/// A dimension two runs can differ in.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum Dimension {
    Engine,
    Sensor,
    Segmenter,
    Grasp,
    PromptForm,
}

impl Dimension {
    pub const ALL: [Dimension; 5] = [
        Dimension::Engine,
        Dimension::Sensor,
        Dimension::Segmenter,
        Dimension::Grasp,
        Dimension::PromptForm,
    ];

    pub fn name(&self) -> &'static str {
        match self {
            Dimension::Engine => "engine",
            Dimension::Sensor => "sensor",
            Dimension::Segmenter => "segmenter",
            Dimension::Grasp => "grasp",
            Dimension::PromptForm => "prompt form",
        }
    }
}

/// The distinct values of each dimension over a run's episodes, sorted. Empty in a report written
/// before they were recorded: unknown.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Conditions {
    pub engine: Vec<String>,
    pub sensor: Vec<String>,
    pub segmenter: Vec<String>,
    pub grasp: Vec<String>,
    pub prompt_form: Vec<String>,
}

impl Conditions {
    pub fn of(records: &[EpisodeRecord]) -> Self {
        let values = |f: &dyn Fn(&EpisodeRecord) -> String| {
            let mut v: Vec<String> = records.iter().map(f).collect();
            v.sort();
            v.dedup();
            v
        };
        Conditions {
            engine: values(&|r| r.engine.name().to_string()),
            sensor: values(&|r| r.sensor.name().to_string()),
            segmenter: values(&|r| r.segmenter.name().to_string()),
            grasp: values(&|r| {
                match r.grasp {
                    crate::stage::grasp::remote::GraspKind::Builtin => "builtin",
                    crate::stage::grasp::remote::GraspKind::Remote => "remote",
                }
                .to_string()
            }),
            prompt_form: values(&|r| r.prompt_form.label().to_string()),
        }
    }

    pub fn get(&self, d: Dimension) -> &[String] {
        match d {
            Dimension::Engine => &self.engine,
            Dimension::Sensor => &self.sensor,
            Dimension::Segmenter => &self.segmenter,
            Dimension::Grasp => &self.grasp,
            Dimension::PromptForm => &self.prompt_form,
        }
    }

    /// Whether the run recorded its conditions (reports before them did not).
    pub fn known(&self) -> bool {
        !self.engine.is_empty()
    }
}

/// One dimension of two runs: the same values (held equal) or not (changed).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DimensionChange {
    pub dimension: Dimension,
    pub baseline: Vec<String>,
    pub candidate: Vec<String>,
}

impl DimensionChange {
    pub fn changed(&self) -> bool {
        self.baseline != self.candidate
    }

    /// "engine rapier → mujoco" or "sensor analytic".
    pub fn describe(&self) -> String {
        let join = |v: &[String]| v.join("+");
        if self.changed() {
            format!(
                "{} {} → {}",
                self.dimension.name(),
                join(&self.baseline),
                join(&self.candidate)
            )
        } else {
            format!("{} {}", self.dimension.name(), join(&self.baseline))
        }
    }
}

/// Every dimension of two runs' conditions; empty when either run's are unknown.
pub fn dimensions(baseline: &Conditions, candidate: &Conditions) -> Vec<DimensionChange> {
    if !(baseline.known() && candidate.known()) {
        return Vec::new();
    }
    Dimension::ALL
        .iter()
        .map(|&d| DimensionChange {
            dimension: d,
            baseline: baseline.get(d).to_vec(),
            candidate: candidate.get(d).to_vec(),
        })
        .collect()
}
