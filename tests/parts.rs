//! Prompts for parts an object does not have (issue 40, `absent = true`): the right answer is an empty
//! mask and no grasp; a grasp anyway is `false_grasp`, and the report counts absent-part episodes apart.

mod common;

use partgrasp::output::report::Report;
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::score::FailureReason;

fn mug_scenario(
    dir: &std::path::Path,
    segmenter: &str,
    entries: &str,
    extra: &str,
) -> std::path::PathBuf {
    let root = common::root();
    common::write(
        dir,
        "parts.toml",
        &format!(
            "name = \"parts\"\nseed = 20261222\nrobots = [\"franka_panda\"]\nsegmenter = \"{segmenter}\"\n\
             engine = \"mujoco\"\nsensor = \"analytic\"\nprompt_forms = [\"{{part}}\"]\nplacements = 1\n\
             layout = \"{0}/scenes/tabletop.toml\"\nobjects_dir = \"{0}/scenes/objects\"\n\
             robots_dir = \"{0}/robots\"\n{entries}\n{extra}\n",
            root.display()
        ),
    )
}

const SPOUT: &str = "[[objects]]\nname = \"mug\"\npart = \"spout\"\nabsent = true\n";

#[test]
fn an_absent_part_the_object_has_is_refused_at_load() {
    let dir = tempfile::tempdir().unwrap();
    let path = mug_scenario(
        dir.path(),
        "oracle",
        "[[objects]]\nname = \"mug\"\npart = \"grip\"\nabsent = true\n",
        "",
    );
    let e = Scenario::load(&path).err().unwrap().to_string();
    // `grip` is a synonym of the mug's handle: not absent.
    assert!(e.contains("objects[0].part") && e.contains("handle"), "{e}");
    let present = mug_scenario(
        dir.path(),
        "oracle",
        "[[objects]]\nname = \"mug\"\npart = \"spout\"\n",
        "",
    );
    let e = Scenario::load(&present).err().unwrap().to_string();
    assert!(e.contains("a part of mug"), "{e}");
}

#[test]
fn the_oracle_masks_nothing_for_an_absent_part_and_the_robot_does_not_grasp() {
    let dir = tempfile::tempdir().unwrap();
    let s = Scenario::load(&mug_scenario(dir.path(), "oracle", SPOUT, "")).unwrap();
    let r = s.run_one(&s.specs[0]).unwrap();
    assert!(r.absent_part);
    assert_eq!((r.success, r.failure), (true, None), "{r:?}");
    assert_eq!((r.mask_points, r.true_part_points, r.seg_iou), (0, 0, None));
    assert!(r.grasp_pose.is_none(), "no grasp was tried");
    let report = Report::new(&[r]);
    assert_eq!(report.episodes, 0, "the headline leaves absent parts out");
    let total = report.absent_parts.last().unwrap();
    assert_eq!(
        (total.episodes, total.refused, total.false_grasps),
        (1, 1, 0)
    );
}

/// The native model masks the mug's handle for "spout" (its p0 placement here) and the Franka grasps
/// it: a false grasp, with the contacts named; the report's false-grasp rate counts it.
#[test]
fn a_grasp_for_an_absent_part_is_a_false_grasp() {
    let dir = tempfile::tempdir().unwrap();
    let s = Scenario::load(&mug_scenario(dir.path(), "native", SPOUT, "")).unwrap();
    let r = s.run_one(&s.specs[0]).unwrap();
    assert_eq!(r.failure, Some(FailureReason::FalseGrasp), "{r:?}");
    assert!(r.mask_points > 0 && r.grasp_pose.is_some());
    let detail = r.failure_detail.clone().unwrap();
    assert!(detail.contains("the mug has no spout"), "{detail}");
    let report = Report::new(&[r]);
    let total = report.absent_parts.last().unwrap();
    assert_eq!((total.false_grasps, total.false_grasp_rate), (1, 1.0));
    assert!(report.markdown().contains("## Absent parts"));
}

#[test]
fn a_corruption_sweep_runs_an_absent_part_once_uncorrupted() {
    let dir = tempfile::tempdir().unwrap();
    let handle = "[[objects]]\nname = \"mug\"\npart = \"handle\"\n";
    let path = mug_scenario(
        dir.path(),
        "oracle",
        &format!("{handle}{SPOUT}"),
        "[settings.corruption]\nbaseline = false\nerode = [0.005, 0.01]\n",
    );
    let s = Scenario::load(&path).unwrap();
    let ids: Vec<&str> = s.specs.iter().map(|s| s.episode_id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "mug-handle-franka_panda-part-p0-erode-0.005",
            "mug-handle-franka_panda-part-p0-erode-0.01",
            "mug-spout-franka_panda-part-p0"
        ]
    );
}

/// Regression (issue 40): the Shadow Hand's tripod on grasp20-parts' bottle body flung the bottle,
/// which rolled off the table's edge (|y| 0.60–0.63 m past the 0.6 m half-width) and fell with no floor
/// below: scored `sim_fault`, "sank 19560.2 mm into the table". Falling past the edge is physics
/// behaving; only a sink while over the table is a fault.
#[test]
fn an_object_flung_off_the_table_is_a_slip_not_a_sim_fault() {
    let path = common::root().join("scenarios/grasp20-parts.toml");
    let mut s = Scenario::load_without_models(&path).unwrap();
    s.set_segmenter(partgrasp::stage::segment::SegmenterKind::Oracle)
        .unwrap();
    let spec = s
        .specs
        .iter()
        .find(|s| s.episode_id == "bottle-body-ur5e_shadow-part-p0")
        .unwrap();
    let r = s.run_one(spec).unwrap();
    assert_eq!(r.failure, Some(FailureReason::Slipped), "{r:?}");
    let detail = r.failure_detail.unwrap();
    assert!(detail.contains("fell off the table"), "{detail}");
    assert!(
        r.invariants.max_table_sink_m < Some(0.01),
        "{:?}",
        r.invariants
    );
}

/// An `--engine both` run asking one object for two parts keeps them apart in the agreement table too
/// (it keyed object × robot and merged a kettle's lid and spout into one row).
#[test]
fn the_engine_agreement_keeps_an_objects_two_parts_apart() {
    let dir = tempfile::tempdir().unwrap();
    let entries = "[[objects]]\nname = \"kettle\"\npart = \"lid\"\n[[objects]]\nname = \"kettle\"\npart = \"spout\"\n";
    let path = mug_scenario(dir.path(), "oracle", entries, "");
    let out = dir.path().join("run");
    let status = common::partgrasp()
        .arg("run")
        .arg(&path)
        .args([
            "--engine",
            "both",
            "--quiet",
            "--thumbnails",
            "none",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let report = Report::load(&out.join("report.json")).unwrap();
    let agreement = report.agreement.expect("a both-engine run agrees or not");
    let rows: Vec<(String, usize)> = agreement
        .objects
        .iter()
        .map(|o| (agreement.name(o), o.pairs))
        .collect();
    assert_eq!(
        rows,
        [
            ("kettle lid".to_string(), 1),
            ("kettle spout".to_string(), 1)
        ]
    );
}
