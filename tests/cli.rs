//! The `partgrasp` binary: a run writes its manifest and episodes; bad input exits non-zero with a message
//! naming the file.

mod common;

use common::partgrasp;

#[test]
fn run_writes_manifest_and_one_line_per_episode() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let status = partgrasp()
        .args([
            "run",
            "scenarios/smoke.toml",
            "--quiet",
            "--only",
            "pot_lid-knob-franka_panda-part_of_object-p0",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["scenario"], "smoke");
    assert_eq!(manifest["episodes"], 1);
    let lines = std::fs::read_to_string(out.join("episodes.jsonl")).unwrap();
    let records: Vec<serde_json::Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 1);
    for field in [
        "episode_id",
        "scenario",
        "object",
        "part",
        "prompt",
        "robot",
        "engine",
        "segmenter",
        "seed",
        "success",
        "lifted",
        "on_part",
        "seg_iou",
        "failure",
        "total_ms",
    ] {
        assert!(records[0].get(field).is_some(), "missing field {field}");
    }
    assert_eq!(records[0]["prompt"], "knob of a pot lid");
}

#[test]
fn malformed_scenario_exits_nonzero_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "name = \"x\"\nseed = \"not a number\"\n").unwrap();
    let out = partgrasp().args(["run"]).arg(&bad).output().unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("bad.toml") && stderr.contains("seed"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn an_existing_run_directory_is_left_untouched() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("episodes.jsonl"), "{}\n").unwrap();
    std::fs::write(dir.path().join("manifest.json"), "{\"keep\": true}").unwrap();
    let out = partgrasp()
        .args(["run", "scenarios/smoke.toml", "--quiet", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert_eq!(
        std::fs::read_to_string(dir.path().join("manifest.json")).unwrap(),
        "{\"keep\": true}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("episodes.jsonl")).unwrap(),
        "{}\n"
    );
}

#[test]
fn render_writes_depth_png_and_point_clouds_of_one_episode() {
    let dir = tempfile::tempdir().unwrap();
    let output = partgrasp()
        .args([
            "render",
            "scenarios/smoke.toml",
            "--episode",
            "mug-handle-franka_panda-part_of_object-p0",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let episode = dir.path().join("mug-handle-franka_panda-part_of_object-p0");
    let png = std::fs::read(episode.join("depth.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // IHDR: 848 × 480, bit depth 16, greyscale.
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 848);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 480);
    assert_eq!((png[24], png[25]), (16, 0));
    let ply = std::fs::read(episode.join("cloud.ply")).unwrap();
    let header = String::from_utf8_lossy(&ply[..200.min(ply.len())]).to_string();
    let count: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .unwrap()
        .parse()
        .unwrap();
    assert!(count > 500, "{count} points");
    let camera: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(episode.join("camera.json")).unwrap())
            .unwrap();
    assert_eq!(camera["depth_unit_m"], 0.001);
    assert!(episode.join("view.ply").exists());
}

#[test]
fn validate_sensor_prints_the_table_and_exits_zero() {
    let output = partgrasp().args(["validate-sensor"]).output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    assert!(stdout.contains("16/16 checks pass"), "{stdout}");
    assert!(stdout.contains("occlusion band"), "{stdout}");
}

/// Same seed → the same depth image whatever `RAYON_NUM_THREADS` says (bytes of the 16-bit PNG).
#[test]
fn rendered_depth_is_identical_on_one_and_two_threads() {
    let render = |threads: &str, sensor: &str| {
        let dir = tempfile::tempdir().unwrap();
        let status = partgrasp()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "render",
                "scenarios/smoke.toml",
                "--episode",
                "hammer-handle-franka_panda-part_of_object-p1",
                "--sensor",
                sensor,
                "--out",
            ])
            .arg(dir.path())
            .status()
            .unwrap();
        assert!(status.success());
        std::fs::read(
            dir.path()
                .join("hammer-handle-franka_panda-part_of_object-p1/depth.png"),
        )
        .unwrap()
    };
    for sensor in ["analytic", "active-stereo"] {
        assert_eq!(render("1", sensor), render("2", sensor), "{sensor}");
    }
}

#[test]
fn run_with_captures_writes_each_episodes_view() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let status = partgrasp()
        .args([
            "run",
            "scenarios/smoke.toml",
            "--quiet",
            "--captures",
            "--sensor",
            "ideal",
            "--only",
            "pot_lid-knob-franka_panda-part_of_object-p1",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let capture = out.join("captures/pot_lid-knob-franka_panda-part_of_object-p1");
    for file in ["depth.png", "cloud.ply", "view.ply", "camera.json"] {
        assert!(capture.join(file).is_file(), "missing {file}");
    }
    let line = std::fs::read_to_string(out.join("episodes.jsonl")).unwrap();
    let record: serde_json::Value = serde_json::from_str(line.trim()).unwrap();
    assert_eq!(record["sensor"], "ideal");
}

/// A run killed with SIGKILL loses no finished episode, and `--resume` completes it: the same records as
/// an uninterrupted run (apart from wall-clock timings and line order, which follows completion).
#[test]
fn a_killed_run_resumes_to_the_same_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let args = |out: &std::path::Path| {
        let mut c = partgrasp();
        c.args([
            "run",
            "scenarios/smoke.toml",
            "--quiet",
            "--only",
            "hammer",
            "--sensor",
            "ideal",
            "--out",
        ])
        .arg(out);
        c
    };
    let whole = dir.path().join("whole");
    assert!(args(&whole).status().unwrap().success());

    let killed = dir.path().join("killed");
    let mut child = args(&killed).spawn().unwrap();
    let episodes = killed.join("episodes.jsonl");
    let start = std::time::Instant::now();
    loop {
        let lines = std::fs::read_to_string(&episodes).map_or(0, |t| t.lines().count());
        if lines >= 2 || start.elapsed().as_secs() > 120 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    let before = std::fs::read_to_string(&episodes).unwrap();
    let kept = before.lines().filter(|l| l.ends_with('}')).count();
    assert!((2..5).contains(&kept), "killed after {kept} episodes");

    let status = partgrasp()
        .args(["run", "--quiet", "--resume"])
        .arg(&killed)
        .status()
        .unwrap();
    assert!(status.success());
    let after = std::fs::read_to_string(&episodes).unwrap();
    assert!(
        after.starts_with(before.trim_end_matches(|c| c != '\n')),
        "finished lines kept as written"
    );

    let normalized = |text: &str| {
        let mut rows: Vec<serde_json::Value> = text
            .lines()
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                let obj = v.as_object_mut().unwrap();
                obj.retain(|k, _| !k.ends_with("_ms"));
                v
            })
            .collect();
        rows.sort_by_key(|v| v["episode_id"].as_str().unwrap().to_string());
        rows
    };
    let whole_rows = normalized(&std::fs::read_to_string(whole.join("episodes.jsonl")).unwrap());
    assert_eq!(whole_rows.len(), 5);
    assert_eq!(normalized(&after), whole_rows);
    assert!(killed.join("report.json").is_file());
}

#[test]
fn resume_refuses_a_changed_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("s.toml");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/smoke.toml"),
    )
    .unwrap()
    .replace(
        "../scenes",
        &format!("{}/scenes", env!("CARGO_MANIFEST_DIR")),
    )
    .replace("placements = 5", "placements = 1");
    let text = format!(
        "layout = \"{0}/scenes/tabletop.toml\"\nobjects_dir = \"{0}/scenes/objects\"\nrobots_dir = \"{0}/robots\"\n{text}",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::write(&scenario, &text).unwrap();
    let out = dir.path().join("run");
    let ok = partgrasp()
        .args(["run", "--quiet", "--only", "pot_lid"])
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(ok.success());
    std::fs::write(&scenario, text.replace("seed = 20261214", "seed = 7")).unwrap();
    let resumed = partgrasp()
        .args(["run", "--resume"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!resumed.status.success());
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert!(err.contains("changed since the run started"), "{err}");
}

/// A temporary copy of everything `scenarios/smoke.toml` reads (layout, its objects, the Franka), at the
/// same relative paths, so a test can edit an input or run from elsewhere.
fn smoke_inputs_copy() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for sub in ["scenes/objects", "robots/franka_panda", "scenarios"] {
        std::fs::create_dir_all(dir.path().join(sub)).unwrap();
    }
    for file in [
        "scenes/tabletop.toml",
        "scenes/objects/hammer.toml",
        "scenes/objects/mug.toml",
        "scenes/objects/pot_lid.toml",
        "robots/franka_panda/panda.urdf",
        "robots/franka_panda/robot.toml",
        "scenarios/smoke.toml",
    ] {
        std::fs::copy(root.join(file), dir.path().join(file)).unwrap();
    }
    dir
}

/// `replay` re-runs one finished episode from the manifest and reproduces it; it refuses when an input
/// (here the object file) changed since the run.
#[test]
fn replay_reproduces_an_episode_and_refuses_changed_inputs() {
    let dir = smoke_inputs_copy();
    let id = "hammer-handle-franka_panda-part_of_object-p1";
    let out = dir.path().join("run");
    let ok = partgrasp()
        .args(["run", "--quiet", "--only", id])
        .arg(dir.path().join("scenarios/smoke.toml"))
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(ok.success());
    let replay = partgrasp()
        .arg("replay")
        .arg(&out)
        .arg(id)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&replay.stdout);
    assert!(
        replay.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    assert!(stdout.contains("reproduced"), "{stdout}");

    let object = dir.path().join("scenes/objects/hammer.toml");
    let text = std::fs::read_to_string(&object).unwrap();
    std::fs::write(&object, format!("{text}\n# edited\n")).unwrap();
    let replay = partgrasp()
        .arg("replay")
        .arg(&out)
        .arg(id)
        .output()
        .unwrap();
    assert!(!replay.status.success());
    let err = String::from_utf8_lossy(&replay.stderr);
    assert!(
        err.contains("inputs changed") && err.contains("hammer.toml"),
        "{err}"
    );
}

#[test]
fn segmenter_flag_runs_the_native_model_and_the_manifest_pins_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let status = partgrasp()
        .args([
            "run",
            "scenarios/smoke.toml",
            "--quiet",
            "--segmenter",
            "native",
            "--only",
            "mug-handle-franka_panda-part_of_object-p0",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["options"]["segmenter"], "native");
    let hashed: Vec<&String> = manifest["asset_hashes"]
        .as_object()
        .unwrap()
        .keys()
        .collect();
    assert!(
        hashed
            .iter()
            .any(|f| f.ends_with("unipart-small/weights.safetensors")),
        "{hashed:?}"
    );
    let line = std::fs::read_to_string(out.join("episodes.jsonl")).unwrap();
    let record: serde_json::Value = serde_json::from_str(line.lines().next().unwrap()).unwrap();
    assert_eq!(record["segmenter"], "native");
    assert!(record["seg_iou"].as_f64().is_some(), "{record}");
    // The same episode replays bit for bit from the manifest, with the native model.
    let replay = partgrasp()
        .args(["replay"])
        .arg(&out)
        .arg("mug-handle-franka_panda-part_of_object-p0")
        .output()
        .unwrap();
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
}

/// Regression: every error inside an episode was scored `sim_fault`, so a capture directory that could
/// not be written gave "5/5 sim_fault, grasp success 0.0 %" and exit 0. An I/O error is a fault of the
/// run: the run stops with an error naming the path, and no episode is scored for it.
#[test]
fn an_unwritable_capture_directory_stops_the_run_and_is_never_scored_sim_fault() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    std::fs::create_dir_all(&out).unwrap();
    // A file where the capture folder must go: creating <run>/captures/<episode id>/ fails.
    std::fs::write(out.join("captures"), "not a folder").unwrap();
    let output = partgrasp()
        .args([
            "run",
            "scenarios/smoke.toml",
            "--quiet",
            "--captures",
            "--only",
            "hammer-handle-franka_panda-part_of_object-p",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "the run must fail: {stderr}");
    assert!(
        stderr.contains("cannot write") && stderr.contains("captures"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    let lines = std::fs::read_to_string(out.join("episodes.jsonl")).unwrap_or_default();
    assert!(
        lines.is_empty(),
        "no episode is scored for a run error: {lines}"
    );
    assert!(!out.join("report.json").exists());
}

/// Regression: `--only` matching no episode exited 0 with "0/0 … 0.0 %".
#[test]
fn only_matching_no_episode_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let output = partgrasp()
        .args([
            "run",
            "scenarios/smoke.toml",
            "--quiet",
            "--only",
            "no-such-episode",
            "--out",
        ])
        .arg(dir.path().join("run"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{stderr}");
    assert!(
        stderr.contains("--only") && stderr.contains("no-such-episode"),
        "{stderr}"
    );
    assert!(!dir.path().join("run").join("episodes.jsonl").exists());
}

/// Regression: `replay` from another working directory claimed the inputs had changed (the manifest
/// keys input files by the paths the run saw, relative to where it started).
#[test]
fn replay_from_another_working_directory_reproduces() {
    let dir = smoke_inputs_copy();
    let id = "hammer-handle-franka_panda-part_of_object-p1";
    // The run starts in the copy, naming its scenario relative to it.
    let ok = partgrasp()
        .current_dir(dir.path())
        .args([
            "run",
            "--quiet",
            "--only",
            id,
            "scenarios/smoke.toml",
            "--out",
            "run",
        ])
        .status()
        .unwrap();
    assert!(ok.success());
    let elsewhere = tempfile::tempdir().unwrap();
    let replay = partgrasp()
        .current_dir(elsewhere.path())
        .arg("replay")
        .arg(dir.path().join("run"))
        .arg(id)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&replay.stdout);
    assert!(
        replay.status.success() && stdout.contains("reproduced"),
        "{stdout}{}",
        String::from_utf8_lossy(&replay.stderr)
    );
}

/// Output into a pipe that is already closed (`partgrasp report DIR | head -0`) ends the process
/// quietly, as for other command-line tools; it panicked in `println!` with "Broken pipe".
#[test]
fn printing_into_a_closed_pipe_is_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::root().join("tests/data/one_episode.jsonl"),
        dir.path().join("episodes.jsonl"),
    )
    .unwrap();
    // The read end is closed before the process starts, so its first write meets a closed pipe.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = common::partgrasp()
        .arg("report")
        .arg(dir.path())
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(101), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
