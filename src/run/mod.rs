//! Runs: a scenario file expanded into episodes ([`scenario`]), executed in parallel and appended to a
//! run directory ([`dir`]) whose [`manifest`] pins the inputs; [`replay`] re-runs one episode of it.
//!
//! [`prepare`] turns what a user asked for ([`RunRequest`]) into a run ready to go — a fresh directory
//! or a resumed one, the scenario with the options applied, the manifest written — and
//! [`PreparedRun::execute`] runs it and writes the reports. The binary only parses and prints.

pub mod bounds;
pub mod dir;
pub mod manifest;
pub mod merge;
pub mod replay;
pub mod scenario;
pub mod shard;
pub mod sweep;

use std::path::PathBuf;
use std::time::Instant;

use crate::base::error::Result;
use crate::episode::EpisodeRecord;
use crate::output::recording::RecordMode;
use crate::output::report::timings::RunClock;
use crate::output::report::Report;
use dir::RunDir;
use manifest::{Manifest, RunOptions};
use scenario::Scenario;

/// What a user asked for: a scenario with options, or a run directory to resume.
#[derive(Debug, Clone)]
pub enum RunRequest {
    Fresh {
        scenario: PathBuf,
        /// The run directory (`--out`), else `<runs>/<scenario>/<timestamp>`.
        out: Option<PathBuf>,
        runs: PathBuf,
        options: RunOptions,
        /// `--record`, before [`RecordMode::resolve`] fills in the build's default.
        record: Option<RecordMode>,
        /// `--resume-if-exists`: when `out` already holds a run of this scenario with these options
        /// (a requeued array task), resume it instead of refusing the directory.
        resume_existing: bool,
    },
    /// Continue an interrupted run: its manifest gives the scenario and the options.
    Resume { dir: PathBuf },
}

/// A run ready to execute.
pub struct PreparedRun {
    pub scenario: Scenario,
    pub dir: RunDir,
    pub options: RunOptions,
    /// Episodes finished before this invocation (a resumed run's).
    pub finished_before: usize,
    resumed: bool,
}

/// A finished run: its records in scenario order and the report written beside them.
pub struct FinishedRun {
    pub records: Vec<EpisodeRecord>,
    pub report: Report,
    pub dir: RunDir,
}

/// Opens or creates the run directory, loads the scenario with the options applied, and writes a
/// fresh run's manifest (`threads` is recorded in it).
pub fn prepare(request: RunRequest, threads: usize) -> Result<PreparedRun> {
    match request {
        RunRequest::Resume { dir } => {
            let manifest = Manifest::read(&dir)?;
            let mut scenario = manifest.scenario(&dir)?;
            let dir = RunDir::open(&dir);
            scenario.record =
                dir.record_target(RecordMode::resolve(Some(manifest.options.record))?);
            scenario.thumbnails = dir.thumbnail_target(manifest.options.thumbnails);
            Ok(PreparedRun {
                scenario,
                finished_before: dir.finished_count(),
                dir,
                options: manifest.options,
                resumed: true,
            })
        }
        RunRequest::Fresh {
            scenario,
            out,
            runs,
            mut options,
            record,
            resume_existing,
        } => {
            let mut scenario = Scenario::load(&scenario)?;
            options.apply(&mut scenario)?;
            options.record = RecordMode::resolve(record)?;
            if let Some(out) = out.as_ref().filter(|o| resume_existing && has_manifest(o)) {
                same_run(out, &scenario, &options)?;
                return prepare(RunRequest::Resume { dir: out.clone() }, threads);
            }
            let dir = match out {
                Some(out) => RunDir::create(out)?,
                None => RunDir::create_unique(&runs, &scenario.name)?,
            };
            scenario.record = dir.record_target(options.record);
            scenario.thumbnails = dir.thumbnail_target(options.thumbnails);
            Manifest::new(&scenario, options.clone(), threads)?.write(&dir.path)?;
            Ok(PreparedRun {
                scenario,
                dir,
                options,
                finished_before: 0,
                resumed: false,
            })
        }
    }
}

fn has_manifest(dir: &std::path::Path) -> bool {
    dir.join(manifest::FILE).is_file()
}

/// `--resume-if-exists`: the run in `dir` must be this scenario (same file hash) with these options;
/// its inputs are checked when it resumes.
fn same_run(dir: &std::path::Path, scenario: &Scenario, options: &RunOptions) -> Result<()> {
    let m = Manifest::read(dir)?;
    let hash = format!("{:016x}", scenario.file_hash);
    let refuse = |what: String| crate::base::error::Error::RunDir {
        path: dir.to_path_buf(),
        message: format!(
            "holds another run ({what}); --resume-if-exists resumes only the same scenario \
             with the same options: choose another --out"
        ),
    };
    if m.scenario_hash != hash {
        return Err(refuse(format!(
            "scenario {} hash {}, not {hash}",
            m.scenario, m.scenario_hash
        )));
    }
    if &m.options != options {
        return Err(refuse(format!(
            "options {}, not {}",
            m.options.describe(),
            options.describe()
        )));
    }
    Ok(())
}

impl PreparedRun {
    /// Runs every episode not yet finished (calling `on_done` after each), then writes report.json,
    /// report.md and report.html.
    pub fn execute(mut self, on_done: impl Fn(&EpisodeRecord) + Sync) -> Result<FinishedRun> {
        if self.options.captures {
            self.scenario.resources.capture_dir = Some(self.dir.path.join("captures"));
        }
        let started = Instant::now();
        let episodes = self.dir.episodes();
        let records = if self.resumed && episodes.exists() {
            self.scenario.resume(&episodes, on_done)?
        } else {
            self.scenario.run(&episodes, on_done)?
        };
        let clock = RunClock {
            wall_s: started.elapsed().as_secs_f64(),
            threads: rayon::current_num_threads(),
            episodes: records.len().saturating_sub(self.finished_before),
        };
        let report = Report::new(&records)
            .with_thresholds(self.scenario.thresholds)
            .with_unavailable(self.scenario.unavailable_robots.clone())
            .with_clock(Some(clock));
        report.write(&self.dir.path, &records)?;
        Ok(FinishedRun {
            records,
            report,
            dir: self.dir,
        })
    }
}
