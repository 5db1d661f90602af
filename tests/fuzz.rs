//! Property-based fuzzing of every parser (issue 36): scenario, object, layout and robot TOML, URDF,
//! OBJ, glTF/GLB, `episodes.jsonl`, `manifest.json`, and both sides of the segmenter protocol. Each
//! target takes a valid input, mutates it (a number swapped for NaN, ∞, 10³⁰⁰, a negative, a huge
//! integer or a string; bytes deleted, inserted or duplicated) and must return `Ok` or an error that
//! names its file — never panic, abort or hang.
//!
//! `PARTGRASP_FUZZ_CASES` sets the cases per target (256 by default; `.ci/run` runs the default, and
//! the long run is `PARTGRASP_FUZZ_CASES=100000 cargo test --release --test fuzz`, docs/hardening.md).

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence};

fn config() -> Config {
    let cases = std::env::var("PARTGRASP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256);
    Config {
        cases,
        // Each crash found becomes a named regression test instead of a file beside the sources.
        failure_persistence: Some(Box::new(FileFailurePersistence::Off)),
        ..Config::default()
    }
}

/// What a mutation puts in place of a number.
const NASTY: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "0.0",
    "1e300",
    "-1e300",
    "1e-300",
    "18446744073709551616",
    "-9223372036854775808",
    "9999999999",
    "\"x\"",
    "[]",
    "{}",
    "NaN",
    "Infinity",
    "1e39",
];

#[derive(Debug, Clone)]
enum Op {
    /// The `k`-th number in the text (mod the count) becomes `NASTY[w]` or `v`.
    Number { k: usize, w: usize, v: f64 },
    /// `len` bytes at `at` (mod the length) removed.
    Delete { at: usize, len: usize },
    /// Bytes inserted at `at`.
    Insert { at: usize, bytes: Vec<u8> },
    /// The line at `at` repeated.
    Duplicate { at: usize },
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => (any::<usize>(), 0..NASTY.len() + 1, any::<f64>()).prop_map(|(k, w, v)| Op::Number { k, w, v }),
        1 => (any::<usize>(), 1usize..16).prop_map(|(at, len)| Op::Delete { at, len }),
        1 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..8)).prop_map(|(at, bytes)| Op::Insert { at, bytes }),
        1 => any::<usize>().prop_map(|at| Op::Duplicate { at }),
    ]
}

/// Byte ranges of the numbers in `text` (a digit run with its sign, dot and exponent).
fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        if text[i].is_ascii_digit() {
            let start = if i > 0 && text[i - 1] == b'-' {
                i - 1
            } else {
                i
            };
            while i < text.len()
                && (text[i].is_ascii_alphanumeric() || matches!(text[i], b'.' | b'-' | b'+'))
            {
                i += 1;
            }
            out.push((start, i));
        } else {
            i += 1;
        }
    }
    out
}

fn apply(seed: &[u8], ops: &[Op]) -> Vec<u8> {
    let mut t = seed.to_vec();
    for op in ops {
        let n = t.len().max(1);
        match op {
            Op::Number { k, w, v } => {
                let spans = numbers(&t);
                if spans.is_empty() {
                    continue;
                }
                let (a, b) = spans[k % spans.len()];
                let with = NASTY.get(*w).map_or(format!("{v:e}"), |s| s.to_string());
                t.splice(a..b, with.into_bytes());
            }
            Op::Delete { at, len } => {
                let a = at % n;
                let b = (a + len).min(t.len());
                t.drain(a.min(t.len())..b);
            }
            Op::Insert { at, bytes } => {
                let a = (at % n).min(t.len());
                t.splice(a..a, bytes.iter().copied());
            }
            Op::Duplicate { at } => {
                let a = (at % n).min(t.len());
                let start = t[..a]
                    .iter()
                    .rposition(|&c| c == b'\n')
                    .map_or(0, |p| p + 1);
                let end = t[a..]
                    .iter()
                    .position(|&c| c == b'\n')
                    .map_or(t.len(), |p| a + p + 1);
                let line = t[start..end].to_vec();
                t.splice(end..end, line);
            }
        }
    }
    t
}

fn mutations() -> impl Strategy<Value = Vec<Op>> {
    prop::collection::vec(op(), 1..6)
}

fn text(seed: &[u8], ops: &[Op]) -> String {
    String::from_utf8_lossy(&apply(seed, ops)).into_owned()
}

fn read(rel: &str) -> Vec<u8> {
    std::fs::read(common::root().join(rel)).unwrap()
}

/// An error from a file parser names the file.
fn names(path: &Path, e: &partgrasp::base::error::Error) -> bool {
    e.to_string()
        .contains(&*path.file_name().unwrap().to_string_lossy())
}

static SEEDS: OnceLock<Seeds> = OnceLock::new();

struct Seeds {
    scenarios: Vec<Vec<u8>>,
    objects: Vec<Vec<u8>>,
    layout: Vec<u8>,
    robots: Vec<Vec<u8>>,
    urdfs: Vec<Vec<u8>>,
    episodes: Vec<u8>,
    manifest: Vec<u8>,
}

fn seeds() -> &'static Seeds {
    SEEDS.get_or_init(|| Seeds {
        scenarios: vec![
            // smoke, with settings of each kind for the mutations to reach
            [
                read("scenarios/smoke.toml"),
                b"\n[settings.physics]\ndt = 0.002\ngravity = 9.81\nsolver_iterations = 12\n\
                  [settings.physics.mujoco]\nsolimp = [0.95, 0.99, 0.001, 0.5, 2.0]\n\
                  [settings.motion]\nhold = 2.0\nsettle = 0.5\n\
                  [settings.grasp]\napproach_angles = [0.0, 0.35]\nsamples = 300\n\
                  [settings.invariants]\ngrip_force_ratio = [0.7, 1.5]\n\
                  [thresholds]\nmin_success = 0.8\n"
                    .to_vec(),
            ]
            .concat(),
            read("scenarios/grasp20.toml"),
        ],
        objects: [
            "scenes/objects/mug.toml",
            "scenes/objects/kettle.toml",
            "scenes/objects/scissors.toml",
        ]
        .map(read)
        .to_vec(),
        layout: read("scenes/tabletop.toml"),
        robots: [
            "robots/franka_panda/robot.toml",
            "robots/ur5e_shadow/robot.toml",
        ]
        .map(read)
        .to_vec(),
        urdfs: [
            "robots/franka_panda/panda.urdf",
            "robots/ur5e_shadow/ur5e.urdf",
        ]
        .map(read)
        .to_vec(),
        episodes: read("tests/data/one_episode.jsonl"),
        manifest: read("tests/data/manifest.json"),
    })
}

/// An OBJ cube in two groups.
const OBJ: &str =
    "o body\nv 0 0 0\nv 0.04 0 0\nv 0.04 0.04 0\nv 0 0.04 0\nv 0 0 0.04\nv 0.04 0 0.04\n\
v 0.04 0.04 0.04\nv 0 0.04 0.04\nf 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\no handle\n\
f 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

/// A GLB holding a tetrahedron in a child node.
fn glb() -> Vec<u8> {
    let verts: [f32; 12] = [
        0.0, 0.0, 0.0, 0.04, 0.0, 0.0, 0.0, 0.04, 0.0, 0.0, 0.0, 0.04,
    ];
    let idx: [u16; 12] = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3];
    let mut bin: Vec<u8> = verts.iter().flat_map(|v| v.to_le_bytes()).collect();
    bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
    let json = format!(
        "{{\"asset\":{{\"version\":\"2.0\"}},\"scene\":0,\"scenes\":[{{\"nodes\":[0]}}],\
         \"nodes\":[{{\"name\":\"top\",\"children\":[1]}},{{\"mesh\":0,\"name\":\"body\"}}],\
         \"meshes\":[{{\"primitives\":[{{\"attributes\":{{\"POSITION\":0}},\"indices\":1}}]}}],\
         \"buffers\":[{{\"byteLength\":{}}}],\
         \"bufferViews\":[{{\"buffer\":0,\"byteOffset\":0,\"byteLength\":48}},{{\"buffer\":0,\"byteOffset\":48,\"byteLength\":24}}],\
         \"accessors\":[{{\"bufferView\":0,\"componentType\":5126,\"count\":4,\"type\":\"VEC3\",\"min\":[0,0,0],\"max\":[0.04,0.04,0.04]}},\
         {{\"bufferView\":1,\"componentType\":5123,\"count\":12,\"type\":\"SCALAR\"}}]}}",
        bin.len()
    )
    .into_bytes();
    common::glb(&json, &bin)
}

/// A binary STL of a tetrahedron: an 80-byte header, the triangle count, and per triangle a normal,
/// three corners and a 2-byte attribute.
fn binary_stl() -> Vec<u8> {
    let v = [
        [0.0f32, 0.0, 0.0],
        [0.04, 0.0, 0.0],
        [0.0, 0.04, 0.0],
        [0.0, 0.0, 0.04],
    ];
    let faces = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let mut b = vec![0u8; 80];
    b.extend((faces.len() as u32).to_le_bytes());
    for f in faces {
        b.extend([0.0f32; 3].iter().flat_map(|c| c.to_le_bytes()));
        b.extend(f.iter().flat_map(|&i| v[i]).flat_map(|c| c.to_le_bytes()));
        b.extend(0u16.to_le_bytes());
    }
    b
}

fn dir() -> PathBuf {
    common::root().join("scenes/objects")
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn scenario_toml(which in 0usize..2, ops in mutations()) {
        let path = common::root().join("scenarios/fuzz.toml");
        if let Err(e) = partgrasp::run::scenario::check_text(&text(&seeds().scenarios[which], &ops), &path) {
            prop_assert!(names(&path, &e), "{e}");
        }
    }

    #[test]
    fn object_toml(which in 0usize..3, ops in mutations()) {
        let path = dir().join("fuzz.toml");
        if let Err(e) = partgrasp::model::scene::ObjectSpec::from_toml(&text(&seeds().objects[which], &ops), &path) {
            prop_assert!(names(&path, &e), "{e}");
        }
    }

    #[test]
    fn layout_toml(ops in mutations()) {
        let path = common::root().join("scenes/fuzz.toml");
        if let Err(e) = partgrasp::model::scene::Layout::from_toml(&text(&seeds().layout, &ops), &path) {
            prop_assert!(names(&path, &e), "{e}");
        }
    }

    #[test]
    fn robot_toml(which in 0usize..2, ops in mutations()) {
        let path = common::root().join("robots/fuzz/robot.toml");
        if let Err(e) = partgrasp::model::robot::check_robot_toml(&text(&seeds().robots[which], &ops), &path) {
            prop_assert!(names(&path, &e), "{e}");
        }
    }

    #[test]
    fn urdf(which in 0usize..2, ops in mutations()) {
        let path = common::root().join("robots/fuzz/fuzz.urdf");
        if let Err(e) = partgrasp::model::robot::RobotModel::from_urdf_str(&text(&seeds().urdfs[which], &ops), &path) {
            prop_assert!(names(&path, &e), "{e}");
        }
    }

    #[test]
    fn obj(ops in mutations()) {
        let path = dir().join("fuzz.obj");
        if let Err(e) = partgrasp::model::scene::mesh::parse_mesh(&apply(OBJ.as_bytes(), &ops), &path) {
            prop_assert!(names(&path, &e), "{e}");
        }
    }

    #[test]
    fn stl_ascii(ops in mutations()) {
        let path = dir().join("fuzz.stl");
        let seed = common::boxes_ascii_stl("fuzz", &[([0.0, 0.0, 0.0], [0.04, 0.02, 0.01])]);
        if let Err(e) = partgrasp::model::scene::mesh::parse_mesh(&apply(seed.as_bytes(), &ops), &path) {
            prop_assert!(names(&path, &e), "{e}");
        }
    }

    #[test]
    fn stl_binary(ops in mutations()) {
        let path = dir().join("fuzz.stl");
        if let Err(e) = partgrasp::model::scene::mesh::parse_mesh(&apply(&binary_stl(), &ops), &path) {
            prop_assert!(names(&path, &e), "{e}");
        }
    }

    #[test]
    fn glb_bytes(ops in mutations()) {
        let path = dir().join("fuzz.glb");
        if let Err(e) = partgrasp::model::scene::mesh::parse_mesh(&apply(&glb(), &ops), &path) {
            prop_assert!(names(&path, &e), "{e}");
        }
    }

    #[test]
    fn episodes_jsonl(ops in mutations()) {
        let path = Path::new("runs/fuzz/episodes.jsonl");
        if let Err(e) = partgrasp::output::report::parse_episodes(path, &text(&seeds().episodes, &ops)) {
            prop_assert!(names(path, &e), "{e}");
        }
    }

    #[test]
    fn manifest_json(ops in mutations()) {
        let path = Path::new("runs/fuzz/manifest.json");
        if let Err(e) = partgrasp::run::manifest::Manifest::from_json(&text(&seeds().manifest, &ops), path) {
            prop_assert!(names(path, &e), "{e}");
        }
    }

    #[test]
    fn segmenter_answer(points in 0usize..8, prompts in 1usize..3, ops in mutations()) {
        let answer = format!(
            "{{\"scores\": [{}]}}",
            vec![format!("[{}]", vec!["0.25"; points].join(", ")); prompts].join(", ")
        );
        // Any answer is scores of the right shape in [0, 1] or a classified fault.
        if let Ok(s) = partgrasp::stage::segment::remote::parse_answer(&text(answer.as_bytes(), &ops), points, prompts) {
            prop_assert_eq!(s.len(), prompts);
            prop_assert!(s.iter().all(|p| p.len() == points && p.iter().all(|v| (0.0..=1.0).contains(v))));
        }
    }

    #[test]
    fn segmenter_request(ops in mutations(), path_kind in 0usize..3) {
        use partgrasp::stage::segment::remote::{serve_one_limited, ServeLimits};
        static SEG: OnceLock<partgrasp::stage::segment::unipart::NativeSegmenter> = OnceLock::new();
        let seg = SEG.get_or_init(|| {
            partgrasp::stage::segment::unipart::NativeSegmenter::load_installed_only(
                &common::root().join("models/unipart-small"),
            )
            .unwrap()
        });
        let body = "{\"points\": [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]], \"prompts\": [\"handle\"]}";
        let limits = ServeLimits { max_body_bytes: 4096, max_points: 64 };
        let (method, route) = [("POST", "/v1/segment"), ("GET", "/v1/health"), ("PUT", "/x")][path_kind];
        let (status, answer) = serve_one_limited(seg, method, route, &mut &apply(body.as_bytes(), &ops)[..], &limits);
        // Every answer is JSON with a known status: a server never panics or answers garbage.
        prop_assert!([200, 400, 404, 413, 422, 500].contains(&status), "{status}");
        prop_assert!(serde_json::from_str::<serde_json::Value>(&answer).is_ok(), "{answer}");
    }
}

#[test]
fn the_mutator_reaches_the_numbers_of_its_seeds() {
    // The fuzzer only finds what it can reach: every seed has numbers to swap.
    let s = seeds();
    for t in s
        .scenarios
        .iter()
        .chain(&s.objects)
        .chain(&s.robots)
        .chain(&s.urdfs)
    {
        assert!(
            numbers(t).len() > 5,
            "{}",
            String::from_utf8_lossy(&t[..200])
        );
    }
    let out = apply(b"dt = 0.002\n", &[Op::Number { k: 0, w: 0, v: 0.0 }]);
    assert_eq!(out, b"dt = nan\n");
}

/// Found by `glb_bytes`: the index accessor's componentType 5123 (u16) became 5126 (float); the gltf
/// crate's index reader then hit `unreachable!()` and the run panicked.
#[test]
fn a_glb_with_float_indices_is_refused_not_a_panic() {
    let good = glb();
    let text = String::from_utf8_lossy(&good).into_owned();
    let at = text.find("\"componentType\":5123").unwrap() + "\"componentType\":".len();
    let mut bad = good.clone();
    bad[at..at + 4].copy_from_slice(b"5126");
    let e = partgrasp::model::scene::mesh::parse_mesh(&bad, &dir().join("float.glb")).unwrap_err();
    assert!(e.to_string().contains("indices must be unsigned"), "{e}");
    assert!(partgrasp::model::scene::mesh::parse_mesh(&good, &dir().join("good.glb")).is_ok());
}

/// Found by `glb_bytes` in a fresh-clone .ci/run: a GLB header whose length field is under 12 made the
/// gltf crate's `from_slice` underflow (`header.length - 12`, binary.rs:252) and the run panicked.
#[test]
fn a_glb_whose_header_length_is_under_twelve_is_refused_not_a_panic() {
    let mut bad = glb();
    bad[8..12].copy_from_slice(&3u32.to_le_bytes());
    let e = partgrasp::model::scene::mesh::parse_mesh(&bad, &dir().join("short.glb")).unwrap_err();
    assert!(e.to_string().contains("length of 3 bytes"), "{e}");
    let e = partgrasp::model::scene::mesh::parse_mesh(b"glTF\x02\0\0\0", &dir().join("cut.glb"))
        .unwrap_err();
    assert!(e.to_string().contains("12 bytes"), "{e}");
}

/// The test GLB with the last byte of the first `needle` in its JSON chunk replaced by `byte`: one
/// byte for one, so the GLB's chunk lengths stay right.
fn glb_with_last_byte_of(needle: &str, byte: u8) -> Vec<u8> {
    let mut bytes = glb();
    let text = String::from_utf8_lossy(&bytes).into_owned();
    let at = text.find(needle).unwrap() + needle.len() - 1;
    bytes[at] = byte;
    bytes
}

/// Found by `glb_bytes` in a fresh-clone .ci/run: a POSITION accessor of count 0 underflowed `count - 1`
/// inside the gltf crate's reader (accessor/util.rs:384).
#[test]
fn a_glb_with_an_empty_position_accessor_is_refused_not_a_panic() {
    // The POSITION accessor's `"count":4` → `"count":0`.
    let bad = glb_with_last_byte_of("\"count\":4", b'0');
    let e = partgrasp::model::scene::mesh::parse_mesh(&bad, &dir().join("empty.glb")).unwrap_err();
    assert!(e.to_string().contains("holds no elements"), "{e}");
}

/// Found by `glb_bytes`: the POSITION accessor index became a string, leaving `accessors` empty as the
/// validator saw it; gltf-json 1.4.1 indexed `accessors[0]` and the run panicked.
#[test]
fn a_glb_whose_position_accessor_is_missing_is_refused_not_a_panic() {
    // `"accessors":[` → `"accessorz":[`.
    let bad = glb_with_last_byte_of("\"accessors", b'z');
    let e = partgrasp::model::scene::mesh::parse_mesh(&bad, &dir().join("noacc.glb")).unwrap_err();
    assert!(e.to_string().contains("accessor"), "{e}");
}

#[test]
fn the_stl_seeds_parse_as_one_group_each() {
    let mesh = partgrasp::model::scene::mesh::parse_mesh;
    assert_eq!(mesh(&binary_stl(), &dir().join("t.stl")).unwrap(), (1, 4));
    let ascii = common::boxes_ascii_stl("t", &[([0.0, 0.0, 0.0], [0.04, 0.02, 0.01])]);
    assert_eq!(
        mesh(ascii.as_bytes(), &dir().join("t.stl")).unwrap(),
        (1, 8)
    );
}
