//! Rerun recordings: `--record failed` writes one `.rrd` per failed episode, `--record all` one per
//! episode; the Rerun CLI reads them back and lists the expected entity paths. Without the `rerun`
//! feature, asking for a recording is a clear error.

mod common;

use common::partgrasp;

/// Two grasp20 episodes on its engine (MuJoCo) with the oracle: one that fails (the frying pan at
/// placement 1, `{part} of a {object}`, pivots in the grip) and one that succeeds (its placement 0).
#[cfg(feature = "rerun")]
const FAILS: &str = "frying_pan-handle-franka_panda-part_of_object-p1";
#[cfg(feature = "rerun")]
const SUCCEEDS: &str = "frying_pan-handle-franka_panda-part_of_object-p0";

#[cfg(not(feature = "rerun"))]
#[test]
fn record_without_the_rerun_feature_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = partgrasp()
        .args([
            "run",
            "scenarios/smoke.toml",
            "--quiet",
            "--record",
            "all",
            "--out",
        ])
        .arg(dir.path().join("run"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--features rerun"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[cfg(feature = "rerun")]
fn run(dir: &std::path::Path, only: &str, record: &str) -> std::path::PathBuf {
    let out = dir.join(format!("{only}-{record}"));
    let status = partgrasp()
        .args([
            "run",
            "scenarios/grasp20.toml",
            "--segmenter",
            "oracle",
            "--quiet",
            "--only",
            only,
            "--record",
            record,
        ])
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    out
}

#[cfg(feature = "rerun")]
#[test]
fn failed_episodes_are_recorded_and_successes_are_not() {
    let dir = tempfile::tempdir().unwrap();
    let failed = run(dir.path(), FAILS, "failed");
    let rrd = failed.join("failures").join(format!("{FAILS}.rrd"));
    assert!(
        std::fs::metadata(&rrd).unwrap().len() > 10_000,
        "{}",
        rrd.display()
    );
    let ok = run(dir.path(), SUCCEEDS, "failed");
    assert!(!ok.join("failures").exists(), "a success was recorded");
    let all = run(dir.path(), SUCCEEDS, "all");
    assert!(all
        .join("recordings")
        .join(format!("{SUCCEEDS}.rrd"))
        .is_file());
    // Recording does not change the outcome: the same record with and without it.
    let line = |d: &std::path::Path| {
        let text = std::fs::read_to_string(d.join("episodes.jsonl")).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
        v.as_object_mut()
            .unwrap()
            .retain(|k, _| !k.ends_with("_ms"));
        v
    };
    let none = run(dir.path(), SUCCEEDS, "none");
    assert_eq!(line(&all), line(&none));
}

/// The Rerun CLI (`pip install rerun-sdk==0.36.3`; `.ci/run` sets `PARTGRASP_RERUN` to it) verifies
/// the recording and lists its entity paths.
#[cfg(feature = "rerun")]
#[test]
#[ignore = "needs the Rerun CLI; .ci/run installs rerun-sdk and runs this"]
fn recordings_verify_with_the_rerun_cli_and_hold_the_expected_entities() {
    let rerun = std::env::var("PARTGRASP_RERUN").expect("set PARTGRASP_RERUN to the rerun CLI");
    let dir = tempfile::tempdir().unwrap();
    let failed = run(dir.path(), FAILS, "failed");
    let rrd = failed.join("failures").join(format!("{FAILS}.rrd"));
    let verify = std::process::Command::new(&rerun)
        .args(["rrd", "verify"])
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(
        verify.status.success(),
        "{}{}",
        String::from_utf8_lossy(&verify.stdout),
        String::from_utf8_lossy(&verify.stderr)
    );
    let print = std::process::Command::new(&rerun)
        .args(["rrd", "print"])
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(print.status.success());
    let listing = String::from_utf8_lossy(&print.stdout).to_string()
        + &String::from_utf8_lossy(&print.stderr);
    for entity in [
        "/world/table",
        "/world/object/handle",
        "/world/object/pan",
        "/world/robot/panda_link0",
        "/world/robot/panda_leftfinger",
        "/world/camera",
        "/world/camera/depth",
        "/world/cloud",
        "/world/grasp/chosen",
        "/world/grasp/candidates/",
        "/world/contacts",
        "/episode/prompt",
        "/episode/verdict",
    ] {
        assert!(
            listing.contains(entity),
            "{entity} missing from:\n{listing}"
        );
    }
    // Timelines show in the chunk headers (`-vv`): everything that moves is on simulated time.
    let headers = std::process::Command::new(&rerun)
        .args(["rrd", "print", "-vv"])
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&headers.stdout).contains("index_name: sim_time"),
        "no sim_time timeline"
    );
}
