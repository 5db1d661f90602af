//! Controlled corruption of the oracle's mask (issue 40): the achieved IoU falls with the requested
//! strength, a sweep expands to its episodes and refuses what it cannot mean, and a sweep's report
//! holds the curve.

mod common;

use partgrasp::run::scenario::Scenario;
use partgrasp::stage::score::segmentation_iou;
use partgrasp::stage::segment::corrupt::{corrupt, Corruption, CorruptionKind};
use partgrasp::stage::segment::{resolve_part, OracleSegmenter, PartSegmenter, Prompt};
use partgrasp::stage::sensor::IdealDepthCamera;

/// Strengths per kind, ascending, from 0 (the oracle's own mask).
fn strengths(kind: CorruptionKind) -> [f64; 5] {
    match kind.unit() {
        partgrasp::stage::segment::corrupt::StrengthUnit::Distance => {
            [0.0, 0.0025, 0.005, 0.01, 0.02]
        }
        partgrasp::stage::segment::corrupt::StrengthUnit::Fraction => [0.0, 0.25, 0.5, 0.75, 1.0],
    }
}

/// Each grasp20 object's still capture from the Franka's observation pose: the achieved IoU of every
/// kind, per strength, per object.
fn achieved_ious(kind: CorruptionKind) -> Vec<[f64; 5]> {
    let scenario = Scenario::load(&common::root().join("scenarios/grasp20-quick.toml")).unwrap();
    let camera = IdealDepthCamera::d415(848, 480);
    scenario
        .specs
        .iter()
        .map(|spec| {
            let (cloud, truth, _) = scenario
                .observe_still("franka_panda", &spec.object, spec.placement_seed, &camera)
                .unwrap();
            let object = &scenario.objects[&spec.object];
            let target = resolve_part(object, &spec.part).unwrap();
            let mask = OracleSegmenter::new(object, &truth)
                .segment(&cloud, &Prompt::parse(&spec.prompt).unwrap())
                .unwrap();
            strengths(kind).map(|strength| {
                let c = Corruption {
                    kind,
                    strength,
                    seed: spec.seed,
                };
                let out = corrupt(&mask, &cloud, &truth, target as u16, &c);
                segmentation_iou(&out.mask, &truth, target).unwrap_or(0.0)
            })
        })
        .collect()
}

#[test]
fn achieved_iou_falls_monotonically_with_the_requested_strength() {
    for kind in CorruptionKind::ALL {
        let ious = achieved_ious(kind);
        let mean = |i: usize| ious.iter().map(|o| o[i]).sum::<f64>() / ious.len() as f64;
        let means: Vec<f64> = (0..5).map(mean).collect();
        assert!(
            (means[0] - 1.0).abs() < 1e-12,
            "{kind:?}: strength 0 is the oracle's mask"
        );
        for i in 1..5 {
            assert!(
                means[i] < means[i - 1],
                "{kind:?}: mean achieved IoU {means:?} does not fall with the strength"
            );
        }
        // Coupled draws: every kind but a shift contains its weaker self, capture by capture.
        if kind != CorruptionKind::Shift {
            for (n, o) in ious.iter().enumerate() {
                assert!(
                    o.windows(2).all(|w| w[1] <= w[0] + 1e-12),
                    "{kind:?}, object {n}: {o:?}"
                );
            }
        }
    }
}

fn sweep_scenario(dir: &std::path::Path, segmenter: &str, corruption: &str) -> std::path::PathBuf {
    let root = common::root();
    common::write(
        dir,
        "sweep.toml",
        &format!(
            "name = \"sweep\"\nseed = 5\nrobots = [\"franka_panda\"]\nsegmenter = \"{segmenter}\"\n\
             engine = \"mujoco\"\nsensor = \"analytic\"\nprompt_forms = [\"{{part}}\"]\nplacements = 2\n\
             layout = \"{0}/scenes/tabletop.toml\"\nobjects_dir = \"{0}/scenes/objects\"\n\
             robots_dir = \"{0}/robots\"\n[[objects]]\nname = \"mug\"\npart = \"handle\"\n\
             [settings.corruption]\n{corruption}\n",
            root.display()
        ),
    )
}

#[test]
fn a_sweep_runs_each_episode_per_strength_with_the_same_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let path = sweep_scenario(dir.path(), "oracle", "erode = [0.005, 0.01]\nswap = [1.0]");
    let s = Scenario::load(&path).unwrap();
    let ids: Vec<&str> = s.specs.iter().map(|s| s.episode_id.as_str()).collect();
    assert_eq!(ids.len(), 2 * 4, "{ids:?}");
    assert!(ids.contains(&"mug-handle-franka_panda-part-p1-erode-0.01"));
    assert!(ids.contains(&"mug-handle-franka_panda-part-p1"));
    let p1: Vec<_> = s.specs.iter().filter(|s| s.placement == 1).collect();
    assert!(p1.iter().all(|s| s.seed == p1[0].seed));
    let erode: Vec<u64> = p1
        .iter()
        .filter_map(|s| s.corruption)
        .filter(|c| c.kind == CorruptionKind::Erode)
        .map(|c| c.seed)
        .collect();
    assert_eq!(erode.len(), 2);
    assert_eq!(erode[0], erode[1], "one seed for every strength of a kind");

    let no_baseline = sweep_scenario(dir.path(), "oracle", "baseline = false\ndropout = [0.5]");
    assert_eq!(Scenario::load(&no_baseline).unwrap().specs.len(), 2);
}

#[test]
fn a_sweep_refuses_a_learned_segmenter_and_strengths_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let native = sweep_scenario(dir.path(), "native", "erode = [0.005]");
    let e = Scenario::load(&native).err().unwrap().to_string();
    assert!(
        e.contains("settings.corruption") && e.contains("oracle"),
        "{e}"
    );
    for (bad, field) in [
        ("erode = [0.5]", "settings.corruption.erode[0]"),
        ("swap = [1.5]", "settings.corruption.swap[0]"),
        ("shift = [0.01, 0.01]", "settings.corruption.shift[1]"),
        ("melt = [0.1]", "melt"),
    ] {
        let path = sweep_scenario(dir.path(), "oracle", bad);
        let e = Scenario::load(&path).err().unwrap().to_string();
        assert!(e.contains(field), "{bad}: {e}");
    }
    let mut s = Scenario::load(&sweep_scenario(dir.path(), "oracle", "erode = [0.005]")).unwrap();
    let e = s
        .set_segmenter(partgrasp::stage::segment::SegmenterKind::Native)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--segmenter") && e.contains("oracle"), "{e}");
}

#[test]
fn a_sweep_through_the_command_line_reports_its_curve() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let status = common::partgrasp()
        .args([
            "run",
            "scenarios/grasp20-quick.toml",
            "--only",
            "mug",
            "--quiet",
        ])
        .args(["--corrupt", "truncate=0.5,1", "--corrupt", "shift=0.02"])
        .args(["--thumbnails", "none", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let records = partgrasp::output::report::read_episodes(&out.join("episodes.jsonl")).unwrap();
    assert_eq!(records.len(), 4);
    let full_cut = records
        .iter()
        .find(|r| r.episode_id.ends_with("truncate-1"))
        .unwrap();
    assert_eq!((full_cut.seg_iou, full_cut.mask_points), (Some(0.0), 0));
    assert!(!full_cut.success, "an empty mask grasps nothing");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        report["episodes"], 1,
        "the headline counts the uncorrupted episode"
    );
    let rows = report["corruption"].as_array().unwrap();
    assert_eq!(rows.len(), 4, "{rows:?}");
    assert_eq!(rows[0]["kind"], serde_json::Value::Null);
    assert_eq!(rows[0]["mean_iou"], 1.0);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("| franka_panda | truncate | 100 % | 1 | 0.000 | 0/1 (0.0 %)"),
        "{md}"
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("id=\"corruption\"") && html.contains("<polyline"));
    // The manifest holds the flag's sweep: a resume or replay runs the same episodes.
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(manifest.contains("\"truncate\""), "{manifest}");
}
