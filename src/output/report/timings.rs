//! Where a run's time went: each stage's total and median over the episodes, overall and per robot,
//! and — from the run that wrote the report — its wall time, worker threads and episodes per second.
//! Stage times are per episode and measured inside the workers, so their totals add up to more than the
//! wall time on several threads.

use std::fmt::Write;

use serde::{Deserialize, Serialize};

use crate::episode::EpisodeRecord;

/// The timed stages of an episode (`Total` is the whole episode).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    Settle,
    Capture,
    Segment,
    Grasp,
    Plan,
    Execute,
    Total,
}

impl Stage {
    /// In pipeline order.
    pub const ALL: [Stage; 7] = [
        Stage::Settle,
        Stage::Capture,
        Stage::Segment,
        Stage::Grasp,
        Stage::Plan,
        Stage::Execute,
        Stage::Total,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Settle => "settle",
            Stage::Capture => "capture",
            Stage::Segment => "segment",
            Stage::Grasp => "grasp",
            Stage::Plan => "plan",
            Stage::Execute => "execute",
            Stage::Total => "total",
        }
    }

    /// This stage's time in one episode's record (ms).
    pub fn ms(self, r: &EpisodeRecord) -> f64 {
        match self {
            Stage::Settle => r.settle_ms,
            Stage::Capture => r.capture_ms,
            Stage::Segment => r.segment_ms,
            Stage::Grasp => r.grasp_ms,
            Stage::Plan => r.plan_ms,
            Stage::Execute => r.execute_ms,
            Stage::Total => r.total_ms,
        }
    }
}

/// One stage over a set of episodes.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StageTiming {
    pub stage: Stage,
    /// Summed over the episodes (s).
    pub total_s: f64,
    /// Median over the episodes (ms).
    pub median_ms: f64,
}

/// The stages of one robot's episodes.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RobotTimings {
    pub robot: String,
    pub episodes: usize,
    pub stages: Vec<StageTiming>,
}

/// How the run itself was timed (absent from a report rebuilt from episodes alone).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct RunClock {
    /// Wall time of the command that ran the episodes (s); a resumed run counts its last invocation.
    pub wall_s: f64,
    pub threads: usize,
    /// Episodes that invocation ran.
    pub episodes: usize,
}

impl RunClock {
    pub fn episodes_per_second(&self) -> f64 {
        self.episodes as f64 / self.wall_s.max(1e-9)
    }
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Timings {
    pub stages: Vec<StageTiming>,
    pub robots: Vec<RobotTimings>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunClock>,
    /// A merged run's shards, each with the clock its own run kept.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shards: Vec<ShardClock>,
}

/// One shard's wall clock, as its run directory's report kept it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct ShardClock {
    /// The shard's index and count (`K/N`).
    pub index: usize,
    pub count: usize,
    pub clock: RunClock,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

fn stages_of(records: &[&EpisodeRecord]) -> Vec<StageTiming> {
    Stage::ALL
        .iter()
        .map(|&stage| {
            let ms: Vec<f64> = records.iter().map(|r| stage.ms(r)).collect();
            StageTiming {
                stage,
                total_s: ms.iter().sum::<f64>() / 1000.0,
                median_ms: median(ms),
            }
        })
        .collect()
}

impl Timings {
    pub fn new(records: &[EpisodeRecord]) -> Self {
        let all: Vec<&EpisodeRecord> = records.iter().collect();
        let mut robots: Vec<&str> = records.iter().map(|r| r.robot.as_str()).collect();
        robots.sort_unstable();
        robots.dedup();
        Timings {
            stages: stages_of(&all),
            robots: robots
                .into_iter()
                .map(|robot| {
                    let mine: Vec<&EpisodeRecord> =
                        all.iter().copied().filter(|r| r.robot == robot).collect();
                    RobotTimings {
                        robot: robot.to_string(),
                        episodes: mine.len(),
                        stages: stages_of(&mine),
                    }
                })
                .collect(),
            run: None,
            shards: Vec::new(),
        }
    }

    /// "wall 84.2 s, 2 threads, 4.75 episodes/s" (or that the report has no clock).
    pub fn clock_line(&self) -> String {
        match &self.run {
            Some(c) => format!(
                "{} episodes in {:.1} s wall on {} thread{}: {:.2} episodes/s",
                c.episodes,
                c.wall_s,
                c.threads,
                if c.threads == 1 { "" } else { "s" },
                c.episodes_per_second()
            ),
            None if !self.shards.is_empty() => {
                let walls: Vec<f64> = self.shards.iter().map(|s| s.clock.wall_s).collect();
                let (lo, hi) = walls.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &w| {
                    (lo.min(w), hi.max(w))
                });
                let episodes: usize = self.shards.iter().map(|s| s.clock.episodes).sum();
                format!(
                    "{episodes} episodes merged from {} shards, each {lo:.1}–{hi:.1} s wall \
                     ({:.1} s summed over shards)",
                    self.shards.len(),
                    walls.iter().sum::<f64>()
                )
            }
            None => "no wall clock (report rebuilt from episodes)".to_string(),
        }
    }

    /// The stage × (all, each robot) table as text cells: a header, then one row per stage with its
    /// median and total over all episodes and its median per robot.
    pub fn cells(&self) -> (Vec<String>, Vec<Vec<String>>) {
        let mut header: Vec<String> = ["stage", "median (ms)", "total (s)"]
            .map(String::from)
            .into();
        header.extend(
            self.robots
                .iter()
                .map(|r| format!("{} median (ms)", r.robot)),
        );
        let rows = self
            .stages
            .iter()
            .enumerate()
            .map(|(k, st)| {
                let mut row = vec![
                    st.stage.name().to_string(),
                    format!("{:.0}", st.median_ms),
                    format!("{:.1}", st.total_s),
                ];
                row.extend(
                    self.robots
                        .iter()
                        .map(|r| format!("{:.0}", r.stages[k].median_ms)),
                );
                row
            })
            .collect();
        (header, rows)
    }

    /// Markdown: the clock line, then [`Self::cells`] as a table.
    pub fn markdown(&self) -> String {
        let (header, rows) = self.cells();
        let mut s = format!("## Timings\n\n{}.\n\n", self.clock_line());
        let _ = writeln!(s, "| {} |", header.join(" | "));
        let _ = writeln!(s, "|{}", "---|".repeat(header.len()));
        for row in rows {
            let _ = writeln!(s, "| {} |", row.join(" | "));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians_of_odd_even_and_empty_sets() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(Vec::new()), 0.0);
    }

    #[test]
    fn episodes_per_second_is_episodes_over_wall_time() {
        let c = RunClock {
            wall_s: 4.0,
            threads: 2,
            episodes: 20,
        };
        assert_eq!(c.episodes_per_second(), 5.0);
    }
}
