//! Bad input gets a clear error naming the file and the field, never a panic.

mod common;

use std::path::Path;

use partgrasp::model::robot::Robot;
use partgrasp::model::scene::ObjectSpec;
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::segment::Prompt;
use partgrasp::Error;

/// Lays out a copy of the assets a scenario needs, under `dir`.
fn assets(dir: &Path) {
    let root = common::root();
    for (from, to) in [
        ("scenes/tabletop.toml", "scenes/tabletop.toml"),
        ("scenes/objects/mug.toml", "scenes/objects/mug.toml"),
        (
            "robots/franka_panda/robot.toml",
            "robots/franka_panda/robot.toml",
        ),
        (
            "robots/franka_panda/panda.urdf",
            "robots/franka_panda/panda.urdf",
        ),
    ] {
        let text = std::fs::read_to_string(root.join(from)).unwrap();
        common::write(dir, to, &text);
    }
}

const GOOD_SCENARIO: &str = r#"name = "t"
seed = 1
robots = ["franka_panda"]
placements = 1
[[objects]]
name = "mug"
part = "handle"
"#;

fn scenario_error(dir: &Path, text: &str) -> (String, Error) {
    let path = common::write(dir, "scenarios/t.toml", text);
    let err = Scenario::load(&path)
        .err()
        .expect("scenario must be rejected");
    (err.to_string(), err)
}

#[test]
fn well_formed_scenario_loads() {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    let path = common::write(dir.path(), "scenarios/t.toml", GOOD_SCENARIO);
    let s = Scenario::load(&path).unwrap();
    assert_eq!(
        s.specs.len(),
        2,
        "one object × two prompt forms × one placement"
    );
}

#[test]
fn scenario_with_wrong_type_names_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    let (msg, err) = scenario_error(
        dir.path(),
        &GOOD_SCENARIO.replace("placements = 1", "placements = \"many\""),
    );
    assert!(matches!(err, Error::Toml { .. }), "{err:?}");
    assert!(
        msg.contains("t.toml") && msg.contains("placements"),
        "{msg}"
    );
}

#[test]
fn scenario_with_missing_field_names_it() {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    let (msg, _) = scenario_error(dir.path(), &GOOD_SCENARIO.replace("seed = 1\n", ""));
    assert!(msg.contains("t.toml") && msg.contains("seed"), "{msg}");
}

#[test]
fn scenario_naming_unknown_object_or_part_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    let (msg, err) = scenario_error(
        dir.path(),
        &GOOD_SCENARIO.replace("name = \"mug\"", "name = \"teapot\""),
    );
    assert!(
        matches!(&err, Error::InvalidField { field, .. } if field == "objects[0].name"),
        "{err:?}"
    );
    assert!(msg.contains("teapot.toml"), "{msg}");
    let (msg, err) = scenario_error(
        dir.path(),
        &GOOD_SCENARIO.replace("part = \"handle\"", "part = \"spout\""),
    );
    assert!(
        matches!(&err, Error::InvalidField { field, .. } if field == "objects[0].part"),
        "{err:?}"
    );
    assert!(
        msg.contains("body") && msg.contains("spout"),
        "lists the real parts: {msg}"
    );
}

#[test]
fn scenario_with_zero_placements_or_unknown_robot_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    let (_, err) = scenario_error(
        dir.path(),
        &GOOD_SCENARIO.replace("placements = 1", "placements = 0"),
    );
    assert!(
        matches!(&err, Error::InvalidField { field, .. } if field == "placements"),
        "{err:?}"
    );
    let (_, err) = scenario_error(dir.path(), &GOOD_SCENARIO.replace("franka_panda", "kuka"));
    assert!(
        matches!(&err, Error::InvalidField { field, .. } if field == "robots[0]"),
        "{err:?}"
    );
}

/// Loads the Panda from a copy of its files in which `file` has `from` replaced by `to`; must fail.
fn robot_error(file: &str, from: &str, to: &str) -> Error {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    let path = format!("robots/franka_panda/{file}");
    let text = std::fs::read_to_string(dir.path().join(&path)).unwrap();
    assert!(text.contains(from), "{file} has no `{from}` to corrupt");
    common::write(dir.path(), &path, &text.replace(from, to));
    Robot::load(&dir.path().join("robots/franka_panda")).expect_err("robot must be rejected")
}

#[test]
fn urdf_that_is_not_xml_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    common::write(
        dir.path(),
        "robots/franka_panda/panda.urdf",
        "<robot name='x'><link name='a'>",
    );
    let err = Robot::load(&dir.path().join("robots/franka_panda")).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, Error::Urdf { .. }), "{err:?}");
    assert!(msg.contains("panda.urdf"), "{msg}");
}

#[test]
fn urdf_joint_with_missing_link_names_the_joint() {
    let err = robot_error(
        "panda.urdf",
        "<parent link=\"panda_link3\"/>",
        "<parent link=\"panda_link33\"/>",
    );
    match &err {
        Error::Urdf {
            element, message, ..
        } => {
            assert_eq!(element, "joint[@name=panda_joint4]");
            assert!(message.contains("panda_link33"), "{message}");
        }
        other => panic!("expected a URDF error, got {other:?}"),
    }
}

#[test]
fn urdf_with_inverted_limits_names_the_limit() {
    let err = robot_error(
        "panda.urdf",
        "lower=\"-1.7628\" upper=\"1.7628\"",
        "lower=\"1.7628\" upper=\"-1.7628\"",
    );
    assert!(
        matches!(&err, Error::Urdf { element, .. } if element == "joint[@name=panda_joint2]/limit"),
        "{err:?}"
    );
}

#[test]
fn robot_config_with_wrong_home_length_names_the_field() {
    let home = "home = [0.0, -0.7853981634, 0.0, -2.3561944902, 0.0, 1.5707963268, 0.7853981634]";
    let err = robot_error("robot.toml", home, "home = [0.0, 0.0]");
    assert!(
        matches!(&err, Error::InvalidField { field, .. } if field == "home"),
        "{err:?}"
    );
    assert!(err.to_string().contains("robot.toml"));
}

fn object_error(text: &str) -> Error {
    let dir = tempfile::tempdir().unwrap();
    let path = common::write(dir.path(), "thing.toml", text);
    ObjectSpec::load(&path).expect_err("object must be rejected")
}

const OBJECT_HEAD: &str = "name = \"thing\"\ncategory = \"thing\"\nfriction = 0.5\n";

#[test]
fn object_with_bad_shape_names_part_and_shape() {
    let err = object_error(&format!(
        "{OBJECT_HEAD}[[parts]]\nname = \"a\"\nmass = 0.1\nshapes = [{{ type = \"sphere\", radius = -0.01 }}]\n"
    ));
    assert!(
        matches!(&err, Error::InvalidField { field, .. } if field == "parts[0].shapes[0].radius"),
        "{err:?}"
    );
    assert!(err.to_string().contains("thing.toml"));
}

#[test]
fn object_with_unknown_shape_type_or_no_parts_is_rejected() {
    let err = object_error(&format!(
        "{OBJECT_HEAD}[[parts]]\nname = \"a\"\nmass = 0.1\nshapes = [{{ type = \"torus\" }}]\n"
    ));
    assert!(
        matches!(err, Error::Toml { .. }) && err.to_string().contains("torus"),
        "{err}"
    );
    let err = object_error(OBJECT_HEAD);
    assert!(err.to_string().contains("parts"), "{err}");
}

#[test]
fn object_part_needs_exactly_one_of_mass_or_density() {
    let err = object_error(&format!(
        "{OBJECT_HEAD}[[parts]]\nname = \"a\"\nmass = 0.1\ndensity = 500.0\nshapes = [{{ type = \"sphere\", radius = 0.01 }}]\n"
    ));
    assert!(
        matches!(&err, Error::InvalidField { field, .. } if field == "parts[0].mass"),
        "{err:?}"
    );
}

#[test]
fn mesh_with_out_of_range_index_is_rejected() {
    let err = object_error(&format!(
        "{OBJECT_HEAD}[[parts]]\nname = \"a\"\nmass = 0.1\nshapes = [{{ type = \"triangle_mesh\", vertices = [[0,0,0],[1,0,0],[0,1,0]], triangles = [[0,1,7]] }}]\n"
    ));
    assert!(
        matches!(&err, Error::InvalidField { field, expected, .. } if field == "parts[0].shapes[0]" && expected.contains("indexes past")),
        "{err:?}"
    );
}

#[test]
fn malformed_prompts_are_errors_not_empty_masks() {
    for p in ["", "   ", "of a mug", "handle of", "the"] {
        assert!(
            matches!(Prompt::parse(p), Err(Error::Prompt { .. })),
            "{p:?} should be rejected"
        );
    }
}

#[test]
fn oracle_masks_nothing_for_a_part_the_object_lacks_and_rejects_other_objects() {
    use partgrasp::stage::segment::{OracleSegmenter, PartSegmenter};
    use partgrasp::stage::sensor::{GroundTruth, PointCloud};
    let mug = common::object("mug");
    let truth = GroundTruth {
        part_of_point: vec![Some(0), Some(1)],
    };
    let cloud = PointCloud {
        points: vec![nalgebra::Point3::origin(); 2],
    };
    let oracle = OracleSegmenter::new(&mug, &truth);
    // An absent part's right answer (docs/scoring.md, "Absent parts"): an empty mask.
    let none = oracle
        .segment(&cloud, &Prompt::parse("spout").unwrap())
        .unwrap();
    assert_eq!(none.mask, vec![false, false]);
    let err = oracle
        .segment(&cloud, &Prompt::parse("handle of a kettle").unwrap())
        .unwrap_err();
    assert!(err.to_string().contains("kettle"), "{err}");
    let mask = oracle
        .segment(&cloud, &Prompt::parse("Grip of the coffee mug").unwrap())
        .unwrap();
    assert_eq!(
        mask.mask,
        vec![false, true],
        "synonyms resolve case-insensitively"
    );
}

#[test]
fn camera_mode_that_is_not_a_d415_mode_names_the_field() {
    let err = robot_error("robot.toml", "mode = [848, 480]", "mode = [800, 600]");
    assert!(
        matches!(&err, Error::InvalidField { field, expected, .. }
            if field == "camera.mode" && expected.contains("[848, 480]")),
        "{err:?}"
    );
    assert!(err.to_string().contains("robot.toml"));
}

#[test]
fn camera_projector_outside_the_baseline_is_rejected() {
    let err = robot_error(
        "robot.toml",
        "projector_offset = 0.0275",
        "projector_offset = 0.2",
    );
    assert!(
        matches!(&err, Error::InvalidField { field, .. } if field == "camera.projector_offset"),
        "{err:?}"
    );
}

#[test]
fn sensor_settings_out_of_range_name_the_field() {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    for (table, line, field) in [
        (
            "active_stereo",
            "paths = 6",
            "settings.sensor.active_stereo.paths",
        ),
        (
            "active_stereo",
            "p2 = 250",
            "settings.sensor.active_stereo.p2",
        ),
        (
            "analytic",
            "subpixel_sigma = -0.1",
            "settings.sensor.analytic.subpixel_sigma",
        ),
        (
            "analytic",
            "max_incidence_deg = 120.0",
            "settings.sensor.analytic.max_incidence_deg",
        ),
    ] {
        let text = format!("{GOOD_SCENARIO}\n[settings.sensor.{table}]\n{line}\n");
        let (msg, err) = scenario_error(dir.path(), &text);
        assert!(
            matches!(&err, Error::InvalidField { field: f, .. } if f == field),
            "{line}: {err:?}"
        );
        assert!(msg.contains("t.toml"), "{msg}");
    }
    // A misspelt option is a TOML error naming it, not silently ignored.
    let text = format!("{GOOD_SCENARIO}\n[settings.sensor.analytic]\nedge_widht = 2\n");
    let (msg, _) = scenario_error(dir.path(), &text);
    assert!(msg.contains("edge_widht"), "{msg}");
}

#[test]
fn scenario_threshold_outside_zero_to_one_names_it() {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    let text = format!("{GOOD_SCENARIO}\n[thresholds]\nmax_drop = 20\n");
    let (_, err) = scenario_error(dir.path(), &text);
    assert!(
        matches!(&err, Error::InvalidField { field, .. } if field == "thresholds.max_drop"),
        "{err:?}"
    );
}

#[test]
fn a_still_observation_of_an_unknown_object_names_the_known_ones() {
    let s = Scenario::load(&common::root().join("scenarios/smoke.toml")).unwrap();
    let e = s
        .observe_still(
            "franka_panda",
            "teacup",
            1,
            &partgrasp::stage::sensor::IdealDepthCamera::d415(848, 480),
        )
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("smoke.toml")
            && e.contains("`objects`")
            && e.contains("\"mug\"")
            && e.contains("`teacup`"),
        "{e}"
    );
}

/// Regression: `name = "../../x"` wrote the run outside `--runs`, and `name = ""` into `runs/<ts>`:
/// the name is a folder's, so it is refused unless it is one plain path component.
#[test]
fn scenario_names_that_are_not_one_plain_folder_name_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    for bad in ["../../x", "", "a/b", ".hidden", "with space"] {
        let (msg, err) = scenario_error(
            dir.path(),
            &GOOD_SCENARIO.replace("name = \"t\"", &format!("name = {bad:?}")),
        );
        assert!(
            matches!(&err, Error::InvalidField { field, .. } if field == "name"),
            "{bad:?}: {err:?}"
        );
        assert!(msg.contains("t.toml"), "{msg}");
    }
}

/// Regression: a scenario listing an object × part, a robot or a prompt form twice ran those episodes
/// twice under the same ids and counted them once.
#[test]
fn scenario_entries_listed_twice_are_refused_naming_the_second() {
    let dir = tempfile::tempdir().unwrap();
    assets(dir.path());
    let twice_object = format!("{GOOD_SCENARIO}[[objects]]\nname = \"mug\"\npart = \"handle\"\n");
    let twice_robot = GOOD_SCENARIO.replace(
        "robots = [\"franka_panda\"]",
        "robots = [\"franka_panda\", \"franka_panda\"]",
    );
    let twice_form = GOOD_SCENARIO.replace(
        "placements = 1",
        "placements = 1\nprompt_forms = [\"{part}\", \"{part}\"]",
    );
    for (text, field) in [
        (twice_object, "objects[1]"),
        (twice_robot, "robots[1]"),
        (twice_form, "prompt_forms[1]"),
    ] {
        let (msg, err) = scenario_error(dir.path(), &text);
        assert!(
            matches!(&err, Error::InvalidField { field: f, .. } if f == field),
            "{field}: {err:?}"
        );
        assert!(msg.contains("listed twice"), "{msg}");
    }
}

/// Settings built in code, not read from a file, are held to the same ranges when an episode starts:
/// a hold of 10⁹ s hung the run before.
#[test]
fn settings_built_in_code_are_checked_when_the_episodes_start() {
    let mut s =
        partgrasp::run::scenario::Scenario::load(&common::root().join("scenarios/smoke.toml"))
            .unwrap();
    s.settings.motion.hold = 1e9;
    let dir = tempfile::tempdir().unwrap();
    let e = s
        .run(&dir.path().join("episodes.jsonl"), |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("motion.hold") && e.contains("[0, 60]"), "{e}");
    let mut bad = partgrasp::episode::EpisodeSettings::default();
    bad.physics.dt = f64::NAN;
    let e = bad.check().unwrap_err().to_string();
    assert!(e.contains("physics.dt"), "{e}");
    assert!(partgrasp::episode::EpisodeSettings::default()
        .check()
        .is_ok());
}
