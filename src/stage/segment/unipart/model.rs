//! The UniPart architecture (as the paper describes it; its code is not public) in `candle`:
//!
//! 1. the cloud, normalized to the unit sphere ([`Normalization`]), is subsampled to `points`;
//! 2. farthest point sampling picks `seeds` centres; each gathers its `group_size` nearest points;
//! 3. a mini-PointNet (shared MLP on seed-relative coordinates, max-pool) turns a group into a token,
//!    and an MLP of the seed centre is added as its positional embedding;
//! 4. `layers` pre-LN Transformer blocks; before every block the text embedding, through that layer's
//!    own linear projection, is **added to every token** (the paper's best fusion, 33.56 mIoU vs 30.31
//!    for concatenation);
//! 5. a PointNet++ feature-propagation decoder interpolates token features back to every input point
//!    (three nearest seeds, inverse squared distance), joins a per-point embedding and the projected
//!    text, and an MLP gives one logit per point; sigmoid → mask.
//!
//! Layer norm is written with differentiable tensor ops: candle's fused layer norm has no backward.

#[cfg(test)]
use candle_core::DType;
use candle_core::{Device, Module, Tensor, D};
use candle_nn::{linear, Linear, VarBuilder};
use serde::{Deserialize, Serialize};

use super::geometry::{
    farthest_point_sampling, interpolation_weights, knn_groups, Normalization, P3,
};

/// Sizes of the network. The `small` config is the one trained and shipped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Points the encoder sees (the cloud is subsampled to this; every point is decoded).
    pub points: usize,
    /// FPS seeds = tokens.
    pub seeds: usize,
    /// Points per kNN group.
    pub group_size: usize,
    /// Token width.
    pub dim: usize,
    pub layers: usize,
    pub heads: usize,
    /// Hidden width of each block's MLP.
    pub mlp_hidden: usize,
    /// Width of the frozen text encoder's embedding.
    pub text_dim: usize,
    /// Seed-relative coordinates are multiplied by this before the mini-PointNet: groups span ~0.1 of
    /// the unit sphere, and unit-scale inputs train faster.
    pub local_scale: f32,
}

impl ModelConfig {
    pub fn small() -> Self {
        ModelConfig {
            points: 2048,
            seeds: 128,
            group_size: 32,
            dim: 128,
            layers: 4,
            heads: 4,
            mlp_hidden: 256,
            text_dim: 384,
            local_scale: 8.0,
        }
    }

    /// Checks the sizes; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let positive = [
            ("points", self.points),
            ("seeds", self.seeds),
            ("group_size", self.group_size),
            ("dim", self.dim),
            ("layers", self.layers),
            ("heads", self.heads),
            ("mlp_hidden", self.mlp_hidden),
            ("text_dim", self.text_dim),
        ];
        for (f, v) in positive {
            if v == 0 {
                return Err((f, "must be at least 1".into()));
            }
        }
        if !self.dim.is_multiple_of(self.heads) {
            return Err(("heads", format!("must divide dim = {}", self.dim)));
        }
        if self.seeds > self.points {
            return Err(("seeds", format!("must be ≤ points = {}", self.points)));
        }
        if !(self.local_scale.is_finite() && self.local_scale > 0.0) {
            return Err(("local_scale", "must be a positive number".into()));
        }
        Ok(())
    }
}

/// One cloud's indices, computed outside the graph ([`prepare`]).
#[derive(Debug, Clone)]
pub struct Prepared {
    /// Every point to decode, normalized.
    pub xyz: Vec<P3>,
    /// Seeds, as indices into `xyz`.
    pub seeds: Vec<usize>,
    /// `seeds × group_size` indices into `xyz`.
    pub groups: Vec<usize>,
    /// `xyz.len() × 3` seed indices and weights.
    pub interp_idx: Vec<usize>,
    pub interp_w: Vec<f32>,
}

/// Normalizes `points`, subsamples the encoder's points (`subsample`: indices, or an even stride when
/// None), runs FPS and the kNN groups over them, and the interpolation from seeds to every point.
pub fn prepare(config: &ModelConfig, points: &[P3], subsample: Option<&[usize]>) -> Prepared {
    let xyz = Normalization::of(points).apply(points);
    let encoder_idx: Vec<usize> = match subsample {
        Some(s) => s.to_vec(),
        None if xyz.len() <= config.points => (0..xyz.len()).collect(),
        None => (0..config.points)
            .map(|i| i * xyz.len() / config.points)
            .collect(),
    };
    let encoder_pts: Vec<P3> = encoder_idx.iter().map(|&i| xyz[i]).collect();
    let seeds_local = farthest_point_sampling(&encoder_pts, config.seeds);
    let seed_pts: Vec<P3> = seeds_local.iter().map(|&i| encoder_pts[i]).collect();
    let groups = knn_groups(&encoder_pts, &seed_pts, config.group_size)
        .into_iter()
        .map(|i| encoder_idx[i])
        .collect();
    let (interp_idx, interp_w) = interpolation_weights(&xyz, &seed_pts);
    Prepared {
        seeds: seeds_local.into_iter().map(|i| encoder_idx[i]).collect(),
        xyz,
        groups,
        interp_idx,
        interp_w,
    }
}

/// A batch of prepared clouds with the same point and seed counts, as tensors.
pub struct Batch {
    pub xyz: Tensor,
    seed_idx: Tensor,
    group_idx: Tensor,
    interp_idx: Tensor,
    interp_w: Tensor,
    pub batch: usize,
    pub points: usize,
}

impl Batch {
    /// Stacks clouds; every one must have the same number of points and seeds (the trainer samples a
    /// fixed count; inference runs one cloud at a time).
    pub fn new(items: &[&Prepared], device: &Device) -> candle_core::Result<Self> {
        let b = items.len();
        let n = items.first().map_or(0, |p| p.xyz.len());
        let s = items.first().map_or(0, |p| p.seeds.len());
        if items.iter().any(|p| p.xyz.len() != n || p.seeds.len() != s) {
            return Err(candle_core::Error::Msg(
                "batch items differ in point or seed count".into(),
            ));
        }
        let mut xyz: Vec<f32> = Vec::with_capacity(b * n * 3);
        let (mut seed_idx, mut group_idx, mut interp_idx, mut interp_w) = (
            Vec::<u32>::new(),
            Vec::<u32>::new(),
            Vec::<u32>::new(),
            Vec::<f32>::new(),
        );
        for (bi, p) in items.iter().enumerate() {
            xyz.extend(p.xyz.iter().flatten());
            seed_idx.extend(p.seeds.iter().map(|&i| (bi * n + i) as u32));
            group_idx.extend(p.groups.iter().map(|&i| (bi * n + i) as u32));
            interp_idx.extend(p.interp_idx.iter().map(|&i| (bi * s + i) as u32));
            interp_w.extend(&p.interp_w);
        }
        let gl = group_idx.len();
        Ok(Batch {
            xyz: Tensor::from_vec(xyz, (b, n, 3), device)?,
            seed_idx: Tensor::from_vec(seed_idx, b * s, device)?,
            group_idx: Tensor::from_vec(group_idx, gl, device)?,
            interp_idx: Tensor::from_vec(interp_idx, b * n * 3, device)?,
            interp_w: Tensor::from_vec(interp_w, (b, n, 3, 1), device)?,
            batch: b,
            points: n,
        })
    }
}

/// A linear layer applied over the last dimension as one 2-D matrix product: candle's `Linear` on a
/// 3-D or 4-D input broadcasts the weight per batch, and its backward then costs ~4× more.
fn dense(layer: &Linear, x: &Tensor) -> candle_core::Result<Tensor> {
    let dims = x.dims().to_vec();
    let (last, lead) = dims.split_last().map_or((0, &[][..]), |(l, r)| (*l, r));
    let rows: usize = lead.iter().product();
    let y = layer.forward(&x.reshape((rows, last))?)?;
    let mut out = lead.to_vec();
    out.push(y.dim(1)?);
    y.reshape(out)
}

struct LayerNorm {
    weight: Tensor,
    bias: Tensor,
}

impl LayerNorm {
    fn new(dim: usize, vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(LayerNorm {
            weight: vb.get_with_hints(dim, "weight", candle_nn::Init::Const(1.0))?,
            bias: vb.get_with_hints(dim, "bias", candle_nn::Init::Const(0.0))?,
        })
    }
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        candle_nn::ops::layer_norm_slow(x, &self.weight, &self.bias, 1e-5)
    }
}

struct Block {
    text: Linear,
    ln1: LayerNorm,
    qkv: Linear,
    proj: Linear,
    ln2: LayerNorm,
    fc1: Linear,
    fc2: Linear,
    heads: usize,
}

impl Block {
    fn new(c: &ModelConfig, vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(Block {
            text: linear(c.text_dim, c.dim, vb.pp("text"))?,
            ln1: LayerNorm::new(c.dim, vb.pp("ln1"))?,
            qkv: linear(c.dim, 3 * c.dim, vb.pp("qkv"))?,
            proj: linear(c.dim, c.dim, vb.pp("proj"))?,
            ln2: LayerNorm::new(c.dim, vb.pp("ln2"))?,
            fc1: linear(c.dim, c.mlp_hidden, vb.pp("fc1"))?,
            fc2: linear(c.mlp_hidden, c.dim, vb.pp("fc2"))?,
            heads: c.heads,
        })
    }

    /// Text injection: every token gets the same projected text vector.
    fn inject(&self, x: &Tensor, text: &Tensor) -> candle_core::Result<Tensor> {
        x.broadcast_add(&self.text.forward(text)?.unsqueeze(1)?)
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let (b, s, d) = x.dims3()?;
        let hd = d / self.heads;
        let qkv = dense(&self.qkv, &self.ln1.forward(x)?)?
            .reshape((b, s, 3, self.heads, hd))?
            .permute((2, 0, 3, 1, 4))?;
        let q = qkv.get(0)?.contiguous()?;
        let k = qkv.get(1)?.contiguous()?;
        let v = qkv.get(2)?.contiguous()?;
        let att = (q.matmul(&k.t()?)? / (hd as f64).sqrt())?;
        let att = candle_nn::ops::softmax(&att, D::Minus1)?;
        let y = att.matmul(&v)?.transpose(1, 2)?.reshape((b, s, d))?;
        let x = (x + dense(&self.proj, &y)?)?;
        let h = dense(
            &self.fc2,
            &dense(&self.fc1, &self.ln2.forward(&x)?)?.gelu()?,
        )?;
        x + h
    }
}

/// The network. Build with [`UniPartNet::new`] from a `VarBuilder` (random init in a `VarMap` for
/// training, or the shipped safetensors).
pub struct UniPartNet {
    pub config: ModelConfig,
    pn1: Linear,
    pn2: Linear,
    pn3: Linear,
    pos1: Linear,
    pos2: Linear,
    blocks: Vec<Block>,
    ln_f: LayerNorm,
    pt1: Linear,
    dec_text: Linear,
    dec1: Linear,
    dec2: Linear,
    dec3: Linear,
}

/// The per-layer tokens, for tests and inspection: `injected[l]` is the input of block `l` right after
/// the text was added, `out[l]` its output.
pub struct Trace {
    pub injected: Vec<Tensor>,
    pub out: Vec<Tensor>,
}

impl UniPartNet {
    pub fn new(config: ModelConfig, vb: VarBuilder) -> candle_core::Result<Self> {
        let c = &config;
        let blocks = (0..c.layers)
            .map(|l| Block::new(c, vb.pp(format!("blocks.{l}"))))
            .collect::<candle_core::Result<_>>()?;
        Ok(UniPartNet {
            pn1: linear(3, 64, vb.pp("tokenizer.fc1"))?,
            pn2: linear(64, 128, vb.pp("tokenizer.fc2"))?,
            pn3: linear(128, c.dim, vb.pp("tokenizer.fc3"))?,
            pos1: linear(3, 128, vb.pp("pos.fc1"))?,
            pos2: linear(128, c.dim, vb.pp("pos.fc2"))?,
            blocks,
            ln_f: LayerNorm::new(c.dim, vb.pp("ln_f"))?,
            pt1: linear(3, 64, vb.pp("decoder.point"))?,
            dec_text: linear(c.text_dim, 128, vb.pp("decoder.text"))?,
            dec1: linear(c.dim + 64, 128, vb.pp("decoder.fc1"))?,
            dec2: linear(128, 64, vb.pp("decoder.fc2"))?,
            dec3: linear(64, 1, vb.pp("decoder.fc3"))?,
            config,
        })
    }

    /// Per-point logits `[batch, points]` for text embeddings `[batch, text_dim]`.
    pub fn forward(&self, batch: &Batch, text: &Tensor) -> candle_core::Result<Tensor> {
        self.forward_traced(batch, text, None)
    }

    pub fn forward_traced(
        &self,
        batch: &Batch,
        text: &Tensor,
        mut trace: Option<&mut Trace>,
    ) -> candle_core::Result<Tensor> {
        let (b, n) = (batch.batch, batch.points);
        let s = batch.seed_idx.dim(0)? / b.max(1);
        let k = batch.group_idx.dim(0)? / (b * s).max(1);
        let flat = batch.xyz.reshape((b * n, 3))?;
        let seeds = flat.index_select(&batch.seed_idx, 0)?.reshape((b, s, 3))?;
        let grouped = flat
            .index_select(&batch.group_idx, 0)?
            .reshape((b, s, k, 3))?;
        let local =
            (grouped.broadcast_sub(&seeds.unsqueeze(2)?)? * self.config.local_scale as f64)?;
        let h = dense(&self.pn1, &local)?.relu()?;
        let h = dense(&self.pn2, &h)?.relu()?.max(2)?;
        let tokens = dense(&self.pn3, &h)?;
        let pos = dense(&self.pos2, &dense(&self.pos1, &seeds)?.gelu()?)?;
        let mut x = (tokens + pos)?;
        for blk in &self.blocks {
            x = blk.inject(&x, text)?;
            if let Some(t) = trace.as_deref_mut() {
                t.injected.push(x.clone());
            }
            x = blk.forward(&x)?;
            if let Some(t) = trace.as_deref_mut() {
                t.out.push(x.clone());
            }
        }
        let x = self.ln_f.forward(&x)?;
        let d = self.config.dim;
        let feat = x
            .reshape((b * s, d))?
            .index_select(&batch.interp_idx, 0)?
            .reshape((b, n, 3, d))?
            .broadcast_mul(&batch.interp_w)?
            .sum(2)?;
        // Per-point layers use ReLU: over every point its backward is a fraction of GELU's.
        let pt = dense(&self.pt1, &batch.xyz)?.relu()?;
        let h = dense(&self.dec1, &Tensor::cat(&[feat, pt], 2)?)?
            .broadcast_add(&self.dec_text.forward(text)?.unsqueeze(1)?)?
            .relu()?;
        let h = dense(&self.dec2, &h)?.relu()?;
        dense(&self.dec3, &h)?.squeeze(2)
    }
}

/// Binary cross-entropy on logits, written in the stable form max(x, 0) − x·y + log(1 + e^−|x|);
/// candle's helper takes the log of a sigmoid, which overflows for confident logits.
pub fn bce_with_logits(logits: &Tensor, target: &Tensor) -> candle_core::Result<Tensor> {
    let pos = logits.relu()?;
    let softplus = (logits.abs()?.neg()?.exp()? + 1.0)?.log()?;
    ((pos - (logits * target)?)? + softplus)?.mean_all()
}

/// Soft Dice loss per cloud, averaged: 1 − 2|p∩y| / (|p| + |y|).
pub fn dice_loss(logits: &Tensor, target: &Tensor) -> candle_core::Result<Tensor> {
    let p = candle_nn::ops::sigmoid(logits)?;
    let inter = (&p * target)?.sum(1)?;
    let total = (p.sum(1)? + target.sum(1)?)?;
    let dice = ((inter * 2.0)? + 1.0)?.div(&(total + 1.0)?)?;
    dice.mean_all()?.affine(-1.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_nn::VarMap;

    /// The largest |value| of a tensor.
    fn max_abs(t: &Tensor) -> f32 {
        t.abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    }

    fn tiny() -> ModelConfig {
        ModelConfig {
            points: 64,
            seeds: 8,
            group_size: 8,
            dim: 16,
            layers: 3,
            heads: 2,
            mlp_hidden: 32,
            text_dim: 6,
            local_scale: 8.0,
        }
    }

    fn cloud(n: usize) -> Vec<P3> {
        (0..n)
            .map(|i| {
                let t = i as f32 * 0.61;
                [t.sin(), t.cos() * 0.5, (i % 9) as f32 * 0.05]
            })
            .collect()
    }

    #[test]
    fn text_is_added_to_every_token_at_every_layer() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let net = UniPartNet::new(tiny(), VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        let prep = prepare(&net.config, &cloud(100), None);
        let batch = Batch::new(&[&prep], &dev).unwrap();
        let t1 = Tensor::new(&[[1.0f32, 0.0, 0.5, 0.0, 0.0, -1.0]], &dev).unwrap();
        let t2 = Tensor::new(&[[0.0f32, 1.0, 0.0, 0.3, 0.0, 0.2]], &dev).unwrap();
        let run = |t: &Tensor| {
            let mut tr = Trace {
                injected: vec![],
                out: vec![],
            };
            let logits = net.forward_traced(&batch, t, Some(&mut tr)).unwrap();
            (tr, logits)
        };
        let (a, la) = run(&t1);
        let (b, lb) = run(&t2);
        assert_eq!(a.injected.len(), 3);
        for l in 0..3 {
            let diff = (&a.out[l] - &b.out[l]).unwrap().abs().unwrap();
            let min_token_change = diff
                .max(2)
                .unwrap()
                .flatten_all()
                .unwrap()
                .min(0)
                .unwrap()
                .to_scalar::<f32>()
                .unwrap();
            assert!(
                min_token_change > 1e-6,
                "layer {l}: a token ignored the prompt"
            );
        }
        // At block 0 the tokens are the same geometry plus the text: the difference between two prompts
        // is one vector, W0·(t1 − t2), identical for every token (additive fusion, nothing else).
        let d0 = (&a.injected[0] - &b.injected[0]).unwrap();
        let first = d0.narrow(1, 0, 1).unwrap();
        let spread = max_abs(&d0.broadcast_sub(&first).unwrap());
        assert!(
            spread < 1e-5,
            "text injection differs across tokens by {spread}"
        );
        let changed = (la - lb)
            .unwrap()
            .abs()
            .unwrap()
            .max(1)
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert!(changed[0] > 0.0);
    }

    #[test]
    fn every_point_is_decoded_and_batches_match_single_clouds() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let net = UniPartNet::new(tiny(), VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        let (c1, c2) = (
            cloud(120),
            cloud(120)
                .iter()
                .map(|p| [p[1], p[0], p[2]])
                .collect::<Vec<_>>(),
        );
        let (p1, p2) = (
            prepare(&net.config, &c1, None),
            prepare(&net.config, &c2, None),
        );
        // The encoder sees 64 points; all 120 are decoded.
        assert_eq!(p1.xyz.len(), 120);
        assert!(p1.groups.iter().all(|&i| i < 120));
        let t = Tensor::new(&[[0.3f32, 0.1, 0.0, 0.0, 0.2, 0.0]], &dev).unwrap();
        let single = net.forward(&Batch::new(&[&p2], &dev).unwrap(), &t).unwrap();
        let both = net
            .forward(
                &Batch::new(&[&p1, &p2], &dev).unwrap(),
                &Tensor::cat(&[&t, &t], 0).unwrap(),
            )
            .unwrap();
        assert_eq!(both.dims(), &[2, 120]);
        let err = max_abs(&(both.get(1).unwrap() - single.get(0).unwrap()).unwrap());
        assert!(
            err < 1e-5,
            "batched cloud differs from the same cloud alone by {err}"
        );
    }

    #[test]
    fn losses_are_small_for_right_and_large_for_wrong_logits() {
        let dev = Device::Cpu;
        let y = Tensor::new(&[[1.0f32, 0.0, 1.0, 0.0]], &dev).unwrap();
        let right = Tensor::new(&[[30.0f32, -30.0, 30.0, -30.0]], &dev).unwrap();
        let wrong = right.neg().unwrap();
        let b = |x: &Tensor| bce_with_logits(x, &y).unwrap().to_scalar::<f32>().unwrap();
        assert!(b(&right) < 1e-6);
        assert!((b(&wrong) - 30.0).abs() < 1e-3, "stable for large logits");
        let d = |x: &Tensor| dice_loss(x, &y).unwrap().to_scalar::<f32>().unwrap();
        assert!(d(&right) < 1e-3 && d(&wrong) > 0.6);
    }
}
