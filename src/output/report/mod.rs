//! Summaries of finished episodes ([`Report`]): the per-object table printed after a run, `report.json` (machine
//! readable) and `report.md`, with Wilson 95 % intervals on every success rate and the overall numbers in
//! the UniPart paper's form.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::episode::EpisodeRecord;
use crate::stage::physics::EngineKind;

pub mod absent;
pub mod agreement;
pub mod compare;
pub mod conditions;
pub mod corruption;
pub mod html;
pub mod timings;

/// The UniPart paper's real-robot numbers (`facts.md`): part-segmentation accuracy and grasp success.
pub const PAPER_SEGMENTATION_ACCURACY: f64 = 0.905;
pub const PAPER_GRASP_SUCCESS: f64 = 0.850;

/// A segmentation counts as accurate when its IoU with the true part is at least this (the paper judged
/// by inspection; IoU ≥ 0.5 is the usual stand-in).
pub const ACCURATE_IOU: f64 = 0.5;

/// Wilson score interval at 95 % (z = 1.96) for `k` successes in `n` trials; (0, 1) when n = 0.
pub fn wilson_interval(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054_f64;
    let (n, p) = (n as f64, k as f64 / n as f64);
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Aggregate of the episodes of one object × robot.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ObjectSummary {
    pub object: String,
    pub part: String,
    pub robot: String,
    /// The physics engine the episodes ran on (reports from before engines were recorded: rapier).
    #[serde(default = "default_engine")]
    pub engine: EngineKind,
    /// Whether the run mixed engines, so every row names its engine.
    #[serde(skip)]
    pub show_engine: bool,
    pub episodes: usize,
    pub successes: usize,
    /// Episodes whose physics crossed an invariant bound (scored `sim_fault`, neither success nor
    /// a grasp failure).
    pub sim_faults: usize,
    /// Episodes whose segmenter failed (`segmenter_fault`: a dead server, a malformed answer).
    #[serde(default)]
    pub segmenter_faults: usize,
    pub mean_seg_iou: Option<f64>,
    /// Fraction of episodes whose segmentation IoU is ≥ 0.5 (of those with an IoU).
    pub seg_accuracy: Option<f64>,
    /// Wilson 95 % interval of the success rate (over the grasp verdicts).
    pub success_interval: (f64, f64),
    pub failures: BTreeMap<String, usize>,
}

fn default_engine() -> EngineKind {
    EngineKind::Rapier
}

impl ObjectSummary {
    /// The robot, with the engine when it is not the default one or the run mixed engines.
    pub fn robot_label(&self) -> String {
        robot_label(&self.robot, self.engine, self.show_engine)
    }

    /// Episodes that reached a grasp verdict (success or a grasp failure): all but the faults.
    pub fn verdicts(&self) -> usize {
        verdicts(self.episodes, self.sim_faults, self.segmenter_faults)
    }

    /// Successes over the grasp verdicts (faults are the run's, not the grasp's).
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.verdicts().max(1) as f64
    }

    /// Its success, interval, seg IoU, seg accuracy and fault cells ([`outcome_cells`]).
    pub(crate) fn cells(&self) -> [String; 5] {
        outcome_cells(
            self.successes,
            self.verdicts(),
            self.success_interval,
            self.mean_seg_iou,
            self.seg_accuracy,
            (self.sim_faults, self.segmenter_faults),
        )
    }

    /// The failure counts as `reason{kv}count`, joined by `sep` ("-" when there are none).
    pub fn failure_list(&self, kv: &str, sep: &str) -> String {
        if self.failures.is_empty() {
            return "-".to_string();
        }
        self.failures
            .iter()
            .map(|(k, v)| format!("{k}{kv}{v}"))
            .collect::<Vec<_>>()
            .join(sep)
    }
}

/// Overall numbers of one robot (on one engine), so a run of several robots reads side by side.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RobotSummary {
    /// The robot, with its engine as the per-object rows name it.
    pub robot: String,
    pub episodes: usize,
    pub successes: usize,
    /// Wilson 95 % interval of the success rate (over the grasp verdicts).
    pub success_interval: (f64, f64),
    pub sim_faults: usize,
    #[serde(default)]
    pub segmenter_faults: usize,
    pub mean_seg_iou: Option<f64>,
    pub seg_accuracy: Option<f64>,
}

impl RobotSummary {
    /// Episodes that reached a grasp verdict (success or a grasp failure): all but the faults.
    pub fn verdicts(&self) -> usize {
        verdicts(self.episodes, self.sim_faults, self.segmenter_faults)
    }

    /// Successes over the grasp verdicts (faults are the run's, not the grasp's).
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.verdicts().max(1) as f64
    }

    /// Its success, interval, seg IoU, seg accuracy and fault cells ([`outcome_cells`]).
    pub(crate) fn cells(&self) -> [String; 5] {
        outcome_cells(
            self.successes,
            self.verdicts(),
            self.success_interval,
            self.mean_seg_iou,
            self.seg_accuracy,
            (self.sim_faults, self.segmenter_faults),
        )
    }

    /// "robot: k/n (x %, 95 % interval a–b %), faults m, seg IoU v" (n: the grasp verdicts).
    pub fn line(&self) -> String {
        format!(
            "{}: {}/{} ({:.1} %, 95 % interval {:.1}–{:.1} %), faults {}, mean seg IoU {}",
            self.robot,
            self.successes,
            self.verdicts(),
            100.0 * self.success_rate(),
            100.0 * self.success_interval.0,
            100.0 * self.success_interval.1,
            fault_cell(self.sim_faults, self.segmenter_faults),
            self.mean_seg_iou
                .map_or("-".to_string(), |v| format!("{v:.3}"))
        )
    }
}

/// Episodes that reached a grasp verdict: all but the sim and segmenter faults.
fn verdicts(episodes: usize, sim_faults: usize, segmenter_faults: usize) -> usize {
    episodes.saturating_sub(sim_faults + segmenter_faults)
}

/// "0", or "3 (sim 1, seg 2)".
pub(crate) fn fault_cell(sim: usize, seg: usize) -> String {
    match (sim, seg) {
        (0, 0) => "0".to_string(),
        (s, 0) => format!("{s} (sim)"),
        (0, g) => format!("{g} (seg)"),
        (s, g) => format!("{} (sim {s}, seg {g})", s + g),
    }
}

/// The cells a table row of successes shares after its labels and episode count: success as
/// "k/v (x %)" over the `verdicts`, its 95 % interval, mean seg IoU, seg accuracy@0.5 and the faults
/// (sim, segmenter), which the success leaves out.
pub(crate) fn outcome_cells(
    successes: usize,
    verdicts: usize,
    interval: (f64, f64),
    mean_seg_iou: Option<f64>,
    seg_accuracy: Option<f64>,
    (sim_faults, segmenter_faults): (usize, usize),
) -> [String; 5] {
    [
        format!(
            "{successes}/{verdicts} ({:.1} %)",
            100.0 * successes as f64 / verdicts.max(1) as f64
        ),
        format!("{:.1}–{:.1} %", 100.0 * interval.0, 100.0 * interval.1),
        mean_seg_iou.map_or("-".to_string(), |v| format!("{v:.3}")),
        seg_accuracy.map_or("-".to_string(), |v| format!("{:.0} %", 100.0 * v)),
        fault_cell(sim_faults, segmenter_faults),
    ]
}

/// One summary per robot label (robot, and engine where the rows name it), in name order.
pub fn summarize_robots(records: &[EpisodeRecord]) -> Vec<RobotSummary> {
    let engines: std::collections::BTreeSet<&str> =
        records.iter().map(|r| r.engine.name()).collect();
    let mut groups: BTreeMap<String, Vec<&EpisodeRecord>> = BTreeMap::new();
    for r in records {
        groups
            .entry(robot_label(&r.robot, r.engine, engines.len() > 1))
            .or_default()
            .push(r);
    }
    groups
        .into_iter()
        .map(|(robot, rs)| {
            let ious: Vec<f64> = rs.iter().filter_map(|r| r.seg_iou).collect();
            let successes = rs.iter().filter(|r| r.success).count();
            let (sim_faults, segmenter_faults) = count_faults(rs.iter().copied());
            RobotSummary {
                robot,
                episodes: rs.len(),
                successes,
                success_interval: wilson_interval(
                    successes,
                    verdicts(rs.len(), sim_faults, segmenter_faults),
                ),
                sim_faults,
                segmenter_faults,
                mean_seg_iou: mean(&ious),
                seg_accuracy: seg_accuracy(&ious),
            }
        })
        .collect()
}

/// A robot's name in the report's rows, with the engine when it is not the default one or the run
/// mixed engines (`show_engine`).
fn robot_label(robot: &str, engine: EngineKind, show_engine: bool) -> String {
    if show_engine || engine != EngineKind::default() {
        format!("{robot} ({engine})")
    } else {
        robot.to_string()
    }
}

/// Text made safe for XML/HTML character data and attribute values.
pub(crate) fn escape_xml(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// (sim faults, segmenter faults) among `records`.
fn count_faults<'a>(records: impl IntoIterator<Item = &'a EpisodeRecord>) -> (usize, usize) {
    use crate::stage::score::FailureReason;
    records
        .into_iter()
        .fold((0, 0), |(sim, seg), r| match r.failure {
            Some(FailureReason::SimFault) => (sim + 1, seg),
            Some(FailureReason::SegmenterFault) => (sim, seg + 1),
            _ => (sim, seg),
        })
}

/// Groups records by (object, robot, engine), in name order.
pub fn summarize(records: &[EpisodeRecord]) -> Vec<ObjectSummary> {
    // Keyed by the engine's name, so rows sort as they always have (mujoco before rapier).
    // An object asked for by two parts (grasp20-parts: a kettle's lid and spout) is two rows.
    let mut groups: BTreeMap<(String, String, String, &str), Vec<&EpisodeRecord>> = BTreeMap::new();
    for r in records {
        groups
            .entry((
                r.object.clone(),
                r.part.clone(),
                r.robot.clone(),
                r.engine.name(),
            ))
            .or_default()
            .push(r);
    }
    let engines: std::collections::BTreeSet<&str> =
        records.iter().map(|r| r.engine.name()).collect();
    groups
        .into_iter()
        .map(|((object, part, robot, _), rs)| {
            let ious: Vec<f64> = rs.iter().filter_map(|r| r.seg_iou).collect();
            let mut failures = BTreeMap::new();
            for r in &rs {
                if let Some(f) = r.failure {
                    *failures.entry(f.as_str().to_string()).or_insert(0) += 1;
                }
            }
            let successes = rs.iter().filter(|r| r.success).count();
            let (sim_faults, segmenter_faults) = count_faults(rs.iter().copied());
            ObjectSummary {
                part,
                episodes: rs.len(),
                successes,
                success_interval: wilson_interval(
                    successes,
                    verdicts(rs.len(), sim_faults, segmenter_faults),
                ),
                seg_accuracy: seg_accuracy(&ious),
                sim_faults,
                segmenter_faults,
                mean_seg_iou: mean(&ious),
                failures,
                object,
                robot,
                engine: rs[0].engine,
                show_engine: engines.len() > 1,
            }
        })
        .collect()
}

fn seg_accuracy(ious: &[f64]) -> Option<f64> {
    (!ious.is_empty())
        .then(|| ious.iter().filter(|v| **v >= ACCURATE_IOU).count() as f64 / ious.len() as f64)
}

/// `[thresholds]`: what `partgrasp compare` holds a candidate run of this scenario to, besides
/// significance: a success rate of at least `min_success`, no object × robot dropping more than
/// `max_drop`, and faults (sim + segmenter) in at most `max_fault_rate` of the episodes of either run
/// for the comparison to be valid at all (all fractions, 0–1).
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScenarioThresholds {
    pub min_success: Option<f64>,
    pub max_drop: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_fault_rate: Option<f64>,
}

/// Faults (sim + segmenter) in more than this fraction of a run's episodes make a comparison invalid
/// unless `[thresholds] max_fault_rate` or `compare --max-fault-rate` says otherwise. A healthy run has
/// next to none (grasp20 on MuJoCo: 0–2 sim faults in 400 episodes, no segmenter fault), so 2 % is
/// several times what the physics alone produces, and far below a dead server's share.
pub const DEFAULT_MAX_FAULT_RATE: f64 = 0.02;

/// A robot a scenario asks for that is not simulated yet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnavailableRobot {
    pub robot: String,
    pub reason: String,
}

/// `report.json`: the run's summary, per object × robot and overall.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Report {
    pub scenario: String,
    pub episodes: usize,
    pub successes: usize,
    pub success_rate: f64,
    pub success_interval: (f64, f64),
    pub sim_faults: usize,
    /// Episodes scored `segmenter_fault`; with the sim faults, left out of the success rate.
    #[serde(default)]
    pub segmenter_faults: usize,
    pub mean_seg_iou: Option<f64>,
    pub seg_accuracy: Option<f64>,
    /// The overall numbers as the paper states them.
    pub headline: String,
    pub objects: Vec<ObjectSummary>,
    /// The overall numbers per robot (reports from before it: none).
    #[serde(default)]
    pub robots: Vec<RobotSummary>,
    /// The scenario's `[thresholds]`, which `compare` applies to this run as a candidate.
    #[serde(default)]
    pub thresholds: ScenarioThresholds,
    /// Robots the scenario named that could not run yet (from the run's manifest).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unavailable_robots: Vec<UnavailableRobot>,
    /// Cross-engine agreement, when the run holds every episode on two engines (`--engine both`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agreement: Option<agreement::Agreement>,
    /// Per-stage times, and the run's wall clock when the run itself wrote the report.
    #[serde(default)]
    pub timings: timings::Timings,
    /// Episodes of the scenario this run lacks (a partial merge of shards), in scenario order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub missing_episodes: Vec<String>,
    /// A corruption sweep's curve (`[settings.corruption]`): per robot, kind and strength. The
    /// numbers above count only the sweep's uncorrupted episodes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub corruption: Vec<corruption::CorruptionRow>,
    /// Absent-part episodes (a prompt for a part the object does not have), per object × part × robot
    /// and per robot; the numbers above leave them out.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub absent_parts: Vec<absent::AbsentRow>,
    /// The engines, depth models, segmenters, grasp generators and prompt forms of the run's episodes
    /// (what `compare` holds equal or names as changed).
    #[serde(default)]
    pub conditions: conditions::Conditions,
}

impl Report {
    /// The report of a run's `records`. The per-object and overall numbers are those of the episodes
    /// that ask for a part the object has, uncorrupted; a corruption sweep's corrupted episodes fill
    /// [`Report::corruption`], absent-part episodes [`Report::absent_parts`].
    pub fn new(records: &[EpisodeRecord]) -> Self {
        let curve = corruption::rows(records);
        let absent_parts = absent::rows(records);
        let clean: Vec<EpisodeRecord>;
        let all = records;
        let records = if curve.is_empty() && absent_parts.is_empty() {
            records
        } else {
            clean = records
                .iter()
                .filter(|r| r.corruption.is_none() && !r.absent_part)
                .cloned()
                .collect();
            &clean
        };
        let n = records.len();
        let ok = records.iter().filter(|r| r.success).count();
        let ious: Vec<f64> = records.iter().filter_map(|r| r.seg_iou).collect();
        let accuracy = seg_accuracy(&ious);
        let (sim_faults, segmenter_faults) = count_faults(records);
        let judged = verdicts(n, sim_faults, segmenter_faults);
        let rate = ok as f64 / judged.max(1) as f64;
        let faults = match sim_faults + segmenter_faults {
            0 => String::new(),
            f => format!(
                "; faults {f} of {n} episodes ({:.1} %, not counted)",
                100.0 * f as f64 / n.max(1) as f64
            ),
        };
        Report {
            scenario: records.first().map_or(String::new(), |r| r.scenario.clone()),
            episodes: n,
            successes: ok,
            success_rate: rate,
            success_interval: wilson_interval(ok, judged),
            sim_faults,
            segmenter_faults,
            mean_seg_iou: mean(&ious),
            seg_accuracy: accuracy,
            headline: format!(
                "part segmentation accuracy {} (paper: {:.1} %), grasp success {:.1} % (paper: {:.1} %){faults}",
                accuracy.map_or("-".to_string(), |a| format!("{:.1} %", 100.0 * a)),
                100.0 * PAPER_SEGMENTATION_ACCURACY,
                100.0 * rate,
                100.0 * PAPER_GRASP_SUCCESS
            ),
            objects: summarize(records),
            robots: summarize_robots(records),
            thresholds: Default::default(),
            unavailable_robots: Vec::new(),
            agreement: agreement::agreement(records),
            timings: timings::Timings::new(all),
            missing_episodes: Vec::new(),
            corruption: curve,
            absent_parts,
            conditions: conditions::Conditions::of(all),
        }
    }

    /// Episodes that reached a grasp verdict: all but the faults.
    pub fn verdicts(&self) -> usize {
        verdicts(self.episodes, self.sim_faults, self.segmenter_faults)
    }

    /// Faults (sim + segmenter) as a fraction of the episodes.
    pub fn fault_rate(&self) -> f64 {
        (self.sim_faults + self.segmenter_faults) as f64 / self.episodes.max(1) as f64
    }

    /// The same report, with the wall clock of the run that produced `records`.
    pub fn with_clock(mut self, clock: Option<timings::RunClock>) -> Self {
        self.timings.run = clock;
        self
    }

    /// The same report, noting robots that did not run.
    pub fn with_unavailable(mut self, robots: Vec<UnavailableRobot>) -> Self {
        self.unavailable_robots = robots;
        self
    }

    /// The same report, for a run that lacks `missing` of its scenario's `expected` episodes (a partial
    /// merge): the headline says so, and every page lists them.
    pub fn with_missing(mut self, missing: Vec<String>, expected: usize) -> Self {
        if !missing.is_empty() {
            self.headline = format!(
                "INCOMPLETE ({} of {expected} episodes missing): {}",
                missing.len(),
                self.headline
            );
        }
        self.missing_episodes = missing;
        self
    }

    /// The same report, with the wall clock of each shard a merged run was combined from.
    pub fn with_shard_clocks(mut self, clocks: Vec<timings::ShardClock>) -> Self {
        self.timings.shards = clocks;
        self
    }

    /// A warning when faults (sim + segmenter) are over the scenario's `max_fault_rate` (else
    /// [`DEFAULT_MAX_FAULT_RATE`]): the success rate then covers only part of the run, and `compare`
    /// will not judge it.
    pub fn fault_warning(&self) -> Option<String> {
        let max = self
            .thresholds
            .max_fault_rate
            .unwrap_or(DEFAULT_MAX_FAULT_RATE);
        (self.fault_rate() > max + 1e-12).then(|| {
            format!(
                "WARNING: faults in {} of {} episodes ({:.1} %: {} sim, {} segmenter), over \
                 max_fault_rate {:.1} %: the success rate covers only the {} episodes that reached a \
                 grasp verdict, and compare will call this run not valid",
                self.sim_faults + self.segmenter_faults,
                self.episodes,
                100.0 * self.fault_rate(),
                self.sim_faults,
                self.segmenter_faults,
                100.0 * max,
                self.verdicts()
            )
        })
    }

    /// Lines that qualify the numbers: the fault warning, "Not run: robot (reason)" per unavailable
    /// robot, and the episodes a partial merge lacks.
    pub fn not_run_lines(&self) -> Vec<String> {
        let mut lines: Vec<String> = self.fault_warning().into_iter().collect();
        lines.extend(
            self.unavailable_robots
                .iter()
                .map(|u| format!("Not run: robot {} ({})", u.robot, u.reason)),
        );
        if !self.missing_episodes.is_empty() {
            lines.push(format!(
                "Missing: {} episode{} of the scenario, not in any merged shard: {}",
                self.missing_episodes.len(),
                if self.missing_episodes.len() == 1 {
                    ""
                } else {
                    "s"
                },
                self.missing_episodes.join(", ")
            ));
        }
        lines
    }

    /// The same report, holding the scenario's thresholds.
    pub fn with_thresholds(mut self, thresholds: ScenarioThresholds) -> Self {
        self.thresholds = thresholds;
        self
    }

    /// The per-object table as plain text, with the overall line.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:<16} {:<10} {:<23} {:>8} {:>9} {:>8} {:>10}  failures",
            "object", "part", "robot", "episodes", "success", "seg IoU", "faults"
        );
        for r in &self.objects {
            let _ = writeln!(
                s,
                "{:<16} {:<10} {:<23} {:>8} {:>8.1}% {:>8} {:>10}  {}",
                r.object,
                r.part,
                r.robot_label(),
                r.episodes,
                100.0 * r.success_rate(),
                r.mean_seg_iou
                    .map_or("-".to_string(), |v| format!("{v:.3}")),
                r.sim_faults + r.segmenter_faults,
                r.failure_list(":", " ")
            );
        }
        let _ = writeln!(
            s,
            "overall: {}/{} grasps succeeded ({:.1}%), mean seg IoU {}{}",
            self.successes,
            self.verdicts(),
            100.0 * self.success_rate,
            self.mean_seg_iou
                .map_or("-".to_string(), |v| format!("{v:.3}")),
            self.fault_note()
        );
        if self.robots.len() > 1 {
            for r in &self.robots {
                let _ = writeln!(s, "  {}", r.line());
            }
        }
        for line in self.not_run_lines() {
            let _ = writeln!(s, "{line}");
        }
        for line in absent::lines(&self.absent_parts) {
            let _ = writeln!(s, "{line}");
        }
        if let Some(a) = &self.agreement {
            s.push_str(&a.table());
        }
        s
    }

    /// "; faults: … of n episodes (x %), not counted in the success rate" (empty without faults).
    fn fault_note(&self) -> String {
        if self.sim_faults + self.segmenter_faults == 0 {
            return String::new();
        }
        format!(
            "; faults: {} sim, {} segmenter, of {} episodes ({:.1} %), not counted in the success rate",
            self.sim_faults,
            self.segmenter_faults,
            self.episodes,
            100.0 * self.fault_rate()
        )
    }

    /// "k/v grasp verdicts succeeded (…, 95 % interval …); faults: …" for the Markdown and HTML pages.
    pub fn outcome_line(&self) -> String {
        format!(
            "{}/{} grasp verdicts succeeded ({:.1} %, 95 % interval {:.1}–{:.1} %); faults: {}{}.",
            self.successes,
            self.verdicts(),
            100.0 * self.success_rate,
            100.0 * self.success_interval.0,
            100.0 * self.success_interval.1,
            fault_cell(self.sim_faults, self.segmenter_faults),
            match self.sim_faults + self.segmenter_faults {
                0 => String::new(),
                f => format!(
                    " of {} episodes ({:.1} %), not counted in the success rate",
                    self.episodes,
                    100.0 * f as f64 / self.episodes.max(1) as f64
                ),
            }
        )
    }

    /// The report as Markdown (a table per object × robot, then the headline).
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# partgrasp report: {}\n", self.scenario);
        let _ = writeln!(s, "**{}**\n", self.headline);
        for line in self.not_run_lines() {
            let _ = writeln!(s, "> {line}\n");
        }
        let _ = writeln!(s, "{}\n", self.outcome_line());
        for line in absent::lines(&self.absent_parts) {
            let _ = writeln!(s, "{line}\n");
        }
        if self.robots.len() > 1 {
            let _ = writeln!(
                s,
                "| robot | episodes | success | 95 % interval | seg IoU | seg acc@0.5 | faults |"
            );
            let _ = writeln!(s, "|---|---|---|---|---|---|---|");
            for r in &self.robots {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} |",
                    r.robot,
                    r.episodes,
                    r.cells().join(" | ")
                );
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(
            s,
            "| object | part | robot | episodes | success | 95 % interval | seg IoU | seg acc@0.5 | faults | failures |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
        for o in &self.objects {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                o.object,
                o.part,
                o.robot_label(),
                o.episodes,
                o.cells().join(" | "),
                o.failure_list(": ", ", ")
            );
        }
        if let Some(a) = &self.agreement {
            let _ = writeln!(s, "\n{}", a.markdown());
        }
        if !self.corruption.is_empty() {
            let _ = writeln!(s, "\n{}", corruption::markdown(&self.corruption));
        }
        if !self.absent_parts.is_empty() {
            let _ = writeln!(s, "\n{}", absent::markdown(&self.absent_parts));
        }
        let _ = write!(s, "\n{}", self.timings.markdown());
        s
    }

    /// Writes `report.json`, `report.md` and `report.html` (from `records`, the run's episodes) into
    /// `dir`.
    pub fn write(&self, dir: &Path, records: &[EpisodeRecord]) -> Result<()> {
        let write = |name: &str, text: String| {
            let path = dir.join(name);
            std::fs::write(&path, text).map_err(|source| Error::Write { path, source })
        };
        write(
            "report.json",
            serde_json::to_string_pretty(self).unwrap_or_default(),
        )?;
        write("report.md", self.markdown())?;
        write(
            "report.html",
            html::page(self, records, &html::EpisodeMedia::find(dir, records)),
        )
    }

    /// Reads a `report.json`.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::base::error::read_text(path)?;
        serde_json::from_str(&text)
            .map_err(|e| Error::invalid(path, "report", format!("a partgrasp report.json ({e})")))
    }
}

/// Reads `episodes.jsonl`. A last line cut short (a run killed mid-write) is skipped; any other line
/// that does not parse is an error naming its number.
pub fn read_episodes(path: &Path) -> Result<Vec<EpisodeRecord>> {
    parse_episodes(path, &crate::base::error::read_text(path)?)
}

/// As [`read_episodes`], for the text of `path` already read.
pub fn parse_episodes(path: &Path, text: &str) -> Result<Vec<EpisodeRecord>> {
    let lines: Vec<&str> = text.lines().collect();
    let complete = text.ends_with('\n');
    let mut records = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<EpisodeRecord>(line) {
            Ok(r) => records.push(r),
            Err(_) if i + 1 == lines.len() && !complete => {}
            Err(e) => {
                return Err(Error::invalid(
                    path,
                    format!("line {}", i + 1),
                    format!("an episode record ({e})"),
                ))
            }
        }
    }
    Ok(records)
}
