//! The error-to-outcome curve of a corruption sweep (`[settings.corruption]`,
//! `stage::segment::corrupt`): per robot, kind and strength, the episodes' mean achieved IoU and their
//! grasp success with its Wilson 95 % interval — a table in `report.md` and `report.json`, a plot of
//! success against achieved IoU (one line per kind, one panel per robot) in `report.html`.

use std::fmt::Write;

use serde::{Deserialize, Serialize};

use super::{escape_xml as esc, mean, wilson_interval};
use crate::episode::EpisodeRecord;
use crate::stage::score::FailureReason;
use crate::stage::segment::corrupt::CorruptionKind;

/// One robot × corruption (kind, strength): the uncorrupted episodes have no kind.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CorruptionRow {
    pub robot: String,
    /// `None`: the uncorrupted episodes of the sweep (the curve's start).
    pub kind: Option<CorruptionKind>,
    pub strength: f64,
    pub episodes: usize,
    /// Episodes that reached a grasp verdict (not a sim or segmenter fault).
    pub verdicts: usize,
    pub successes: usize,
    pub success_rate: f64,
    pub success_interval: (f64, f64),
    /// Mean achieved IoU (`seg_iou`) over the episodes that have one.
    pub mean_iou: Option<f64>,
    /// Episodes that grasped nothing because the mask left too little to grasp or no grasp was
    /// found on it (`no_part_points`, `no_grasp`): how the error shows before any contact.
    pub not_attempted: usize,
}

impl CorruptionRow {
    pub fn kind_label(&self) -> &'static str {
        self.kind.map_or("none", |k| k.name())
    }

    /// The strength with its unit ("5 mm", "50 %"); "-" for the uncorrupted row.
    pub fn strength_label(&self) -> String {
        use crate::stage::segment::corrupt::StrengthUnit;
        match self.kind.map(|k| k.unit()) {
            None => "-".to_string(),
            Some(StrengthUnit::Distance) => format!("{} mm", 1000.0 * self.strength),
            Some(StrengthUnit::Fraction) => format!("{} %", 100.0 * self.strength),
        }
    }
}

/// The curve's rows, robot by robot (uncorrupted first, then kind by kind in strength order); empty
/// when no record was corrupted.
pub fn rows(records: &[EpisodeRecord]) -> Vec<CorruptionRow> {
    if records.iter().all(|r| r.corruption.is_none()) {
        return Vec::new();
    }
    let key = |r: &EpisodeRecord| {
        (
            r.robot.clone(),
            r.corruption.map(|c| c.kind),
            r.corruption.map_or(0.0, |c| c.strength),
        )
    };
    let mut keys: Vec<(String, Option<CorruptionKind>, f64)> = records.iter().map(key).collect();
    keys.sort_by(|a, b| (&a.0, a.1).cmp(&(&b.0, b.1)).then(a.2.total_cmp(&b.2)));
    keys.dedup();
    keys.into_iter()
        .map(|k| {
            let group: Vec<&EpisodeRecord> = records.iter().filter(|r| key(r) == k).collect();
            row(k, &group)
        })
        .collect()
}

fn row(
    (robot, kind, strength): (String, Option<CorruptionKind>, f64),
    group: &[&EpisodeRecord],
) -> CorruptionRow {
    let faults = group
        .iter()
        .filter(|r| {
            matches!(
                r.failure,
                Some(FailureReason::SimFault | FailureReason::SegmenterFault)
            )
        })
        .count();
    let verdicts = group.len() - faults;
    let successes = group.iter().filter(|r| r.success).count();
    let ious: Vec<f64> = group.iter().filter_map(|r| r.seg_iou).collect();
    CorruptionRow {
        robot,
        kind,
        strength,
        episodes: group.len(),
        verdicts,
        successes,
        success_rate: successes as f64 / verdicts.max(1) as f64,
        success_interval: wilson_interval(successes, verdicts),
        mean_iou: mean(&ious),
        not_attempted: group
            .iter()
            .filter(|r| {
                matches!(
                    r.failure,
                    Some(FailureReason::NoPartPoints | FailureReason::NoGrasp)
                )
            })
            .count(),
    }
}

fn cells(r: &CorruptionRow) -> [String; 8] {
    [
        r.robot.clone(),
        r.kind_label().to_string(),
        r.strength_label(),
        r.episodes.to_string(),
        r.mean_iou.map_or("-".into(), |v| format!("{v:.3}")),
        format!(
            "{}/{} ({:.1} %)",
            r.successes,
            r.verdicts,
            100.0 * r.success_rate
        ),
        format!(
            "{:.1}–{:.1} %",
            100.0 * r.success_interval.0,
            100.0 * r.success_interval.1
        ),
        r.not_attempted.to_string(),
    ]
}

const HEADER: [&str; 8] = [
    "robot",
    "corruption",
    "strength",
    "episodes",
    "achieved IoU",
    "success",
    "95 % interval",
    "no grasp attempted",
];

/// The Markdown table (empty without rows).
pub fn markdown(rows: &[CorruptionRow]) -> String {
    if rows.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "## Mask corruption: grasp success against achieved IoU\n\nThe oracle's mask corrupted \
         by kind and strength (docs/evaluation.md, \"Reading the corruption curve\").\n\n",
    );
    let _ = writeln!(s, "| {} |", HEADER.join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(HEADER.len()));
    for r in rows {
        let _ = writeln!(s, "| {} |", cells(r).join(" | "));
    }
    s
}

/// A fixed colour per kind (the uncorrupted point is black).
fn colour(kind: Option<CorruptionKind>) -> &'static str {
    match kind {
        None => "#222",
        Some(CorruptionKind::Erode) => "#1f77b4",
        Some(CorruptionKind::Dilate) => "#ff7f0e",
        Some(CorruptionKind::Bleed) => "#d62728",
        Some(CorruptionKind::Dropout) => "#9467bd",
        Some(CorruptionKind::Shift) => "#8c564b",
        Some(CorruptionKind::Truncate) => "#2ca02c",
        Some(CorruptionKind::Swap) => "#e377c2",
    }
}

const W: f64 = 560.0;
const H: f64 = 340.0;
const LEFT: f64 = 50.0;
const TOP: f64 = 20.0;
const LEGEND: f64 = 110.0;

/// One robot's panel: success against achieved IoU, a line per kind from the uncorrupted point
/// through its strengths, whiskers the Wilson intervals.
fn panel(robot: &str, rows: &[&CorruptionRow]) -> String {
    let (pw, ph) = (W - LEFT - 10.0, H - TOP - 40.0);
    let x = |iou: f64| LEFT + pw * iou.clamp(0.0, 1.0);
    let y = |rate: f64| TOP + ph * (1.0 - rate.clamp(0.0, 1.0));
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{H}\" role=\"img\" \
         aria-label=\"grasp success against achieved IoU, {name}\"><text x=\"{LEFT}\" y=\"12\">{name}</text>",
        w = W + LEGEND,
        name = esc(robot)
    );
    for t in [0.0, 0.25, 0.5, 0.75, 1.0] {
        let _ = write!(
            s,
            "<line x1=\"{LEFT}\" x2=\"{right:.1}\" y1=\"{yt:.1}\" y2=\"{yt:.1}\" stroke=\"#eee\"/>\
             <text x=\"{lx:.1}\" y=\"{ly:.1}\" text-anchor=\"end\" class=\"axis\">{pct:.0} %</text>\
             <text x=\"{xt:.1}\" y=\"{bottom:.1}\" text-anchor=\"middle\" class=\"axis\">{t}</text>",
            right = LEFT + pw,
            yt = y(t),
            lx = LEFT - 4.0,
            ly = y(t) + 4.0,
            pct = 100.0 * t,
            xt = x(t),
            bottom = TOP + ph + 16.0
        );
    }
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" class=\"axis\">achieved IoU</text>",
        LEFT + pw / 2.0,
        TOP + ph + 34.0
    );
    let start = rows.iter().find(|r| r.kind.is_none());
    let kinds: Vec<CorruptionKind> = CorruptionKind::ALL
        .into_iter()
        .filter(|k| rows.iter().any(|r| r.kind == Some(*k)))
        .collect();
    for (i, kind) in kinds.iter().enumerate() {
        let line: Vec<&&CorruptionRow> = start
            .into_iter()
            .chain(rows.iter().filter(|r| r.kind == Some(*kind)))
            .filter(|r| r.mean_iou.is_some())
            .collect();
        let points: Vec<String> = line
            .iter()
            .map(|r| {
                format!(
                    "{:.1},{:.1}",
                    x(r.mean_iou.unwrap_or(0.0)),
                    y(r.success_rate)
                )
            })
            .collect();
        let _ = write!(
            s,
            "<polyline points=\"{points}\" fill=\"none\" stroke=\"{stroke}\" stroke-width=\"2\"/>\
             <line x1=\"{kx0:.1}\" x2=\"{kx1:.1}\" y1=\"{ky:.1}\" y2=\"{ky:.1}\" stroke=\"{stroke}\" \
             stroke-width=\"3\"/><text x=\"{tx:.1}\" y=\"{ty:.1}\">{name}</text>",
            points = points.join(" "),
            stroke = colour(Some(*kind)),
            kx0 = W + 4.0,
            kx1 = W + 24.0,
            ky = TOP + 10.0 + 18.0 * i as f64,
            tx = W + 30.0,
            ty = TOP + 14.0 + 18.0 * i as f64,
            name = kind.name()
        );
    }
    for r in rows {
        let Some(iou) = r.mean_iou else { continue };
        let (lo, hi) = r.success_interval;
        let _ = write!(
            s,
            "<line x1=\"{cx:.1}\" x2=\"{cx:.1}\" y1=\"{lo:.1}\" y2=\"{hi:.1}\" stroke=\"{fill}\" \
             stroke-opacity=\"0.6\"/><circle cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"4\" fill=\"{fill}\">\
             <title>{kind} {strength}: IoU {iou:.3}, success {k}/{n}</title></circle>",
            cx = x(iou),
            lo = y(lo),
            hi = y(hi),
            fill = colour(r.kind),
            cy = y(r.success_rate),
            kind = r.kind_label(),
            strength = esc(&r.strength_label()),
            k = r.successes,
            n = r.verdicts
        );
    }
    s.push_str("</svg>");
    s
}

/// The HTML section: a panel per robot, then the table (empty without rows).
pub fn html(rows: &[CorruptionRow]) -> String {
    if rows.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "<h2 id=\"corruption\">Mask corruption: grasp success against achieved IoU</h2>\
         <p>The oracle's mask corrupted by kind and strength; each point is one kind at one strength \
         (x: the episodes' mean achieved IoU, y: grasp success, whiskers: Wilson 95 % interval), each \
         line starts at the uncorrupted episodes (black).</p>",
    );
    let mut robots: Vec<&str> = rows.iter().map(|r| r.robot.as_str()).collect();
    robots.dedup();
    for robot in robots {
        let mine: Vec<&CorruptionRow> = rows.iter().filter(|r| r.robot == robot).collect();
        s.push_str(&panel(robot, &mine));
    }
    let _ = write!(s, "<table><tr><th>{}</th></tr>", HEADER.join("</th><th>"));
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
