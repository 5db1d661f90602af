//! `partgrasp segmenter train`: BCE (+ optional Dice) on the data engine's shards, AdamW with linear
//! warm-up and a cosine schedule, checkpoints that resume exactly (weights, both Adam moments and the
//! step; batch `k` is drawn from a generator seeded by `(seed, k)`, so a resumed run sees the batches
//! the uninterrupted one would have).
//!
//! AdamW is written here rather than taken from `candle-nn` because candle's keeps its moments private,
//! and an exact resume needs them saved.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::data::{self, DataConfig, Sample, Split};
use crate::base::error::{Error, Result};
use crate::stage::segment::text::{write_embeddings, PromptEmbeddings};
use crate::stage::segment::unipart::geometry::P3;
use crate::stage::segment::unipart::{
    model, model_err, prepare, Batch, ModelConfig, ModelFile, UniPartNet,
};

/// Optimizer and schedule (`[train]` of a training config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainSettings {
    pub seed: u64,
    pub steps: usize,
    pub batch: usize,
    pub lr: f64,
    pub weight_decay: f64,
    pub warmup: usize,
    /// Weight of the Dice term added to BCE (0 = BCE alone).
    pub dice_weight: f64,
    pub checkpoint_every: usize,
    /// Visible parts need at least this many points to be a training target.
    pub min_part_points: usize,
    /// Mask threshold written into the model's config.
    pub threshold: f32,
}

impl Default for TrainSettings {
    fn default() -> Self {
        TrainSettings {
            seed: 1,
            steps: 3000,
            batch: 8,
            lr: 1e-3,
            weight_decay: 0.01,
            warmup: 100,
            dice_weight: 0.5,
            checkpoint_every: 250,
            min_part_points: 8,
            threshold: 0.5,
        }
    }
}

/// The range of every number of a training config (`base::bounds`), besides the model's own.
const TRAIN_RULES: &[crate::base::bounds::Rule] = {
    use crate::base::bounds::{rule, Bound::*};
    &[
        rule("data.seed", Int(0, i64::MAX), "a seed"),
        rule(
            "data.train_instances",
            Int(1, 1_000_000),
            "instances per category",
        ),
        rule(
            "data.eval_instances",
            Int(1, 1_000_000),
            "instances per category",
        ),
        rule("data.views", Int(1, 1000), "views per instance"),
        rule("data.shard_size", Int(1, 1_000_000), "samples per shard"),
        rule("data.min_points", Int(0, 1_000_000), "a point count"),
        rule("train.seed", Int(0, i64::MAX), "a seed"),
        rule("train.steps", Int(1, 100_000_000), "optimizer steps"),
        rule("train.batch", Int(1, 100_000), "a batch size"),
        rule("train.lr", AboveTo(0.0, 10.0), "a learning rate"),
        rule("train.weight_decay", Closed(0.0, 10.0), "a weight decay"),
        rule("train.warmup", Int(0, 100_000_000), "warm-up steps"),
        rule("train.dice_weight", Closed(0.0, 100.0), "a loss weight"),
        rule(
            "train.checkpoint_every",
            Int(1, 100_000_000),
            "steps between checkpoints",
        ),
        rule("train.min_part_points", Int(0, 1_000_000), "a point count"),
        rule("train.threshold", Closed(0.0, 1.0), "a score threshold"),
    ]
};

/// A training config file (`models/unipart-small/train.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    #[serde(default)]
    pub data: DataConfig,
    #[serde(default = "ModelConfig::small")]
    pub model: ModelConfig,
    #[serde(default)]
    pub train: TrainSettings,
}

impl TrainConfig {
    pub fn load(path: &Path) -> Result<Self> {
        let rules: Vec<_> = TRAIN_RULES
            .iter()
            .chain(crate::stage::segment::unipart::MODEL_RULES)
            .copied()
            .collect();
        let c: TrainConfig = crate::base::error::read_toml_bounded(path, &rules)?;
        c.model
            .validate()
            .map_err(|(f, e)| Error::invalid(path, format!("model.{f}"), e))?;
        if c.train.batch == 0 || c.train.steps == 0 {
            return Err(Error::invalid(
                path,
                "train.batch / train.steps",
                "at least 1",
            ));
        }
        if c.data.train_instances == 0 || c.data.eval_instances == 0 {
            return Err(Error::invalid(
                path,
                "data.train_instances / data.eval_instances",
                "at least 1",
            ));
        }
        let known: Vec<&str> = crate::model::scene::library::catalog()
            .map(|(n, ..)| n)
            .collect();
        for (i, cat) in c.data.held_out_categories.iter().enumerate() {
            if !known.contains(&cat.as_str()) {
                return Err(Error::invalid(
                    path,
                    format!("data.held_out_categories[{i}]"),
                    format!("a library category ({}), not `{cat}`", known.join(", ")),
                ));
            }
        }
        Ok(c)
    }
}

fn tensor_err(e: candle_core::Error) -> Error {
    Error::Segmenter {
        segmenter: "native (training)".into(),
        message: e.to_string(),
    }
}

/// AdamW with decoupled weight decay (Loshchilov & Hutter), moments kept by variable name.
struct AdamW {
    vars: Vec<(String, Var)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    step: usize,
    beta1: f64,
    beta2: f64,
    eps: f64,
    weight_decay: f64,
}

impl AdamW {
    fn new(varmap: &VarMap, weight_decay: f64) -> candle_core::Result<Self> {
        let data = varmap.data().lock().unwrap_or_else(|p| p.into_inner());
        let mut vars: Vec<(String, Var)> =
            data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let m = vars
            .iter()
            .map(|(_, v)| v.zeros_like())
            .collect::<candle_core::Result<_>>()?;
        let v = vars
            .iter()
            .map(|(_, v)| v.zeros_like())
            .collect::<candle_core::Result<_>>()?;
        Ok(AdamW {
            vars,
            m,
            v,
            step: 0,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay,
        })
    }

    fn apply(
        &mut self,
        grads: &candle_core::backprop::GradStore,
        lr: f64,
    ) -> candle_core::Result<()> {
        self.step += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let c1 = 1.0 - b1.powi(self.step as i32);
        let c2 = 1.0 - b2.powi(self.step as i32);
        for (i, (name, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let m = ((&self.m[i] * b1)? + (g * (1.0 - b1))?)?;
            let v = ((&self.v[i] * b2)? + (g.sqr()? * (1.0 - b2))?)?;
            let update = ((&m / c1)? / ((&v / c2)?.sqrt()? + self.eps)?)?;
            // Layer norms and biases are not decayed.
            let decay = if name.ends_with(".weight") && !name.contains("ln") {
                self.weight_decay
            } else {
                0.0
            };
            let next = ((var.as_tensor() * (1.0 - lr * decay))? - (update * lr)?)?;
            var.set(&next)?;
            self.m[i] = m;
            self.v[i] = v;
        }
        Ok(())
    }

    fn save(&self, path: &Path) -> candle_core::Result<()> {
        let mut map = HashMap::new();
        for (i, (name, _)) in self.vars.iter().enumerate() {
            map.insert(format!("m.{name}"), self.m[i].clone());
            map.insert(format!("v.{name}"), self.v[i].clone());
        }
        candle_core::safetensors::save(&map, path)
    }

    fn load(&mut self, path: &Path, step: usize) -> candle_core::Result<()> {
        let map = candle_core::safetensors::load(path, &Device::Cpu)?;
        for (i, (name, _)) in self.vars.iter().enumerate() {
            let get = |k: String| {
                map.get(&k)
                    .cloned()
                    .ok_or_else(|| candle_core::Error::Msg(format!("checkpoint lacks `{k}`")))
            };
            self.m[i] = get(format!("m.{name}"))?;
            self.v[i] = get(format!("v.{name}"))?;
        }
        self.step = step;
        Ok(())
    }
}

/// Re-initializes every variable from a generator seeded by `seed`: candle draws its initial values
/// from an unseeded thread RNG, which would make two runs of the same config differ. Same
/// distributions as candle's `linear`: weights Kaiming-normal (fan-in, ReLU gain), biases uniform in
/// ±1/√fan-in; layer norms keep their constant 1 / 0.
fn seeded_init(varmap: &VarMap, seed: u64) -> candle_core::Result<()> {
    use rand_distr::Distribution;
    let data = varmap.data().lock().unwrap_or_else(|p| p.into_inner());
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x1417_1a11);
    for name in names {
        if name.contains(".ln") || name.starts_with("ln") {
            continue;
        }
        let var = &data[name];
        let (values, shape): (Vec<f32>, Vec<usize>) =
            if let Some(stem) = name.strip_suffix(".weight") {
                let _ = stem;
                let dims = var.dims().to_vec();
                let fan_in = dims.get(1).copied().unwrap_or(1).max(1);
                let normal = rand_distr::Normal::new(0.0, (2.0 / fan_in as f64).sqrt())
                    .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
                let n: usize = dims.iter().product();
                (
                    (0..n).map(|_| normal.sample(&mut rng) as f32).collect(),
                    dims,
                )
            } else if let Some(stem) = name.strip_suffix(".bias") {
                let fan_in = data
                    .get(&format!("{stem}.weight"))
                    .and_then(|w| w.dims().get(1).copied())
                    .unwrap_or(1)
                    .max(1);
                let bound = 1.0 / (fan_in as f32).sqrt();
                let dims = var.dims().to_vec();
                let n: usize = dims.iter().product();
                (
                    (0..n).map(|_| rng.random_range(-bound..bound)).collect(),
                    dims,
                )
            } else {
                continue;
            };
        var.set(&Tensor::from_vec(values, shape, &Device::Cpu)?)?;
    }
    Ok(())
}

/// Learning rate at `step`: linear warm-up, then cosine decay to 1 % of the peak.
pub fn learning_rate(s: &TrainSettings, step: usize) -> f64 {
    if step < s.warmup {
        return s.lr * (step + 1) as f64 / s.warmup as f64;
    }
    let t = (step - s.warmup) as f64 / (s.steps.saturating_sub(s.warmup)).max(1) as f64;
    let floor = 0.01 * s.lr;
    floor + (s.lr - floor) * 0.5 * (1.0 + (std::f64::consts::PI * t.min(1.0)).cos())
}

/// One training example: a cloud, a prompt and the target mask, drawn for batch `step`, slot `slot`.
struct Example {
    points: Vec<P3>,
    target: Vec<f32>,
    prompt: String,
}

fn draw_example(
    samples: &[Sample],
    settings: &TrainSettings,
    n: usize,
    step: usize,
    slot: usize,
) -> Example {
    let mut rng = ChaCha8Rng::seed_from_u64(
        settings.seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ ((slot as u64) << 48),
    );
    loop {
        let s = &samples[rng.random_range(0..samples.len())];
        let visible = s.visible_parts(settings.min_part_points);
        if visible.is_empty() {
            continue;
        }
        let part = visible[rng.random_range(0..visible.len())];
        let prompts = data::training_prompts(&s.info, part);
        let prompt = prompts[rng.random_range(0..prompts.len())].clone();
        // n points: without replacement when the cloud has enough, else every point plus repeats.
        let mut idx: Vec<usize> = (0..s.points.len()).collect();
        if idx.len() >= n {
            for i in 0..n {
                let j = rng.random_range(i..idx.len());
                idx.swap(i, j);
            }
            idx.truncate(n);
        } else {
            while idx.len() < n {
                idx.push(rng.random_range(0..s.points.len()));
            }
        }
        // Augmentation: a turn about the vertical and 1 mm jitter (the sensor's noise is in the data).
        let (sin, cos) = rng
            .random_range(-std::f32::consts::PI..std::f32::consts::PI)
            .sin_cos();
        let points = idx
            .iter()
            .map(|&i| {
                let p = s.points[i];
                [
                    cos * p[0] - sin * p[1] + rng.random_range(-0.001..0.001),
                    sin * p[0] + cos * p[1] + rng.random_range(-0.001..0.001),
                    p[2] + rng.random_range(-0.001..0.001),
                ]
            })
            .collect();
        let target = idx
            .iter()
            .map(|&i| {
                if s.labels[i] as usize == part {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        return Example {
            points,
            target,
            prompt,
        };
    }
}

/// Every prompt a split's samples can give, for embedding ahead of training.
fn all_prompts(samples: &[Sample]) -> Vec<String> {
    let mut set = std::collections::BTreeSet::new();
    for s in samples {
        for p in 0..s.info.parts.len() {
            set.extend(data::training_prompts(&s.info, p));
            set.extend(data::eval_prompts(&s.info, p));
        }
    }
    set.into_iter().collect()
}

/// Renders the data set into `data_dir` unless its shards are already there.
pub fn ensure_data(
    config: &DataConfig,
    layout: &crate::model::scene::Layout,
    data_dir: &Path,
) -> Result<()> {
    let stamp = data_dir.join("data.json");
    let want = serde_json::to_string_pretty(config).unwrap_or_default();
    if crate::base::error::read_text(&stamp).ok().as_deref() == Some(want.as_str()) {
        return Ok(());
    }
    for split in Split::ALL {
        let t = std::time::Instant::now();
        let samples = data::generate_split(config, layout, split)?;
        data::write_shards(data_dir, split, &samples, config.shard_size)?;
        eprintln!(
            "data: {} {} clouds ({} points) in {:.1} s",
            split.name(),
            samples.len(),
            samples.iter().map(|s| s.points.len()).sum::<usize>(),
            t.elapsed().as_secs_f64()
        );
    }
    std::fs::write(&stamp, want).map_err(|source| Error::Write {
        path: stamp,
        source,
    })
}

/// What a training run did.
#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    pub steps: usize,
    pub resumed_from: usize,
    pub final_loss: f64,
    pub seconds: f64,
    pub model_dir: PathBuf,
}

/// Trains (or resumes) and writes a model directory to `out_dir`: config, weights, prompt embeddings,
/// and `checkpoint/` for resuming. Prompts are embedded through `embeddings` (cached in
/// `data_dir/prompts.safetensors`); `extra_prompts` (e.g. the shipped scenarios') are embedded too.
pub fn train(
    config: &TrainConfig,
    data_dir: &Path,
    out_dir: &Path,
    embeddings: &PromptEmbeddings,
    extra_prompts: &[String],
    progress: bool,
) -> Result<TrainReport> {
    let started = std::time::Instant::now();
    let train_samples = data::read_split(data_dir, Split::Train)?;
    let min_part = config.train.min_part_points;
    if !train_samples
        .iter()
        .any(|s| !s.visible_parts(min_part).is_empty())
    {
        return Err(Error::invalid(
            data_dir,
            "train shards",
            format!("at least one training cloud with a part of ≥ {min_part} points"),
        ));
    }
    let text_of = embed_prompts(data_dir, &train_samples, embeddings, extra_prompts)?;

    let device = Device::Cpu;
    let varmap = VarMap::new();
    let net = UniPartNet::new(
        config.model,
        VarBuilder::from_varmap(&varmap, DType::F32, &device),
    )
    .map_err(tensor_err)?;
    seeded_init(&varmap, config.train.seed).map_err(tensor_err)?;
    let mut opt = AdamW::new(&varmap, config.train.weight_decay).map_err(tensor_err)?;
    let ckpt = out_dir.join("checkpoint");
    std::fs::create_dir_all(&ckpt).map_err(|source| Error::Write {
        path: ckpt.clone(),
        source,
    })?;
    let state_path = ckpt.join("state.json");
    let start = resume(&ckpt, &varmap, &mut opt)?;

    let s = &config.train;
    let n = config.model.points;
    let bar = if progress {
        indicatif::ProgressBar::new(s.steps as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "train {bar:30} {pos}/{len} steps  loss {msg}  {elapsed_precise} (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_position(start as u64);
    let mut ema: Option<f64> = None;
    let save = |opt: &AdamW, step: usize| -> Result<()> {
        varmap
            .save(ckpt.join("weights.safetensors"))
            .map_err(|e| model_err(&ckpt, e))?;
        opt.save(&ckpt.join("adam.safetensors"))
            .map_err(|e| model_err(&ckpt, e))?;
        std::fs::write(&state_path, format!("{{\"step\": {step}}}")).map_err(|source| {
            Error::Write {
                path: state_path.clone(),
                source,
            }
        })
    };
    for step in start..s.steps {
        let examples: Vec<Example> = (0..s.batch)
            .into_par_iter()
            .map(|slot| draw_example(&train_samples, s, n, step, slot))
            .collect();
        let loss = train_step(&net, &mut opt, config, &examples, &text_of, step, &device)
            .map_err(tensor_err)?;
        if !loss.is_finite() {
            return Err(tensor_err(candle_core::Error::Msg(format!(
                "loss is {loss} at step {step}"
            ))));
        }
        let e = ema.map_or(loss, |e| 0.98 * e + 0.02 * loss);
        ema = Some(e);
        bar.set_message(format!("{e:.4}"));
        bar.inc(1);
        // Without a terminal the bar is invisible: a log line every 50 steps instead.
        if progress && bar.is_hidden() && (step + 1) % 50 == 0 {
            eprintln!(
                "train: step {}/{}  loss {e:.4}  lr {:.2e}  {:.0} s",
                step + 1,
                s.steps,
                learning_rate(s, step),
                started.elapsed().as_secs_f64()
            );
        }
        if (step + 1) % s.checkpoint_every.max(1) == 0 || step + 1 == s.steps {
            save(&opt, step + 1)?;
        }
    }
    bar.finish();

    write_model_dir(out_dir, &varmap, config, embeddings)?;
    Ok(TrainReport {
        steps: s.steps,
        resumed_from: start,
        final_loss: ema.unwrap_or(f64::NAN),
        seconds: started.elapsed().as_secs_f64(),
        model_dir: out_dir.to_path_buf(),
    })
}

/// Every prompt of the data's splits and `extra_prompts`, embedded (cached in
/// `data_dir/prompts.safetensors`).
fn embed_prompts(
    data_dir: &Path,
    train_samples: &[Sample],
    embeddings: &PromptEmbeddings,
    extra_prompts: &[String],
) -> Result<HashMap<String, Vec<f32>>> {
    let mut prompt_list = all_prompts(train_samples);
    for split in [Split::HeldOutInstances, Split::HeldOutCategories] {
        prompt_list.extend(all_prompts(&data::read_split(data_dir, split)?));
    }
    prompt_list.extend(extra_prompts.iter().cloned());
    let cached = data_dir.join("prompts.safetensors");
    if cached.is_file() {
        embeddings.load_file(&cached)?;
    }
    let mut text_of: HashMap<String, Vec<f32>> = HashMap::new();
    for p in &prompt_list {
        text_of.insert(p.clone(), embeddings.get(p)?);
    }
    write_embeddings(&cached, embeddings.encoder_name(), &embeddings.entries())?;
    Ok(text_of)
}

/// Loads the checkpoint in `ckpt` into `varmap` and `opt` when there is one; the step it resumes at.
fn resume(ckpt: &Path, varmap: &VarMap, opt: &mut AdamW) -> Result<usize> {
    let state_path = ckpt.join("state.json");
    let mut start = 0usize;
    if let Ok(text) = std::fs::read_to_string(&state_path) {
        #[derive(Deserialize)]
        struct State {
            step: usize,
        }
        let st: State = serde_json::from_str(&text).map_err(|e| model_err(&state_path, e))?;
        let mut vm = varmap.clone();
        vm.load(ckpt.join("weights.safetensors"))
            .map_err(|e| model_err(ckpt, e))?;
        opt.load(&ckpt.join("adam.safetensors"), st.step)
            .map_err(|e| model_err(ckpt, e))?;
        start = st.step;
        eprintln!("train: resuming at step {start} from {}", ckpt.display());
    }
    Ok(start)
}

/// One optimizer step on a batch of examples; the batch's loss.
fn train_step(
    net: &UniPartNet,
    opt: &mut AdamW,
    config: &TrainConfig,
    examples: &[Example],
    text_of: &HashMap<String, Vec<f32>>,
    step: usize,
    device: &Device,
) -> candle_core::Result<f64> {
    let (s, n) = (&config.train, config.model.points);
    let prepared: Vec<_> = examples
        .par_iter()
        .map(|e| prepare(&config.model, &e.points, None))
        .collect();
    let refs: Vec<_> = prepared.iter().collect();
    let batch = Batch::new(&refs, device)?;
    let text: Vec<f32> = examples
        .iter()
        .flat_map(|e| text_of[&e.prompt].clone())
        .collect();
    let text = Tensor::from_vec(text, (s.batch, config.model.text_dim), device)?;
    let target: Vec<f32> = examples
        .iter()
        .flat_map(|e| e.target.iter().copied())
        .collect();
    let target = Tensor::from_vec(target, (s.batch, n), device)?;
    let logits = net.forward(&batch, &text)?;
    let mut loss = model::bce_with_logits(&logits, &target)?;
    if s.dice_weight > 0.0 {
        loss = (loss + (model::dice_loss(&logits, &target)? * s.dice_weight)?)?;
    }
    let grads = loss.backward()?;
    opt.apply(&grads, learning_rate(s, step))?;
    loss.to_scalar::<f32>().map(|v| v as f64)
}

/// The model directory: weights, config, and the embeddings of every prompt seen.
fn write_model_dir(
    out_dir: &Path,
    varmap: &VarMap,
    config: &TrainConfig,
    embeddings: &PromptEmbeddings,
) -> Result<()> {
    let s = &config.train;
    varmap
        .save(out_dir.join("weights.safetensors"))
        .map_err(|e| model_err(out_dir, e))?;
    let file = ModelFile {
        model: config.model,
        encoder: embeddings.encoder_name().to_string(),
        threshold: s.threshold,
    };
    let cfg = out_dir.join("config.toml");
    std::fs::write(&cfg, toml::to_string(&file).unwrap_or_default()).map_err(|source| {
        Error::Write {
            path: cfg.clone(),
            source,
        }
    })?;
    let keep = embeddings.entries();
    write_embeddings(
        &out_dir.join("prompts.safetensors"),
        embeddings.encoder_name(),
        &keep,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_warms_up_then_decays_to_one_percent() {
        let s = TrainSettings {
            steps: 1000,
            warmup: 100,
            lr: 1e-3,
            ..Default::default()
        };
        assert!((learning_rate(&s, 0) - 1e-5).abs() < 1e-12);
        assert!((learning_rate(&s, 99) - 1e-3).abs() < 1e-12);
        assert!(learning_rate(&s, 500) < learning_rate(&s, 200));
        assert!((learning_rate(&s, 1000) - 1e-5).abs() < 1e-9);
    }
}
