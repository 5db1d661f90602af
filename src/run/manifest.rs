//! `manifest.json`: what a run directory holds — the scenario (path and hash), every input file's hash,
//! the options the run was started with, the thresholds and unavailable robots the report needs — as
//! one typed struct. `--resume` and `replay` read it back and refuse a run whose inputs changed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::episode::EpisodeSettings;
use crate::output::recording::RecordMode;
use crate::output::report::{ScenarioThresholds, UnavailableRobot};
use crate::run::scenario::Scenario;
use crate::run::shard::Shard;
use crate::stage::grasp::remote::GraspKind;
use crate::stage::physics::EngineKind;
use crate::stage::segment::corrupt::CorruptionSweep;
use crate::stage::segment::SegmenterKind;
use crate::stage::sensor::SensorKind;

/// The engine(s) a run puts its episodes on: one engine, or `both` (every episode on rapier, then its
/// grasp plan executed on MuJoCo; see [`Scenario::run_on_both_engines`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum EngineChoice {
    Rapier,
    Mujoco,
    Both,
}

/// The command-line options a run was started with; a resumed run and a replay take them from here.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunOptions {
    /// `--only`: episodes whose id contains this text.
    #[serde(default)]
    pub only: Option<String>,
    #[serde(default)]
    pub sensor: Option<SensorKind>,
    #[serde(default)]
    pub segmenter: Option<SegmenterKind>,
    #[serde(default)]
    pub engine: Option<EngineChoice>,
    /// `--grasp`: the grasp generator instead of the scenario's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<GraspKind>,
    /// `--corrupt`: the oracle-mask corruptions swept instead of the scenario's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corrupt: Option<Box<CorruptionSweep>>,
    /// `--captures`: every episode's capture under `<run dir>/captures/`.
    #[serde(default)]
    pub captures: bool,
    /// Which recordings the run writes.
    #[serde(default)]
    pub record: RecordMode,
    /// Which episodes get a thumbnail in `<run dir>/thumbnails/` (failed ones by default).
    #[serde(default)]
    pub thumbnails: RecordMode,
    /// `--shard K/N` (or an array task's place): only the episodes of that shard.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
}

impl RunOptions {
    /// The options as one line of JSON, for messages that compare two runs.
    pub fn describe(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|_| format!("{self:?}"))
    }

    /// Puts `scenario` on these options: sensor, segmenter (loading its model), engine, `--only`. Then
    /// refuses an episode on an engine this build lacks, before any episode runs.
    pub fn apply(&self, scenario: &mut Scenario) -> Result<()> {
        if let Some(sensor) = self.sensor {
            scenario.set_sensor(sensor);
        }
        if let Some(segmenter) = self.segmenter {
            scenario.set_segmenter(segmenter)?;
        }
        if let Some(grasp) = self.grasp {
            scenario.set_grasp(grasp)?;
        }
        if let Some(sweep) = &self.corrupt {
            scenario.set_corruption(sweep.as_ref().clone())?;
        }
        match self.engine {
            Some(EngineChoice::Rapier) => scenario.set_engine(EngineKind::Rapier),
            Some(EngineChoice::Mujoco) => scenario.set_engine(EngineKind::Mujoco),
            Some(EngineChoice::Both) => scenario.run_on_both_engines(),
            None => {}
        }
        if let Some(filter) = &self.only {
            scenario.retain_matching(filter);
            if scenario.specs.is_empty() {
                return Err(Error::invalid(
                    &scenario.path,
                    "--only",
                    format!("text in an episode id; no episode's id contains {filter:?}"),
                ));
            }
        }
        if let Some(shard) = self.shard {
            // After `--only`: a shard of the filtered run. An empty shard is a valid run of nothing.
            scenario.specs.retain(|s| shard.holds(s));
        }
        scenario.ensure_engines()
    }
}

/// One run directory's `manifest.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    pub options: RunOptions,
    /// The scenario file as the run was given it (relative to that working directory)…
    pub scenario_path: PathBuf,
    /// …and absolute, for a resume from elsewhere.
    #[serde(default)]
    pub scenario_path_absolute: Option<PathBuf>,
    /// The scenario's name.
    pub scenario: String,
    /// xxh3 of the scenario file, 16 hex digits.
    pub scenario_hash: String,
    pub seed: u64,
    #[serde(default)]
    pub thresholds: ScenarioThresholds,
    #[serde(default)]
    pub unavailable_robots: Vec<UnavailableRobot>,
    /// xxh3 of every input file (scenario, layout, objects, robot folders, segmenter model files), by
    /// path as the run saw it (relative to `working_dir` when relative).
    #[serde(default)]
    pub asset_hashes: BTreeMap<String, String>,
    /// The working directory the run started in, against which relative paths above are resolved
    /// (absent in manifests written before it was recorded).
    #[serde(default)]
    pub working_dir: Option<PathBuf>,
    pub partgrasp_version: String,
    pub threads: usize,
    /// Episodes the run was started with (after `--only`).
    pub episodes: usize,
    pub settings: EpisodeSettings,
    /// A merged run's shards (`partgrasp merge`): each directory, its shard and its episode count.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub merged_from: Vec<MergedShard>,
    /// Episodes of the scenario a partial merge (`merge --partial`) lacks, in scenario order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub missing_episodes: Vec<String>,
}

/// One shard directory a merged run was combined from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MergedShard {
    pub dir: PathBuf,
    pub shard: Shard,
    pub episodes: usize,
}

pub const FILE: &str = "manifest.json";

impl Manifest {
    /// The manifest of a run of `scenario` about to start.
    pub fn new(scenario: &Scenario, options: RunOptions, threads: usize) -> Result<Self> {
        Ok(Manifest {
            options,
            scenario_path: scenario.path.clone(),
            scenario_path_absolute: std::fs::canonicalize(&scenario.path).ok(),
            scenario: scenario.name.clone(),
            scenario_hash: format!("{:016x}", scenario.file_hash),
            seed: scenario.seed,
            thresholds: scenario.thresholds,
            unavailable_robots: scenario.unavailable_robots.clone(),
            asset_hashes: scenario.asset_hashes()?,
            working_dir: std::env::current_dir().ok(),
            partgrasp_version: env!("CARGO_PKG_VERSION").to_string(),
            threads,
            episodes: scenario.specs.len(),
            settings: scenario.settings.clone(),
            merged_from: Vec::new(),
            missing_episodes: Vec::new(),
        })
    }

    /// The scenario file: the path as given when it exists from here, else the absolute one.
    pub fn scenario_file(&self) -> PathBuf {
        match &self.scenario_path_absolute {
            Some(abs) if !self.scenario_path.exists() => abs.clone(),
            _ => self.scenario_path.clone(),
        }
    }

    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(FILE);
        let text = serde_json::to_string_pretty(self).map_err(|e| Error::Write {
            path: path.clone(),
            source: std::io::Error::other(e),
        })?;
        std::fs::write(&path, text).map_err(|source| Error::Write { path, source })
    }

    /// Reads `<dir>/manifest.json`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(FILE);
        Self::from_json(&crate::base::error::read_text(&path)?, &path)
    }

    /// A manifest from its JSON text (errors name `path`).
    pub fn from_json(text: &str, path: &Path) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| Error::RunDir {
            path: path.to_path_buf(),
            message: format!("not a partgrasp manifest ({e})"),
        })
    }

    /// The run's scenario, loaded from the path the manifest names, with the run's options applied;
    /// an error if the scenario file or any input changed since the run started (resuming or
    /// replaying would mix two experiments).
    pub fn scenario(&self, dir: &Path) -> Result<Scenario> {
        let path = dir.join(FILE);
        let scenario_path = self.scenario_file();
        let mut scenario = Scenario::load(&scenario_path)?;
        let now = format!("{:016x}", scenario.file_hash);
        if self.scenario_hash != now {
            return Err(Error::RunDir {
                path,
                message: format!(
                    "the scenario {} changed since the run started (hash {} then, {now} now); \
                     resuming or replaying would mix two experiments",
                    scenario_path.display(),
                    self.scenario_hash
                ),
            });
        }
        // The segmenter's model files are inputs too: load them before hashing.
        if let Some(segmenter) = self.options.segmenter {
            scenario.set_segmenter(segmenter)?;
        }
        // Files are compared by where they are, not by how a path spelled them: a replay from another
        // working directory sees the same files under other relative paths.
        let current: BTreeMap<PathBuf, String> = scenario
            .asset_hashes()?
            .into_iter()
            .map(|(file, hash)| (canonical(Path::new(&file), None), hash))
            .collect();
        let changed: Vec<&str> = self
            .asset_hashes
            .iter()
            .filter(|(file, hash)| {
                current.get(&canonical(Path::new(file), self.working_dir.as_deref())) != Some(*hash)
            })
            .map(|(file, _)| file.as_str())
            .collect();
        if !changed.is_empty() {
            return Err(Error::RunDir {
                path,
                message: format!(
                    "inputs changed since the run started: {}",
                    changed.join(", ")
                ),
            });
        }
        // The segmenter is on already (its files were hashed above).
        RunOptions {
            segmenter: None,
            ..self.options.clone()
        }
        .apply(&mut scenario)?;
        Ok(scenario)
    }
}

/// `file` as an absolute path without `..`, a relative one taken from `base` (else the current
/// directory); as joined when it does not exist (a deleted input then reads as changed).
fn canonical(file: &Path, base: Option<&Path>) -> PathBuf {
    let joined = match base {
        Some(base) if file.is_relative() => base.join(file),
        _ => file.to_path_buf(),
    };
    std::fs::canonicalize(&joined).unwrap_or(joined)
}
