//! Reports and regression comparisons: the statistics against textbook values, and `compare` on real
//! runs (identical runs → no change, exit 0; a weakened sensor → the affected object flagged, exit 1).

use partgrasp::output::report::compare::{compare, fisher_exact, holm, Thresholds};
use partgrasp::output::report::{read_episodes, wilson_interval, Report};
mod common;

use common::partgrasp;
use std::process::Command;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn wilson_interval_matches_textbook_values() {
    let (lo, hi) = wilson_interval(0, 5);
    assert!(close(lo, 0.0, 1e-9) && close(hi, 0.4345, 1e-4), "{lo} {hi}");
    let (lo, hi) = wilson_interval(5, 5);
    assert!(close(lo, 0.5655, 1e-4) && close(hi, 1.0, 1e-9), "{lo} {hi}");
    let (lo, hi) = wilson_interval(9, 15);
    assert!(
        close(lo, 0.3575, 1e-3) && close(hi, 0.8018, 1e-3),
        "{lo} {hi}"
    );
}

#[test]
fn fisher_exact_and_holm_match_textbook_values() {
    // R: fisher.test(matrix(c(5,2,0,3),2))$p.value = 0.1667; c(1,11,9,3) → 0.002759; c(3,1,1,3) → 0.4857
    assert!(close(fisher_exact(5, 0, 2, 3), 0.166_667, 1e-5));
    assert!(close(fisher_exact(1, 9, 11, 3), 0.002_759, 1e-5));
    assert!(close(fisher_exact(3, 1, 1, 3), 0.485_714, 1e-5));
    assert!(close(fisher_exact(5, 0, 5, 0), 1.0, 1e-12));
    // R: p.adjust(c(0.01, 0.04, 0.03), "holm") = 0.03 0.06 0.06
    let h = holm(&[0.01, 0.04, 0.03]);
    assert!(close(h[0], 0.03, 1e-12) && close(h[1], 0.06, 1e-12) && close(h[2], 0.06, 1e-12));
}

fn report_of(rows: &[(&str, usize, usize)]) -> Report {
    let mut r: Report = serde_json::from_value(serde_json::json!({
        "scenario": "t", "episodes": 0, "successes": 0, "success_rate": 0.0,
        "success_interval": [0.0, 1.0], "sim_faults": 0, "mean_seg_iou": null,
        "seg_accuracy": null, "headline": "", "objects": []
    }))
    .unwrap();
    for (name, k, n) in rows {
        r.objects.push(
            serde_json::from_value(serde_json::json!({
                "object": name, "part": "p", "robot": "r", "episodes": n, "successes": k,
                "sim_faults": 0, "mean_seg_iou": null, "seg_accuracy": null,
                "success_interval": [0.0, 1.0], "failures": {}
            }))
            .unwrap(),
        );
        r.episodes += n;
        r.successes += k;
    }
    r
}

#[test]
fn a_collapse_is_significant_after_holm_and_noise_is_not() {
    let base = report_of(&[("a", 20, 20), ("b", 18, 20), ("c", 19, 20)]);
    let cand = report_of(&[("a", 4, 20), ("b", 16, 20), ("c", 19, 20)]);
    let c = compare(&base, &cand, Thresholds::default());
    assert!(c.objects[0].regression.is_some(), "{c:#?}");
    assert!(c.objects[0].p_adjusted < 0.05);
    assert!(c.objects[1].regression.is_none(), "18/20 → 16/20 is noise");
    assert!(c.objects[2].regression.is_none());
    assert_eq!(
        compare(&base, &base, Thresholds::default()).regressions(),
        0
    );
    // A tolerance turns the small drop into a regression.
    let strict = Thresholds {
        max_drop: Some(0.05),
        ..Default::default()
    };
    assert!(compare(&base, &cand, strict).objects[1]
        .regression
        .is_some());
}

#[test]
fn episodes_file_with_a_cut_last_line_reads_the_finished_ones() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/one_episode.jsonl"),
    )
    .unwrap();
    let path = dir.path().join("episodes.jsonl");
    std::fs::write(&path, format!("{good}{}", &good[..good.len() / 2])).unwrap();
    assert_eq!(read_episodes(&path).unwrap().len(), 1);
    std::fs::write(&path, format!("{{broken\n{good}")).unwrap();
    let err = read_episodes(&path).unwrap_err().to_string();
    assert!(
        err.contains("line 1") && err.contains("episodes.jsonl"),
        "{err}"
    );
}

/// The mug episodes of smoke, with extra settings, as a scenario in `dir`.
fn mug_scenario(dir: &std::path::Path, file: &str, settings: &str) -> std::path::PathBuf {
    let root = common::root();
    let text = format!(
        r#"name = "mug"
seed = 20261214
layout = "{root}/scenes/tabletop.toml"
objects_dir = "{root}/scenes/objects"
robots_dir = "{root}/robots"
robots = ["franka_panda"]
# rapier: the weakened-setting test below uses rapier's contact-softness trap (dependencies.md).
engine = "rapier"
prompt_forms = ["{{part}} of a {{object}}"]
placements = 5

[[objects]]
name = "mug"
part = "handle"
{settings}
"#,
        root = root.display()
    );
    common::write(dir, file, &text)
}

fn run_scenario(
    dir: &std::path::Path,
    name: &str,
    scenario: &std::path::Path,
) -> std::path::PathBuf {
    let out = dir.join(name);
    let status = partgrasp()
        .arg("run")
        .arg(scenario)
        .arg("--quiet")
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    out
}

#[test]
fn compare_passes_identical_runs_and_calls_a_setting_that_faults_every_episode_not_valid() {
    let dir = tempfile::tempdir().unwrap();
    let base = mug_scenario(dir.path(), "base.toml", "");
    // The trap of dependencies.md: rapier's default contact softness lets the pads sink into the handle,
    // so the per-episode invariants fault the episodes and success drops.
    let weak = mug_scenario(
        dir.path(),
        "weak.toml",
        "[settings.physics]\ncontact_natural_frequency = 30.0\ncontact_damping_ratio = 10.0",
    );
    let a = run_scenario(dir.path(), "a", &base);
    let b = run_scenario(dir.path(), "b", &base);
    let weak = run_scenario(dir.path(), "weak", &weak);
    // The rapier mug faults 1 of its 5 episodes (20 %): allowed here, so the comparison is valid.
    let same = partgrasp()
        .arg("compare")
        .arg(&a)
        .arg(&b)
        .args(["--max-fault-rate", "0.2"])
        .output()
        .unwrap();
    assert!(
        same.status.success(),
        "{}",
        String::from_utf8_lossy(&same.stdout)
    );
    assert!(String::from_utf8_lossy(&same.stdout).contains("no regression"));
    let junit = dir.path().join("junit.xml");
    let worse = partgrasp()
        .arg("compare")
        .arg(a.join("report.json"))
        .arg(&weak)
        .args(["--max-drop", "0.3", "--max-fault-rate", "0.2", "--junit"])
        .arg(&junit)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&worse.stdout);
    let stderr = String::from_utf8_lossy(&worse.stderr);
    assert!(!worse.status.success(), "{stdout}");
    // Every weakened episode is a sim fault: the physics misbehaved, which is not a drop in grasping.
    // The comparison is not valid, and no regression is claimed (it claimed 4/5 → 0/5 before).
    assert!(
        stdout.contains("not valid") && stdout.contains("the candidate has faults in 5 of 5"),
        "{stdout}"
    );
    assert!(!stdout.contains("significant drop"), "{stdout}");
    assert!(stderr.contains("comparison not valid"), "{stderr}");
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(xml.starts_with("<?xml"));
    assert_eq!(xml.matches("<testcase ").count(), 3, "{xml}"); // validity + mug + overall
    assert_eq!(xml.matches("<error ").count(), 1, "{xml}");
    assert_eq!(xml.matches("<skipped ").count(), 2, "{xml}");
    assert_eq!(xml.matches("<failure ").count(), 0, "{xml}");
    assert_eq!(xml.matches("<testsuite ").count(), 1);
}

#[test]
fn a_dead_segmenter_servers_faults_make_compare_not_valid_instead_of_regressions() {
    // Issue 36: a server that died mid-run turned 11 of 15 episodes into segmenter_fault; the report
    // read "grasp success 26.7 %" and compare reported 4 significant regressions.
    let base = report_of(&[("a", 5, 5), ("b", 5, 5), ("c", 4, 5)]);
    // a: 4 masked episodes, all held, then the server died: 1 + 5 + 5 segmenter faults.
    let mut cand = report_of(&[("a", 4, 5), ("b", 0, 5), ("c", 0, 5)]);
    for (o, faults) in cand.objects.iter_mut().zip([1, 5, 5]) {
        o.segmenter_faults = faults;
        o.failures.insert("segmenter_fault".into(), faults);
    }
    cand.segmenter_faults = 11;
    let c = compare(&base, &cand, Thresholds::default());
    assert!(!c.is_valid());
    assert_eq!(c.regressions(), 0, "{c:#?}");
    assert!(
        c.invalid[0].contains("11 of 15 episodes") && c.invalid[0].contains("11 segmenter"),
        "{:?}",
        c.invalid
    );
    // Success counts only what reached a grasp verdict: a's 4 masked episodes all succeeded.
    assert_eq!(c.objects[0].candidate, (4, 4));
    assert_eq!(cand.objects[0].success_rate(), 1.0);
    assert!(c.markdown().contains("**not valid**"), "{}", c.markdown());
    // Within a threshold that allows them, the same runs are compared on their verdicts.
    let lenient = Thresholds {
        max_fault_rate: Some(0.8),
        ..Default::default()
    };
    assert!(compare(&base, &cand, lenient).is_valid());
}

#[test]
fn scenario_thresholds_apply_unless_the_command_line_overrides_them() {
    let scenario = partgrasp::run::scenario::ScenarioThresholds {
        min_success: Some(0.9),
        max_drop: Some(0.1),
        max_fault_rate: None,
    };
    let t = Thresholds::default().or_scenario(&scenario);
    assert_eq!((t.max_drop, t.min_success), (Some(0.1), Some(0.9)));
    let cli = Thresholds {
        max_drop: Some(0.5),
        ..Default::default()
    };
    assert_eq!(cli.or_scenario(&scenario).max_drop, Some(0.5));
    let base = report_of(&[("a", 10, 10)]);
    let cand = report_of(&[("a", 8, 10)]).with_thresholds(scenario);
    let c = compare(
        &base,
        &cand,
        Thresholds::default().or_scenario(&cand.thresholds),
    );
    assert!(
        c.objects[0].regression.is_some(),
        "a 20-point drop beyond max_drop 0.1"
    );
}

fn smoke_run(dir: &std::path::Path) -> std::path::PathBuf {
    smoke_run_with(dir, &[])
}

fn smoke_run_with(dir: &std::path::Path, extra: &[&str]) -> std::path::PathBuf {
    let out = dir.join("run");
    let status = partgrasp()
        .args([
            "run",
            "scenarios/smoke.toml",
            "--quiet",
            "--only",
            "p0",
            "--out",
        ])
        .arg(&out)
        .args(extra)
        .status()
        .unwrap();
    assert!(status.success());
    out
}

/// Every episode that reached its capture gets a thumbnail with `--thumbnails all`, and report.html
/// shows it with its verdict and the command that opens it; by default only failed episodes get one.
#[test]
fn report_html_shows_each_episodes_thumbnail_with_its_verdict() {
    let dir = tempfile::tempdir().unwrap();
    let out = smoke_run_with(dir.path(), &["--thumbnails", "all"]);
    let records = partgrasp::output::report::read_episodes(&out.join("episodes.jsonl")).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    for r in &records {
        let png = out.join("thumbnails").join(format!("{}.png", r.episode_id));
        let bytes =
            std::fs::read(&png).unwrap_or_else(|_| panic!("{} has no thumbnail", r.episode_id));
        assert_eq!(&bytes[1..4], b"PNG");
        assert!(
            html.contains(&format!("<img src=\"thumbnails/{}.png\"", r.episode_id)),
            "{} not shown",
            r.episode_id
        );
        assert!(html.contains(&format!(
            "partgrasp replay {} {}",
            out.display(),
            r.episode_id
        )));
    }
    let failed = records.iter().filter(|r| !r.success).count();
    if failed > 0 {
        assert!(html.contains(&format!("<h2>Failed episodes ({failed})</h2>")));
    }
    assert!(html.contains(&format!(
        "<h2>Succeeded episodes ({})</h2>",
        records.len() - failed
    )));
    // The default keeps failed episodes' thumbnails only.
    let dir = tempfile::tempdir().unwrap();
    let out = smoke_run(dir.path());
    let kept = std::fs::read_dir(out.join("thumbnails")).map_or(0, |d| d.count());
    assert_eq!(kept, failed);
}

/// report.html is one self-contained page: the table and the three plots inline, nothing fetched.
#[test]
fn report_html_is_self_contained() {
    let dir = tempfile::tempdir().unwrap();
    let out = smoke_run(dir.path());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    assert_eq!(html.matches("<svg ").count(), 3);
    assert!(html.contains("part segmentation accuracy") && html.contains("(paper: 85.0 %)"));
    for object in ["hammer", "mug", "pot_lid"] {
        assert!(html.contains(object), "{object} missing");
    }
    // No script, stylesheet or image is loaded from anywhere (the SVG namespace is a name, not a fetch).
    let without_ns = html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    assert!(
        !without_ns.contains("http"),
        "the page references the network"
    );
    assert!(!html.contains("<script") && !html.contains("<link"));
}

/// Renders `page` in headless Chromium: its DOM after layout, and a screenshot at `shot` (checked to
/// be a PNG with something on it).
fn render_in_chromium(page: &std::path::Path, shot: &std::path::Path, size: &str) -> String {
    let chromium = ["chromium", "chromium-browser"]
        .into_iter()
        .find(|c| Command::new(c).arg("--version").output().is_ok())
        .expect("chromium is not installed (apt-get install chromium)");
    let url = format!("file://{}", page.display());
    let headless = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
    ];
    let dom = Command::new(chromium)
        .args(headless)
        .args(["--dump-dom", &url])
        .output()
        .unwrap();
    assert!(
        dom.status.success(),
        "{}",
        String::from_utf8_lossy(&dom.stderr)
    );
    let status = Command::new(chromium)
        .args(headless)
        .arg(format!("--screenshot={}", shot.display()))
        .args([&format!("--window-size={size}"), &url])
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let png = std::fs::read(shot).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert!(png.len() > 10_000, "a blank page would be tiny");
    String::from_utf8_lossy(&dom.stdout).into_owned()
}

/// Where a test's screenshot goes: `$var` when set (to keep it), else `dir/name`.
fn screenshot_path(var: &str, dir: &std::path::Path, name: &str) -> std::path::PathBuf {
    std::env::var_os(var)
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| dir.join(name))
}

/// Renders report.html in headless Chromium (Debian's `chromium`; `.ci/run` installs it and runs this
/// test) and saves a screenshot; set PARTGRASP_SCREENSHOT to keep it somewhere.
#[test]
#[ignore = "needs chromium; .ci/run installs it and runs this"]
fn report_html_renders_in_headless_chromium() {
    let dir = tempfile::tempdir().unwrap();
    let out = smoke_run_with(dir.path(), &["--thumbnails", "all"]);
    let shot = screenshot_path("PARTGRASP_SCREENSHOT", dir.path(), "report.png");
    let dom = render_in_chromium(&out.join("report.html"), &shot, "1100,1300");
    assert!(
        dom.contains("<svg") && dom.contains("partgrasp report"),
        "{dom}"
    );
    assert!(
        dom.contains("<img src=\"thumbnails/"),
        "the episodes' thumbnails"
    );
}

/// A corruption sweep's report.html draws the error-to-outcome curve, in headless Chromium: a panel
/// per robot with a line per kind (grasp20-quick's mug and hammer, both robots, two kinds at two
/// strengths); set PARTGRASP_CORRUPTION_SCREENSHOT to keep the screenshot.
#[test]
#[ignore = "needs chromium; .ci/run installs it and runs this"]
fn a_corruption_sweeps_curve_renders_in_headless_chromium() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let status = common::partgrasp()
        .args([
            "run",
            "scenarios/grasp20-corrupt.toml",
            "--quiet",
            "--thumbnails",
            "none",
        ])
        .args([
            "--corrupt",
            "dilate=0.01,0.02",
            "--corrupt",
            "dropout=0.5,0.95",
        ])
        .args(["--only", "mug-", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let shot = screenshot_path("PARTGRASP_CORRUPTION_SCREENSHOT", dir.path(), "curve.png");
    let dom = render_in_chromium(&out.join("report.html"), &shot, "1100,1500");
    let section = &dom[dom
        .find("id=\"corruption\"")
        .expect("the corruption section")..];
    for robot in ["franka_panda", "ur5e_shadow"] {
        assert!(
            section.contains(&format!("achieved IoU, {robot}")),
            "a panel for {robot}"
        );
    }
    assert_eq!(
        section.matches("<polyline").count(),
        4,
        "a line per kind and robot"
    );
    assert!(section.contains(">dilate</text>") && section.contains(">dropout</text>"));
}

/// The JUnit XML of `compare` validates against the Jenkins xunit-plugin JUnit schema (junit-10.xsd, as
/// pytest ships it). `.ci/run` fetches the schema and the `xmlschema` validator through pip, sets
/// PARTGRASP_JUNIT_XSD (and PYTHONPATH), and runs this test.
#[test]
#[ignore = "needs the JUnit schema and python3-xmlschema; .ci/run provides them and runs this"]
fn junit_xml_validates_against_the_jenkins_schema() {
    let xsd = std::env::var("PARTGRASP_JUNIT_XSD")
        .expect("set PARTGRASP_JUNIT_XSD to junit-10.xsd (see .ci/run)");
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("base.json");
    let cand = dir.path().join("cand.json");
    let write = |path: &std::path::Path, r: &Report| {
        std::fs::write(path, serde_json::to_string(r).unwrap()).unwrap()
    };
    write(
        &base,
        &report_of(&[("mug & <cup>", 10, 10), ("hammer", 9, 10)]),
    );
    write(
        &cand,
        &report_of(&[("mug & <cup>", 0, 10), ("hammer", 9, 10)]),
    );
    let junit = dir.path().join("junit.xml");
    let out = partgrasp()
        .arg("compare")
        .arg(&base)
        .arg(&cand)
        .arg("--junit")
        .arg(&junit)
        .output()
        .unwrap();
    assert!(
        !out.status.success(),
        "a 10/10 → 0/10 collapse must be a regression"
    );
    let validate = |junit: &std::path::Path| {
        let check = Command::new("python3")
            .args([
                "-c",
                "import sys, xmlschema; xmlschema.XMLSchema(sys.argv[1]).validate(sys.argv[2]); print('valid')",
                &xsd,
            ])
            .arg(junit)
            .output()
            .unwrap();
        assert!(
            check.status.success(),
            "{}\n{}",
            String::from_utf8_lossy(&check.stderr),
            std::fs::read_to_string(junit).unwrap()
        );
    };
    validate(&junit);
    // A comparison that is not valid (faults over the threshold): an error case and skipped ones.
    let mut faulty = report_of(&[("mug & <cup>", 0, 10), ("hammer", 9, 10)]);
    faulty.objects[0].segmenter_faults = 10;
    faulty.segmenter_faults = 10;
    write(&cand, &faulty);
    let invalid = dir.path().join("invalid.xml");
    let out = partgrasp()
        .arg("compare")
        .arg(&base)
        .arg(&cand)
        .arg("--junit")
        .arg(&invalid)
        .output()
        .unwrap();
    assert!(
        !out.status.success(),
        "a comparison that is not valid fails"
    );
    assert!(std::fs::read_to_string(&invalid)
        .unwrap()
        .contains("type=\"invalid\""));
    validate(&invalid);
}

/// A run of two robots reads side by side: one overall line per robot (its successes, interval and
/// sim faults) in the table, report.md and report.html, beside the per-object rows of each.
#[test]
fn a_run_of_two_robots_reports_each_robot_on_its_own_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = smoke_run(dir.path());
    let mut records =
        partgrasp::output::report::read_episodes(&out.join("episodes.jsonl")).unwrap();
    let n = records.len();
    assert!(n >= 3, "{n} episodes");
    // The same episodes again as a second robot's, all failed.
    let mut second = records.clone();
    for r in &mut second {
        r.robot = "ur5e_shadow".to_string();
        r.success = false;
        r.failure = Some(partgrasp::stage::score::FailureReason::Slipped);
    }
    // One more of each as faults: counted apart, never in the success rate.
    let mut faulted = second[..2].to_vec();
    faulted[0].failure = Some(partgrasp::stage::score::FailureReason::SimFault);
    faulted[1].failure = Some(partgrasp::stage::score::FailureReason::SegmenterFault);
    for (i, r) in faulted.iter_mut().enumerate() {
        r.episode_id = format!("{}-fault{i}", r.episode_id);
    }
    second.extend(faulted);
    records.extend(second);
    let report = Report::new(&records);
    let first_ok = records[..n].iter().filter(|r| r.success).count();
    assert_eq!(report.robots.len(), 2);
    let franka = &report.robots[0];
    let shadow = &report.robots[1];
    assert_eq!(
        (franka.robot.as_str(), franka.episodes, franka.successes),
        ("franka_panda", n, first_ok)
    );
    assert_eq!(
        (shadow.robot.as_str(), shadow.episodes, shadow.successes),
        ("ur5e_shadow", n + 2, 0)
    );
    assert_eq!((shadow.sim_faults, shadow.segmenter_faults), (1, 1));
    assert_eq!(shadow.verdicts(), n);
    assert_eq!(report.successes, first_ok);
    assert!(
        report.table().contains(&franka.line()),
        "{}",
        report.table()
    );
    assert!(report.table().contains(&shadow.line()));
    let md = report.markdown();
    assert!(
        md.contains(&format!("| ur5e_shadow | {} | 0/{n} (0.0 %)", n + 2))
            && md.contains("| 2 (sim 1, seg 1) |"),
        "{md}"
    );
    let html = partgrasp::output::report::html::page(&report, &records, &Default::default());
    assert!(html.contains(&format!(
        "<td>ur5e_shadow</td><td>{}</td><td>0/{n} (0.0 %)</td>",
        n + 2
    )));
    // One robot: no per-robot lines.
    let one = Report::new(&records[..n]);
    assert_eq!(one.robots.len(), 1);
    assert!(!one.table().contains(&one.robots[0].line()));
}

/// A run's report carries its timings: every stage's median and total, per robot too, and the run's own
/// clock (wall time, threads, episodes per second); `report` rebuilds keep that clock.
#[test]
fn a_runs_report_holds_its_stage_timings_and_wall_clock() {
    use partgrasp::output::report::timings::Stage;
    let dir = tempfile::tempdir().unwrap();
    let scenario = mug_scenario(dir.path(), "mug.toml", "");
    let run = run_scenario(dir.path(), "run", &scenario);
    let report = Report::load(&run.join("report.json")).unwrap();
    let t = &report.timings;
    assert_eq!(
        t.stages.iter().map(|s| s.stage).collect::<Vec<_>>(),
        Stage::ALL.to_vec()
    );
    let records = read_episodes(&run.join("episodes.jsonl")).unwrap();
    let grasp_total: f64 = records.iter().map(|r| r.grasp_ms).sum::<f64>() / 1000.0;
    assert!((t.stages[3].total_s - grasp_total).abs() < 1e-9);
    assert!(t.stages[6].median_ms > 0.0, "{t:?}");
    assert_eq!(t.robots.len(), 1);
    assert_eq!(t.robots[0].episodes, 5);
    let clock = t.run.expect("the run's own clock");
    assert_eq!(clock.episodes, 5);
    assert!(clock.threads >= 1 && clock.wall_s > 0.0);
    let md = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(
        md.contains("## Timings") && md.contains("| grasp |"),
        "{md}"
    );
    let status = partgrasp().arg("report").arg(&run).status().unwrap();
    assert!(status.success());
    let rebuilt = Report::load(&run.join("report.json")).unwrap();
    assert_eq!(rebuilt.timings.run, Some(clock));
}

/// A rapier run against a MuJoCo run of the same scenario compares every object × robot row (they used
/// to be keyed by engine too, so every row was "not compared").
#[test]
fn compare_of_a_rapier_run_against_a_mujoco_run_compares_every_row() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::root().join("scenarios/grasp20-quick.toml");
    let run = |name: &str, engine: &str| {
        let out = dir.path().join(name);
        let ok = partgrasp()
            .arg("run")
            .arg(&scenario)
            .args(["--quiet", "--engine", engine, "--out"])
            .arg(&out)
            .status()
            .unwrap();
        assert!(ok.success());
        out
    };
    let rapier = run("rapier", "rapier");
    let mujoco = run("mujoco", "mujoco");
    let out = partgrasp()
        .arg("compare")
        .arg(&rapier)
        .arg(&mujoco)
        .args(["--json", "--max-fault-rate", "1"])
        .output()
        .unwrap();
    let c: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(c["objects"].as_array().unwrap().len(), 20, "{c:#}");
    assert!(c["unmatched"].as_array().unwrap().is_empty(), "{c:#}");
    assert_eq!(c["engines"], serde_json::json!(["rapier", "mujoco"]));
    assert!(c["objects"]
        .as_array()
        .unwrap()
        .iter()
        .all(|o| o["robot"] == "franka_panda" && o["baseline"][1].as_u64() <= Some(1)));
    // The summary says what changed and what was held equal; declared across engine, it is valid.
    let compare = |extra: &[&str]| {
        partgrasp()
            .arg("compare")
            .arg(&rapier)
            .arg(&mujoco)
            .args(["--max-fault-rate", "1"])
            .args(extra)
            .output()
            .unwrap()
    };
    let out = compare(&["--across", "engine"]);
    let md = String::from_utf8_lossy(&out.stdout);
    assert!(
        md.contains(
            "Changed (declared: across engine): engine rapier → mujoco. Held equal: sensor analytic, \
             segmenter oracle, grasp builtin, prompt form part_of_object."
        ),
        "{md}"
    );
    assert!(!md.contains("not valid"), "{md}");
    // Declared across the sensor, the same two runs confound it with the engine: not valid, exit 1.
    let out = compare(&["--across", "sensor"]);
    assert!(!out.status.success());
    let md = String::from_utf8_lossy(&out.stdout);
    assert!(
        md.contains("a comparison across sensor changed engine rapier → mujoco too")
            && md.contains("a comparison across sensor holds it equal"),
        "{md}"
    );
}
