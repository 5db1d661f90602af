//! Cross-engine agreement (`--engine both`): every episode ran on two engines from the same scene and
//! the same grasp plan, so a different verdict is a physics difference. The disagreements are what a
//! user looks at first: grasps whose outcome depends on the engine are grasps close to an edge.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde::{Deserialize, Serialize};

use crate::episode::EpisodeRecord;

/// One object × part × robot: how often each engine succeeded, and how often they agreed.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ObjectAgreement {
    pub object: String,
    /// The target part (reports from before it: empty).
    #[serde(default)]
    pub part: String,
    pub robot: String,
    pub pairs: usize,
    /// Successes on each engine, in [`Agreement::engines`] order.
    pub successes: [usize; 2],
    pub agreeing: usize,
}

/// An episode whose verdict differs between the engines.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Disagreement {
    /// The episode id without its engine suffix.
    pub episode: String,
    pub object: String,
    pub robot: String,
    /// "success" or "failure reason: detail", per engine.
    pub outcomes: [String; 2],
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Agreement {
    pub engines: [String; 2],
    pub pairs: usize,
    pub agreeing: usize,
    pub rate: f64,
    pub objects: Vec<ObjectAgreement>,
    pub disagreements: Vec<Disagreement>,
}

fn outcome(r: &EpisodeRecord) -> String {
    if r.success {
        return "success".to_string();
    }
    match (&r.failure, &r.failure_detail) {
        (Some(f), Some(d)) => format!("{}: {d}", f.as_str()),
        (Some(f), None) => f.as_str().to_string(),
        _ => "failure".to_string(),
    }
}

/// Pairs each episode that executed another's grasp plan (`plan_from`) with that episode, the leader
/// first. None unless the run holds exactly two engines and at least one pair.
pub fn agreement(records: &[EpisodeRecord]) -> Option<Agreement> {
    let engines: std::collections::BTreeSet<&str> =
        records.iter().map(|r| r.engine.name()).collect();
    if engines.len() != 2 {
        return None;
    }
    let by_id: BTreeMap<&str, &EpisodeRecord> =
        records.iter().map(|r| (r.episode_id.as_str(), r)).collect();
    // Named by the leader's id without its engine suffix (the id both episodes were made from).
    let mut by_base: BTreeMap<&str, [Option<&EpisodeRecord>; 2]> = BTreeMap::new();
    for follower in records {
        let Some(leader) = follower.plan_from.as_deref().and_then(|id| by_id.get(id)) else {
            continue;
        };
        let suffix = format!("-{}", leader.engine);
        let base = leader
            .episode_id
            .strip_suffix(&suffix)
            .unwrap_or(&leader.episode_id);
        by_base.insert(base, [Some(*leader), Some(follower)]);
    }
    let first = by_base.values().next()?;
    let engines = first.map(|r| r.map_or("", |r| r.engine.name()));
    // An object asked for by two parts (grasp20-parts: a kettle's lid and spout) is two rows.
    let mut objects: BTreeMap<(String, String, String), ObjectAgreement> = BTreeMap::new();
    let mut disagreements = Vec::new();
    let (mut pairs, mut agreeing) = (0, 0);
    for (base, pair) in by_base {
        let [Some(x), Some(y)] = pair else { continue };
        pairs += 1;
        let o = objects
            .entry((x.object.clone(), x.part.clone(), x.robot.clone()))
            .or_insert_with(|| ObjectAgreement {
                object: x.object.clone(),
                part: x.part.clone(),
                robot: x.robot.clone(),
                pairs: 0,
                successes: [0, 0],
                agreeing: 0,
            });
        o.pairs += 1;
        o.successes[0] += x.success as usize;
        o.successes[1] += y.success as usize;
        if x.success == y.success {
            o.agreeing += 1;
            agreeing += 1;
        } else {
            disagreements.push(Disagreement {
                episode: base.to_string(),
                object: x.object.clone(),
                robot: x.robot.clone(),
                outcomes: [outcome(x), outcome(y)],
            });
        }
    }
    (pairs > 0).then(|| Agreement {
        engines: engines.map(str::to_string),
        pairs,
        agreeing,
        rate: agreeing as f64 / pairs as f64,
        objects: objects.into_values().collect(),
        disagreements,
    })
}

impl Agreement {
    /// A row's object, with its part where the run asks for the object by more than one.
    pub fn name(&self, o: &ObjectAgreement) -> String {
        let parts = self
            .objects
            .iter()
            .filter(|x| x.object == o.object && x.part != o.part)
            .count();
        if parts > 0 {
            format!("{} {}", o.object, o.part)
        } else {
            o.object.clone()
        }
    }

    /// "engines agree on k/n episodes (r %)".
    pub fn headline(&self) -> String {
        format!(
            "{} and {} agree on {}/{} episodes ({:.1} %)",
            self.engines[0],
            self.engines[1],
            self.agreeing,
            self.pairs,
            100.0 * self.rate
        )
    }

    /// Plain-text table: per object, then each disagreement.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{}", self.headline());
        let _ = writeln!(
            s,
            "{:<16} {:<14} {:>6} {:>9} {:>9} {:>6}",
            "object", "robot", "pairs", self.engines[0], self.engines[1], "agree"
        );
        for o in &self.objects {
            let _ = writeln!(
                s,
                "{:<16} {:<14} {:>6} {:>9} {:>9} {:>6}",
                self.name(o),
                o.robot,
                o.pairs,
                o.successes[0],
                o.successes[1],
                o.agreeing
            );
        }
        for d in &self.disagreements {
            let _ = writeln!(
                s,
                "disagree: {}  {}: {}  |  {}: {}",
                d.episode, self.engines[0], d.outcomes[0], self.engines[1], d.outcomes[1]
            );
        }
        s
    }

    /// Markdown section.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "## Engine agreement\n\n**{}**\n", self.headline());
        let _ = writeln!(
            s,
            "| object | robot | pairs | {} successes | {} successes | agree |",
            self.engines[0], self.engines[1]
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|");
        for o in &self.objects {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                self.name(o),
                o.robot,
                o.pairs,
                o.successes[0],
                o.successes[1],
                o.agreeing
            );
        }
        if !self.disagreements.is_empty() {
            let _ = writeln!(
                s,
                "\n| episode | {} | {} |\n|---|---|---|",
                self.engines[0], self.engines[1]
            );
            for d in &self.disagreements {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} |",
                    d.episode, d.outcomes[0], d.outcomes[1]
                );
            }
        }
        s
    }
}
