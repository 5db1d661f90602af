//! `partgrasp segmenter eval`: the paper's metric on the data engine's held-out splits.
//!
//! Per cloud, the IoU of the predicted mask with each of its annotated (visible) parts, averaged over
//! those parts; then averaged over clouds; ×100. Laid out like the paper's LangPart-1K table: cloud kind
//! (single view, whole object) × prompt form (`{part}`, `{part} of a {object}`), for held-out instances
//! of the training categories and for held-out categories, next to the oracle (checks the metric: 100)
//! and a geometric baseline that answers every prompt with the whole object.

use rayon::prelude::*;
use serde::Serialize;

use super::data::{eval_prompts, CloudKind, Sample, Split};
use crate::base::error::Result;
use crate::stage::segment::unipart::NativeSegmenter;

/// What produces the masks.
pub enum Method<'a> {
    Native(&'a NativeSegmenter),
    /// Ground truth: must score 100.
    Oracle,
    /// Every point, whatever the prompt: IoU = the part's share of the cloud.
    WholeObject,
}

impl Method<'_> {
    pub fn name(&self) -> &'static str {
        match self {
            Method::Native(_) => "native",
            Method::Oracle => "oracle",
            Method::WholeObject => "whole-object baseline",
        }
    }

    fn mask(&self, sample: &Sample, part: usize, prompt: &str) -> Result<Vec<bool>> {
        Ok(match self {
            Method::Native(seg) => seg
                .scores(&sample.points, prompt)?
                .into_iter()
                .map(|s| s > seg.threshold())
                .collect(),
            Method::Oracle => sample.labels.iter().map(|&l| l as usize == part).collect(),
            Method::WholeObject => vec![true; sample.points.len()],
        })
    }
}

pub fn iou(pred: &[bool], truth: &[bool]) -> f64 {
    let (mut inter, mut union) = (0usize, 0usize);
    for (&p, &t) in pred.iter().zip(truth) {
        inter += (p && t) as usize;
        union += (p || t) as usize;
    }
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

/// One cell group of the table.
#[derive(Debug, Clone, Serialize)]
pub struct EvalRow {
    pub method: String,
    pub split: Split,
    pub kind: CloudKind,
    pub clouds: usize,
    /// mIoU ×100 with `{part}` prompts, then with `{part} of a {object}`.
    pub miou_part: f64,
    pub miou_part_of_object: f64,
}

/// Scores `method` on `samples` of one split, grouped by cloud kind. Parts need `min_part_points`.
pub fn evaluate(
    method: &Method,
    split: Split,
    samples: &[Sample],
    min_part_points: usize,
) -> Result<Vec<EvalRow>> {
    // Per cloud: (kind, mean IoU per prompt form), or None for a cloud without a visible part.
    type CloudScore = Option<(CloudKind, [f64; 2])>;
    let per_cloud: Vec<Result<CloudScore>> = samples
        .par_iter()
        .map(|s| {
            let parts = s.visible_parts(min_part_points);
            if parts.is_empty() {
                return Ok(None);
            }
            let mut sum = [0.0; 2];
            for &p in &parts {
                let truth: Vec<bool> = s.labels.iter().map(|&l| l as usize == p).collect();
                for (f, prompt) in eval_prompts(&s.info, p).iter().enumerate() {
                    sum[f] += iou(&method.mask(s, p, prompt)?, &truth);
                }
            }
            let n = parts.len() as f64;
            Ok(Some((s.info.kind, [sum[0] / n, sum[1] / n])))
        })
        .collect();
    let mut rows = Vec::new();
    for kind in [CloudKind::SingleView, CloudKind::WholeObject] {
        let (mut n, mut acc) = (0usize, [0.0; 2]);
        for c in &per_cloud {
            if let Some((k, v)) = c
                .as_ref()
                .map_err(|e| crate::base::error::Error::Segmenter {
                    segmenter: method.name().into(),
                    message: e.to_string(),
                })?
            {
                if *k == kind {
                    n += 1;
                    acc[0] += v[0];
                    acc[1] += v[1];
                }
            }
        }
        let d = n.max(1) as f64;
        rows.push(EvalRow {
            method: method.name().into(),
            split,
            kind,
            clouds: n,
            miou_part: 100.0 * acc[0] / d,
            miou_part_of_object: 100.0 * acc[1] / d,
        });
    }
    Ok(rows)
}

/// The table as Markdown, rows in the order given.
pub fn markdown(rows: &[EvalRow]) -> String {
    let mut s = String::from(
        "| method | split | cloud | clouds | `{part}` | `{part} of a {object}` |\n|---|---|---|---:|---:|---:|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.1} | {:.1} |\n",
            r.method,
            match r.split {
                Split::Train => "train",
                Split::HeldOutInstances => "held-out instances",
                Split::HeldOutCategories => "held-out categories",
            },
            match r.kind {
                CloudKind::SingleView => "single view",
                CloudKind::WholeObject => "whole object",
            },
            r.clouds,
            r.miou_part,
            r.miou_part_of_object
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_of_disjoint_equal_and_empty_masks() {
        assert_eq!(iou(&[true, false], &[false, true]), 0.0);
        assert_eq!(iou(&[true, true, false], &[true, true, false]), 1.0);
        assert_eq!(
            iou(&[true, true, false, false], &[true, false, false, false]),
            0.5
        );
        assert_eq!(iou(&[false], &[false]), 1.0);
    }
}
