//! Sharded runs (`run --shard K/N`) and `merge`: the merged run holds the records one machine writes,
//! a killed shard resumes, and merge refuses every combination that would mix runs or lose episodes.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use common::{partgrasp, records_without_timings as records};

const SCENARIO: &str = "scenarios/grasp20-quick.toml";

fn run(args: &[&str], out: &Path) -> std::process::Output {
    let output = partgrasp()
        .args(["run", SCENARIO, "--quiet", "--record", "none", "--out"])
        .arg(out)
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "run {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

fn merge(dirs: &[PathBuf], out: &Path, extra: &[&str]) -> std::process::Output {
    partgrasp()
        .arg("merge")
        .args(dirs)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A temporary folder that lives as long as the test binary (shared by the tests below).
fn scratch() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().unwrap()).path()
}

/// grasp20-quick on one machine, once per test binary.
fn single() -> &'static BTreeMap<String, serde_json::Value> {
    static SINGLE: OnceLock<BTreeMap<String, serde_json::Value>> = OnceLock::new();
    SINGLE.get_or_init(|| {
        let out = scratch().join("single");
        run(&[], &out);
        records(&out)
    })
}

/// The shard directories of grasp20-quick over `n`, each run in its own process, once per `n`.
fn shards(n: usize) -> Vec<PathBuf> {
    static DONE: OnceLock<std::sync::Mutex<BTreeMap<usize, Vec<PathBuf>>>> = OnceLock::new();
    let done = DONE.get_or_init(Default::default);
    let mut done = done.lock().unwrap_or_else(|p| p.into_inner());
    done.entry(n)
        .or_insert_with(|| {
            (0..n)
                .map(|k| {
                    let out = scratch().join(format!("of{n}")).join(format!("shard-{k}"));
                    run(&["--shard", &format!("{k}/{n}"), "--threads", "1"], &out);
                    out
                })
                .collect()
        })
        .clone()
}

/// Copies a run directory's files (shards are small) so a test can damage its copy.
fn copy(dir: &Path, to: &Path) -> PathBuf {
    std::fs::create_dir_all(to).unwrap();
    for f in std::fs::read_dir(dir).unwrap() {
        let f = f.unwrap();
        if f.path().is_file() {
            std::fs::copy(f.path(), to.join(f.file_name())).unwrap();
        }
    }
    to.to_path_buf()
}

#[test]
fn shards_over_1_3_and_7_merge_into_the_single_machine_records() {
    let single = single();
    assert_eq!(single.len(), 20);
    for n in [1, 3, 7] {
        let dirs = shards(n);
        let sizes: Vec<usize> = dirs.iter().map(|d| records(d).len()).collect();
        assert_eq!(sizes.iter().sum::<usize>(), 20, "{n} shards: {sizes:?}");
        let out = scratch().join(format!("merged-{n}"));
        let o = merge(&dirs, &out, &[]);
        assert!(o.status.success(), "merge of {n}: {}", stderr(&o));
        assert_eq!(
            &records(&out),
            single,
            "{n} shards merged differ from one run"
        );
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap())
                .unwrap();
        assert_eq!(report["episodes"], 20);
        assert_eq!(report["timings"]["shards"].as_array().unwrap().len(), n);
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap())
                .unwrap();
        assert_eq!(manifest["merged_from"].as_array().unwrap().len(), n);
        assert!(manifest["options"].get("shard").is_none());
    }
}

/// Slurm requeues a preempted task with the same command line: it must resume, not start over or
/// refuse its directory.
#[test]
fn a_shard_killed_mid_run_resumes_and_still_merges_into_the_single_machine_records() {
    let single = single();
    let dirs = shards(3);
    // The largest shard, so the kill lands with episodes still to run.
    let (k, _) = dirs
        .iter()
        .enumerate()
        .max_by_key(|(_, d)| records(d).len())
        .unwrap();
    let out = scratch().join("killed").join(format!("shard-{k}"));
    let args = [
        "--shard".to_string(),
        format!("{k}/3"),
        "--threads".into(),
        "1".into(),
        "--resume-if-exists".into(),
    ];
    let mut child = partgrasp()
        .args(["run", SCENARIO, "--quiet", "--record", "none", "--out"])
        .arg(&out)
        .args(&args)
        .spawn()
        .unwrap();
    let episodes = out.join("episodes.jsonl");
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&episodes).map_or(0, |t| t.lines().count()) < 1 {
        assert!(started.elapsed().as_secs() < 120, "no episode finished");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let kept = records(&out).len();
    let total = records(&dirs[k]).len();
    assert!(
        kept < total,
        "the kill came after the last episode ({kept}/{total})"
    );

    // Merging now names the shard that stopped early.
    let mut with_killed = dirs.clone();
    with_killed[k] = out.clone();
    let o = merge(&with_killed, &scratch().join("killed-merge"), &[]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("episodes.jsonl") && stderr(&o).contains("stopped before its end"),
        "{}",
        stderr(&o)
    );

    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    run(&args, &out);
    assert_eq!(records(&out).len(), total);
    let merged = scratch().join("killed-merged");
    let o = merge(&with_killed, &merged, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(&records(&merged), single);
}

#[test]
fn merge_refuses_a_missing_shard_listing_its_episodes_unless_partial() {
    let dirs = shards(3);
    let missing: Vec<String> = records(&dirs[2]).into_keys().collect();
    let o = merge(&dirs[..2], &scratch().join("missing"), &[]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("shard 2/3 not given"), "{err}");
    for id in &missing {
        assert!(err.contains(id.as_str()), "{id} not listed: {err}");
    }
    let out = scratch().join("partial");
    let o = merge(&dirs[..2], &out, &["--partial"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("INCOMPLETE"), "{md}");
    assert!(md.contains(missing[0].as_str()), "{md}");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(
        manifest["missing_episodes"].as_array().unwrap().len(),
        missing.len()
    );
}

#[test]
fn merge_refuses_a_shard_given_twice() {
    let dirs = shards(3);
    let again = copy(&dirs[1], &scratch().join("twice"));
    let o = merge(
        &[dirs[0].clone(), dirs[1].clone(), again, dirs[2].clone()],
        &scratch().join("twice-merged"),
        &[],
    );
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("twice") && err.contains(": shard:"), "{err}");
}

#[test]
fn merge_refuses_shards_of_another_count_and_overlapping_records() {
    let (three, seven) = (shards(3), shards(7));
    let o = merge(
        &[three[0].clone(), seven[1].clone()],
        &scratch().join("counts"),
        &[],
    );
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("shard count"), "{err}");
    assert!(err.contains(seven[1].to_str().unwrap()), "{err}");

    // An episode of shard 0 appended to shard 1's records.
    let forged = copy(&three[1], &scratch().join("overlap"));
    let stolen = std::fs::read_to_string(three[0].join("episodes.jsonl")).unwrap();
    let line = stolen.lines().next().unwrap();
    let mut text = std::fs::read_to_string(forged.join("episodes.jsonl")).unwrap();
    text.push_str(line);
    text.push('\n');
    std::fs::write(forged.join("episodes.jsonl"), text).unwrap();
    let o = merge(
        &[three[0].clone(), forged, three[2].clone()],
        &scratch().join("overlap-merged"),
        &[],
    );
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("episode_id") && err.contains("belongs to shard 0/3"),
        "{err}"
    );

    // The same record twice in one shard.
    let doubled = copy(&three[1], &scratch().join("doubled"));
    let text = std::fs::read_to_string(doubled.join("episodes.jsonl")).unwrap();
    let first = text.lines().next().unwrap().to_string();
    std::fs::write(doubled.join("episodes.jsonl"), format!("{text}{first}\n")).unwrap();
    let o = merge(
        &[three[0].clone(), doubled, three[2].clone()],
        &scratch().join("doubled-merged"),
        &[],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("overlapping"), "{}", stderr(&o));
}

#[test]
fn merge_refuses_shards_of_other_inputs_options_or_scenarios() {
    let dirs = shards(3);
    // Another input: one file's hash differs in shard 1's manifest.
    let other_input = copy(&dirs[1], &scratch().join("input"));
    let path = other_input.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let hashes = m["asset_hashes"].as_object_mut().unwrap();
    let file = hashes
        .keys()
        .find(|k| k.ends_with(".urdf"))
        .unwrap()
        .clone();
    hashes.insert(file.clone(), "0000000000000000".into());
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let o = merge(
        &[dirs[0].clone(), other_input.clone(), dirs[2].clone()],
        &scratch().join("input-merged"),
        &[],
    );
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains(&format!("asset_hashes[{file}]"))
            && err.contains(other_input.to_str().unwrap()),
        "{err}"
    );

    // Other options: a shard run on the ideal sensor.
    let ideal = scratch().join("ideal").join("shard-1");
    run(&["--shard", "1/3", "--sensor", "ideal"], &ideal);
    let o = merge(
        &[dirs[0].clone(), ideal, dirs[2].clone()],
        &scratch().join("ideal-merged"),
        &[],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains(": options:"), "{}", stderr(&o));

    // Another scenario: smoke's shard 1 of 3.
    let smoke = scratch().join("smoke-shard");
    let o = partgrasp()
        .args(["run", "scenarios/smoke.toml", "--quiet", "--record", "none"])
        .args(["--shard", "1/3", "--out"])
        .arg(&smoke)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let o = merge(
        &[dirs[0].clone(), smoke, dirs[2].clone()],
        &scratch().join("smoke-merged"),
        &[],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains(": scenario:"), "{}", stderr(&o));
}

#[test]
fn resume_if_exists_refuses_a_directory_of_another_run() {
    let dirs = shards(3);
    let o = partgrasp()
        .args(["run", SCENARIO, "--quiet", "--record", "none", "--out"])
        .arg(&dirs[1])
        .args(["--shard", "2/3", "--resume-if-exists"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("holds another run"), "{}", stderr(&o));
    // Without the flag an existing run is refused as before.
    let o = partgrasp()
        .args(["run", SCENARIO, "--quiet", "--record", "none", "--out"])
        .arg(&dirs[1])
        .args(["--shard", "1/3"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("already holds a run"), "{}", stderr(&o));
}

/// A Slurm array task and a Kubernetes Indexed Job pod take their shard from the environment.
#[test]
fn array_tasks_take_their_shard_from_the_environment() {
    let shard_of = |env: &[(&str, &str)], name: &str| -> serde_json::Value {
        let out = scratch().join("env").join(name);
        let mut c = partgrasp();
        c.args(["run", SCENARIO, "--quiet", "--record", "none", "--out"])
            .arg(&out)
            .env_remove("SLURM_ARRAY_TASK_ID")
            .env_remove("JOB_COMPLETION_INDEX");
        for (k, v) in env {
            c.env(k, v);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap())
                .unwrap();
        m["options"]["shard"].clone()
    };
    let slurm = shard_of(
        &[
            ("SLURM_ARRAY_TASK_ID", "6"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ],
        "slurm",
    );
    assert_eq!(slurm, serde_json::json!({"index": 1, "count": 4}));
    let k8s = shard_of(
        &[
            ("JOB_COMPLETION_INDEX", "3"),
            ("PARTGRASP_SHARD_COUNT", "5"),
        ],
        "k8s",
    );
    assert_eq!(k8s, serde_json::json!({"index": 3, "count": 5}));
    // The flag wins.
    let flag = {
        let out = scratch().join("env").join("flag");
        let o = partgrasp()
            .args([
                "run", SCENARIO, "--quiet", "--record", "none", "--shard", "0/2", "--out",
            ])
            .arg(&out)
            .env("SLURM_ARRAY_TASK_ID", "1")
            .env("SLURM_ARRAY_TASK_COUNT", "4")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap())
                .unwrap();
        m["options"]["shard"].clone()
    };
    assert_eq!(flag, serde_json::json!({"index": 0, "count": 2}));
}

/// A shard is a function of the episode id alone: grasp20-quick's episodes sit in the same shards
/// inside grasp20, which has 380 more (a position-based split would move them).
#[test]
fn adding_episodes_to_a_scenario_moves_no_other_episode_to_another_shard() {
    use partgrasp::run::scenario::Scenario;
    use partgrasp::run::shard::Shard;
    let load = |p: &str| Scenario::load_without_models(&common::root().join(p)).unwrap();
    let (quick, full) = (load(SCENARIO), load("scenarios/grasp20.toml"));
    let mut shared = 0;
    for n in [3, 7] {
        for k in 0..n {
            let shard = Shard::new(k, n).unwrap();
            for spec in &quick.specs {
                let twin = full.specs.iter().find(|s| s.episode_id == spec.episode_id);
                if let Some(twin) = twin {
                    shared += 1;
                    assert_eq!(shard.holds(spec), shard.holds(twin), "{}", spec.episode_id);
                }
            }
        }
    }
    assert!(shared >= 20 * 10, "{shared}");
}

/// `--engine both`: a MuJoCo episode executes its rapier leader's plan in the same process, so every
/// shard holds whole pairs, and the shards together hold every episode once.
#[test]
fn an_engine_both_pair_stays_in_one_shard() {
    use partgrasp::run::manifest::{EngineChoice, RunOptions};
    use partgrasp::run::scenario::Scenario;
    use partgrasp::run::shard::Shard;
    let path = common::root().join("scenarios/grasp20.toml");
    for n in [2, 3, 7] {
        let mut all = Vec::new();
        for k in 0..n {
            let mut scenario = Scenario::load_without_models(&path).unwrap();
            let options = RunOptions {
                engine: Some(EngineChoice::Both),
                shard: Some(Shard::new(k, n).unwrap()),
                ..Default::default()
            };
            options.apply(&mut scenario).unwrap();
            let ids: Vec<&str> = scenario
                .specs
                .iter()
                .map(|s| s.episode_id.as_str())
                .collect();
            for spec in &scenario.specs {
                if let Some(leader) = &spec.plan_from {
                    assert!(
                        ids.contains(&leader.as_str()),
                        "{} without {leader}",
                        spec.episode_id
                    );
                }
            }
            all.extend(scenario.specs.iter().map(|s| s.episode_id.clone()));
        }
        let count = all.len();
        all.sort();
        all.dedup();
        assert_eq!((count, all.len()), (800, 800), "{n} shards");
    }
}
