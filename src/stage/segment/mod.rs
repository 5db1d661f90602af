//! Part segmenters behind [`PartSegmenter`]: given the observed cloud and a language prompt, return a
//! per-point mask of the named part.
//!
//! The [`OracleSegmenter`] is the one backend that reads ground truth; it is built per episode from the
//! episode's [`GroundTruth`], so no other segmenter can reach it.

pub mod corrupt;
pub mod remote;
pub mod tensor_file;
pub mod text;
pub mod unipart;

use serde::{Deserialize, Serialize};

pub use crate::model::observation::PartMask;

use crate::base::error::{Error, Result};
use crate::model::observation::{GroundTruth, PointCloud};
use crate::model::scene::ObjectSpec;

/// A parsed prompt: `"{part}"` or `"{part} of a {object}"` (articles are optional).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Prompt {
    pub text: String,
    pub part: String,
    pub object: Option<String>,
}

fn strip_article(s: &str) -> &str {
    if matches!(s, "the" | "a" | "an") {
        return "";
    }
    for a in ["the ", "a ", "an "] {
        if let Some(rest) = s.strip_prefix(a) {
            return rest.trim_start();
        }
    }
    s
}

/// Lower case, single spaces; `_` reads as a space, so object file names (`power_drill`) match prose.
fn normalize(s: &str) -> String {
    s.replace('_', " ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_lowercase()
}

impl Prompt {
    pub fn parse(text: &str) -> Result<Self> {
        // A prompt names a part and perhaps an object: a few words. The text encoder reads at most
        // 256 tokens, and a megabyte of prompt is a mistake (or an attack on a server).
        const MAX_PROMPT_CHARS: usize = 200;
        if text.chars().count() > MAX_PROMPT_CHARS {
            return Err(Error::Prompt {
                prompt: text.chars().take(40).collect::<String>() + "…",
                message: format!("is over {MAX_PROMPT_CHARS} characters; a prompt names a part"),
            });
        }
        let norm = normalize(text);
        let bad = |m: &str| Error::Prompt {
            prompt: text.to_string(),
            message: m.to_string(),
        };
        if norm.is_empty() {
            return Err(bad(
                "is empty; expected \"{part}\" or \"{part} of a {object}\"",
            ));
        }
        if norm.chars().any(|c| c.is_control()) {
            return Err(bad("contains control characters"));
        }
        let words: Vec<&str> = norm.split(' ').collect();
        let (part, object) = match words.iter().position(|&w| w == "of") {
            Some(i) => (
                strip_article(&words[..i].join(" ")).to_string(),
                Some(strip_article(&words[i + 1..].join(" ")).to_string()),
            ),
            None => (strip_article(&norm).to_string(), None),
        };
        if part.is_empty() {
            return Err(bad("names no part"));
        }
        if object.as_deref() == Some("") {
            return Err(bad("names no object after \"of\""));
        }
        Ok(Prompt {
            text: text.to_string(),
            part,
            object,
        })
    }
}

/// The two prompt forms used throughout the UniPart paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash)]
pub enum PromptForm {
    #[serde(rename = "{part}")]
    Part,
    #[serde(rename = "{part} of a {object}")]
    PartOfObject,
}

impl PromptForm {
    pub fn render(&self, part: &str, object: &str) -> String {
        match self {
            PromptForm::Part => part.to_string(),
            PromptForm::PartOfObject => {
                let article = if object.starts_with(['a', 'e', 'i', 'o', 'u']) {
                    "an"
                } else {
                    "a"
                };
                format!("{part} of {article} {object}")
            }
        }
    }
    pub fn label(&self) -> &'static str {
        match self {
            PromptForm::Part => "part",
            PromptForm::PartOfObject => "part_of_object",
        }
    }

    /// The form whose [`Self::label`] is `label`.
    pub fn from_label(label: &str) -> Option<Self> {
        [PromptForm::Part, PromptForm::PartOfObject]
            .into_iter()
            .find(|f| f.label() == label)
    }
}

pub trait PartSegmenter: Send + Sync {
    fn name(&self) -> &str;
    fn segment(&self, cloud: &PointCloud, prompt: &Prompt) -> Result<PartMask>;
}

/// Which segmenter a scenario uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SegmenterKind {
    /// Ground truth: the points whose camera rays hit the named part.
    Oracle,
    /// The shipped UniPart-style model (`models/unipart-small`), see [`unipart`]; the default.
    #[default]
    Native,
    /// A model behind the HTTP protocol (`[settings.remote_segmenter]`), see [`remote`].
    Remote,
}

impl SegmenterKind {
    pub fn name(&self) -> &'static str {
        match self {
            SegmenterKind::Oracle => "oracle",
            SegmenterKind::Native => "native",
            SegmenterKind::Remote => "remote",
        }
    }
}

/// Segmenter models loaded once per run and shared by its episodes (the oracle needs none).
#[derive(Clone, Default)]
pub struct SegmenterModels {
    pub native: Option<std::sync::Arc<unipart::NativeSegmenter>>,
    pub remote: Option<std::sync::Arc<remote::RemoteSegmenter>>,
}

impl SegmenterModels {
    /// The loaded backend for `kind`; the oracle is built per episode from ground truth, so it is not
    /// here.
    pub fn get(&self, kind: SegmenterKind) -> Result<&dyn PartSegmenter> {
        match kind {
            SegmenterKind::Native => self
                .native
                .as_deref()
                .map(|s| s as &dyn PartSegmenter)
                .ok_or_else(|| Error::Segmenter {
                    segmenter: "native".into(),
                    message: "no model loaded (load the scenario through Scenario::load, or set \
                              settings.models.native)"
                        .into(),
                }),
            SegmenterKind::Remote => self
                .remote
                .as_deref()
                .map(|s| s as &dyn PartSegmenter)
                .ok_or_else(|| Error::Segmenter {
                    segmenter: "remote".into(),
                    message: "no client configured".into(),
                }),
            SegmenterKind::Oracle => Err(Error::Segmenter {
                segmenter: "oracle".into(),
                message: "the oracle is built per episode from its ground truth".into(),
            }),
        }
    }
}

impl std::fmt::Debug for SegmenterModels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SegmenterModels")
            .field(
                "native",
                &self.native.as_ref().map(|s| s.dir().to_path_buf()),
            )
            .field(
                "remote",
                &self.remote.as_ref().map(|s| s.settings().url.clone()),
            )
            .finish()
    }
}

/// Finds the part a phrase names (name or synonym, case-insensitive).
pub fn resolve_part(object: &ObjectSpec, phrase: &str) -> Option<usize> {
    let phrase = normalize(phrase);
    object.parts.iter().position(|p| {
        normalize(&p.name) == phrase || p.synonyms.iter().any(|s| normalize(s) == phrase)
    })
}

/// Whether a phrase names the object (name, category or synonym).
pub fn names_object(object: &ObjectSpec, phrase: &str) -> bool {
    let phrase = normalize(phrase);
    normalize(&object.name) == phrase
        || normalize(&object.category) == phrase
        || object.synonyms.iter().any(|s| normalize(s) == phrase)
}

/// Ground-truth segmentation: the points whose rays hit the named part (none, for a part the object
/// does not have).
pub struct OracleSegmenter<'a> {
    object: &'a ObjectSpec,
    truth: &'a GroundTruth,
}

impl<'a> OracleSegmenter<'a> {
    pub fn new(object: &'a ObjectSpec, truth: &'a GroundTruth) -> Self {
        OracleSegmenter { object, truth }
    }
}

impl PartSegmenter for OracleSegmenter<'_> {
    fn name(&self) -> &str {
        "oracle"
    }

    fn segment(&self, cloud: &PointCloud, prompt: &Prompt) -> Result<PartMask> {
        if let Some(o) = &prompt.object {
            if !names_object(self.object, o) {
                return Err(Error::Prompt {
                    prompt: prompt.text.clone(),
                    message: format!(
                        "names object `{o}`, but the scene holds a {}",
                        self.object.name
                    ),
                });
            }
        }
        // A part the object does not have is in no point: the right mask is empty (an absent-part
        // prompt, `"spout of a mug"`), not an error.
        let Some(part) = resolve_part(self.object, &prompt.part) else {
            return Ok(PartMask {
                mask: vec![false; cloud.len()],
            });
        };
        let part = part as u16;
        debug_assert_eq!(cloud.len(), self.truth.part_of_point.len());
        Ok(PartMask {
            mask: self
                .truth
                .part_of_point
                .iter()
                .map(|p| *p == Some(part))
                .collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_both_prompt_forms() {
        let p = Prompt::parse("handle").unwrap();
        assert_eq!((p.part.as_str(), p.object.as_deref()), ("handle", None));
        let p = Prompt::parse("  The Handle of a  Mug ").unwrap();
        assert_eq!(
            (p.part.as_str(), p.object.as_deref()),
            ("handle", Some("mug"))
        );
        let p = Prompt::parse("knob of an old pot lid").unwrap();
        assert_eq!(p.object.as_deref(), Some("old pot lid"));
    }

    #[test]
    fn rejects_empty_and_partless_prompts() {
        assert!(Prompt::parse("   ").is_err());
        assert!(Prompt::parse("the of a mug").is_err());
        assert!(Prompt::parse("handle of").is_err());
    }

    #[test]
    fn renders_prompt_forms_with_articles() {
        assert_eq!(
            PromptForm::PartOfObject.render("handle", "mug"),
            "handle of a mug"
        );
        assert_eq!(
            PromptForm::PartOfObject.render("handle", "axe"),
            "handle of an axe"
        );
        assert_eq!(PromptForm::Part.render("knob", "pot lid"), "knob");
    }
}
