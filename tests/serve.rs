//! `partgrasp serve-segmenter` on loopback under hostile clients (issue 36): a huge announced body, a
//! body over the limit that never says its length, slow bodies and slow headers, 200 concurrent
//! clients — the server keeps answering `/v1/health` within 100 ms, its memory stays bounded, and no
//! single request takes it down. Bounded in count and time (about 20 s).

mod common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::process::Child;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The server on a free port; killed on drop.
struct Server {
    child: Child,
    addr: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Server {
    fn start(extra: &[&str], env: &[(&str, &str)]) -> Server {
        let (child, addr) = common::serve_segmenter(extra, env);
        Server { child, addr }
    }

    fn alive(&mut self) -> bool {
        self.child.try_wait().expect("wait works").is_none()
    }

    /// Peak resident memory of the server (VmHWM), MiB.
    fn peak_rss_mib(&self) -> f64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id()))
            .expect("/proc readable");
        let kb: f64 = status
            .lines()
            .find_map(|l| l.strip_prefix("VmHWM:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .expect("VmHWM");
        kb / 1024.0
    }

    fn connect(&self) -> TcpStream {
        connect(&self.addr)
    }
}

fn connect(addr: &str) -> TcpStream {
    let s = TcpStream::connect(addr).expect("connects");
    s.set_read_timeout(Some(Duration::from_secs(60))).ok();
    s
}

/// Status code and body of the answer on `s` (read to the end: every request here says close).
fn read_answer(mut s: TcpStream) -> (u16, String) {
    let mut text = String::new();
    let _ = s.read_to_string(&mut text);
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = text.split("\r\n\r\n").nth(1).unwrap_or("").to_string();
    (status, body)
}

fn request(addr: &str, head: &str, body: &[u8]) -> (u16, String) {
    let mut s = connect(addr);
    let _ = s.write_all(head.as_bytes());
    let _ = s.write_all(body);
    read_answer(s)
}

fn post(addr: &str, body: &str) -> (u16, String) {
    let head = format!(
        "POST /v1/segment HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    request(addr, &head, body.as_bytes())
}

/// One health check: status and how long it took, connect to last byte.
fn health(addr: &str) -> (u16, Duration) {
    let t = Instant::now();
    let (status, _) = request(
        addr,
        "GET /v1/health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
        b"",
    );
    (status, t.elapsed())
}

/// A cloud of `n` points on a 2 cm-pitch grid and the stored prompt "handle".
fn cloud_body(n: usize) -> String {
    let points: Vec<String> = (0..n)
        .map(|i| {
            format!(
                "[{:.3},{:.3},{:.3}]",
                (i % 10) as f64 * 0.02,
                ((i / 10) % 10) as f64 * 0.02,
                (i / 100) as f64 * 0.02
            )
        })
        .collect();
    format!(
        "{{\"points\":[{}],\"prompts\":[\"handle\"]}}",
        points.join(",")
    )
}

#[test]
fn a_huge_content_length_is_answered_413_unread_and_the_server_stays_up() {
    // tiny_http allocated the announced rest of a body when it dropped a request: this aborted the
    // process with "memory allocation of 999999999998 bytes failed".
    let mut server = Server::start(&[], &[]);
    let (status, body) = request(
        &server.addr,
        "POST /v1/segment HTTP/1.1\r\nHost: x\r\nContent-Length: 1000000000000\r\n\r\n",
        b"{\"po",
    );
    assert_eq!(status, 413, "{body}");
    assert!(body.contains("--max-body-mb"), "{body}");
    assert_eq!(health(&server.addr).0, 200);
    assert!(server.alive());
    assert!(
        server.peak_rss_mib() < 1024.0,
        "{} MiB",
        server.peak_rss_mib()
    );
}

#[test]
fn a_chunked_body_over_the_limit_is_cut_at_the_limit() {
    let mut server = Server::start(&["--max-body-mb", "4"], &[]);
    let before = server.peak_rss_mib();
    let mut s = server.connect();
    s.write_all(
        b"POST /v1/segment HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n",
    )
    .expect("writes");
    let chunk = vec![b' '; 1 << 20];
    // 64 MiB offered, 4 allowed; the server answers (and closes) once it has read past the limit.
    for _ in 0..64 {
        if s.write_all(format!("{:x}\r\n", chunk.len()).as_bytes())
            .is_err()
            || s.write_all(&chunk).is_err()
            || s.write_all(b"\r\n").is_err()
        {
            break;
        }
    }
    let (status, body) = read_answer(s);
    assert_eq!(status, 413, "{body}");
    assert!(server.alive());
    let grown = server.peak_rss_mib() - before;
    assert!(grown < 64.0, "the server grew by {grown:.0} MiB");
    assert_eq!(health(&server.addr).0, 200);
}

#[test]
fn a_prompt_without_an_embedding_is_422_when_the_encoder_is_not_installed_and_nothing_is_installed()
{
    // It used to run `pip install` from inside a request.
    let cache = tempfile::tempdir().expect("tempdir");
    let dir = cache.path().to_string_lossy().to_string();
    let mut server = Server::start(&[], &[("PARTGRASP_CACHE_DIR", &dir)]);
    let body = cloud_body(64).replace("\"handle\"", "\"the spout of a zeppelin\"");
    let (status, text) = post(&server.addr, &body);
    assert_eq!(status, 422, "{text}");
    assert!(text.contains("--install-encoder"), "{text}");
    assert!(
        !cache.path().join("text-encoders").exists(),
        "something was installed into the cache"
    );
    // A stored prompt still works.
    assert_eq!(post(&server.addr, &cloud_body(64)).0, 200);
    assert!(server.alive());
}

#[test]
fn slow_headers_and_slow_bodies_time_out_and_never_hold_the_server() {
    let server = Server::start(&["--read-timeout-s", "1"], &[]);
    // Headers that never end, and a body that stops after its first bytes.
    let mut slow_head = server.connect();
    slow_head
        .write_all(b"POST /v1/segment HTTP/1.1\r\nHost: x\r\n")
        .expect("writes");
    let mut slow_body = server.connect();
    slow_body
        .write_all(b"POST /v1/segment HTTP/1.1\r\nHost: x\r\nContent-Length: 1000\r\n\r\n{\"po")
        .expect("writes");
    assert_eq!(health(&server.addr).0, 200);
    let t = Instant::now();
    let (status, body) = read_answer(slow_body);
    assert_eq!(status, 408, "{body}");
    assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
    // The slow header's connection is closed by the server (hyper answers 408 or just closes).
    let (status, _) = read_answer(slow_head);
    assert!(status == 408 || status == 0, "{status}");
    assert_eq!(health(&server.addr).0, 200);
}

#[test]
fn two_hundred_concurrent_clients_slow_bodies_and_oversized_bodies_leave_health_under_100_ms() {
    let mut server = Server::start(&["--read-timeout-s", "5"], &[]);
    let addr = Arc::new(server.addr.clone());
    let stop = Arc::new(AtomicBool::new(false));

    // Slow-body clients: announce 10 kB, send a byte every 100 ms until stopped.
    let mut slow = Vec::new();
    for _ in 0..20 {
        let (addr, stop) = (Arc::clone(&addr), Arc::clone(&stop));
        slow.push(std::thread::spawn(move || {
            let Ok(mut s) = TcpStream::connect(addr.as_str()) else {
                return;
            };
            let _ = s.write_all(
                b"POST /v1/segment HTTP/1.1\r\nHost: x\r\nContent-Length: 10000\r\n\r\n",
            );
            while !stop.load(Ordering::Relaxed) {
                if s.write_all(b" ").is_err() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        }));
    }
    // Oversized bodies: announced and actually sent past the limit.
    let big = vec![b' '; 17 << 20];
    let big = Arc::new(big);
    let mut oversized = Vec::new();
    for _ in 0..4 {
        let (addr, big) = (Arc::clone(&addr), Arc::clone(&big));
        oversized.push(std::thread::spawn(move || {
            let Ok(mut s) = TcpStream::connect(addr.as_str()) else { return 0 };
            let head = format!(
                "POST /v1/segment HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Length: {}\r\n\r\n",
                big.len()
            );
            let _ = s.write_all(head.as_bytes());
            let _ = s.write_all(&big);
            read_answer(s).0
        }));
    }
    // 200 clients with a real request each; a 503 (queue full) is retried as the client does.
    let body = Arc::new(cloud_body(300));
    let mut clients = Vec::new();
    for _ in 0..200 {
        let (addr, body) = (Arc::clone(&addr), Arc::clone(&body));
        clients.push(std::thread::spawn(move || {
            let t = Instant::now();
            loop {
                let (status, _) = post(&addr, &body);
                if status != 503 || t.elapsed() > Duration::from_secs(50) {
                    return status;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        }));
    }
    // Health checks meanwhile, every 20 ms, until every client has its answer.
    let started = Instant::now();
    let mut worst = Duration::ZERO;
    let mut checks = 0;
    while clients.iter().any(|c| !c.is_finished()) && started.elapsed() < Duration::from_secs(60) {
        let (status, took) = health(&server.addr);
        assert_eq!(status, 200);
        worst = worst.max(took);
        checks += 1;
        std::thread::sleep(Duration::from_millis(20));
    }
    stop.store(true, Ordering::Relaxed);
    let statuses: Vec<u16> = clients
        .into_iter()
        .map(|c| c.join().expect("client"))
        .collect();
    let big_statuses: Vec<u16> = oversized
        .into_iter()
        .map(|c| c.join().expect("big"))
        .collect();
    for s in slow {
        let _ = s.join();
    }
    eprintln!(
        "{checks} health checks, worst {worst:?}; peak RSS {:.0} MiB; {:?} s",
        server.peak_rss_mib(),
        started.elapsed().as_secs_f64()
    );
    assert!(checks >= 5, "{checks} health checks");
    // Issue 36's bound. Measured 5-39 ms on an idle 2-core machine; a compile running beside the test
    // made 108 ms, so this test wants the machine to itself (as CI gives it).
    assert!(
        worst < Duration::from_millis(100),
        "worst health check {worst:?}"
    );
    assert!(statuses.iter().all(|&s| s == 200), "{statuses:?}");
    assert!(big_statuses.iter().all(|&s| s == 413), "{big_statuses:?}");
    assert!(
        server.peak_rss_mib() < 1024.0,
        "{} MiB",
        server.peak_rss_mib()
    );
    assert!(server.alive());
}
