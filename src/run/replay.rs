//! `partgrasp replay`: re-runs one finished episode from its run's manifest and says whether it
//! reproduced the recorded result bit for bit (timings aside), and if not, which fields differ.

use std::path::{Path, PathBuf};

use crate::base::error::{Error, Result};
use crate::episode::EpisodeRecord;
use crate::output::recording::{RecordMode, RecordTarget, AVAILABLE, NEEDS_RERUN};
use crate::run::dir::RunDir;
use crate::run::manifest::Manifest;

/// What a replay found.
#[derive(Debug)]
pub struct Replay {
    /// The record the replay produced.
    pub record: EpisodeRecord,
    /// Its Rerun recording, when one was asked for.
    pub recording: Option<PathBuf>,
    /// `field: recorded X, replayed Y` for each field (timings aside) that differs; empty when it
    /// reproduced.
    pub differences: Vec<String>,
}

/// Replays `episode` of the run in `run`; with `record`, also writes its recording to
/// `<run>/replays/<episode>.rrd`.
pub fn replay(run: &Path, episode: &str, record: bool) -> Result<Replay> {
    if record && !AVAILABLE {
        return Err(Error::NotInThisBuild {
            message: NEEDS_RERUN.to_string(),
        });
    }
    let scenario = Manifest::read(run)?.scenario(run)?;
    let not_found = |message: String| Error::RunDir {
        path: run.to_path_buf(),
        message,
    };
    let spec = scenario
        .specs
        .iter()
        .find(|s| s.episode_id == episode)
        .ok_or_else(|| {
            not_found(format!(
                "{} has no episode {episode:?}",
                scenario.path.display()
            ))
        })?;
    let recorded = RunDir::open(run)
        .records()?
        .into_iter()
        .find(|r| r.episode_id == episode)
        .ok_or_else(|| not_found(format!("{episode} did not finish in this run")))?;
    let target = record.then(|| RecordTarget {
        mode: RecordMode::All,
        dir: run.join("replays"),
    });
    let (again, recording) = scenario.run_one_recorded(spec, target.as_ref())?;
    Ok(Replay {
        differences: differences(&recorded, &again),
        record: again,
        recording,
    })
}

/// The fields of two records that differ, timings (`*_ms`) aside.
pub fn differences(recorded: &EpisodeRecord, replayed: &EpisodeRecord) -> Vec<String> {
    let strip = |r: &EpisodeRecord| {
        let mut v = serde_json::to_value(r).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            o.retain(|k, _| !k.ends_with("_ms"));
        }
        v
    };
    let (then, now) = (strip(recorded), strip(replayed));
    then.as_object()
        .into_iter()
        .flatten()
        .filter(|(k, v)| now.get(k.as_str()) != Some(v))
        .map(|(k, v)| format!("{k}: recorded {v}, replayed {}", now[k.as_str()]))
        .collect()
}
