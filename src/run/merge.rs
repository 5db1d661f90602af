//! `partgrasp merge`: shard run directories ([`shard`](crate::run::shard)) combined into the one run
//! directory a single machine would have written — manifest, `episodes.jsonl` in scenario order, the
//! reports, recordings, thumbnails and captures.
//!
//! Merging refuses what would mix experiments or lose episodes silently, naming the directory and the
//! field: shards of another scenario, other inputs, other options, another partgrasp or another shard
//! count; a shard given twice; an episode in two shards or in the wrong one; and missing episodes —
//! a shard that never ran, or one killed before it finished — unless `partial` is asked for, which
//! merges what exists and lists the rest in the manifest and the report.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::base::error::{Error, Result};
use crate::episode::{EpisodeRecord, EpisodeSpec};
use crate::output::report::timings::ShardClock;
use crate::output::report::Report;
use crate::run::dir::RunDir;
use crate::run::manifest::{EngineChoice, Manifest, MergedShard};
use crate::run::scenario::Scenario;
use crate::run::shard::{Shard, WHOLE};

/// Missing episodes named in an error before "and N more".
const LISTED: usize = 20;

/// A merged run: its records in scenario order, the report written beside them, and the episodes a
/// partial merge lacks.
pub struct MergedRun {
    pub records: Vec<EpisodeRecord>,
    pub report: Report,
    pub dir: RunDir,
    pub missing: Vec<String>,
}

/// One shard's directory as merge reads it.
struct ShardDir {
    path: PathBuf,
    manifest: Manifest,
    shard: Shard,
}

/// Merges the shard directories `dirs` into a new run directory `out`.
pub fn merge(dirs: &[PathBuf], out: &Path, partial: bool) -> Result<MergedRun> {
    let shards = read_shards(dirs)?;
    check_same_run(&shards)?;
    check_distinct(&shards)?;
    let specs = expected_specs(&shards[0])?;
    let by_id = collect(&shards, &specs)?;
    let missing: Vec<String> = specs
        .iter()
        .filter(|s| !by_id.contains_key(&s.episode_id))
        .map(|s| s.episode_id.clone())
        .collect();
    if !missing.is_empty() && !partial {
        return Err(missing_error(&shards, &specs, &by_id, out));
    }
    let records: Vec<EpisodeRecord> = specs
        .iter()
        .filter_map(|s| by_id.get(&s.episode_id).map(|(r, _)| r.clone()))
        .collect();
    let dir = RunDir::create(out.to_path_buf())?;
    let manifest = merged_manifest(&shards, &by_id, specs.len(), missing.clone());
    manifest.write(&dir.path)?;
    write_records(&dir.episodes(), &records)?;
    for s in &shards {
        for sub in ["failures", "recordings", "captures", super::dir::THUMBNAILS] {
            copy_tree(&s.path.join(sub), &dir.path.join(sub))?;
        }
    }
    let report = Report::new(&records)
        .with_thresholds(manifest.thresholds)
        .with_unavailable(manifest.unavailable_robots.clone())
        .with_missing(missing.clone(), specs.len())
        .with_shard_clocks(shard_clocks(&shards));
    report.write(&dir.path, &records)?;
    Ok(MergedRun {
        records,
        report,
        dir,
        missing,
    })
}

fn read_shards(dirs: &[PathBuf]) -> Result<Vec<ShardDir>> {
    if dirs.is_empty() {
        return Err(Error::Merge {
            path: PathBuf::from("."),
            field: "shards".into(),
            message: "no shard directory given".into(),
        });
    }
    dirs.iter()
        .map(|path| {
            let manifest = Manifest::read(path)?;
            Ok(ShardDir {
                shard: manifest.options.shard.unwrap_or(WHOLE),
                path: path.clone(),
                manifest,
            })
        })
        .collect()
}

/// Every shard ran the same experiment as the first: scenario, inputs, options, settings, version
/// and shard count.
fn check_same_run(shards: &[ShardDir]) -> Result<()> {
    let first = &shards[0];
    let m0 = &first.manifest;
    for s in &shards[1..] {
        let m = &s.manifest;
        let differs = |field: &str, here: String, there: String| Error::Merge {
            path: s.path.clone(),
            field: field.into(),
            message: format!(
                "{here} here, {there} in {}: shards of different runs cannot be merged",
                first.path.display()
            ),
        };
        if m.scenario != m0.scenario || m.scenario_hash != m0.scenario_hash {
            return Err(differs(
                "scenario",
                format!("{} (hash {})", m.scenario, m.scenario_hash),
                format!("{} (hash {})", m0.scenario, m0.scenario_hash),
            ));
        }
        if let Some((file, here, there)) = first_difference(&m.asset_hashes, &m0.asset_hashes) {
            return Err(differs(&format!("asset_hashes[{file}]"), here, there));
        }
        let unsharded = |m: &Manifest| {
            let mut o = m.options.clone();
            o.shard = None;
            o
        };
        if unsharded(m) != unsharded(m0) {
            return Err(differs(
                "options",
                unsharded(m).describe(),
                unsharded(m0).describe(),
            ));
        }
        if m.seed != m0.seed {
            return Err(differs("seed", m.seed.to_string(), m0.seed.to_string()));
        }
        if m.settings != m0.settings {
            return Err(differs("settings", "one".into(), "other settings".into()));
        }
        if m.partgrasp_version != m0.partgrasp_version {
            return Err(differs(
                "partgrasp_version",
                m.partgrasp_version.clone(),
                m0.partgrasp_version.clone(),
            ));
        }
        if s.shard.count != first.shard.count {
            return Err(differs(
                "shard count",
                s.shard.to_string(),
                first.shard.to_string(),
            ));
        }
    }
    Ok(())
}

/// The first input whose hash differs between two manifests: (file, hash here, hash there).
fn first_difference(
    here: &BTreeMap<String, String>,
    there: &BTreeMap<String, String>,
) -> Option<(String, String, String)> {
    let files: BTreeSet<&String> = here.keys().chain(there.keys()).collect();
    files.into_iter().find_map(|f| {
        let (a, b) = (here.get(f), there.get(f));
        (a != b).then(|| {
            let show = |h: Option<&String>| h.map_or("absent".to_string(), |h| format!("hash {h}"));
            (f.clone(), show(a), show(b))
        })
    })
}

fn check_distinct(shards: &[ShardDir]) -> Result<()> {
    let mut seen: BTreeMap<usize, &Path> = BTreeMap::new();
    for s in shards {
        if let Some(other) = seen.insert(s.shard.index, &s.path) {
            return Err(Error::Merge {
                path: s.path.clone(),
                field: "shard".into(),
                message: format!(
                    "shard {} is given twice (also {})",
                    s.shard,
                    other.display()
                ),
            });
        }
    }
    Ok(())
}

/// The episodes of the whole run the shards split: the scenario the first shard names (unchanged since,
/// by its hash), with the run's `--engine both` and `--only`, without any shard.
fn expected_specs(first: &ShardDir) -> Result<Vec<EpisodeSpec>> {
    let m = &first.manifest;
    let file = m.scenario_file();
    let mut scenario = Scenario::load_without_models(&file)?;
    let now = format!("{:016x}", scenario.file_hash);
    if now != m.scenario_hash {
        return Err(Error::Merge {
            path: first.path.clone(),
            field: "scenario_hash".into(),
            message: format!(
                "the scenario {} changed since the shards ran (hash {} then, {now} now)",
                file.display(),
                m.scenario_hash
            ),
        });
    }
    if m.options.engine == Some(EngineChoice::Both) {
        scenario.run_on_both_engines();
    }
    if let Some(filter) = &m.options.only {
        scenario.retain_matching(filter);
    }
    Ok(scenario.specs)
}

/// Every shard's records by episode id (with the directory each came from); refuses an episode the
/// run does not have, one in a shard it does not belong to, and one in two places.
fn collect<'a>(
    shards: &'a [ShardDir],
    specs: &[EpisodeSpec],
) -> Result<BTreeMap<String, (EpisodeRecord, &'a Path)>> {
    let spec_of: BTreeMap<&str, &EpisodeSpec> =
        specs.iter().map(|s| (s.episode_id.as_str(), s)).collect();
    let mut by_id: BTreeMap<String, (EpisodeRecord, &Path)> = BTreeMap::new();
    for s in shards {
        let dir = RunDir::open(&s.path);
        let episodes = dir.episodes();
        let bad = |message: String| Error::Merge {
            path: episodes.clone(),
            field: "episode_id".into(),
            message,
        };
        for record in dir.records()? {
            let id = record.episode_id.clone();
            let Some(spec) = spec_of.get(id.as_str()) else {
                return Err(bad(format!(
                    "{id} is not an episode of scenario {} as run",
                    s.manifest.scenario
                )));
            };
            let belongs = Shard::index_of(Shard::key(spec), s.shard.count);
            if belongs != s.shard.index {
                return Err(bad(format!(
                    "{id} belongs to shard {belongs}/{}, not to this directory's {}",
                    s.shard.count, s.shard
                )));
            }
            if let Some((_, other)) = by_id.get(&id) {
                return Err(bad(format!(
                    "{id} is also in {} (overlapping shards)",
                    other.display()
                )));
            }
            by_id.insert(id, (record, &s.path));
        }
    }
    Ok(by_id)
}

/// The error for episodes no shard holds: the shards never given, then each shard that stopped early.
fn missing_error(
    shards: &[ShardDir],
    specs: &[EpisodeSpec],
    by_id: &BTreeMap<String, (EpisodeRecord, &Path)>,
    out: &Path,
) -> Error {
    let count = shards[0].shard.count;
    let given: BTreeSet<usize> = shards.iter().map(|s| s.shard.index).collect();
    let absent: Vec<usize> = (0..count).filter(|k| !given.contains(k)).collect();
    let missing_of = |k: usize| -> Vec<&str> {
        specs
            .iter()
            .filter(|s| Shard::index_of(Shard::key(s), count) == k)
            .filter(|s| !by_id.contains_key(&s.episode_id))
            .map(|s| s.episode_id.as_str())
            .collect()
    };
    let absent_ids: Vec<&str> = absent.iter().flat_map(|&k| missing_of(k)).collect();
    if !absent_ids.is_empty() {
        let list: Vec<String> = absent.iter().map(|k| format!("{k}/{count}")).collect();
        return Error::Merge {
            path: out.to_path_buf(),
            field: "shards".into(),
            message: format!(
                "shard{} {} not given; {} episode{} missing: {} (merge --partial merges what exists)",
                if list.len() == 1 { "" } else { "s" },
                list.join(", "),
                absent_ids.len(),
                if absent_ids.len() == 1 { "" } else { "s" },
                listed(&absent_ids)
            ),
        };
    }
    for s in shards {
        let ids = missing_of(s.shard.index);
        if !ids.is_empty() {
            return Error::Merge {
                path: s.path.clone(),
                field: "episodes.jsonl".into(),
                message: format!(
                    "shard {} stopped before its end: {} of its episodes missing: {} \
                     (resume it with `partgrasp run --resume {}`, or merge --partial)",
                    s.shard,
                    ids.len(),
                    listed(&ids),
                    s.path.display()
                ),
            };
        }
    }
    Error::Merge {
        path: out.to_path_buf(),
        field: "shards".into(),
        message: "episodes missing".into(),
    }
}

fn listed(ids: &[&str]) -> String {
    let mut s = ids[..ids.len().min(LISTED)].join(", ");
    if ids.len() > LISTED {
        s.push_str(&format!(" and {} more", ids.len() - LISTED));
    }
    s
}

/// The first shard's manifest as the whole run's: no shard, every episode, where each came from.
fn merged_manifest(
    shards: &[ShardDir],
    by_id: &BTreeMap<String, (EpisodeRecord, &Path)>,
    episodes: usize,
    missing: Vec<String>,
) -> Manifest {
    let mut m = shards[0].manifest.clone();
    m.options.shard = None;
    m.episodes = episodes;
    m.missing_episodes = missing;
    let mut from: Vec<MergedShard> = shards
        .iter()
        .map(|s| MergedShard {
            dir: std::fs::canonicalize(&s.path).unwrap_or_else(|_| s.path.clone()),
            shard: s.shard,
            episodes: by_id.values().filter(|(_, p)| *p == s.path).count(),
        })
        .collect();
    from.sort_by_key(|s| s.shard.index);
    m.merged_from = from;
    m
}

fn shard_clocks(shards: &[ShardDir]) -> Vec<ShardClock> {
    let mut clocks: Vec<ShardClock> = shards
        .iter()
        .filter_map(|s| {
            let report = Report::load(&s.path.join("report.json")).ok()?;
            Some(ShardClock {
                index: s.shard.index,
                count: s.shard.count,
                clock: report.timings.run?,
            })
        })
        .collect();
    clocks.sort_by_key(|c| c.index);
    clocks
}

fn write_records(path: &Path, records: &[EpisodeRecord]) -> Result<()> {
    let err = |source| Error::Write {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::OpenOptions::new()
        .create_new(true)
        .write(true)
        .open(path)
        .map_err(err)?;
    let mut w = std::io::BufWriter::new(file);
    for r in records {
        let line = serde_json::to_string(r).map_err(|e| err(std::io::Error::other(e)))?;
        writeln!(w, "{line}").map_err(err)?;
    }
    w.flush().map_err(err)
}

/// Copies the files under `from` (if it exists) into `to`, keeping the layout.
fn copy_tree(from: &Path, to: &Path) -> Result<()> {
    if !from.is_dir() {
        return Ok(());
    }
    let read = |path: &Path| {
        std::fs::read_dir(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })
    };
    std::fs::create_dir_all(to).map_err(|source| Error::Write {
        path: to.to_path_buf(),
        source,
    })?;
    for entry in read(from)? {
        let entry = entry.map_err(|source| Error::Io {
            path: from.to_path_buf(),
            source,
        })?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if src.is_dir() {
            copy_tree(&src, &dst)?;
        } else {
            std::fs::copy(&src, &dst).map_err(|source| Error::Write { path: dst, source })?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    /// Regression: a merged record's `grasp_score` read 2.682078328864528 where its shard wrote
    /// 2.6820783288645282 — serde_json's default float parser is not correctly rounded; merge reads
    /// records and writes them again, so it needs `float_roundtrip`.
    #[test]
    fn a_record_float_survives_reading_and_writing_bit_for_bit() {
        for x in [2.6820783288645282f64, 0.1 + 0.2, 1e-300, 123456.78901234567] {
            let back: f64 = serde_json::from_str(&serde_json::to_string(&x).unwrap()).unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{x}");
        }
    }
}
