//! A run directory: `manifest.json`, `episodes.jsonl` (one flushed line per finished episode), the
//! reports, the recordings and the thumbnails. One directory holds one run: a fresh run refuses a directory that
//! already has episodes.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::base::error::{Error, Result};
use crate::episode::EpisodeRecord;
use crate::output::recording::{RecordMode, RecordTarget};
use crate::output::report::{self, Report};
use crate::run::manifest::Manifest;

/// The run directory's folder of episode thumbnails (`report.html` shows them).
pub const THUMBNAILS: &str = crate::output::thumbnail::DIR;

/// Runs of one scenario that may start in the same second before [`RunDir::create_unique`] gives up.
const MAX_SAME_SECOND: usize = 1000;

#[derive(Debug, Clone)]
pub struct RunDir {
    pub path: PathBuf,
}

impl RunDir {
    /// A new run's directory, created; refused when it already holds a run.
    pub fn create(path: PathBuf) -> Result<Self> {
        std::fs::create_dir_all(&path).map_err(|source| Error::Write {
            path: path.clone(),
            source,
        })?;
        let dir = RunDir { path };
        if dir.episodes().exists() {
            return Err(Error::RunDir {
                path: dir.path.clone(),
                message: "already holds a run (episodes.jsonl); choose a new --out, or --resume it"
                    .into(),
            });
        }
        Ok(dir)
    }

    /// An existing run's directory (to resume, replay or report).
    pub fn open(path: &Path) -> Self {
        RunDir {
            path: path.to_path_buf(),
        }
    }

    /// A new run's directory without `--out`: `<runs>/<scenario>/<UTC timestamp>`, and when another
    /// run took that name in the same second, `<timestamp>-2`, `-3`, …. Each is created with one
    /// `create_dir`, which fails if the directory exists, so two runs never share a directory.
    pub fn create_unique(runs: &Path, scenario: &str) -> Result<Self> {
        let parent = runs.join(scenario);
        std::fs::create_dir_all(&parent).map_err(|source| Error::Write {
            path: parent.clone(),
            source,
        })?;
        let stamp = timestamp();
        for k in 1..=MAX_SAME_SECOND {
            let path = match k {
                1 => parent.join(&stamp),
                _ => parent.join(format!("{stamp}-{k}")),
            };
            match std::fs::create_dir(&path) {
                Ok(()) => return Ok(RunDir { path }),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(source) => return Err(Error::Write { path, source }),
            }
        }
        Err(Error::RunDir {
            path: parent,
            message: format!("{MAX_SAME_SECOND} runs already started in second {stamp}"),
        })
    }

    pub fn episodes(&self) -> PathBuf {
        self.path.join("episodes.jsonl")
    }

    /// The finished episodes, in the order they were written.
    pub fn records(&self) -> Result<Vec<EpisodeRecord>> {
        report::read_episodes(&self.episodes())
    }

    /// Episodes already finished (0 when there are none yet), so a resumed run's clock counts only the
    /// episodes this invocation ran.
    pub fn finished_count(&self) -> usize {
        self.records().map_or(0, |r| r.len())
    }

    /// Where recordings of `mode` go: `failures/` for failed episodes, `recordings/` for all.
    pub fn record_target(&self, mode: RecordMode) -> Option<RecordTarget> {
        let sub = match mode {
            RecordMode::None => return None,
            RecordMode::Failed => "failures",
            RecordMode::All => "recordings",
        };
        Some(RecordTarget {
            mode,
            dir: self.path.join(sub),
        })
    }

    /// Where thumbnails of `mode` go: `thumbnails/` (none for `none`).
    pub fn thumbnail_target(&self, mode: RecordMode) -> Option<RecordTarget> {
        (mode != RecordMode::None).then(|| RecordTarget {
            mode,
            dir: self.path.join(THUMBNAILS),
        })
    }

    /// The report of `records`, holding what the manifest says about the scenario (the `[thresholds]`
    /// it declared, the robots it could not run) and the wall clock the run's own report.json kept.
    pub fn report(&self, records: &[EpisodeRecord]) -> Report {
        let kept = Report::load(&self.path.join("report.json")).ok();
        let (clock, shards) =
            kept.map_or((None, Vec::new()), |r| (r.timings.run, r.timings.shards));
        let manifest = Manifest::read(&self.path).ok();
        // A partial merge's missing episodes, less any a resume has run since.
        let missing: Vec<String> = manifest.as_ref().map_or(Vec::new(), |m| {
            m.missing_episodes
                .iter()
                .filter(|id| !records.iter().any(|r| &r.episode_id == *id))
                .cloned()
                .collect()
        });
        let expected = manifest.as_ref().map_or(records.len(), |m| m.episodes);
        Report::new(records)
            .with_thresholds(manifest.as_ref().map(|m| m.thresholds).unwrap_or_default())
            .with_unavailable(manifest.map(|m| m.unavailable_robots).unwrap_or_default())
            .with_missing(missing, expected)
            .with_clock(clock)
            .with_shard_clocks(shards)
    }
}

/// A run directory's report (rebuilt from its episodes), or a report.json as written.
pub fn load_report(path: &Path) -> Result<Report> {
    if path.is_dir() {
        let dir = RunDir::open(path);
        Ok(dir.report(&dir.records()?))
    } else {
        Report::load(path)
    }
}

/// UTC "YYYYMMDD-HHMMSS" from the system clock. Civil-from-days is H. Hinnant's algorithm, written out
/// because the one calendar computation the crate needs does not justify a date library.
pub fn timestamp() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0) as i64;
    civil_timestamp(secs)
}

fn civil_timestamp(secs: i64) -> String {
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_are_utc_calendar_dates() {
        assert_eq!(civil_timestamp(0), "19700101-000000");
        // 2000-02-29 (a leap day of a century leap year) 12:34:56 UTC.
        assert_eq!(civil_timestamp(951_827_696), "20000229-123456");
        // 2026-12-18 16:32:27 UTC.
        assert_eq!(civil_timestamp(1_797_611_547), "20261218-163227");
    }

    /// Regression: two runs started in the same second shared one directory (their manifests
    /// interleaved, or the loser's was kept and its replay failed).
    #[test]
    fn runs_started_in_the_same_second_get_their_own_directories() {
        let runs = tempfile::tempdir().unwrap();
        let dirs: Vec<PathBuf> = (0..3)
            .map(|_| RunDir::create_unique(runs.path(), "s").unwrap().path)
            .collect();
        assert_ne!(dirs[0], dirs[1]);
        assert_ne!(dirs[1], dirs[2]);
        assert_ne!(dirs[0], dirs[2]);
        assert!(dirs
            .iter()
            .all(|d| d.is_dir() && d.starts_with(runs.path().join("s"))));
    }

    #[test]
    fn a_directory_with_episodes_is_refused_for_a_new_run() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("episodes.jsonl"), "").unwrap();
        let err = RunDir::create(dir.path().to_path_buf()).unwrap_err();
        assert!(err.to_string().contains("already holds a run"), "{err}");
    }
}
