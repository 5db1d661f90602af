//! Bad inputs, as a hostile user would write them (issue 36): every case must end the run at load with a
//! clear error — exit status 1, the file and the field named, no panic, no abort, no hang, and never an
//! episode scored. Before the bounds, 60 of 154 such inputs panicked (`f32::clamp`), hung (`dt = 0`,
//! `tool_speed = 0`, `hold = 1e9`), exhausted memory (`placements = 1e12`, a glTF node cycle), overflowed
//! the stack (a mimic cycle), or gave *successful* grasps (`mass = inf`, `ixx="-1"`).
//!
//! `cargo test --test bad_inputs -- --nocapture` prints the table that docs/hardening.md carries.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// One bad input: in `file` (relative to the sandbox), replace `from` by `to` (or append `to` when
/// `from` is empty); the error must name the file and contain each of `expect`.
struct Case {
    category: &'static str,
    what: &'static str,
    file: &'static str,
    from: &'static str,
    to: &'static str,
    expect: &'static [&'static str],
    /// The object the scenario grasps (the mug unless a mesh case says otherwise).
    object: &'static str,
}

const fn case(
    category: &'static str,
    what: &'static str,
    file: &'static str,
    from: &'static str,
    to: &'static str,
    expect: &'static [&'static str],
) -> Case {
    Case {
        category,
        what,
        file,
        from,
        to,
        expect,
        object: "mug",
    }
}

const SCN: &str = "scenario.toml";
const MUG: &str = "objects/mug.toml";
const LAYOUT: &str = "tabletop.toml";
const ROBOT: &str = "robots/franka_panda/robot.toml";
const URDF: &str = "robots/franka_panda/panda.urdf";

#[rustfmt::skip]
const CASES: &[Case] = &[
    // scenario: its own fields
    case("scenario", "placements = 10¹²", SCN, "placements = 1", "placements = 1000000000000", &["`placements`"]),
    case("scenario", "placements = 0", SCN, "placements = 1", "placements = 0", &["`placements`"]),
    case("scenario", "seed = -1", SCN, "seed = 5", "seed = -1", &["`seed`"]),
    case("scenario", "thresholds.min_success = 2", SCN, "", "[thresholds]\nmin_success = 2.0\n", &["thresholds.min_success"]),
    case("scenario", "thresholds.max_fault_rate = nan", SCN, "", "[thresholds]\nmax_fault_rate = nan\n", &["thresholds.max_fault_rate"]),
    // scenario: settings
    case("settings", "physics.dt = nan", SCN, "", "[settings.physics]\ndt = nan\n", &["settings.physics.dt"]),
    case("settings", "physics.dt = 0", SCN, "", "[settings.physics]\ndt = 0.0\n", &["settings.physics.dt"]),
    case("settings", "physics.dt = 1", SCN, "", "[settings.physics]\ndt = 1.0\n", &["settings.physics.dt"]),
    case("settings", "physics.gravity = nan", SCN, "", "[settings.physics]\ngravity = nan\n", &["settings.physics.gravity"]),
    case("settings", "physics.gravity = -inf", SCN, "", "[settings.physics]\ngravity = -inf\n", &["settings.physics.gravity"]),
    case("settings", "physics.solver_iterations = 10⁸", SCN, "", "[settings.physics]\nsolver_iterations = 100000000\n", &["settings.physics.solver_iterations"]),
    case("settings", "physics.mujoco.iterations = 0", SCN, "", "[settings.physics.mujoco]\niterations = 0\n", &["settings.physics.mujoco.iterations"]),
    case("settings", "physics.mujoco.solimp[2] = nan", SCN, "", "[settings.physics.mujoco]\nsolimp = [0.95, 0.99, nan, 0.5, 2.0]\n", &["settings.physics.mujoco.solimp[2]"]),
    case("settings", "physics.robot_friction = -1", SCN, "", "[settings.physics]\nrobot_friction = -1.0\n", &["settings.physics.robot_friction"]),
    case("settings", "motion.hold = 10⁹", SCN, "", "[settings.motion]\nhold = 1e9\n", &["settings.motion.hold"]),
    case("settings", "motion.settle = -1", SCN, "", "[settings.motion]\nsettle = -1.0\n", &["settings.motion.settle"]),
    case("settings", "motion.close_time = 0", SCN, "", "[settings.motion]\nclose_time = 0.0\n", &["settings.motion.close_time"]),
    case("settings", "motion.waypoint_spacing = 0", SCN, "", "[settings.motion]\nwaypoint_spacing = 0.0\n", &["settings.motion.waypoint_spacing"]),
    case("settings", "cloud.voxel = 0", SCN, "", "[settings.cloud]\nvoxel = 0.0\n", &["settings.cloud.voxel"]),
    case("settings", "cloud.crop_radius = inf", SCN, "", "[settings.cloud]\ncrop_radius = inf\n", &["settings.cloud.crop_radius"]),
    case("settings", "grasp.samples = 10⁹", SCN, "", "[settings.grasp]\nsamples = 1000000000\n", &["settings.grasp.samples"]),
    case("settings", "grasp.friction = nan", SCN, "", "[settings.grasp]\nfriction = nan\n", &["settings.grasp.friction"]),
    case("settings", "grasp.approach_angles[1] = 100", SCN, "", "[settings.grasp]\napproach_angles = [0.0, 100.0]\n", &["settings.grasp.approach_angles[1]"]),
    case("settings", "dexterous.iterations = 10⁹", SCN, "", "[settings.dexterous]\niterations = 1000000000\n", &["settings.dexterous.iterations"]),
    case("settings", "dexterous.w_distance = -1", SCN, "", "[settings.dexterous]\nw_distance = -1.0\n", &["settings.dexterous.w_distance"]),
    case("settings", "dexterous.off_part_clearance above its margin", SCN, "", "[settings.dexterous]\noff_part_clearance = 0.01\n", &["settings.dexterous.off_part_clearance", "off_part_margin"]),
    case("settings", "score.min_rise = 0", SCN, "", "[settings.score]\nmin_rise = 0.0\n", &["settings.score.min_rise"]),
    case("settings", "invariants.grip_force_ratio[0] = nan", SCN, "", "[settings.invariants]\ngrip_force_ratio = [nan, 1.5]\n", &["settings.invariants.grip_force_ratio[0]"]),
    case("settings", "sensor.analytic.max_incidence_deg = 200", SCN, "", "[settings.sensor.analytic]\nmax_incidence_deg = 200.0\n", &["settings.sensor.analytic.max_incidence_deg"]),
    case("settings", "sensor.active_stereo.dot_density = nan", SCN, "", "[settings.sensor.active_stereo]\ndot_density = nan\n", &["settings.sensor.active_stereo.dot_density"]),
    case("settings", "remote_segmenter.timeout_s = inf", SCN, "", "[settings.remote_segmenter]\ntimeout_s = inf\n", &["settings.remote_segmenter.timeout_s"]),
    case("settings", "remote_segmenter.retries = 10⁹", SCN, "", "[settings.remote_segmenter]\nretries = 1000000000\n", &["settings.remote_segmenter.retries"]),
    case("settings", "remote_grasp.retries = -1", SCN, "", "[settings.remote_grasp]\nretries = -1\n", &["settings.remote_grasp.retries"]),
    case("settings", "corruption.shift[0] = nan", SCN, "", "[settings.corruption]\nshift = [nan]\n", &["settings.corruption.shift[0]"]),
    case("settings", "corruption.dropout[1] = 2", SCN, "", "[settings.corruption]\ndropout = [0.5, 2.0]\n", &["settings.corruption.dropout[1]"]),
    case("settings", "an unknown numeric key", SCN, "", "[settings.physics]\nwarp_factor = 9.0\n", &["warp_factor"]),
    // object files
    case("object", "part friction = -5", MUG, "mass = 0.3\n", "mass = 0.3\nfriction = -5.0\n", &["parts[0].friction"]),
    case("object", "part mass = inf", MUG, "mass = 0.3", "mass = inf", &["parts[0].mass"]),
    case("object", "part mass = nan", MUG, "mass = 0.3", "mass = nan", &["parts[0].mass"]),
    case("object", "part mass = 0", MUG, "mass = 0.3", "mass = 0.0", &["parts[0].mass"]),
    case("object", "part mass = -1", MUG, "mass = 0.3", "mass = -1.0", &["parts[0].mass"]),
    case("object", "object friction = nan", MUG, "friction = 0.6", "friction = nan", &["`friction`"]),
    case("object", "albedo = 2", MUG, "albedo = 0.5", "albedo = 2.0", &["`albedo`"]),
    case("object", "rest_rpy = [nan, 0, 0]", MUG, "rest_rpy = [0.0, 0.0, 0.0]", "rest_rpy = [nan, 0.0, 0.0]", &["rest_rpy[0]"]),
    case("object", "cylinder radius = nan", MUG, "radius = 0.041\nhalf_height", "radius = nan\nhalf_height", &["parts[0].shapes[0].radius"]),
    case("object", "cylinder half_height = -0.01", MUG, "half_height = 0.0475", "half_height = -0.01", &["parts[0].shapes[0].half_height"]),
    case("object", "shape pose xyz NaN", MUG, "xyz = [-0.034, 0.0, 0.0475]", "xyz = [nan, 0.0, 0.0475]", &["parts[0].shapes[0].pose.xyz[0]"]),
    case("object", "tube point 1e300", MUG, "[0.034, 0.0, 0.0779]", "[1e300, 0.0, 0.0779]", &["parts[1].shapes[0].points[1][0]"]),
    case("object", "a 3-point convex hull", MUG, "[[parts.shapes]]\ntype = \"tube\"", "[[parts.shapes]]\ntype = \"convex_hull\"\npoints = [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]]\n\n[[parts.shapes]]\ntype = \"tube\"", &["parts[1].shapes[0]", "4"]),
    // imported meshes
    Case { object: "blob", ..case("mesh", "OBJ vertex `v nan nan nan`", "objects/blob.obj", "v 0.02 0.02 0.02", "v nan nan nan", &["blob.obj", "not finite"]) },
    Case { object: "blob", ..case("mesh", "mesh.scale = 0", "objects/blob.toml", "scale = 1.0", "scale = 0.0", &["mesh.scale"]) },
    Case { object: "bar", ..case("mesh", "STL vertex `nan`", "objects/bar.stl", "vertex -0.05 -0.01 0", "vertex nan -0.01 0", &["bar.stl", "finite"]) },
    Case { object: "bar", ..case("mesh", "region x = [0.1, 0.001]", "objects/bar.toml", "x = [0.001, 0.1]", "x = [0.1, 0.001]", &["parts[0].region.x"]) },
    Case { object: "bar", ..case("mesh", "a region holding no triangle", "objects/bar.toml", "x = [0.001, 0.1]", "x = [0.5, 0.6]", &["parts[0].region", "centroid"]) },
    Case { object: "bar", ..case("mesh", "mesh.package not pinned", "objects/bar.toml", "mesh = { file", "mesh = { package = \"MyoSuite>=2\", file", &["mesh.package", "pinned"]) },
    Case { object: "rod", ..case("mesh", "part mesh pose xyz = 50 m", "objects/rod.toml", "xyz = [0.05, 0.0, 0.0]", "xyz = [50.0, 0.0, 0.0]", &["parts[0].meshes[0].pose.xyz[0]"]) },
    Case { object: "rod", ..case("mesh", "part mesh scale = -1", "objects/rod.toml", "file = \"rod.stl\", pose", "file = \"rod.stl\", scale = -1.0, pose", &["parts[0].meshes[0].scale"]) },
    Case { object: "rod", ..case("mesh", "part mesh file missing", "objects/rod.toml", "file = \"rod.stl\", pose", "file = \"nope.stl\", pose", &["parts[0].meshes[0].file", "nope.stl"]) },
    Case { object: "rod", ..case("mesh", "part mesh package not pinned", "objects/rod.toml", "file = \"rod.stl\", pose", "package = \"metaworld>=3\", file = \"rod.stl\", pose", &["parts[0].meshes[0].package", "pinned"]) },
    case("object", "a region on an object without a mesh", MUG, "name = \"handle\"\n", "name = \"handle\"\nregion = { x = [0.0, 0.1] }\n", &["parts[1].region", "mesh"]),
    Case { object: "tree", ..case("mesh", "glTF node cycle", "objects/tree.gltf", "\"children\": [1]}, {\"mesh\": 0", "\"children\": [1]}, {\"children\": [0], \"mesh\": 0", &["tree.gltf", "reached twice"]) },
    // layout
    case("layout", "table top_height = nan", LAYOUT, "top_height = 0.75", "top_height = nan", &["table.top_height"]),
    case("layout", "table friction = -1", LAYOUT, "friction = 0.5", "friction = -1.0", &["table.friction"]),
    case("layout", "workspace jitter = inf", LAYOUT, "jitter = 0.05", "jitter = inf", &["workspace.jitter"]),
    case("layout", "table size = 0", LAYOUT, "size = [1.2, 1.2, 0.04]", "size = [1.2, 0.0, 0.04]", &["table.size[1]"]),
    // robot.toml
    case("robot", "control.max_joint_speed = 0", ROBOT, "max_joint_speed = 0.8", "max_joint_speed = 0.0", &["control.max_joint_speed"]),
    case("robot", "control.max_joint_speed = nan", ROBOT, "max_joint_speed = 0.8", "max_joint_speed = nan", &["control.max_joint_speed"]),
    case("robot", "control.tool_speed = 0", ROBOT, "tool_speed = 0.08", "tool_speed = 0.0", &["control.tool_speed"]),
    case("robot", "control.arm_stiffness = -1", ROBOT, "arm_stiffness = 2.0e4", "arm_stiffness = -1.0", &["control.arm_stiffness"]),
    case("robot", "observe.distance = nan", ROBOT, "distance = 0.55", "distance = nan", &["observe.distance"]),
    case("robot", "observe.tilt = inf", ROBOT, "tilt = 0.35", "tilt = inf", &["observe.tilt"]),
    case("robot", "camera.baseline = 0", ROBOT, "baseline = 0.055", "baseline = 0.0", &["camera.baseline"]),
    case("robot", "camera.mode = [0, 0]", ROBOT, "mode = [848, 480]", "mode = [0, 0]", &["camera.mode[0]"]),
    case("robot", "camera.depth_unit = nan", ROBOT, "depth_unit = 0.001", "depth_unit = nan", &["camera.depth_unit"]),
    case("robot", "gripper.max_force = nan", ROBOT, "max_force = 70.0", "max_force = nan", &["gripper.max_force"]),
    case("robot", "home[0] = nan", ROBOT, "home = [0.0,", "home = [nan,", &["home[0]"]),
    case("robot", "tcp.xyz = [0, 0, inf]", ROBOT, "xyz = [0.0, 0.0, 0.1034]", "xyz = [0.0, 0.0, inf]", &["tcp.xyz[2]"]),
    // URDF
    case("urdf", "<mass value=\"NaN\"/>", URDF, "<mass value=\"0.629769\"/>", "<mass value=\"NaN\"/>", &["panda.urdf", "link[@name=panda_link0]/inertial/mass"]),
    case("urdf", "<mass value=\"-1\"/>", URDF, "<mass value=\"0.629769\"/>", "<mass value=\"-1\"/>", &["panda.urdf", "inertial/mass"]),
    case("urdf", "ixx=\"-1\"", URDF, "ixx=\"0.00315\"", "ixx=\"-1\"", &["panda.urdf", "link[@name=panda_link0]/inertial/inertia"]),
    case("urdf", "inertia violating the triangle inequality", URDF, "ixx=\"0.00315\" iyy=\"0.00388\" izz=\"0.004285\"", "ixx=\"0.001\" iyy=\"0.001\" izz=\"0.01\"", &["panda.urdf", "inertial/inertia"]),
    case("urdf", "joint origin xyz NaN", URDF, "<origin xyz=\"0 0 0.333\" rpy=\"0 0 0\"/>", "<origin xyz=\"0 0 NaN\" rpy=\"0 0 0\"/>", &["panda.urdf", "joint[@name=panda_joint1]/origin"]),
    case("urdf", "joint axis NaN", URDF, "<axis xyz=\"0 0 1\"/><limit lower=\"-2.8973\" upper=\"2.8973\" effort=\"87\"", "<axis xyz=\"0 NaN 1\"/><limit lower=\"-2.8973\" upper=\"2.8973\" effort=\"87\"", &["panda.urdf", "joint[@name=panda_joint1]/axis"]),
    case("urdf", "limit effort = -1", URDF, "effort=\"87\" velocity=\"2.175\"/></joint>\n  <link name=\"panda_link1\">", "effort=\"-1\" velocity=\"2.175\"/></joint>\n  <link name=\"panda_link1\">", &["panda.urdf", "joint[@name=panda_joint1]/limit"]),
    case("urdf", "limit upper = inf", URDF, "upper=\"2.8973\" effort=\"87\" velocity=\"2.175\"/></joint>\n  <link name=\"panda_link1\">", "upper=\"inf\" effort=\"87\" velocity=\"2.175\"/></joint>\n  <link name=\"panda_link1\">", &["panda.urdf", "joint[@name=panda_joint1]/limit"]),
    case("urdf", "a mimic cycle", URDF, "effort=\"70\" velocity=\"0.2\"/></joint>", "effort=\"70\" velocity=\"0.2\"/><mimic joint=\"panda_finger_joint2\"/></joint>", &["panda.urdf", "mimic", "cycle"]),
    case("urdf", "mimic multiplier NaN", URDF, "<mimic joint=\"panda_finger_joint1\"/>", "<mimic joint=\"panda_finger_joint1\" multiplier=\"NaN\"/>", &["panda.urdf", "joint[@name=panda_finger_joint2]/mimic"]),
];

/// The sandbox: the layout, the mug, a mesh object of each format and the Franka, copied so each case
/// edits its own copy.
fn sandbox(dir: &Path, object: &str) -> PathBuf {
    let root = common::root();
    let copy = |from: &str, to: &str| {
        let to = dir.join(to);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(root.join(from), to).unwrap();
    };
    copy("scenes/tabletop.toml", LAYOUT);
    copy("scenes/objects/mug.toml", MUG);
    copy("robots/franka_panda/robot.toml", ROBOT);
    copy("robots/franka_panda/panda.urdf", URDF);
    write_mesh_objects(&dir.join("objects"));
    let part = if object == "mug" { "handle" } else { "body" };
    common::write(
        dir,
        SCN,
        &format!(
            "name = \"bad\"\nseed = 5\nlayout = \"tabletop.toml\"\nobjects_dir = \"objects\"\n\
             robots_dir = \"robots\"\nrobots = [\"franka_panda\"]\nsegmenter = \"oracle\"\n\
             placements = 1\n\n[[objects]]\nname = \"{object}\"\npart = \"{part}\"\n"
        ),
    )
}

/// `blob` (an OBJ cube, group `body`), `tree` (a glTF triangle fan in two nodes, the second the
/// first's child, with its buffer in `tree.bin`) and `bar` (an ASCII STL of two boxes, one mesh the
/// part `head`'s region cuts in two).
fn write_mesh_objects(dir: &Path) {
    let stl = common::boxes_ascii_stl(
        "bar",
        &[
            ([-0.05, -0.01, 0.0], [0.0, 0.01, 0.02]),
            ([0.002, -0.02, 0.0], [0.03, 0.02, 0.03]),
        ],
    );
    std::fs::write(dir.join("bar.stl"), stl).unwrap();
    // `rod`: one box STL that both parts place, the handle's copy 50 mm along x.
    let rod = common::boxes_ascii_stl("rod", &[([-0.02, -0.01, 0.0], [0.02, 0.01, 0.02])]);
    std::fs::write(dir.join("rod.stl"), rod).unwrap();
    std::fs::write(
        dir.join("rod.toml"),
        "name = \"rod\"\ncategory = \"rod\"\nfriction = 0.6\n\n\
         [[parts]]\nname = \"head\"\nmass = 0.05\n\
         meshes = [{ file = \"rod.stl\", pose = { xyz = [0.05, 0.0, 0.0] } }]\n\n\
         [[parts]]\nname = \"body\"\nmass = 0.05\nmeshes = [{ file = \"rod.stl\" }]\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("bar.toml"),
        "name = \"bar\"\ncategory = \"bar\"\nfriction = 0.6\nmesh = { file = \"bar.stl\" }\n\n\
         [[parts]]\nname = \"head\"\nmass = 0.05\nregion = { x = [0.001, 0.1] }\n\n\
         [[parts]]\nname = \"body\"\nmass = 0.05\nmesh_groups = [\"bar\"]\n",
    )
    .unwrap();
    let obj = common::hexahedron_obj(
        "o body",
        [
            (-0.02, -0.02, 0.0),
            (0.02, -0.02, 0.0),
            (0.02, 0.02, 0.0),
            (-0.02, 0.02, 0.0),
            (-0.02, -0.02, 0.04),
            (0.02, -0.02, 0.04),
            (0.02, 0.02, 0.02),
            (-0.02, 0.02, 0.04),
        ],
    );
    std::fs::write(dir.join("blob.obj"), obj).unwrap();
    let object = |name: &str, file: &str| {
        format!(
            "name = \"{name}\"\ncategory = \"box\"\nfriction = 0.6\nmesh = {{ file = \"{file}\", scale = 1.0 }}\n\n\
             [[parts]]\nname = \"body\"\nmass = 0.1\n"
        )
    };
    std::fs::write(dir.join("blob.toml"), object("blob", "blob.obj")).unwrap();
    // A tetrahedron's four faces, three floats per vertex.
    let verts: [[f32; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [0.04, 0.0, 0.0],
        [0.0, 0.04, 0.0],
        [0.0, 0.0, 0.04],
    ];
    let idx: [u16; 12] = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3];
    let mut bin: Vec<u8> = verts
        .iter()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join("tree.bin"), &bin).unwrap();
    let gltf = format!(
        "{{\"asset\": {{\"version\": \"2.0\"}}, \"scene\": 0, \"scenes\": [{{\"nodes\": [0]}}],\n\
         \"nodes\": [{{\"name\": \"top\", \"children\": [1]}}, {{\"mesh\": 0, \"name\": \"body\"}}],\n\
         \"meshes\": [{{\"primitives\": [{{\"attributes\": {{\"POSITION\": 0}}, \"indices\": 1}}]}}],\n\
         \"buffers\": [{{\"uri\": \"tree.bin\", \"byteLength\": {}}}],\n\
         \"bufferViews\": [{{\"buffer\": 0, \"byteOffset\": 0, \"byteLength\": 48}}, {{\"buffer\": 0, \"byteOffset\": 48, \"byteLength\": 24}}],\n\
         \"accessors\": [{{\"bufferView\": 0, \"componentType\": 5126, \"count\": 4, \"type\": \"VEC3\", \"min\": [0, 0, 0], \"max\": [0.04, 0.04, 0.04]}},\n\
         {{\"bufferView\": 1, \"componentType\": 5123, \"count\": 12, \"type\": \"SCALAR\"}}]}}\n",
        bin.len()
    );
    std::fs::write(dir.join("tree.gltf"), gltf).unwrap();
    std::fs::write(dir.join("tree.toml"), object("tree", "tree.gltf")).unwrap();
}

/// What became of one case.
enum Outcome {
    /// Exit 1 with an error naming the file and the field.
    Refused(String),
    Wrong(String),
}

fn run_case(c: &Case) -> Outcome {
    let dir = tempfile::tempdir().unwrap();
    let scenario = sandbox(dir.path(), c.object);
    let path = dir.path().join(c.file);
    let text = std::fs::read_to_string(&path).unwrap();
    let edited = if c.from.is_empty() {
        format!("{text}\n{}", c.to)
    } else {
        assert!(
            text.contains(c.from),
            "{}: `{}` not in {}",
            c.what,
            c.from,
            c.file
        );
        text.replacen(c.from, c.to, 1)
    };
    std::fs::write(&path, edited).unwrap();
    let mut child = common::partgrasp()
        .args(["run", "--quiet", "--out"])
        .arg(dir.path().join("run"))
        .arg(&scenario)
        .env("RUST_BACKTRACE", "0")
        .env("PARTGRASP_CACHE_DIR", dir.path().join("cache"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            return Outcome::Wrong("hung (killed after 120 s)".into());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let file_name = Path::new(c.file).file_name().unwrap().to_string_lossy();
    let first_line = stderr.lines().next().unwrap_or_default().to_string();
    match out.status.code() {
        Some(1) if stderr.contains(&*file_name) && c.expect.iter().all(|e| stderr.contains(e)) => {
            Outcome::Refused(first_line)
        }
        Some(0) => Outcome::Wrong("accepted: the run went ahead".into()),
        Some(101) => Outcome::Wrong(format!("panicked: {stderr}")),
        None => Outcome::Wrong(format!("killed by a signal: {stderr}")),
        Some(code) => Outcome::Wrong(format!(
            "exit {code}, error without the file or field: {stderr}"
        )),
    }
}

#[test]
fn every_bad_input_is_refused_at_load_naming_the_file_and_the_field() {
    // The sandbox itself is good: the unedited scenario of each object runs.
    for object in ["mug", "blob", "tree", "bar", "rod"] {
        let dir = tempfile::tempdir().unwrap();
        let scenario = sandbox(dir.path(), object);
        let out = common::partgrasp()
            .args(["run", "--quiet", "--out"])
            .arg(dir.path().join("run"))
            .arg(&scenario)
            .env("PARTGRASP_CACHE_DIR", dir.path().join("cache"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{object}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let mut wrong = Vec::new();
    println!("| input | case | error (first line) |\n|---|---|---|");
    for c in CASES {
        match run_case(c) {
            Outcome::Refused(line) => {
                let line = line.replace('|', "\\|");
                let shown = line.split("/tmp/").last().map_or(line.clone(), |rest| {
                    rest.split_once('/')
                        .map_or(rest.to_string(), |(_, tail)| tail.to_string())
                });
                println!(
                    "| {} | {} | {} |",
                    c.category,
                    c.what.replace('|', "\\|"),
                    shown
                );
            }
            Outcome::Wrong(why) => wrong.push(format!("{} / {}: {why}", c.category, c.what)),
        }
    }
    assert!(
        wrong.is_empty(),
        "{} of {} cases:\n{}",
        wrong.len(),
        CASES.len(),
        wrong.join("\n")
    );
}
