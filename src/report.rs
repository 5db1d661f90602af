//! Summaries of finished episodes: the per-object table printed after a run.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde::Serialize;

use crate::episode::EpisodeRecord;

/// Aggregate of the episodes of one object × robot.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ObjectSummary {
    pub object: String,
    pub part: String,
    pub robot: String,
    pub episodes: usize,
    pub successes: usize,
    /// Episodes whose physics crossed an invariant bound (scored `sim_fault`, neither success nor
    /// a grasp failure).
    pub sim_faults: usize,
    pub mean_seg_iou: Option<f64>,
    pub failures: BTreeMap<String, usize>,
}

impl ObjectSummary {
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.episodes.max(1) as f64
    }
}

/// Groups records by (object, robot), in name order.
pub fn summarize(records: &[EpisodeRecord]) -> Vec<ObjectSummary> {
    let mut groups: BTreeMap<(String, String), Vec<&EpisodeRecord>> = BTreeMap::new();
    for r in records {
        groups
            .entry((r.object.clone(), r.robot.clone()))
            .or_default()
            .push(r);
    }
    groups
        .into_iter()
        .map(|((object, robot), rs)| {
            let ious: Vec<f64> = rs.iter().filter_map(|r| r.seg_iou).collect();
            let mut failures = BTreeMap::new();
            for r in &rs {
                if let Some(f) = r.failure {
                    *failures.entry(f.as_str().to_string()).or_insert(0) += 1;
                }
            }
            ObjectSummary {
                part: rs[0].part.clone(),
                episodes: rs.len(),
                successes: rs.iter().filter(|r| r.success).count(),
                sim_faults: rs
                    .iter()
                    .filter(|r| r.failure == Some(crate::score::FailureReason::SimFault))
                    .count(),
                mean_seg_iou: (!ious.is_empty())
                    .then(|| ious.iter().sum::<f64>() / ious.len() as f64),
                failures,
                object,
                robot,
            }
        })
        .collect()
}

/// The per-object table as plain text.
pub fn table(records: &[EpisodeRecord]) -> String {
    let rows = summarize(records);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<16} {:<10} {:<14} {:>8} {:>9} {:>8} {:>10}  failures",
        "object", "part", "robot", "episodes", "success", "seg IoU", "sim faults"
    );
    for r in &rows {
        let failures = if r.failures.is_empty() {
            "-".to_string()
        } else {
            r.failures
                .iter()
                .map(|(k, v)| format!("{k}:{v}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let _ = writeln!(
            s,
            "{:<16} {:<10} {:<14} {:>8} {:>8.1}% {:>8} {:>10}  {}",
            r.object,
            r.part,
            r.robot,
            r.episodes,
            100.0 * r.success_rate(),
            r.mean_seg_iou
                .map_or("-".to_string(), |v| format!("{v:.3}")),
            r.sim_faults,
            failures
        );
    }
    let n = records.len();
    let ok = records.iter().filter(|r| r.success).count();
    let ious: Vec<f64> = records.iter().filter_map(|r| r.seg_iou).collect();
    let _ = writeln!(
        s,
        "overall: {ok}/{n} grasps succeeded ({:.1}%), mean seg IoU {}",
        100.0 * ok as f64 / n.max(1) as f64,
        if ious.is_empty() {
            "-".to_string()
        } else {
            format!("{:.3}", ious.iter().sum::<f64>() / ious.len() as f64)
        }
    );
    s
}
