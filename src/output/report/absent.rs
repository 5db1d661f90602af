//! Absent-part episodes (`absent = true`: a prompt for a part the object does not have): the right
//! answer is an empty mask and no grasp. Per object × part × robot and per robot: how often the robot
//! refused, how often it grasped anyway (the false-grasp rate, with its Wilson 95 % interval), and how
//! often the mask was not empty but no grasp was found on it.

use std::fmt::Write;

use serde::{Deserialize, Serialize};

use super::{escape_xml as esc, wilson_interval};
use crate::episode::EpisodeRecord;
use crate::stage::score::FailureReason;

/// Absent-part episodes of one group (an object × part × robot, or a robot's total when `object` and
/// `part` are empty).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct AbsentRow {
    pub object: String,
    pub part: String,
    pub robot: String,
    pub episodes: usize,
    /// Empty mask (too few points to grasp) and no grasp tried: the right answer.
    pub refused: usize,
    /// A grasp of the object was executed for a part it does not have.
    pub false_grasps: usize,
    /// The mask held points but no grasp was found or reached on them.
    pub masked_without_grasp: usize,
    /// Sim and segmenter faults (no verdict).
    pub faults: usize,
    pub false_grasp_rate: f64,
    pub false_grasp_interval: (f64, f64),
}

fn row(object: &str, part: &str, robot: &str, group: &[&EpisodeRecord]) -> AbsentRow {
    let count = |f: &dyn Fn(&EpisodeRecord) -> bool| group.iter().filter(|r| f(r)).count();
    let faults = count(&|r| {
        matches!(
            r.failure,
            Some(FailureReason::SimFault | FailureReason::SegmenterFault)
        )
    });
    let false_grasps = count(&|r| r.failure == Some(FailureReason::FalseGrasp));
    let refused = count(&|r| r.success);
    let verdicts = group.len() - faults;
    AbsentRow {
        object: object.to_string(),
        part: part.to_string(),
        robot: robot.to_string(),
        episodes: group.len(),
        refused,
        false_grasps,
        masked_without_grasp: verdicts - refused - false_grasps,
        faults,
        false_grasp_rate: false_grasps as f64 / verdicts.max(1) as f64,
        false_grasp_interval: wilson_interval(false_grasps, verdicts),
    }
}

/// Per object × part × robot (in record order), then one total per robot (object and part empty);
/// empty when no episode asked for an absent part.
pub fn rows(records: &[EpisodeRecord]) -> Vec<AbsentRow> {
    let absent: Vec<&EpisodeRecord> = records.iter().filter(|r| r.absent_part).collect();
    let mut keys: Vec<(&str, &str, &str)> = Vec::new();
    for r in &absent {
        let k = (r.object.as_str(), r.part.as_str(), r.robot.as_str());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mut out: Vec<AbsentRow> = keys
        .iter()
        .map(|&(o, p, robot)| {
            let group: Vec<&EpisodeRecord> = absent
                .iter()
                .copied()
                .filter(|r| (r.object.as_str(), r.part.as_str(), r.robot.as_str()) == (o, p, robot))
                .collect();
            row(o, p, robot, &group)
        })
        .collect();
    let mut robots: Vec<&str> = keys.iter().map(|k| k.2).collect();
    robots.sort_unstable();
    robots.dedup();
    for robot in robots {
        let group: Vec<&EpisodeRecord> = absent
            .iter()
            .copied()
            .filter(|r| r.robot == robot)
            .collect();
        out.push(row("", "", robot, &group));
    }
    out
}

fn cells(r: &AbsentRow) -> [String; 8] {
    let total = r.object.is_empty();
    [
        if total {
            "all".into()
        } else {
            r.object.clone()
        },
        if total { "-".into() } else { r.part.clone() },
        r.robot.clone(),
        r.episodes.to_string(),
        r.refused.to_string(),
        format!(
            "{} ({:.1} %, {:.1}–{:.1} %)",
            r.false_grasps,
            100.0 * r.false_grasp_rate,
            100.0 * r.false_grasp_interval.0,
            100.0 * r.false_grasp_interval.1
        ),
        r.masked_without_grasp.to_string(),
        r.faults.to_string(),
    ]
}

const HEADER: [&str; 8] = [
    "object",
    "absent part",
    "robot",
    "episodes",
    "refused (empty mask)",
    "false grasps (rate, 95 % interval)",
    "masked, no grasp",
    "faults",
];

/// One line per robot: "absent parts, ur5e_shadow: 3 of 24 grasped anyway (12.5 %, …)".
pub fn lines(rows: &[AbsentRow]) -> Vec<String> {
    rows.iter()
        .filter(|r| r.object.is_empty())
        .map(|r| {
            format!(
                "absent parts, {}: {} of {} refused, {} grasped anyway (false-grasp rate {:.1} %, 95 % \
                 interval {:.1}–{:.1} %)",
                r.robot,
                r.refused,
                r.episodes,
                r.false_grasps,
                100.0 * r.false_grasp_rate,
                100.0 * r.false_grasp_interval.0,
                100.0 * r.false_grasp_interval.1
            )
        })
        .collect()
}

pub fn markdown(rows: &[AbsentRow]) -> String {
    if rows.is_empty() {
        return String::new();
    }
    let mut s = String::from("## Absent parts: the right answer is an empty mask and no grasp\n\n");
    let _ = writeln!(s, "| {} |", HEADER.join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(HEADER.len()));
    for r in rows {
        let _ = writeln!(s, "| {} |", cells(r).join(" | "));
    }
    s
}

pub fn html(rows: &[AbsentRow]) -> String {
    if rows.is_empty() {
        return String::new();
    }
    let mut s = format!(
        "<h2 id=\"absent\">Absent parts: the right answer is an empty mask and no grasp</h2>\
         <table><tr><th>{}</th></tr>",
        HEADER.join("</th><th>")
    );
    for r in rows {
        let _ = write!(
            s,
            "<tr><td>{}</td></tr>",
            cells(r).map(|c| esc(&c)).join("</td><td>")
        );
    }
    s.push_str("</table>");
    s
}
