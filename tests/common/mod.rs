//! Shared helpers for integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use partgrasp::episode::RobotRig;
use partgrasp::model::robot::Robot;
use partgrasp::model::scene::{Layout, ObjectSpec};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn layout() -> Layout {
    Layout::load(&root().join("scenes/tabletop.toml")).expect("layout loads")
}

pub fn object(name: &str) -> ObjectSpec {
    ObjectSpec::load(&root().join("scenes/objects").join(format!("{name}.toml")))
        .expect("object loads")
}

pub fn panda_rig(layout: &Layout) -> RobotRig {
    RobotRig::new(
        Robot::load(&root().join("robots/franka_panda")).expect("panda loads"),
        layout,
    )
    .expect("rig")
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).unwrap();
    }
    std::fs::write(&p, text).unwrap();
    p
}

/// The `partgrasp` binary of this build, run from the repository root.
pub fn partgrasp() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_partgrasp"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// The 20 reference objects of the library, in catalog order.
pub fn library_objects() -> Vec<ObjectSpec> {
    partgrasp::model::scene::library::catalog()
        .map(|(name, ..)| object(name))
        .collect()
}

/// Every validation scene is among `checks` and every check passes (the table is printed).
pub fn assert_every_validation_scene_passes(checks: &[partgrasp::tools::validate_physics::Check]) {
    print!("{}", partgrasp::tools::validate_physics::table(checks));
    let scenes: std::collections::BTreeSet<&str> = checks.iter().map(|c| c.scene).collect();
    for scene in [
        "incline",
        "friction hold",
        "contact stiffness",
        "rest",
        "drop",
        "joint tracking",
    ] {
        assert!(scenes.contains(scene), "scene {scene} missing");
    }
    let failed: Vec<_> = checks.iter().filter(|c| !c.pass).collect();
    assert!(failed.is_empty(), "failed checks: {failed:#?}");
}

/// `partgrasp mjcf smoke --episode <episode>` into `dir`; the written file's path.
pub fn write_mjcf(dir: &Path, episode: &str) -> PathBuf {
    let out = dir.join("scene.xml");
    let run = partgrasp()
        .args([
            "mjcf",
            "scenarios/smoke.toml",
            "--episode",
            episode,
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    out
}

/// Every record of a run directory's `episodes.jsonl` by episode id, without the timings (`*_ms`),
/// which no two runs share: what "the same records" means between runs.
pub fn records_without_timings(
    dir: &Path,
) -> std::collections::BTreeMap<String, serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("episodes.jsonl")).unwrap();
    text.lines()
        .map(|line| {
            let mut r: serde_json::Value = serde_json::from_str(line).unwrap();
            let map = r.as_object_mut().unwrap();
            map.retain(|k, _| !k.ends_with("_ms"));
            (map["episode_id"].as_str().unwrap().to_string(), r)
        })
        .collect()
}

/// A GLB container (glTF 2.0 binary): the JSON chunk and the BIN chunk, each padded to 4 bytes.
pub fn glb(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let mut json = json.to_vec();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend((total as u32).to_le_bytes());
    glb.extend((json.len() as u32).to_le_bytes());
    glb.extend(0x4E4F_534Au32.to_le_bytes());
    glb.extend(&json);
    glb.extend((bin.len() as u32).to_le_bytes());
    glb.extend(0x004E_4942u32.to_le_bytes());
    glb.extend(&bin);
    glb
}

/// `partgrasp serve-segmenter --listen 127.0.0.1:0` with `extra` arguments and `env`: the child and the
/// `host:port` it printed. Its stderr keeps being drained so it never blocks on a full pipe.
pub fn serve_segmenter(extra: &[&str], env: &[(&str, &str)]) -> (std::process::Child, String) {
    let mut args = vec!["serve-segmenter"];
    args.extend_from_slice(extra);
    serve(&args, env)
}

/// `partgrasp <args> --listen 127.0.0.1:0` (a serve command): the child and the `host:port` it printed.
pub fn serve(args: &[&str], env: &[(&str, &str)]) -> (std::process::Child, String) {
    use std::io::BufRead;
    let mut cmd = partgrasp();
    cmd.args(args)
        .args(["--listen", "127.0.0.1:0"])
        .stderr(std::process::Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().expect("partgrasp runs");
    let mut stderr = std::io::BufReader::new(child.stderr.take().expect("stderr"));
    let mut addr = None;
    for _ in 0..10 {
        let mut line = String::new();
        if stderr.read_line(&mut line).expect("stderr reads") == 0 {
            break;
        }
        if let Some(rest) = line.split("http://").nth(1) {
            addr = rest.split('/').next().map(str::to_string);
            break;
        }
    }
    std::thread::spawn(move || std::io::copy(&mut stderr, &mut std::io::sink()));
    (child, addr.expect("the server prints its address"))
}

/// An OBJ group of a hexahedron: `corners` are the bottom four counter-clockwise seen from above, then
/// the top four above them; faces wound outward.
pub fn hexahedron_obj(group_line: &str, corners: [(f64, f64, f64); 8]) -> String {
    let mut obj = format!("{group_line}\n");
    for (x, y, z) in corners {
        obj += &format!("v {x} {y} {z}\n");
    }
    for f in HEXAHEDRON_FACES {
        obj += &format!("f {} {} {}\n", f[0], f[1], f[2]);
    }
    obj
}

/// An ASCII STL of axis-aligned boxes (`(min, max)` corners), outward faces: STL has no groups, so
/// it imports as one group named after the file.
pub fn boxes_ascii_stl(name: &str, boxes: &[([f64; 3], [f64; 3])]) -> String {
    let mut stl = format!("solid {name}\n");
    for (lo, hi) in boxes {
        let c = |i: usize| {
            let (x, y) = [
                (lo[0], lo[1]),
                (hi[0], lo[1]),
                (hi[0], hi[1]),
                (lo[0], hi[1]),
            ][i % 4];
            [x, y, if i < 4 { lo[2] } else { hi[2] }]
        };
        for f in HEXAHEDRON_FACES {
            stl += "facet normal 0 0 0\nouter loop\n";
            for k in f {
                let [x, y, z] = c(k - 1);
                stl += &format!("vertex {x} {y} {z}\n");
            }
            stl += "endloop\nendfacet\n";
        }
    }
    stl + &format!("endsolid {name}\n")
}

/// The hexahedron's 12 triangles (1-based corners: the bottom four, then the top four).
const HEXAHEDRON_FACES: [[usize; 3]; 12] = [
    [1, 3, 2],
    [1, 4, 3],
    [5, 6, 7],
    [5, 7, 8],
    [1, 2, 6],
    [1, 6, 5],
    [2, 3, 7],
    [2, 7, 6],
    [3, 4, 8],
    [3, 8, 7],
    [4, 1, 5],
    [4, 5, 8],
];

/// A reference server of `scripts/` (`segmenter_server.py`, `grasp_server.py`) with its example model
/// on a free port, killed on drop.
#[allow(dead_code)] // each test file uses only some of the helpers
pub struct PythonServer {
    child: std::process::Child,
    pub url: String,
}

impl Drop for PythonServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `python3 scripts/<script> --example --port 0 <extra>`, with the URL it printed first.
#[allow(dead_code)]
pub fn python_server(script: &str, extra: &[&str]) -> PythonServer {
    use std::io::BufRead;
    let mut child = std::process::Command::new("python3")
        .arg(root().join("scripts").join(script))
        .args(["--example", "--port", "0"])
        .args(extra)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("python3 runs");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("the server prints its address");
    let url = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("unexpected first line {line:?} (is numpy installed?)"))
        .to_string();
    PythonServer { child, url }
}

/// The axis-aligned box (object frame) around posed shapes: a part's `shapes` (what the engines get)
/// or its `surface` (what the camera sees).
pub fn shapes_aabb(
    shapes: &[(partgrasp::base::math::Iso, parry3d::shape::SharedShape)],
) -> (nalgebra::Vector3<f32>, nalgebra::Vector3<f32>) {
    shapes.iter().fold(
        (
            nalgebra::Vector3::repeat(f32::MAX),
            nalgebra::Vector3::repeat(f32::MIN),
        ),
        |(lo, hi), (iso, s)| {
            let b = s.compute_aabb(&partgrasp::base::math::to_pose(iso));
            (lo.inf(&b.mins.into()), hi.sup(&b.maxs.into()))
        },
    )
}
