//! Remote grasp generators (issue 40): the grasp protocol's conformance, checked against
//! `partgrasp serve-grasps` and the Python reference server (`scripts/grasp_server.py`, needs numpy:
//! `#[ignore]`d, run by `.ci/run`); a run with `--grasp remote` against `serve-grasps` gives the records
//! the built-in generators give; a server that is down is a run error, never a grasp verdict.

mod common;

use std::process::Child;

use partgrasp::base::error::RemoteFault;
use partgrasp::episode::gripper_description;
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::grasp::remote::{parse_answer, Pass, WireRequest};
use partgrasp::stage::grasp::{GraspRequest, View};
use partgrasp::stage::sensor::{DepthSensor, IdealDepthCamera};

struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn serve_grasps() -> (Server, String) {
    let (child, addr) = common::serve(&["serve-grasps", "scenarios/grasp20.toml"], &[]);
    (Server(child), format!("http://{addr}"))
}

fn post(url: &str, path: &str, body: &str) -> (u16, String) {
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .build()
        .into();
    let mut resp = agent
        .post(&format!("{url}{path}"))
        .header("content-type", "application/json")
        .send(body)
        .unwrap();
    let status = resp.status().as_u16();
    (status, resp.body_mut().read_to_string().unwrap())
}

/// What a robot would send for grasp20's mug seen from `robot`'s observation pose, with its depth.
fn mug_request(
    robot: &str,
) -> (
    WireRequest,
    partgrasp::stage::grasp::remote::GripperDescription,
) {
    let scenario = Scenario::load(&common::root().join("scenarios/grasp20-quick.toml")).unwrap();
    let mut scenario = scenario;
    if robot != "franka_panda" {
        scenario = Scenario::load(&common::root().join("scenarios/shadow-quick.toml")).unwrap();
    }
    let camera = IdealDepthCamera::d415(848, 480);
    let (cloud, truth, world_from_camera) =
        scenario.observe_still(robot, "mug", 1, &camera).unwrap();
    let rig = &scenario.rigs[robot];
    let links = rig.robot.world_link_poses(&rig.observe_q);
    let geometry = partgrasp::stage::sensor::SceneGeometry::new(
        &partgrasp::model::scene::Scene::place(&scenario.layout, &scenario.objects["mug"], 1),
        &partgrasp::model::scene::Scene::place(&scenario.layout, &scenario.objects["mug"], 1)
            .world_from_object,
        &rig.robot,
        &links,
    );
    let (frame, _) = camera.capture(&geometry, &world_from_camera, 0);
    let mask = partgrasp::stage::segment::PartMask {
        mask: truth.part_of_point.iter().map(|p| *p == Some(1)).collect(),
    };
    let request = GraspRequest {
        view: Some(View {
            frame: &frame,
            world_from_camera,
        }),
        ..GraspRequest::seen_from(&cloud, &mask, &world_from_camera, 0.75, 7)
    };
    let gripper = gripper_description(rig);
    (
        WireRequest::new(&request, robot, &gripper, Pass::First),
        gripper,
    )
}

/// The protocol as docs/grasp-protocol.md states it, against the server at `url`.
fn conformance(url: &str) {
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .build()
        .into();
    let mut health = agent.get(&format!("{url}/v1/health")).call().unwrap();
    assert_eq!(health.status().as_u16(), 200);
    let health: serde_json::Value =
        serde_json::from_str(&health.body_mut().read_to_string().unwrap()).unwrap();
    assert_eq!(
        (health["status"].as_str(), health["protocol"].as_u64()),
        (Some("ok"), Some(1))
    );

    let (request, gripper) = mug_request("franka_panda");
    let (status, body) = post(url, "/v1/grasps", &serde_json::to_string(&request).unwrap());
    assert_eq!(status, 200, "{body}");
    let (name, grasps) = parse_answer(&body, &gripper).expect("a valid answer");
    assert!(!name.is_empty());
    assert!(!grasps.is_empty(), "a grasp on a mug's handle");
    for g in &grasps {
        // The approach (TCP z) points down into the table's half-space, not up and away.
        let approach = g.world_from_tcp.rotation * nalgebra::Vector3::z();
        assert!(approach.z < 0.5, "{approach:?}");
        assert!(g.world_from_tcp.translation.vector.z > 0.75 - 0.01);
    }
    assert!(
        grasps.windows(2).all(|w| w[0].score >= w[1].score),
        "best first"
    );

    let (status, _) = post(url, "/v1/grasps", "{not json");
    assert_eq!(status, 400);
    let mut short = request.clone();
    short.mask.pop();
    let (status, body) = post(url, "/v1/grasps", &serde_json::to_string(&short).unwrap());
    assert_eq!(status, 400, "{body}");
    let mut future = request.clone();
    future.version = 2;
    let (status, body) = post(url, "/v1/grasps", &serde_json::to_string(&future).unwrap());
    assert_eq!(status, 422, "{body}");
    let (status, _) = post(url, "/v1/segment", "{}");
    assert_eq!(status, 404);
}

#[test]
fn conformance_of_serve_grasps() {
    let (_server, url) = serve_grasps();
    conformance(&url);
    // The built-in dexterous generator answers a hand's request with hand grasps.
    let (request, gripper) = mug_request("ur5e_shadow");
    let (status, body) = post(
        &url,
        "/v1/grasps",
        &serde_json::to_string(&request).unwrap(),
    );
    assert_eq!(status, 200, "{body}");
    let (name, grasps) = parse_answer(&body, &gripper).unwrap();
    assert_eq!(name, "dexterous");
    assert!(grasps.iter().all(|g| g.hand.is_some()));
}

#[test]
#[ignore = "needs python3 with numpy (.ci/run installs it)"]
fn conformance_of_the_python_reference_server() {
    let server = common::python_server("grasp_server.py", &[]);
    conformance(&server.url);
}

fn run(scenario: &str, out: &std::path::Path, extra: &[&str]) {
    let status = common::partgrasp()
        .args(["run", scenario, "--quiet", "--thumbnails", "none", "--out"])
        .arg(out)
        .args(extra)
        .status()
        .unwrap();
    assert!(status.success(), "{scenario} {extra:?}");
}

/// The same episodes through the protocol: every record the built-in generators give, bit for bit
/// (timings aside, and the `grasp` field that says where the grasps came from), on both robots.
#[test]
fn a_remote_run_against_serve_grasps_gives_the_built_in_records() {
    let (_server, url) = serve_grasps();
    let dir = tempfile::tempdir().unwrap();
    for scenario in [
        "scenarios/grasp20-quick.toml",
        "scenarios/shadow-quick.toml",
    ] {
        // The shipped file, with its grasps from the server and its paths made absolute.
        let root = common::root();
        let text = std::fs::read_to_string(root.join(scenario))
            .unwrap()
            .replace(
                "placements = 1\n",
                &format!(
                    "placements = 1\ngrasp = \"remote\"\nlayout = \"{0}/scenes/tabletop.toml\"\n\
                 objects_dir = \"{0}/scenes/objects\"\nrobots_dir = \"{0}/robots\"\n\
                 [settings.remote_grasp]\nurl = \"{url}\"\n",
                    root.display()
                ),
            );
        let remote_file = common::write(dir.path(), "remote.toml", &text);
        let builtin = dir.path().join("builtin");
        let remote = dir.path().join("remote");
        let _ = std::fs::remove_dir_all(&builtin);
        let _ = std::fs::remove_dir_all(&remote);
        run(scenario, &builtin, &[]);
        run(remote_file.to_str().unwrap(), &remote, &[]);
        let a = common::records_without_timings(&builtin);
        let mut b = common::records_without_timings(&remote);
        assert_eq!(a.len(), 20);
        for r in b.values_mut() {
            let map = r.as_object_mut().unwrap();
            assert_eq!(map.remove("grasp"), Some("remote".into()));
        }
        assert_eq!(a, b, "{scenario}");
    }
}

#[test]
fn a_grasp_server_that_is_down_is_a_run_error_not_a_verdict() {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let dead = format!("http://127.0.0.1:{}", l.local_addr().unwrap().port());
    drop(l);
    let dir = tempfile::tempdir().unwrap();
    let root = common::root();
    let scenario = common::write(
        dir.path(),
        "dead.toml",
        &format!(
            "name = \"dead\"\nseed = 3\nlayout = \"{root}/scenes/tabletop.toml\"\n\
             objects_dir = \"{root}/scenes/objects\"\nrobots_dir = \"{root}/robots\"\n\
             robots = [\"franka_panda\"]\nsegmenter = \"oracle\"\ngrasp = \"remote\"\nplacements = 1\n\
             prompt_forms = [\"{{part}}\"]\n[[objects]]\nname = \"mug\"\npart = \"handle\"\n\
             [settings.remote_grasp]\nurl = \"{dead}\"\nretries = 1\nbackoff_s = 0.01\n",
            root = root.display(),
        ),
    );
    let out = dir.path().join("run");
    let output = common::partgrasp()
        .args(["run"])
        .arg(&scenario)
        .args(["--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("remote grasp generator")
            && stderr.contains(RemoteFault::ConnectionRefused.as_str())
            && stderr.contains("after 2 attempt(s)"),
        "{stderr}"
    );
    let episodes = std::fs::read_to_string(out.join("episodes.jsonl")).unwrap_or_default();
    assert!(
        episodes.trim().is_empty(),
        "no episode was scored: {episodes}"
    );
}
