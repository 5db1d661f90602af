//! The native segmenter: partgrasp's implementation of the UniPart architecture ([`model`]), its
//! point-set operations ([`geometry`]) and [`NativeSegmenter`], the [`PartSegmenter`] backend that loads
//! a trained model directory:
//!
//! - `config.toml`: `[model]` ([`ModelConfig`]), `encoder` (the text encoder's name), `threshold`;
//! - `weights.safetensors`: the network;
//! - `prompts.safetensors`: text embeddings of every prompt the model was trained and evaluated on and
//!   of the shipped scenarios' prompts, so runs work offline; any other prompt goes through the text
//!   encoder (installed on first need, see [`crate::stage::segment::text`]).
//!
//! Everything runs on candle's CPU device: no `cuda` feature is wired yet (it needs a CUDA toolkit to
//! build against, and has not been built or tested here).
//!
//! Input normalization: the cloud (world frame, metres) is centred on its centroid and scaled so its
//! farthest point is at radius 1; orientation is kept (z up), since the training clouds are upright.

pub mod geometry;
pub mod model;

use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use serde::{Deserialize, Serialize};

pub use model::{prepare, Batch, ModelConfig, Prepared, UniPartNet};

use super::text::PromptEmbeddings;
use super::{PartMask, PartSegmenter, Prompt};
use crate::base::error::{Error, Result};
use crate::model::observation::PointCloud;

/// The name of the shipped model directory under `models/`.
pub const DEFAULT_MODEL: &str = "unipart-small";

/// `models/unipart-small` of this source tree, or `$PARTGRASP_MODEL_DIR` when set.
pub fn default_model_dir() -> PathBuf {
    std::env::var_os("PARTGRASP_MODEL_DIR")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("models")
                .join(DEFAULT_MODEL)
        })
}

/// `config.toml` of a model directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    pub model: ModelConfig,
    /// The text encoder the model was trained with.
    pub encoder: String,
    /// A point is in the mask when its score (sigmoid of the logit) exceeds this.
    pub threshold: f32,
}

/// The range of every number of a model's `[model]` table (`base::bounds`), shared with the training
/// config: sizes from one to far beyond `unipart-small`'s, so nothing allocates without bound.
pub const MODEL_RULES: &[crate::base::bounds::Rule] = {
    use crate::base::bounds::{rule, Bound::*};
    &[
        rule("model.points", Int(16, 65_536), "points per cloud"),
        rule("model.seeds", Int(1, 8192), "seed points"),
        rule("model.group_size", Int(1, 1024), "points per group"),
        rule("model.dim", Int(1, 4096), "a width"),
        rule("model.layers", Int(1, 64), "a layer count"),
        rule("model.heads", Int(1, 64), "a head count"),
        rule("model.mlp_hidden", Int(1, 65_536), "a width"),
        rule("model.text_dim", Int(1, 4096), "a text embedding width"),
        rule("model.local_scale", AboveTo(0.0, 1e4), "a scale"),
        rule("threshold", Closed(0.0, 1.0), "a score threshold"),
    ]
};

/// A trained UniPart-style model behind [`PartSegmenter`].
pub struct NativeSegmenter {
    net: UniPartNet,
    prompts: PromptEmbeddings,
    threshold: f32,
    device: Device,
    dir: PathBuf,
}

/// A model file that could not be used: the file and what went wrong (shared with the trainer).
pub(crate) fn model_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Model {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl NativeSegmenter {
    /// Loads a model directory (see the module docs); an unknown prompt installs the text encoder.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::load_with(dir, PromptEmbeddings::minilm)
    }

    /// [`Self::load`] for a server: an unknown prompt uses the text encoder only if it is installed.
    pub fn load_installed_only(dir: &Path) -> Result<Self> {
        Self::load_with(dir, PromptEmbeddings::minilm_installed_only)
    }

    fn load_with(dir: &Path, minilm: fn() -> PromptEmbeddings) -> Result<Self> {
        let config_path = dir.join("config.toml");
        let file: ModelFile = crate::base::error::read_toml_bounded(&config_path, MODEL_RULES)?;
        file.model
            .validate()
            .map_err(|(f, e)| Error::invalid(&config_path, format!("model.{f}"), e))?;
        if !(file.threshold > 0.0 && file.threshold < 1.0) {
            return Err(Error::invalid(
                &config_path,
                "threshold",
                "a number in (0, 1)",
            ));
        }
        let prompts = match file.encoder.as_str() {
            super::text::MINILM_NAME => minilm(),
            other => {
                return Err(Error::invalid(
                    &config_path,
                    "encoder",
                    format!(
                        "`{}` (the only text encoder built in), not `{other}`",
                        super::text::MINILM_NAME
                    ),
                ))
            }
        };
        let stored = dir.join("prompts.safetensors");
        if stored.is_file() {
            prompts.load_file(&stored)?;
        }
        let device = Device::Cpu;
        let weights = dir.join("weights.safetensors");
        let bytes = std::fs::read(&weights).map_err(|source| Error::Io {
            path: weights.clone(),
            source,
        })?;
        let vb = VarBuilder::from_buffered_safetensors(bytes, DType::F32, &device)
            .map_err(|e| model_err(&weights, e))?;
        let net = UniPartNet::new(file.model, vb).map_err(|e| model_err(&weights, e))?;
        Ok(NativeSegmenter {
            net,
            prompts,
            threshold: file.threshold,
            device,
            dir: dir.to_path_buf(),
        })
    }

    pub fn from_parts(net: UniPartNet, prompts: PromptEmbeddings, threshold: f32) -> Self {
        NativeSegmenter {
            net,
            prompts,
            threshold,
            device: Device::Cpu,
            dir: PathBuf::new(),
        }
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn config(&self) -> &ModelConfig {
        &self.net.config
    }

    pub fn prompts(&self) -> &PromptEmbeddings {
        &self.prompts
    }

    fn run_err(&self, e: impl std::fmt::Display) -> Error {
        Error::Segmenter {
            segmenter: "native".into(),
            message: e.to_string(),
        }
    }

    /// Per-point scores in [0, 1] for `prompt_text` (any string; embedded once and cached).
    pub fn scores(&self, points: &[geometry::P3], prompt_text: &str) -> Result<Vec<f32>> {
        if points.is_empty() {
            return Ok(Vec::new());
        }
        let text = self.prompts.get(prompt_text)?;
        let prepared = prepare(&self.net.config, points, None);
        let run = || -> candle_core::Result<Vec<f32>> {
            let batch = Batch::new(&[&prepared], &self.device)?;
            let text = Tensor::from_vec(text, (1, self.prompts.dim()), &self.device)?;
            let logits = self.net.forward(&batch, &text)?;
            candle_nn::ops::sigmoid(&logits)?
                .squeeze(0)?
                .to_vec1::<f32>()
        };
        let scores = run().map_err(|e| self.run_err(e))?;
        if let Some(bad) = scores.iter().position(|s| !s.is_finite()) {
            return Err(self.run_err(format!("non-finite score at point {bad}")));
        }
        Ok(scores)
    }

    pub fn threshold(&self) -> f32 {
        self.threshold
    }
}

impl PartSegmenter for NativeSegmenter {
    fn name(&self) -> &str {
        "native"
    }

    fn segment(&self, cloud: &PointCloud, prompt: &Prompt) -> Result<PartMask> {
        let points: Vec<geometry::P3> = cloud
            .points
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect();
        let scores = self.scores(&points, &prompt.text)?;
        Ok(PartMask {
            mask: scores.iter().map(|&s| s > self.threshold).collect(),
        })
    }
}
