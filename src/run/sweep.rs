//! A corruption sweep's episodes (`[settings.corruption]`, `--corrupt`): every episode of the scenario
//! once per listed kind × strength of oracle-mask corruption, and once uncorrupted unless `baseline =
//! false`. The corrupted copies keep the episode's seeds (same scene, same capture; only the mask
//! differs) and get the corruption's label as an id suffix (`…-p0-erode-0.005`).

use crate::base::error::{Error, Result};
use crate::episode::EpisodeSpec;
use crate::stage::segment::corrupt::{Corruption, CorruptionSweep};
use crate::stage::segment::SegmenterKind;

use super::scenario::derive_seed;

/// The sweep's episodes of `base` (uncorrupted specs), base episode by base episode.
pub fn expand(base: Vec<EpisodeSpec>, sweep: &CorruptionSweep) -> Vec<EpisodeSpec> {
    if sweep.is_empty() {
        return base;
    }
    let conditions = sweep.conditions();
    let mut specs = Vec::with_capacity(base.len() * (conditions.len() + 1));
    for spec in base {
        // An absent part has no mask to corrupt: its episode runs once, uncorrupted.
        let conditions = if spec.absent_part {
            &[][..]
        } else {
            &conditions[..]
        };
        for (kind, strength) in conditions {
            let corruption = Corruption {
                kind: *kind,
                strength: *strength,
                // Not the strength: one episode draws the same numbers at every strength (coupling).
                seed: derive_seed(&[&sweep.seed.to_string(), &spec.seed.to_string(), kind.name()]),
            };
            let mut corrupted = spec.clone();
            corrupted.episode_id = format!("{}-{}", spec.episode_id, corruption.label());
            corrupted.corruption = Some(corruption);
            specs.push(corrupted);
        }
        if sweep.baseline || spec.absent_part {
            specs.push(spec);
        }
    }
    specs
}

/// The uncorrupted episodes `specs` were expanded from, in their order.
pub fn base_of(specs: &[EpisodeSpec]) -> Vec<EpisodeSpec> {
    let mut seen = std::collections::BTreeSet::new();
    let mut base = Vec::new();
    for spec in specs {
        let mut b = spec.clone();
        if let Some(c) = b.corruption.take() {
            let suffix = format!("-{}", c.label());
            if let Some(id) = b.episode_id.strip_suffix(&suffix) {
                b.episode_id = id.to_string();
            }
        }
        if seen.insert(b.episode_id.clone()) {
            base.push(b);
        }
    }
    base
}

/// A sweep corrupts the oracle's mask: refused, naming `field`, for any other segmenter.
pub fn check_segmenter(
    path: &std::path::Path,
    field: &str,
    sweep: &CorruptionSweep,
    segmenter: SegmenterKind,
) -> Result<()> {
    if sweep.is_empty() || segmenter == SegmenterKind::Oracle {
        return Ok(());
    }
    Err(Error::invalid(
        path,
        field,
        format!(
            "corruptions of the oracle's mask, with segmenter \"oracle\"; this run's segmenter is \
             \"{}\" (a learned model's mask is corrupt enough)",
            segmenter.name()
        ),
    ))
}
