//! Faults of the run are never grasp verdicts (issue 36): a full disk stops the run at once with a clear
//! error and keeps every finished episode; a segmenter server killed mid-run leaves the episodes that
//! got masks exactly as they were, and `compare` calls the run not valid instead of finding
//! regressions.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

use common::partgrasp;

/// The records of `episodes.jsonl` by id, timings dropped; a last line cut short is skipped.
fn finished_records(dir: &Path) -> BTreeMap<String, serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("episodes.jsonl")).unwrap_or_default();
    text.lines()
        .filter_map(|line| serde_json::from_str::<serde_json::Value>(line).ok())
        .map(|mut r| {
            let map = r.as_object_mut().unwrap();
            map.retain(|k, _| !k.ends_with("_ms"));
            (map["episode_id"].as_str().unwrap().to_string(), r)
        })
        .collect()
}

/// A tmpfs of `kib` KiB mounted on a new directory; unmounted on drop.
struct TinyDisk {
    dir: tempfile::TempDir,
}

impl TinyDisk {
    fn mount(kib: usize) -> TinyDisk {
        let dir = tempfile::tempdir().unwrap();
        let out = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
            .arg(dir.path())
            .output()
            .expect("mount runs");
        assert!(
            out.status.success(),
            "this test mounts a tmpfs (root, as in .ci/run): {}",
            String::from_utf8_lossy(&out.stderr)
        );
        TinyDisk { dir }
    }
}

impl Drop for TinyDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount")
            .arg(self.dir.path())
            .status();
    }
}

#[test]
#[ignore = "mounts a 20 KiB tmpfs (needs root); .ci/run runs it"]
fn a_full_disk_stops_the_run_at_once_with_a_clear_error_and_keeps_every_finished_episode() {
    // It used to score the episodes after ENOSPC `sim_fault` (captures) or keep computing every
    // remaining episode and throw them away (episodes.jsonl), and exit 0.
    let scenario = common::root().join("scenarios/smoke.toml");
    let reference = tempfile::tempdir().unwrap();
    let ok = partgrasp()
        .args(["run", "--quiet", "--threads", "1", "--out"])
        .arg(reference.path().join("run"))
        .arg(&scenario)
        .status()
        .unwrap();
    assert!(ok.success());
    let all = finished_records(&reference.path().join("run"));
    assert_eq!(all.len(), 15);

    let disk = TinyDisk::mount(20);
    let out_dir = disk.dir.path().join("run");
    let t = Instant::now();
    let full = partgrasp()
        .args(["run", "--quiet", "--threads", "1", "--out"])
        .arg(&out_dir)
        .arg(&scenario)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&full.stderr);
    assert!(
        !full.status.success(),
        "a full disk is a run error: {stderr}"
    );
    assert!(
        stderr.contains("No space left on device") && stderr.contains(&*out_dir.to_string_lossy()),
        "{stderr}"
    );
    let kept = finished_records(&out_dir);
    assert!(
        !kept.is_empty() && kept.len() < all.len(),
        "{} of {} episodes fit",
        kept.len(),
        all.len()
    );
    for (id, record) in &kept {
        assert_eq!(Some(record), all.get(id), "{id} is kept as it was computed");
        assert_ne!(record["failure"], "sim_fault", "{id}");
    }
    // Stopped at once: far sooner than the 15 episodes take.
    eprintln!(
        "{} episodes kept, stopped after {:?}",
        kept.len(),
        t.elapsed()
    );
}

/// `serve-segmenter` on a free port; killed on drop.
struct Server {
    child: Child,
    url: String,
}

impl Server {
    fn start() -> Server {
        let (child, addr) = common::serve_segmenter(&[], &[]);
        Server {
            child,
            url: format!("http://{addr}"),
        }
    }

    fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Three objects × three placements with `segmenter = "remote"` at `url`.
fn remote_scenario(dir: &Path, url: &str) -> PathBuf {
    let root = common::root();
    let objects: String = [("mug", "handle"), ("hammer", "handle"), ("pot_lid", "knob")]
        .iter()
        .map(|(o, p)| format!("[[objects]]\nname = \"{o}\"\npart = \"{p}\"\n"))
        .collect();
    common::write(
        dir,
        "remote.toml",
        &format!(
            "name = \"remote\"\nseed = 7\nlayout = \"{root}/scenes/tabletop.toml\"\n\
             objects_dir = \"{root}/scenes/objects\"\nrobots_dir = \"{root}/robots\"\n\
             robots = [\"franka_panda\"]\nsegmenter = \"remote\"\nplacements = 3\n\
             prompt_forms = [\"{{part}} of a {{object}}\"]\n{objects}\
             [settings.remote_segmenter]\nurl = \"{url}\"\nretries = 0\ntimeout_s = 10.0\n",
            root = root.display(),
        ),
    )
}

fn lines(path: &Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().count())
}

#[test]
fn a_segmenter_server_killed_mid_run_changes_no_masked_episode_and_compare_calls_it_not_valid() {
    let dir = tempfile::tempdir().unwrap();
    let mut server = Server::start();
    let scenario = remote_scenario(dir.path(), &server.url);
    let base = dir.path().join("base");
    let ok = partgrasp()
        .args(["run", "--quiet", "--threads", "1", "--out"])
        .arg(&base)
        .arg(&scenario)
        .status()
        .unwrap();
    assert!(ok.success());
    let baseline = finished_records(&base);
    assert_eq!(baseline.len(), 9);
    assert!(baseline.values().all(|r| r["failure"] != "segmenter_fault"));

    // The same run; the server is killed once three episodes are on disk.
    let cand = dir.path().join("cand");
    let mut run = partgrasp()
        .args(["run", "--quiet", "--threads", "1", "--out"])
        .arg(&cand)
        .arg(&scenario)
        .spawn()
        .unwrap();
    let t = Instant::now();
    while lines(&cand.join("episodes.jsonl")) < 3 && t.elapsed() < Duration::from_secs(300) {
        std::thread::sleep(Duration::from_millis(20));
    }
    server.kill();
    assert!(
        run.wait().unwrap().success(),
        "a dead server is not a run error"
    );
    let candidate = finished_records(&cand);
    assert_eq!(candidate.len(), 9, "every episode is recorded");
    let faulted: Vec<&String> = candidate
        .iter()
        .filter(|(_, r)| r["failure"] == "segmenter_fault")
        .map(|(id, _)| id)
        .collect();
    assert!(
        faulted.len() >= 3 && faulted.len() <= 6,
        "{} segmenter faults",
        faulted.len()
    );
    let mut masked_successes = 0;
    for (id, r) in &candidate {
        if r["failure"] != "segmenter_fault" {
            assert_eq!(Some(r), baseline.get(id), "{id} got its mask: unchanged");
            masked_successes += usize::from(r["success"] == true);
        }
    }

    // The report counts success over the episodes that got masks and shows the faults apart.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cand.join("report.json")).unwrap()).unwrap();
    let verdicts = 9 - faulted.len();
    assert_eq!(report["segmenter_faults"], faulted.len());
    assert_eq!(report["successes"], masked_successes);
    let rate = report["success_rate"].as_f64().unwrap();
    assert!((rate - masked_successes as f64 / verdicts as f64).abs() < 1e-12);
    let md = std::fs::read_to_string(cand.join("report.md")).unwrap();
    assert!(md.contains("WARNING: faults in"), "{md}");

    // compare: not valid, no regression claimed, a non-zero exit.
    let c = partgrasp()
        .arg("compare")
        .arg(&base)
        .arg(&cand)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&c.stdout);
    assert!(!c.status.success());
    assert!(stdout.contains("**not valid**"), "{stdout}");
    assert!(!stdout.contains("regression(s)"), "{stdout}");
    assert!(String::from_utf8_lossy(&c.stderr).contains("comparison not valid"));
}
