//! Controlled corruption of the oracle's mask: how much grasp success does a mask of IoU 0.7 cost, and
//! which kind of error hurts (issue 40)? Each [`CorruptionKind`] is one error a part segmenter makes,
//! with one strength and a seed; the achieved IoU is what the episode records as `seg_iou`.
//!
//! The corruptions act on the observed cloud, as a point-cloud segmenter's errors do:
//! - `erode` / `dilate` (a distance, m): morphological erosion and dilation on the sampled surface. A
//!   mask point survives erosion by d when every cloud point within d of it is in the mask; dilation
//!   adds every cloud point within d of a mask point. On a cloud, erosion therefore retreats from the
//!   neighbouring surfaces (the body where a handle joins it, the blade), not from a silhouette against
//!   empty space: that is where a point-cloud segmenter's boundary errors are.
//! - `bleed` (m): dilation restricted to one distractor part, the other part with the most points near
//!   the true part (a mug's body, a knife's blade): "the mask bleeds onto the body".
//! - `dropout` (a fraction): each mask point dropped with that probability.
//! - `shift` (m): the mask moved rigidly by that distance in a seeded horizontal direction: each cloud
//!   point takes the label of the cloud point it lands on when moved back.
//! - `truncate` (a fraction): that fraction of the mask cut off along its principal axis, from a seeded
//!   end: "the mask covers half the handle".
//! - `swap` (a probability): with that probability the mask is a wrong part's (a seeded choice among
//!   the other parts in view); otherwise the true one.
//!
//! Coupled across strengths: one episode draws the same random numbers at every strength of a kind
//! (the seed does not depend on the strength), so a stronger corruption of every kind but `shift`
//! contains the weaker one and the achieved IoU falls monotonically with the strength, episode by
//! episode; the curve's differences are the strength's, not the dice's.
//!
//! This reads ground truth and is applied only to the oracle's mask, never to a learned segmenter's.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::base::neighbors::VoxelGrid;
use crate::model::observation::{GroundTruth, PartMask, PointCloud};

/// One kind of segmentation error.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum CorruptionKind {
    Erode,
    Dilate,
    Bleed,
    Dropout,
    Shift,
    Truncate,
    Swap,
}

/// How a kind's strength is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StrengthUnit {
    /// Metres, at most [`MAX_DISTANCE`].
    Distance,
    /// A fraction or probability in [0, 1].
    Fraction,
}

/// The largest distance strength (m): 10 cm moves a mask off any grasp20 part.
pub const MAX_DISTANCE: f64 = 0.1;

impl CorruptionKind {
    pub const ALL: [CorruptionKind; 7] = [
        CorruptionKind::Erode,
        CorruptionKind::Dilate,
        CorruptionKind::Bleed,
        CorruptionKind::Dropout,
        CorruptionKind::Shift,
        CorruptionKind::Truncate,
        CorruptionKind::Swap,
    ];

    pub fn name(&self) -> &'static str {
        match self {
            CorruptionKind::Erode => "erode",
            CorruptionKind::Dilate => "dilate",
            CorruptionKind::Bleed => "bleed",
            CorruptionKind::Dropout => "dropout",
            CorruptionKind::Shift => "shift",
            CorruptionKind::Truncate => "truncate",
            CorruptionKind::Swap => "swap",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    pub fn unit(&self) -> StrengthUnit {
        match self {
            CorruptionKind::Erode
            | CorruptionKind::Dilate
            | CorruptionKind::Bleed
            | CorruptionKind::Shift => StrengthUnit::Distance,
            CorruptionKind::Dropout | CorruptionKind::Truncate | CorruptionKind::Swap => {
                StrengthUnit::Fraction
            }
        }
    }

    /// Whether `strength` is one this kind takes; `Err` says what it takes.
    pub fn check_strength(&self, strength: f64) -> Result<(), String> {
        let (hi, what) = match self.unit() {
            StrengthUnit::Distance => (MAX_DISTANCE, "a distance in metres"),
            StrengthUnit::Fraction => (1.0, "a fraction"),
        };
        if strength.is_finite() && (0.0..=hi).contains(&strength) {
            Ok(())
        } else {
            Err(format!(
                "{} takes {what} in [0, {hi}], not {strength}",
                self.name()
            ))
        }
    }
}

/// One corruption applied to an episode's oracle mask.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Corruption {
    pub kind: CorruptionKind,
    pub strength: f64,
    /// Seeds the corruption's random draws; the same at every strength of the kind (module doc).
    pub seed: u64,
}

impl Corruption {
    /// `erode-0.005`: the suffix of a corrupted episode's id.
    pub fn label(&self) -> String {
        format!("{}-{}", self.kind.name(), self.strength)
    }
}

/// A corrupted mask and the other part it used (`bleed`'s distractor, `swap`'s wrong part).
#[derive(Debug, Clone, PartialEq)]
pub struct Corrupted {
    pub mask: PartMask,
    pub other_part: Option<u16>,
}

/// How near the true part a distractor's points count (m): a handle's joint with the body.
const DISTRACTOR_REACH: f64 = 0.02;

/// `mask` (the oracle's mask of `target`) corrupted by `c`.
pub fn corrupt(
    mask: &PartMask,
    cloud: &PointCloud,
    truth: &GroundTruth,
    target: u16,
    c: &Corruption,
) -> Corrupted {
    let pts = &cloud.points;
    let mut rng = ChaCha8Rng::seed_from_u64(c.seed);
    // Every kind draws the same sequence in the same order, so seeds mean the same thing for all.
    let (u_swap, u_choice, u_sign, angle): (f64, f64, f64, f64) = (
        rng.random(),
        rng.random(),
        rng.random(),
        rng.random::<f64>() * std::f64::consts::TAU,
    );
    let d = c.strength;
    let mut other_part = None;
    let out = match c.kind {
        CorruptionKind::Erode => erode(pts, &mask.mask, d),
        CorruptionKind::Dilate => dilate(pts, &mask.mask, d, |_| true),
        CorruptionKind::Bleed => {
            other_part = distractor(pts, truth, target);
            match other_part {
                Some(p) => dilate(pts, &mask.mask, d, |j| truth.part_of_point[j] == Some(p)),
                None => mask.mask.clone(),
            }
        }
        CorruptionKind::Dropout => mask
            .mask
            .iter()
            .map(|&m| {
                let u: f64 = rng.random();
                m && u >= d
            })
            .collect(),
        CorruptionKind::Shift => shift(
            pts,
            &mask.mask,
            d * Vector3::new(angle.cos(), angle.sin(), 0.0),
        ),
        CorruptionKind::Truncate => truncate(pts, &mask.mask, d, u_sign < 0.5),
        CorruptionKind::Swap => {
            let others = visible_parts(truth, target);
            let wrong = (!others.is_empty())
                .then(|| others[((u_choice * others.len() as f64) as usize).min(others.len() - 1)]);
            if u_swap < d {
                other_part = wrong;
                let wrong = wrong.map(Some);
                truth
                    .part_of_point
                    .iter()
                    .map(|p| wrong == Some(*p))
                    .collect()
            } else {
                mask.mask.clone()
            }
        }
    };
    Corrupted {
        mask: PartMask { mask: out },
        other_part,
    }
}

/// Mask points whose every cloud neighbour within `d` is in the mask.
fn erode(pts: &[nalgebra::Point3<f64>], mask: &[bool], d: f64) -> Vec<bool> {
    let outside: Vec<_> = pts
        .iter()
        .zip(mask)
        .filter(|(_, m)| !**m)
        .map(|(p, _)| *p)
        .collect();
    let grid = VoxelGrid::new(&outside, d.max(1e-3));
    pts.iter()
        .zip(mask)
        .map(|(p, &m)| {
            let mut near = false;
            if m {
                grid.for_each_within(&outside, p, d, |_| near = true);
            }
            m && !near
        })
        .collect()
}

/// The mask plus every point `j` with `admit(j)` within `d` of a mask point.
fn dilate(
    pts: &[nalgebra::Point3<f64>],
    mask: &[bool],
    d: f64,
    admit: impl Fn(usize) -> bool,
) -> Vec<bool> {
    let inside: Vec<_> = pts
        .iter()
        .zip(mask)
        .filter(|(_, m)| **m)
        .map(|(p, _)| *p)
        .collect();
    let grid = VoxelGrid::new(&inside, d.max(1e-3));
    pts.iter()
        .enumerate()
        .map(|(j, p)| {
            if mask[j] {
                return true;
            }
            let mut near = false;
            if admit(j) {
                grid.for_each_within(&inside, p, d, |_| near = true);
            }
            near
        })
        .collect()
}

/// Each point takes the label of the cloud point nearest to it moved back by `t`, when one lies
/// within the cloud's spacing (else it is off the mask: it came from nothing the mask covered).
fn shift(pts: &[nalgebra::Point3<f64>], mask: &[bool], t: Vector3<f64>) -> Vec<bool> {
    if t.norm() == 0.0 {
        return mask.to_vec();
    }
    let tol = 1.5 * median_spacing(pts);
    let grid = VoxelGrid::new(pts, tol.max(1e-3));
    pts.iter()
        .map(|p| {
            let from = p - t;
            let mut best: Option<(f64, usize)> = None;
            grid.for_each_within(pts, &from, tol, |j| {
                let dist = (pts[j] - from).norm_squared();
                if best.is_none_or(|(bd, bj)| dist < bd || (dist == bd && j < bj)) {
                    best = Some((dist, j));
                }
            });
            best.is_some_and(|(_, j)| mask[j])
        })
        .collect()
}

/// The median distance from a point to its nearest neighbour (up to 512 points, evenly spread
/// through the cloud), at least 1 mm.
fn median_spacing(pts: &[nalgebra::Point3<f64>]) -> f64 {
    const REACH: f64 = 0.02;
    let grid = VoxelGrid::new(pts, REACH);
    let step = (pts.len() / 512).max(1);
    let mut nearest: Vec<f64> = (0..pts.len())
        .step_by(step)
        .filter_map(|i| {
            let mut best = f64::INFINITY;
            grid.for_each_within(pts, &pts[i], REACH, |j| {
                if j != i {
                    best = best.min((pts[j] - pts[i]).norm());
                }
            });
            best.is_finite().then_some(best)
        })
        .collect();
    nearest.sort_by(f64::total_cmp);
    nearest
        .get(nearest.len() / 2)
        .copied()
        .unwrap_or(0.003)
        .max(1e-3)
}

/// The mask less the fraction `f` of its points farthest along its principal axis (or against it).
fn truncate(pts: &[nalgebra::Point3<f64>], mask: &[bool], f: f64, flip: bool) -> Vec<bool> {
    let ids: Vec<usize> = (0..pts.len()).filter(|&i| mask[i]).collect();
    if ids.is_empty() {
        return mask.to_vec();
    }
    let n = ids.len() as f64;
    let mean = ids.iter().map(|&i| pts[i].coords).sum::<Vector3<f64>>() / n;
    let cov = ids.iter().fold(Matrix3::zeros(), |acc, &i| {
        let v = pts[i].coords - mean;
        acc + v * v.transpose()
    }) / n;
    let eig = SymmetricEigen::new(cov);
    let major = eig.eigenvalues.imax();
    let mut axis: Vector3<f64> = eig.eigenvectors.column(major).into_owned();
    if flip {
        axis = -axis;
    }
    let mut order = ids.clone();
    let along = |i: usize| (pts[i].coords - mean).dot(&axis);
    order.sort_by(|&a, &b| along(b).total_cmp(&along(a)).then(a.cmp(&b)));
    let cut = ((f * n).round() as usize).min(order.len());
    let mut out = mask.to_vec();
    for &i in &order[..cut] {
        out[i] = false;
    }
    out
}

/// The object's parts other than `target` with points in view, by index.
fn visible_parts(truth: &GroundTruth, target: u16) -> Vec<u16> {
    let mut parts: Vec<u16> = truth
        .part_of_point
        .iter()
        .flatten()
        .copied()
        .filter(|&p| p != target)
        .collect();
    parts.sort_unstable();
    parts.dedup();
    parts
}

/// The other part with the most points within [`DISTRACTOR_REACH`] of the true part (ties: the lower
/// index); when none is that near, the other part with the most points in view.
fn distractor(pts: &[nalgebra::Point3<f64>], truth: &GroundTruth, target: u16) -> Option<u16> {
    let others = visible_parts(truth, target);
    let part: Vec<_> = pts
        .iter()
        .zip(&truth.part_of_point)
        .filter(|(_, p)| **p == Some(target))
        .map(|(p, _)| *p)
        .collect();
    let grid = VoxelGrid::new(&part, DISTRACTOR_REACH);
    let count = |other: u16, reach: bool| {
        pts.iter()
            .zip(&truth.part_of_point)
            .filter(|(p, q)| {
                **q == Some(other) && {
                    let mut near = !reach;
                    if reach {
                        grid.for_each_within(&part, p, DISTRACTOR_REACH, |_| near = true);
                    }
                    near
                }
            })
            .count()
    };
    let best = |reach: bool| {
        others
            .iter()
            .map(|&o| (count(o, reach), o))
            .filter(|(n, _)| *n > 0)
            .max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)))
            .map(|(_, o)| o)
    };
    best(true).or_else(|| best(false))
}

/// `[settings.corruption]`: the corruptions a run sweeps, per kind the strengths (module doc for the
/// units). Each listed (kind, strength) runs every episode of the scenario once more, corrupted; with
/// `baseline` (the default) the uncorrupted episodes run too.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CorruptionSweep {
    /// Mixed with each episode's seed into its corruption seed.
    pub seed: u64,
    /// Also run the episodes uncorrupted (the curve's point at IoU 1).
    pub baseline: bool,
    pub erode: Vec<f64>,
    pub dilate: Vec<f64>,
    pub bleed: Vec<f64>,
    pub dropout: Vec<f64>,
    pub shift: Vec<f64>,
    pub truncate: Vec<f64>,
    pub swap: Vec<f64>,
}

impl Default for CorruptionSweep {
    fn default() -> Self {
        CorruptionSweep {
            seed: 0,
            baseline: true,
            erode: Vec::new(),
            dilate: Vec::new(),
            bleed: Vec::new(),
            dropout: Vec::new(),
            shift: Vec::new(),
            truncate: Vec::new(),
            swap: Vec::new(),
        }
    }
}

impl CorruptionSweep {
    /// The strengths listed for `kind`.
    pub fn strengths(&self, kind: CorruptionKind) -> &[f64] {
        match kind {
            CorruptionKind::Erode => &self.erode,
            CorruptionKind::Dilate => &self.dilate,
            CorruptionKind::Bleed => &self.bleed,
            CorruptionKind::Dropout => &self.dropout,
            CorruptionKind::Shift => &self.shift,
            CorruptionKind::Truncate => &self.truncate,
            CorruptionKind::Swap => &self.swap,
        }
    }

    pub fn strengths_mut(&mut self, kind: CorruptionKind) -> &mut Vec<f64> {
        match kind {
            CorruptionKind::Erode => &mut self.erode,
            CorruptionKind::Dilate => &mut self.dilate,
            CorruptionKind::Bleed => &mut self.bleed,
            CorruptionKind::Dropout => &mut self.dropout,
            CorruptionKind::Shift => &mut self.shift,
            CorruptionKind::Truncate => &mut self.truncate,
            CorruptionKind::Swap => &mut self.swap,
        }
    }

    /// No corruption listed: the run is an ordinary one.
    pub fn is_empty(&self) -> bool {
        CorruptionKind::ALL
            .iter()
            .all(|k| self.strengths(*k).is_empty())
    }

    /// Each (kind, strength) listed, in kind order then as listed.
    pub fn conditions(&self) -> Vec<(CorruptionKind, f64)> {
        CorruptionKind::ALL
            .iter()
            .flat_map(|k| self.strengths(*k).iter().map(move |s| (*k, *s)))
            .collect()
    }

    /// Every strength in its kind's range and listed once; `Err((field, expected))` for the first that
    /// is not.
    pub fn validate(&self) -> Result<(), (String, String)> {
        for kind in CorruptionKind::ALL {
            let strengths = self.strengths(kind);
            for (i, s) in strengths.iter().enumerate() {
                let field = format!("corruption.{}[{i}]", kind.name());
                kind.check_strength(*s).map_err(|e| (field.clone(), e))?;
                if strengths[..i].contains(s) {
                    return Err((field, format!("each strength once; {s} is listed twice")));
                }
            }
        }
        Ok(())
    }

    /// The sweep of `--corrupt` flags (each parsed by [`parse_flag`]), its baseline on and seed 0.
    pub fn from_flags(flags: &[(CorruptionKind, Vec<f64>)]) -> Self {
        let mut sweep = CorruptionSweep::default();
        for (kind, strengths) in flags {
            let list = sweep.strengths_mut(*kind);
            for s in strengths {
                if !list.contains(s) {
                    list.push(*s);
                }
            }
        }
        sweep
    }
}

/// `--corrupt KIND=S1,S2,…`: a kind and its strengths, each in the kind's range.
pub fn parse_flag(flag: &str) -> Result<(CorruptionKind, Vec<f64>), String> {
    let (kind, list) = flag.split_once('=').ok_or_else(|| {
        format!("`{flag}`: expected KIND=STRENGTH[,STRENGTH…], e.g. erode=0.005,0.01")
    })?;
    let kind = CorruptionKind::from_name(kind.trim()).ok_or_else(|| {
        format!(
            "`{kind}` is no corruption kind (one of {})",
            CorruptionKind::ALL.map(|k| k.name()).join(", ")
        )
    })?;
    let strengths = list
        .split(',')
        .map(|s| {
            let v: f64 = s
                .trim()
                .parse()
                .map_err(|_| format!("`{s}` in `{flag}` is not a number"))?;
            kind.check_strength(v).map(|_| v)
        })
        .collect::<Result<Vec<f64>, String>>()?;
    Ok((kind, strengths))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    /// A 10 × 10 sheet of points 5 mm apart; the left half is part 0, the right half part 1.
    fn sheet() -> (PointCloud, GroundTruth, PartMask) {
        let mut points = Vec::new();
        let mut part_of_point = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                points.push(Point3::new(i as f64 * 0.005, j as f64 * 0.005, 0.1));
                part_of_point.push(Some(u16::from(i >= 5)));
            }
        }
        let mask = PartMask {
            mask: part_of_point.iter().map(|p| *p == Some(0)).collect(),
        };
        (PointCloud { points }, GroundTruth { part_of_point }, mask)
    }

    fn run(kind: CorruptionKind, strength: f64) -> Corrupted {
        let (cloud, truth, mask) = sheet();
        let c = Corruption {
            kind,
            strength,
            seed: 3,
        };
        corrupt(&mask, &cloud, &truth, 0, &c)
    }

    #[test]
    fn zero_strength_is_the_identity() {
        let (_, _, mask) = sheet();
        for kind in CorruptionKind::ALL {
            assert_eq!(run(kind, 0.0).mask, mask, "{kind:?}");
        }
    }

    #[test]
    fn erosion_and_dilation_move_the_boundary_by_their_distance() {
        // One column (5 mm) either way across the boundary between columns 4 and 5.
        assert_eq!(run(CorruptionKind::Erode, 0.0051).mask.count(), 40);
        assert_eq!(run(CorruptionKind::Dilate, 0.0051).mask.count(), 60);
        let bleed = run(CorruptionKind::Bleed, 0.0101);
        assert_eq!((bleed.mask.count(), bleed.other_part), (70, Some(1)));
    }

    #[test]
    fn a_full_swap_masks_the_other_part() {
        let (_, truth, _) = sheet();
        let swapped = run(CorruptionKind::Swap, 1.0);
        assert_eq!(swapped.other_part, Some(1));
        for (m, p) in swapped.mask.mask.iter().zip(&truth.part_of_point) {
            assert_eq!(*m, *p == Some(1));
        }
    }

    #[test]
    fn truncation_and_dropout_remove_their_fraction() {
        assert_eq!(run(CorruptionKind::Truncate, 0.5).mask.count(), 25);
        let kept = run(CorruptionKind::Dropout, 0.5).mask.count();
        assert!((10..=40).contains(&kept), "{kept}");
        assert_eq!(run(CorruptionKind::Dropout, 1.0).mask.count(), 0);
    }

    #[test]
    fn a_shift_moves_the_mask_and_loses_what_leaves_the_cloud() {
        // One spacing (whichever way the seed points): a column more or less (the sheet's far edge
        // keeps its labels: nothing lies beyond it to take); half the sheet: less.
        let small = run(CorruptionKind::Shift, 0.005).mask.count();
        assert!((40..=60).contains(&small) && small != 50, "{small}");
        // Half the sheet: the mask's centre moves by about the shift (what leaves the sheet is lost).
        let (cloud, _, mask) = sheet();
        let centre = |m: &PartMask| {
            let ids: Vec<usize> = (0..m.mask.len()).filter(|&i| m.mask[i]).collect();
            ids.iter()
                .map(|&i| cloud.points[i].coords)
                .sum::<Vector3<f64>>()
                / ids.len() as f64
        };
        let moved = (centre(&run(CorruptionKind::Shift, 0.025).mask) - centre(&mask)).norm();
        assert!((0.015..=0.03).contains(&moved), "{moved}");
    }

    #[test]
    fn strengths_are_checked_against_the_kind() {
        assert!(CorruptionKind::Erode.check_strength(0.01).is_ok());
        assert!(CorruptionKind::Erode.check_strength(0.5).is_err());
        assert!(CorruptionKind::Swap.check_strength(1.0).is_ok());
        assert!(CorruptionKind::Swap.check_strength(f64::NAN).is_err());
        assert!(CorruptionKind::Dropout.check_strength(-0.1).is_err());
        let (kind, strengths) = parse_flag("erode=0.005, 0.01").unwrap();
        assert_eq!(
            (kind, strengths),
            (CorruptionKind::Erode, vec![0.005, 0.01])
        );
        assert!(parse_flag("erode").is_err());
        assert!(parse_flag("melt=0.1").is_err());
        assert!(parse_flag("shift=0.5").is_err());
        let sweep = CorruptionSweep::from_flags(&[(kind, vec![0.005]), (kind, vec![0.005, 0.02])]);
        assert_eq!(sweep.erode, vec![0.005, 0.02]);
    }
}
