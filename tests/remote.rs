//! Remote segmenters: the Rust client against the Python reference server (`scripts/segmenter_server.py`,
//! needs python3 + numpy: `#[ignore]`d, run by `.ci/run`), and, without Python, a server that is down
//! and the episodes that meet it.

mod common;

use nalgebra::Point3;
use partgrasp::base::error::Error;
use partgrasp::run::scenario::Scenario;
use partgrasp::stage::score::FailureReason;
use partgrasp::stage::segment::remote::{RemoteFault, RemoteSegmenter, RemoteSettings};
use partgrasp::stage::segment::{PartSegmenter, Prompt};
use partgrasp::stage::sensor::PointCloud;

/// The reference server with its example `predict`, on a free port; killed on drop.
fn server(extra: &[&str]) -> common::PythonServer {
    common::python_server("segmenter_server.py", extra)
}

fn settings(url: &str) -> RemoteSettings {
    RemoteSettings {
        url: url.to_string(),
        timeout_s: 5.0,
        retries: 1,
        backoff_s: 0.05,
        threshold: 0.5,
    }
}

fn cloud() -> PointCloud {
    PointCloud {
        points: (0..50)
            .map(|i| Point3::new(0.5 + i as f64 * 1e-3, 0.0, 0.76 + (i % 10) as f64 * 0.01))
            .collect(),
    }
}

fn fault(e: Error) -> RemoteFault {
    match e {
        Error::RemoteSegmenter { fault, .. } => fault,
        other => panic!("not a remote segmenter error: {other}"),
    }
}

#[test]
#[ignore = "needs python3 with numpy (.ci/run installs it)"]
fn conformance_rust_client_against_the_python_reference_server() {
    let s = server(&[]);
    let seg = RemoteSegmenter::new(settings(&s.url));
    let c = cloud();
    let scores = seg
        .scores(&c, &["handle of a mug", "body"])
        .expect("the example server answers");
    assert_eq!(scores.len(), 2);
    // The example predict: 1 above the cloud's median height, else 0.
    let mut z: Vec<f64> = c.points.iter().map(|p| p.z).collect();
    z.sort_by(f64::total_cmp);
    let median = (z[24] + z[25]) / 2.0;
    for (p, s) in c.points.iter().zip(&scores[0]) {
        assert_eq!(
            *s,
            if (p.z as f32) > median as f32 {
                1.0
            } else {
                0.0
            },
            "at z = {}",
            p.z
        );
    }
    let mask = seg
        .segment(&c, &Prompt::parse("handle of a mug").unwrap())
        .unwrap();
    assert_eq!(mask.mask.len(), 50);
    assert_eq!(mask.count(), scores[0].iter().filter(|&&s| s > 0.5).count());
    // An empty cloud is a valid request.
    assert_eq!(
        seg.scores(&PointCloud::default(), &["handle"]).unwrap(),
        vec![Vec::<f64>::new()]
    );
}

#[test]
#[ignore = "needs python3 with numpy (.ci/run installs it)"]
fn a_slow_or_garbage_answer_is_a_classified_error() {
    let cases: [(&[&str], RemoteFault); 5] = [
        (
            &["--misbehave", "wrong-count"],
            RemoteFault::WrongPointCount,
        ),
        (&["--misbehave", "out-of-range"], RemoteFault::InvalidScores),
        (&["--misbehave", "nan"], RemoteFault::MalformedResponse),
        (&["--misbehave", "not-json"], RemoteFault::MalformedResponse),
        (&["--misbehave", "error"], RemoteFault::HttpStatus),
    ];
    for (args, want) in cases {
        let s = server(args);
        let e = RemoteSegmenter::new(settings(&s.url))
            .scores(&cloud(), &["handle"])
            .unwrap_err();
        assert_eq!(fault(e), want, "{args:?}");
    }
    let s = server(&["--delay", "3"]);
    let mut slow = settings(&s.url);
    slow.timeout_s = 0.5;
    slow.retries = 0;
    let t = std::time::Instant::now();
    let e = RemoteSegmenter::new(slow)
        .scores(&cloud(), &["handle"])
        .unwrap_err();
    assert_eq!(fault(e), RemoteFault::Timeout);
    assert!(t.elapsed().as_secs_f64() < 2.5, "the timeout held");
}

/// A port nothing listens on.
fn dead_url() -> String {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    drop(l);
    format!("http://127.0.0.1:{port}")
}

#[test]
fn a_server_that_is_down_is_connection_refused_after_the_retries() {
    let mut s = settings(&dead_url());
    s.retries = 2;
    let t = std::time::Instant::now();
    let e = RemoteSegmenter::new(s)
        .scores(&cloud(), &["handle"])
        .unwrap_err();
    let text = e.to_string();
    assert_eq!(fault(e), RemoteFault::ConnectionRefused);
    assert!(text.contains("after 3 attempt(s)"), "{text}");
    // Back-off 0.05 s then 0.1 s.
    assert!(t.elapsed().as_secs_f64() >= 0.15);
}

/// A one-robot scenario with `segmenter = "remote"`: `objects` and `remote` (the
/// `[settings.remote_segmenter]` body) are TOML lines.
fn remote_scenario(dir: &std::path::Path, objects: &[&str], remote: &str) -> std::path::PathBuf {
    let root = common::root();
    let objects: String = objects
        .iter()
        .map(|o| format!("[[objects]]\nname = \"{o}\"\npart = \"handle\"\n"))
        .collect();
    common::write(
        dir,
        "remote.toml",
        &format!(
            "name = \"remote\"\nseed = 3\nlayout = \"{root}/scenes/tabletop.toml\"\n\
             objects_dir = \"{root}/scenes/objects\"\nrobots_dir = \"{root}/robots\"\n\
             robots = [\"franka_panda\"]\nsegmenter = \"remote\"\nplacements = 1\n\
             prompt_forms = [\"{{part}}\"]\n{objects}[settings.remote_segmenter]\n{remote}",
            root = root.display(),
        ),
    )
}

#[test]
fn episodes_meeting_a_dead_server_are_segmenter_faults_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = remote_scenario(
        dir.path(),
        &["mug", "hammer"],
        &format!("url = \"{}\"\nretries = 0\ntimeout_s = 2.0\n", dead_url()),
    );
    let s = Scenario::load(&scenario).unwrap();
    let records = s.run(&dir.path().join("episodes.jsonl"), |_| {}).unwrap();
    assert_eq!(records.len(), 2, "every episode ran and was recorded");
    for r in &records {
        assert_eq!(
            r.failure,
            Some(FailureReason::SegmenterFault),
            "{}",
            r.episode_id
        );
        let detail = r.failure_detail.as_deref().unwrap_or_default();
        assert!(detail.contains("connection_refused"), "{detail}");
        assert!(r.cloud_points > 0, "perception ran before the segmenter");
    }
}

#[test]
fn a_remote_url_that_is_not_http_names_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = remote_scenario(dir.path(), &["mug"], "url = \"localhost:8765\"\n");
    let e = Scenario::load(&scenario)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("settings.remote_segmenter.url"), "{e}");
}
