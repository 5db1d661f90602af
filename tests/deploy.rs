//! deploy/: what can be checked without a cluster or a container runtime. The Kubernetes manifests
//! parse and agree with each other and with the binary (the shard count a pod reads is the Job's
//! `completions`; a pod's command, run as the Job runs it, records that pod's shard); the container
//! recipe copies only what exists and installs the binary the manifests call; the Slurm scripts parse.
//! tests/slurm.rs submits the Slurm scripts to a real (single-node) Slurm.

mod common;

use std::path::Path;

use common::{partgrasp, root};
use yaml_rust2::{Yaml, YamlLoader};

fn documents() -> Vec<Yaml> {
    let text = std::fs::read_to_string(root().join("deploy/k8s/grasp20-job.yaml")).unwrap();
    YamlLoader::load_from_str(&text).expect("deploy/k8s/grasp20-job.yaml parses")
}

fn named<'a>(docs: &'a [Yaml], kind: &str, name: &str) -> &'a Yaml {
    docs.iter()
        .find(|d| d["kind"].as_str() == Some(kind) && d["metadata"]["name"].as_str() == Some(name))
        .unwrap_or_else(|| panic!("no {kind} {name}"))
}

fn container(job: &Yaml) -> &Yaml {
    &job["spec"]["template"]["spec"]["containers"][0]
}

fn strings(y: &Yaml) -> Vec<String> {
    y.as_vec()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn the_indexed_job_passes_its_completions_as_the_shard_count() {
    let docs = documents();
    let job = named(&docs, "Job", "partgrasp-grasp20");
    let spec = &job["spec"];
    assert_eq!(spec["completionMode"].as_str(), Some("Indexed"));
    let completions = spec["completions"].as_i64().unwrap();
    assert!(spec["parallelism"].as_i64().unwrap() <= completions);
    let c = container(job);
    let env = c["env"].as_vec().unwrap();
    let count = env
        .iter()
        .find(|e| e["name"].as_str() == Some("PARTGRASP_SHARD_COUNT"))
        .expect("PARTGRASP_SHARD_COUNT is set");
    assert_eq!(
        count["value"].as_str(),
        Some(completions.to_string().as_str())
    );
    let command = strings(&c["command"]);
    assert_eq!(command[..2], ["partgrasp".to_string(), "run".into()]);
    assert!(command.contains(&"--resume-if-exists".to_string()));
    let out = &command[command.iter().position(|a| a == "--out").unwrap() + 1];
    assert!(out.contains("$(JOB_COMPLETION_INDEX)"), "{out}");
    // The runs live on the claim the file defines, shared with the merge Job.
    let claim = |job: &Yaml| {
        job["spec"]["template"]["spec"]["volumes"][0]["persistentVolumeClaim"]["claimName"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let pvc = named(&docs, "PersistentVolumeClaim", &claim(job));
    assert_eq!(
        pvc["spec"]["accessModes"][0].as_str(),
        Some("ReadWriteMany")
    );
    let merge = named(&docs, "Job", "partgrasp-grasp20-merge");
    assert_eq!(claim(merge), claim(job));
    assert_eq!(merge["spec"]["suspend"].as_bool(), Some(true));
    let merge_command = strings(&container(merge)["command"]).join(" ");
    let shards_dir = Path::new(out).parent().unwrap().to_str().unwrap();
    assert!(
        merge_command.contains(&format!("partgrasp merge {shards_dir}/shard-*")),
        "{merge_command}"
    );
}

/// The pod's command, with Kubernetes' `$(JOB_COMPLETION_INDEX)` expanded and the variables set as the
/// Job controller and the manifest set them, records that pod's shard of `completions`. (The scenario
/// and the run directory are swapped for a small scenario and a temporary folder.)
#[test]
fn a_pod_runs_the_shard_of_its_completion_index() {
    let docs = documents();
    let job = named(&docs, "Job", "partgrasp-grasp20");
    let completions = job["spec"]["completions"].as_i64().unwrap().to_string();
    let command = strings(&container(job)["command"]);
    let tmp = tempfile::tempdir().unwrap();
    for index in ["0", "5"] {
        let args: Vec<String> = command[1..]
            .iter()
            .map(|a| match a.as_str() {
                "scenarios/grasp20.toml" => "scenarios/grasp20-quick.toml".to_string(),
                _ => a.replace("/runs", tmp.path().to_str().unwrap()),
            })
            .map(|a| a.replace("$(JOB_COMPLETION_INDEX)", index))
            .collect();
        let o = partgrasp()
            .args(&args)
            .args(["--record", "none"])
            .env("JOB_COMPLETION_INDEX", index)
            .env("PARTGRASP_SHARD_COUNT", &completions)
            .env_remove("SLURM_ARRAY_TASK_ID")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let dir = tmp.path().join(format!("grasp20/k8s/shard-{index}"));
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap())
                .unwrap();
        assert_eq!(m["options"]["shard"]["index"].to_string(), index);
        assert_eq!(m["options"]["shard"]["count"].to_string(), completions);
    }
}

#[test]
fn the_container_recipe_copies_what_exists_and_installs_the_binary_the_jobs_call() {
    let text = std::fs::read_to_string(root().join("deploy/Containerfile")).unwrap();
    let mut stages = Vec::new();
    for line in text.lines().map(str::trim) {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["FROM", _image, "AS", name] => stages.push(name.to_string()),
            ["FROM", ..] => stages.push(String::new()),
            ["COPY", from, ..] if from.starts_with("--from=") => {
                let stage = from.trim_start_matches("--from=");
                assert!(
                    stages.iter().any(|s| s == stage),
                    "no stage {stage}: {line}"
                );
            }
            ["COPY", sources @ .., _dest] => {
                for s in sources {
                    assert!(root().join(s).exists(), "COPY of a missing path: {line}");
                }
            }
            _ => {}
        }
    }
    assert_eq!(stages.len(), 2, "a build stage and a runtime stage");
    assert!(
        text.contains("/usr/local/bin/partgrasp"),
        "the runtime image puts partgrasp on PATH, as the Jobs call it"
    );
    // Every input a run reads (a scenario's robots, scenes, model) is in the runtime image.
    for dir in ["robots", "scenes", "scenarios", "models"] {
        assert!(
            text.lines()
                .rev()
                .any(|l| l.trim() == format!("COPY {dir} {dir}")),
            "{dir} not in the runtime stage"
        );
    }
}

#[test]
fn the_slurm_scripts_parse() {
    for script in [
        "deploy/slurm/grasp20.sbatch",
        "deploy/slurm/merge.sbatch",
        "deploy/slurm/submit.sh",
    ] {
        let o = std::process::Command::new("bash")
            .arg("-n")
            .arg(root().join(script))
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{script}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}
