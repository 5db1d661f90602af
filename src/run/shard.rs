//! Shards: one scenario split over the tasks of an array job (Slurm, a Kubernetes Indexed Job), each
//! task running a deterministic share of the episodes into an ordinary run directory that
//! [`merge`](crate::run::merge) later combines.
//!
//! An episode's shard is `xxh3_64(key) mod N`, where the key is its episode id, or for an episode that
//! executes another's grasp plan (`--engine both`) the id of the episode it follows — so a pair never
//! splits, and adding an object to a scenario moves no other episode to another shard. Hashing gives
//! shards of unequal size (for 20 episodes over 7 shards, 0 to 6 each); an empty shard is a valid run
//! of no episodes. A round-robin over the scenario order would balance better but reshuffles every
//! shard when one object is added, which breaks resuming a requeued task after the scenario grew.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::episode::EpisodeSpec;

/// Shard `index` of `count` (0-based), as `--shard K/N` writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

/// The one shard of one: every episode.
pub const WHOLE: Shard = Shard { index: 0, count: 1 };

impl Shard {
    /// Shard `index` of `count`; `count` ≥ 1 and `index` < `count`.
    pub fn new(index: usize, count: usize) -> std::result::Result<Self, String> {
        if count == 0 {
            return Err("the shard count must be at least 1".into());
        }
        if index >= count {
            return Err(format!(
                "shard index {index} is not below the shard count {count} (indices are 0-based)"
            ));
        }
        Ok(Shard { index, count })
    }

    /// The shard an episode with grouping key `key` belongs to, out of `count`.
    pub fn index_of(key: &str, count: usize) -> usize {
        (xxhash_rust::xxh3::xxh3_64(key.as_bytes()) % count.max(1) as u64) as usize
    }

    /// The key that decides `spec`'s shard: the episode it follows, else its own id.
    pub fn key(spec: &EpisodeSpec) -> &str {
        spec.plan_from.as_deref().unwrap_or(&spec.episode_id)
    }

    /// Whether `spec` belongs to this shard.
    pub fn holds(&self, spec: &EpisodeSpec) -> bool {
        Self::index_of(Self::key(spec), self.count) == self.index
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    /// `K/N`, e.g. `0/4` … `3/4`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("{s:?} is not K/N (shard K of N, 0-based, e.g. 0/4)"))?;
        let parse = |what: &str, v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("{s:?}: the {what} {v:?} is not a whole number"))
        };
        Shard::new(parse("shard index", k)?, parse("shard count", n)?)
    }
}

/// Where a run's shard came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ShardSource {
    /// `--shard K/N`.
    Flag,
    /// A Slurm array task: `SLURM_ARRAY_TASK_ID` (and its count, min and step).
    Slurm,
    /// A Kubernetes Indexed Job: `JOB_COMPLETION_INDEX` with [`COUNT_VARIABLE`].
    Kubernetes,
}

impl ShardSource {
    /// Where the shard came from, for the run's log.
    pub fn describe(&self) -> &'static str {
        match self {
            ShardSource::Flag => "--shard",
            ShardSource::Slurm => "Slurm array task: SLURM_ARRAY_TASK_ID",
            ShardSource::Kubernetes => "Kubernetes Indexed Job: JOB_COMPLETION_INDEX",
        }
    }
}

/// The variable that gives a Kubernetes Indexed Job's shard count: Kubernetes passes each pod its
/// `JOB_COMPLETION_INDEX` but not the Job's `completions`, so the Job's manifest sets this to the same
/// number (deploy/k8s/grasp20-job.yaml).
pub const COUNT_VARIABLE: &str = "PARTGRASP_SHARD_COUNT";

/// The shard a run takes: `--shard` if given; else, inside a Slurm array task, the task's place in the
/// array; else, in a Kubernetes Indexed Job pod, its completion index of [`COUNT_VARIABLE`]; else none
/// (every episode). `var` looks an environment variable up (`std::env::var(..).ok()` in the binary).
pub fn resolve(
    flag: Option<Shard>,
    var: impl Fn(&str) -> Option<String>,
) -> Result<Option<(Shard, ShardSource)>> {
    if let Some(shard) = flag {
        return Ok(Some((shard, ShardSource::Flag)));
    }
    if let Some(id) = var("SLURM_ARRAY_TASK_ID") {
        return slurm(&id, &var).map(|s| Some((s, ShardSource::Slurm)));
    }
    if let Some(index) = var("JOB_COMPLETION_INDEX") {
        let count = var(COUNT_VARIABLE).ok_or_else(|| Error::Environment {
            variable: COUNT_VARIABLE.into(),
            message: format!(
                "JOB_COMPLETION_INDEX is {index:?} (a Kubernetes Indexed Job) but {COUNT_VARIABLE} \
                 is not set: set it to the Job's `completions`, or pass --shard K/N"
            ),
        })?;
        let index = number("JOB_COMPLETION_INDEX", &index)?;
        let count = number(COUNT_VARIABLE, &count)?;
        let shard = Shard::new(index, count).map_err(|message| Error::Environment {
            variable: "JOB_COMPLETION_INDEX".into(),
            message,
        })?;
        return Ok(Some((shard, ShardSource::Kubernetes)));
    }
    Ok(None)
}

/// A Slurm array task's shard: index `(ID − MIN) / STEP` of `COUNT` (Slurm sets all four in every
/// array task; `--array=0-6:2` gives IDs 0, 2, 4, 6 and shards 0…3 of 4).
fn slurm(id: &str, var: &impl Fn(&str) -> Option<String>) -> Result<Shard> {
    let id = number("SLURM_ARRAY_TASK_ID", id)?;
    let get =
        |name: &str| -> Result<Option<usize>> { var(name).map(|v| number(name, &v)).transpose() };
    let min = get("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
    let step = get("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
    let count = match get("SLURM_ARRAY_TASK_COUNT")? {
        Some(c) => c,
        None => {
            let max = get("SLURM_ARRAY_TASK_MAX")?.ok_or_else(|| Error::Environment {
                variable: "SLURM_ARRAY_TASK_COUNT".into(),
                message: "a Slurm array task without SLURM_ARRAY_TASK_COUNT or \
                          SLURM_ARRAY_TASK_MAX: pass --shard K/N"
                    .into(),
            })?;
            max.saturating_sub(min) / step + 1
        }
    };
    let offset = id.checked_sub(min).filter(|o| o % step == 0);
    let Some(offset) = offset else {
        return Err(Error::Environment {
            variable: "SLURM_ARRAY_TASK_ID".into(),
            message: format!(
                "task {id} is not on the array's grid (min {min}, step {step}); \
                 an array with gaps (--array=0,3,7) needs --shard K/N"
            ),
        });
    };
    Shard::new(offset / step, count).map_err(|message| Error::Environment {
        variable: "SLURM_ARRAY_TASK_ID".into(),
        message: format!(
            "{message} (an array with gaps, e.g. --array=0,3,7, needs --shard K/N per task)"
        ),
    })
}

fn number(name: &str, value: &str) -> Result<usize> {
    value.trim().parse().map_err(|_| Error::Environment {
        variable: name.into(),
        message: format!("{value:?} is not a whole number"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let map: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| map.get(k).cloned()
    }

    #[test]
    fn k_of_n_parses_and_bad_forms_say_why() {
        assert_eq!("2/7".parse::<Shard>(), Ok(Shard { index: 2, count: 7 }));
        for (bad, why) in [
            ("7/7", "not below"),
            ("0/0", "at least 1"),
            ("3", "K/N"),
            ("a/4", "not a whole number"),
            ("-1/4", "not a whole number"),
        ] {
            let err = bad.parse::<Shard>().unwrap_err();
            assert!(err.contains(why), "{bad}: {err}");
        }
    }

    #[test]
    fn the_flag_wins_over_the_environment() {
        let flag = Some(Shard { index: 1, count: 2 });
        let got = resolve(flag, env(&[("SLURM_ARRAY_TASK_ID", "3")])).unwrap();
        assert_eq!(got, Some((Shard { index: 1, count: 2 }, ShardSource::Flag)));
        assert_eq!(resolve(None, env(&[])).unwrap(), None);
    }

    #[test]
    fn a_slurm_array_task_is_its_place_in_the_array() {
        let task = |pairs: &[(&str, &str)]| resolve(None, env(pairs)).unwrap().unwrap().0;
        let count = [
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(task(&count), Shard { index: 2, count: 4 });
        // --array=1-4: IDs 1…4 are shards 0…3.
        let from_one = [
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "4"),
        ];
        assert_eq!(task(&from_one), Shard { index: 3, count: 4 });
        // --array=0-6:2: IDs 0, 2, 4, 6 are shards 0…3.
        let stepped = [
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(task(&stepped), Shard { index: 2, count: 4 });
        let gap = [
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ];
        let err = resolve(None, env(&gap)).unwrap_err().to_string();
        assert!(
            err.contains("SLURM_ARRAY_TASK_ID") && err.contains("--shard"),
            "{err}"
        );
    }

    #[test]
    fn a_kubernetes_index_needs_its_count() {
        let pod = [("JOB_COMPLETION_INDEX", "5"), (COUNT_VARIABLE, "8")];
        let got = resolve(None, env(&pod)).unwrap().unwrap();
        assert_eq!(got, (Shard { index: 5, count: 8 }, ShardSource::Kubernetes));
        let err = resolve(None, env(&[("JOB_COMPLETION_INDEX", "5")]))
            .unwrap_err()
            .to_string();
        assert!(err.contains(COUNT_VARIABLE), "{err}");
        let over = [("JOB_COMPLETION_INDEX", "8"), (COUNT_VARIABLE, "8")];
        assert!(resolve(None, env(&over)).is_err());
    }

    /// 200 ids spread over 7 shards: none empty, none with more than twice its share.
    #[test]
    fn ids_spread_over_every_shard() {
        let mut sizes = [0usize; 7];
        for i in 0..200 {
            sizes[Shard::index_of(&format!("obj{i}-handle-r-part-p0"), 7)] += 1;
        }
        assert!(sizes.iter().all(|&n| n > 0 && n < 2 * 200 / 7), "{sizes:?}");
    }
}
